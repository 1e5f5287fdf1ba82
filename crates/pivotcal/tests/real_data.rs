//! pivotcal against REAL public recordings whose authors published the one-step result.
//!
//! Each dataset lives in `tests/data/real/<source>/` with a `SOURCE.md` giving the
//! repository, commit, license and where the published numbers are stated. The expected
//! values below are those published numbers (independent truth), never pivotcal's own
//! earlier output.

mod common;

use common::{ok_json, run, stderr};
use std::path::{Path, PathBuf};

fn real(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/real")
        .join(rel)
}

fn vec3(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().expect("array of 3");
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

/// Half a unit of the last digit printed in `published` (e.g. "-156.865" -> 5e-4).
fn half_last_digit(published: &str) -> f64 {
    let decimals = published.split('.').nth(1).map_or(0, str::len);
    0.5 * 10f64.powi(-(decimals as i32))
}

/// Assert each component equals the published text, to the digits published (plus a
/// hair for the binary representation of the published decimal).
fn assert_published(what: &str, got: [f64; 3], published: [&str; 3]) {
    for k in 0..3 {
        let want: f64 = published[k].parse().unwrap();
        let tol = half_last_digit(published[k]) * (1.0 + 1e-9);
        assert!(
            (got[k] - want).abs() <= tol,
            "{what}[{k}]: pivotcal {} vs published {} (tolerance {tol:e})",
            got[k],
            published[k]
        );
    }
}

fn assert_within(what: &str, got: [f64; 3], published: [f64; 3], tol: f64) {
    for k in 0..3 {
        assert!(
            (got[k] - published[k]).abs() <= tol,
            "{what}[{k}]: pivotcal {} vs published {} (tolerance {tol})",
            got[k],
            published[k]
        );
    }
}

// ---------------------------------------------------------------------------------------
// LSQRRecipes (Ziv Yaniv), NDI Vicra: testing/Data/pivotCalibrationData.txt
// ---------------------------------------------------------------------------------------

const LSQR: &str = "lsqrrecipes/pivotCalibrationData.txt";
/// The file is `x y z qx qy qz qs` (scalar last), headerless.
const LSQR_COLUMNS: &str = "x,y,z,qx,qy,qz,qw";

/// `knownLSTranslations` of `testing/PivotCalibrationParametersEstimatorTest.cxx`.
const LSQR_TIP: [&str; 3] = ["-17.7799", "1.1113", "-156.865"];
const LSQR_PIVOT: [&str; 3] = ["146.901", "-62.9689", "-1042.14"];

fn lsqr_rows() -> Vec<Vec<u8>> {
    let bytes = std::fs::read(real(LSQR)).unwrap();
    let mut rows: Vec<Vec<u8>> = bytes
        .split(|&b| b == b'\n')
        .map(|r| {
            let mut r = r.to_vec();
            r.push(b'\n');
            r
        })
        .collect();
    // The file ends with CR LF: the split leaves one empty piece.
    assert_eq!(rows.pop().as_deref(), Some(&b"\n"[..]));
    rows
}

/// A real file made of some rows of the recording, bytes unchanged (CRLF, tabs).
fn lsqr_subset(dir: &Path, name: &str, rows: &[usize]) -> PathBuf {
    let all = lsqr_rows();
    let mut out = Vec::new();
    for &i in rows {
        out.extend_from_slice(&all[i]);
    }
    let p = dir.join(name);
    std::fs::write(&p, out).unwrap();
    p
}

#[test]
fn lsqr_file_is_the_published_bytes() {
    let bytes = std::fs::read(real(LSQR)).unwrap();
    assert_eq!(bytes.len(), 88504, "size stated by the source");
    assert_eq!(lsqr_rows().len(), 481);
    assert!(bytes.ends_with(b"\t\r\n"));
}

#[test]
fn lsqr_one_step_reproduces_the_published_least_squares_result() {
    let p = real(LSQR);
    let o = run(&[
        "calibrate",
        p.to_str().unwrap(),
        "--columns",
        LSQR_COLUMNS,
        "--method",
        "one-step",
        "--robust",
        "none",
        "--keep-duplicates",
        "--json",
    ]);
    let j = ok_json(&o);
    assert_published("tip", vec3(&j["tip"]), LSQR_TIP);
    assert_published("pivot", vec3(&j["pivot"]), LSQR_PIVOT);
    assert_eq!(j["poses_total"], 481);
    assert_eq!(j["poses_used"], 481);
    assert_eq!(j["method"], "one-step");
    assert_eq!(j["robust"], "none");
    // Headerless text states no unit.
    assert!(j["units"].is_null());
}

#[test]
fn lsqr_default_options_give_the_published_result_too() {
    // Clean recording without repeats: the defaults (robust auto, duplicates dropped)
    // must not change anything.
    let p = real(LSQR);
    let j = ok_json(&run(&[
        "calibrate",
        p.to_str().unwrap(),
        "--columns",
        LSQR_COLUMNS,
        "--json",
    ]));
    assert_published("tip", vec3(&j["tip"]), LSQR_TIP);
    assert_published("pivot", vec3(&j["pivot"]), LSQR_PIVOT);
    assert_eq!(j["poses_used"], 481);
}

/// The published covariance is not stated by LSQRRecipes; this compares the default
/// path with the `--robust none` path on the same 481 poses and the same estimate, and
/// with an independent computation (numpy: `s2 * inv(A^T A)`, `s2 = |r|^2 / (3n - 6)`
/// over the stacked `[R_i | -I]` system), which gave tip_covariance[0] =
/// [0.00165517, -0.00010755, 0.00043459]. `--robust none` agrees; the default
/// (`--robust auto`) reported [0.0012989, -0.0000125, 0.0003759] when this was written.
///
/// The default (`--robust auto`) reports on purpose the covariance under the fitted
/// translation + rotation noise model (honest when rotation noise, carried to
/// the tip, makes the errors unequal), so only the plain one-step method is held to this number.
#[test]
fn lsqr_plain_covariance_matches_the_stacked_least_squares_covariance() {
    let p = real(LSQR);
    let j = ok_json(&run(&[
        "calibrate",
        p.to_str().unwrap(),
        "--columns",
        LSQR_COLUMNS,
        "--robust",
        "none",
        "--json",
    ]));
    let want = [0.001_655_17, -0.000_107_55, 0.000_434_59];
    let got = vec3(&j["tip_covariance"][0]);
    for k in 0..3 {
        assert!(
            (got[k] - want[k]).abs() <= 1e-7,
            "tip_covariance[0][{k}]: {} vs {}",
            got[k],
            want[k]
        );
    }
}

#[test]
fn lsqr_three_frame_estimate_is_within_1e_3_of_the_published_exact_estimate() {
    // `knownExactTranslations`: frames 0, size/2 (=240) and size-1 (=480).
    // LSQRRecipes does not normalise the quaternions (their norms here are off by up to
    // 2e-7); pivotcal does (docs/conventions.md). On three frames the system is badly
    // conditioned (smallest singular value 0.185), so that alone moves the answer by
    // ~1.3e-4 mm: it is reproduced to 1e-3, not to all six printed digits.
    let dir = tempfile::tempdir().unwrap();
    let p = lsqr_subset(dir.path(), "three.txt", &[0, 240, 480]);
    let j = ok_json(&run(&[
        "calibrate",
        p.to_str().unwrap(),
        "--columns",
        LSQR_COLUMNS,
        "--robust",
        "none",
        "--keep-duplicates",
        "--json",
    ]));
    assert_within("tip", vec3(&j["tip"]), [-18.586, 1.98134, -157.439], 1e-3);
    assert_within(
        "pivot",
        vec3(&j["pivot"]),
        [146.965, -62.0497, -1042.87],
        1e-3 + 5e-3, // published to 0.01 only ("-1042.87")
    );
}

#[test]
fn lsqr_quaternion_order_matters_and_is_not_guessed() {
    // Without --columns, 7 headerless numbers must be refused (exit 2) with both orders
    // shown, rather than guessed.
    let p = real(LSQR);
    let o = run(&["calibrate", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("pivotCalibrationData.txt"), "{e}");
    assert!(
        e.contains("x,y,z,qw,qx,qy,qz") && e.contains("x,y,z,qx,qy,qz,qw"),
        "{e}"
    );
    // Reading it scalar-first (the wrong order) must not reproduce the published tip.
    let o = run(&[
        "calibrate",
        p.to_str().unwrap(),
        "--columns",
        "x,y,z,qw,qx,qy,qz",
        "--robust",
        "none",
        "--json",
    ]);
    if o.status.success() {
        let j = ok_json(&o);
        let tip = vec3(&j["tip"]);
        assert!(
            (tip[2] - (-156.865)).abs() > 1.0,
            "wrong order gave {tip:?}"
        );
    } else {
        assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    }
}

#[test]
fn lsqr_two_consecutive_real_frames_are_refused_with_exit_3() {
    // A degenerate real recording: the first two frames of the Vicra recording (0.65 deg
    // apart). Two poses can only ever differ by a rotation about one axis.
    let dir = tempfile::tempdir().unwrap();
    let p = lsqr_subset(dir.path(), "two.txt", &[0, 1]);
    let o = run(&[
        "calibrate",
        p.to_str().unwrap(),
        "--columns",
        LSQR_COLUMNS,
        "--robust",
        "none",
        "--keep-duplicates",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("two.txt"), "{e}");
    assert!(e.contains("orientation") || e.contains("axis"), "{e}");
}

#[test]
fn lsqr_two_distant_real_frames_are_refused_as_single_axis() {
    // Frames 0 and 240 differ by a large rotation, but about one axis only: the tip's
    // position along that axis is unobservable and pivotcal must say so.
    let dir = tempfile::tempdir().unwrap();
    let p = lsqr_subset(dir.path(), "two_far.txt", &[0, 240]);
    let o = run(&[
        "calibrate",
        p.to_str().unwrap(),
        "--columns",
        LSQR_COLUMNS,
        "--robust",
        "none",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("single axis"), "{e}");
}

#[test]
fn lsqr_real_frames_repeated_are_refused_with_exit_3() {
    // A "static" real recording: one real frame resent 50 times (what a tracker does when
    // the tool is not moving). Dropped as repeats by default, or kept and found to have
    // no orientation spread: exit 3 either way.
    let dir = tempfile::tempdir().unwrap();
    let p = lsqr_subset(dir.path(), "static.txt", &[7; 50]);
    for extra in [&[][..], &["--keep-duplicates"][..]] {
        let mut args = vec![
            "calibrate",
            p.to_str().unwrap(),
            "--columns",
            LSQR_COLUMNS,
            "--robust",
            "none",
        ];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert_eq!(o.status.code(), Some(3), "{extra:?}: {}", stderr(&o));
    }
}

// ---------------------------------------------------------------------------------------
// LSQRRecipes, NDI Vicra: examples/Data/pivotCalibrationDataWithOutliers.txt
// ---------------------------------------------------------------------------------------

/// A second recording of the same tool and divot with corrupted poses. It has no
/// published result; the reference is the published CLEAN tip above (`LSQR_TIP`).
const LSQR_OUTLIERS: &str = "lsqrrecipes/pivotCalibrationDataWithOutliers.txt";
/// Published clean tip (`knownLSTranslations`) as numbers.
const LSQR_CLEAN_TIP: [f64; 3] = [-17.7799, 1.1113, -156.865];

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

fn lsqr_outliers_calibrate(extra: &[&str]) -> serde_json::Value {
    let p = real(LSQR_OUTLIERS);
    let mut args = vec![
        "calibrate",
        p.to_str().unwrap(),
        "--columns",
        LSQR_COLUMNS,
        "--json",
    ];
    args.extend_from_slice(extra);
    ok_json(&run(&args))
}

#[test]
fn lsqr_outliers_file_is_the_source_bytes() {
    let bytes = std::fs::read(real(LSQR_OUTLIERS)).unwrap();
    // 480 rows of 182 characters plus CR LF: the 88320 characters the source reports.
    assert_eq!(bytes.len(), 88320);
    assert_eq!(bytes.split(|&b| b == b'\n').count(), 481);
    assert!(bytes.starts_with(b"  7.2500000000000000e+000\t"));
    assert!(bytes.ends_with(b"\t  7.1981300000000004e-001\t\r\n"));
}

/// Measured when written: default tip [-17.8996, 0.8657, -157.0939], 0.356 mm from the
/// clean tip, 144 of 480 poses rejected (rows 336-479); `--robust none` gives
/// [-46.708, 7.422, -160.318], 29.8 mm away.
#[test]
fn lsqr_outliers_default_recovers_the_published_clean_tip() {
    let j = lsqr_outliers_calibrate(&[]);
    assert_eq!(j["robust"], "auto");
    assert_eq!(j["poses_total"], 480);
    let tip = vec3(&j["tip"]);
    let d = dist(tip, LSQR_CLEAN_TIP);
    assert!(
        d <= 0.5,
        "default tip {tip:?} is {d} mm from the published clean tip {LSQR_CLEAN_TIP:?}"
    );
    let outliers = j["outliers"].as_array().expect("outliers array");
    assert!(!outliers.is_empty(), "no poses rejected on corrupted data");
    assert_eq!(
        j["poses_used"].as_u64().unwrap() + outliers.len() as u64,
        480
    );

    // The data really are corrupted: using every pose lands further away.
    let plain = lsqr_outliers_calibrate(&["--robust", "none"]);
    let plain_tip = vec3(&plain["tip"]);
    let plain_d = dist(plain_tip, LSQR_CLEAN_TIP);
    assert!(
        plain_d > 0.5,
        "--robust none tip {plain_tip:?} is only {plain_d} mm from the clean tip"
    );
    assert_eq!(plain["poses_used"], 480);
}

/// On the real NDI Vicra recording, whose residuals stay correlated over about a dozen
/// poses (lag-1 0.90-0.95 per component), the tips fitted to its two halves in time
/// differ by an amount their own covariances explain: the squared Mahalanobis distance
/// under the sum of the two covariances is below the chi-square(3) 99.9% point (16.27).
#[test]
fn lsqr_halves_in_time_agree_within_their_covariances() {
    let text = std::fs::read_to_string(real("lsqrrecipes/pivotCalibrationData.txt")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let dir = tempfile::tempdir().unwrap();
    let mut fits = Vec::new();
    for (k, part) in [&lines[..240], &lines[240..]].into_iter().enumerate() {
        let path = dir.path().join(format!("half{k}.txt"));
        std::fs::write(&path, part.join("\n") + "\n").unwrap();
        let j = ok_json(&run(&[
            "calibrate",
            path.to_str().unwrap(),
            "--columns",
            "x,y,z,qx,qy,qz,qw",
            "--json",
        ]));
        assert_eq!(j["uncertainty"]["method"], "block-jackknife");
        let c = &j["tip_covariance"];
        let m = nalgebra::Matrix3::from_fn(|r, s| c[r][s].as_f64().unwrap());
        fits.push((nalgebra::Vector3::from(vec3(&j["tip"])), m));
    }
    let d = fits[0].0 - fits[1].0;
    let s = fits[0].1 + fits[1].1;
    let m2 = (d.transpose() * s.try_inverse().unwrap() * d)[0];
    assert!(
        m2 < 16.27,
        "halves differ by {d:?}, squared Mahalanobis {m2}"
    );
    // And the test can tell: the difference is not negligible against the ellipsoids.
    assert!(m2 > 0.05, "{m2}");
}
