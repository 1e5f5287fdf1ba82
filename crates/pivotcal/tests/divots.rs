//! Phantom registrations through the binary: `pivotcal simulate --divots` makes a stylus
//! visit eight divots 40-50 mm apart on a phantom whose tracked reference drifts 100 mm
//! and jitters, sweeping it through 35-45 degrees in each, with transits between them
//! and still frames at both ends; the truth lists the divots. `calibrate --multi-pivot
//! --reference` must find every divot, the tip and every divot-to-divot distance within
//! 1 mm; without `--multi-pivot` the answer must never be a confident single pivot.

mod common;

use common::{ok_json, run, run_json, s, simulate};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn vec3(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("an array");
    [0, 1, 2].map(|i| a[i].as_f64().expect("a number"))
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// A simulated phantom registration and its truth.
fn phantom(dir: &Path, seed: u64, jitter: &str) -> (PathBuf, Value) {
    let csv = dir.join(format!("phantom{seed}.csv"));
    let truth = dir.join(format!("phantom{seed}.json"));
    let seed = seed.to_string();
    let args = [
        "simulate",
        "--divots",
        "8",
        "--reference-motion",
        "100,20",
        "--reference-jitter",
        jitter,
        "--seed",
        &seed,
        "--out",
        csv.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ];
    let o = run(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    (csv, t)
}

/// Squared Mahalanobis distance of `d` under the 3x3 covariance `c`.
fn mahalanobis2(d: [f64; 3], c: &Value) -> f64 {
    let m: Vec<[f64; 3]> = c.as_array().unwrap().iter().map(vec3).collect();
    let m = nalgebra::Matrix3::from_fn(|r, k| m[r][k]);
    let d = nalgebra::Vector3::from(d);
    let inv = m.try_inverse().expect("a covariance");
    d.dot(&(inv * d))
}

#[test]
fn simulate_writes_the_divots_distances_and_visits() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, t) = phantom(dir.path(), 3, "1");
    let pivots: Vec<[f64; 3]> = t["pivots"].as_array().unwrap().iter().map(vec3).collect();
    assert_eq!(pivots.len(), 8);
    assert_eq!(t["frame"], "Reference");
    let d = t["pivot_distances"].as_array().unwrap();
    assert_eq!(d.len(), 28);
    // Each divot 40-50 mm from the next, none closer than 40 to another.
    for k in 0..7 {
        let s = dist(pivots[k], pivots[k + 1]);
        assert!(
            (39.9..=50.1).contains(&s),
            "divots {k}, {} {s} apart",
            k + 1
        );
    }
    for e in d {
        assert!(e["distance"].as_f64().unwrap() >= 39.9, "{e}");
    }
    // 50 still frames, then a transit, then 80-100 frames in each divot.
    let visits = t["segments"].as_array().unwrap();
    assert!(visits[0]["first"].as_u64().unwrap() >= 60);
    for v in visits {
        let n = v["last"].as_u64().unwrap() - v["first"].as_u64().unwrap() + 1;
        assert!((80..=100).contains(&n), "{v}");
    }
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
    assert_eq!(rows as u64, t["poses"].as_u64().unwrap());
    let last = visits.last().unwrap()["last"].as_u64().unwrap();
    assert!(rows as u64 >= last + 60);
}

#[test]
fn multi_pivot_finds_every_divot_the_tip_and_the_distances() {
    let dir = tempfile::tempdir().unwrap();
    // Reference jitter 1 and 1.5 mm per coordinate (1.7 and 2.6 mm in 3D).
    for (seed, jitter) in [(1, "1"), (2, "1"), (3, "1"), (4, "1.5"), (8, "1.5")] {
        let (csv, t) = phantom(dir.path(), seed, jitter);
        let j = ok_json(&run(&[
            "calibrate",
            csv.to_str().unwrap(),
            "--reference",
            "reference",
            "--multi-pivot",
            "--json",
        ]));
        let pivots: Vec<[f64; 3]> = j["pivots"].as_array().unwrap().iter().map(vec3).collect();
        let truth: Vec<[f64; 3]> = t["pivots"].as_array().unwrap().iter().map(vec3).collect();
        assert_eq!(pivots.len(), 8, "seed {seed}: {}", j["segments"]);
        let e = dist(vec3(&j["tip"]), vec3(&t["tip"]));
        assert!(e < 1.0, "seed {seed}: tip {e} mm off");
        for (k, (p, q)) in pivots.iter().zip(&truth).enumerate() {
            assert!(
                dist(*p, *q) < 1.5,
                "seed {seed}: divot {k} {p:?}, truth {q:?}"
            );
        }
        let got = j["pivot_distances"].as_array().unwrap();
        let want = t["pivot_distances"].as_array().unwrap();
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert_eq!((&g["from"], &g["to"]), (&w["from"], &w["to"]));
            let err = g["distance"].as_f64().unwrap() - w["distance"].as_f64().unwrap();
            let sd = g["distance_sd"].as_f64().unwrap();
            assert!(err.abs() < 1.0, "seed {seed}: {g} vs {w}");
            assert!(
                err.abs() < 5.0 * sd,
                "seed {seed}: {g} off by {err}, sd {sd}"
            );
        }
        assert_eq!(j["pivot_covariances"].as_array().unwrap().len(), 8);
        // Each segment lies in the divot's resting frames, give or take the lift-off.
        let visits = t["segments"].as_array().unwrap();
        for s in j["segments"].as_array().unwrap() {
            let v = &visits[s["pivot"].as_u64().unwrap() as usize];
            let (a, b) = (s["first"].as_i64().unwrap(), s["last"].as_i64().unwrap());
            let (va, vb) = (v["first"].as_i64().unwrap(), v["last"].as_i64().unwrap());
            assert!(a >= va - 3 && b <= vb + 3, "seed {seed}: {s} vs {v}");
        }
        // The still frames at both ends carry no tip information: motion, not divots.
        let outliers: Vec<u64> = j["outliers"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        let n = t["poses"].as_u64().unwrap();
        for i in (0..50).chain(n - 50..n) {
            assert!(outliers.contains(&i), "seed {seed}: still pose {i} used");
        }
    }
}

/// Without `--multi-pivot`, whatever the estimator: a refusal (exit 3), or a warning
/// that names several divots and `--multi-pivot`, or an answer whose 99.9% ellipsoid
/// holds the truth.
#[test]
fn without_multi_pivot_no_confident_single_answer() {
    let dir = tempfile::tempdir().unwrap();
    let variants: [&[&str]; 10] = [
        &[],
        &["--robust", "none"],
        &["--robust", "ransac"],
        &["--robust", "irls"],
        &["--robust", "sigma3"],
        &["--method", "weighted"],
        &["--method", "corrected"],
        &["--method", "two-step"],
        &["--method", "sphere"],
        &["--trim"],
    ];
    for seed in [5, 6] {
        let (csv, t) = phantom(dir.path(), seed, "1");
        for extra in variants {
            let mut args = vec![
                "calibrate",
                csv.to_str().unwrap(),
                "--reference",
                "reference",
                "--json",
            ];
            args.extend(extra);
            let o = run(&args);
            let err = String::from_utf8_lossy(&o.stderr);
            match o.status.code() {
                Some(3) => continue,
                Some(0) => {}
                other => panic!("seed {seed} {extra:?}: exit {other:?}: {err}"),
            }
            let j: Value = serde_json::from_slice(&o.stdout).unwrap();
            let warned = j["warnings"]
                .as_array()
                .unwrap()
                .iter()
                .any(|w| w.as_str().unwrap().contains("several divots"));
            if warned {
                assert!(
                    err.contains("several divots") && err.contains("--multi-pivot"),
                    "seed {seed} {extra:?}: {err}"
                );
                continue;
            }
            let tip = vec3(&j["tip"]);
            let truth = vec3(&t["tip"]);
            let d = [tip[0] - truth[0], tip[1] - truth[1], tip[2] - truth[2]];
            let m2 = mahalanobis2(d, &j["tip_covariance"]);
            // chi-square(3) at 99.9%.
            assert!(
                m2 < 16.27,
                "seed {seed} {extra:?}: exit 0, no several-divots warning, and the truth \
                 outside the 99.9% ellipsoid (Mahalanobis^2 {m2}): {}",
                j["warnings"]
            );
        }
    }
    // The default refuses it, naming the cause and --multi-pivot, and not the
    // reference that was given.
    let (csv, _) = phantom(dir.path(), 5, "1");
    let o = run(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--reference",
        "reference",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("different divots in turn") && err.contains("--multi-pivot"),
        "{err}"
    );
    assert!(!err.contains("--reference"), "{err}");
}

/// A divot that moves (a phantom drifting in the tracker's frame, calibrated without
/// its reference) is not several divots: the default refuses it as a moved divot, and
/// the advice is the reference, not --multi-pivot.
#[test]
fn a_drifting_divot_is_not_called_several_divots() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("drift.csv");
    let o = run(&[
        "simulate",
        "--poses",
        "600",
        "--reference-motion",
        "30,5",
        "--seed",
        "4",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let o = run(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--tool",
        "stylus",
        "--json",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("the divot moved") && err.contains("drifted") && err.contains("--reference"),
        "{err}"
    );
    assert!(
        !err.contains("several divots") && !err.contains("--multi-pivot"),
        "{err}"
    );
    // With --robust none (the report's method as written) it is still answered, with
    // the large residuals warned about and no several divots.
    let j = ok_json(&run(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--tool",
        "stylus",
        "--robust",
        "none",
        "--json",
    ]));
    let w: Vec<&str> = j["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    assert!(w.iter().any(|w| w.starts_with("large residuals")), "{w:?}");
    assert!(!w.iter().any(|w| w.contains("several divots")), "{w:?}");
}

/// A phantom without a reference (its frame is the tracker's) sits about a metre in
/// front of the tracker, as a real one does: its registration is found with every
/// divot and no warning that the poses look inverted (which a phantom at the tracker's
/// origin drew, the tip then being farther from the tool origin than the pivots from
/// the tracker's).
#[test]
fn a_phantom_without_a_reference_is_not_taken_for_inverted_poses() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("plain.csv");
    let truth = dir.path().join("plain.json");
    let o = run(&[
        "simulate",
        "--divots",
        "4",
        "--seed",
        "3",
        "--out",
        csv.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    for p in t["pivots"].as_array().unwrap() {
        let d = dist(vec3(p), [0.0; 3]);
        assert!((500.0..2000.0).contains(&d), "a divot {d} from the tracker");
    }
    let j = ok_json(&run(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--multi-pivot",
        "--json",
    ]));
    assert_eq!(
        j["pivots"].as_array().unwrap().len(),
        4,
        "{}",
        j["segments"]
    );
    let warnings = j["warnings"].as_array().unwrap();
    assert!(
        warnings
            .iter()
            .all(|w| !w.as_str().unwrap().contains("inverted")),
        "{}",
        j["warnings"]
    );
}

/// A one-divot phantom recording (still holds at both ends, out of the divot) is one
/// divot: `--trim` cuts the holds and transits and finds the tip, and no warning speaks
/// of several divots (two holds with the tip at one point, the tool turned between
/// them, would look like a second divot to any fit; the simulation holds at two points).
#[test]
fn one_divot_with_still_ends_is_one_divot() {
    let dir = tempfile::tempdir().unwrap();
    for seed in 1..=4 {
        let csv = dir.path().join(format!("one{seed}.csv"));
        let truth = dir.path().join(format!("one{seed}.json"));
        let seed = seed.to_string();
        let o = run(&[
            "simulate",
            "--divots",
            "1",
            "--seed",
            &seed,
            "--out",
            csv.to_str().unwrap(),
            "--truth",
            truth.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let t: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
        let j = ok_json(&run(&[
            "calibrate",
            csv.to_str().unwrap(),
            "--trim",
            "--json",
        ]));
        let e = dist(vec3(&j["tip"]), vec3(&t["tip"]));
        assert!(e < 1.0, "seed {seed}: tip {e} off");
        let warnings = j["warnings"].as_array().unwrap();
        assert!(
            warnings
                .iter()
                .all(|w| !w.as_str().unwrap().contains("several divots")),
            "seed {seed}: {}",
            j["warnings"]
        );
    }
}

/// The human output of an eight-divot registration names every divot with its
/// coordinates (each within 1.5 mm of the simulation's truth) and gives the distances
/// as a matrix, rows and columns named by divot, each cell within 1 mm of the true
/// distance between the two divots it names.
#[test]
fn the_human_output_lists_every_divot_and_the_distance_matrix() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, t) = phantom(dir.path(), 2, "1");
    let o = run(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--reference",
        "reference",
        "--multi-pivot",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let truth: Vec<[f64; 3]> = t["pivots"].as_array().unwrap().iter().map(vec3).collect();
    let lines: Vec<&str> = text.lines().collect();
    for (k, q) in truth.iter().enumerate() {
        let name = format!("pivot {k}");
        let line = lines
            .iter()
            .find(|l| l.trim_start().starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("{name} not listed:\n{text}"));
        let v: Vec<f64> = line.trim_start()[name.len()..]
            .split_whitespace()
            .take(3)
            .map(|x| x.parse().unwrap())
            .collect();
        let e = dist([v[0], v[1], v[2]], *q);
        assert!(e < 1.5, "{name} {v:?} is {e} mm from the truth {q:?}");
    }
    // The matrix: a header naming the columns 1..7, then rows 0..6, each holding the
    // distances to the divots after it.
    let head = lines
        .iter()
        .position(|l| l.starts_with("distances between pivots"))
        .unwrap_or_else(|| panic!("no distance matrix:\n{text}"));
    let columns: Vec<usize> = lines[head + 1]
        .split_whitespace()
        .map(|c| c.parse().unwrap())
        .collect();
    assert_eq!(columns, (1..8).collect::<Vec<_>>(), "{text}");
    let true_distance = |a: usize, b: usize| {
        t["pivot_distances"]
            .as_array()
            .unwrap()
            .iter()
            .find(|d| d["from"] == a && d["to"] == b)
            .unwrap()["distance"]
            .as_f64()
            .unwrap()
    };
    for from in 0..7 {
        let cells: Vec<&str> = lines[head + 2 + from].split_whitespace().collect();
        assert_eq!(cells[0], from.to_string(), "row {from}: {text}");
        assert_eq!(
            cells.len(),
            1 + 7 - from,
            "row {from}: {}",
            lines[head + 2 + from]
        );
        for (to, cell) in (from + 1..8).zip(&cells[1..]) {
            let d: f64 = cell.parse().unwrap();
            let want = true_distance(from, to);
            assert!(
                (d - want).abs() < 1.0,
                "pivot {from} to {to}: {d}, truth {want}"
            );
        }
    }
    assert!(
        text.contains("their 95% intervals"),
        "the intervals' matrix: {text}"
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
    let j = run_json(&["calibrate", s(&csv), "--json", "--multi-pivot"]);
    assert_eq!(j["pivots"].as_array().unwrap().len(), 4);
}
