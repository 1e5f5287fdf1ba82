//! Tests of reader behaviour that the other test files leave unchecked: the JSON Lines
//! numeric status, a PLUS file cut mid-write, splitting a table at a very long line,
//! read errors that are not retried, the `Debug` form of a format, and `<Transform>`
//! elements without attributes. Fixtures are written here from each format's
//! documentation; expected values are the numbers written into them.

use crate::tests::{all, assert_pose, fixture, open, skip, I3, RZ90};
use crate::*;
use pivotcal_core::SkipReason;

/// The JSON Lines status may be a number: 1 is OK and reads as a pose, any other number
/// is skipped with it as the status (the format's documentation: "not OK/valid/1/true is
/// skipped").
#[test]
fn jsonl_numeric_status_one_is_ok_and_zero_is_skipped() {
    let text = "{\"t\": [1.5, -2, 300], \"q\": [1, 0, 0, 0], \"status\": 1}\n\
                {\"t\": [4, 5, 6], \"q\": [1, 0, 0, 0], \"status\": 0}\n\
                {\"t\": [7, 8, 9], \"q\": [1, 0, 0, 0], \"valid\": 1.0}\n";
    let f = fixture("poses.jsonl", text.as_bytes());
    let rec = open(&f, &ReadOptions::default()).unwrap();
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 3);
    assert_pose(&r[0], I3, [1.5, -2.0, 300.0]);
    assert!(
        matches!(&r[1].pose, Err(SkipReason::Status { status, .. }) if status == "0"),
        "{}",
        skip(&r[1])
    );
    assert_pose(&r[2], I3, [7.0, 8.0, 9.0]);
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

/// A table split in two parts where the middle of the file is a comment line longer
/// than the 1 MiB block the split point is searched with: the parts still meet at a
/// line boundary, so together they hold every record once, with the values written.
#[test]
fn a_split_at_a_comment_longer_than_a_block_keeps_every_record() {
    const MIB: usize = 1 << 20;
    let mut text = String::from("x,y,z,qw,qx,qy,qz\n");
    let data_start = text.len();
    let mut n = 0usize;
    let mut push_rows = |text: &mut String, bytes: usize| {
        let end = text.len() + bytes;
        while text.len() < end {
            text.push_str(&format!("{n:07},2,3,1,0,0,0\n"));
            n += 1;
        }
    };
    // 1.5 MiB of rows, a 1.5 MiB comment, 0.5 MiB of rows: the middle of the data (where
    // a two-part split looks for a line end) is a quarter of the way into the comment,
    // more than a block before its end.
    push_rows(&mut text, 3 * MIB / 2);
    let comment_start = text.len() - data_start;
    text.push('#');
    text.push_str(&"c".repeat(3 * MIB / 2 + 7));
    text.push('\n');
    let comment_end = text.len() - data_start;
    push_rows(&mut text, MIB / 2);
    let middle = (text.len() - data_start) / 2;
    assert!(middle > comment_start && comment_end - middle > MIB + MIB / 8);

    let f = fixture("long_comment.csv", text.as_bytes());
    let rec = open(&f, &ReadOptions::default()).unwrap();
    let chunks = rec.chunks(2).unwrap();
    assert_eq!(chunks.len(), 2);
    let mut xs = Vec::new();
    for c in chunks {
        for r in c {
            let r = r.unwrap();
            let p = r.pose.as_ref().unwrap_or_else(|s| panic!("skipped: {s}"));
            let m = p.to_row_major_4x4();
            assert_eq!([m[7], m[11]], [2.0, 3.0]);
            xs.push(m[3]);
        }
    }
    assert_eq!(xs, (0..n).map(|i| i as f64).collect::<Vec<_>>());
}

/// A read that fails (here a directory opened as a file, which Linux refuses to read
/// with `EISDIR`) is returned as an error, not retried: only an interrupted read is.
#[cfg(target_os = "linux")]
#[test]
fn a_failing_read_is_an_error_and_not_retried() {
    let dir = tempfile::tempdir().unwrap();
    if std::fs::metadata(dir.path()).unwrap().len() == 0 {
        // A file system that gives directories no size: nothing would be read.
        return;
    }
    let mut r = crate::lines::LineReader::open(dir.path(), 0, None, 1).unwrap();
    let e = r.next_line().unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::IsADirectory);
}

/// A format's `Debug` form names it by its `--format` name (`plus`, `table`).
#[test]
fn debug_of_a_format_names_it() {
    assert_eq!(format!("{:?}", Format::PLUS), "Format(plus)");
    assert_eq!(format!("{:?}", Format::TABLE), "Format(table)");
}

/// A `<Transform>` element with no attributes (`<Transform/>`, `<Transform>`) is still
/// the file's one `<Transform>` element: the error is its missing matrix, not that
/// there is no such element.
#[test]
fn plus_xml_transform_without_attributes_is_an_element_without_a_matrix() {
    for text in [
        "<PlusConfiguration><CoordinateDefinitions><Transform/></CoordinateDefinitions></PlusConfiguration>",
        "<CoordinateDefinitions><Transform></Transform></CoordinateDefinitions>",
    ] {
        let e = crate::export::read_plus_xml(text).unwrap_err();
        assert_eq!(e, "the <Transform> element has no Matrix", "{text}");
    }
}

/// A ROS CSV whose cells are quoted (as a spreadsheet re-saving it writes them): the
/// time is still the header stamp, and `%time` only where the stamp is zero.
#[test]
fn ros_quoted_cells_take_the_stamp_and_fall_back_to_time_only_at_zero() {
    let q = |s: &str| format!("\"{s}\"");
    let row = |time: &str, stamp: &str| {
        [time, "0", stamp, "world", "1", "2", "3", "0", "0", "0", "1"]
            .map(q)
            .join(",")
    };
    let text = format!(
        "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x,field.pose.position.y,\
         field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n\
         {}\n{}\n",
        row("2000000000", "1000000000"),
        row("5000000000", "0"),
    );
    let f = fixture("quoted.csv", text.as_bytes());
    let rec = open(&f, &ReadOptions::default()).unwrap();
    assert_eq!(rec.info().format, Format::ROS);
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 2);
    assert_pose(&r[0], I3, [1.0, 2.0, 3.0]);
    // Nanoseconds: the stamp 1e9 ns is 1 s; the second row's zero stamp gives %time, 5 s.
    assert_eq!(r[0].time, Some(1.0));
    assert_eq!(r[1].time, Some(5.0));
}
