//! Recordings one pivot cannot fit, through the engine with the default options: each
//! refused with its cause (several divots, a moved or drifting divot, two tools, no
//! pivot), and the legitimate ones beside them (slips the robust search finds, an
//! electromagnetic tracker's noise on a short tool, a narrow cone) still calibrated.

use nalgebra::{Rotation3, Vector3};
use pivotcal_core::{
    CalibrationError as C, DivotMotion, PhantomRegistration, Pose, ReferenceMotion, Simulation,
    Tool, Tracker,
};
use pivotcal_engine::{calibrate, Error, Options, Poses};
use rand::{Rng, SeedableRng};

fn refusal(poses: &Poses, options: &Options) -> C {
    match calibrate(poses, options) {
        Err(Error::NoCalibration { source, .. }) => source,
        Err(e) => panic!("not a refusal: {e}"),
        Ok(r) => panic!(
            "calibrated: tip {:?}, rms_distance {}, warnings {:?}",
            r.tip, r.rms_distance, r.warnings
        ),
    }
}

fn phantom(seed: u64, jitter: f64, reference: bool) -> Poses {
    let sim = PhantomRegistration {
        dwell: (70, 80),
        transit: (25, 40),
        stationary: 30,
        seed,
        ..PhantomRegistration::default()
    };
    let motion = ReferenceMotion {
        noise: jitter,
        rot_noise_deg: 0.05,
        ..ReferenceMotion::default()
    };
    let rec = sim.generate(Some(&motion));
    let mut poses = Poses::empty("phantom", "poses in memory");
    let refs = rec.reference.expect("a reference");
    for (t, r) in rec.tool.iter().zip(&refs) {
        poses.push(None, Ok(*t), reference.then_some(Ok(*r)));
    }
    poses
}

fn with_reference() -> Options {
    Options {
        reference: Some("reference".into()),
        ..Options::default()
    }
}

#[test]
fn a_phantom_registration_is_refused_as_several_divots() {
    for (seed, jitter) in [(7, 1.0), (8, 2.0), (9, 1.5), (10, 1.0)] {
        match refusal(&phantom(seed, jitter, true), &with_reference()) {
            C::SeveralDivots {
                divots,
                in_reference,
                ..
            } => {
                assert!((7..=9).contains(&divots), "seed {seed}: {divots} divots");
                assert!(in_reference);
            }
            other => panic!("seed {seed}: {other}"),
        }
    }
}

#[test]
fn a_phantom_moving_without_its_reference_is_refused_as_a_moved_divot() {
    match refusal(&phantom(7, 1.5, false), &Options::default()) {
        C::MovedDivot {
            motion: DivotMotion::Drifted { distance },
            in_reference: false,
            ..
        } => assert!(distance > 50.0, "{distance}"),
        other => panic!("{other}"),
    }
}

#[test]
fn a_bumped_divot_is_refused_as_moved() {
    let a = Simulation {
        poses: 300,
        seed: 3,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let b = Simulation {
        poses: 300,
        seed: 4,
        pivot: [432.0, -150.5, 1020.0],
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let all: Vec<_> = a.poses.iter().chain(&b.poses).copied().collect();
    match refusal(&Poses::new("bumped", &all), &Options::default()) {
        C::MovedDivot {
            motion: DivotMotion::Jumped { distance, at },
            ..
        } => {
            assert!((distance - 20.0).abs() < 1.0, "{distance}");
            assert!((295..=305).contains(&at), "{at}");
        }
        other => panic!("{other}"),
    }
    // As the Python package's test makes it: two recordings 60 mm apart, one after
    // the other.
    let at = |seed, x| {
        Simulation {
            poses: 300,
            seed,
            pivot: [x, 0.0, -1000.0],
            ..Simulation::default()
        }
        .generate::<Tracker>()
        .poses
    };
    let all: Vec<_> = at(1, 0.0).into_iter().chain(at(2, 60.0)).collect();
    match refusal(&Poses::new("bumped", &all), &Options::default()) {
        C::MovedDivot {
            motion: DivotMotion::Jumped { distance, .. },
            ..
        } => assert!((distance - 60.0).abs() < 1.0, "{distance}"),
        other => panic!("{other}"),
    }
}

#[test]
fn a_drifting_divot_is_refused_as_moved() {
    let d = Simulation {
        poses: 600,
        seed: 5,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let drifting: Vec<_> = d
        .poses
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let t = p.translation() + Vector3::new(30.0 * i as f64 / 600.0, 0.0, 0.0);
            Pose::from_rotation(&Rotation3::from_matrix_unchecked(*p.rotation()), t).unwrap()
        })
        .collect();
    match refusal(&Poses::new("drift", &drifting), &Options::default()) {
        C::MovedDivot {
            motion: DivotMotion::Drifted { distance },
            ..
        } => assert!((20.0..40.0).contains(&distance), "{distance}"),
        other => panic!("{other}"),
    }
}

#[test]
fn two_tools_interleaved_are_refused_as_two_tools() {
    let a = Simulation {
        poses: 400,
        seed: 8,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let b = Simulation {
        poses: 400,
        seed: 9,
        tip: [0.0, 5.0, 150.0],
        pivot: [200.0, 50.0, 900.0],
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let v: Vec<_> = a
        .poses
        .iter()
        .zip(&b.poses)
        .flat_map(|(x, y)| [*x, *y])
        .collect();
    match refusal(&Poses::new("two", &v), &Options::default()) {
        C::TwoTools { poses, tips, .. } => {
            assert_eq!(poses, [400, 400]);
            assert!((Vector3::from(tips[0]) - a.tip.coords).norm() < 0.5);
            assert!((Vector3::from(tips[1]) - b.tip.coords).norm() < 0.5);
        }
        other => panic!("{other}"),
    }
}

#[test]
fn free_hand_motion_is_refused() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut t = Vector3::new(0.0, 0.0, 1000.0);
    let mut r = Rotation3::identity();
    let mut v: Vec<Pose<Tool, Tracker>> = Vec::new();
    let mut step = || Vector3::from_fn(|_, _| rng.random::<f64>() - 0.5);
    for _ in 0..800 {
        t += step() * 6.0;
        r = Rotation3::new(step() * 0.06) * r;
        v.push(Pose::from_rotation(&r, t).unwrap());
    }
    match refusal(&Poses::new("free", &v), &Options::default()) {
        C::NoPivot { .. } | C::BeyondNoise { .. } => {}
        other => panic!("{other}"),
    }
}

#[test]
fn legitimate_recordings_still_calibrate() {
    let cases = [
        // Slips up to 70% of the poses: the robust search finds the divot's.
        Simulation {
            poses: 400,
            seed: 12,
            outlier_fraction: 0.7,
            ..Simulation::default()
        },
        // An electromagnetic tracker's 1 mm and 0.2 degrees on a 100 mm tool.
        Simulation {
            poses: 400,
            seed: 13,
            noise: 1.0,
            rot_noise_deg: 0.2,
            tip: [0.0, 0.0, 100.0],
            ..Simulation::default()
        },
        // A 15 degree cone, with that noise too.
        Simulation {
            poses: 400,
            seed: 14,
            cone_deg: 15.0,
            noise: 1.0,
            rot_noise_deg: 0.3,
            ..Simulation::default()
        },
    ];
    for sim in cases {
        let rec = sim.generate::<Tracker>();
        let r = calibrate(&Poses::new("ok", &rec.poses), &Options::default())
            .unwrap_or_else(|e| panic!("{sim:?}: {e}"));
        let e = r.tip - rec.tip.coords;
        let m2 = e.dot(&(r.tip_covariance.try_inverse().unwrap() * e));
        assert!(m2 < 16.3, "{sim:?}: Mahalanobis^2 {m2}");
    }
}
