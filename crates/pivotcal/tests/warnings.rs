//! Every warning of a file calibration through the binary: each recording is made
//! (by `pivotcal simulate`, whose parameters are the truth) to have exactly the weakness
//! the warning names, the warning is in the JSON and on stderr, and a well-made
//! recording of the same length does not get it.

mod common;

use common::{run, s, simulate};
use serde_json::Value;
use std::path::Path;

/// The JSON's warnings and the stderr of `calibrate FILE --json EXTRA`.
fn warnings(csv: &Path, extra: &[&str]) -> (Vec<String>, String) {
    let mut args = vec!["calibrate", s(csv), "--json"];
    args.extend_from_slice(extra);
    let o = run(&args);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(0), "{args:?}: {stderr}");
    let j: Value = serde_json::from_slice(&o.stdout).unwrap();
    let w = j["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect();
    (w, stderr)
}

#[track_caller]
fn assert_warned(what: &str, csv: &Path, extra: &[&str], starts: &str) {
    let (w, stderr) = warnings(csv, extra);
    assert!(w.iter().any(|w| w.starts_with(starts)), "{what}: {w:?}");
    assert!(
        stderr.contains(&format!("pivotcal: warning: {starts}")),
        "{what}: {stderr}"
    );
}

#[track_caller]
fn assert_not_warned(what: &str, csv: &Path, extra: &[&str], starts: &str) {
    let (w, _) = warnings(csv, extra);
    assert!(!w.iter().any(|w| w.starts_with(starts)), "{what}: {w:?}");
}

#[test]
fn each_weakness_gets_its_warning_and_a_good_recording_none() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (good, _) = simulate(d, "good", &["--poses", "300", "--seed", "3"]);
    let (w, _) = warnings(&good, &[]);
    assert!(w.is_empty(), "a good recording: {w:?}");

    // The tool barely turned at all: a 5 degree cone, 5 degrees of spin.
    let (small, _) = simulate(
        d,
        "small",
        &[
            "--poses", "300", "--cone", "5", "--spin", "5", "--seed", "3",
        ],
    );
    assert_warned("small spread", &small, &[], "small orientation spread");

    // Spun all the way round but tilted 4 degrees: the axis is poorly determined.
    let (spun, _) = simulate(d, "spun", &["--poses", "300", "--cone", "4", "--seed", "3"]);
    assert_warned("spin only", &spun, &[], "little tilt");
    assert_warned(
        "spin only",
        &spun,
        &[],
        "one direction is poorly determined",
    );
    assert_not_warned("good", &good, &[], "little tilt");

    // Eight poses.
    let (few, _) = simulate(d, "few", &["--poses", "8", "--seed", "3"]);
    assert_warned("eight poses", &few, &[], "only 8 poses");
    assert_not_warned("300 poses", &good, &[], "only ");

    // Rotation noise on a narrow cone biases least squares.
    let (biased, _) = simulate(
        d,
        "biased",
        &[
            "--poses",
            "1000",
            "--cone",
            "10",
            "--rot-noise",
            "0.1",
            "--seed",
            "3",
        ],
    );
    assert_warned("rotation bias", &biased, &[], "rotation noise (");
    assert_not_warned("good", &good, &[], "rotation noise (");

    // Slips rejected, and how many.
    let (slips, truth) = simulate(
        d,
        "slips",
        &["--poses", "300", "--outliers", "0.1", "--seed", "3"],
    );
    let n = truth["slipped"].as_array().unwrap().len();
    assert_warned(
        "slips",
        &slips,
        &[],
        &format!("{n} of 300 poses rejected as outliers"),
    );

    // The divot moved: residuals far beyond a tracker's noise.
    let (moved, _) = simulate(d, "moved", &["--poses", "300", "--seed", "3"]);
    let text = std::fs::read_to_string(&moved).unwrap();
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        if i > 150 {
            // The second half 8 mm away along x.
            let mut v: Vec<String> = line.split(',').map(str::to_string).collect();
            v[1] = (v[1].parse::<f64>().unwrap() + 8.0).to_string();
            out += &v.join(",");
        } else {
            out += line;
        }
        out += "\n";
    }
    std::fs::write(&moved, out).unwrap();
    assert_warned(
        "moved divot",
        &moved,
        &["--robust", "none"],
        "large residuals",
    );

    // Several divots: the default refuses them naming --multi-pivot, another
    // estimator warns, and with --multi-pivot the segments instead.
    let (phantom, _) = simulate(d, "phantom", &["--divots", "3", "--seed", "3"]);
    let o = run(&["calibrate", s(&phantom)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("3 different divots in turn") && err.contains("--multi-pivot"),
        "{err}"
    );
    assert_warned(
        "three divots",
        &phantom,
        &["--robust", "none"],
        "several divots",
    );
    assert_warned(
        "three divots",
        &phantom,
        &["--multi-pivot"],
        "3 divot(s) in 3 segment(s)",
    );
}
