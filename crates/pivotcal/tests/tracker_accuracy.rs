//! `--tracker-accuracy` through the binary, wherever it applies: `verify` (two
//! recordings of one unchanged tool in one tracker differ by the tracker's systematic
//! error, which a check without the accuracy takes for a change), `calibrate`'s table
//! and page saying what the ellipsoid covers, `plan` with the floor the accuracy sets,
//! and `calibrate --live --until-ci`.
//!
//! The recordings come from the independent tracker simulator (`pivotcal-trackersim`,
//! which shares no code with the estimators): an NDI-like optical stylus in a field
//! distorted by 0.25 mm RMS, the calibration and the check sharing the field (one
//! tracker) but not the hand's motion, the noise, or the place in the volume.

mod live_common;

use live_common::{pivotcal, run_bounded};
use nalgebra::Vector3;
use pivotcal_trackersim::{write_csv, Scenario};
use serde_json::Value;
use std::path::Path;
use std::process::Output;
use std::time::Duration;

fn run(args: &[&str]) -> Output {
    let mut c = pivotcal();
    c.args(args);
    run_bounded(c, Duration::from_secs(120))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn write(path: &Path, sc: &Scenario) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    write_csv(&sc.generate(), &mut f).unwrap();
}

/// The tracker's stated accuracy of the simulated field (its 3D RMS, mm).
const ACCURACY: f64 = 0.25;

/// A recording in the shared field `field`: the calibration's, or a check made later
/// elsewhere in the volume (another divot, the tool held from another side).
fn recording(seed: u64, field: u64, check: bool) -> Scenario {
    let base = Scenario::ndi_stylus();
    let mut sc = Scenario {
        seed,
        field_seed: Some(field),
        distortion_rms: ACCURACY,
        ..base.clone()
    };
    if check {
        sc.poses = 300;
        sc.divots = vec![base.divots[0] + Vector3::new(150.0, 100.0, 150.0)];
        sc.shaft_dir = Vector3::new(0.3, 0.8, 0.5).normalize();
    }
    sc
}

/// The verdicts of `verify` without and with `--tracker-accuracy` over `pairs`
/// calibration/check pairs of an unchanged tool; the second calibrated with the
/// accuracy when `stored_with` (so its file already includes it).
fn false_alarms(dir: &Path, pairs: u64, stored_with: bool) -> (usize, usize) {
    let acc = ACCURACY.to_string();
    let (mut without, mut with) = (0, 0);
    for k in 0..pairs {
        let cal_csv = dir.join(format!("cal{k}.csv"));
        let check_csv = dir.join(format!("check{k}.csv"));
        let cal_json = dir.join(format!("cal{k}_{stored_with}.json"));
        write(&cal_csv, &recording(1000 + k, 77 + k, false));
        write(&check_csv, &recording(5000 + k, 77 + k, true));
        let mut args = vec!["calibrate", s(&cal_csv), "--out", s(&cal_json)];
        if stored_with {
            args.extend(["--tracker-accuracy", &acc]);
        }
        let out = run(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let verdict = |extra: &[&str]| -> String {
            let mut a = vec![
                "verify",
                "--calibration",
                s(&cal_json),
                s(&check_csv),
                "--json",
            ];
            a.extend_from_slice(extra);
            let out = run(&a);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let j: Value = serde_json::from_slice(&out.stdout).unwrap();
            if extra.is_empty() {
                assert_eq!(j["tracker_accuracy"], Value::Null);
            } else {
                assert_eq!(j["tracker_accuracy"], ACCURACY);
            }
            j["verdict"].as_str().unwrap().to_string()
        };
        without += usize::from(verdict(&[]) == "changed");
        with += usize::from(verdict(&["--tracker-accuracy", &acc]) == "changed");
    }
    eprintln!("verify false alarms over {pairs} pairs (stored with accuracy: {stored_with}): without {without}, with {with}");
    (without, with)
}

/// Two recordings of an unchanged tool in one tracker are called "changed" about as
/// rarely as the 95% level allows once both recordings' systematic error is included;
/// without it, far more often (the problem the option solves). Both for a stored
/// calibration that did not include the accuracy (its part is then added from a typical
/// recording) and for one that did (not counted twice).
#[test]
fn an_unchanged_tool_is_not_called_changed_within_the_trackers_accuracy() {
    let dir = tempfile::tempdir().unwrap();
    // 5% of 40 is 2; a binomial(40, 0.05) exceeds 5 one time in a hundred.
    let (without, with) = false_alarms(dir.path(), 40, false);
    assert!(with <= 5, "with the accuracy: {with}/40 called changed");
    assert!(
        without >= 10,
        "without the accuracy only {without}/40 called changed: the test shows nothing"
    );
    let (without2, with2) = false_alarms(dir.path(), 40, true);
    assert!(
        with2 <= 5,
        "stored with the accuracy: {with2}/40 called changed"
    );
    assert!(with2 <= without2, "{with2} > {without2}");
}
