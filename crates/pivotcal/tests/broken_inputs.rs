//! QA through the binary: broken or odd inputs. Each must end with exit 2 (unusable
//! input) or 3 (no calibration possible: a file that reads but holds too few usable
//! poses), exactly as docs/conventions.md says for that case, with a message naming the
//! file (and the line where there is one); never a panic (exit 101), never a hang (every
//! run has a deadline).

mod common;

use std::path::{Path, PathBuf};

struct Run {
    code: Option<i32>,
    stderr: String,
}

/// Runs pivotcal with `stdin` fed (closed at once when None), under the harness's deadline.
fn run_with_deadline(args: &[&str], stdin: Option<&[u8]>) -> Run {
    let o = match stdin {
        Some(input) => common::run_stdin(args, input),
        None => common::run(args),
    };
    Run {
        code: o.status.code(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    }
}

/// The contract for every broken input: exactly the exit code docs/conventions.md gives
/// (2: unusable input; 3: read, but too few usable poses to calibrate), no panic, the
/// file named.
#[track_caller]
fn assert_refused(what: &str, r: &Run, code: i32, names: &str) {
    assert_ne!(r.code, Some(101), "{what}: panicked: {}", r.stderr);
    assert_eq!(
        r.code,
        Some(code),
        "{what}: exit {:?} (want {code}): {}",
        r.code,
        r.stderr
    );
    assert!(!r.stderr.contains("panicked"), "{what}: {}", r.stderr);
    assert!(
        r.stderr.contains(names),
        "{what}: message does not name {names:?}: {}",
        r.stderr
    );
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn calibrate(p: &Path, extra: &[&str]) -> Run {
    let mut args = vec!["calibrate", p.to_str().unwrap()];
    args.extend_from_slice(extra);
    run_with_deadline(&args, None)
}

#[test]
fn empty_file() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "empty.csv", b"");
    let r = calibrate(&p, &[]);
    assert_refused("empty", &r, 2, "empty.csv");
    assert_eq!(r.code, Some(2));
}

#[test]
fn header_only() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "header_only.csv", b"time,x,y,z,qw,qx,qy,qz\n");
    assert_refused("header only", &calibrate(&p, &[]), 3, "header_only.csv");
    let p = write(d.path(), "header_crlf.csv", b"x,y,z,qw,qx,qy,qz\r\n\r\n");
    assert_refused("header + blank", &calibrate(&p, &[]), 3, "header_crlf.csv");
}

#[test]
fn binary_garbage() {
    let d = tempfile::tempdir().unwrap();
    // Deterministic pseudo-random bytes (xorshift), all 256 values, no seed file needed.
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let bytes: Vec<u8> = (0..64 * 1024)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 24) as u8
        })
        .collect();
    let p = write(d.path(), "garbage.bin", &bytes);
    assert_refused("garbage", &calibrate(&p, &[]), 2, "garbage.bin");
    for fmt in ["table", "plus", "ndi", "motive", "ros", "jsonl", "mat"] {
        let r = calibrate(&p, &["--format", fmt]);
        assert_refused(&format!("garbage as {fmt}"), &r, 2, "garbage.bin");
    }
}

#[test]
fn very_long_line() {
    let d = tempfile::tempdir().unwrap();
    let mut s = b"x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\n".to_vec();
    s.extend(std::iter::repeat_n(b'7', 8 * 1024 * 1024));
    s.push(b'\n');
    let p = write(d.path(), "longline.csv", &s);
    let r = calibrate(&p, &[]);
    assert_refused("long line", &r, 2, "longline.csv");
    assert!(r.stderr.contains("longline.csv:3"), "{}", r.stderr);
    // A message must not echo megabytes of input.
    assert!(
        r.stderr.len() < 10_000,
        "{} bytes of stderr",
        r.stderr.len()
    );

    // The same without any newline at all (a "line" that never ends).
    let p = write(d.path(), "noeol.csv", &vec![b'1'; 4 * 1024 * 1024]);
    let r = calibrate(&p, &[]);
    assert_refused("no newline", &r, 2, "noeol.csv");
    assert!(
        r.stderr.len() < 10_000,
        "{} bytes of stderr",
        r.stderr.len()
    );
}

#[test]
fn nul_bytes() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "nul.csv",
        b"x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\n4,5,\x006,1,0,0,0\n",
    );
    let r = calibrate(&p, &[]);
    assert_refused("NUL in a row", &r, 2, "nul.csv");
    assert!(r.stderr.contains("nul.csv:3"), "{}", r.stderr);
    let p = write(
        d.path(),
        "nulhdr.csv",
        b"x,y\x00,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\n",
    );
    assert_refused("NUL in the header", &calibrate(&p, &[]), 3, "nulhdr.csv");
    let p = write(d.path(), "allnul.csv", &[0u8; 4096]);
    assert_refused("only NULs", &calibrate(&p, &[]), 2, "allnul.csv");
}

#[test]
fn truncated_plus_header() {
    let d = tempfile::tempdir().unwrap();
    let full = "ObjectType = Image\nNDims = 3\nAnatomicalOrientation = RAI\nBinaryData = True\n\
                DimSize = 0 0 2\nElementType = MET_UCHAR\n\
                Seq_Frame0000_StylusToTrackerTransform = 1 0 0 10 0 1 0 20 0 0 1 30 0 0 0 1\n\
                Seq_Frame0000_StylusToTrackerTransformStatus = OK\n\
                Seq_Frame0000_Timestamp = 1.0\n\
                Seq_Frame0001_StylusToTrackerTransform = 1 0 0 10 0 1 0 20 0 0 1 30 0 0 0 1\n\
                Seq_Frame0001_StylusToTrackerTransformStatus = OK\n\
                ElementDataFile = LOCAL\n";
    // Cut in the middle of the second frame's matrix, and in the middle of a key.
    let cut_matrix = &full[..full
        .find("0 0 1 30 0 0 0 1\nSeq_Frame0001_StylusToTrackerTransformStatus")
        .unwrap()
        - 10];
    let p = write(d.path(), "trunc.igs.mha", cut_matrix.as_bytes());
    let r = calibrate(&p, &[]);
    assert_refused("truncated matrix", &r, 3, "trunc.igs.mha");
    assert!(r.stderr.contains("trunc.igs.mha:"), "{}", r.stderr);

    let cut_key = &full[..full.find("Seq_Frame0000_Stylus").unwrap() + 14];
    let p = write(d.path(), "cutkey.mha", cut_key.as_bytes());
    assert_refused("truncated key", &calibrate(&p, &[]), 2, "cutkey.mha");

    // Header only up to the first frame: a valid file with too few poses: exit 3.
    let one = &full[..full.find("Seq_Frame0001").unwrap()];
    let p = write(d.path(), "oneframe.mha", one.as_bytes());
    let r = calibrate(&p, &[]);
    assert_refused("one frame", &r, 3, "oneframe.mha");
    assert_eq!(r.code, Some(3), "{}", r.stderr);
}

#[test]
fn ndi_file_with_a_missing_tool() {
    // Two tools as the NDI Combined API sample writes them; the stylus (port 1) is
    // Missing in every frame, the reference (port 2) is seen.
    let d = tempfile::tempdir().unwrap();
    let mut s = String::from(
        "#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers,\
         ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers\n",
    );
    for f in 0..20 {
        s.push_str(&format!(
            "2,8700340 s/n:3A0C1C00,{f},Port:1,0,Missing,,,,,,,,,0,\
             8700449 s/n:1B2C3D00,{f},Port:2,0,OK,1,0,0,0,0,0,-1000,0.0871,0\n"
        ));
    }
    let p = write(d.path(), "ndi_missing.csv", s.as_bytes());
    let r = calibrate(&p, &["--tool", "Port:1"]);
    assert_refused("all-missing tool", &r, 3, "ndi_missing.csv");
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    // Asking for a tool that is not in the file: exit 2, and the tools present listed.
    let r = calibrate(&p, &["--tool", "Port:7"]);
    assert_refused("absent tool", &r, 2, "ndi_missing.csv");
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    // Without --tool: the tools listed, and the flag that picks one.
    let r = calibrate(&p, &[]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("Port:1") && r.stderr.contains("--tool"),
        "{}",
        r.stderr
    );
    // A row cut short inside a tool block.
    s.push_str("2,8700340 s/n:3A0C1C00,20,Port:1,0,OK,1,0,0\n");
    let p = write(d.path(), "ndi_cut.csv", s.as_bytes());
    let r = calibrate(&p, &["--tool", "Port:2"]);
    assert_refused("cut row", &r, 2, "ndi_cut.csv");
}

#[test]
fn motive_file_with_only_occluded_frames() {
    let d = tempfile::tempdir().unwrap();
    let mut s = String::from(
        "Format Version,1.23,Take Name,pivot,Rotation Type,Quaternion,Length Units,Millimeters\n\n\
         ,Type,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body\n\
         ,Name,Stylus,Stylus,Stylus,Stylus,Stylus,Stylus,Stylus\n\
         ,ID,1,1,1,1,1,1,1\n\
         ,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position\n\
         Frame,Time (Seconds),X,Y,Z,W,X,Y,Z\n",
    );
    for f in 0..50 {
        s.push_str(&format!("{f},{:.6},,,,,,,\n", f as f64 / 120.0));
    }
    let p = write(d.path(), "motive_occluded.csv", s.as_bytes());
    let r = calibrate(&p, &[]);
    assert_refused("all occluded", &r, 3, "motive_occluded.csv");
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    let r = calibrate(&p, &["--tool", "NoSuchBody"]);
    assert_refused("absent rigid body", &r, 2, "motive_occluded.csv");
}

#[test]
fn directory_with_non_matrix_files() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("poses");
    std::fs::create_dir(&dir).unwrap();
    write(&dir, "0001.txt", b"1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
    write(&dir, "0002.txt", b"hello world\n");
    write(&dir, "0003.txt", b"1 2 3\n");
    let r = calibrate(&dir, &[]);
    assert_refused("non-matrix file in a directory", &r, 2, "0002.txt");

    let empty = d.path().join("emptydir");
    std::fs::create_dir(&empty).unwrap();
    assert_refused("empty directory", &calibrate(&empty, &[]), 2, "emptydir");

    let odd = d.path().join("odd");
    std::fs::create_dir(&odd).unwrap();
    write(&odd, "a.png", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR");
    write(&odd, "b.json", b"{\"not\": \"a matrix\"}");
    assert_refused("directory of other files", &calibrate(&odd, &[]), 2, "odd");
}

#[test]
fn file_that_cannot_be_read() {
    let d = tempfile::tempdir().unwrap();
    let r = calibrate(&d.path().join("missing.csv"), &[]);
    assert_refused("missing file", &r, 2, "missing.csv");
    assert_eq!(r.code, Some(2));
    // A path through a regular file (ENOTDIR), readable even by root.
    let f = write(d.path(), "plain.csv", b"x,y,z,qw,qx,qy,qz\n");
    let r = calibrate(&f.join("inner.csv"), &[]);
    assert_refused("path through a file", &r, 2, "inner.csv");
    assert_eq!(r.code, Some(2));
    // Permission denied, where the test does not run as root (root reads anyway).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let p = write(
            d.path(),
            "noperm.csv",
            b"x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\n",
        );
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o000)).unwrap();
        if std::fs::read(&p).is_err() {
            let r = calibrate(&p, &[]);
            assert_refused("permission denied", &r, 2, "noperm.csv");
            assert_eq!(r.code, Some(2));
        }
    }
}

#[test]
fn empty_and_broken_stdin() {
    let r = run_with_deadline(&["calibrate", "-"], None);
    assert_refused("empty stdin", &r, 2, "-");
    let r = run_with_deadline(&["calibrate", "-"], Some(b"\n\n\n"));
    assert_refused("blank stdin", &r, 2, "-");
    let r = run_with_deadline(
        &["calibrate", "-"],
        Some(b"x,y,z,qw,qx,qy,qz\n1,2,3,nan,0,0,0\n"),
    );
    assert_refused("NaN on stdin", &r, 2, "-");
}

#[test]
fn numbers_that_are_not_finite_or_not_rotations() {
    let d = tempfile::tempdir().unwrap();
    for (name, row) in [
        ("inf.csv", "1,2,inf,1,0,0,0"),
        ("nan.csv", "1,2,3,NaN,0,0,0"),
        ("huge.csv", "1e400,2,3,1,0,0,0"),
        ("zeroq.csv", "1,2,3,0,0,0,0"),
        ("badq.csv", "1,2,3,2,0,0,0"),
        ("hex.csv", "0x10,2,3,1,0,0,0"),
    ] {
        let p = write(
            d.path(),
            name,
            format!("x,y,z,qw,qx,qy,qz\n{row}\n").as_bytes(),
        );
        let r = calibrate(&p, &[]);
        assert_refused(name, &r, 2, &format!("{name}:2"));
    }
    // A 4x4 matrix that is not a rotation (scaled), headerless.
    let p = write(
        d.path(),
        "scaled.txt",
        b"2 0 0 1 0 2 0 2 0 0 2 3 0 0 0 1\n1 0 0 1 0 1 0 2 0 0 1 3 0 0 0 1\n",
    );
    assert_refused("scaled matrix", &calibrate(&p, &[]), 2, "scaled.txt:1");
}

#[test]
fn wrong_options_name_the_problem() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "seven.txt", b"1 2 3 0 0 0 1\n4 5 6 0 0 0 1\n");
    // Seven headerless numbers: refused with both quaternion orders shown.
    let r = calibrate(&p, &[]);
    assert_refused("seven columns", &r, 2, "seven.txt");
    assert_eq!(r.code, Some(2));
    assert!(
        r.stderr.contains("--columns x,y,z,qw,qx,qy,qz"),
        "{}",
        r.stderr
    );
    // --columns naming too many columns for the rows.
    let r = calibrate(&p, &["--columns", "t,x,y,z,qx,qy,qz,qw"]);
    assert_refused("too many --columns", &r, 2, "seven.txt");
    // An unknown --format.
    let r = calibrate(&p, &["--format", "nope"]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert_ne!(r.code, Some(101));
}
