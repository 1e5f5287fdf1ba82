//! `--robust` and `--method` through the binary, against simulations with a known tip.
mod common;

use common::{indices, run, run_json, simulated_rows};

fn s(p: &std::path::Path) -> &str {
    p.to_str().unwrap()
}

fn simulate(dir: &std::path::Path, name: &str, extra: &[&str]) -> (String, serde_json::Value) {
    let csv = dir.join(format!("{name}.csv"));
    let truth = dir.join(format!("{name}.json"));
    let mut args = vec!["simulate", "--truth", truth.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(&csv, &o.stdout).unwrap();
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    (csv.to_str().unwrap().to_string(), t)
}

fn tip_error(j: &serde_json::Value, truth: &serde_json::Value) -> f64 {
    (0..3)
        .map(|k| (j["tip"][k].as_f64().unwrap() - truth["tip"][k].as_f64().unwrap()).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn default_is_robust_and_keeps_every_clean_pose() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "clean", &["--poses", "300", "--seed", "4"]);
    let auto = run(&["calibrate", &csv, "--json"]);
    assert!(
        auto.status.success(),
        "{}",
        String::from_utf8_lossy(&auto.stderr)
    );
    let a: serde_json::Value = serde_json::from_slice(&auto.stdout).unwrap();
    assert_eq!(a["robust"], "auto");
    assert_eq!(a["outliers"].as_array().unwrap().len(), 0);
    let none = run(&["calibrate", &csv, "--json", "--robust", "none"]);
    let n: serde_json::Value = serde_json::from_slice(&none.stdout).unwrap();
    for k in 0..3 {
        assert!((a["tip"][k].as_f64().unwrap() - n["tip"][k].as_f64().unwrap()).abs() < 1e-9);
    }
}

#[test]
fn slips_are_rejected_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(
        dir.path(),
        "slips",
        &["--poses", "300", "--outliers", "0.3", "--seed", "8"],
    );
    for robust in ["auto", "ransac", "irls"] {
        let o = run(&["calibrate", &csv, "--json", "--robust", robust]);
        assert!(
            o.status.success(),
            "{robust}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert!(j["outliers"].as_array().unwrap().len() > 50, "{robust}");
        assert!(
            tip_error(&j, &truth) < 0.3,
            "{robust}: {}",
            tip_error(&j, &truth)
        );
    }
    let plain = run(&["calibrate", &csv, "--json", "--robust", "none"]);
    let p: serde_json::Value = serde_json::from_slice(&plain.stdout).unwrap();
    assert!(
        tip_error(&p, &truth) > 0.5,
        "slips should spoil the plain answer"
    );
    let human = run(&["calibrate", &csv]);
    let text = String::from_utf8_lossy(&human.stdout);
    assert!(text.contains("rejected as outliers"), "{text}");
}

#[test]
fn comparison_methods_run_and_weighted_finds_the_tip() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(
        dir.path(),
        "m",
        &["--poses", "400", "--cone", "40", "--seed", "2"],
    );
    for m in ["weighted", "corrected", "two-step", "sphere"] {
        let o = run(&["calibrate", &csv, "--json", "--method", m]);
        assert!(
            o.status.success(),
            "{m}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let limit = if m == "weighted" || m == "corrected" {
            0.2
        } else {
            1.5
        };
        assert!(
            tip_error(&j, &truth) < limit,
            "{m}: {}",
            tip_error(&j, &truth)
        );
    }
}

/// The tool carried along a straight line from `from` to `to` (tip out of any divot):
/// simulated orientations, positions moved 40 mm up and along the line.
fn transit(from: [f64; 3], to: [f64; 3], n: usize, seed: u64) -> Vec<Vec<f64>> {
    let seed = seed.to_string();
    let count = n.to_string();
    let mut rows = simulated_rows(&["--poses", &count, "--seed", &seed]);
    for (i, r) in rows.iter_mut().enumerate() {
        let f = i as f64 / n as f64;
        for k in 0..3 {
            r[1 + k] += (to[k] - from[k]) * f + if k == 2 { 40.0 } else { 0.0 };
        }
    }
    rows
}

/// Writes rows as a CSV with a fresh, increasing time column.
fn write_rows(path: &std::path::Path, rows: &[Vec<f64>]) -> String {
    let mut text = String::from("time,x,y,z,qw,qx,qy,qz\n");
    for (i, r) in rows.iter().enumerate() {
        let vals: Vec<String> = r[1..].iter().map(|v| format!("{v}")).collect();
        text.push_str(&format!("{:.4},{}\n", i as f64 * 0.01, vals.join(",")));
    }
    std::fs::write(path, text).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn spin_recording_gives_the_shaft_within_its_reported_error() {
    let dir = tempfile::tempdir().unwrap();
    let tip = "10,-6,190";
    let (pivot, truth) = simulate(dir.path(), "pivot", &["--tip", tip, "--seed", "3"]);
    // Spin only: the shaft (the simulation's tip direction) held still, turned about
    // itself, with 0.1 deg rotation noise.
    let (spin, _) = simulate(
        dir.path(),
        "spin",
        &[
            "--tip",
            tip,
            "--cone",
            "0",
            "--rot-noise",
            "0.1",
            "--poses",
            "200",
            "--seed",
            "4",
        ],
    );
    let j = run_json(&[
        "calibrate",
        &pivot,
        "--spin",
        &spin,
        "--tip-axes",
        "shaft",
        "--json",
    ]);
    let t: Vec<f64> = (0..3).map(|k| truth["tip"][k].as_f64().unwrap()).collect();
    let len = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
    let shaft: Vec<f64> = (0..3).map(|k| j["shaft"][k].as_f64().unwrap()).collect();
    let cos: f64 = (0..3).map(|k| shaft[k] * t[k] / len).sum();
    let angle = cos.clamp(-1.0, 1.0).acos().to_degrees();
    let sd = j["shaft_sd_deg"].as_f64().unwrap();
    // sd is the RMS of a two-dimensional angular error: 99.9% of errors lie within
    // sqrt(chi2_2(0.999) / 2) = 2.63 sd.
    assert!(sd > 0.0 && sd < 0.1, "sd {sd}");
    assert!(
        angle <= 2.63 * sd,
        "shaft off by {angle} deg, reported sd {sd}"
    );
    // The tip frame with --tip-axes shaft: origin at the tip, Z along the shaft.
    let m = &j["tip_transform"];
    for k in 0..3 {
        assert!((m[k][3].as_f64().unwrap() - j["tip"][k].as_f64().unwrap()).abs() < 1e-9);
        assert!((m[k][2].as_f64().unwrap() - shaft[k]).abs() < 1e-9);
    }
    assert_eq!(m[3], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
    let human = run(&["calibrate", &pivot, "--spin", &spin]);
    assert!(String::from_utf8_lossy(&human.stdout).contains("shaft (Tool)"));
}

#[test]
fn trim_cuts_the_motion_before_and_after_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let pivot = [412.0, -150.5, 1020.0];
    let mut rows = transit([300.0, 0.0, 900.0], pivot, 50, 11);
    rows.extend(simulated_rows(&["--poses", "400", "--seed", "12"]));
    rows.extend(transit(pivot, [0.0, 0.0, 800.0], 30, 13));
    let csv = write_rows(&dir.path().join("messy.csv"), &rows);
    let res = dir.path().join("res.csv");
    let j = run_json(&[
        "calibrate",
        &csv,
        "--trim",
        "--json",
        "--residuals",
        res.to_str().unwrap(),
    ]);
    let before = j["trimmed"]["before"].as_u64().unwrap();
    let after = j["trimmed"]["after"].as_u64().unwrap();
    assert!((45..=55).contains(&before), "{}", j["trimmed"]);
    assert!((25..=35).contains(&after), "{}", j["trimmed"]);
    let truth = serde_json::json!({"tip": [12.5, -7.25, 198.0]});
    assert!(tip_error(&j, &truth) < 0.15, "{}", tip_error(&j, &truth));
    let outliers: Vec<u64> = j["outliers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert!(outliers.contains(&0) && outliers.contains(&479));
    assert_eq!(
        j["poses_used"].as_u64().unwrap() as usize,
        480 - outliers.len()
    );
    // The residuals file marks exactly the poses not used.
    let text = std::fs::read_to_string(&res).unwrap();
    let unused: Vec<u64> = text
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1) == Some("0"))
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(unused, outliers);
    // Without --trim the motion spoils the answer.
    let plain = run_json(&["calibrate", &csv, "--json", "--robust", "none"]);
    assert!(tip_error(&plain, &truth) > 1.0);
    let human = run(&["calibrate", &csv, "--trim"]);
    assert!(String::from_utf8_lossy(&human.stdout).contains("trimmed"));
}

#[test]
fn multi_pivot_reports_the_distance_between_divots() {
    let dir = tempfile::tempdir().unwrap();
    let tip = "8,4,175";
    // Two divots of a phantom 50 mm apart (30, 40, 0).
    let (a, b) = ([400.0, -150.0, 1000.0], [430.0, -110.0, 1000.0]);
    let mut rows = transit([300.0, 0.0, 900.0], a, 40, 21);
    rows.extend(simulated_rows(&[
        "--poses",
        "300",
        "--tip",
        tip,
        "--pivot",
        "400,-150,1000",
        "--seed",
        "22",
    ]));
    rows.extend(transit(a, b, 40, 23));
    rows.extend(simulated_rows(&[
        "--poses",
        "300",
        "--tip",
        tip,
        "--pivot",
        "430,-110,1000",
        "--seed",
        "24",
    ]));
    let csv = write_rows(&dir.path().join("phantom.csv"), &rows);
    let j = run_json(&["calibrate", &csv, "--multi-pivot", "--json"]);
    assert_eq!(j["method"], "multi-pivot");
    assert_eq!(
        j["pivots"].as_array().unwrap().len(),
        2,
        "{}",
        j["segments"]
    );
    let d = j["pivot_distances"][0]["distance"].as_f64().unwrap();
    assert!((d - 50.0).abs() < 0.1, "distance {d}");
    let truth = serde_json::json!({"tip": [8.0, 4.0, 175.0]});
    let e = tip_error(&j, &truth);
    // The truth inside the reported 99.9% region (3 sd along the largest axis).
    let sd = (0..3)
        .map(|k| j["tip_covariance"][k][k].as_f64().unwrap())
        .sum::<f64>()
        .sqrt();
    assert!(
        e < 0.2 && e < 4.0 * sd,
        "tip error {e}, sqrt(trace cov) {sd}"
    );
    let human = run(&["calibrate", &csv, "--multi-pivot"]);
    assert!(String::from_utf8_lossy(&human.stdout).contains("distance pivot 0 to pivot 1"));
}

#[test]
fn residuals_mark_the_poses_robust_methods_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(
        dir.path(),
        "slips",
        &["--poses", "200", "--outliers", "0.2", "--seed", "31"],
    );
    let res = dir.path().join("res.csv");
    let j = run_json(&[
        "calibrate",
        &csv,
        "--json",
        "--residuals",
        res.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&res).unwrap();
    let unused: Vec<u64> = text
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1) == Some("0"))
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    let outliers: Vec<u64> = j["outliers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(unused, outliers);
    // Every slip of the simulation (truth) is among them.
    for s in truth["slipped"].as_array().unwrap() {
        assert!(outliers.contains(&s.as_u64().unwrap()), "slip {s} kept");
    }
}

/// `sqrt(chi2_3(0.95) * lambda_max)` of the empirical covariance of simulated tip errors:
/// the 95% radius a Monte Carlo of the simulator (known tip) actually shows.
fn monte_carlo_ci95(poses: usize, cone_deg: f64, trials: u64) -> f64 {
    use pivotcal_core::{Calibration, Simulation, Tracker};
    let mut c = nalgebra::Matrix3::<f64>::zeros();
    for seed in 0..trials {
        let rec = Simulation {
            poses,
            cone_deg,
            noise: 0.2,
            rot_noise_deg: 0.02,
            seed: 90_000 + seed,
            ..Default::default()
        }
        .generate::<Tracker>();
        let e = Calibration::from_poses(&rec.poses).unwrap().tip.coords - rec.tip.coords;
        c += e * e.transpose() / trials as f64;
    }
    (7.8147 * c.symmetric_eigen().eigenvalues.max()).sqrt()
}

#[test]
fn plan_agrees_with_a_monte_carlo_of_the_simulator() {
    // The simulator's default tool: tip (12.5, -7.25, 198) from the origin.
    let length = (12.5f64.powi(2) + 7.25f64.powi(2) + 198.0f64.powi(2))
        .sqrt()
        .to_string();
    let common = [
        "plan",
        "--noise",
        "0.2",
        "--rot-noise",
        "0.02",
        "--length",
        &length,
    ];
    // How many poses for 0.25 mm at 30 deg?
    let mut args = common.to_vec();
    args.extend(["--cone", "30", "--target-ci", "0.25", "--json"]);
    let j = run_json(&args);
    assert_eq!(j["answer"], "poses");
    let n = j["poses"].as_u64().unwrap() as usize;
    let mc = monte_carlo_ci95(n, 30.0, 400);
    // 400 trials: the largest eigenvalue is known to about 7%, its root to 3.5%.
    assert!(
        (mc / 0.25 - 1.0).abs() < 0.12,
        "plan says {n} poses reach 0.25; the simulator gives {mc}"
    );
    // And what cone for 0.3 mm with 80 poses?
    let mut args = common.to_vec();
    args.extend(["--poses", "80", "--target-ci", "0.3", "--json"]);
    let j = run_json(&args);
    assert_eq!(j["answer"], "cone");
    let cone = j["cone_deg"].as_f64().unwrap();
    assert!(cone > 5.0 && cone < 40.0, "cone {cone}");
    let mc = monte_carlo_ci95(80, cone, 400);
    assert!(
        (mc / 0.3 - 1.0).abs() < 0.12,
        "plan says a {cone} deg cone reaches 0.3; the simulator gives {mc}"
    );
    // Bad values are usage errors, not panics.
    let o = run(&[
        "plan", "--noise", "-1", "--length", "200", "--cone", "30", "--poses", "50",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let help = run(&["plan", "--help"]);
    assert!(String::from_utf8_lossy(&help.stdout).contains("pivotcal plan --noise"));
}

/// `--threshold X`: the poses farther than X from the pivot are the outliers. Slips are
/// 2-20 mm and the noise 0.2 mm, so with X = 1 the rejected poses are exactly the
/// simulation's slipped ones; with X above every slip, none is rejected and the answer
/// is the plain one.
#[test]
fn threshold_rejects_exactly_the_poses_beyond_it() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = common::simulate(
        dir.path(),
        "slips",
        &["--poses", "300", "--outliers", "0.2", "--seed", "4"],
    );
    let slipped = indices(&truth["slipped"]);
    assert!(slipped.len() > 30);
    for robust in ["ransac", "irls"] {
        let j = run_json(&[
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
    let plain = run_json(&["calibrate", s(&csv), "--json", "--robust", "none"]);
    let wide = run_json(&[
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

/// `--threshold` with an outlier handling that has no use for it is refused (exit 2,
/// naming both options) rather than ignored, so no one believes a limit was applied.
#[test]
fn threshold_is_refused_where_it_would_be_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = common::simulate(dir.path(), "t", &["--poses", "100", "--seed", "2"]);
    for (extra, named) in [
        (&["--robust", "sigma3"][..], "--robust sigma3"),
        (&["--robust", "none"][..], "--robust none"),
        (&["--multi-pivot"][..], "--multi-pivot"),
    ] {
        let mut args = vec!["calibrate", s(&csv), "--json", "--threshold", "2"];
        args.extend_from_slice(extra);
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{named}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("--threshold") && err.contains(named),
            "{named}: {err}"
        );
        assert!(out.stdout.is_empty(), "{named}: an answer was printed");
    }
}

/// `--robust sigma3` (PLUS's rule) through the command: it finds the slips without a
/// threshold, and says which rule it used.
#[test]
fn sigma3_finds_the_slips() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = common::simulate(
        dir.path(),
        "slips",
        &["--poses", "400", "--outliers", "0.1", "--seed", "8"],
    );
    let j = run_json(&["calibrate", s(&csv), "--json", "--robust", "sigma3"]);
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
    let (csv, _) = common::simulate(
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
    let (csv, _) = common::simulate(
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
    let plain = run_json(&["calibrate", s(&csv), "--json", "--robust", "none"]);
    let tip = |j: &serde_json::Value| [0, 1, 2].map(|k| j["tip"][k].as_f64().unwrap());
    let equal = run_json(&[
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
    let weighted = run_json(&[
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
