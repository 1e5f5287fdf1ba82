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

/// The keys of a JSON object in the order the text has them.
fn keys_in_order(text: &str) -> Vec<String> {
    // Top-level keys of a pretty-printed object: lines indented by exactly two spaces.
    text.lines()
        .filter_map(|l| l.strip_prefix("  \""))
        .filter_map(|l| l.split_once("\": ").or_else(|| l.split_once("\":")))
        .map(|(k, _)| k.to_string())
        .collect()
}

/// Every key of what calibrate writes, over runs that write the optional keys too
/// (noise model, trimming, several divots, the tracker's accuracy, robust rules),
/// reads back: the file read and written again is the same JSON value, and the fixed
/// keys are written first, in the order of the file's model.
#[test]
fn every_key_round_trips_through_the_file_model() {
    use pivotcal_core::PhantomRegistration;
    use pivotcal_engine::Method;
    let rec = Simulation {
        poses: 300,
        outlier_fraction: 0.05,
        seed: 9,
        ..Default::default()
    }
    .generate::<Tracker>();
    let phantom = PhantomRegistration {
        divots: 3,
        ..PhantomRegistration::default()
    }
    .generate(None);
    let runs: Vec<(&str, &[Pose<_, Tracker>], Options)> = vec![
        ("auto", &rec.poses, Options::default()),
        (
            "irls",
            &rec.poses,
            Options {
                robust: Robust::Irls,
                ..Options::default()
            },
        ),
        (
            "sigma3",
            &rec.poses,
            Options {
                robust: Robust::Sigma3,
                ..Options::default()
            },
        ),
        (
            "weighted",
            &rec.poses,
            Options {
                method: Method::Weighted,
                tracker_accuracy: Some(0.25),
                ..Options::default()
            },
        ),
        (
            "trim",
            &rec.poses,
            Options {
                trim: true,
                ..Options::default()
            },
        ),
        (
            "multi-pivot",
            &phantom.tool,
            Options {
                multi_pivot: true,
                ..Options::default()
            },
        ),
    ];
    let fixed = [
        "tip",
        "pivot",
        "tip_covariance",
        "pivot_covariance",
        "poses_total",
        "poses_used",
        "outliers",
        "rms_component",
        "rms_distance",
        "mean_distance",
        "max_distance",
        "method",
        "robust",
        "units",
        "warnings",
        "frame",
    ];
    for (name, poses, options) in runs {
        let report = calibrate(&Poses::new(name, poses), &options).expect(name);
        let text = report.to_json();
        let file = CalibrationFile::from_json(&text).expect(name);
        let written: serde_json::Value = serde_json::from_str(&text).unwrap();
        let again: serde_json::Value = serde_json::from_str(&file.to_json()).unwrap();
        assert_eq!(written, again, "{name}");
        // The model's own keys, without what it does not type, in its order: the
        // first keys written, in the same order.
        let mut typed = file.clone();
        typed.extra.clear();
        let model_keys = keys_in_order(&typed.to_json());
        let written_keys = keys_in_order(&text);
        assert_eq!(
            &written_keys[..model_keys.len()],
            model_keys.as_slice(),
            "{name}"
        );
        assert_eq!(&model_keys[..fixed.len()], fixed.as_slice(), "{name}");
        // Every key written is either typed by the model or kept in its extra map.
        assert_eq!(
            written_keys.len(),
            model_keys.len() + file.extra.len(),
            "{name}: {written_keys:?}"
        );
        assert!(file.extra.contains_key("version"), "{name}");
    }
}
