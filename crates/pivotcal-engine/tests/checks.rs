//! The checks of an answer beyond the estimate, through [`calibrate`]: rotations read in
//! the wrong quaternion order are named with the order that fits, poses stored the other
//! way round (`TrackerToTool`) are warned about with the tip and pivot swapped, and a
//! clean recording gets neither warning.

use pivotcal_core::{Pose, QuaternionOrder, Simulation, Tool, Tracker, Warning};
use pivotcal_engine::{calibrate, Options, Poses, Robust};

fn recording() -> pivotcal_core::SimulatedRecording<Tracker> {
    Simulation {
        poses: 600,
        ..Simulation::default()
    }
    .generate::<Tracker>()
}

/// Every pose's quaternion `(w, x, y, z)` written scalar-last (`x, y, z, w`) and read
/// back scalar-first: the rotations are wrong, the residuals large, and the warning
/// names the scalar-last order, whose fit has the simulation's noise.
#[test]
fn a_scalar_last_recording_read_scalar_first_is_named() {
    let rec = recording();
    let misread: Vec<Pose<Tool, Tracker>> = rec
        .poses
        .iter()
        .map(|p| {
            let (t, q) = (p.translation(), p.quaternion());
            // Stored x, y, z, w; read as w, x, y, z.
            Pose::from_quaternion([t.x, t.y, t.z], [q.i, q.j, q.k, q.w]).unwrap()
        })
        .collect();
    for robust in [Robust::Auto, Robust::None] {
        let options = Options {
            robust,
            ..Options::default()
        };
        let warnings = match calibrate(&Poses::new("misread", &misread), &options) {
            Ok(r) => r.warnings,
            Err(e) => panic!("{robust:?}: {e}"),
        };
        let found = warnings.iter().find_map(|w| match *w {
            Warning::Convention {
                order,
                inverted,
                rms_as_read,
                rms,
                poses,
            } => Some((order, inverted, rms_as_read, rms, poses)),
            _ => None,
        });
        let (order, inverted, rms_as_read, rms, poses) =
            found.unwrap_or_else(|| panic!("{robust:?}: no convention warning: {warnings:?}"));
        assert_eq!(order, Some(QuaternionOrder::ScalarLast), "{robust:?}");
        assert!(!inverted);
        assert_eq!(poses, rec.poses.len());
        // The simulation's noise: 0.2 mm per coordinate and 0.02 deg on a 200 mm tip,
        // about 0.4 mm of distance; read wrong, tens of millimetres.
        assert!(rms < 1.0, "{rms}");
        assert!(rms_as_read > 20.0, "{rms_as_read}");
    }
    // Read right: no such warning.
    let r = calibrate(&Poses::new("right", &rec.poses), &Options::default()).unwrap();
    assert!(
        !r.warnings
            .iter()
            .any(|w| matches!(w, Warning::Convention { .. } | Warning::Inverted { .. })),
        "{:?}",
        r.warnings
    );
}

/// Poses stored inverted fit with tip and pivot swapped (`R^T (p - t) = tip`): the
/// answer's tip is the true pivot's distance from the tracker, beyond any hand-held tool
/// in millimetres, and the warning says so with both lengths.
#[test]
fn inverted_poses_are_warned_about_with_tip_and_pivot_swapped() {
    let rec = recording();
    let inverted: Vec<Pose<Tool, Tracker>> = rec
        .poses
        .iter()
        .map(|p| {
            let q = p.inverted();
            Pose::new(*q.rotation(), *q.translation()).unwrap()
        })
        .collect();
    let (tip_len, pivot_len) = (rec.tip.coords.norm(), rec.pivot.coords.norm());
    for (units, beyond) in [(Some("mm"), Some(600.0)), (None, None)] {
        let poses = Poses::new("inverted", &inverted).with_units(units.map(str::to_string));
        let r = calibrate(&poses, &Options::default()).unwrap();
        assert!((r.tip - rec.pivot.coords).norm() < 1.0, "{:?}", r.tip);
        assert!((r.pivot - rec.tip.coords).norm() < 1.0, "{:?}", r.pivot);
        let w = r
            .warnings
            .iter()
            .find_map(|w| match w {
                Warning::Inverted {
                    tip_length,
                    pivot_distance,
                    beyond,
                } => Some((*tip_length, *pivot_distance, *beyond)),
                _ => None,
            })
            .unwrap_or_else(|| panic!("{units:?}: {:?}", r.warnings));
        assert!((w.0 - pivot_len).abs() < 1.0, "{w:?}");
        assert!((w.1 - tip_len).abs() < 1.0, "{w:?}");
        assert_eq!(w.2, beyond);
    }
}
