//! `--robust` and `--method` through the binary, against simulations with a known tip.
use std::process::Command;

fn pivotcal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pivotcal"))
        .args(args)
        .output()
        .expect("runs")
}

fn simulate(dir: &std::path::Path, name: &str, extra: &[&str]) -> (String, serde_json::Value) {
    let csv = dir.join(format!("{name}.csv"));
    let truth = dir.join(format!("{name}.json"));
    let mut args = vec!["simulate", "--truth", truth.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = pivotcal(&args);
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
    let auto = pivotcal(&["calibrate", &csv, "--json"]);
    assert!(
        auto.status.success(),
        "{}",
        String::from_utf8_lossy(&auto.stderr)
    );
    let a: serde_json::Value = serde_json::from_slice(&auto.stdout).unwrap();
    assert_eq!(a["robust"], "auto");
    assert_eq!(a["outliers"].as_array().unwrap().len(), 0);
    let none = pivotcal(&["calibrate", &csv, "--json", "--robust", "none"]);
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
        let o = pivotcal(&["calibrate", &csv, "--json", "--robust", robust]);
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
    let plain = pivotcal(&["calibrate", &csv, "--json", "--robust", "none"]);
    let p: serde_json::Value = serde_json::from_slice(&plain.stdout).unwrap();
    assert!(
        tip_error(&p, &truth) > 0.5,
        "slips should spoil the plain answer"
    );
    let human = pivotcal(&["calibrate", &csv]);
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
    for m in ["weighted", "two-step", "sphere"] {
        let o = pivotcal(&["calibrate", &csv, "--json", "--method", m]);
        assert!(
            o.status.success(),
            "{m}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let limit = if m == "weighted" { 0.2 } else { 1.5 };
        assert!(
            tip_error(&j, &truth) < limit,
            "{m}: {}",
            tip_error(&j, &truth)
        );
    }
}
