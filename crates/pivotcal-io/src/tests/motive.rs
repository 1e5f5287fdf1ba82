//! The `motive` reader: OptiTrack Motive CSV exports (1.23, and the older 1.21 layout).

use super::*;

/// A Motive 1.21 export: unlabelled label rows, `Error Per Marker` and `Marker Quality`
/// columns with empty axis cells, metres.
pub(crate) fn motive_121_csv() -> String {
    let mut s = String::from(
        "Format Version,1.21,Take Name,Take 2019-03-12 02.41.07 PM,Capture Frame Rate,120.000000,Export Frame Rate,120.000000,\
         Capture Start Time,2019-03-12 02.41.07.467 PM,Total Frames in Take,3,Total Exported Frames,3,\
         Rotation Type,Quaternion,Length Units,Meters,Coordinate Space,Global\n\n",
    );
    let rb = "Rigid Body,".repeat(9);
    s.push_str(&format!(
        ",,{rb}{rb}Rigid Body Marker,Rigid Body Marker,Rigid Body Marker,Rigid Body Marker,Marker,Marker,Marker\n"
    ));
    s.push_str(&format!(
        ",,{}{}Stylus:Marker1,Stylus:Marker1,Stylus:Marker1,Stylus:Marker1,Marker-001,Marker-001,Marker-001\n",
        "Stylus,".repeat(9),
        "Phantom,".repeat(9)
    ));
    s.push_str(&format!(
        ",,{}{}1,1,1,1,9999,9999,9999\n",
        "1,".repeat(9),
        "2,".repeat(9)
    ));
    let block = "Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Error Per Marker,Marker Quality,";
    s.push_str(&format!(
        ",,{block}{block}Position,Position,Position,Marker Quality,Position,Position,Position\n"
    ));
    s.push_str("Frame,Time,X,Y,Z,W,X,Y,Z,,,X,Y,Z,W,X,Y,Z,,,X,Y,Z,,X,Y,Z\n");
    // Stylus: Rz(90) as x,y,z,w = 0,0,S,S. Phantom: Rx(180) as 1,0,0,0.
    s.push_str(&format!(
        "0,0.000000,0,0,{S},{S},0.0105,-0.003,-1.5,0.000212,0.998,1,0,0,0,0,0,-1,0.000101,1,0.001,0.002,0.003,1,0.5,0.5,0.5\n"
    ));
    s.push_str("1,0.008333,,,,,,,,,,1,0,0,0,0,0,-1,0.000101,1,,,,,,,\n");
    s.push_str(&format!(
        "2,0.016667,0,0,{S},{S},0.0105,-0.003,-1.5,0.000212,0.998,,,,,,,,,,0.001,0.002,0.003,1,,,\n"
    ));
    s
}

#[test]
fn motive_rigid_bodies_units_and_occlusion() {
    let f = fixture("Take.csv", motive_csv("Millimeters", true).as_bytes());
    let e = open(&f, &opts()).unwrap_err();
    assert_eq!(e.line(), Some(8));
    assert_eq!(several(e), ["Phantom", "Stylus"]);
    let (_, wanted, present) = not_found(open(&f, &tool("Wand")).unwrap_err());
    assert_eq!(wanted, "Wand");
    assert_eq!(present, ["Phantom", "Stylus"]);

    let rec = open(&f, &tool("stylus")).unwrap();
    assert_eq!(rec.info().format, Format::MOTIVE);
    assert_eq!(rec.info().units.as_deref(), Some("mm"));
    assert!(rec.info().has_time);
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 3);
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    assert_eq!(r[0].line, 9);
    assert_eq!(skip(&r[1]), "occluded (empty cells)");
    assert_eq!(r[2].time, Some(0.016667));

    let r = all(&open(&f, &with_ref(Some("Stylus"), "Phantom")).unwrap()).unwrap();
    assert_relative(&r[0]);
    assert_eq!(skip(&r[1]), "Stylus: occluded (empty cells)");
    assert_eq!(skip(&r[2]), "Phantom: occluded (empty cells)");

    // Older export without the Parent row, in metres.
    let f = fixture("Take_m.csv", motive_csv("Meters", false).as_bytes());
    let rec = open(&f, &tool("Phantom")).unwrap();
    assert_eq!(rec.info().units.as_deref(), Some("m"));
    let r = all(&rec).unwrap();
    assert_pose(&r[1], RX180, [0.0, 0.0, -1000.0]);
}

#[test]
fn motive_broken_headers() {
    let text =
        motive_csv("Millimeters", true).replace("Rotation Type,Quaternion", "Rotation Type,XYZ");
    let f = fixture("euler.csv", text.as_bytes());
    let e = open(&f, &tool("Stylus")).unwrap_err();
    assert!(
        matches!(&e, ReadError::Header { line: Some(1), problem, .. } if problem.contains("Rotation Type") && problem.contains("Quaternion")),
        "{e:?}"
    );

    let full = motive_csv("Millimeters", true);
    let cut: String = full.lines().take(5).map(|l| format!("{l}\n")).collect();
    let f = fixture("cut.csv", cut.as_bytes());
    let e = open(&f, &tool("Stylus")).unwrap_err();
    assert!(
        matches!(&e, ReadError::Header { problem, .. } if problem.contains("cut off")),
        "{e:?}"
    );

    let text = full.replace("0,0.000000,0,0,", "0,0.000000,0,zero,");
    let f = fixture("bad.csv", text.as_bytes());
    let e = all(&open(&f, &tool("Stylus")).unwrap()).unwrap_err();
    assert!(
        matches!(&e, ReadError::NotANumber { line: 9, field, text, .. } if text == "zero" && field.contains("Stylus Rotation Y")),
        "{e:?}"
    );
}

#[test]
fn motive_121_unlabelled_rows_and_units_from_the_first_row() {
    let f = fixture("Take 121.csv", motive_121_csv().as_bytes());
    assert_eq!(
        several(open(&f, &ReadOptions::default()).unwrap_err()),
        ["Phantom", "Stylus"]
    );
    let rec = open(&f, &tool("Stylus")).unwrap();
    assert_eq!(rec.info().format, Format::MOTIVE);
    assert_eq!(rec.info().units.as_deref(), Some("m"));
    assert!(
        rec.info().description.contains("1.21"),
        "{}",
        rec.info().description
    );
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 3);
    assert_pose(&r[0], RZ90, [0.0105, -0.003, -1.5]);
    assert_eq!(r[0].time, Some(0.0));
    assert_eq!(skip(&r[1]), "occluded (empty cells)");
    let r = all(&open(&f, &tool("phantom")).unwrap()).unwrap();
    assert_pose(&r[1], RX180, [0.0, 0.0, -1.0]);
    let reference = ReadOptions {
        tool: Some("Stylus".into()),
        reference: Some("Phantom".into()),
        ..ReadOptions::default()
    };
    let r = all(&open(&f, &reference).unwrap()).unwrap();
    assert!(r[0].relative().unwrap().is_ok());
}

/// A Motive 1.21 export whose `,,Rigid Body,...` type row was lost (a header edited by
/// hand): no other row is taken for it, so the error names the missing row, at the
/// `Frame,Time` line (line 6: the first row, a blank, names, ids, components).
#[test]
fn motive_121_without_its_type_row_names_the_missing_row() {
    let text: String = motive_121_csv()
        .lines()
        .filter(|l| !l.starts_with(",,Rigid Body,"))
        .map(|l| format!("{l}\n"))
        .collect();
    let f = fixture("Take 121 edited.csv", text.as_bytes());
    let e = open(&f, &tool("Stylus")).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("{}:6: the header has no \"Type\" row (,Type,...)", f.path)
    );
}

/// An older Motive export of a skeleton and loose markers: its type row names only
/// `Bone` and `Marker` cells and is still found as the type row, so the export is
/// refused for what it lacks, a rigid body, not for a missing `Type` row.
#[test]
fn motive_121_bones_and_markers_only_lack_a_rigid_body() {
    let text = format!(
        "Format Version,1.21,Rotation Type,Quaternion,Length Units,Meters\n\n\
         ,,{}Marker,Marker,Marker\n,,{}M1,M1,M1\n,,{}9,9,9\n\
         ,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Position,Position,Position\n\
         Frame,Time,X,Y,Z,W,X,Y,Z,X,Y,Z\n\
         0,0.000000,0,0,{S},{S},0.0105,-0.003,-1.5,0.1,0.2,0.3\n",
        "Bone,".repeat(7),
        "Hand,".repeat(7),
        "1,".repeat(7)
    );
    let f = fixture("Skeleton 121.csv", text.as_bytes());
    let e = open(&f, &ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("no rigid body"), "{e}");
}
