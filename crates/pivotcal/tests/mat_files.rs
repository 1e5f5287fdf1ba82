//! MATLAB MAT-files end to end: poses simulated with a known tip are saved by scipy's
//! `savemat` (tests/peers/make_mat_fixtures.py) in every layout pivotcal reads, and
//! `pivotcal calibrate FILE --json` must give that tip. Needs python3 with numpy and
//! scipy (installed by .ci/run); without them the test prints a notice and skips, except
//! on CI.
mod common;

use common::{ok_json, peer_missing, run, run_bounded};
use nalgebra::Vector3;
use pivotcal_core::{Simulation, Tracker};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

fn have_scipy() -> bool {
    common::have_python("numpy, scipy.io, scipy.spatial")
}

/// Simulates 200 poses and writes the MAT-files into `dir`; returns the true tip.
fn fixtures(dir: &Path) -> Vector3<f64> {
    let rec = Simulation {
        poses: 200,
        seed: 21,
        ..Default::default()
    }
    .generate::<Tracker>();
    let text: String = rec
        .poses
        .iter()
        .map(|p| {
            let m = p.to_row_major_4x4();
            m.iter()
                .map(|v| format!("{v:.17e}"))
                .collect::<Vec<_>>()
                .join(" ")
                + "\n"
        })
        .collect();
    let poses = dir.join("poses.txt");
    std::fs::write(&poses, text).unwrap();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/peers/make_mat_fixtures.py"
    );
    let mut cmd = Command::new("python3");
    cmd.arg(script).arg(&poses).arg(dir);
    let o = run_bounded(cmd, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    rec.tip.coords
}

fn tip_error(j: &serde_json::Value, truth: &Vector3<f64>) -> f64 {
    (Vector3::from_fn(|k, _| j["tip"][k].as_f64().unwrap()) - truth).norm()
}

#[test]
fn mat_files_in_every_layout_give_the_known_tip() {
    if !have_scipy() && peer_missing("python3 with numpy and scipy") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let truth = fixtures(dir.path());
    let f = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let cases: &[(&str, &[&str], usize)] = &[
        ("pages_4x4xn_v5.mat", &[], 200),
        ("pages_4x4xn_v7.mat", &[], 200),
        ("pages_3x4xn.mat", &[], 200),
        ("stacked_4n.mat", &[], 199),
        ("stacked_3n.mat", &[], 200),
        ("rows16_row.mat", &[], 200),
        ("rows16_col.mat", &[], 200),
        ("rows7_wxyz.mat", &["--columns", "x,y,z,qw,qx,qy,qz"], 200),
        ("rows7_xyzw.mat", &["--columns", "x,y,z,qx,qy,qz,qw"], 200),
        ("several.mat", &["--variable", "stylus"], 200),
    ];
    for (name, extra, used) in cases {
        let file = f(name);
        let mut args = vec!["calibrate", file.as_str(), "--json"];
        args.extend_from_slice(extra);
        let j = ok_json(&run(&args));
        assert_eq!(j["poses_used"], *used, "{name}");
        assert!(
            j["input"].as_str().unwrap().contains("MAT-file"),
            "{}",
            j["input"]
        );
        let e = tip_error(&j, &truth);
        assert!(e < 0.2, "{name}: tip off the truth by {e}");
    }
    // The NaN pose of stacked_4n.mat (index 5) is skipped and counted.
    let j = ok_json(&run(&["calibrate", &f("stacked_4n.mat"), "--json"]));
    assert_eq!(j["outliers"], serde_json::json!([5]), "{}", j["skipped"]);
    assert_eq!(j["skipped"]["occluded (empty cells)"], 1);

    // Refusals, each naming the file and what to do.
    let refused = |args: &[&str], words: &[&str]| {
        let o = run(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for w in words {
            assert!(err.contains(w), "{args:?}: no {w:?} in {err}");
        }
    };
    refused(
        &["calibrate", &f("rows7_wxyz.mat")],
        &[
            "rows7_wxyz.mat",
            "column order",
            "--columns x,y,z,qw,qx,qy,qz",
        ],
    );
    refused(
        &["calibrate", &f("several.mat")],
        &[
            "several variables",
            "stylus (4x4x200",
            "reference (4x4x200",
            "--variable",
        ],
    );
    refused(
        &["calibrate", &f("several.mat"), "--variable", "rate"],
        &["\"rate\" holds no poses", "--variable"],
    );
    refused(
        &["calibrate", &f("several.mat"), "--variable", "wand"],
        &["no numeric variable \"wand\"", "stylus", "rate (1x1)"],
    );
    refused(
        &[
            "calibrate",
            &f("pages_4x4xn_v7.mat"),
            "--columns",
            "x,y,z,qw,qx,qy,qz",
        ],
        &["n x 7 rows only"],
    );
    // A v7.3 file (HDF5 after a 512-byte MATLAB header) is refused with the way out.
    let mut v73 = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 HDF5 schema 1.00 .".to_vec();
    v73.resize(512, b' ');
    v73.extend_from_slice(b"\x89HDF\r\n\x1a\n");
    v73.resize(2048, 0);
    let p = dir.path().join("big.mat");
    std::fs::write(&p, v73).unwrap();
    refused(
        &["calibrate", p.to_str().unwrap()],
        &["big.mat", "v7.3", "-v7"],
    );
    refused(
        &["calibrate", &f("pages_4x4xn_v7.mat"), "--tool", "Stylus"],
        &["no tool \"Stylus\"", "tools present: none"],
    );
    // A file cut off in its variable.
    let whole = std::fs::read(f("pages_4x4xn_v7.mat")).unwrap();
    let cut = dir.path().join("cut.mat");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    refused(
        &["calibrate", cut.to_str().unwrap()],
        &["cut.mat", "cut off"],
    );
    // --variable on a text file.
    let csv = dir.path().join("t.csv");
    std::fs::write(&csv, "x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\n").unwrap();
    refused(
        &["calibrate", csv.to_str().unwrap(), "--variable", "T"],
        &["variables apply to MAT-files"],
    );
}
