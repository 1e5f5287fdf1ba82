//! The simulations keep the layout, the motion and the slips they promise (the other
//! tests' truth rests on them), and the multi-pivot fit's noise accounting against a
//! plain recomputation from its own segments.

use nalgebra::{Matrix3, Vector3};
use pivotcal_core::segment;
use pivotcal_core::{PhantomRegistration, Pose, ReferenceMotion, Simulation, Tracker};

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

/// The slips are the fraction asked for and of the size asked for: of 4000 poses with
/// `outlier_fraction` 0.25 the count slipped is binomial, 1000 +- 82 (three sd); without
/// noise each slipped pose's tip is 2-20 units from the pivot and every other one's is
/// on it.
#[test]
fn slips_come_in_the_fraction_and_size_asked_for() {
    let rec = Simulation {
        poses: 4000,
        outlier_fraction: 0.25,
        noise: 0.0,
        rot_noise_deg: 0.0,
        seed: 9,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let slipped = rec.slipped.iter().filter(|&&s| s).count();
    let band = 3.0 * (4000.0f64 * 0.25 * 0.75).sqrt();
    assert!(
        (slipped as f64 - 1000.0).abs() <= band,
        "{slipped} slipped, want 1000 +- {band:.0}"
    );
    for (p, &s) in rec.poses.iter().zip(&rec.slipped) {
        let off = (p.rotation() * rec.tip.coords + p.translation() - rec.pivot.coords).norm();
        if s {
            assert!((2.0 - 1e-9..=20.0 + 1e-9).contains(&off), "slip of {off}");
        } else {
            assert!(off < 1e-9, "clean pose {off} off the pivot");
        }
    }
}

/// A phantom carrying a moving reference, without noise or jitter: the stylus held
/// still before the first divot and after the last does not move in the tracker's
/// frame while the reference drifts under it; the reference drifts by `translation`
/// and turns by `rotation_deg` from the first frame to the last, along the path of
/// [`Simulation::generate_with_reference`] (frame by frame the same reference poses).
#[test]
fn a_moving_phantom_drifts_under_a_still_stylus() {
    let motion = ReferenceMotion {
        noise: 0.0,
        rot_noise_deg: 0.0,
        ..ReferenceMotion::default()
    };
    let ph = PhantomRegistration {
        noise: 0.0,
        rot_noise_deg: 0.0,
        seed: 3,
        ..PhantomRegistration::default()
    };
    let rec = ph.generate(Some(&motion));
    let reference = rec.reference.as_ref().unwrap();
    let n = rec.tool.len();
    let k = ph.stationary;
    for held in [&rec.tool[..k], &rec.tool[n - k..]] {
        for p in held {
            assert!((p.translation() - held[0].translation()).norm() < 1e-9);
            assert!((p.rotation() - held[0].rotation()).amax() < 1e-12);
        }
    }
    let (a, b) = (&reference[0], &reference[n - 1]);
    let moved = (b.translation() - a.translation()).norm();
    assert!((moved - motion.translation).abs() < 1e-9, "drift {moved}");
    let turned = (((a.rotation().transpose() * b.rotation()).trace() - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    assert!((turned - motion.rotation_deg).abs() < 1e-6, "turn {turned}");
    // Steadily: by the held frames' share of it while the stylus is held.
    let early = (reference[k - 1].translation() - a.translation()).norm();
    let share = motion.translation * (k - 1) as f64 / (n - 1) as f64;
    assert!((early - share).abs() < 1e-9, "{early} vs {share}");
    let same = Simulation {
        poses: n,
        ..Simulation::default()
    }
    .generate_with_reference(&motion);
    for (i, (p, q)) in reference.iter().zip(&same.reference).enumerate() {
        assert!(
            (p.translation() - q.translation()).norm() < 1e-9
                && (p.rotation() - q.rotation()).amax() < 1e-12,
            "frame {i}: the phantom's reference is off the path"
        );
    }
}

/// The divots rise and fall by up to a tenth of each step: over 210 steps the height
/// change as a fraction of the step spans -0.1 to 0.1 (uniform: both extremes within
/// 0.01 of the ends unless something is wrong, probability about 2 * 0.95^210 = 4e-5).
#[test]
fn divots_rise_and_fall_within_a_tenth_of_the_step() {
    let mut slopes = Vec::new();
    for seed in 0..30 {
        let rec = PhantomRegistration {
            seed,
            ..PhantomRegistration::default()
        }
        .generate(None);
        for w in rec.pivots.windows(2) {
            let d = w[1] - w[0];
            let slope = d.z / d.norm();
            assert!(slope.abs() <= 0.1 + 1e-12, "seed {seed}: slope {slope}");
            slopes.push(slope);
        }
    }
    let min = slopes.iter().copied().fold(f64::INFINITY, f64::min);
    let max = slopes.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!(min < -0.09 && max > 0.09, "slopes only {min} to {max}");
}

/// The sweep in a divot is smooth: from one frame to the next the shaft turns by at
/// most what two tilt angles of amplitude `sweep/2`, each at most 1.5 cycles a visit of
/// at least `dwell.0` frames, allow: `sqrt(2) * sweep/2 * 2 pi * 1.5 / (dwell.0 - 1)`
/// (3.8 degrees for the default).
#[test]
fn the_sweep_turns_the_shaft_smoothly_from_frame_to_frame() {
    for seed in 0..10 {
        let ph = PhantomRegistration {
            seed,
            noise: 0.0,
            rot_noise_deg: 0.0,
            ..PhantomRegistration::default()
        };
        let rec = ph.generate(None);
        let shaft = rec.tip.coords.normalize();
        let bound = 2f64.sqrt() * ph.sweep_deg.1 / 2.0 * std::f64::consts::TAU * 1.5
            / (ph.dwell.0 - 1) as f64
            + 1e-6;
        for &(first, last) in &rec.visits {
            for w in rec.tool[first..=last].windows(2) {
                let (a, b) = (w[0].rotation() * shaft, w[1].rotation() * shaft);
                let turn = a.dot(&b).clamp(-1.0, 1.0).acos().to_degrees();
                assert!(
                    turn <= bound,
                    "seed {seed}: {turn} deg in a frame > {bound}"
                );
            }
        }
    }
}

/// The multi-pivot covariances hold together as the model says: `pivot_k - Rbar_k tip`
/// is `tbar_k`, the mean of divot k's `n_k` translations, independent of the tip, so
/// `C_kk - C_kt Rbar_k^T - Rbar_k C_kt^T + Rbar_k C_tt Rbar_k^T = sigma^2 I / n_k`.
#[test]
fn multi_pivot_covariances_hold_together() {
    let rec = PhantomRegistration {
        seed: 7,
        ..PhantomRegistration::default()
    }
    .generate(None);
    let mp = segment::multi_pivot(&rec.tool).unwrap();
    let ctt = mp.tip_covariance();
    for k in 0..mp.pivots.len() {
        let rb = mp.mean_rotations[k];
        let ckt = mp.pivot_tip_covariance(k);
        let c = mp.pivot_covariance(k, k) - ckt * rb.transpose() - rb * ckt.transpose()
            + rb * ctt * rb.transpose();
        let want = mp.residual_variance / mp.pivot_poses[k] as f64;
        assert!(
            (c - Matrix3::identity() * want).amax() <= 1e-9 * want,
            "divot {k}: {c} vs {want} I"
        );
    }
}

/// The tip settling into a divot and lifting off stays within the cut limit of the
/// stretch for a frame, a few noise levels off: lifted 6 noise levels (0.6 at 0.1) at
/// the first and last frame of each visit, those frames are not in the divots' segments
/// (they lie within the 2.5-level edge of the centre in under one case in 4000).
#[test]
fn frames_settling_in_and_lifting_off_are_not_in_a_divot() {
    let ph = PhantomRegistration {
        seed: 11,
        noise: 0.1,
        rot_noise_deg: 0.0,
        ..PhantomRegistration::default()
    };
    let mut rec = ph.generate(None);
    for &(first, last) in &rec.visits {
        for i in [first, last] {
            let p = &rec.tool[i];
            rec.tool[i] =
                Pose::new(*p.rotation(), p.translation() + Vector3::new(0.0, 0.0, 0.6)).unwrap();
        }
    }
    let mp = segment::multi_pivot(&rec.tool).unwrap();
    assert_eq!(mp.pivots.len(), ph.divots);
    for s in &mp.segments {
        let v = rec
            .visits
            .iter()
            .find(|v| v.0 <= s.first && s.last <= v.1)
            .unwrap_or_else(|| panic!("segment {s:?} not within a visit"));
        assert!(
            s.first > v.0 && s.last < v.1,
            "segment {s:?} holds an end of visit {v:?}"
        );
    }
}

/// A stay in a divot broken twice (a frame 30 units off, a tracking glitch) is three
/// stretches whose centres agree: still one divot, the glitches left out, every divot
/// where the phantom has it (0.2 noise over 80-100 frames: hundredths off, 1 is far).
#[test]
fn a_stay_broken_by_two_glitches_is_still_one_divot() {
    let ph = PhantomRegistration {
        seed: 13,
        ..PhantomRegistration::default()
    };
    let mut rec = ph.generate(None);
    let (first, last) = rec.visits[3];
    let glitches = [first + (last - first) / 3, first + 2 * (last - first) / 3];
    for i in glitches {
        let p = &rec.tool[i];
        rec.tool[i] = Pose::new(
            *p.rotation(),
            p.translation() + Vector3::new(30.0, 0.0, 0.0),
        )
        .unwrap();
    }
    let mp = segment::multi_pivot(&rec.tool).unwrap();
    assert_eq!(mp.pivots.len(), ph.divots, "{:?}", mp.segments);
    for g in glitches {
        assert!(mp.trimmed.contains(&g), "glitch {g} in a divot");
    }
    for (k, (p, truth)) in mp.pivots.iter().zip(&rec.pivots).enumerate() {
        assert!(
            (p - truth).norm() < 1.0,
            "divot {k} off by {}",
            (p - truth).norm()
        );
    }
}

/// One divot on a reference drifting 100 mm during the recording, seen in the tracker's
/// frame, is cut by the multi-pivot fit into a chain of short "divots"; but it is one
/// divot that moves, not several visited in turn (the simulation has one), and the tip
/// drifts within each piece, so no several-divots warning is given.
#[test]
fn a_drifting_divot_is_not_several_divots() {
    for seed in 0..3 {
        let rec = Simulation {
            poses: 500,
            seed,
            ..Simulation::default()
        }
        .generate_with_reference(&ReferenceMotion::default());
        let mp = segment::multi_pivot(&rec.tool).unwrap();
        assert!(
            mp.pivots.len() >= 2,
            "seed {seed}: {} pieces",
            mp.pivots.len()
        );
        let w = segment::several_divots(&rec.tool);
        assert!(w.is_none(), "seed {seed}: {w:?}");
    }
}

/// The shaft tilts within `cone_deg` of the vertical, the tip pointing down (-Z), for
/// any tool: without noise, the angle between each pose's shaft and -Z is at most the
/// cone's half-angle, with tips along the tool's z (the default), x and a slanted one.
#[test]
fn the_shaft_points_down_within_the_cone_for_any_tip() {
    for (k, tip) in [[12.5, -7.25, 198.0], [200.0, 0.0, 0.0], [0.0, -150.0, 40.0]]
        .into_iter()
        .enumerate()
    {
        let sim = Simulation {
            poses: 300,
            cone_deg: 20.0,
            noise: 0.0,
            rot_noise_deg: 0.0,
            tip,
            seed: 30 + k as u64,
            ..Simulation::default()
        };
        let shaft = Vector3::from(tip).normalize();
        let cos_max = 20f64.to_radians().cos();
        for p in &sim.generate::<Tracker>().poses {
            let down = -(p.rotation() * shaft).z;
            assert!(down >= cos_max - 1e-12, "tip {tip:?}: cos {down} to -Z");
        }
    }
}

/// After the last divot the stylus is carried straight to where it is held, 60 above
/// and 40 aside of that divot: without noise, the tip of every later frame is at most
/// `sqrt(60^2 + 40^2)` = 72.1 from the last divot, and each frame farther than the one
/// before (the carry eases in and out along the line, never back).
#[test]
fn after_the_last_divot_the_tip_is_carried_to_the_hold() {
    for seed in 0..5 {
        let ph = PhantomRegistration {
            seed,
            noise: 0.0,
            rot_noise_deg: 0.0,
            ..PhantomRegistration::default()
        };
        let rec = ph.generate(None);
        let last = *rec.pivots.last().unwrap();
        let (_, end) = *rec.visits.last().unwrap();
        let hold = (60f64 * 60.0 + 40.0 * 40.0).sqrt();
        let mut before = 0.0;
        for (i, p) in rec.tool.iter().enumerate().skip(end + 1) {
            let d = (p.rotation() * rec.tip.coords + p.translation() - last).norm();
            assert!(
                d <= hold + 1e-9,
                "seed {seed}: frame {i} at {d} from the divot"
            );
            assert!(
                d >= before - 1e-9,
                "seed {seed}: frame {i} back to {d} from {before}"
            );
            before = d;
        }
        assert!(
            (before - hold).abs() < 1e-9,
            "seed {seed}: held at {before}"
        );
    }
}

/// The standard deviation of each divot-to-divot distance, from the model's own
/// decomposition: `p_k = tbar_k + Rbar_k tip` with the means `tbar_k` independent of
/// each other and of the tip, so `p_a - p_b = (tbar_a - tbar_b) + (Rbar_a - Rbar_b) tip`
/// and along the unit direction `u` between them
/// `Var = sigma^2 (1/n_a + 1/n_b) + u^T (Rbar_a - Rbar_b) C_tt (Rbar_a - Rbar_b)^T u`.
/// The tip's error moves the divots together (the cross-covariance), which this sum
/// takes away where a sum of the two divots' own variances would not.
#[test]
fn divot_distance_sd_from_the_shared_tip() {
    let rec = PhantomRegistration {
        seed: 17,
        ..PhantomRegistration::default()
    }
    .generate(None);
    let mp = segment::multi_pivot(&rec.tool).unwrap();
    assert!(mp.distances.len() >= 20);
    let ctt = mp.tip_covariance();
    for d in &mp.distances {
        let (a, b) = (d.from, d.to);
        let u = (mp.pivots[a] - mp.pivots[b]).normalize();
        let dr = mp.mean_rotations[a] - mp.mean_rotations[b];
        let means = mp.residual_variance
            * (1.0 / mp.pivot_poses[a] as f64 + 1.0 / mp.pivot_poses[b] as f64);
        let var = means + u.dot(&(dr * ctt * dr.transpose() * u));
        assert!(
            (d.sd - var.sqrt()).abs() <= 1e-9 * var.sqrt(),
            "{a}-{b}: sd {} vs {}",
            d.sd,
            var.sqrt()
        );
    }
}

/// The stylus moves continuously between its holds and the divots: in a noise-free
/// registration no frame's tip is more than 15 units from the last frame's. By hand:
/// the longest transit is the last, from the last divot to 60 above and 40 aside
/// (72 units), in at least 10 frames (11 steps), and a smoothstep's top speed is 1.5
/// times its mean, so 1.5 x 72 / 11 = 9.8; the arc of up to 15 units over the other
/// transits (into each divot) adds at most 15 pi / 11 = 4.3 a step, so 14.1 at most;
/// a divot's frames keep the tip still.
#[test]
fn the_simulated_stylus_moves_continuously() {
    for seed in 0..5 {
        let rec = PhantomRegistration {
            seed,
            noise: 0.0,
            rot_noise_deg: 0.0,
            ..PhantomRegistration::default()
        }
        .generate(None);
        let tips: Vec<Vector3<f64>> = rec
            .tool
            .iter()
            .map(|p| p.rotation() * rec.tip.coords + p.translation())
            .collect();
        for (i, w) in tips.windows(2).enumerate() {
            let step = (w[1] - w[0]).norm();
            assert!(step < 15.0, "seed {seed}: frame {} moves {step}", i + 1);
        }
    }
}

/// A tool whose frame has its origin at the tip (tip zero) is simulated too: every
/// pose is finite and, in each visit, the tool's origin sits in the divot (no noise,
/// so to rounding).
#[test]
fn a_phantom_registration_with_the_tip_at_the_tool_origin() {
    let rec = PhantomRegistration {
        tip: [0.0; 3],
        noise: 0.0,
        rot_noise_deg: 0.0,
        ..PhantomRegistration::default()
    }
    .generate(None);
    assert!(rec.tool.iter().all(|p| p
        .rotation()
        .iter()
        .chain(p.translation().iter())
        .all(|x| x.is_finite())));
    for (&(first, last), pivot) in rec.visits.iter().zip(&rec.pivots) {
        for p in &rec.tool[first..=last] {
            assert!((p.translation() - pivot).norm() < 1e-9, "{first}-{last}");
        }
    }
}

/// The stylus is carried between divots, lifted off the phantom rather than dragged
/// across it: some frame of each transit from one divot to the next has the tip well
/// above both (the path arcs 15 units over the straight line at mid-transit, and two
/// divots differ in height by at most a tenth of their spacing, 5 units, so the top of
/// the arc is over 12 units above the higher; 5 is asked).
#[test]
fn the_stylus_is_lifted_between_divots() {
    for seed in 0..5 {
        let rec = PhantomRegistration {
            seed,
            noise: 0.0,
            rot_noise_deg: 0.0,
            ..PhantomRegistration::default()
        }
        .generate(None);
        for k in 1..rec.visits.len() {
            let (from, to) = (rec.visits[k - 1].1, rec.visits[k].0);
            let floor = rec.pivots[k - 1].z.max(rec.pivots[k].z);
            let top = rec.tool[from + 1..to]
                .iter()
                .map(|p| (p.rotation() * rec.tip.coords + p.translation()).z)
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(
                top > floor + 5.0,
                "seed {seed}, transit {k}: top {top}, divots {floor}"
            );
        }
    }
}

/// The multi-pivot fit's RMS distance, recomputed from its own segments, tip and
/// divots: the root of the mean squared tip-to-divot distance over the poses used.
#[test]
fn multi_pivot_rms_distance_is_the_rms_over_the_poses_used() {
    let rec = PhantomRegistration {
        seed: 9,
        ..PhantomRegistration::default()
    }
    .generate(None);
    let mp = segment::multi_pivot(&rec.tool).unwrap();
    let (mut ss, mut used) = (0.0, 0usize);
    for s in &mp.segments {
        for p in &rec.tool[s.first..=s.last] {
            ss += (p.rotation() * mp.tip + p.translation() - mp.pivots[s.pivot]).norm_squared();
            used += 1;
        }
    }
    let want = (ss / used as f64).sqrt();
    assert!(
        (mp.rms_distance - want).abs() <= 1e-9 * want,
        "{} vs {want}",
        mp.rms_distance
    );
}

/// The stylus is held still, out of any divot, for exactly `stationary` frames after
/// the last visit: the frames carrying it there all move (none lands on the hold
/// early).
#[test]
fn the_end_hold_lasts_exactly_the_stationary_frames() {
    for seed in 0..5 {
        let ph = PhantomRegistration {
            seed,
            noise: 0.0,
            rot_noise_deg: 0.0,
            ..PhantomRegistration::default()
        };
        let rec = ph.generate(None);
        let last = rec.tool.last().unwrap();
        let still = rec
            .tool
            .iter()
            .rev()
            .take_while(|p| {
                p.rotation() == last.rotation() && p.translation() == last.translation()
            })
            .count();
        assert_eq!(still, ph.stationary, "seed {seed}");
    }
}

/// In a divot the hand turns the stylus slowly: from frame to frame the whole rotation
/// changes by no more than the shaft's sweep allows (as in the shaft test of
/// `simulated_phantom.rs`) plus the turn in the fingers, at most 20 degrees either way
/// at most once a visit, so `20 deg * 2 pi / (dwell - 1)` a frame.
#[test]
fn the_stylus_turns_slowly_about_its_shaft_in_a_divot() {
    for seed in 0..10 {
        let ph = PhantomRegistration {
            seed,
            noise: 0.0,
            rot_noise_deg: 0.0,
            ..PhantomRegistration::default()
        };
        let rec = ph.generate(None);
        let frames = (ph.dwell.0 - 1) as f64;
        let tau = std::f64::consts::TAU;
        let bound =
            2f64.sqrt() * ph.sweep_deg.1 / 2.0 * tau * 1.5 / frames + 20.0 * tau / frames + 1e-6;
        for &(first, last) in &rec.visits {
            for w in rec.tool[first..=last].windows(2) {
                let rel = w[0].rotation().transpose() * w[1].rotation();
                let angle = ((rel.trace() - 1.0) / 2.0)
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees();
                assert!(
                    angle <= bound,
                    "seed {seed}: {angle} deg in a frame > {bound}"
                );
            }
        }
    }
}
