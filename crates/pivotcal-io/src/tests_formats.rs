//! Tests of the tracker and toolkit formats and of reading a reference tool from the
//! same frames. Fixtures copy the layout of real files, quirks included; poses are
//! hand-written rotations (see `tests.rs`).

use crate::tests::{
    all, assert_matrix, assert_pose, fixture, not_found, open, several, skip, tool_names, I3,
    RX180, RZ90, S,
};
use crate::*;
use pivotcal_core::PoseError;

fn opts() -> ReadOptions {
    ReadOptions::default()
}
fn tool(t: &str) -> ReadOptions {
    ReadOptions {
        tool: Some(t.into()),
        ..opts()
    }
}
fn with_ref(t: Option<&str>, r: &str) -> ReadOptions {
    ReadOptions {
        tool: t.map(str::to_string),
        reference: Some(r.into()),
        ..opts()
    }
}
fn m16(r: [f64; 9], t: [f64; 3]) -> String {
    format!(
        "{} {} {} {} {} {} {} {} {} {} {} {} 0 0 0 1",
        r[0], r[1], r[2], t[0], r[3], r[4], r[5], t[1], r[6], r[7], r[8], t[2]
    )
}

/// `inverse(Rx180, (0,0,-1000)) * (Rz90, (10.5,-3,-1500))`, by hand: rotation
/// `Rx180 * Rz90`, translation `Rx180 * ((10.5,-3,-1500) - (0,0,-1000))`.
const REL_R: [f64; 9] = [0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0];
const REL_T: [f64; 3] = [10.5, 3.0, 500.0];

fn assert_relative(r: &PoseRecord) {
    let rel = r.relative().expect("reference read").expect("both usable");
    assert_matrix(&rel.to_row_major_4x4(), REL_R, REL_T, "relative pose");
}

// ---------------------------------------------------------------- PLUS

fn plus_mha(frames: &[(&str, &str, &str, &str)], binary: bool) -> Vec<u8> {
    // Header as PLUS 2.x writes it (old files: double spaces, trailing spaces).
    let mut s = String::from(
        "ObjectType = Image\nNDims = 3\nAnatomicalOrientation = RAI\nBinaryData = True\nBinaryDataByteOrderMSB = False\n\
         CenterOfRotation = 0 0 0\nCompressedData = False\nDimSize = 0 0 ",
    );
    s.push_str(&format!("{}\n", frames.len()));
    s.push_str(
        "ElementNumberOfChannels = 1\nElementSpacing = 1 1 1\nElementType = MET_UCHAR\nOffset = 0 0 0\n\
         TransformMatrix = 1 0 0 0 1 0 0 0 1\nUltrasoundImageOrientation = MF\nUltrasoundImageType = BRIGHTNESS\n",
    );
    for (i, (stylus, ss, reference, rs)) in frames.iter().enumerate() {
        s.push_str(&format!("Seq_Frame{i:04}_FrameNumber = {i}\n"));
        if !reference.is_empty() {
            s.push_str(&format!(
                "Seq_Frame{i:04}_ReferenceToTrackerTransform =  {reference} \n"
            ));
            s.push_str(&format!(
                "Seq_Frame{i:04}_ReferenceToTrackerTransformStatus = {rs}\n"
            ));
        }
        if !stylus.is_empty() {
            s.push_str(&format!(
                "Seq_Frame{i:04}_StylusToTrackerTransform = {stylus}  \n"
            ));
        }
        s.push_str(&format!(
            "Seq_Frame{i:04}_StylusToTrackerTransformStatus = {ss}\n"
        ));
        s.push_str(&format!(
            "Seq_Frame{i:04}_Timestamp = {}\n",
            10.0 + i as f64 * 0.05
        ));
        s.push_str(&format!("Seq_Frame{i:04}_ImageStatus = INVALID\n"));
    }
    s.push_str("ElementDataFile = LOCAL\n");
    let mut b = s.into_bytes();
    if binary {
        b.extend_from_slice(&[0, 255, 10, 13, 0x80, 0x81]);
        b.extend_from_slice(b"\nSeq_Frame0099_StylusToTrackerTransform = not read\n\xff\xfe");
    }
    b
}

#[test]
fn plus_metafile_single_tool_with_statuses() {
    let good = m16(RZ90, [10.5, -3.0, -1500.0]);
    let ident = m16(I3, [0.0, 0.0, 0.0]);
    let text = plus_mha(
        &[
            (&good, "OK", "", ""),
            (&ident, "INVALID", "", ""),
            (&good, "OK", "", ""),
        ],
        true,
    );
    let f = fixture("Recording.igs.mha", &text);
    let rec = open(&f, &opts()).unwrap();
    assert_eq!(rec.info().format, Format::PLUS);
    assert_eq!(rec.info().units.as_deref(), Some("mm"));
    assert!(rec.info().has_time);
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 3);
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    assert_eq!(r[0].time, Some(10.0));
    assert_eq!(skip(&r[1]), "StylusToTracker: status \"INVALID\"");
    assert_eq!(r[2].index, 2);
    assert_eq!(r[2].time, Some(10.1));
    // The transform line of frame 0: 15 header lines, FrameNumber, then the transform.
    assert_eq!(r[0].line, 17);
    assert_eq!(rec.chunks(4).unwrap().len(), 1);
}

#[test]
fn plus_several_tools_need_a_choice_and_give_a_reference() {
    let s = m16(RZ90, [10.5, -3.0, -1500.0]);
    let rf = m16(RX180, [0.0, 0.0, -1000.0]);
    let text = plus_mha(
        &[
            (&s, "OK", &rf, "OK"),
            (&s, "OK", &rf, "MISSING"),
            ("", "MISSING", &rf, "OK"),
        ],
        false,
    );
    let f = fixture("pivot.seq.mha", &text);
    assert_eq!(
        several(open(&f, &opts()).unwrap_err()),
        ["Reference", "Stylus"]
    );
    let (role, wanted, present) = not_found(open(&f, &tool("Probe")).unwrap_err());
    assert_eq!((role, wanted.as_str()), (ToolRole::Tool, "Probe"));
    assert_eq!(present, ["Reference", "Stylus"]);

    let r = all(&open(&f, &tool("Stylus")).unwrap()).unwrap();
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    assert!(r[2].pose.is_err());
    let r = all(&open(&f, &tool("ReferenceToTrackerTransform")).unwrap()).unwrap();
    assert_pose(&r[0], RX180, [0.0, 0.0, -1000.0]);

    // Reference: the other ToTracker transform is the tool by default.
    let rec = open(&f, &with_ref(None, "Reference")).unwrap();
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 3);
    assert_relative(&r[0]);
    assert_eq!(skip(&r[1]), "ReferenceToTracker: status \"MISSING\"");
    assert_eq!(skip(&r[2]), "StylusToTracker: status \"MISSING\"");
    assert!(matches!(r[1].reference, Some(Err(_))));
}

/// A PLUS file names its transforms in every frame, on no one line: a tool it lacks is
/// refused naming the file without a line number, and the transforms it holds.
#[test]
fn plus_a_missing_tool_names_the_file_and_the_transforms_present() {
    let s = m16(RZ90, [10.5, -3.0, -1500.0]);
    let f = fixture("pivot.seq.mha", &plus_mha(&[(&s, "OK", &s, "OK")], false));
    let e = open(&f, &tool("Probe")).unwrap_err();
    assert_eq!(e.line(), None);
    assert_eq!(
        e.to_string(),
        format!(
            "{}: no tool \"Probe\" in this file; tools present: Reference, Stylus",
            f.path
        )
    );
}

/// Frame numbers padded to twelve digits (`Seq_Frame000000000001_...`) are frame
/// numbers like any other.
#[test]
fn plus_frame_numbers_of_twelve_digits() {
    let s = m16(RZ90, [10.5, -3.0, -1500.0]);
    let t = m16(RX180, [1.0, 2.0, 3.0]);
    let text = String::from_utf8(plus_mha(&[(&s, "OK", "", ""), (&t, "OK", "", "")], false))
        .unwrap()
        .replace("Seq_Frame0000_", "Seq_Frame000000000000_")
        .replace("Seq_Frame0001_", "Seq_Frame000000000001_");
    let f = fixture("padded.seq.mha", text.as_bytes());
    let r = all(&open(&f, &opts()).unwrap()).unwrap();
    assert_eq!(r.len(), 2);
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    assert_pose(&r[1], RX180, [1.0, 2.0, 3.0]);
}

/// The NRRD variant (`key:=value` fields) reads the same frames; its header ends at the
/// blank line, and the raw data after it is never read as fields, even where it holds one.
#[test]
fn plus_nrrd_variant() {
    let s = m16(RZ90, [10.5, -3.0, -1500.0]);
    let mut text = format!(
        "NRRD0004\n# Complete NRRD file format specification at:\n# http://teem.sourceforge.net/nrrd/format.html\n\
         type: unsigned char\ndimension: 3\nspace: left-posterior-superior\nsizes: 0 0 2\nencoding: raw\n\
         Seq_Frame0000_StylusToTrackerTransform:={s}\nSeq_Frame0000_StylusToTrackerTransformStatus:=OK\n\
         Seq_Frame0000_Timestamp:=0.5\nSeq_Frame0001_StylusToTrackerTransform:={s}\n\
         Seq_Frame0001_StylusToTrackerTransformStatus:=OUT_OF_VIEW\nSeq_Frame0001_Timestamp:=0.6\n\n"
    )
    .into_bytes();
    text.extend_from_slice(b"\x00\x01Seq_Frame0002_StylusToTrackerTransform:=1 2 3\n");
    // Raw data that happens to hold a field at the start of a line is not read either.
    text.extend_from_slice(b"\x02\nSeq_Frame0002_StylusToTrackerTransform:=1 2 3\n");
    let f = fixture("rec.igs.nrrd", &text);
    let rec = open(&f, &opts()).unwrap();
    assert_eq!(
        rec.info().description,
        "PLUS sequence NRRD, StylusToTracker"
    );
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 2);
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    assert_eq!(skip(&r[1]), "StylusToTracker: status \"OUT_OF_VIEW\"");
    assert_eq!(r[1].time, Some(0.6));
}

/// An invalid pose's message names the file, the line and whose pose it is before the
/// problem: the frame's transform of a PLUS file holding a reflection (diag(1, 1, -1),
/// determinant -1), written out in full by hand.
#[test]
fn plus_invalid_pose_message_names_file_line_and_transform() {
    let bad = m16([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0], [0.0; 3]);
    let f = fixture("mirror.mha", &plus_mha(&[(&bad, "OK", "", "")], false));
    let e = all(&open(&f, &opts()).unwrap()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}:17: frame 0 StylusToTrackerTransform: the rotation matrix has determinant -1.0000 (a reflection, not a rotation)",
            f.path
        )
    );
}

#[test]
fn plus_broken_files() {
    let f = fixture(
        "cut.mha",
        b"ObjectType = Image\nNDims = 3\nDimSize = 0 0 5\n",
    );
    let e = open(&f, &opts()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Header { problem, .. } if problem.contains("no frames")),
        "{e:?}"
    );

    let bad = m16([2.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 2.0], [0.0; 3]);
    let f = fixture("scaled.mha", &plus_mha(&[(&bad, "OK", "", "")], false));
    let e = all(&open(&f, &opts()).unwrap()).unwrap_err();
    match &e {
        ReadError::InvalidPose {
            line: 17,
            subject: Some(subject),
            error: PoseError::NotOrthonormal { .. },
            ..
        } => assert_eq!(subject, "frame 0 StylusToTrackerTransform"),
        e => panic!("{e:?}"),
    }
    assert!(e.to_string().contains("not orthonormal"), "{e}");

    let f = fixture(
        "short.mha",
        &plus_mha(&[("1 0 0 0 0 1 0", "OK", "", "")], false),
    );
    let e = all(&open(&f, &opts()).unwrap()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Parse { problem, .. } if problem.contains("has 7 numbers")),
        "{e:?}"
    );

    let good = m16(I3, [1.0, 2.0, 3.0]);
    let mut text = String::from_utf8(plus_mha(
        &[(&good, "OK", "", ""), (&good, "OK", "", "")],
        false,
    ))
    .unwrap();
    text = text.replace(
        "ElementDataFile = LOCAL\n",
        &format!("Seq_Frame0000_StylusToTrackerTransform = {good}\nElementDataFile = LOCAL\n"),
    );
    let f = fixture("order.mha", text.as_bytes());
    let e = all(&open(&f, &opts()).unwrap()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Parse { problem, .. } if problem.contains("frame 0 appears after frame 1")),
        "{e:?}"
    );
}

// ---------------------------------------------------------------- NDI

/// As the Combined API sample writes it: two tools, 3 and 0 markers, one row with the
/// second tool missing.
fn ndi_csv() -> String {
    let mut s = String::from(
        "#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers,Marker0.Status,Tx,Ty,Tz,\
         Marker1.Status,Tx,Ty,Tz,Marker2.Status,Tx,Ty,Tz,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers\n",
    );
    let stylus = format!("8700340 s/n:3A0C1C00,1042,Port:1,0,OK,{S},0,0,{S},10.5,-3,-1500,0.1134,3,OK,1,2,3,OK,4,5,6,Missing,,,");
    let reference = "8700449 s/n:1B2C3D00,1042,Port:2,0,OK,0,1,0,0,0,0,-1000,0.0871,0";
    s.push_str(&format!("2,{stylus},{reference}\n"));
    s.push_str(&format!(
        "2,{stylus},8700449 s/n:1B2C3D00,1043,Port:2,0,Missing,,,,,,,,,0\n"
    ));
    s.push_str(&format!(
        "2,8700340 s/n:3A0C1C00,1044,Port:1,0,Missing,,,,,,,,,3,Missing,,,,Missing,,,,Missing,,,,{reference}\n"
    ));
    s
}

#[test]
fn ndi_two_tools_by_port_or_info() {
    let f = fixture("track.csv", ndi_csv().as_bytes());
    let e = open(&f, &opts()).unwrap_err();
    match &e {
        ReadError::SeveralTools { line, tools, .. } => {
            assert_eq!(*line, Some(2));
            assert_eq!(
                tools,
                &[
                    ToolName::new("Port:1", Some("8700340 s/n:3A0C1C00".into())),
                    ToolName::new("Port:2", Some("8700449 s/n:1B2C3D00".into())),
                ]
            );
        }
        e => panic!("{e:?}"),
    }
    assert!(
        e.to_string()
            .ends_with("Port:1 (8700340 s/n:3A0C1C00), Port:2 (8700449 s/n:1B2C3D00)"),
        "{e}"
    );
    let (_, wanted, present) = not_found(open(&f, &tool("7")).unwrap_err());
    assert_eq!(wanted, "7");
    assert_eq!(present, ["Port:1", "Port:2"]);

    let rec = open(&f, &tool("Port:1")).unwrap();
    assert_eq!(rec.info().format, Format::NDI);
    assert_eq!(rec.info().units.as_deref(), Some("mm"));
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 3);
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    assert_pose(&r[1], RZ90, [10.5, -3.0, -1500.0]);
    assert_eq!(skip(&r[2]), "status \"Missing\"");
    assert_eq!((r[0].line, r[2].line), (2, 4));

    let r = all(&open(&f, &tool("8700449")).unwrap()).unwrap();
    assert_pose(&r[0], RX180, [0.0, 0.0, -1000.0]);
    let r = all(&open(&f, &tool("1b2c3d00")).unwrap()).unwrap();
    assert_pose(&r[0], RX180, [0.0, 0.0, -1000.0]);
    assert!(r[1].pose.is_err());

    let r = all(&open(&f, &with_ref(None, "2")).unwrap()).unwrap();
    assert_relative(&r[0]);
    assert_eq!(skip(&r[1]), "reference: status \"Missing\"");
    assert_eq!(skip(&r[2]), "tool: status \"Missing\"");
}

#[test]
fn ndi_broken_rows() {
    let mut text = ndi_csv();
    text.push_str("2,8700340 s/n:3A0C1C00,1045,Port:1,0,OK,1,0,0,0,1,2\n");
    let f = fixture("cut.csv", text.as_bytes());
    let e = all(&open(&f, &tool("1")).unwrap()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Parse { line: 5, problem, .. } if problem.contains("truncated")),
        "{e:?}"
    );

    let text = "#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers\n\
                1,T,1,Port:1,0,OK,1,0,0,0,1,2,x3,0.1,0\n";
    let f = fixture("num.csv", text.as_bytes());
    let e = all(&open(&f, &opts()).unwrap()).unwrap_err();
    assert!(
        matches!(&e, ReadError::NotANumber { line: 2, field, text, .. } if text == "x3" && field == "Tz (column 13)"),
        "{e:?}"
    );

    let f = fixture(
        "hdr.csv",
        b"#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error\n",
    );
    let e = open(&f, &opts()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Header { line: Some(1), problem, .. } if problem.contains("not followed by any data row")),
        "{e:?}"
    );
}

// ---------------------------------------------------------------- Motive

fn motive_csv(units: &str, parent: bool) -> String {
    let mut s = format!(
        "Format Version,1.23,Take Name,Take 2024-05-01 10.15.22 AM,Take Notes,,Capture Frame Rate,120.000000,Export Frame Rate,120.000000,\
         Capture Start Time,2024-05-01 10.15.22.190 AM,Capture Start Frame,0,Total Frames in Take,3,Total Exported Frames,3,\
         Rotation Type,Quaternion,Length Units,{units},Coordinate Space,Global\n\n"
    );
    let rb = "Rigid Body,".repeat(8);
    s.push_str(&format!(
        ",Type,{rb}{rb}Rigid Body Marker,Rigid Body Marker,Rigid Body Marker\n"
    ));
    s.push_str(&format!(
        ",Name,{}{}Stylus:Marker1,Stylus:Marker1,Stylus:Marker1\n",
        "Stylus,".repeat(8),
        "Phantom,".repeat(8)
    ));
    s.push_str(&format!(",ID,{}{}1,1,1\n", "1,".repeat(8), "2,".repeat(8)));
    if parent {
        s.push_str(&format!(",Parent,{}Stylus,Stylus,Stylus\n", ",".repeat(16)));
    }
    let block = "Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Mean Marker Error,";
    s.push_str(&format!(",,{block}{block}Position,Position,Position\n"));
    s.push_str("Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,,X,Y,Z,W,X,Y,Z,,X,Y,Z\n");
    // Stylus: Rz(90) as x,y,z,w = 0,0,S,S. Phantom: Rx(180) as 1,0,0,0.
    s.push_str(&format!(
        "0,0.000000,0,0,{S},{S},10.5,-3,-1500,0.0002,1,0,0,0,0,0,-1000,0.0001,1,2,3\n"
    ));
    s.push_str("1,0.008333,,,,,,,,,1,0,0,0,0,0,-1000,0.0001,,,\n");
    s.push_str(&format!(
        "2,0.016667,0,0,{S},{S},10.5,-3,-1500,0.0002,,,,,,,,,1,2,3\n"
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

// ---------------------------------------------------------------- ROS

#[test]
fn ros_pose_stamped_and_transform_stamped() {
    let text = format!(
        "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x,field.pose.position.y,\
         field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n\
         1700000000123456789,0,1700000000100000000,world,0.0105,-0.003,-1.5,0.0,0.0,{S},{S}\n\
         1700000000223456789,1,0,world,0.0105,-0.003,-1.5,1.0,0.0,0.0,0.0\n"
    );
    let f = fixture("pose.csv", text.as_bytes());
    let rec = open(&f, &opts()).unwrap();
    assert_eq!(rec.info().format, Format::ROS);
    assert_eq!(rec.info().units.as_deref(), Some("m"));
    let r = all(&rec).unwrap();
    assert_pose(&r[0], RZ90, [0.0105, -0.003, -1.5]);
    assert_pose(&r[1], RX180, [0.0105, -0.003, -1.5]);
    // Header stamp first; %time where the stamp is zero.
    assert!((r[0].time.unwrap() - 1_700_000_000.1).abs() < 1e-6);
    assert!((r[1].time.unwrap() - 1_700_000_000.223_456_8).abs() < 1e-6);

    let text = format!(
        "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.child_frame_id,field.transform.translation.x,\
         field.transform.translation.y,field.transform.translation.z,field.transform.rotation.x,field.transform.rotation.y,\
         field.transform.rotation.z,field.transform.rotation.w\n\
         1700000000123456789,7,1700000000100000000,world,stylus,1,2,3,0,0,{S},{S}\n"
    );
    let f = fixture("tf.csv", text.as_bytes());
    let r = all(&open(&f, &opts()).unwrap()).unwrap();
    assert_pose(&r[0], RZ90, [1.0, 2.0, 3.0]);

    let f = fixture("odd.csv", b"%time,field.header.seq,field.data\n1,2,3\n");
    let e = open(&f, &opts()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Header { line: Some(1), problem, .. } if problem.contains("no pose fields")),
        "{e:?}"
    );
}

// ---------------------------------------------------------------- JSONL, matrix dir

#[test]
fn json_lines() {
    let text = format!(
        "{{\"t\": [1, 2, 3], \"q\": [{S}, 0, 0, {S}], \"time\": 0.5}}\n\n{{\"matrix\": [{}], \"time\": 0.6}}\n\
         {{\"t\": [1, 2, 3], \"q\": [1, 0, 0, 0], \"status\": \"MISSING\"}}\n",
        m16(RX180, [4.0, 5.0, 6.0]).replace(' ', ", ")
    );
    let f = fixture("poses.jsonl", text.as_bytes());
    let rec = open(&f, &opts()).unwrap();
    assert_eq!(rec.info().format, Format::JSONL);
    assert!(rec.info().has_time);
    let r = all(&rec).unwrap();
    assert_pose(&r[0], RZ90, [1.0, 2.0, 3.0]);
    assert_pose(&r[1], RX180, [4.0, 5.0, 6.0]);
    assert_eq!((r[1].line, r[1].time), (3, Some(0.6)));
    assert!(r[2].pose.is_err());

    let f = fixture(
        "bad.jsonl",
        b"{\"t\": [1, 2, 3], \"q\": [1, 0, 0, 0]}\n{\"t\": [1, 2, 3]}\n",
    );
    let e = all(&open(&f, &opts()).unwrap()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Parse { line: 2, problem, .. } if problem.contains("without \"q\"")),
        "{e:?}"
    );
}

#[test]
fn matrix_directory_in_name_order() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: String| std::fs::write(dir.path().join(name), text).unwrap();
    let rows = |r: [f64; 9], t: [f64; 3]| {
        let v: Vec<String> = m16(r, t).split(' ').map(str::to_string).collect();
        v.chunks(4).map(|c| c.join(" ") + "\n").collect::<String>()
    };
    write("002.txt", rows(RX180, [4.0, 5.0, 6.0]));
    write("001.txt", rows(RZ90, [1.0, 2.0, 3.0]));
    write(".hidden", "junk".into());
    write("README.md", "not a matrix".into());
    let p = dir.path().to_str().unwrap();
    let rec = Recording::open(p, &opts()).unwrap();
    assert_eq!(rec.info().format, Format::MATRIX_DIR);
    let r: Vec<PoseRecord> = rec.records().unwrap().map(Result::unwrap).collect();
    assert_eq!(r.len(), 2);
    assert_pose(&r[0], RZ90, [1.0, 2.0, 3.0]);
    assert_pose(&r[1], RX180, [4.0, 5.0, 6.0]);
    let parts = rec.chunks(2).unwrap();
    assert_eq!(parts.len(), 2);
    let second: Vec<PoseRecord> = parts
        .into_iter()
        .nth(1)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!((second[0].index, second[0].line), (0, 2));

    write("003.txt", "1 0 0\n0 1 0\n".into());
    let e = Recording::open(p, &opts())
        .unwrap()
        .records()
        .unwrap()
        .find_map(Result::err)
        .unwrap();
    assert!(
        matches!(&e, ReadError::Parse { file, line: 3, problem } if file.ends_with("/003.txt") && problem.contains("6 numbers")),
        "{e:?}"
    );
}

/// A JSON line's `"matrix"` may be the 3x4 top of the transform, 12 numbers row-major.
#[test]
fn json_lines_read_a_three_by_four_matrix() {
    let m: Vec<String> = m16(RZ90, [1.0, 2.0, 3.0])
        .split(' ')
        .take(12)
        .map(str::to_string)
        .collect();
    let text = format!("{{\"matrix\": [{}]}}\n", m.join(", "));
    let f = fixture("m34.jsonl", text.as_bytes());
    let r = all(&open(&f, &opts()).unwrap()).unwrap();
    assert_pose(&r[0], RZ90, [1.0, 2.0, 3.0]);
}

/// A file in a matrix directory too large to be one matrix (over 1 MiB) is refused as
/// that file's record, the second here (a sparse file: no data is written).
#[test]
fn matrix_directory_names_the_file_too_large() {
    let dir = tempfile::tempdir().unwrap();
    let rows = |r: [f64; 9], t: [f64; 3]| {
        let v: Vec<String> = m16(r, t).split(' ').map(str::to_string).collect();
        v.chunks(4).map(|c| c.join(" ") + "\n").collect::<String>()
    };
    std::fs::write(dir.path().join("001.txt"), rows(RZ90, [1.0, 2.0, 3.0])).unwrap();
    let big = std::fs::File::create(dir.path().join("002.txt")).unwrap();
    big.set_len((1 << 20) + 1).unwrap();
    drop(big);
    let p = dir.path().to_str().unwrap();
    let e = Recording::open(p, &opts())
        .unwrap()
        .records()
        .unwrap()
        .find_map(Result::err)
        .unwrap();
    assert!(
        matches!(&e, ReadError::Parse { file, line: 2, problem } if file.ends_with("/002.txt") && problem.contains("too large")),
        "{e:?}"
    );
}

// ---------------------------------------------------------------- table with a reference

#[test]
fn table_with_prefixed_reference_columns() {
    let text = format!(
        "time,stylus_x,stylus_y,stylus_z,stylus_qw,stylus_qx,stylus_qy,stylus_qz,stylus_status,ref_x,ref_y,ref_z,ref_qw,ref_qx,ref_qy,ref_qz,ref_status\n\
         0.0,10.5,-3,-1500,{S},0,0,{S},OK,0,0,-1000,0,1,0,0,OK\n\
         0.1,10.5,-3,-1500,{S},0,0,{S},OK,0,0,-1000,0,1,0,0,MISSING\n"
    );
    let f = fixture("two.csv", text.as_bytes());
    let rec = open(&f, &with_ref(None, "ref")).unwrap();
    let r = all(&rec).unwrap();
    assert_relative(&r[0]);
    assert_eq!(skip(&r[1]), "reference: status \"MISSING\"");
    let (role, wanted, present) = not_found(open(&f, &with_ref(None, "phantom")).unwrap_err());
    assert_eq!((role, wanted.as_str()), (ToolRole::Reference, "phantom"));
    assert_eq!(present, ["ref", "stylus"]);
}

#[test]
fn reference_is_refused_where_a_file_has_one_pose() {
    let f = fixture("p.jsonl", b"{\"t\": [1, 2, 3], \"q\": [1, 0, 0, 0]}\n");
    let e = open(&f, &with_ref(None, "ref")).unwrap_err();
    assert!(
        matches!(e, ReadError::ReferenceNotSupported { format, .. } if format == Format::JSONL),
        "{e:?}"
    );
    assert!(!e.to_string().contains("--"), "{e}");
}

// ---------------------------------------------------------------- listing the tools

#[test]
fn list_tools_names_what_tool_and_reference_choose_from() {
    let list = |f: &crate::tests::Fixture| list_tools(&f.path, &opts()).unwrap();
    let s = m16(RZ90, [10.5, -3.0, -1500.0]);
    let f = fixture("pivot.seq.mha", &plus_mha(&[(&s, "OK", &s, "OK")], false));
    assert_eq!(tool_names(&list(&f)), ["Reference", "Stylus"]);
    let f = fixture("track.csv", ndi_csv().as_bytes());
    assert_eq!(
        list(&f),
        [
            ToolName::new("Port:1", Some("8700340 s/n:3A0C1C00".into())),
            ToolName::new("Port:2", Some("8700449 s/n:1B2C3D00".into())),
        ]
    );
    let f = fixture("Take.csv", motive_csv("Millimeters", true).as_bytes());
    assert_eq!(tool_names(&list(&f)), ["Phantom", "Stylus"]);
    let f = fixture(
        "t.csv",
        b"time,x,y,z,qw,qx,qy,qz,ref_x,ref_y,ref_z,ref_qw,ref_qx,ref_qy,ref_qz
",
    );
    let tools = list(&f);
    assert_eq!(tool_names(&tools), ["", "ref"]);
    assert_eq!(tools[0].to_string(), "(unprefixed x,y,z,...)");
    let f = fixture("p.jsonl", b"{\"t\": [1, 2, 3], \"q\": [1, 0, 0, 0]}\n");
    assert!(list(&f).is_empty());
}

// ---------------------------------------------------------------- no input makes a reader panic

mod never_panics {
    use super::*;
    use proptest::prelude::*;

    fn drain(bytes: &[u8], opts: &ReadOptions) {
        let f = fixture("any.csv", bytes);
        if let Ok(rec) = open(&f, opts) {
            for r in rec.records().unwrap().take(10_000) {
                let _ = r;
            }
            for part in rec.chunks(3).unwrap() {
                for r in part.take(10_000) {
                    let _ = r;
                }
            }
        }
    }

    /// Headers of every format, to reach each reader's row parsing.
    const HEADS: [&str; 10] = [
        "time,x,y,z,qw,qx,qy,qz\n",
        "m00 m01 m02 m03 m10 m11 m12 m13 m20 m21 m22 m23\n",
        "ObjectType = Image\nSeq_Frame0000_StylusToTrackerTransform = ",
        "#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers\n2,",
        "Format Version,1.23,Rotation Type,Quaternion\n\n,Type,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body\n,Name,A,A,A,A,A,A,A\n,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position\nFrame,Time,X,Y,Z,W,X,Y,Z\n",
        "%time,field.header.stamp,field.pose.position.x,field.pose.position.y,field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n",
        "{\"t\": [",
        "",
        "Tools,Port 1: A  s/n:1,Frame,Face,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,Markers,Port 2: B  s/n:2,Frame,Face,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,Markers\n2,Port 1: A,",
        "Format Version,1.21,Rotation Type,Quaternion,Length Units,Meters\n\n,,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body\n,,A,A,A,A,A,A,A,A\n,,1,1,1,1,1,1,1,1\n,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Error Per Marker\nFrame,Time,X,Y,Z,W,X,Y,Z,\n",
    ];

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

        #[test]
        fn arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            drain(&bytes, &ReadOptions::default());
        }

        #[test]
        fn text_after_each_header(head in 0usize..10, body in "[0-9eE+\\-., ;\t\n\r#\"a-zOKNV:=_{}\\[\\]]{0,400}", tool in proptest::option::of("[A-Za-z0-9:]{1,6}")) {
            let mut bytes = HEADS[head].as_bytes().to_vec();
            bytes.extend_from_slice(body.as_bytes());
            drain(&bytes, &ReadOptions::default());
            drain(&bytes, &ReadOptions { tool: tool.clone(), ..ReadOptions::default() });
            drain(&bytes, &ReadOptions { tool, reference: Some("A".into()), ..ReadOptions::default() });
            for &f in Format::ALL {
                drain(&bytes, &ReadOptions { format: Some(f), ..ReadOptions::default() });
            }
        }
    }
}

/// A UTF-8 byte-order mark (Windows exports) reads the same in every line-based format:
/// the line reader strips it once for all of them.
#[test]
fn a_byte_order_mark_changes_nothing_in_any_format() {
    let good = m16(RZ90, [10.5, -3.0, -1500.0]);
    let plus = plus_mha(&[(&good, "OK", "", ""), (&good, "OK", "", "")], true);
    let cases: Vec<(&str, Vec<u8>, ReadOptions)> = vec![
        ("bom.igs.mha", plus, opts()),
        ("bom_ndi.csv", ndi_csv().into_bytes(), tool("1")),
        (
            "bom_take.csv",
            motive_csv("Millimeters", true).into_bytes(),
            tool("Stylus"),
        ),
    ];
    for (name, bytes, o) in cases {
        let plain = fixture(name, &bytes);
        let want = all(&open(&plain, &o).unwrap()).unwrap();
        let mut with_bom = b"\xEF\xBB\xBF".to_vec();
        with_bom.extend_from_slice(&bytes);
        let bom = fixture(&format!("x{name}"), &with_bom);
        let rec = open(&bom, &o).unwrap_or_else(|e| panic!("{name} with a BOM: {e}"));
        assert_eq!(all(&rec).unwrap(), want, "{name}");
    }
}
