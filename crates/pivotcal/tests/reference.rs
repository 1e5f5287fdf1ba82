//! Calibrating and measuring relative to a moving reference, through the
//! binary, on simulated recordings whose reference drifts 100 mm and 20 degrees while the
//! stylus pivots on a divot fixed to it.

mod common;

use common::{ok_json, run};
use std::path::{Path, PathBuf};

fn vec3(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [0, 1, 2].map(|i| a[i].as_f64().unwrap())
}

fn simulate(dir: &Path, seed: u64) -> (PathBuf, serde_json::Value) {
    let csv = dir.join(format!("moving{seed}.csv"));
    let truth = dir.join(format!("moving{seed}.json"));
    let seed = seed.to_string();
    let o = run(&[
        "simulate",
        "--poses",
        "300",
        "--seed",
        &seed,
        "--reference-motion",
        "100,20",
        "--out",
        csv.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let t = serde_json::from_str(&std::fs::read_to_string(truth).unwrap()).unwrap();
    (csv, t)
}

/// Squared Mahalanobis distance of `d` under the 3x3 covariance `c`.
fn mahalanobis2(d: [f64; 3], c: &serde_json::Value) -> f64 {
    let m: Vec<[f64; 3]> = c.as_array().unwrap().iter().map(vec3).collect();
    let cof =
        |r1: usize, c1: usize, r2: usize, c2: usize| m[r1][c1] * m[r2][c2] - m[r1][c2] * m[r2][c1];
    let det = m[0][0] * cof(1, 1, 2, 2) - m[0][1] * cof(1, 0, 2, 2) + m[0][2] * cof(1, 0, 2, 1);
    let inv = [
        [cof(1, 1, 2, 2), -cof(0, 1, 2, 2), cof(0, 1, 1, 2)],
        [-cof(1, 0, 2, 2), cof(0, 0, 2, 2), -cof(0, 0, 1, 2)],
        [cof(1, 0, 2, 1), -cof(0, 0, 2, 1), cof(0, 0, 1, 1)],
    ];
    let mut q = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            q += d[i] * inv[i][j] / det * d[j];
        }
    }
    q
}

#[test]
fn with_reference_the_tip_matches_truth_within_its_uncertainty() {
    let dir = tempfile::tempdir().unwrap();
    for seed in 1..=5 {
        let (csv, truth) = simulate(dir.path(), seed);
        let j = ok_json(&run(&[
            "calibrate",
            csv.to_str().unwrap(),
            "--reference",
            "reference",
            "--json",
        ]));
        assert_eq!(j["frame"], "Reference");
        assert_eq!(
            j["reference_pairing"]["rule"],
            "same frame (row) of the file"
        );
        let tip = vec3(&j["tip"]);
        let t = vec3(&truth["tip"]);
        let d = [tip[0] - t[0], tip[1] - t[1], tip[2] - t[2]];
        // chi-square(3) at 99.9%: a failure here is a wrong answer, not bad luck.
        let m2 = mahalanobis2(d, &j["tip_covariance"]);
        assert!(
            m2 < 16.27,
            "seed {seed}: tip off by Mahalanobis^2 {m2}: {tip:?} vs {t:?}"
        );
        let p = vec3(&j["pivot"]);
        let tp = vec3(&truth["pivot"]);
        let dp = ((p[0] - tp[0]).powi(2) + (p[1] - tp[1]).powi(2) + (p[2] - tp[2]).powi(2)).sqrt();
        assert!(dp < 0.5, "pivot in the reference frame off by {dp}");
        assert!(
            j["warnings"].as_array().unwrap().is_empty(),
            "{}",
            j["warnings"]
        );
    }
}

#[test]
fn without_reference_the_calibration_is_flagged_not_confident() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), 7);
    let o = run(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--tool",
        "stylus",
        "--json",
    ]);
    if o.status.code() == Some(3) {
        return; // refused: also not a confident answer
    }
    let j = ok_json(&o);
    assert!(
        j["rms_distance"].as_f64().unwrap() > 5.0,
        "{}",
        j["rms_distance"]
    );
    let warned = j["warnings"].as_array().unwrap().iter().any(|w| {
        w.as_str()
            .unwrap()
            .contains("calibrate in that reference's frame")
    });
    assert!(
        warned,
        "no warning pointing at the reference: {}",
        j["warnings"]
    );
    // The table names the flag that does it.
    let table = run(&["calibrate", csv.to_str().unwrap(), "--tool", "stylus"]);
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(
        text.contains("warning: large residuals") && text.contains("--reference NAME"),
        "{text}"
    );
}

fn spread(csv_text: &str) -> f64 {
    let pts: Vec<[f64; 3]> = csv_text
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[v.len() - 3], v[v.len() - 2], v[v.len() - 1]]
        })
        .collect();
    let n = pts.len() as f64;
    let mean = [0, 1, 2].map(|k| pts.iter().map(|p| p[k]).sum::<f64>() / n);
    pts.iter()
        .map(|p| {
            ((p[0] - mean[0]).powi(2) + (p[1] - mean[1]).powi(2) + (p[2] - mean[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

#[test]
fn digitize_with_reference_measures_the_divot_where_it_is_on_the_phantom() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(dir.path(), 11);
    let cal = dir.path().join("cal.json");
    let o = run(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--reference",
        "reference",
        "--out",
        cal.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    // Every pose has the tip in the divot: in the reference frame the measured point
    // stays put while the phantom drifts 100 mm; in the tracker frame it follows the drift.
    let with = run(&[
        "digitize",
        "--calibration",
        cal.to_str().unwrap(),
        "--reference",
        "reference",
        csv.to_str().unwrap(),
    ]);
    assert!(with.status.success());
    let s_ref = spread(&String::from_utf8_lossy(&with.stdout));
    assert!(s_ref < 2.5, "spread in the reference frame {s_ref}");
    let without = run(&[
        "digitize",
        "--calibration",
        cal.to_str().unwrap(),
        "--tool",
        "stylus",
        csv.to_str().unwrap(),
    ]);
    assert!(without.status.success());
    let s_trk = spread(&String::from_utf8_lossy(&without.stdout));
    assert!(s_trk > 40.0, "spread in the tracker frame {s_trk}");
    let mean = run(&[
        "digitize",
        "--calibration",
        cal.to_str().unwrap(),
        "--reference",
        "reference",
        "--mean",
        csv.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&mean.stdout).into_owned();
    let nums: Vec<f64> = text
        .lines()
        .next()
        .unwrap()
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    let tp = vec3(&truth["pivot"]);
    let d =
        ((nums[0] - tp[0]).powi(2) + (nums[1] - tp[1]).powi(2) + (nums[2] - tp[2]).powi(2)).sqrt();
    assert!(d < 0.3, "mean point {nums:?} vs divot {tp:?}");
}

#[test]
fn reference_not_in_file_names_the_tools_present() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), 3);
    let o = run(&["calibrate", csv.to_str().unwrap(), "--reference", "phantom"]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("phantom") && e.contains("stylus") && e.contains("reference"),
        "{e}"
    );
}

/// A stylus pivoted on two landmarks of a phantom whose
/// reference drifts 100 mm and 20 degrees during the recording. In the reference frame,
/// `--multi-pivot` finds both divots and their known spacing; the tip is the truth.
#[test]
fn multi_pivot_on_a_moving_phantom_in_its_reference_frame() {
    use nalgebra::{Rotation3, Unit, Vector3};
    use pivotcal_core::{Pose, Reference, Simulation, Tool, Tracker};

    let tip = [8.0, 4.0, 175.0];
    let (a, b) = ([40.0, -15.0, 10.0], [70.0, 25.0, 10.0]); // 50 mm apart, phantom frame
    let seg = |pivot: [f64; 3], seed: u64| {
        Simulation {
            poses: 300,
            tip,
            pivot,
            seed,
            ..Simulation::default()
        }
        .generate::<Reference>()
        .poses
    };
    let first_a = seg(a, 31);
    let first_b = seg(b, 32);
    // Lift the tip off divot a, carry it to b (tip path 20 mm above the surface).
    let transit: Vec<Pose<Tool, Reference>> = (0..40)
        .map(|k| {
            let s = k as f64 / 39.0;
            let r = *first_a.last().unwrap().rotation();
            let p = Vector3::from(a) * (1.0 - s)
                + Vector3::from(b) * s
                + Vector3::new(0.0, 0.0, 20.0 * (std::f64::consts::PI * s).sin());
            Pose::new(r, p - r * Vector3::from(tip)).unwrap()
        })
        .collect();
    let relative: Vec<_> = first_a.into_iter().chain(transit).chain(first_b).collect();
    let n = relative.len() as f64 - 1.0;
    let axis = Unit::new_normalize(Vector3::new(0.2, 0.9, -0.4));
    let fields = |t: &Vector3<f64>, q: nalgebra::UnitQuaternion<f64>| {
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        format!(
            "{},{},{},{},{},{},{}",
            t.x,
            t.y,
            t.z,
            s * q.w,
            s * q.i,
            s * q.j,
            s * q.k
        )
    };
    let mut text = String::from("time,stylus_x,stylus_y,stylus_z,stylus_qw,stylus_qx,stylus_qy,stylus_qz,ref_x,ref_y,ref_z,ref_qw,ref_qx,ref_qy,ref_qz\n");
    for (i, rel) in relative.iter().enumerate() {
        let s = i as f64 / n;
        let reference = Pose::<Reference, Tracker>::from_rotation(
            &Rotation3::from_axis_angle(&axis, 20f64.to_radians() * s),
            Vector3::new(300.0, -100.0, 900.0) + Vector3::new(0.6, -0.48, 0.64) * (100.0 * s),
        )
        .unwrap();
        let stylus: Pose<Tool, Tracker> = reference * *rel;
        text += &format!(
            "{},{},{}\n",
            i as f64 * 0.01,
            fields(stylus.translation(), stylus.quaternion()),
            fields(reference.translation(), reference.quaternion())
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("phantom.csv");
    std::fs::write(&csv, text).unwrap();
    let j = ok_json(&run(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--tool",
        "stylus",
        "--reference",
        "ref",
        "--multi-pivot",
        "--json",
    ]));
    assert_eq!(j["frame"], "Reference");
    assert_eq!(
        j["pivots"].as_array().unwrap().len(),
        2,
        "{}",
        j["segments"]
    );
    let d = j["pivot_distances"][0]["distance"].as_f64().unwrap();
    assert!((d - 50.0).abs() < 0.1, "divot spacing {d}");
    let got = vec3(&j["tip"]);
    let e =
        ((got[0] - tip[0]).powi(2) + (got[1] - tip[1]).powi(2) + (got[2] - tip[2]).powi(2)).sqrt();
    assert!(e < 0.2, "tip error {e}");
    for (k, want) in [a, b].iter().enumerate() {
        let p = vec3(&j["pivots"][k]);
        let dp =
            ((p[0] - want[0]).powi(2) + (p[1] - want[1]).powi(2) + (p[2] - want[2]).powi(2)).sqrt();
        assert!(dp < 0.2, "divot {k} at {p:?}, truth {want:?}");
    }
}
