//! The stored-tip check against recordings with a known tip and known noise.

use nalgebra::{Matrix3, Vector3};
use pivotcal_core::verify::{self, Request, Stored, Verdict, VerifyError};
use pivotcal_core::{Accumulator, Pose, Simulation, Tracker};

fn sum(sim: &Simulation) -> Accumulator<Tracker> {
    let mut acc = Accumulator::new();
    for p in &sim.generate::<Tracker>().poses {
        acc.add(p);
    }
    acc
}

fn stored(tip: Vector3<f64>) -> Stored {
    Stored {
        tip,
        tip_covariance: None,
        pivot: None,
    }
}

/// With the true tip stored, the noise estimate is the noise put in, every direction
/// the full-cone recording turned is observed, and no change is found.
#[test]
fn the_true_tip_is_unchanged_and_the_noise_is_measured() {
    let sim = Simulation {
        poses: 3000,
        noise: 0.2,
        rot_noise_deg: 0.0,
        seed: 3,
        ..Simulation::default()
    };
    let truth = Vector3::from(sim.tip);
    let c = verify::check(&sum(&sim), &stored(truth), &Request::default()).unwrap();
    // 9000 residual components: the sd's relative sd is under 1%.
    assert!((c.noise_sd - 0.2).abs() < 0.01, "noise_sd {}", c.noise_sd);
    assert_eq!(c.observed.len(), 3, "{:?}", c.observed);
    assert_eq!(c.verdict, Verdict::NoChangeDetected);
    assert!(c.interval.0 <= 1e-9, "{:?}", c.interval);
    assert_eq!(c.poses, 3000);
}

/// A tip moved by 2 mm across the shaft is found, with the interval around 2.
#[test]
fn a_moved_tip_is_found_with_its_distance() {
    let sim = Simulation {
        poses: 1000,
        noise: 0.2,
        rot_noise_deg: 0.0,
        seed: 4,
        ..Simulation::default()
    };
    let truth = Vector3::from(sim.tip);
    let shaft = truth.normalize();
    let across = shaft.cross(&Vector3::x()).normalize();
    let c = verify::check(
        &sum(&sim),
        &stored(truth + across * 2.0),
        &Request::default(),
    )
    .unwrap();
    assert_eq!(c.verdict, Verdict::Changed);
    assert!(c.interval.0 < 2.0 && c.interval.1 > 2.0, "{:?}", c.interval);
    assert!((c.noise_sd - 0.2).abs() < 0.02, "noise_sd {}", c.noise_sd);
}

/// Against the stored divot, with the true tip and the true divot stored, the noise
/// estimate is the noise put in (6000 residual components: the sd's relative sd is
/// about 1%, so 5% is far outside chance).
#[test]
fn against_the_true_divot_the_noise_is_measured() {
    let sim = Simulation {
        poses: 2000,
        noise: 0.2,
        rot_noise_deg: 0.0,
        seed: 5,
        ..Simulation::default()
    };
    let s = Stored {
        tip: Vector3::from(sim.tip),
        tip_covariance: None,
        pivot: Some((Vector3::from(sim.pivot), None)),
    };
    let c = verify::check(
        &sum(&sim),
        &s,
        &Request {
            same_divot: true,
            ..Request::default()
        },
    )
    .unwrap();
    assert_eq!(c.mode, verify::Mode::SameDivot);
    assert!((c.noise_sd - 0.2).abs() < 0.01, "noise_sd {}", c.noise_sd);
    assert_eq!(c.dof, 3 * 2000 - 3);
}

/// Three identical poses resting on the stored divot, without noise: every residual is
/// zero (small integers, so exactly), which leaves nothing to estimate the noise from,
/// in either mode; the check refuses rather than read a zero-width region.
#[test]
fn residuals_of_exactly_zero_give_no_noise_estimate() {
    let tip = Vector3::new(1.0, 2.0, 3.0);
    let t = Vector3::new(10.0, 20.0, 30.0);
    let mut acc = Accumulator::<Tracker>::new();
    for _ in 0..3 {
        acc.add(&Pose::new(Matrix3::identity(), t).unwrap());
    }
    let at_divot = Stored {
        tip,
        tip_covariance: None,
        // R tip + t with R = I.
        pivot: Some((Vector3::new(11.0, 22.0, 33.0), None)),
    };
    for same_divot in [false, true] {
        let request = Request {
            same_divot,
            ..Request::default()
        };
        assert_eq!(
            verify::check(&acc, &at_divot, &request),
            Err(VerifyError::NoNoiseEstimate),
            "same_divot {same_divot}"
        );
    }
}

/// A recording that only spins the tool about its shaft turns the two directions across
/// it and leaves the shaft itself unturned: a change of the tip along the shaft moves
/// the measured point as a moved divot would. The check observes two directions, names
/// the shaft (the true tip's direction) as unobserved with no rotation, and cannot say
/// the tip is within a tolerance.
#[test]
fn spin_about_the_shaft_leaves_the_shaft_unobserved() {
    let sim = Simulation {
        poses: 500,
        cone_deg: 0.0,
        spin_deg: 180.0,
        noise: 0.2,
        rot_noise_deg: 0.0,
        seed: 6,
        ..Simulation::default()
    };
    let truth = Vector3::from(sim.tip);
    let shaft = truth.normalize();
    let c = verify::check(
        &sum(&sim),
        &stored(truth),
        &Request {
            tolerance: Some(1.0),
            ..Request::default()
        },
    )
    .unwrap();
    assert_eq!(c.observed.len(), 2, "{:?}", c.observed);
    assert_eq!(c.verdict, Verdict::CannotTell);
    let unobserved: Vec<_> = c
        .reasons
        .iter()
        .filter_map(|r| match r {
            verify::Reason::Unobserved {
                directions,
                rotation_deg,
            } => Some((directions.clone(), rotation_deg.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(unobserved.len(), 1, "{:?}", c.reasons);
    let (dirs, deg) = &unobserved[0];
    assert_eq!(dirs.len(), 1);
    assert!(
        (Vector3::from(dirs[0]) - shaft).norm() < 1e-6,
        "{dirs:?} vs {shaft}"
    );
    assert!(deg[0] < 1e-3, "{deg:?}");
}

/// The nearest and farthest distance from the origin of an ellipsoid well off it
/// (centre (6, 2, 1), semi-axes 2, 1 and 1/2), against a brute-force search over its
/// surface on a 0.3 degree grid (which misses the extremes by less than 1e-4 here): the
/// farthest point is not along the centre's direction, so the quick bound
/// `|c| + sqrt(r2 s_max)` (8.40) overstates it (8.32).
#[test]
fn ellipsoid_interval_matches_a_brute_force_search() {
    use pivotcal_core::verify::interval_of_length;
    let c = [6.0, 2.0, 1.0];
    let s = [4.0, 1.0, 0.25];
    let (lo, hi) = interval_of_length(&c, &s, 1.0);
    let n = 600;
    let (mut near, mut far) = (f64::INFINITY, 0.0f64);
    for i in 0..=n {
        let th = std::f64::consts::PI * i as f64 / n as f64;
        for j in 0..2 * n {
            let ph = std::f64::consts::PI * j as f64 / n as f64;
            let u = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
            let d = (0..3)
                .map(|k| (c[k] + s[k].sqrt() * u[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            near = near.min(d);
            far = far.max(d);
        }
    }
    assert!(
        far <= hi + 1e-9 && hi - far < 1e-3,
        "farthest {hi} vs {far}"
    );
    assert!(
        near >= lo - 1e-9 && near - lo < 1e-3,
        "nearest {lo} vs {near}"
    );
}

/// A tolerance inside the confidence interval cannot be decided, and the reason says
/// the interval straddles it, with both ends and the tolerance: a tip moved 2 mm, its
/// interval found first with no tolerance, then asked about the interval's midpoint.
#[test]
fn a_tolerance_inside_the_interval_is_said_to_be_straddled() {
    let sim = Simulation {
        poses: 1000,
        noise: 0.2,
        rot_noise_deg: 0.0,
        seed: 4,
        ..Simulation::default()
    };
    let truth = Vector3::from(sim.tip);
    let across = truth.normalize().cross(&Vector3::x()).normalize();
    let s = stored(truth + across * 2.0);
    let acc = sum(&sim);
    let (lo, hi) = verify::check(&acc, &s, &Request::default())
        .unwrap()
        .interval;
    assert!(lo < hi, "{lo} {hi}");
    let tol = 0.5 * (lo + hi);
    let request = Request {
        tolerance: Some(tol),
        ..Request::default()
    };
    let c = verify::check(&acc, &s, &request).unwrap();
    assert_eq!(c.verdict, Verdict::CannotTell);
    assert!(
        c.reasons.contains(&verify::Reason::Straddles {
            lower: lo,
            upper: hi,
            tolerance: tol,
        }),
        "{:?}",
        c.reasons
    );
}

/// Against the stored divot, a stored divot's covariance `C_p` (and no stored tip
/// covariance) adds `Rbar^T C_p Rbar` to the change's covariance, the divot's error
/// seen in the tool frame through the mean rotation `Rbar` (computed here from the
/// poses): the same check without it differs by exactly that.
#[test]
fn a_stored_divot_covariance_enters_through_the_mean_rotation() {
    let sim = Simulation {
        poses: 400,
        noise: 0.2,
        rot_noise_deg: 0.0,
        seed: 6,
        ..Simulation::default()
    };
    let rec = sim.generate::<Tracker>();
    let mut acc = Accumulator::new();
    for p in &rec.poses {
        acc.add(p);
    }
    let rbar = rec
        .poses
        .iter()
        .map(|p| *p.rotation())
        .sum::<Matrix3<f64>>()
        / rec.poses.len() as f64;
    let cp = Matrix3::new(0.01, 0.002, 0.0, 0.002, 0.04, -0.003, 0.0, -0.003, 0.09);
    let with = |c: Option<Matrix3<f64>>| Stored {
        tip: rec.tip.coords,
        tip_covariance: None,
        pivot: Some((rec.pivot.coords, c)),
    };
    let request = Request {
        same_divot: true,
        ..Request::default()
    };
    let plain = verify::check(&acc, &with(None), &request).unwrap();
    let more = verify::check(&acc, &with(Some(cp)), &request).unwrap();
    let want = rbar.transpose() * cp * rbar;
    let got = more.covariance - plain.covariance;
    assert!((got - want).amax() <= 1e-12, "{got} vs {want}");
}
