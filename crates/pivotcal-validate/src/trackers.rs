//! Coverage against noise made the way trackers make it.
//!
//! The recordings come from `pivotcal-trackersim`, which shares no code with the
//! estimators: an optical stylus whose markers are seen with depth noise three times
//! the lateral, fitted per frame; a hand that moves smoothly; a tracker whose output
//! noise persists from frame to frame; an EM sensor; a field distortion. Each
//! condition calibrates many such recordings through the engine, exactly as the
//! command line does, and scores the reported 95% ellipsoid against the simulator's
//! true tip.

use nalgebra::Vector3;
use pivotcal_core::accuracy::TrackerKind;
use pivotcal_core::{confidence_radius_squared, Pose, Tool, Tracker};
use pivotcal_engine::{Method, Options, Poses, Report};
use pivotcal_trackersim::{Motion, Scenario};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// One tracker condition.
#[derive(Clone, Debug)]
pub struct TrackerCondition {
    /// A short name for tables.
    pub name: String,
    /// The recordings' scenario (the seed is set per recording).
    pub scenario: Scenario,
    /// The options of the calibration.
    pub method: Method,
    /// `--tracker-accuracy` given (the simulated field's RMS), or not.
    pub accuracy_given: bool,
    /// `--multi-pivot`.
    pub multi_pivot: bool,
}

/// The scores of one condition.
#[derive(Clone, Debug, PartialEq)]
pub struct Coverage {
    /// Recordings calibrated.
    pub recordings: usize,
    /// Recordings refused (not scored).
    pub refused: usize,
    /// Fraction of the scored recordings whose 95% ellipsoid holds the true tip.
    pub covered: f64,
    /// RMS tip error (3D, mm).
    pub rms_error: f64,
    /// Length of the mean tip error (mm).
    pub bias: f64,
    /// Mean squared Mahalanobis distance of the truth (3 when the covariance is right).
    pub mahalanobis: f64,
    /// Median reported 95% semi-axis, largest (mm).
    pub semi_axis: f64,
}

fn poses(rec: &pivotcal_trackersim::Recording) -> Vec<Pose<Tool, Tracker>> {
    rec.tool
        .iter()
        .flatten()
        .filter_map(|p| Pose::new(p.r, p.t).ok())
        .collect()
}

/// Calibrates one recording of a condition; `None` when refused.
pub fn calibrate_one(c: &TrackerCondition, seed: u64) -> Option<(Report, Vector3<f64>)> {
    let scenario = Scenario {
        seed,
        ..c.scenario.clone()
    };
    let rec = scenario.generate();
    let options = Options {
        method: c.method,
        tracker_accuracy: (c.accuracy_given && rec.distortion_rms > 0.0)
            .then_some(rec.distortion_rms),
        tracker_kind: match scenario.sensor {
            pivotcal_trackersim::Sensor::Em { .. } => TrackerKind::Electromagnetic,
            _ => TrackerKind::Optical,
        },
        multi_pivot: c.multi_pivot,
        ..Options::default()
    };
    let report = pivotcal_engine::calibrate(&Poses::new("sim", &poses(&rec)), &options).ok()?;
    Some((report, rec.tip))
}

/// Scores `recordings` recordings of a condition on `threads` threads.
pub fn coverage(c: &TrackerCondition, recordings: usize, threads: usize) -> Coverage {
    let next = AtomicUsize::new(0);
    let rows = Mutex::new(Vec::with_capacity(recordings));
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= recordings {
                    break;
                }
                let row = calibrate_one(c, 1_000_003 * k as u64 + 17).map(|(r, tip)| {
                    let err = r.tip - tip;
                    let m2 = r
                        .tip_covariance
                        .try_inverse()
                        .map_or(f64::INFINITY, |inv| (err.transpose() * inv * err)[0]);
                    let radius = confidence_radius_squared(0.95, r.dof);
                    let semi = r
                        .tip_ellipsoid
                        .as_ref()
                        .map_or(f64::NAN, |e| e.semi_axes[0]);
                    (err, m2, m2 <= radius, semi)
                });
                rows.lock().expect("no panic holds the lock").push(row);
            });
        }
    });
    let rows = rows.into_inner().expect("no panic holds the lock");
    let scored: Vec<_> = rows.iter().flatten().collect();
    let n = scored.len().max(1) as f64;
    let mut mean = Vector3::zeros();
    let mut sq = 0.0;
    let mut m2 = 0.0;
    let mut inside = 0usize;
    let mut semi: Vec<f64> = Vec::with_capacity(scored.len());
    for (e, m, ok, s) in &scored {
        mean += e / n;
        sq += e.norm_squared() / n;
        m2 += m / n;
        inside += usize::from(*ok);
        semi.push(*s);
    }
    semi.sort_by(f64::total_cmp);
    Coverage {
        recordings,
        refused: rows.len() - scored.len(),
        covered: inside as f64 / n,
        rms_error: sq.sqrt(),
        bias: mean.norm(),
        mahalanobis: m2,
        semi_axis: semi.get(semi.len() / 2).copied().unwrap_or(f64::NAN),
    }
}

fn optical(poses: usize, cone: f64, motion: Motion, rho: f64, distortion: f64) -> Scenario {
    Scenario {
        poses,
        cone_deg: cone,
        motion,
        noise_correlation: rho,
        distortion_rms: distortion,
        ..Scenario::ndi_stylus()
    }
}

/// The conditions of docs/accuracy.md's tracker table, in its order.
pub fn conditions() -> Vec<TrackerCondition> {
    let mut out = noise_and_motion();
    out.extend(systematic_error());
    out.extend(several_divots());
    out
}

/// One row of the table with one pivot.
fn row(name: &str, scenario: Scenario, method: Method, accuracy_given: bool) -> TrackerCondition {
    TrackerCondition {
        name: name.to_string(),
        scenario,
        method,
        accuracy_given,
        multi_pivot: false,
    }
}

/// The optical stylus with white or correlated noise, independent poses or a hand: what
/// the recording itself shows.
fn noise_and_motion() -> Vec<TrackerCondition> {
    let smooth = Motion::default;
    let d = Method::OneStep;
    vec![
        row(
            "optical, 6 independent poses, 30 deg",
            optical(6, 30.0, Motion::Independent, 0.0, 0.0),
            d,
            false,
        ),
        row(
            "optical, 12 independent poses, 30 deg",
            optical(12, 30.0, Motion::Independent, 0.0, 0.0),
            d,
            false,
        ),
        row(
            "optical, 50 independent poses, 15 deg",
            optical(50, 15.0, Motion::Independent, 0.0, 0.0),
            d,
            false,
        ),
        row(
            "optical, 50 independent poses, 40 deg",
            optical(50, 40.0, Motion::Independent, 0.0, 0.0),
            d,
            false,
        ),
        row(
            "optical, hand at 40 Hz, 500 poses",
            optical(500, 30.0, smooth(), 0.0, 0.0),
            d,
            false,
        ),
        row(
            "optical, hand, noise lag-1 0.5",
            optical(500, 30.0, smooth(), 0.5, 0.0),
            d,
            false,
        ),
        row(
            "optical, hand, noise lag-1 0.9",
            optical(500, 30.0, smooth(), 0.9, 0.0),
            d,
            false,
        ),
        row(
            "optical, hand, noise lag-1 0.98",
            optical(1000, 30.0, smooth(), 0.98, 0.0),
            d,
            false,
        ),
        row(
            "optical, hand, 200 poses at 20 Hz, lag-1 0.9",
            Scenario {
                rate_hz: 20.0,
                ..optical(200, 30.0, smooth(), 0.9, 0.0)
            },
            d,
            false,
        ),
        row(
            "weighted, hand, noise lag-1 0.9",
            optical(500, 30.0, smooth(), 0.9, 0.0),
            Method::Weighted,
            false,
        ),
        row(
            "weighted, 12 independent poses",
            optical(12, 30.0, Motion::Independent, 0.0, 0.0),
            Method::Weighted,
            false,
        ),
    ]
}

/// The tracker's systematic error (distortion, an EM sensor), with and without
/// `--tracker-accuracy`: what no single recording shows.
fn systematic_error() -> Vec<TrackerCondition> {
    let smooth = Motion::default;
    let d = Method::OneStep;
    vec![
        row(
            "EM sensor 0.7 mm, hand, no distortion",
            Scenario {
                distortion_rms: 0.0,
                poses: 500,
                ..Scenario::em_sensor()
            },
            d,
            false,
        ),
        row(
            "optical, hand, distortion 0.25 mm, not given",
            optical(500, 30.0, smooth(), 0.0, 0.25),
            d,
            false,
        ),
        row(
            "optical, hand, distortion 0.25 mm, --tracker-accuracy",
            optical(500, 30.0, smooth(), 0.0, 0.25),
            d,
            true,
        ),
        row(
            "optical, hand, distortion 0.1 mm, --tracker-accuracy",
            optical(500, 30.0, smooth(), 0.0, 0.1),
            d,
            true,
        ),
        row(
            "EM sensor, distortion 0.75 mm, --tracker-accuracy",
            Scenario {
                poses: 500,
                distortion_rms: 0.75,
                ..Scenario::em_sensor()
            },
            d,
            true,
        ),
        row(
            "EM sensor, distortion 1.5 mm, --tracker-accuracy",
            Scenario {
                poses: 500,
                ..Scenario::em_sensor()
            },
            d,
            true,
        ),
    ]
}

/// A phantom of four divots with transits between them, for `--multi-pivot`.
fn several_divots() -> Vec<TrackerCondition> {
    let d = Method::OneStep;
    let mut out = Vec::new();
    for (name, rho) in [
        ("4 divots with transits, --multi-pivot", 0.0),
        (
            "4 divots with transits, noise lag-1 0.9, --multi-pivot",
            0.9,
        ),
    ] {
        out.push(TrackerCondition {
            name: name.to_string(),
            scenario: Scenario {
                noise_correlation: rho,
                ..Scenario::several_divots(4)
            },
            method: d,
            accuracy_given: false,
            multi_pivot: true,
        });
    }
    out
}

/// The grid of recording sizes and cones, for the default and `--method weighted`:
/// 6 to 1000 poses over cones of 15 and 40 degrees, with the optical tracker's
/// anisotropic marker noise and the pose fitted per frame. Up to 12 poses are taken one
/// by one at independent tilts, as a person does with few poses; from 50 on a hand
/// sweeps the cone smoothly at 40 Hz, so the residuals are autocorrelated.
pub fn grid() -> Vec<TrackerCondition> {
    let mut out = Vec::new();
    for method in [Method::OneStep, Method::Weighted] {
        for poses in [6usize, 12, 50, 200, 1000] {
            for cone in [15.0, 40.0] {
                let motion = if poses <= 12 {
                    Motion::Independent
                } else {
                    Motion::default()
                };
                let how = if poses <= 12 { "independent" } else { "hand" };
                // A hand's recording lasts at least 5 s: 50 poses at the tracker's
                // 40 Hz would be 1.25 s of motion, which turns about a single axis.
                let rate_hz = (poses as f64 / 5.0).min(40.0);
                out.push(TrackerCondition {
                    name: format!("{}, {poses} poses, {how}, {cone} deg", method.name()),
                    scenario: Scenario {
                        rate_hz,
                        ..optical(poses, cone, motion, 0.0, 0.0)
                    },
                    method,
                    accuracy_given: false,
                    multi_pivot: false,
                });
            }
        }
    }
    out
}

/// The Markdown table of `scores` (one per condition).
pub fn table(conds: &[TrackerCondition], scores: &[Coverage]) -> String {
    let mut s = String::from(
        "| condition | method | recordings | refused | 95% coverage | RMS tip error (mm) | bias (mm) | mean Mahalanobis² | median 95% semi-axis (mm) |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for (c, r) in conds.iter().zip(scores) {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.2} | {:.3} |\n",
            c.name,
            if c.multi_pivot {
                "multi-pivot"
            } else {
                c.method.name()
            },
            r.recordings,
            r.refused,
            r.covered,
            r.rms_error,
            r.bias,
            r.mahalanobis,
            r.semi_axis
        ));
    }
    s
}

/// `verify` of recordings of a condition against the exact true tip (an unchanged tool,
/// a stored calibration taken as exact): the fraction whose 95% region of the change
/// holds the true change, zero; and how many were refused.
pub fn verify_coverage(c: &TrackerCondition, recordings: usize) -> (f64, usize) {
    use pivotcal_core::verify::{Request, Stored};
    let (mut inside, mut scored) = (0usize, 0usize);
    for k in 0..recordings {
        let rec = Scenario {
            seed: 7_000_001 * k as u64 + 3,
            ..c.scenario.clone()
        }
        .generate();
        let stored = Stored {
            tip: rec.tip,
            tip_covariance: None,
            pivot: None,
        };
        let request = Request {
            tolerance: None,
            level: 0.95,
            same_divot: false,
            tracker_accuracy: None,
            stored_includes_accuracy: false,
        };
        let Ok(r) = pivotcal_engine::verify(
            &Poses::new("sim", &poses(&rec)),
            &stored,
            &request,
            false,
            pivotcal_engine::Duplicates::Drop,
        ) else {
            continue;
        };
        let ch = &r.check;
        if ch.observed.len() < 3 {
            continue;
        }
        let m2 = ch.covariance.try_inverse().map_or(f64::INFINITY, |inv| {
            (ch.change.transpose() * inv * ch.change)[0]
        });
        scored += 1;
        inside += usize::from(m2 <= confidence_radius_squared(0.95, ch.dof));
    }
    (inside as f64 / scored.max(1) as f64, recordings - scored)
}
