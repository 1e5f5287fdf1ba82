//! Short clean recordings through the binary with the default options: they calibrate,
//! and the true tip (from `pivotcal simulate --truth`) lies inside the reported
//! ellipsoid.
mod common;

use common::run;

/// The squared Mahalanobis distance of `truth` from the reported tip.
fn mahalanobis2(j: &serde_json::Value, truth: &serde_json::Value) -> f64 {
    let v = |x: &serde_json::Value| x.as_f64().unwrap();
    let e = nalgebra::Vector3::from_fn(|k, _| v(&j["tip"][k]) - v(&truth["tip"][k]));
    let c = nalgebra::Matrix3::from_fn(|r, k| v(&j["tip_covariance"][r][k]));
    e.dot(&(c.try_inverse().unwrap() * e))
}

#[test]
fn short_clean_recordings_calibrate_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    for n in [5usize, 6, 8, 10, 12] {
        let (mut refused, mut inside) = (0, 0);
        for seed in 1..=5 {
            let rec = dir.path().join(format!("r{n}_{seed}.csv"));
            let truth = dir.path().join(format!("r{n}_{seed}.json"));
            let (rec, truth) = (rec.to_str().unwrap(), truth.to_str().unwrap());
            let (ns, ss) = (n.to_string(), seed.to_string());
            let o = run(&[
                "simulate", "--poses", &ns, "--cone", "30", "--noise", "0.2", "--seed", &ss,
                "--out", rec, "--truth", truth,
            ]);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let o = run(&["calibrate", rec, "--json"]);
            let stderr = String::from_utf8_lossy(&o.stderr);
            if o.status.code() == Some(3) {
                refused += 1;
                // A refusal of a clean recording never points at several divots.
                assert!(!stderr.contains("divots"), "{stderr}");
                continue;
            }
            assert!(o.status.success(), "{n} poses, seed {seed}: {stderr}");
            let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            let t: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(truth).unwrap()).unwrap();
            assert_eq!(j["poses_used"], n, "{n} poses, seed {seed}: {j}");
            // The radius's degrees of freedom as the result states them.
            let dof = j["uncertainty"]["dof"].as_u64().unwrap() as usize;
            if mahalanobis2(&j, &t) <= pivotcal_core::confidence_radius_squared(0.999, dof) {
                inside += 1;
            }
        }
        assert_eq!(
            refused, 0,
            "{n} poses: {refused} of 5 clean recordings refused"
        );
        // Five recordings cannot measure a coverage (the engine's short-recording tests
        // do, two-sided, over a thousand); each truth outside a 99.9% ellipsoid is a
        // one-in-a-thousand event, so none may be.
        assert_eq!(inside, 5, "{n} poses: truth inside 99.9% in {inside} of 5");
    }
}

#[test]
fn a_slip_in_a_short_recording_is_rejected_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("slip.csv");
    let truth = dir.path().join("slip.json");
    let o = run(&[
        "simulate",
        "--poses",
        "9",
        "--seed",
        "3",
        "--out",
        rec.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    // Move pose 4 (the fifth data row) by 6 mm in x: the tip slipped.
    let text = std::fs::read_to_string(&rec).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[5].split(',').map(String::from).collect();
    f[1] = (f[1].parse::<f64>().unwrap() + 6.0).to_string();
    lines[5] = f.join(",");
    std::fs::write(&rec, lines.join("\n") + "\n").unwrap();
    let o = run(&["calibrate", rec.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["outliers"], serde_json::json!([4]), "{j}");
    assert_eq!(j["poses_rejected"], 1);
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let dof = j["uncertainty"]["dof"].as_u64().unwrap() as usize;
    assert!(mahalanobis2(&j, &t) <= pivotcal_core::confidence_radius_squared(0.999, dof));
}
