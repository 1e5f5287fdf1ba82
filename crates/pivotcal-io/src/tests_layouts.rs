//! Tests of the older and vendor-tool layouts: Motive 1.21 exports, NDI ToolBox CSV and
//! TSV, unit-named table columns. Fixtures follow the layouts of those files; poses are
//! hand-written rotations (see `tests.rs`).

use crate::tests::{all, assert_pose, fixture, not_found, open, several, skip, RX180, RZ90, S};
use crate::*;

fn tool(t: &str) -> ReadOptions {
    ReadOptions {
        tool: Some(t.into()),
        ..ReadOptions::default()
    }
}

// ---------------------------------------------------------------- Motive 1.21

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

// ---------------------------------------------------------------- NDI ToolBox

/// `State,Tx,Ty,Tz` groups for `n` markers.
fn markers(n: usize, ok: bool) -> String {
    let g = if ok {
        "OK,1.5,2.5,3.5,"
    } else {
        "Missing,-3.697314E+028,-3.697314E+028,-3.697314E+028,"
    };
    g.repeat(n)
}

const PH: &str = "-3.697314E+028";

/// An NDI ToolBox export: the stylus on port 2 (4 markers), the reference on port 3
/// (4 markers, or 20 when it has too few in view), trailing empty columns, every state.
pub(crate) fn toolbox(sep: &str) -> String {
    let block = |port: &str, name: &str, m: usize| {
        let mut b = format!("{port}: {name},Frame,Face,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,Markers,");
        b.push_str(&"State,Tx,Ty,Tz,".repeat(m));
        b
    };
    let stylus = "Port 2: NDI 8700339  s/n:34801403";
    let reference = "Port 3: NDI 8700449  s/n:34801777";
    let ok = |name: &str, q: &str, t: &str, m: usize| {
        format!("{name},1042,1,OK,{q},{t},0.1134,{m},{}", markers(m, true))
    };
    let bad = |name: &str, state: &str, m: usize| {
        format!(
            "{name},1043,1,{state},{PH},{PH},{PH},{PH},{PH},{PH},{PH},0.0000,{m},{}",
            markers(m, false)
        )
    };
    let rz = format!("{S},0,0,{S}");
    let rx = "0,1,0,0";
    let mut rows = vec![format!(
        "Tools,{}{},,,",
        block("Port 2", "NDI 8700339  s/n:34801403", 4),
        block("Port 3", "NDI 8700449  s/n:34801777", 4)
    )];
    rows.push(format!(
        "2,{}{},,,",
        ok(stylus, &rz, "10.5,-3,-1500", 4),
        ok(reference, rx, "0,0,-1000", 4)
    ));
    rows.push(format!(
        "2,{}{},,,",
        ok(stylus, &rz, "10.5,-3,-1500", 4),
        bad(reference, "Too Few Markers", 20)
    ));
    rows.push(format!(
        "2,{}{},,,",
        bad(stylus, "Missing", 4),
        ok(reference, rx, "0,0,-1000", 4)
    ));
    rows.push(format!(
        "2,{}{},,,",
        bad(stylus, "Interference", 4),
        ok(reference, rx, "0,0,-1000", 4)
    ));
    rows.push(format!(
        "2,{}{},,,",
        bad(stylus, "Too Few Markers", 20),
        ok(reference, rx, "0,0,-1000", 4)
    ));
    let mut s = rows.join("\n") + "\n";
    if sep != "," {
        s = s.replace(',', sep);
    }
    s
}

#[test]
fn ndi_toolbox_blocks_found_by_their_port_cells() {
    for (name, sep) in [("toolbox.csv", ","), ("toolbox.tsv", "\t")] {
        let f = fixture(name, toolbox(sep).as_bytes());
        let e = open(&f, &ReadOptions::default()).unwrap_err();
        assert_eq!(several(e), ["Port 2", "Port 3"], "{name}");
        let (_, wanted, present) = not_found(open(&f, &tool("8700000")).unwrap_err());
        assert_eq!((wanted.as_str(), present.len()), ("8700000", 2));
        for pick in ["8700339", "34801403", "Port 2", "2"] {
            let rec = open(&f, &tool(pick)).unwrap();
            assert_eq!(rec.info().format, Format::NDI, "{name}");
            assert_eq!(rec.info().units.as_deref(), Some("mm"));
            let r = all(&rec).unwrap();
            assert_eq!(r.len(), 5, "{name} {pick}");
            assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
            assert_pose(&r[1], RZ90, [10.5, -3.0, -1500.0]);
            assert_eq!(skip(&r[2]), "status \"Missing\"");
            assert_eq!(skip(&r[3]), "status \"Interference\"");
            assert_eq!(skip(&r[4]), "status \"Too Few Markers\"");
        }
        // The reference's block moves when the stylus has 20 marker groups.
        let r = all(&open(&f, &tool("34801777")).unwrap()).unwrap();
        assert_pose(&r[0], RX180, [0.0, 0.0, -1000.0]);
        assert_eq!(skip(&r[1]), "status \"Too Few Markers\"");
        assert_pose(&r[4], RX180, [0.0, 0.0, -1000.0]);
        let with_ref = ReadOptions {
            tool: Some("8700339".into()),
            reference: Some("8700449".into()),
            ..ReadOptions::default()
        };
        let r = all(&open(&f, &with_ref).unwrap()).unwrap();
        let rel = r[0].relative().unwrap().unwrap();
        crate::tests::assert_matrix(
            &rel.to_row_major_4x4(),
            [0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0],
            [10.5, 3.0, 500.0],
            "relative pose",
        );
        assert_eq!(skip(&r[1]), "reference: status \"Too Few Markers\"");
        assert_eq!(skip(&r[2]), "tool: status \"Missing\"");
    }
}

#[test]
fn ndi_toolbox_broken_rows_name_the_line() {
    let mut text = toolbox(",");
    // A row cut inside the second block.
    let cut = text
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .take(40)
        .collect::<Vec<_>>()
        .join(",");
    text.push_str(&cut);
    text.push('\n');
    let f = fixture("cut.csv", text.as_bytes());
    let e = all(&open(&f, &tool("2")).unwrap()).unwrap_err();
    assert_eq!(e.line(), Some(7), "{e}");
    assert!(e.to_string().contains("Port 3"), "{e}");

    let text = toolbox(",").replacen("2,Port 2", "3,Port 2", 1);
    let f = fixture("count.csv", text.as_bytes());
    let e = all(&open(&f, &tool("2")).unwrap()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Parse { line: 2, problem, .. } if problem.contains("says 3 tool(s) but holds 2")),
        "{e:?}"
    );
    let text = toolbox(",").replace("Q0,Qx", "Q9,Qx");
    let f = fixture("q.csv", text.as_bytes());
    let e = open(&f, &tool("2")).unwrap_err();
    assert!(
        matches!(&e, ReadError::Header { line: Some(1), problem, .. } if problem.contains("Q0")),
        "{e:?}"
    );
}

/// A cell that is not a number names its column counted from the row's first cell, as a
/// spreadsheet shows it: Port 3's block starts at column 31 (after the tool count and
/// Port 2's 13 cells and 4 marker groups of 4), so its Tz is column 41.
#[test]
fn ndi_toolbox_a_bad_number_names_its_column_in_the_row() {
    let text = toolbox(",").replacen("0,0,-1000", "0,0,-1000.0.0", 1);
    let f = fixture("tz.csv", text.as_bytes());
    let e = all(&open(&f, &tool("3")).unwrap()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}:2: \"-1000.0.0\" in Tz (column 41) of Port 3 is not a number",
            f.path
        )
    );
}

/// A ToolBox block with a `Time [sec]` column (after `Frame`) gives each row its time,
/// that of the tool's block; the other columns are found by name as without it.
#[test]
fn ndi_toolbox_time_column() {
    let port = "Port 1: NDI 8700339  s/n:34801403";
    let text = format!(
        "Tools,{port},Frame,Time [sec],Face,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,Markers,\n\
         1,{port},1042,0.25,1,OK,{S},0,0,{S},10.5,-3,-1500,0.1134,0,\n\
         1,{port},1043,0.5,1,OK,0,1,0,0,1,2,3,0.1134,0,\n"
    );
    let f = fixture("time.csv", text.as_bytes());
    let rec = open(&f, &ReadOptions::default()).unwrap();
    assert!(rec.info().has_time);
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 2);
    assert_eq!((r[0].time, r[1].time), (Some(0.25), Some(0.5)));
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    assert_pose(&r[1], RX180, [1.0, 2.0, 3.0]);
}

/// A ToolBox header whose first block lacks a column is refused naming each column it
/// lacks, by its name: here `Tx`, then `Tz`.
#[test]
fn ndi_toolbox_header_names_the_missing_column() {
    let port = "Port 1: NDI 8700339  s/n:34801403";
    for (columns, missing) in [("Ty,Tz", "Tx"), ("Tx,Ty", "Tz")] {
        let text = format!(
            "Tools,{port},Frame,Face,State,Q0,Qx,Qy,Qz,{columns},Error,Markers,\n\
             1,{port},1042,1,OK,1,0,0,0,10.5,-3,0.1134,0,\n"
        );
        let f = fixture("lack.csv", text.as_bytes());
        let e = open(&f, &ReadOptions::default()).unwrap_err();
        assert!(
            e.to_string()
                .ends_with(&format!("lacks the column(s) {missing}")),
            "{columns}: {e}"
        );
    }
}

// ---------------------------------------------------------------- units in names

#[test]
fn units_are_read_from_column_names() {
    let rows = format!("0,10.5,-3,-1500,{S},0,0,{S}\n");
    for (header, units) in [
        ("time,tx_mm,ty_mm,tz_mm,qw,qx,qy,qz", Some("mm")),
        ("time,X (mm),Y (mm),Z (mm),qw,qx,qy,qz", Some("mm")),
        ("time,x [m],y [m],z [m],qw,qx,qy,qz", Some("m")),
        ("time,pos_x_m,pos_y_m,pos_z_m,qw,qx,qy,qz", Some("m")),
        ("time_ms,pos_x_cm,pos_y_cm,pos_z_cm,q0,qx,qy,qz", Some("cm")),
        ("time,x,y,z,qw,qx,qy,qz", None),
    ] {
        let f = fixture("u.csv", format!("{header}\n{rows}").as_bytes());
        let rec = open(&f, &ReadOptions::default()).unwrap_or_else(|e| panic!("{header}: {e}"));
        assert_eq!(rec.info().units.as_deref(), units, "{header}");
        let r = all(&rec).unwrap();
        assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    }
    let f = fixture(
        "ms.csv",
        format!("time_ms,x_mm,y_mm,z_mm,qw,qx,qy,qz\n1500,10.5,-3,-1500,{S},0,0,{S}\n").as_bytes(),
    );
    assert_eq!(
        all(&open(&f, &ReadOptions::default()).unwrap()).unwrap()[0].time,
        Some(1.5)
    );
    // `m` is metres, not a time unit: `time_m` (minutes, perhaps) is not read as a time
    // in seconds, and the row has none.
    let f = fixture(
        "minutes.csv",
        format!("time_m,x,y,z,qw,qx,qy,qz\n{rows}").as_bytes(),
    );
    let rec = open(&f, &ReadOptions::default()).unwrap();
    assert!(!rec.info().has_time);
    let r = all(&rec).unwrap();
    assert_eq!(r[0].time, None);
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    let f = fixture(
        "mixed.csv",
        format!("x_mm,y_m,z_mm,qw,qx,qy,qz\n{rows}").as_bytes(),
    );
    let e = open(&f, &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Header { line: Some(1), problem, .. } if problem.contains("y_m") && problem.contains("different units")),
        "{e:?}"
    );
    // Stylus in mm, reference in m: refused, never composed.
    let f = fixture(
        "two.csv",
        format!("stylus_x_mm,stylus_y_mm,stylus_z_mm,stylus_qw,stylus_qx,stylus_qy,stylus_qz,ref_x_m,ref_y_m,ref_z_m,ref_qw,ref_qx,ref_qy,ref_qz\n10.5,-3,-1500,{S},0,0,{S},0,0,-1,0,1,0,0\n").as_bytes(),
    );
    let opts = ReadOptions {
        tool: Some("stylus".into()),
        reference: Some("ref".into()),
        ..ReadOptions::default()
    };
    let e = open(&f, &opts).unwrap_err();
    assert!(e.to_string().contains("mm and the reference's in m"), "{e}");
}
