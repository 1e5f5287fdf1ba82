//! Several divots through the engine: solved as one tip and one pivot per divot when
//! asked (the divots, the tip and the residual figures against the simulation and a
//! second computation from the report's own answer), the tracker's accuracy moving every
//! divot alike, and without multi-pivot, refused by the default estimator but warned
//! about by the others.

use pivotcal_core::{PhantomRecording, PhantomRegistration, Warning};
use pivotcal_engine::{calibrate, Error, Method, Options, Poses, Robust};

fn phantom(seed: u64) -> (Poses, PhantomRecording) {
    let rec = PhantomRegistration {
        divots: 5,
        seed,
        ..PhantomRegistration::default()
    }
    .generate(None);
    let poses = Poses::new("phantom", &rec.tool);
    (poses, rec)
}

fn multi() -> Options {
    Options {
        multi_pivot: true,
        ..Options::default()
    }
}

/// The divots in order of visit and the tip near the truth; each segment inside one
/// visit and every visit found; the poses counted per divot; and the residual figures
/// those of the report's tip and pivots on the segments' poses, computed here.
#[test]
fn several_divots_give_one_tip_and_a_pivot_each() {
    let (poses, rec) = phantom(3);
    let r = calibrate(&poses, &multi()).unwrap();
    let mp = r.multi_pivot.as_ref().expect("a multi-pivot answer");
    assert_eq!(mp.pivots.len(), rec.pivots.len());
    for (found, truth) in mp.pivots.iter().zip(&rec.pivots) {
        assert!((found - truth).norm() < 0.5, "{found:?} {truth:?}");
    }
    assert!((r.tip - rec.tip.coords).norm() < 0.5, "{:?}", r.tip);
    assert!((r.pivot - rec.pivots[0]).norm() < 0.5);
    for d in &mp.pivot_distances {
        let truth = (rec.pivots[d.from] - rec.pivots[d.to]).norm();
        let sd = d.distance_sd.expect("an sd");
        assert!(
            (d.distance - truth).abs() < 5.0 * sd + 1e-3,
            "{d:?} {truth}"
        );
    }
    // Segments: within the visit of their divot; every divot visited.
    for s in &mp.segments {
        // Within a frame or two: the first frames of a transit still touch the divot.
        let (a, b) = rec.visits[s.pivot];
        assert!(s.first + 2 >= a && s.last <= b + 2, "{s:?} in {:?}", (a, b));
    }
    let mut ss = 0.0;
    let mut n = 0usize;
    let mut max = 0.0f64;
    let mut per = vec![0usize; mp.pivots.len()];
    for s in &mp.segments {
        for p in &rec.tool[s.first..=s.last] {
            let d = (p.rotation() * r.tip + p.translation() - mp.pivots[s.pivot]).norm();
            ss += d * d;
            max = max.max(d);
            n += 1;
        }
        per[s.pivot] += s.last - s.first + 1;
    }
    assert_eq!(per, mp.pivot_poses);
    assert_eq!(r.poses_used, n);
    let rms = (ss / n as f64).sqrt();
    assert!(
        (r.rms_distance - rms).abs() < 1e-9 * rms,
        "{} {rms}",
        r.rms_distance
    );
    assert!((r.max_distance - max).abs() < 1e-9 * max);
    // Frames outside any divot (transit, stillness) are left out, not rejected.
    let resting: usize = rec.visits.iter().map(|(a, b)| b - a + 1).sum();
    assert!(n <= resting && 10 * n >= 9 * resting, "{n} of {resting}");
    assert_eq!(r.poses_trimmed, rec.tool.len() - n);
    assert!(r
        .warnings
        .iter()
        .any(|w| matches!(w, Warning::Divots { divots: 5, .. })));
}

/// A tracker's stated accuracy adds its constant part, `rms^2 / 3` per coordinate, to
/// every divot alike: each divot's variances grow by that, and the distances between
/// divots, where it cancels, keep their standard deviations.
#[test]
fn the_trackers_accuracy_moves_every_divot_alike() {
    let (poses, _) = phantom(4);
    let plain = calibrate(&poses, &multi()).unwrap();
    let rms = 0.3;
    let with = calibrate(
        &poses,
        &Options {
            tracker_accuracy: Some(rms),
            ..multi()
        },
    )
    .unwrap();
    let (a, b) = (plain.multi_pivot.unwrap(), with.multi_pivot.unwrap());
    assert_eq!(a.pivots, b.pivots);
    let constant = rms * rms / 3.0;
    for (ca, cb) in a.pivot_covariances.iter().zip(&b.pivot_covariances) {
        let grown = cb - ca;
        for i in 0..3 {
            for j in 0..3 {
                let expected = if i == j { constant } else { 0.0 };
                assert!((grown[(i, j)] - expected).abs() < 1e-9, "{grown}");
            }
        }
    }
    let grown = with.pivot_covariance - plain.pivot_covariance;
    assert!((grown[(1, 1)] - constant).abs() < 1e-9);
    for (da, db) in a.pivot_distances.iter().zip(&b.pivot_distances) {
        let (sa, sb) = (da.distance_sd.unwrap(), db.distance_sd.unwrap());
        assert!((sa - sb).abs() < 1e-9 * sa, "{sa} {sb}");
    }
    // The tip's covariance grows too (the field's gradient acts through the rotations).
    assert!(with.tip_covariance.trace() > plain.tip_covariance.trace());
    let u = with.uncertainty.as_ref().unwrap();
    assert_eq!(u.tracker_accuracy, Some(rms));
}

/// Without multi-pivot, one pivot cannot fit a phantom registration: the default
/// estimator refuses it as several divots; the plain least squares and the two-step
/// answer with a warning that names the divots and their spacing; the robust search
/// answers flagged by its large residuals, and trimming with one divot's poses.
#[test]
fn several_divots_are_refused_by_default_and_warned_about_otherwise() {
    let (poses, rec) = phantom(5);
    match calibrate(&poses, &Options::default()) {
        Err(Error::NoCalibration {
            source: pivotcal_core::CalibrationError::SeveralDivots { divots, .. },
            ..
        }) => assert_eq!(divots, rec.pivots.len()),
        other => panic!("{other:?}"),
    }
    let spacing: Vec<f64> = rec
        .pivots
        .windows(2)
        .map(|w| (w[1] - w[0]).norm())
        .collect();
    let closest = spacing.iter().copied().fold(f64::INFINITY, f64::min);
    for options in [
        Options {
            robust: Robust::None,
            ..Options::default()
        },
        Options {
            method: Method::TwoStep,
            ..Options::default()
        },
    ] {
        let what = format!("{:?} {:?}", options.method, options.robust);
        let r = calibrate(&poses, &options).unwrap_or_else(|e| panic!("{what}: {e}"));
        let w = r
            .warnings
            .iter()
            .find_map(|w| match *w {
                Warning::SeveralDivots {
                    divots, nearest, ..
                } => Some((divots, nearest)),
                _ => None,
            })
            .unwrap_or_else(|| panic!("{what}: {:?}", r.warnings));
        assert_eq!(w.0, rec.pivots.len(), "{what}");
        assert!((w.1 - closest).abs() < 2.0, "{what}: {w:?} {spacing:?}");
    }
    // The robust search: an answer that mixes the divots' poses (tens of millimetres
    // off, with an ellipsoid as wide), flagged by its residuals and named for what it
    // is, several divots.
    let ransac = Options {
        robust: Robust::Ransac,
        ..Options::default()
    };
    let r = calibrate(&poses, &ransac).unwrap();
    assert!(
        r.warnings
            .iter()
            .any(|w| matches!(w, Warning::LargeResiduals { .. })),
        "{:?}",
        r.warnings
    );
    assert!(
        r.warnings.iter().any(
            |w| matches!(w, Warning::SeveralDivots { divots, .. } if *divots == rec.pivots.len())
        ),
        "{:?}",
        r.warnings
    );
    // Trimming keeps one stretch inside one divot's visit: the true tip.
    let trim = Options {
        trim: true,
        ..Options::default()
    };
    let r = calibrate(&poses, &trim).unwrap();
    let t = r.trimmed.as_ref().expect("a trim");
    assert!(
        rec.visits
            .iter()
            .any(|&(a, b)| t.first_kept + 2 >= a && t.last_kept <= b + 2),
        "{t:?} {:?}",
        rec.visits
    );
    assert!((r.tip - rec.tip.coords).norm() < 1.0, "{:?}", r.tip);
}
