//! Phantom registrations (a stylus visiting several divots on a phantom with a drifting,
//! jittering reference) through the engine: the divot-to-divot distances and their
//! reported standard deviations against a Monte Carlo over simulated recordings with a
//! known answer.

use pivotcal_core::{PhantomRegistration, ReferenceMotion};
use pivotcal_engine::{calibrate, Options, Poses};

fn recording(seed: u64, jitter: f64) -> (Poses, pivotcal_core::PhantomRecording) {
    let sim = PhantomRegistration {
        seed,
        ..PhantomRegistration::default()
    };
    let motion = ReferenceMotion {
        noise: jitter,
        ..ReferenceMotion::default()
    };
    let rec = sim.generate(Some(&motion));
    let mut poses = Poses::empty("phantom", "poses in memory");
    let reference = rec.reference.as_ref().expect("a reference");
    for (tool, r) in rec.tool.iter().zip(reference) {
        poses.push(None, Ok(*tool), Some(Ok(*r)));
    }
    (poses, rec)
}

fn options() -> Options {
    Options {
        multi_pivot: true,
        reference: Some("reference".into()),
        ..Options::default()
    }
}

/// Over many recordings, the distance errors divided by their reported standard
/// deviations have unit spread, and the tip's ellipsoids reach the truth at uniform
/// levels: neither is too small nor too large.
#[test]
fn distance_sd_matches_the_scatter_over_recordings() {
    let trials = 40;
    let mut z2 = Vec::new();
    let mut tip_m2 = Vec::new();
    for seed in 0..trials {
        let (poses, rec) = recording(1000 + seed, 1.0);
        let r = calibrate(&poses, &options()).expect("calibrates");
        let mp = r.multi_pivot.as_ref().expect("multi-pivot");
        assert_eq!(mp.pivots.len(), rec.pivots.len(), "seed {seed}");
        for d in &mp.pivot_distances {
            let truth = (rec.pivots[d.from] - rec.pivots[d.to]).norm();
            let sd = d.distance_sd.expect("an sd");
            z2.push(((d.distance - truth) / sd).powi(2));
        }
        let e = r.tip - rec.tip.coords;
        let inv = r.tip_covariance.try_inverse().unwrap();
        // The truth's distance follows the radius rule 3 F(3, dof): the level at which
        // the ellipsoid just reaches the truth is then uniform on (0, 1).
        let m2 = e.dot(&(inv * e));
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if pivotcal_core::confidence_radius_squared(mid, r.dof) < m2 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        tip_m2.push(0.5 * (lo + hi));
    }
    let rms_z = (z2.iter().sum::<f64>() / z2.len() as f64).sqrt();
    let mean_level = tip_m2.iter().sum::<f64>() / tip_m2.len() as f64;
    eprintln!(
        "rms z of distances {rms_z:.3}, mean level reaching the tip {mean_level:.3} (0.5 expected)"
    );
    assert!((0.8..1.25).contains(&rms_z), "rms z {rms_z}");
    // Uniform levels: mean 0.5, sd sqrt(1/12/40) = 0.046; three of them either side.
    assert!(
        (0.36..0.64).contains(&mean_level),
        "mean level {mean_level}"
    );
}
