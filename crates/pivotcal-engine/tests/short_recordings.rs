//! Short recordings under the default options (one-step, robust auto), against
//! simulations with a known tip: clean ones calibrate with ellipsoids that hold the
//! truth, and a slip is still rejected (or the recording refused), never hidden.
use pivotcal_core::{confidence_radius_squared, Pose, Simulation, Tracker};
use pivotcal_engine::{calibrate, Options, Poses, Report};

fn simulate(poses: usize, seed: u64) -> pivotcal_core::SimulatedRecording<Tracker> {
    Simulation {
        poses,
        cone_deg: 30.0,
        noise: 0.2,
        seed,
        ..Default::default()
    }
    .generate::<Tracker>()
}

/// Whether the truth lies inside the report's 99.9% ellipsoid (F quantile with the
/// report's degrees of freedom: the noise level is estimated).
fn inside_999(r: &Report, truth: &nalgebra::Vector3<f64>) -> bool {
    let e = r.tip - truth;
    let m2 = e.dot(&(r.tip_covariance.try_inverse().expect("invertible") * e));
    m2 <= confidence_radius_squared(0.999, r.dof)
}

#[test]
fn short_clean_recordings_calibrate_with_honest_ellipsoids() {
    let mut table = String::new();
    let mut failed = false;
    for n in 4..=15 {
        let (mut refused, mut covered) = (0, 0);
        let mut notes = Vec::new();
        for seed in 1..=20 {
            let rec = simulate(n, seed);
            match calibrate(&Poses::new("sim", &rec.poses), &Options::default()) {
                Ok(r) => {
                    if inside_999(&r, &rec.tip.coords) {
                        covered += 1;
                    } else {
                        notes.push(format!("seed {seed}: truth outside the 99.9% ellipsoid"));
                    }
                }
                Err(e) => {
                    refused += 1;
                    notes.push(format!("seed {seed}: {e}"));
                }
            }
        }
        let ok = refused <= 1 && covered >= 18;
        failed |= !ok;
        table += &format!("{n} poses: {refused} refused, truth inside 99.9% in {covered} of 20\n");
        for note in notes {
            table += &format!("    {note}\n");
        }
    }
    assert!(!failed, "{table}");
}

#[test]
fn a_slip_in_a_short_recording_is_rejected_or_refused() {
    let mut table = String::new();
    let mut failed = false;
    for n in 4..=15usize {
        let (mut rejected, mut refused, mut wrong) = (0, 0, 0);
        for seed in 1..=30u64 {
            let mut rec = simulate(n, 100 + seed);
            // One pose slipped 5 mm (25 noise levels) in a direction that varies.
            let k = (seed as usize * 7) % n;
            let p = rec.poses[k];
            let s = seed as f64;
            let dir = nalgebra::Vector3::new(s.sin(), (1.3 * s).cos(), 0.5).normalize();
            rec.poses[k] = Pose::new(*p.rotation(), p.translation() + dir * 5.0).unwrap();
            match calibrate(&Poses::new("sim", &rec.poses), &Options::default()) {
                Ok(r) => {
                    rejected += usize::from(r.outliers == [k]);
                    wrong += usize::from(!inside_999(&r, &rec.tip.coords));
                }
                Err(e) => {
                    assert!(
                        e.to_string().contains("slipped"),
                        "{n} poses, seed {seed}: {e}"
                    );
                    refused += 1;
                }
            }
        }
        // Never confidently wrong; from 7 poses on (6 left, a consensus) the slip itself
        // is found and set aside.
        failed |= wrong > 0 || (n >= 7 && rejected < 29);
        table += &format!(
            "{n} poses: slip rejected {rejected}, refused {refused}, truth outside 99.9% {wrong} (of 30)\n"
        );
    }
    assert!(!failed, "{table}");
}

/// Two-sided: over 1000 clean recordings of each short length, the default's 95%
/// ellipsoid holds the truth 93-97% of the time (its own radius rule, the report's
/// degrees of freedom), refusals aside.
#[test]
fn short_recordings_cover_95_percent_two_sided() {
    let mut table = String::new();
    let mut failed = false;
    for n in [6, 9, 12, 15] {
        let (mut scored, mut covered, mut refused) = (0u32, 0u32, 0u32);
        for seed in 1000..2000 {
            let rec = simulate(n, seed);
            match calibrate(&Poses::new("sim", &rec.poses), &Options::default()) {
                Ok(r) => {
                    let e = r.tip - rec.tip.coords;
                    let m2 = e.dot(&(r.tip_covariance.try_inverse().expect("invertible") * e));
                    scored += 1;
                    covered += u32::from(m2 <= confidence_radius_squared(0.95, r.dof));
                }
                Err(_) => refused += 1,
            }
        }
        let c = f64::from(covered) / f64::from(scored);
        failed |= !(0.93..=0.97).contains(&c) || refused > 50;
        table += &format!("{n} poses: coverage {c:.3} of {scored}, {refused} refused\n");
    }
    assert!(!failed, "{table}");
}
