//! The data a report draws ([`ReportData`]) against what the poses give when counted
//! here by hand: each plot column's residual distances (used and rejected, from a
//! recording read in several parts and merged), the coverage grid's cells at the
//! equal-area radius of a known tilt, and the measured point's mean and scatter.

mod common;

use common::Counted;
use nalgebra::{Rotation3, Vector3};
use pivotcal_core::{Pose, Simulation, Tool, Tracker};
use pivotcal_engine::{calibrate_with_data, Layout, MeanPoint, Options, Poses, ReportData};

fn data_of(outcome: pivotcal_engine::Outcome) -> (pivotcal_engine::Report, ReportData) {
    let report = outcome.result.expect("a calibration");
    let data = outcome.data.expect("data").expect("the data pass");
    (report, data)
}

/// The residual distance of a pose from the report's answer.
fn distance(p: &Pose<Tool, Tracker>, tip: &Vector3<f64>, pivot: &Vector3<f64>) -> f64 {
    (p.rotation() * tip + p.translation() - pivot).norm()
}

/// A recording with slips, read in three parts: every column of the plot over time
/// holds the poses whose index falls in it (`floor(i * columns / n)`), its used and
/// rejected spans the count, least, largest and RMS of those poses' distances from the
/// answer, computed here.
#[test]
fn each_columns_residuals_are_its_poses_distances() {
    let n = 1200;
    let rec = Simulation {
        poses: n,
        outlier_fraction: 0.05,
        seed: 21,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    // Costly to read again and in three parts: read on threads, spooled, the parts'
    // bins merged, as for a file.
    let source = Counted::new(Poses::new("slips", &rec.poses), false, Some(3));
    let layout = Layout {
        columns: 7,
        histogram_bins: 20,
        grid: 11,
    };
    let (report, data) = data_of(calibrate_with_data(&source, &Options::default(), &layout));
    assert!(report.poses_rejected > 0, "the slips are rejected");
    let residuals = data.residuals.as_ref().expect("residuals");
    assert_eq!(residuals.columns.len(), 7);
    for (c, col) in residuals.columns.iter().enumerate() {
        let mut used = Vec::new();
        let mut rejected = Vec::new();
        for (i, p) in rec.poses.iter().enumerate() {
            if i * 7 / n != c {
                continue;
            }
            let d = distance(p, &report.tip, &report.pivot);
            if report.outliers.contains(&i) {
                rejected.push(d);
            } else {
                used.push(d);
            }
        }
        for (span, want, what) in [
            (&col.used, &used, "used"),
            (&col.rejected, &rejected, "rejected"),
        ] {
            assert_eq!(span.count as usize, want.len(), "column {c} {what}");
            if want.is_empty() {
                continue;
            }
            let max = want.iter().copied().fold(f64::MIN, f64::max);
            let min = want.iter().copied().fold(f64::MAX, f64::min);
            let rms = (want.iter().map(|d| d * d).sum::<f64>() / want.len() as f64).sqrt();
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-3);
            assert!(
                close(span.max, max),
                "column {c} {what} max {} {max}",
                span.max
            );
            assert!(
                close(span.min, min),
                "column {c} {what} min {} {min}",
                span.min
            );
            assert!(
                close(span.rms(), rms),
                "column {c} {what} rms {} {rms}",
                span.rms()
            );
        }
        assert_eq!(col.skipped, 0, "column {c}");
    }
    // Every pose in one column or another, and in the histogram.
    let counted: u64 = residuals
        .columns
        .iter()
        .map(|c| c.used.count + c.rejected.count)
        .sum();
    assert_eq!(counted as usize, n);
}

/// Repeats left out before the solve are counted as skipped in their own column, from
/// every part.
#[test]
fn skipped_records_are_counted_in_their_columns() {
    let n = 900;
    let rec = Simulation {
        poses: n,
        seed: 4,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    // Each pose at an index that is a multiple of 100 is recorded twice in a row.
    let mut poses = Vec::new();
    let mut repeats = Vec::new();
    for (i, p) in rec.poses.iter().enumerate() {
        poses.push(*p);
        if i % 100 == 0 {
            repeats.push(poses.len());
            poses.push(*p);
        }
    }
    let total = poses.len();
    let source = Counted::new(Poses::new("repeats", &poses), false, Some(2));
    let layout = Layout {
        columns: 5,
        histogram_bins: 20,
        grid: 11,
    };
    let (report, data) = data_of(calibrate_with_data(&source, &Options::default(), &layout));
    assert_eq!(report.poses_used, n);
    let columns = &data.residuals.as_ref().expect("residuals").columns;
    for (c, col) in columns.iter().enumerate() {
        let want = repeats.iter().filter(|&&i| i * 5 / total == c).count();
        assert_eq!(col.skipped as usize, want, "column {c}");
    }
}

/// A rotation taking the tool's z axis to tilt `tilt` from the tracker's z at azimuth
/// `azimuth`, with a spin `spin` about the tool's own z first (degrees).
fn tilted(tilt: f64, azimuth: f64, spin: f64) -> Rotation3<f64> {
    let (t, a, s) = (tilt.to_radians(), azimuth.to_radians(), spin.to_radians());
    Rotation3::from_axis_angle(&Vector3::z_axis(), a)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), t)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), s)
}

/// A tool whose tip lies along its z axis, pivoted at one tilt all round: every pose's
/// tip direction sits at the equal-area radius `2 sin(tilt / 2)` from the mean
/// direction, so each occupied cell of the coverage grid lies within half a cell's
/// diagonal of that circle, none beyond the horizon, one count per pose.
#[test]
fn the_coverage_grid_places_a_tilt_at_its_equal_area_radius() {
    let tip = Vector3::new(0.0, 0.0, -120.0);
    let pivot = Vector3::new(30.0, -40.0, 900.0);
    for tilt in [20.0, 45.0, 70.0] {
        let mut poses = Vec::new();
        for k in 0..36 {
            for spin in [-15.0, 0.0, 15.0] {
                let r = tilted(tilt, 10.0 * k as f64, spin);
                let t = pivot - r * tip;
                poses.push(Pose::<Tool, Tracker>::new(*r.matrix(), t).unwrap());
            }
        }
        let grid = 41;
        let layout = Layout {
            columns: 10,
            histogram_bins: 20,
            grid,
        };
        let options = Options {
            robust: pivotcal_engine::Robust::None,
            ..Options::default()
        };
        let (_, data) = data_of(calibrate_with_data(
            &Poses::new("cone", &poses),
            &options,
            &layout,
        ));
        let cov = &data.coverage;
        assert_eq!(cov.grid, grid);
        assert_eq!(cov.poses as usize, poses.len(), "tilt {tilt}");
        assert_eq!(cov.beyond_horizon, 0, "tilt {tilt}");
        assert_eq!(
            cov.cells.iter().map(|&c| c as usize).sum::<usize>(),
            poses.len(),
            "tilt {tilt}"
        );
        assert!(
            (cov.max_tilt_deg - tilt).abs() < 1e-6,
            "{}",
            cov.max_tilt_deg
        );
        let h = 2.0 * std::f64::consts::SQRT_2 / grid as f64;
        let want = 2.0 * (tilt.to_radians() / 2.0).sin();
        let mut occupied = 0;
        for (k, &count) in cov.cells.iter().enumerate() {
            if count == 0 {
                continue;
            }
            occupied += 1;
            let (i, j) = (k % grid, k / grid);
            let x = -std::f64::consts::SQRT_2 + (i as f64 + 0.5) * h;
            let y = -std::f64::consts::SQRT_2 + (j as f64 + 0.5) * h;
            let radius = (x * x + y * y).sqrt();
            assert!(
                (radius - want).abs() <= h / std::f64::consts::SQRT_2 + 1e-12,
                "tilt {tilt}: cell ({i}, {j}) at radius {radius}, the tilt's {want}"
            );
        }
        // All round the circle: many cells, not a few.
        assert!(occupied >= 20, "tilt {tilt}: {occupied} cells");
    }
}

/// The measured point's figures against the formulas on four positions worked by hand:
/// mean (2, 2, 2); deviations per axis (-1, 1, 0, 0), (0, 0, 3, -3), (1, -1, 0, 0).
#[test]
fn a_measured_points_mean_and_scatter() {
    let mut m = MeanPoint::default();
    assert!(m.is_empty());
    for p in [
        [1.0, 2.0, 3.0],
        [3.0, 2.0, 1.0],
        [2.0, 5.0, 2.0],
        [2.0, -1.0, 2.0],
    ] {
        m.add(&Vector3::from(p));
    }
    assert_eq!(m.len(), 4);
    assert!((m.mean() - Vector3::new(2.0, 2.0, 2.0)).norm() < 1e-15);
    // Sums of squared deviations per axis: 2, 18, 2.
    let sd = m.sd();
    for (k, ss) in [2.0, 18.0, 2.0].into_iter().enumerate() {
        assert!((sd[k] - (ss / 3.0f64).sqrt()).abs() < 1e-15, "axis {k}");
    }
    // RMS distance from the mean: sqrt(22 / 4); standard error sqrt(22 / (3 * 4)).
    assert!((m.rms_from_mean() - (22.0f64 / 4.0).sqrt()).abs() < 1e-15);
    assert!((m.standard_error() - (22.0f64 / 12.0).sqrt()).abs() < 1e-15);
    let one = {
        let mut m = MeanPoint::default();
        m.add(&Vector3::new(1.0, 1.0, 1.0));
        m
    };
    assert!(one.sd().iter().all(|x| x.is_nan()));
    assert_eq!(one.rms_from_mean(), 0.0);
}

/// The residual histogram of a clean recording: each pose's distance from the answer,
/// computed here, in bin `floor(d / width)`, the bins reaching past the largest used
/// distance but for a few beyond (the range is four RMS distances).
#[test]
fn the_histogram_counts_each_poses_distance_in_its_bin() {
    let rec = Simulation {
        poses: 600,
        seed: 9,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let layout = Layout {
        columns: 10,
        histogram_bins: 30,
        grid: 11,
    };
    let (report, data) = data_of(calibrate_with_data(
        &Poses::new("clean", &rec.poses),
        &Options::default(),
        &layout,
    ));
    let h = &data.residuals.as_ref().expect("residuals").histogram;
    assert!(h.width > 0.0);
    assert!(
        (h.width * 30.0 - 4.0 * report.rms_distance).abs() < 1e-9 * report.rms_distance,
        "range {} against 4 rms {}",
        h.width * 30.0,
        report.rms_distance
    );
    let mut want = vec![0u64; 30];
    let mut beyond = 0;
    for p in &rec.poses {
        let k = (distance(p, &report.tip, &report.pivot) / h.width) as usize;
        match want.get_mut(k) {
            Some(c) => *c += 1,
            None => beyond += 1,
        }
    }
    assert_eq!(h.used, want);
    assert_eq!(h.used_beyond, beyond);
    assert!(beyond < 6, "{beyond} beyond four RMS distances");
    assert!(h.not_used.iter().all(|&c| c == 0) && h.not_used_beyond == 0);
}

/// `P(|r| <= d)` and its quantiles against published chi-square quantiles (isotropic
/// noise: `|r|^2 / sigma^2 ~ chi2(3)`, median 2.365974, 99.9% 16.266236), the Rayleigh
/// law when no noise lies along the tip (`|r|^2 / b ~ chi2(2)`, median `2 ln 2`), and
/// an anisotropic case against a quadrature done here.
#[test]
fn the_distance_model_is_the_chi_square_law() {
    use pivotcal_engine::report_data::DistanceModel;
    let iso = DistanceModel::isotropic(100.0);
    for (p, chi2) in [(0.5, 2.365_973_884), (0.999, 16.266_236_19)] {
        let d = iso.quantile(p);
        assert!((d - 10.0 * f64::sqrt(chi2)).abs() < 1e-6, "{p}: {d}");
        assert!((iso.cdf(d) - p).abs() < 1e-9);
    }
    let flat = DistanceModel {
        along: 0.0,
        across: 4.0,
        fitted: true,
    };
    assert!((flat.quantile(0.5) - (2.0 * 4.0 * std::f64::consts::LN_2).sqrt()).abs() < 1e-9);
    // a X1 + b X2 <= q, with X1 = z^2 (z standard normal) and X2 ~ chi2(2):
    // P = integral over |z| <= sqrt(q / a) of phi(z) (1 - exp(-(q - a z^2) / 2b)) dz.
    let (a, b) = (0.25, 9.0);
    let model = DistanceModel {
        along: a,
        across: b,
        fitted: true,
    };
    for d in [0.5, 2.0, 4.0, 7.0] {
        let q: f64 = d * d;
        let zmax = (q / a).sqrt();
        let steps = 200_000;
        let h = 2.0 * zmax / steps as f64;
        let f = |z: f64| {
            (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
                * (1.0 - (-(q - a * z * z).max(0.0) / (2.0 * b)).exp())
        };
        let mut p = 0.5 * (f(-zmax) + f(zmax));
        for k in 1..steps {
            p += f(-zmax + k as f64 * h);
        }
        p *= h;
        assert!(
            (model.cdf(d) - p).abs() < 1e-7,
            "d {d}: {} {p}",
            model.cdf(d)
        );
    }
}

/// The first and last index of each plot column, against the columns found here one
/// index at a time (`floor(i * columns / total)`).
#[test]
fn column_bounds_hold_their_columns_indices() {
    use pivotcal_engine::report_data::column_bounds;
    for (columns, total) in [(7, 1000), (800, 1000), (3, 3), (10, 12_345), (1, 50)] {
        for c in 0..columns {
            let inside: Vec<usize> = (0..total).filter(|&i| i * columns / total == c).collect();
            let (first, last) = column_bounds(c, columns, total);
            assert_eq!(
                (first, last),
                (inside[0], *inside.last().unwrap()),
                "column {c} of {columns} over {total}"
            );
        }
    }
}

/// What the ellipsoid is said to cover: the recording's noise alone, or with the
/// tracker's stated accuracy when one is given.
#[test]
fn the_uncertainty_says_what_it_covers() {
    let rec = Simulation {
        poses: 300,
        seed: 2,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let source = Poses::new("clean", &rec.poses);
    let plain = pivotcal_engine::calibrate(&source, &Options::default()).unwrap();
    let with = pivotcal_engine::calibrate(
        &source,
        &Options {
            tracker_accuracy: Some(0.25),
            ..Options::default()
        },
    )
    .unwrap();
    let covers = |r: &pivotcal_engine::Report| r.uncertainty.as_ref().expect("uncertainty").covers;
    assert!(covers(&plain).contains("noise only"), "{}", covers(&plain));
    assert!(
        covers(&with).contains("tracker's stated accuracy"),
        "{}",
        covers(&with)
    );
    assert!(!source.is_empty() && Poses::new("none", &[]).is_empty());
}
