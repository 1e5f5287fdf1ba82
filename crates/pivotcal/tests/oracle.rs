//! End to end against truth that shares no code with the estimators: recordings of the
//! independent tracker simulator, written as the CSV a user would have, calibrated by
//! the binary.
//!
//! - The seed's method (`--robust none`) against a one-step least squares written here
//!   from the file's own text (its own quaternion-to-matrix, the 6x6 normal equations
//!   by Gauss–Jordan elimination): the same poses give the same tip and pivot to 1e-9.
//! - The default against the simulator's true tip, by the Mahalanobis distance under the
//!   covariance the binary reports and its own radius rule (`uncertainty.dof`), not by a
//!   fixed millimetre tolerance.

mod common;

use common::run_json;
use pivotcal_trackersim::{write_csv, Motion, Scenario};
use serde_json::Value;

/// `[w, x, y, z]` to a rotation matrix, row-major, normalised first (as the file's
/// quaternions are rounded).
fn rotation(q: [f64; 4]) -> [[f64; 3]; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = q.map(|c| c / n);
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

/// Least squares of `R_i tip - pivot = -t_i` over the rows `time,x,y,z,qw,qx,qy,qz`:
/// `[tip; pivot]`.
fn one_step(text: &str) -> [f64; 6] {
    let mut a = [[0.0f64; 7]; 6];
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(|c| c.parse().expect("a number"))
            .collect();
        let t = [v[1], v[2], v[3]];
        let r = rotation([v[4], v[5], v[6], v[7]]);
        for k in 0..3 {
            // Row k of [R | -I] and its right-hand side -t_k.
            let mut row = [0.0; 7];
            row[..3].copy_from_slice(&r[k]);
            row[3 + k] = -1.0;
            row[6] = -t[k];
            for i in 0..6 {
                for j in 0..7 {
                    a[i][j] += row[i] * row[j];
                }
            }
        }
    }
    // Gauss–Jordan with partial pivoting on the augmented normal equations.
    for c in 0..6 {
        let p = (c..6)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .expect("rows");
        a.swap(c, p);
        let d = a[c][c];
        for x in a[c].iter_mut() {
            *x /= d;
        }
        let pivot_row = a[c];
        for (i, row) in a.iter_mut().enumerate() {
            if i != c {
                let f = row[c];
                for (x, p) in row.iter_mut().zip(&pivot_row) {
                    *x -= f * p;
                }
            }
        }
    }
    std::array::from_fn(|i| a[i][6])
}

fn calibrate(path: &std::path::Path, extra: &[&str]) -> Value {
    let mut args = vec!["calibrate", path.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    run_json(&args)
}

fn vec3(v: &Value) -> [f64; 3] {
    std::array::from_fn(|i| v[i].as_f64().expect("a number"))
}

#[test]
fn the_seeds_method_is_the_least_squares_of_the_files_poses() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    for (seed, motion) in [(1, Motion::Independent), (2, Motion::default())] {
        let rec = Scenario {
            seed,
            motion,
            poses: 300,
            ..Scenario::ndi_stylus()
        }
        .generate();
        let path = dir.path().join(format!("rec{seed}.csv"));
        let mut f = std::fs::File::create(&path).expect("create");
        write_csv(&rec, &mut f).expect("write");
        drop(f);
        let text = std::fs::read_to_string(&path).expect("read back");
        let want = one_step(&text);
        let j = calibrate(&path, &["--robust", "none", "--keep-duplicates"]);
        let tip = vec3(&j["tip"]);
        let pivot = vec3(&j["pivot"]);
        for k in 0..3 {
            assert!(
                (tip[k] - want[k]).abs() < 1e-9,
                "seed {seed}: tip {tip:?} vs {want:?}"
            );
            assert!(
                (pivot[k] - want[3 + k]).abs() < 1e-9,
                "seed {seed}: pivot {pivot:?} vs {want:?}"
            );
        }
        assert_eq!(
            j["poses_used"].as_u64(),
            Some(text.lines().count() as u64 - 1)
        );
    }
}

#[test]
fn the_default_holds_the_true_tip_by_its_own_covariance() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let mut m2s = Vec::new();
    for seed in 0..12 {
        let rec = Scenario {
            seed,
            noise_correlation: if seed % 2 == 0 { 0.9 } else { 0.0 },
            ..Scenario::ndi_stylus()
        }
        .generate();
        let path = dir.path().join(format!("rec{seed}.csv"));
        let mut f = std::fs::File::create(&path).expect("create");
        write_csv(&rec, &mut f).expect("write");
        drop(f);
        let j = calibrate(&path, &[]);
        let tip = nalgebra::Vector3::from(vec3(&j["tip"]));
        let c = &j["tip_covariance"];
        let cov = nalgebra::Matrix3::from_fn(|r, s| c[r][s].as_f64().expect("a number"));
        let e = tip - rec.tip;
        let m2 = e.dot(&(cov.try_inverse().expect("invertible") * e));
        let dof = j["uncertainty"]["dof"].as_u64().expect("dof") as usize;
        let r999 = pivotcal_core::confidence_radius_squared(0.999, dof);
        assert!(
            m2 <= r999,
            "seed {seed}: Mahalanobis^2 {m2} beyond the 99.9% radius {r999}"
        );
        m2s.push(m2 / pivotcal_core::confidence_radius_squared(0.95, dof));
    }
    // And the ellipsoid is not so wide that nothing could fall outside it: some truths
    // sit past a tenth of the 95% radius.
    assert!(m2s.iter().filter(|&&x| x > 0.1).count() >= 3, "{m2s:?}");
}
