//! Opening a recording: missing files, a directory read as a file, read errors, and
//! the tools (and reference) a file offers.

use super::*;

#[test]
fn missing_file_and_directory_mismatch() {
    let e = Recording::open("/nonexistent/rec.csv", &opts()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Open { file, kind: std::io::ErrorKind::NotFound, .. } if file == "/nonexistent/rec.csv"),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "/nonexistent/rec.csv: cannot open: no such file or directory"
    );
    let d = tempfile::tempdir().unwrap();
    let e = Recording::open(
        d.path().to_str().unwrap(),
        &ReadOptions {
            format: Some(Format::TABLE),
            ..opts()
        },
    )
    .unwrap_err();
    assert!(
        matches!(e, ReadError::IsADirectory { format, .. } if format == Format::TABLE),
        "{e:?}"
    );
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
