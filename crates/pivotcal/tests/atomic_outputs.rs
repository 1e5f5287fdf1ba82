//! Output files through the binary: every file a command writes is put in place whole,
//! and a run that fails (exit 2), is refused (exit 3) or fails a limit (exit 4) leaves
//! an existing file's bytes as they were, and no temporary file behind.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

const OLD: &[u8] = b"an older file that must survive\n";
const LIMIT: Duration = Duration::from_secs(60);

/// A directory holding a simulated recording (`rec.csv`), a refused one (`flat.csv`:
/// every pose the same orientation), a bad one (`bad.csv`: a quaternion of norm 2 at
/// line 52) and a calibration (`cal.json`).
fn setup() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    let mut cmd = pivotcal();
    cmd.args(["simulate", "--poses", "300", "--out"])
        .arg(p("rec.csv"));
    assert!(run_bounded(cmd, LIMIT).status.success());
    let mut flat = String::from("time,x,y,z,qw,qx,qy,qz\n");
    for i in 0..20 {
        flat += &format!("{i},{i},2,3,1,0,0,0\n");
    }
    std::fs::write(p("flat.csv"), flat).unwrap();
    let rec = std::fs::read_to_string(p("rec.csv")).unwrap();
    let mut bad: Vec<&str> = rec.lines().take(51).collect();
    bad.push("1,1,2,3,2,0,0,0");
    bad.extend(rec.lines().skip(51));
    std::fs::write(p("bad.csv"), bad.join("\n") + "\n").unwrap();
    let mut cmd = pivotcal();
    cmd.arg("calibrate")
        .arg(p("rec.csv"))
        .arg("--out")
        .arg(p("cal.json"));
    assert!(run_bounded(cmd, LIMIT).status.success());
    dir
}

/// Writes [`OLD`] to each of `names` in `dir`; returns their paths.
fn old_files(dir: &Path, names: &[&str]) -> Vec<PathBuf> {
    names
        .iter()
        .map(|n| {
            let p = dir.join(n);
            std::fs::write(&p, OLD).unwrap();
            p
        })
        .collect()
}

fn assert_untouched(files: &[PathBuf], what: &str) {
    for f in files {
        assert_eq!(
            std::fs::read(f).unwrap(),
            OLD,
            "{what}: {} was changed",
            f.display()
        );
    }
}

/// No temporary file is left beside the outputs.
fn assert_no_temporaries(dir: &Path) {
    let left: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.') || n.ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
}

fn code(out: &std::process::Output) -> Option<i32> {
    out.status.code()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `calibrate`'s outputs, every format of `--out`, through exit 2 (bad input), 3
/// (refused) and 4 (a limit failed): `--out` and `--residuals` keep their bytes.
#[test]
fn a_failed_calibration_leaves_out_and_residuals_untouched() {
    let dir = setup();
    let d = dir.path();
    for out in ["o.json", "o.xml", "o.txt", "o.tfm"] {
        let files = old_files(d, &[out, "res.csv"]);
        for (input, extra, expected) in [
            ("bad.csv", None, 2),
            ("flat.csv", None, 3),
            ("rec.csv", Some("0.0001"), 4),
        ] {
            let mut args = vec!["calibrate", input, "--out", out, "--residuals", "res.csv"];
            if let Some(limit) = extra {
                args.extend(["--max-rms-distance", limit]);
            }
            let o = run_in(d, &args);
            assert_eq!(code(&o), Some(expected), "{args:?}: {}", stderr(&o));
            assert_untouched(&files, &format!("{args:?}"));
            assert_no_temporaries(d);
        }
        // The same command that passes replaces both, whole.
        let o = run_in(
            d,
            &[
                "calibrate",
                "rec.csv",
                "--out",
                out,
                "--residuals",
                "res.csv",
            ],
        );
        assert_eq!(code(&o), Some(0), "{}", stderr(&o));
        let res = std::fs::read_to_string(d.join("res.csv")).unwrap();
        assert!(res.starts_with("index,used,distance,rx,ry,rz\n"));
        assert_eq!(res.lines().count(), 301);
        assert!(res.ends_with('\n'));
        let o = run_in(d, &["digitize", "--calibration", out, "rec.csv", "--mean"]);
        assert_eq!(code(&o), Some(0), "{out} reads back: {}", stderr(&o));
        assert_no_temporaries(d);
    }
    // A limit that fails says which files it did not write.
    std::fs::write(d.join("o.json"), OLD).unwrap();
    let o = run_in(
        d,
        &[
            "calibrate",
            "rec.csv",
            "--out",
            "o.json",
            "--max-rms-distance",
            "0.0001",
        ],
    );
    assert_eq!(code(&o), Some(4));
    assert!(stderr(&o).contains("o.json not written"), "{}", stderr(&o));
}

/// `--report` is untouched by bad input (exit 2); a refused calibration (exit 3) and a
/// failed limit (exit 4) write their page, which says why, and it is written whole.
#[test]
fn the_report_is_replaced_whole_or_not_at_all() {
    let dir = setup();
    let d = dir.path();
    let files = old_files(d, &["r.html"]);
    let o = run_in(d, &["calibrate", "bad.csv", "--report", "r.html"]);
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert_untouched(&files, "bad input");
    assert_no_temporaries(d);
    for (args, expected) in [
        (vec!["calibrate", "flat.csv", "--report", "r.html"], 3),
        (
            vec![
                "calibrate",
                "rec.csv",
                "--report",
                "r.html",
                "--max-rms-distance",
                "0.0001",
            ],
            4,
        ),
    ] {
        std::fs::write(d.join("r.html"), OLD).unwrap();
        let o = run_in(d, &args);
        assert_eq!(code(&o), Some(expected), "{}", stderr(&o));
        let page = std::fs::read_to_string(d.join("r.html")).unwrap();
        assert!(page.trim_end().ends_with("</html>"), "a whole page");
        assert_no_temporaries(d);
    }
}

/// `digitize --out` keeps an existing file when the recording has a bad line (exit 2,
/// after many points were computed) or the calibration cannot be read.
#[test]
fn digitize_out_is_untouched_by_a_failed_run() {
    let dir = setup();
    let d = dir.path();
    let files = old_files(d, &["pts.csv", "broken.json"]);
    let o = run_in(
        d,
        &[
            "digitize",
            "--calibration",
            "cal.json",
            "bad.csv",
            "--out",
            "pts.csv",
        ],
    );
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("bad.csv:52"), "{}", stderr(&o));
    let o = run_in(
        d,
        &[
            "digitize",
            "--calibration",
            "broken.json",
            "rec.csv",
            "--out",
            "pts.csv",
        ],
    );
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert_untouched(&files[..1], "digitize");
    assert_no_temporaries(d);
    let o = run_in(
        d,
        &[
            "digitize",
            "--calibration",
            "cal.json",
            "rec.csv",
            "--out",
            "pts.csv",
        ],
    );
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    let pts = std::fs::read_to_string(d.join("pts.csv")).unwrap();
    assert_eq!(pts.lines().count(), 301);
}

/// `simulate` puts `--out` and `--truth` in place together: when the truth cannot be
/// written, the recording is not replaced either.
#[test]
fn simulate_writes_out_and_truth_together() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let files = old_files(d, &["sim.csv"]);
    let o = run_in(
        d,
        &[
            "simulate",
            "--poses",
            "100",
            "--out",
            "sim.csv",
            "--truth",
            "no-such-dir/truth.json",
        ],
    );
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no-such-dir/truth.json"),
        "{}",
        stderr(&o)
    );
    assert_untouched(&files, "simulate");
    let o = run_in(d, &["simulate", "--rate", "0", "--out", "sim.csv"]);
    assert_ne!(code(&o), Some(0));
    assert_untouched(&files, "simulate --rate 0");
    assert_no_temporaries(d);
    let o = run_in(
        d,
        &[
            "simulate", "--poses", "100", "--out", "sim.csv", "--truth", "t.json",
        ],
    );
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("t.json")).unwrap()).unwrap();
    assert!(truth["tip"].is_array());
    assert_eq!(
        std::fs::read_to_string(d.join("sim.csv"))
            .unwrap()
            .lines()
            .count(),
        101
    );
}

/// A port nothing listens on.
fn closed_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// `record` and `calibrate --live` against a server that never answers (exit 2): the
/// recording, `--out`, `--residuals` and `--report` keep their bytes.
#[test]
fn a_live_run_that_records_nothing_leaves_every_file_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let files = old_files(d, &["rec.csv", "cal.json", "res.csv", "r.html"]);
    let url = format!("igtl://127.0.0.1:{}/StylusToTracker", closed_port());
    let o = run_in(
        d,
        &["record", &url, "--out", "rec.csv", "--connect-timeout", "1"],
    );
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert_untouched(&files, "record");
    let o = run_in(
        d,
        &[
            "calibrate",
            "--live",
            &url,
            "--record",
            "rec.csv",
            "--out",
            "cal.json",
            "--residuals",
            "res.csv",
            "--report",
            "r.html",
            "--connect-timeout",
            "1",
        ],
    );
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert_untouched(&files, "calibrate --live");
    assert_no_temporaries(d);
}

/// A symbolic link to an output keeps pointing at the file, which is replaced; a
/// destination that is not a regular file (`/dev/null`) is written directly.
#[test]
fn links_and_devices_are_written_through() {
    let dir = setup();
    let d = dir.path();
    std::fs::create_dir(d.join("real")).unwrap();
    std::fs::write(d.join("real/cal.json"), OLD).unwrap();
    std::os::unix::fs::symlink("real/cal.json", d.join("link.json")).unwrap();
    let o = run_in(d, &["calibrate", "rec.csv", "--out", "link.json"]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(d.join("link.json"))
        .unwrap()
        .file_type()
        .is_symlink());
    let text = std::fs::read_to_string(d.join("real/cal.json")).unwrap();
    assert!(text.contains("\"tip\""));
    assert_no_temporaries(d);
    assert_no_temporaries(&d.join("real"));
    let o = run_in(
        d,
        &[
            "calibrate",
            "rec.csv",
            "--residuals",
            "/dev/null",
            "--out",
            "/dev/null",
            "--out-format",
            "json",
        ],
    );
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
}
