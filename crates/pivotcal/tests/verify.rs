//! `pivotcal verify` through the binary: bent tips detected at the rate the noise
//! allows, holds that can and cannot tell, and the exit codes.
//!
//! The detection rate is predicted here, independently of the binary: each check
//! recording's own design (its rotations, so `S_RR`) and the known noise give the
//! distribution of the binary's estimate (Gaussian, centred on the bend minus the
//! stored calibration's actual error, covariance `sigma^2 S_RR^-1`) and of its noise
//! estimate (`sigma^2 chi2(dof) / dof`); a Monte Carlo over those two says how often
//! the 95% region the binary draws lies wholly beyond the tolerance, computed by a
//! different route (the nearest point of the tolerance ball to the region's centre in
//! the region's metric) than the binary's (the nearest point of the region to the
//! origin). The observed count over the trials must fall within a binomial band of
//! the predicted one.

mod common;

use common::{run, s};
use nalgebra::{Matrix3, Vector3};
use pivotcal_core::{Simulation, Tracker};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{ChiSquared, Distribution, StandardNormal};
use serde_json::Value;
use statrs::distribution::{ContinuousCDF, FisherSnedecor};
use std::path::Path;

const TIP: [f64; 3] = [12.5, -7.25, 198.0];

/// A simulated recording written as the binary reads it (every digit kept).
fn write_csv(path: &Path, poses: &[pivotcal_core::Pose<pivotcal_core::Tool, Tracker>]) {
    let mut text = String::from("time,x,y,z,qw,qx,qy,qz\n");
    for (i, p) in poses.iter().enumerate() {
        let t = p.translation();
        let q = p.quaternion();
        text += &format!(
            "{},{},{},{},{},{},{},{}\n",
            i as f64 * 0.01,
            t.x,
            t.y,
            t.z,
            q.w,
            q.i,
            q.j,
            q.k
        );
    }
    std::fs::write(path, text).unwrap();
}

fn vec3(v: &Value) -> Vector3<f64> {
    Vector3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

fn mat3(v: &Value) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| v[r][c].as_f64().unwrap())
}

/// `min over |x| <= tol` of `(x - d)^T A (x - d)`: 0 when `d` is in the ball, else on
/// its surface at `x = (A + nu I)^-1 A d` with `|x| = tol` (bisection on `nu >= 0`, in
/// the eigenbasis of `A`, where `x_j = a_j d_j / (a_j + nu)`).
fn ball_distance(d: &Vector3<f64>, a: &Matrix3<f64>, tol: f64) -> f64 {
    if d.norm() <= tol {
        return 0.0;
    }
    let e = a.symmetric_eigen();
    let dj: Vec<f64> = (0..3).map(|j| e.eigenvectors.column(j).dot(d)).collect();
    let aj: Vec<f64> = (0..3).map(|j| e.eigenvalues[j]).collect();
    let norm = |nu: f64| {
        (0..3)
            .map(|j| (aj[j] * dj[j] / (aj[j] + nu)).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let (mut lo, mut hi) = (0.0, aj.iter().cloned().fold(0.0, f64::max));
    while norm(hi) > tol {
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if norm(mid) > tol {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (0..3)
        .map(|j| {
            let v = aj[j] * dj[j] / (aj[j] + hi) - dj[j];
            aj[j] * v * v
        })
        .sum()
}

/// The probability that the binary says "changed" for a recording with rotations
/// `s_rr` (tool frame), true change `mean` (bend minus the stored tip's error), noise
/// `sigma`, stored covariance `c0`, tolerance `tol`, `dof` residual degrees of freedom.
#[allow(clippy::too_many_arguments)]
fn predicted_power(
    s_rr: &Matrix3<f64>,
    mean: &Vector3<f64>,
    sigma: f64,
    c0: &Matrix3<f64>,
    tol: f64,
    dof: usize,
    draws: usize,
    rng: &mut ChaCha8Rng,
) -> f64 {
    let p = s_rr.try_inverse().unwrap();
    let l = (p * sigma * sigma).cholesky().unwrap().l();
    let r2 = 3.0
        * FisherSnedecor::new(3.0, dof as f64)
            .unwrap()
            .inverse_cdf(0.95);
    let chi = ChiSquared::new(dof as f64).unwrap();
    let mut hits = 0;
    for _ in 0..draws {
        let z = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
        let d = mean + l * z;
        let s2 = sigma * sigma * chi.sample(rng) / dof as f64;
        let a = (p * s2 + c0).try_inverse().unwrap();
        if ball_distance(&d, &a, tol) > r2 {
            hits += 1;
        }
    }
    hits as f64 / draws as f64
}

fn s_rr_of(poses: &[pivotcal_core::Pose<pivotcal_core::Tool, Tracker>]) -> Matrix3<f64> {
    let n = poses.len() as f64;
    let mean: Matrix3<f64> = poses.iter().map(|p| *p.rotation()).sum::<Matrix3<f64>>() / n;
    poses
        .iter()
        .map(|p| {
            let d = p.rotation() - mean;
            d.transpose() * d
        })
        .sum()
}

#[test]
fn bent_tips_are_detected_at_the_rate_the_noise_allows() {
    let dir = tempfile::tempdir().unwrap();
    let (sigma, poses, cone, tol, trials) = (0.25, 16, 15.0, 0.3, 100);
    // The stored calibration: a long recording of the straight tool, no rotation noise
    // (so the translation noise is the whole residual, as the prediction assumes).
    let long = Simulation {
        poses: 2000,
        noise: sigma,
        rot_noise_deg: 0.0,
        tip: TIP,
        seed: 1000,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let long_csv = dir.path().join("long.csv");
    write_csv(&long_csv, &long.poses);
    let cal = dir.path().join("cal.json");
    let o = run(&["calibrate", s(&long_csv), "--out", s(&cal)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: Value = serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    let stored_error = vec3(&j["tip"]) - Vector3::from(TIP);
    let c0 = mat3(&j["tip_covariance"]);
    // A bend across the shaft.
    let u = Vector3::from(TIP).cross(&Vector3::z()).normalize();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let csv = dir.path().join("check.csv");
    let mut report = Vec::new();
    let mut misses = 0usize;
    for bend in [0.2, 0.5, 2.0] {
        let (mut observed, mut expected, mut variance) = (0usize, 0.0, 0.0);
        for k in 0..trials {
            let tip = Vector3::from(TIP) + u * bend;
            let rec = Simulation {
                poses,
                cone_deg: cone,
                noise: sigma,
                rot_noise_deg: 0.0,
                tip: [tip.x, tip.y, tip.z],
                seed: 1 + k as u64 + (bend * 1000.0) as u64 * 1000,
                ..Simulation::default()
            }
            .generate::<Tracker>();
            write_csv(&csv, &rec.poses);
            let o = run(&[
                "verify",
                "--calibration",
                s(&cal),
                s(&csv),
                "--tolerance",
                &tol.to_string(),
                "--json",
            ]);
            let v: Value = serde_json::from_slice(&o.stdout)
                .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stderr)));
            let changed = v["verdict"] == "changed";
            let (lo, hi) = (
                v["interval"][0].as_f64().unwrap(),
                v["interval"][1].as_f64().unwrap(),
            );
            misses += usize::from(!(lo <= bend && bend <= hi));
            assert_eq!(o.status.code(), Some(if changed { 4 } else { 0 }), "{v}");
            observed += usize::from(changed);
            let p = predicted_power(
                &s_rr_of(&rec.poses),
                &(u * bend - stored_error),
                sigma,
                &c0,
                tol,
                3 * poses - 6,
                400,
                &mut rng,
            );
            expected += p;
            variance += p * (1.0 - p) * (1.0 + 1.0 / 400.0);
        }
        let band = 3.5 * variance.sqrt() + 1.5;
        report.push(format!(
            "bend {bend} mm: changed in {observed} of {trials}, predicted {expected:.1} +- {band:.1}"
        ));
        assert!(
            (observed as f64 - expected).abs() <= band,
            "{}",
            report.join("\n")
        );
        match bend {
            // Below the tolerance: "changed" no more often than 5% (it is rarer still:
            // the region must clear the whole tolerance ball).
            b if b < tol => assert!(expected <= 0.05 * trials as f64, "{report:?}"),
            // The middle bend is where the noise leaves it uncertain.
            b if b < 1.0 => assert!(
                expected > 0.1 * trials as f64 && expected < 0.9 * trials as f64,
                "{report:?}"
            ),
            _ => assert!(observed as f64 >= 0.99 * trials as f64, "{report:?}"),
        }
    }
    // The 95% interval of the change's length holds the bend (it is conservative: the
    // nearest and farthest points of a 95% region): at most 5% misses, within a
    // binomial band.
    let n = 3.0 * trials as f64;
    let allowed = 0.05 * n + 3.5 * (n * 0.05 * 0.95).sqrt();
    report.push(format!(
        "the 95% interval missed the bend in {misses} of {n}"
    ));
    assert!(misses as f64 <= allowed, "{}", report.join("\n"));
    println!("{}", report.join("\n"));
}

fn calibration(dir: &Path) -> std::path::PathBuf {
    let long = Simulation {
        poses: 2000,
        seed: 2000,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let csv = dir.join("long.csv");
    write_csv(&csv, &long.poses);
    let cal = dir.join("cal.json");
    let o = run(&["calibrate", s(&csv), "--out", s(&cal)]);
    assert!(o.status.success());
    cal
}

fn hold(dir: &Path, name: &str, spin: f64, tip: [f64; 3]) -> std::path::PathBuf {
    let rec = Simulation {
        poses: 150,
        cone_deg: 0.0,
        spin_deg: spin,
        tip,
        seed: 77,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let csv = dir.join(format!("{name}.csv"));
    write_csv(&csv, &rec.poses);
    csv
}

fn verify_json(args: &[&str]) -> (Value, Option<i32>) {
    let mut a = vec!["verify"];
    a.extend_from_slice(args);
    a.push("--json");
    let o = run(&a);
    let v = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stderr)));
    (v, o.status.code())
}

#[test]
fn a_hold_says_what_it_can_and_cannot_tell() {
    let dir = tempfile::tempdir().unwrap();
    let cal = calibration(dir.path());
    let bent = [TIP[0] + 2.0, TIP[1], TIP[2]];
    // A still hold: no direction observed, cannot tell, saying why and what would.
    let still = hold(dir.path(), "still", 0.0, bent);
    let (v, code) = verify_json(&["--calibration", s(&cal), s(&still), "--tolerance", "0.5"]);
    assert_eq!(code, Some(0));
    assert_eq!(v["verdict"], "cannot tell");
    assert_eq!(v["observed"].as_array().unwrap().len(), 0);
    assert_eq!(v["unobserved"].as_array().unwrap().len(), 3);
    assert!(
        v["reasons"][0].as_str().unwrap().contains("moved divot"),
        "{v}"
    );
    let o = run(&[
        "verify",
        "--calibration",
        s(&cal),
        s(&still),
        "--tolerance",
        "0.5",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("--same-divot"), "{text}");
    // In the divot of the calibration (which has not moved), the same hold tells the
    // 2 mm bend, and a straight tool's hold that it is unchanged.
    let (v, code) = verify_json(&[
        "--calibration",
        s(&cal),
        s(&still),
        "--tolerance",
        "0.5",
        "--same-divot",
    ]);
    assert_eq!(
        (v["verdict"].as_str(), code),
        (Some("changed"), Some(4)),
        "{v}"
    );
    let got = vec3(&v["change"]);
    assert!((got - Vector3::new(2.0, 0.0, 0.0)).norm() < 0.2, "{got}");
    let lo = v["interval"][0].as_f64().unwrap();
    let hi = v["interval"][1].as_f64().unwrap();
    assert!(lo < 2.0 && 2.0 < hi + 0.05, "[{lo}, {hi}]");
    let straight = hold(dir.path(), "straight", 0.0, TIP);
    let (v, code) = verify_json(&[
        "--calibration",
        s(&cal),
        s(&straight),
        "--tolerance",
        "0.5",
        "--same-divot",
    ]);
    assert_eq!(
        (v["verdict"].as_str(), code),
        (Some("unchanged"), Some(0)),
        "{v}"
    );
    // A hold wobbling about the shaft (spin 30 deg) observes the two directions across
    // it: a bend across the shaft is seen, one along it is not.
    let across = hold(dir.path(), "across", 30.0, bent);
    let (v, code) = verify_json(&["--calibration", s(&cal), s(&across), "--tolerance", "0.5"]);
    assert_eq!(
        (v["verdict"].as_str(), code),
        (Some("changed"), Some(4)),
        "{v}"
    );
    assert_eq!(v["observed"].as_array().unwrap().len(), 2);
    let shaft = Vector3::from(TIP).normalize();
    let un = vec3(&v["unobserved"][0]["direction"]);
    assert!(un.dot(&shaft).abs() > 0.99, "unobserved {un} is the shaft");
    let along = hold(
        dir.path(),
        "along",
        30.0,
        [TIP[0] * 1.01, TIP[1] * 1.01, TIP[2] * 1.01],
    );
    let (v, code) = verify_json(&["--calibration", s(&cal), s(&along), "--tolerance", "0.5"]);
    assert_eq!(
        (v["verdict"].as_str(), code),
        (Some("cannot tell"), Some(0)),
        "{v}"
    );
    assert!(v["distance"].as_f64().unwrap() < 0.5, "{v}");
    // --same-divot needs a pivot; an .xml calibration holds none.
    let xml = dir.path().join("cal.xml");
    let long = dir.path().join("long.csv");
    assert!(run(&["calibrate", s(&long), "--out", s(&xml)])
        .status
        .success());
    let o = run(&[
        "verify",
        "--calibration",
        s(&xml),
        s(&still),
        "--same-divot",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("use the .json calibration"));
    // But it verifies a pivoting recording (its tip taken as exact).
    let rec = Simulation {
        poses: 60,
        seed: 5,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let csv = dir.path().join("pivot.csv");
    write_csv(&csv, &rec.poses);
    let (v, _) = verify_json(&["--calibration", s(&xml), s(&csv), "--tolerance", "0.5"]);
    assert_eq!(v["verdict"], "unchanged", "{v}");
    assert_eq!(v["stored_uncertainty"], false);
}

#[test]
fn verify_refuses_what_it_cannot_check() {
    let dir = tempfile::tempdir().unwrap();
    let cal = calibration(dir.path());
    let two = dir.path().join("two.csv");
    std::fs::write(&two, "x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\n1,2,4,0,1,0,0\n").unwrap();
    let o = run(&["verify", "--calibration", s(&cal), s(&two)]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("at least 3"));
    let o = run(&[
        "verify",
        "--calibration",
        s(&cal),
        s(&two),
        "--tolerance",
        "-1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    // Without a tolerance, a change is reported but is no limit.
    let rec = Simulation {
        poses: 60,
        tip: [TIP[0] + 2.0, TIP[1], TIP[2]],
        seed: 6,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let csv = dir.path().join("bent.csv");
    write_csv(&csv, &rec.poses);
    let (v, code) = verify_json(&["--calibration", s(&cal), s(&csv)]);
    assert_eq!(
        (v["verdict"].as_str(), code),
        (Some("changed"), Some(0)),
        "{v}"
    );
}

/// The clinic's daily check: the divot on a tracked phantom (a moving reference), the
/// calibration made in it, and a still hold in it the next day.
#[test]
fn a_hold_in_the_divot_of_a_moving_reference_tells_the_whole_change() {
    let dir = tempfile::tempdir().unwrap();
    let sim = |name: &str, extra: &[&str]| {
        let csv = dir.path().join(format!("{name}.csv"));
        let mut args = vec!["simulate", "--reference-motion", "100,20", "--out", s(&csv)];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        csv
    };
    let long = sim("long", &["--poses", "1500", "--seed", "31"]);
    let cal = dir.path().join("cal.json");
    let o = run(&[
        "calibrate",
        s(&long),
        "--reference",
        "reference",
        "--out",
        s(&cal),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bent_tip = format!("{},{},{}", TIP[0] + 1.5, TIP[1], TIP[2]);
    for (name, tip, want, code) in [
        ("straight", None, "unchanged", 0),
        ("bent", Some(bent_tip.as_str()), "changed", 4),
    ] {
        let mut extra = vec![
            "--poses", "120", "--cone", "0", "--spin", "0", "--seed", "32",
        ];
        if let Some(t) = tip {
            extra.extend(["--tip", t]);
        }
        let hold = sim(name, &extra);
        let (v, c) = verify_json(&[
            "--calibration",
            s(&cal),
            s(&hold),
            "--reference",
            "reference",
            "--same-divot",
            "--tolerance",
            "0.5",
        ]);
        assert_eq!(
            (v["verdict"].as_str(), c),
            (Some(want), Some(code)),
            "{name}: {v}"
        );
        assert_eq!(v["mode"], "same-divot");
        if tip.is_some() {
            let d = vec3(&v["change"]);
            assert!((d - Vector3::new(1.5, 0.0, 0.0)).norm() < 0.2, "{d}");
        }
    }
    // The stored pivot is in the reference's frame: without --reference, refused.
    let hold = dir.path().join("straight.csv");
    let o = run(&["verify", "--calibration", s(&cal), s(&hold), "--same-divot"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("give --reference NAME"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
