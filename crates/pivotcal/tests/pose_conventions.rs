//! Poses in the other conventions, through the binary: inverted poses (tracker in tool)
//! and a wrong quaternion order are named with the way out, and `--invert` reads them,
//! from files and live. Ground truth comes from `pivotcal simulate` (its truth file).

mod common;

use common::{ok, ok_json, pivotcal, rows, run, run_bounded, s, simulate, stderr, stdout};
use serde_json::Value;
use std::path::Path;
use std::time::Duration;

fn vec3(v: &Value) -> [f64; 3] {
    std::array::from_fn(|k| v[k].as_f64().unwrap())
}

fn numbers(text: &str) -> Vec<f64> {
    text.split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect()
}

// ------------------------------------------------------- inverted poses, quaternions

/// Rotation matrix of a unit quaternion `[w, x, y, z]` (the textbook formula).
fn rot(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [w, x, y, z] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// The recording with every pose inverted (`TrackerToTool`), as 3x4 matrix columns.
fn write_inverted(from: &Path, to: &Path) {
    let mut text = String::from("time,m00,m01,m02,m03,m10,m11,m12,m13,m20,m21,m22,m23\n");
    for r in rows(from) {
        let m = rot([r[4], r[5], r[6], r[7]]);
        let t = [r[1], r[2], r[3]];
        let mut row = vec![r[0]];
        // Inverse: R^T, -R^T t; row i of R^T is column i of R.
        for (i, _) in t.iter().enumerate() {
            let col = [m[0][i], m[1][i], m[2][i]];
            let back: f64 = col.iter().zip(&t).map(|(a, b)| a * b).sum();
            row.extend([col[0], col[1], col[2], -back]);
        }
        let cells: Vec<String> = row.iter().map(|v| v.to_string()).collect();
        text += &(cells.join(",") + "\n");
    }
    std::fs::write(to, text).unwrap();
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

fn warnings(j: &Value) -> Vec<String> {
    j["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn inverted_poses_are_named_and_read_with_invert() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(dir.path(), "rec", &["--poses", "300", "--seed", "11"]);
    let inv = dir.path().join("inverted.csv");
    write_inverted(&csv, &inv);
    // As read: it fits, with tip and pivot swapped, and says so.
    let j = ok_json(&run(&["calibrate", s(&inv), "--json"]));
    assert!(
        dist(vec3(&j["tip"]), vec3(&truth["pivot"])) < 1.0,
        "{}",
        j["tip"]
    );
    let w = warnings(&j);
    assert!(
        w.iter()
            .any(|w| w.starts_with("the poses look inverted (TrackerToTool)")),
        "{w:?}"
    );
    let text = stderr(&run(&["calibrate", s(&inv)])) + &ok(&run(&["calibrate", s(&inv)]));
    assert!(
        text.contains("(read them inverted with --invert)"),
        "{text}"
    );
    // With --invert: the truth, and no such warning.
    let j = ok_json(&run(&["calibrate", s(&inv), "--invert", "--json"]));
    assert!(
        dist(vec3(&j["tip"]), vec3(&truth["tip"])) < 0.15,
        "{}",
        j["tip"]
    );
    assert!(dist(vec3(&j["pivot"]), vec3(&truth["pivot"])) < 0.15);
    assert!(
        !warnings(&j).iter().any(|w| w.contains("inverted")),
        "{:?}",
        warnings(&j)
    );
    // A recording the right way round is not accused; --invert on it is undone.
    let j = ok_json(&run(&["calibrate", s(&csv), "--json"]));
    assert!(!warnings(&j).iter().any(|w| w.contains("inverted")));
    let o = run(&["calibrate", s(&csv), "--invert"]);
    assert!(
        ok(&o).contains("(they were read with --invert: leave it out)"),
        "{}",
        stdout(&o)
    );
    // digitize reads with --invert too: the tip positions are the divot.
    let cal = dir.path().join("cal.json");
    ok(&run(&["calibrate", s(&inv), "--invert", "--out", s(&cal)]));
    let mean = ok(&run(&[
        "digitize",
        "--calibration",
        s(&cal),
        "--invert",
        "--mean",
        s(&inv),
    ]));
    let p = numbers(mean.lines().next().unwrap());
    assert!(
        dist([p[0], p[1], p[2]], vec3(&truth["pivot"])) < 0.1,
        "{mean}"
    );
}

#[test]
fn live_poses_are_inverted_with_invert() {
    use pivotcal_live::testing::{pivoting_poses, serve_vrpn, VrpnScript};
    use pivotcal_live::vrpn::wire::PosQuat;
    use pivotcal_live::vrpn::Mode;
    let (tip, pivot) = ([0.0, 0.0, 0.18], [1.2, -0.4, 2.1]);
    let reports: Vec<(f64, PosQuat)> = pivoting_poses(300, tip, pivot)
        .iter()
        .enumerate()
        .map(|(i, p)| (i as f64 * 0.01, PosQuat::from_pose(0, &p.inverted())))
        .collect();
    for invert in [false, true] {
        let script = VrpnScript {
            tracker: "Tracker0".into(),
            reports: reports.clone(),
            per_datagram: 4,
            decoys: false,
            cut_after: None,
        };
        let (port, server) = serve_vrpn(Mode::TcpOnly, script);
        let mut cmd = pivotcal();
        cmd.args([
            "calibrate",
            "--live",
            &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
            "--poses",
            "300",
            "--json",
            "--max-reconnects",
            "0",
        ]);
        if invert {
            cmd.arg("--invert");
        }
        let o = run_bounded(cmd, Duration::from_secs(30));
        let _ = server.join();
        let j = ok_json(&o);
        if invert {
            assert!(dist(vec3(&j["tip"]), tip) < 1e-6, "{}", j["tip"]);
            assert!(dist(vec3(&j["pivot"]), pivot) < 1e-6, "{}", j["pivot"]);
        } else {
            assert!(dist(vec3(&j["tip"]), pivot) < 1e-6, "{}", j["tip"]);
            assert!(
                warnings(&j).iter().any(|w| w.contains("look inverted")),
                "{:?}",
                warnings(&j)
            );
        }
    }
}

/// The rows with quaternion components written in another order, headerless.
fn write_reordered(from: &Path, to: &Path, order: [usize; 4]) {
    let mut text = String::new();
    for r in rows(from) {
        let q = [r[4], r[5], r[6], r[7]];
        text += &format!(
            "{},{},{},{},{},{},{},{}\n",
            r[0], r[1], r[2], r[3], q[order[0]], q[order[1]], q[order[2]], q[order[3]]
        );
    }
    std::fs::write(to, text).unwrap();
}

#[test]
fn a_wrong_quaternion_order_is_named_with_the_columns_that_fix_it() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(dir.path(), "rec", &["--poses", "300", "--seed", "12"]);
    // Scalar-first data (as the simulation writes it) read as scalar-last, and the
    // other way round.
    let first = dir.path().join("wxyz.csv");
    write_reordered(&csv, &first, [0, 1, 2, 3]);
    let last = dir.path().join("xyzw.csv");
    write_reordered(&csv, &last, [1, 2, 3, 0]);
    for (file, wrong, right, order) in [
        (
            &first,
            "time,x,y,z,qx,qy,qz,qw",
            "time,x,y,z,qw,qx,qy,qz",
            "w, x, y, z (scalar first)",
        ),
        (
            &last,
            "time,x,y,z,qw,qx,qy,qz",
            "time,x,y,z,qx,qy,qz,qw",
            "x, y, z, w (scalar last)",
        ),
    ] {
        let o = run(&["calibrate", s(file), "--columns", wrong]);
        let text = ok(&o);
        assert!(
            text.contains(&format!("the quaternions hold {order}")),
            "{text}"
        );
        assert!(text.contains(&format!("(--columns {right})")), "{text}");
        assert!(!text.contains("--invert"), "{text}");
        // The advice works.
        let j = ok_json(&run(&["calibrate", s(file), "--columns", right, "--json"]));
        assert!(dist(vec3(&j["tip"]), vec3(&truth["tip"])) < 0.15);
        assert!(warnings(&j).is_empty(), "{:?}", warnings(&j));
    }
    // Named by a header, the advice says where to rename them.
    let header = dir.path().join("header.csv");
    let body = std::fs::read_to_string(&first).unwrap();
    std::fs::write(&header, format!("time,x,y,z,qx,qy,qz,qw\n{body}")).unwrap();
    let text = ok(&run(&["calibrate", s(&header)]));
    assert!(
        text.contains("name the quaternion columns in the order the file holds them, w, x, y, z (scalar first) (in its header, or with --columns)"),
        "{text}"
    );
}

#[test]
fn inverted_poses_with_a_moving_reference_are_found_by_their_residuals() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("ref.csv");
    let truth = dir.path().join("ref.truth.json");
    ok(&run(&[
        "simulate",
        "--poses",
        "300",
        "--reference-motion",
        "100,20",
        "--seed",
        "13",
        "--out",
        s(&csv),
        "--truth",
        s(&truth),
    ]));
    let truth: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    // Invert both tools' poses: conjugate quaternion, translation -R^T t.
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let mut out = lines.next().unwrap().to_string() + "\n";
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        let mut row = vec![v[0]];
        for g in [1, 8] {
            let (t, q) = (
                [v[g], v[g + 1], v[g + 2]],
                [v[g + 3], v[g + 4], v[g + 5], v[g + 6]],
            );
            let m = rot(q);
            let back: Vec<f64> = (0..3)
                .map(|i| -(0..3).map(|k| m[k][i] * t[k]).sum::<f64>())
                .collect();
            row.extend(back);
            row.extend([q[0], -q[1], -q[2], -q[3]]);
        }
        let cells: Vec<String> = row.iter().map(|x| x.to_string()).collect();
        out += &(cells.join(",") + "\n");
    }
    let inv = dir.path().join("ref_inverted.csv");
    std::fs::write(&inv, out).unwrap();
    let text = ok(&run(&["calibrate", s(&inv), "--reference", "reference"]));
    assert!(
        text.contains("the poses are inverted (TrackerToTool)") && text.contains("(--invert)"),
        "{text}"
    );
    let j = ok_json(&run(&[
        "calibrate",
        s(&inv),
        "--reference",
        "reference",
        "--invert",
        "--json",
    ]));
    assert!(
        dist(vec3(&j["tip"]), vec3(&truth["tip"])) < 0.2,
        "{}",
        j["tip"]
    );
}
