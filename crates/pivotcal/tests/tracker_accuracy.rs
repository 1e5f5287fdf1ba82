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

mod common;

use common::{run, s};
use nalgebra::Vector3;
use pivotcal_trackersim::{write_csv, Scenario};
use serde_json::Value;
use std::path::Path;
use std::process::Output;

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

/// A fake VRPN server (TCP) streaming a simulated recording (time, pose) once.
fn serve(sc: &Scenario) -> u16 {
    use pivotcal_live::testing::{serve_vrpn, VrpnScript};
    use pivotcal_live::vrpn::wire::PosQuat;
    use pivotcal_live::vrpn::Mode;
    let rec = sc.generate();
    let reports: Vec<_> = rec
        .tool
        .iter()
        .flatten()
        .map(|p| {
            let q = nalgebra::UnitQuaternion::from_matrix(&p.r);
            (
                1.5e9 + p.time,
                PosQuat {
                    sensor: 0,
                    position: [p.t.x, p.t.y, p.t.z],
                    quaternion_xyzw: [q.i, q.j, q.k, q.w],
                },
            )
        })
        .collect();
    let (port, _server) = serve_vrpn(
        Mode::TcpOnly,
        VrpnScript {
            tracker: "Tracker0".into(),
            reports,
            per_datagram: 5,
            decoys: false,
            cut_after: None,
        },
    );
    port
}

fn live(sc: &Scenario, extra: &[&str]) -> (Output, Value) {
    let port = serve(sc);
    let url = format!("vrpn+tcp://Tracker0@127.0.0.1:{port}");
    let mut args = vec![
        "calibrate",
        "--live",
        &url,
        "--json",
        "--max-reconnects",
        "0",
    ];
    args.extend_from_slice(extra);
    let out = run(&args);
    let j = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    (out, j)
}

fn radius(j: &Value) -> f64 {
    j["tip_ellipsoid"]["semi_axes"][0].as_f64().unwrap()
}

/// `--until-ci` stops on the covariance the result reports, the tracker's accuracy
/// included: the saved radius is below the target, and reaching it takes more poses
/// than without the accuracy (whose radius is smaller).
#[test]
fn live_until_ci_stops_on_the_reported_covariance_with_the_accuracy() {
    let sc = Scenario {
        poses: 6000,
        ..recording(11, 12, false)
    };
    let acc = ACCURACY.to_string();
    let (out, with) = live(&sc, &["--until-ci", "0.8", "--tracker-accuracy", &acc]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert_eq!(with["uncertainty"]["tracker_accuracy"], ACCURACY, "{with}");
    assert!(radius(&with) < 0.8, "{with}");
    let used_with = with["poses_used"].as_u64().unwrap();
    assert!(used_with < 6000, "never stopped: {stderr}");
    let (out, without) = live(&sc, &["--until-ci", "0.8"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(without["uncertainty"]["tracker_accuracy"], Value::Null);
    assert!(radius(&without) < 0.8);
    let used_without = without["poses_used"].as_u64().unwrap();
    eprintln!("until-ci 0.8: {used_with} poses with the accuracy, {used_without} without");
    assert!(used_with > used_without, "{used_with} vs {used_without}");
}

/// A target below what the tracker's accuracy allows is said on stderr, and the run
/// stops by itself long before the source runs out, with the warning in the result.
#[test]
fn live_until_ci_below_the_accuracy_stops_and_says_so() {
    let sc = Scenario {
        poses: 8000,
        ..recording(21, 22, false)
    };
    let acc = ACCURACY.to_string();
    let (out, j) = live(&sc, &["--until-ci", "0.05", "--tracker-accuracy", &acc]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("--until-ci 0.05 cannot be reached"),
        "{stderr}"
    );
    assert!(
        stderr.contains("which more poses do not shrink"),
        "{stderr}"
    );
    let used = j["poses_used"].as_u64().unwrap();
    assert!(used < 8000, "ran to the end of the source: {stderr}");
    let warnings = j["warnings"].to_string();
    assert!(warnings.contains("cannot be reached"), "{warnings}");
    eprintln!(
        "until-ci 0.05 with 0.25 accuracy: stopped at {used} poses, radius {}",
        radius(&j)
    );
}

/// The table says what the ellipsoid covers, with and without the accuracy, and so
/// does the page's summary; a bad accuracy is bad input.
#[test]
fn calibrate_says_what_the_ellipsoid_covers() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("rec.csv");
    write(&csv, &recording(3, 4, false));
    // The unit named in the header, as the table then says it.
    let text = std::fs::read_to_string(&csv).unwrap();
    let text = text.replacen("time,x,y,z,", "time,tx_mm,ty_mm,tz_mm,", 1);
    std::fs::write(&csv, text).unwrap();
    let out = run(&["calibrate", s(&csv)]);
    assert!(out.status.success());
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("covers this recording's noise only (not the tracker's systematic error: give --tracker-accuracy MM)"),
        "{table}"
    );
    let page = dir.path().join("r.html");
    let out = run(&[
        "calibrate",
        s(&csv),
        "--tracker-accuracy",
        "0.25",
        "--report",
        s(&page),
    ]);
    assert!(out.status.success());
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("includes the tracker's stated accuracy (0.25 mm RMS, optical)"),
        "{table}"
    );
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        html.contains("includes the tracker&#39;s stated accuracy (0.25 mm RMS, optical)")
            || html.contains("includes the tracker's stated accuracy (0.25 mm RMS, optical)"),
        "the page does not say what the ellipsoid covers"
    );
    for bad in ["-1", "0", "abc", "nan"] {
        for cmd in [
            vec!["calibrate", s(&csv), "--tracker-accuracy", bad],
            vec![
                "calibrate",
                "--live",
                "vrpn+tcp://T@127.0.0.1:1",
                "--tracker-accuracy",
                bad,
            ],
            vec![
                "verify",
                "--calibration",
                "c.json",
                s(&csv),
                "--tracker-accuracy",
                bad,
            ],
            vec![
                "plan",
                "--noise",
                "0.1",
                "--length",
                "150",
                "--cone",
                "30",
                "--target-ci",
                "0.5",
                "--tracker-accuracy",
                bad,
            ],
        ] {
            let out = run(&cmd);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{cmd:?}: {err}");
            assert!(err.contains("accuracy"), "{cmd:?}: {err}");
        }
    }
}

/// `plan --tracker-accuracy`: the accuracy's floor is stated, a target above it takes
/// more poses than without it, and one below it cannot be reached with any number of
/// poses (exit 3, saying why).
#[test]
fn plan_includes_the_accuracy_floor() {
    let base = [
        "plan", "--noise", "0.2", "--length", "160", "--cone", "30", "--json",
    ];
    let json = |extra: &[&str]| -> Value {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        let out = run(&a);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let plain = json(&["--target-ci", "1.0"]);
    let with = json(&["--target-ci", "1.0", "--tracker-accuracy", "0.25"]);
    assert_eq!(plain["accuracy_ci95"], Value::Null);
    let floor = with["accuracy_ci95"].as_f64().unwrap();
    assert!(floor > 0.0 && floor < 1.0, "{with}");
    assert!(
        with["poses"].as_u64() > plain["poses"].as_u64(),
        "{with} {plain}"
    );
    assert!(with["tip_ci95"].as_f64().unwrap() <= 1.0);
    // The poses planned reach the target with the floor included.
    let n = with["poses"].as_u64().unwrap().to_string();
    let at = json(&["--poses", &n, "--tracker-accuracy", "0.25"]);
    assert!(at["tip_ci95"].as_f64().unwrap() <= 1.0, "{at}");
    let fewer = (with["poses"].as_u64().unwrap() - 1).to_string();
    let below = json(&["--poses", &fewer, "--tracker-accuracy", "0.25"]);
    assert!(below["tip_ci95"].as_f64().unwrap() > 1.0, "{below}");
    let target = format!("{}", floor * 0.95);
    let out = run(&[
        "plan",
        "--noise",
        "0.2",
        "--length",
        "160",
        "--cone",
        "30",
        "--target-ci",
        &target,
        "--tracker-accuracy",
        "0.25",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("cannot be reached") && err.contains("more poses do not shrink"),
        "{err}"
    );
    let out = run(&[
        "plan",
        "--noise",
        "0.2",
        "--length",
        "160",
        "--cone",
        "30",
        "--target-ci",
        "1.0",
        "--tracker-accuracy",
        "0.25",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("tracker accuracy 0.25 RMS"), "{text}");
}

/// `verify`'s table and page say what the interval covers, with and without the
/// accuracy.
#[test]
fn verify_says_what_the_interval_covers() {
    let dir = tempfile::tempdir().unwrap();
    let (cal_csv, check_csv) = (dir.path().join("cal.csv"), dir.path().join("check.csv"));
    write(&cal_csv, &recording(31, 32, false));
    write(&check_csv, &recording(33, 32, true));
    let cal = dir.path().join("cal.json");
    assert!(run(&["calibrate", s(&cal_csv), "--out", s(&cal)])
        .status
        .success());
    let args = ["verify", "--calibration", s(&cal), s(&check_csv)];
    let out = run(&args);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("covers the recordings' noise only (not the tracker's systematic error: give --tracker-accuracy MM)"),
        "{text}"
    );
    let page = dir.path().join("v.html");
    let mut with = args.to_vec();
    with.extend(["--tracker-accuracy", "0.25", "--report", s(&page)]);
    let out = run(&with);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(
            "includes the tracker's stated accuracy (0.25 RMS, optical) for both recordings"
        ),
        "{text}"
    );
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        html.contains("includes the tracker's stated accuracy (0.25 RMS, optical)"),
        "no line on the page"
    );
}

/// `--tracker-kind`: an electromagnetic sensor's error changes more slowly across the
/// volume than an optical tool's fitted pose (the model's length is longer), so the same
/// stated accuracy adds less to the tip; the JSON and the table say which kind was
/// taken; a kind without an accuracy, or an unknown kind, is bad input.
#[test]
fn tracker_kind_sets_the_model_and_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("em.csv");
    write(
        &csv,
        &Scenario {
            seed: 5,
            poses: 300,
            ..Scenario::em_sensor()
        },
    );
    let tip_var = |extra: &[&str]| -> (f64, Value) {
        let mut args = vec!["calibrate", s(&csv), "--json"];
        args.extend(extra);
        let out = run(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j: Value = serde_json::from_slice(&out.stdout).unwrap();
        let c = &j["tip_covariance"];
        let trace: f64 = (0..3).map(|k| c[k][k].as_f64().unwrap()).sum();
        (trace, j)
    };
    let (none, j0) = tip_var(&[]);
    assert!(j0["uncertainty"].get("tracker_kind").is_none());
    let (optical, j1) = tip_var(&["--tracker-accuracy", "1.5"]);
    assert_eq!(j1["uncertainty"]["tracker_kind"], "optical");
    let (em, j2) = tip_var(&["--tracker-accuracy", "1.5", "--tracker-kind", "em"]);
    assert_eq!(j2["uncertainty"]["tracker_kind"], "electromagnetic");
    assert!(none < em && em < optical, "{none} {em} {optical}");
    // The gradient's part scales as 1 / length^2: about a quarter with twice the length.
    let ratio = (em - none) / (optical - none);
    assert!(ratio > 0.15 && ratio < 0.4, "{ratio}");
    let out = run(&[
        "calibrate",
        s(&csv),
        "--tracker-accuracy",
        "1.5",
        "--tracker-kind",
        "em",
    ]);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("includes the tracker's stated accuracy (1.5 RMS, electromagnetic)"),
        "{table}"
    );
    for (args, says) in [
        (
            vec!["calibrate", s(&csv), "--tracker-kind", "em"],
            "--tracker-accuracy",
        ),
        (
            vec![
                "calibrate",
                s(&csv),
                "--tracker-accuracy",
                "1",
                "--tracker-kind",
                "sonar",
            ],
            "electromagnetic",
        ),
    ] {
        let out = run(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let plan = |kind: &str| -> f64 {
        let out = run(&[
            "plan",
            "--noise",
            "0.7",
            "--length",
            "160",
            "--cone",
            "30",
            "--poses",
            "500",
            "--tracker-accuracy",
            "1.5",
            "--tracker-kind",
            kind,
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(
            j["tracker_kind"],
            if kind == "em" {
                "electromagnetic"
            } else {
                kind
            }
        );
        j["accuracy_ci95"].as_f64().unwrap()
    };
    let (po, pe) = (plan("optical"), plan("em"));
    assert!(pe < po, "{pe} {po}");
}
