//! The `plus` reader: PLUS / IGSIO sequence metafiles (`.mha`, `.nrrd`), several
//! transforms and a reference, statuses, and broken or cut files.

use super::*;
use pivotcal_core::{PoseError, SkipReason};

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

/// A PLUS sequence metafile whose recorder stopped mid-write (no `ElementDataFile`
/// line, the last line without its end of line): the complete frame is read, and the
/// frame being written when it stopped is a record skipped as cut short, in its place.
#[test]
fn plus_file_cut_mid_write_ends_with_a_cut_short_record() {
    let m = "0 -1 0 10.5 1 0 0 -3 0 0 1 -1500 0 0 0 1";
    let text = format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nDimSize = 0 0 2\n\
         ElementType = MET_UCHAR\n\
         Seq_Frame0000_FrameNumber = 0\n\
         Seq_Frame0000_StylusToTrackerTransform = {m}\n\
         Seq_Frame0000_StylusToTrackerTransformStatus = OK\n\
         Seq_Frame0000_Timestamp = 10\n\
         Seq_Frame0001_FrameNumber = 1\n\
         Seq_Frame0001_StylusToTrackerTransform = {m}\n\
         Seq_Frame0001_StylusToTrackerTransformStatus = OK\n\
         Seq_Frame0001_Timest"
    );
    let f = fixture("Recording.igs.mha", text.as_bytes());
    let rec = open(&f, &ReadOptions::default()).unwrap();
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 2, "{r:?}");
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    assert_eq!(r[0].time, Some(10.0));
    assert_eq!(r[1].index, 1);
    // The cut line is the 13th, the file's last.
    assert!(
        matches!(r[1].pose, Err(SkipReason::CutShort { line: 13 })),
        "{:?}",
        r[1].pose
    );
}
