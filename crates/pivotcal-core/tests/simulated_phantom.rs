//! The phantom simulation keeps the layout and the motion it promises (the multi-pivot
//! tests' truth rests on it), and the multi-pivot fit's noise accounting against a
//! plain recomputation from its own segments.

use nalgebra::Vector3;
use pivotcal_core::segment;
use pivotcal_core::PhantomRegistration;

/// Each divot lies within `spacing` of the one before, and the steps spread over the
/// range rather than bunching at one end.
#[test]
fn divots_are_spaced_as_configured() {
    let mut steps = Vec::new();
    for seed in 0..30 {
        let ph = PhantomRegistration {
            seed,
            ..PhantomRegistration::default()
        };
        let (lo, hi) = ph.spacing;
        let rec = ph.generate(None);
        assert_eq!(rec.pivots.len(), ph.divots);
        for w in rec.pivots.windows(2) {
            let d = (w[1] - w[0]).norm();
            assert!(
                d >= lo - 1e-9 && d <= hi + 1e-9,
                "seed {seed}: step {d} outside {lo}-{hi}"
            );
            steps.push(d);
        }
    }
    let min = steps.iter().copied().fold(f64::INFINITY, f64::min);
    let max = steps.iter().copied().fold(0.0, f64::max);
    // 210 uniform draws on a 10 mm range: the extremes are within 0.5 mm of its ends
    // unless something is wrong (probability about 2 * 0.95^210 = 4e-5).
    assert!(min < 40.5 && max > 49.5, "steps span only {min}-{max}");
}

/// While resting in a divot the shaft sweeps a cone of about `sweep_deg`: the largest
/// angle between two shaft directions of one visit is at most the sweep's diagonal and
/// at least a few degrees.
#[test]
fn each_visit_sweeps_the_configured_cone() {
    for seed in 0..10 {
        let ph = PhantomRegistration {
            seed,
            noise: 0.0,
            rot_noise_deg: 0.0,
            ..PhantomRegistration::default()
        };
        let rec = ph.generate(None);
        let shaft = rec.tip.coords.normalize();
        for &(first, last) in &rec.visits {
            let dirs: Vec<Vector3<f64>> = rec.tool[first..=last]
                .iter()
                .map(|p| p.rotation() * shaft)
                .collect();
            let mut widest: f64 = 0.0;
            for a in &dirs {
                for b in &dirs {
                    widest = widest.max(a.dot(b).clamp(-1.0, 1.0).acos().to_degrees());
                }
            }
            // Two tilt angles of amplitude sweep/2 each: the shaft stays within
            // sweep/2 * sqrt(2) of the base direction, so two of them within twice that.
            let bound = ph.sweep_deg.1 * 2f64.sqrt() + 0.5;
            assert!(
                widest <= bound,
                "seed {seed}: visit sweeps {widest} deg > {bound}"
            );
            assert!(
                widest >= 10.0,
                "seed {seed}: visit sweeps only {widest} deg"
            );
            // The tip stays in its divot while resting.
            for p in &rec.tool[first..=last] {
                let at = p.rotation() * rec.tip.coords + p.translation();
                let nearest = rec
                    .pivots
                    .iter()
                    .map(|q| (q - at).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    nearest < 1e-6,
                    "seed {seed}: tip {nearest} from every divot"
                );
            }
        }
    }
}

/// The multi-pivot fit's degrees of freedom and residual variance, recomputed from its
/// own segments, tip and divots: 3 per pose used, less the tip and each divot.
#[test]
fn multi_pivot_counts_its_degrees_of_freedom() {
    let ph = PhantomRegistration {
        seed: 5,
        ..PhantomRegistration::default()
    };
    let rec = ph.generate(None);
    let mp = segment::multi_pivot(&rec.tool).unwrap();
    let used: usize = mp.segments.iter().map(|s| s.last - s.first + 1).sum();
    assert_eq!(mp.dof, 3 * used - 3 - 3 * mp.pivots.len());
    let mut ss = 0.0;
    for s in &mp.segments {
        for p in &rec.tool[s.first..=s.last] {
            ss += (p.rotation() * mp.tip + p.translation() - mp.pivots[s.pivot]).norm_squared();
        }
    }
    let v = ss / mp.dof as f64;
    assert!(
        (mp.residual_variance - v).abs() <= 1e-9 * v,
        "{} vs {v}",
        mp.residual_variance
    );
    // And it is the simulation's noise: 0.2 per coordinate plus 0.02 deg at 200 mm.
    let lever = rec.tip.coords.norm() * 0.02f64.to_radians();
    let expected = 0.2f64.powi(2) + lever.powi(2) * 2.0 / 3.0;
    assert!(
        (v / expected - 1.0).abs() < 0.1,
        "variance {v}, noise put in {expected}"
    );
}
