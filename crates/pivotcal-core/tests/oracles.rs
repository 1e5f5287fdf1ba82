//! The library's numbers against a second implementation written plainly in the test
//! harness (`pivotcal_testkit::oracle`: arrays and Gauss-Jordan, nothing of this crate or
//! of nalgebra), on noisy data where a wrong formula shows; and the reported
//! uncertainty against the truth of simulations, with bands of three binomial standard
//! deviations over at least 1000 recordings.

// Matrix code by index reads as the formulas do.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix3, Vector3};
use pivotcal_core::crb::tip_bound;
use pivotcal_core::{Calibration, NoiseModel, Pose, Simulation, Tool, Tracker};
use pivotcal_testkit::oracle::{invert, one_step, rel, PlainPose};

fn plain(poses: &[Pose<Tool, Tracker>]) -> Vec<PlainPose> {
    poses
        .iter()
        .map(|p| {
            let r = p.rotation();
            let t = p.translation();
            PlainPose {
                r: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)])),
                t: [t.x, t.y, t.z],
            }
        })
        .collect()
}

fn noisy(
    seed: u64,
    poses: usize,
    noise: f64,
    rot: f64,
) -> pivotcal_core::SimulatedRecording<Tracker> {
    Simulation {
        poses,
        cone_deg: 30.0,
        noise,
        rot_noise_deg: rot,
        tip: [12.0, -7.0, 155.0],
        pivot: [-40.0, 85.0, -1300.0],
        seed,
        ..Simulation::default()
    }
    .generate::<Tracker>()
}

/// The four figures, the residual variance and both covariances on noisy recordings:
/// residuals of a few tenths, so `mean_distance` and `rms_distance` differ by several
/// percent and a figure computed with the wrong formula is far outside 1e-9.
#[test]
fn figures_and_covariances_equal_the_plain_implementation_on_noisy_data() {
    for (seed, n, noise, rot) in [(1, 400, 0.3, 0.05), (2, 50, 1.0, 0.2), (3, 2000, 0.1, 0.0)] {
        let rec = noisy(seed, n, noise, rot);
        let cal = Calibration::from_poses(&rec.poses).unwrap();
        let o = one_step(&plain(&rec.poses));
        for k in 0..3 {
            assert!(rel(cal.tip.coords[k], o.tip[k], 1.0) < 1e-9, "tip {k}");
            assert!(
                rel(cal.pivot.coords[k], o.pivot[k], 1.0) < 1e-9,
                "pivot {k}"
            );
        }
        let f = &cal.figures;
        for (name, got, want) in [
            ("rms_component", f.rms_component, o.rms_component),
            ("rms_distance", f.rms_distance, o.rms_distance),
            ("mean_distance", f.mean_distance, o.mean_distance),
            ("max_distance", f.max_distance, o.max_distance),
            (
                "residual_variance",
                cal.residual_variance,
                o.residual_variance,
            ),
        ] {
            assert!(rel(got, want, 1e-300) < 1e-9, "{name}: {got} vs {want}");
        }
        // The figures are far enough apart that swapping two would fail.
        assert!(o.rms_distance > 1.03 * o.mean_distance);
        assert!(o.max_distance > 1.5 * o.rms_distance);
        let (tc, pc) = (o.tip_covariance(), o.pivot_covariance());
        for i in 0..3 {
            for j in 0..3 {
                let scale = tc[i][i].max(tc[j][j]);
                assert!(
                    (cal.tip_covariance[(i, j)] - tc[i][j]).abs() < 1e-8 * scale,
                    "tip covariance ({i},{j}): {} vs {}",
                    cal.tip_covariance[(i, j)],
                    tc[i][j]
                );
                let scale = pc[i][i].max(pc[j][j]);
                assert!(
                    (cal.pivot_covariance[(i, j)] - pc[i][j]).abs() < 1e-8 * scale,
                    "pivot covariance ({i},{j})"
                );
            }
        }
    }
}

/// Coverage of the plain 95% ellipsoid with translation noise only, where the F-based
/// radius is exact: over 1000 recordings the count inside is binomial(1000, 0.95), sd
/// 6.9, so it must fall within 950 +- 21 (three sd). A 90% ellipsoid (about 900) or a
/// covariance 50% too large (about 995) fails.
#[test]
fn tip_ellipsoid_covers_the_truth_95_percent_of_1000_recordings() {
    let trials = 1000;
    let mut inside = 0;
    for seed in 0..trials {
        let rec = Simulation {
            poses: 40,
            cone_deg: 25.0,
            noise: 0.3,
            rot_noise_deg: 0.0,
            seed: 500_000 + seed,
            ..Simulation::default()
        }
        .generate::<Tracker>();
        let cal = Calibration::from_poses(&rec.poses).unwrap();
        let d = cal.tip.coords - rec.tip.coords;
        let m2 = d.dot(&(cal.tip_covariance.try_inverse().unwrap() * d));
        if m2 <= cal.tip_ellipsoid(0.95).radius_squared {
            inside += 1;
        }
    }
    let sd = (trials as f64 * 0.95 * 0.05).sqrt();
    assert!(
        (inside as f64 - 0.95 * trials as f64).abs() <= 3.0 * sd,
        "{inside} of {trials} inside (want 950 +- {:.0})",
        3.0 * sd
    );
}

/// `[v]x [v]x^T` for the plain bound.
fn cross_outer(v: [f64; 3]) -> [[f64; 3]; 3] {
    let c = [[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]];
    let mut o = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            o[i][j] = (0..3).map(|k| c[i][k] * c[j][k]).sum();
        }
    }
    o
}

/// The plain Fisher information of `[pivot; tip]`: `sum J_i^T Sigma_i^-1 J_i` with
/// `J_i = [-I | R_i]` and `Sigma_i = s_t^2 I + s_r^2 [R_i tip]x [R_i tip]x^T`; also the
/// generalised least squares answer of those weights (`x = F^-1 sum J^T W (-t_i)`).
fn plain_fisher(poses: &[PlainPose], tip: [f64; 3], st: f64, sr: f64) -> ([[f64; 6]; 6], [f64; 6]) {
    let mut f = [[0.0; 6]; 6];
    let mut g = [0.0; 6];
    for p in poses {
        let v = [0, 1, 2].map(|i| (0..3).map(|j| p.r[i][j] * tip[j]).sum::<f64>());
        let co = cross_outer(v);
        let sigma = [0, 1, 2]
            .map(|i| [0, 1, 2].map(|j| st * st * f64::from(u8::from(i == j)) + sr * sr * co[i][j]));
        let w = invert(sigma);
        // J columns: pivot -> -e_k, tip -> R[.][k].
        let j = |row: usize, col: usize| -> f64 {
            if col < 3 {
                -f64::from(u8::from(row == col))
            } else {
                p.r[row][col - 3]
            }
        };
        for a in 0..6 {
            for b in 0..6 {
                let mut s = 0.0;
                for r1 in 0..3 {
                    for r2 in 0..3 {
                        s += j(r1, a) * w[r1][r2] * j(r2, b);
                    }
                }
                f[a][b] += s;
            }
            let mut s = 0.0;
            for r1 in 0..3 {
                for r2 in 0..3 {
                    s += j(r1, a) * w[r1][r2] * -p.t[r2];
                }
            }
            g[a] += s;
        }
    }
    let inv = invert(f);
    let mut x = [0.0; 6];
    for a in 0..6 {
        for b in 0..6 {
            x[a] += inv[a][b] * g[b];
        }
    }
    (f, x)
}

/// The Cramér–Rao bound with rotation noise: equal to the plain formula, and an honest
/// yardstick: generalised least squares with the true noise (computed plainly here)
/// attains it, so its errors normalised by the bound have mean 3 (chi-square, 3 dof)
/// over 400 recordings (sd of that mean 0.12; band 3 +- 0.45). A bound that left out
/// the rotation noise (a mean near 8 here) or was off by half fails.
#[test]
fn crb_with_rotation_noise_equals_the_plain_formula_and_is_attained() {
    let (st, sr_deg) = (0.2, 0.1);
    let noise = NoiseModel::from_degrees(st, sr_deg);
    let trials = 400;
    let mut sum_m2 = 0.0;
    let mut sum_m2_trans_only = 0.0;
    for seed in 0..trials {
        let rec = noisy(700_000 + seed, 150, st, sr_deg);
        let tip = rec.tip.coords;
        let pp = plain(&rec.poses);
        let bound = tip_bound(&rec.poses, &tip, &noise).unwrap();
        let (f, x) = plain_fisher(&pp, [tip.x, tip.y, tip.z], st, sr_deg.to_radians());
        let inv = invert(f);
        let plain_bound = Matrix3::from_fn(|i, j| inv[3 + i][3 + j]);
        assert!(
            (bound - plain_bound).norm() < 1e-9 * plain_bound.norm(),
            "bound {bound} vs plain {plain_bound}"
        );
        let e = Vector3::new(x[3], x[4], x[5]) - tip;
        sum_m2 += e.dot(&(bound.try_inverse().unwrap() * e));
        let trans_only = tip_bound(&rec.poses, &tip, &NoiseModel::from_degrees(st, 0.0)).unwrap();
        sum_m2_trans_only += e.dot(&(trans_only.try_inverse().unwrap() * e));
    }
    let mean = sum_m2 / trials as f64;
    assert!(
        (mean - 3.0).abs() < 0.45,
        "normalised error {mean} (want 3)"
    );
    let without = sum_m2_trans_only / trials as f64;
    assert!(without > 4.5, "the rotation noise matters here: {without}");
}
