//! What `calibrate` writes (the report's JSON) is what `digitize`, `verify` and `send`
//! read back (`pivotcal_io::calfile::CalibrationFile`): every key of the file's schema
//! parses to the report's value, and reading and writing again changes nothing.
use pivotcal_core::{Pose, Simulation, SkipReason, Tracker};
use pivotcal_engine::{calibrate, Options, Poses, Report, Robust};
use pivotcal_io::calfile::CalibrationFile;

fn close(a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= 1e-12 * y.abs().max(1.0), "{a:?} vs {b:?}");
    }
}

/// A report with skipped records, rejected slips and warnings, and its file. Numbers
/// are compared to within an ulp or two: the JSON text of a float reads back to its
/// nearest neighbour at worst.
fn calibrated(robust: Robust) -> (Report, CalibrationFile, String) {
    let rec = Simulation {
        poses: 200,
        outlier_fraction: 0.1,
        seed: 6,
        ..Default::default()
    }
    .generate::<Tracker>();
    let mut poses = Poses::empty("sim", "poses in memory");
    for p in &rec.poses {
        poses.push(None, Ok(*p), None);
    }
    // The last pose again: a repeat, which the default skips.
    let last: Pose<_, Tracker> = rec.poses[rec.poses.len() - 1];
    poses.push(None, Ok(last), None);
    poses.push(
        None,
        Err(SkipReason::Status {
            tool: None,
            status: "MISSING".into(),
        }),
        None,
    );
    let options = Options {
        robust,
        ..Options::default()
    };
    let report = calibrate(&poses, &options).expect("calibrates");
    let text = report.to_json();
    let file = CalibrationFile::from_json(&text).expect("reads back");
    (report, file, text)
}

#[test]
fn every_key_of_the_file_reads_back_as_the_report_wrote_it() {
    for robust in [Robust::Auto, Robust::None] {
        let (r, f, _) = calibrated(robust);
        close(&f.tip, r.tip.as_slice());
        close(&f.pivot, r.pivot.as_slice());
        for (row, (ft, fp)) in f.tip_covariance.iter().zip(&f.pivot_covariance).enumerate() {
            for c in 0..3 {
                close(&[ft[c].unwrap()], &[r.tip_covariance[(row, c)]]);
                close(&[fp[c].unwrap()], &[r.pivot_covariance[(row, c)]]);
            }
        }
        assert_eq!(
            (f.poses_total, f.poses_used, &f.outliers),
            (r.poses_total, r.poses_used, &r.outliers)
        );
        close(
            &[
                f.rms_component,
                f.rms_distance,
                f.mean_distance,
                f.max_distance,
            ],
            &[
                r.rms_component,
                r.rms_distance,
                r.mean_distance,
                r.max_distance,
            ],
        );
        assert_eq!(f.method, r.method.to_string());
        assert_eq!(f.robust, r.robust.to_string());
        assert_eq!(f.units, r.units);
        let warnings: Vec<String> = r.warnings.iter().map(|w| w.to_string()).collect();
        assert_eq!(f.warnings, warnings);
        assert_eq!(f.frame, "Tracker");
        let (fe, re) = (f.tip_ellipsoid.unwrap(), r.tip_ellipsoid.clone().unwrap());
        close(&[fe.level], &[re.level]);
        close(&fe.semi_axes, &re.semi_axes);
        close(fe.axes.as_flattened(), re.axes.as_flattened());
        let some = |v: Option<f64>| v.expect("written");
        close(&[some(f.residual_variance)], &[some(r.residual_variance)]);
        close(
            &[some(f.orientation_spread_deg)],
            &[some(r.orientation_spread_deg)],
        );
        close(&f.weakest_direction.unwrap(), &r.weakest_direction.unwrap());
        close(&[some(f.weakest_sd)], &[some(r.weakest_sd)]);
        assert_eq!(f.skipped.values().sum::<usize>(), 2, "{:?}", f.skipped);
        assert_eq!(f.input, r.input);
    }
}

/// The robust default rejected the slips, so the file is not a trivial one.
#[test]
fn the_file_read_back_writes_the_same_object() {
    let (r, f, text) = calibrated(Robust::Auto);
    assert!(!r.outliers.is_empty() && r.tip_ellipsoid.is_some());
    let written: serde_json::Value = serde_json::from_str(&text).unwrap();
    let again: serde_json::Value = serde_json::from_str(&f.to_json()).unwrap();
    assert_eq!(written, again);
}
