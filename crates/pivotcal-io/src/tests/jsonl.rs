//! The `jsonl` reader: JSON Lines of a pose or a matrix per line, with statuses.

use super::*;
use pivotcal_core::SkipReason;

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
