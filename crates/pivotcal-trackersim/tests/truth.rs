//! The simulator against its own truth: exact geometry without noise, noise of the
//! documented size and shape, correlation from distortion along a smooth hand.

use nalgebra::Vector3;
use pivotcal_trackersim::{Motion, Recording, Scenario, Sensor};

fn noiseless(mut s: Scenario) -> Scenario {
    s.sensor = s.sensor.noiseless();
    s
}

/// Largest |R tip + t - pivot| over the poses said to be in a divot.
fn worst_divot_error(rec: &Recording) -> f64 {
    let mut worst: f64 = 0.0;
    let mut counted = 0;
    for (p, d) in rec.tool.iter().zip(&rec.divot_of_pose) {
        if let (Some(p), Some(k)) = (p, d) {
            worst = worst.max((p.apply(&rec.tip) - rec.pivots[*k]).norm());
            counted += 1;
        }
    }
    assert!(counted > 0);
    worst
}

#[test]
fn without_noise_every_divot_pose_meets_the_pivot() {
    for motion in [
        Motion::Independent,
        Motion::Smooth { speed_deg_s: 30.0 },
        Motion::SingleAxis { speed_deg_s: 20.0 },
    ] {
        for sensor in [
            Scenario::default().sensor,
            Sensor::Em {
                position_sd: 0.7,
                orientation_sd_deg: 0.3,
            },
            Sensor::Isotropic {
                trans_sd: 0.2,
                rot_sd_deg: 0.1,
            },
        ] {
            let s = noiseless(Scenario {
                motion: motion.clone(),
                sensor,
                seed: 11,
                ..Scenario::default()
            });
            let rec = s.generate();
            assert_eq!(rec.tool.len(), 500);
            assert!(rec.tool.iter().all(Option::is_some));
            let e = worst_divot_error(&rec);
            assert!(e < 1e-9, "{motion:?}: {e}");
        }
    }
}

/// Per-axis sample sd of the tool origin's error in the camera frame, from poses
/// regenerated without noise as the truth.
fn translation_sd(s: &Scenario) -> Vector3<f64> {
    let noisy = s.generate();
    let truth = noiseless(s.clone()).generate();
    let mut sum = Vector3::zeros();
    let mut sq = Vector3::zeros();
    let mut n = 0.0;
    for (a, b) in noisy.tool.iter().zip(&truth.tool) {
        let e = a.unwrap().t - b.unwrap().t;
        sum += e;
        sq += e.component_mul(&e);
        n += 1.0;
    }
    let mean = sum / n;
    (sq / n - mean.component_mul(&mean)).map(f64::sqrt)
}

#[test]
fn marker_noise_has_the_asked_lateral_and_depth_sd() {
    // One marker's noise is seen directly in a Kabsch fit's centroid: with the same
    // noise on every marker the centroid's sd is sd / sqrt(markers).
    let s = Scenario {
        poses: 4000,
        motion: Motion::Independent,
        seed: 5,
        ..Scenario::default()
    };
    let Sensor::Optical { markers, .. } = &s.sensor else {
        unreachable!()
    };
    let m = markers.len() as f64;
    let centroid = markers.iter().sum::<Vector3<f64>>() / m;
    // Re-centre the tool on its marker centroid so the translation is the centroid.
    let shifted: Vec<Vector3<f64>> = markers.iter().map(|p| p - centroid).collect();
    let s = Scenario {
        sensor: Sensor::Optical {
            markers: shifted,
            lateral_sd: 0.09,
            depth_sd: 0.27,
            missing_marker_prob: 0.0,
        },
        tip: s.tip - centroid,
        ..s
    };
    let sd = translation_sd(&s) * m.sqrt();
    for (axis, want) in [(0, 0.09), (1, 0.09), (2, 0.27)] {
        assert!(
            (sd[axis] / want - 1.0).abs() < 0.06,
            "axis {axis}: {} vs {want}",
            sd[axis]
        );
    }
}

#[test]
fn em_and_isotropic_noise_have_the_asked_sd() {
    for sensor in [
        Sensor::Em {
            position_sd: 0.8,
            orientation_sd_deg: 0.2,
        },
        Sensor::Isotropic {
            trans_sd: 0.3,
            rot_sd_deg: 0.1,
        },
    ] {
        let want = match sensor {
            Sensor::Em { position_sd, .. } => position_sd,
            Sensor::Isotropic { trans_sd, .. } => trans_sd,
            _ => unreachable!(),
        };
        let s = Scenario {
            poses: 4000,
            sensor,
            seed: 9,
            ..Scenario::default()
        };
        let sd = translation_sd(&s);
        for axis in 0..3 {
            assert!((sd[axis] / want - 1.0).abs() < 0.06, "{axis}: {}", sd[axis]);
        }
    }
}

/// Lag-1 autocorrelation of the tip-point errors `R tip + t - pivot` over the divot
/// poses (3D: products of consecutive centred error vectors over their squares).
fn lag1(rec: &Recording) -> f64 {
    let e: Vec<Vector3<f64>> = rec
        .tool
        .iter()
        .zip(&rec.divot_of_pose)
        .filter_map(|(p, d)| Some(p.as_ref()?.apply(&rec.tip) - rec.pivots[(*d)?]))
        .collect();
    let mean = e.iter().sum::<Vector3<f64>>() / e.len() as f64;
    let c: Vec<Vector3<f64>> = e.iter().map(|x| x - mean).collect();
    let num: f64 = c.windows(2).map(|w| w[0].dot(&w[1])).sum();
    let den: f64 = c.iter().map(|x| x.norm_squared()).sum();
    num / den
}

#[test]
fn distortion_along_a_smooth_hand_correlates_the_errors() {
    // Within one recording the tool covers a few hundred mm, so the distortion's part
    // of the tip error that varies is its gradient across the markers: a few tenths of
    // a mm per mm of RMS. It dominates the noise of a quiet camera at 3 mm RMS (an EM
    // tracker near metal, or an optical one badly calibrated).
    let quiet = Sensor::Optical {
        markers: pivotcal_trackersim::tools::ndi_stylus().markers,
        lateral_sd: 0.03,
        depth_sd: 0.09,
        missing_marker_prob: 0.0,
    };
    for seed in 0..8 {
        let smooth = Scenario {
            seed,
            distortion_rms: 3.0,
            sensor: quiet.clone(),
            motion: Motion::Smooth { speed_deg_s: 30.0 },
            ..Scenario::default()
        };
        let r = lag1(&smooth.generate());
        assert!(r > 0.5, "seed {seed}: smooth + distortion {r}");
        // The distortion alone is nearly the same from frame to frame.
        let r = lag1(&noiseless(smooth).generate());
        assert!(r > 0.95, "seed {seed}: smooth + distortion, no noise {r}");
        let independent = Scenario {
            seed,
            motion: Motion::Independent,
            ..Scenario::default()
        };
        let r = lag1(&independent.generate());
        assert!(r.abs() < 0.1, "seed {seed}: independent {r}");
    }
}

#[test]
fn distortion_rms_is_reported_and_matches_the_field() {
    let s = Scenario {
        distortion_rms: 0.5,
        seed: 3,
        ..Scenario::default()
    };
    let rec = s.generate();
    assert_eq!(rec.distortion_rms, 0.5);
    let field = s.field().unwrap();
    let rms = field.rms_over_cube(s.camera.volume_center, s.camera.volume_size);
    assert!((rms - 0.5).abs() < 1e-9);
    assert_eq!(Scenario::default().generate().distortion_rms, 0.0);
}
