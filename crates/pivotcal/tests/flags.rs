//! Options of `--help` that had no test of their own, each checked against a truth that
//! does not come from the code under test: the simulation's list of slipped poses, the
//! identity of weighted and plain least squares under equal weights, the parameters a
//! phantom simulation was asked for.

mod live_common;

use live_common::{run, simulate};
use serde_json::Value;
use std::path::Path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(args: &[&str]) -> Value {
    let o = run(args);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn indices(v: &Value) -> Vec<u64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect()
}

/// `--threshold X`: the poses farther than X from the pivot are the outliers. Slips are
/// 2-20 mm and the noise 0.2 mm, so with X = 1 the rejected poses are exactly the
/// simulation's slipped ones; with X above every slip, none is rejected and the answer
/// is the plain one.
#[test]
fn threshold_rejects_exactly_the_poses_beyond_it() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(
        dir.path(),
        "slips",
        &["--poses", "300", "--outliers", "0.2", "--seed", "4"],
    );
    let slipped = indices(&truth["slipped"]);
    assert!(slipped.len() > 30);
    for robust in ["ransac", "irls"] {
        let j = json(&[
            "calibrate",
            s(&csv),
            "--json",
            "--robust",
            robust,
            "--threshold",
            "1",
        ]);
        assert_eq!(indices(&j["outliers"]), slipped, "--robust {robust}");
        let tip = (0..3)
            .map(|k| (j["tip"][k].as_f64().unwrap() - truth["tip"][k].as_f64().unwrap()).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(tip < 0.3, "--robust {robust}: tip off by {tip}");
    }
    let plain = json(&["calibrate", s(&csv), "--json", "--robust", "none"]);
    let wide = json(&[
        "calibrate",
        s(&csv),
        "--json",
        "--robust",
        "ransac",
        "--threshold",
        "100",
    ]);
    assert_eq!(indices(&wide["outliers"]), Vec::<u64>::new());
    for k in 0..3 {
        let (a, b) = (
            wide["tip"][k].as_f64().unwrap(),
            plain["tip"][k].as_f64().unwrap(),
        );
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
}

/// `--robust sigma3` (PLUS's rule) through the command: it finds the slips without a
/// threshold, and says which rule it used.
#[test]
fn sigma3_finds_the_slips() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(
        dir.path(),
        "slips",
        &["--poses", "400", "--outliers", "0.1", "--seed", "8"],
    );
    let j = json(&["calibrate", s(&csv), "--json", "--robust", "sigma3"]);
    assert_eq!(j["robust"], "sigma3");
    let out = indices(&j["outliers"]);
    for k in indices(&truth["slipped"]) {
        assert!(out.contains(&k), "slipped pose {k} kept: {out:?}");
    }
    // Clean poses rejected at most at the rule's own rate (3 sigma of a 3D distance).
    assert!(
        out.len() <= truth["slipped"].as_array().unwrap().len() + 8,
        "{out:?}"
    );
}

/// `--seed`: the same seed gives the same answer, byte for byte.
#[test]
fn seed_makes_the_random_methods_repeatable() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(
        dir.path(),
        "slips",
        &["--poses", "300", "--outliers", "0.3", "--seed", "5"],
    );
    for robust in ["ransac", "auto"] {
        let a = run(&[
            "calibrate",
            s(&csv),
            "--json",
            "--robust",
            robust,
            "--seed",
            "17",
        ]);
        let b = run(&[
            "calibrate",
            s(&csv),
            "--json",
            "--robust",
            robust,
            "--seed",
            "17",
        ]);
        assert_eq!(a.status.code(), Some(0));
        assert_eq!(a.stdout, b.stdout, "--robust {robust}");
    }
}

/// `--trans-noise` and `--rot-noise` for `--method weighted`: with no rotation noise (1e-9 deg)
/// every pose has the same weight, so the answer is plain least squares exactly; with
/// a large rotation noise the weights differ and so does the answer.
#[test]
fn given_noise_sets_the_weights_of_weighted() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(
        dir.path(),
        "rec",
        &[
            "--poses",
            "300",
            "--rot-noise",
            "0.2",
            "--cone",
            "40",
            "--seed",
            "6",
        ],
    );
    let plain = json(&["calibrate", s(&csv), "--json", "--robust", "none"]);
    let tip = |j: &Value| [0, 1, 2].map(|k| j["tip"][k].as_f64().unwrap());
    let equal = json(&[
        "calibrate",
        s(&csv),
        "--json",
        "--method",
        "weighted",
        "--robust",
        "none",
        "--trans-noise",
        "0.2",
        "--rot-noise",
        "1e-9",
    ]);
    let (a, b) = (tip(&equal), tip(&plain));
    for k in 0..3 {
        assert!(
            (a[k] - b[k]).abs() < 1e-6,
            "equal weights: {a:?} vs plain {b:?}"
        );
    }
    let weighted = json(&[
        "calibrate",
        s(&csv),
        "--json",
        "--method",
        "weighted",
        "--robust",
        "none",
        "--trans-noise",
        "0.01",
        "--rot-noise",
        "0.5",
    ]);
    let c = tip(&weighted);
    let d = (0..3).map(|k| (c[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    assert!(
        d > 1e-4,
        "weights that differ change the answer: {c:?} vs {b:?}"
    );
}

/// `simulate --divots` with `--divot-spacing`, `--dwell`, `--transit`, `--stationary`:
/// the truth and the recording are what was asked for.
#[test]
fn phantom_simulation_follows_its_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(
        dir.path(),
        "phantom",
        &[
            "--divots",
            "4",
            "--divot-spacing",
            "35",
            "--dwell",
            "60",
            "--transit",
            "25",
            "--stationary",
            "40",
            "--sweep",
            "30",
        ],
    );
    let segs = truth["segments"].as_array().unwrap();
    assert_eq!(segs.len(), 4);
    let first = |k: usize| segs[k]["first"].as_u64().unwrap();
    let last = |k: usize| segs[k]["last"].as_u64().unwrap();
    assert!(
        first(0) >= 40,
        "held still 40 frames before the first divot"
    );
    for k in 0..4 {
        assert_eq!(last(k) - first(k) + 1, 60, "dwell of divot {k}");
        if k > 0 {
            assert_eq!(first(k) - last(k - 1) - 1, 25, "transit before divot {k}");
        }
    }
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count() as u64 - 1;
    assert_eq!(rows, truth["poses"].as_u64().unwrap());
    assert!(
        rows - (last(3) + 1) >= 40,
        "held still 40 frames after the last"
    );
    for d in truth["pivot_distances"].as_array().unwrap() {
        let (from, to) = (d["from"].as_u64().unwrap(), d["to"].as_u64().unwrap());
        if to == from + 1 {
            assert!((d["distance"].as_f64().unwrap() - 35.0).abs() < 1e-9, "{d}");
        }
    }
    // The command finds those divots and distances.
    let j = json(&["calibrate", s(&csv), "--json", "--multi-pivot"]);
    assert_eq!(j["pivots"].as_array().unwrap().len(), 4);
}
