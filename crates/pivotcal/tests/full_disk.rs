//! A disk that fills up while recording, through the binary: `record` and
//! `calibrate --live --record` stop with a clear error naming the file, and the file
//! ends on a whole row, so it reads back with `calibrate` (to the exact tip of the
//! noise-free poses served). A small tmpfs gives the real "No space left on device"
//! (mounting needs root: CI runs as root; elsewhere the test is skipped with a notice,
//! and fails under CI=true); a file size limit (`ulimit -f`) gives a write error at a
//! byte count that falls inside a row, without root.

mod common;

use common::*;
use pivotcal_live::testing::{pivoting_poses, serve_vrpn, VrpnScript};
use pivotcal_live::vrpn::Mode;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

const REPORTS: usize = 3000;

/// A fake VRPN server (TCP) streaming `REPORTS` noise-free pivoting poses; its port.
fn server() -> (u16, std::thread::JoinHandle<Result<usize, String>>) {
    let reports: Vec<_> = vrpn_reports(&pivoting_poses(REPORTS, TIP, PIVOT), 1.5e9, 0.01);
    serve_vrpn(
        Mode::TcpOnly,
        VrpnScript {
            tracker: "Tracker0".into(),
            reports,
            per_datagram: 5,
            decoys: false,
            cut_after: None,
        },
    )
}

/// The two ways of recording, into `file`, from the server at `port`.
fn recorders(port: u16, file: &Path) -> [Vec<String>; 2] {
    let url = format!("vrpn+tcp://Tracker0@127.0.0.1:{port}");
    let file = file.to_string_lossy().into_owned();
    let n = REPORTS.to_string();
    let common = ["--max-reconnects", "0"].map(String::from);
    let mut record: Vec<String> = ["record", &url, "--poses", &n, "--out", &file]
        .map(String::from)
        .to_vec();
    record.extend(common.clone());
    let mut live: Vec<String> = [
        "calibrate",
        "--live",
        &url,
        "--poses",
        &n,
        "--record",
        &file,
    ]
    .map(String::from)
    .to_vec();
    live.extend(common);
    [record, live]
}

/// The file ends on a whole row, every row has the eight numbers, and `calibrate`
/// reads it back to the served tip and pivot.
fn assert_reads_back(file: &Path, what: &str) {
    let text = std::fs::read_to_string(file).unwrap();
    assert!(text.ends_with('\n'), "{what}: the file ends in half a row");
    let rows = read_rows(file);
    assert!(rows.len() >= 50, "{what}: only {} rows", rows.len());
    assert!(rows.len() < REPORTS, "{what}: the disk never filled");
    let mut cmd = pivotcal();
    cmd.arg("calibrate").arg(file).arg("--json");
    let out = run_bounded(cmd, Duration::from_secs(60));
    assert!(
        out.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["poses_total"].as_u64(), Some(rows.len() as u64), "{what}");
    for k in 0..3 {
        let tip = v["tip"][k].as_f64().unwrap();
        let pivot = v["pivot"][k].as_f64().unwrap();
        assert!(
            (tip - TIP[k]).abs() < 1e-6,
            "{what}: tip {tip} vs {}",
            TIP[k]
        );
        assert!((pivot - PIVOT[k]).abs() < 1e-6, "{what}: pivot {pivot}");
    }
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A tmpfs of 64 KiB mounted on a temporary directory, unmounted when dropped.
struct SmallDisk {
    dir: tempfile::TempDir,
}

impl SmallDisk {
    fn mount() -> Option<SmallDisk> {
        let dir = tempfile::tempdir().unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
            .arg(dir.path())
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        ok.then_some(SmallDisk { dir })
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

#[test]
fn a_full_disk_ends_the_recording_on_a_whole_row() {
    let Some(disk) = SmallDisk::mount() else {
        assert!(peer_missing(
            "root, to mount a 64 KiB tmpfs (mount -t tmpfs -o size=64k)"
        ));
        return;
    };
    for (k, what) in ["record", "calibrate --live --record"].iter().enumerate() {
        let file = disk.path(&format!("rec{k}.csv"));
        let (port, server) = server();
        let mut cmd = pivotcal();
        cmd.args(&recorders(port, &file)[k]);
        let out = run_bounded(cmd, Duration::from_secs(60));
        let _ = server.join();
        assert_eq!(out.status.code(), Some(2), "{what}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains("No space left on device"), "{what}: {err}");
        assert!(err.contains(&*file.to_string_lossy()), "{what}: {err}");
        assert!(err.contains("last whole row"), "{what}: {err}");
        assert_reads_back(&file, what);
        std::fs::remove_file(&file).unwrap();
    }
}

#[test]
fn a_write_error_inside_a_row_is_cut_back_to_the_last_whole_row() {
    let dir = tempfile::tempdir().unwrap();
    for (k, what) in ["record", "calibrate --live --record"].iter().enumerate() {
        let file = dir.path().join(format!("rec{k}.csv"));
        let (port, server) = server();
        // A file size limit of 20 480 bytes (40 blocks of 512; the shell's SIGXFSZ
        // ignored, so that writing past it is an error, not a kill).
        let mut cmd = Command::new("sh");
        cmd.arg("-c")
            .arg("trap '' XFSZ; ulimit -f 40 && exec \"$0\" \"$@\"")
            .arg(env!("CARGO_BIN_EXE_pivotcal"))
            .args(&recorders(port, &file)[k]);
        let out = run_bounded(cmd, Duration::from_secs(60));
        let _ = server.join();
        assert_eq!(out.status.code(), Some(2), "{what}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains("File too large"), "{what}: {err}");
        assert!(err.contains(&*file.to_string_lossy()), "{what}: {err}");
        assert!(err.contains("last whole row"), "{what}: {err}");
        let len = std::fs::metadata(&file).unwrap().len();
        assert!(len <= 20_480, "{what}: {len} bytes");
        assert_reads_back(&file, what);
    }
}
