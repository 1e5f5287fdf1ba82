//! docs/calibration.schema.json against what the binary really writes: `calibrate
//! --json` on files (plain, --multi-pivot, --reference, --spin, --trim, --robust ransac
//! on slips, every --method and --robust), the `--out cal.json` file, and live runs
//! (the fake VRPN server; pyigtl with a moving reference). The schema forbids keys it
//! does not declare, so a key added to the output without documenting it fails here;
//! and a damaged copy of a real output must fail, so the check can fail.

mod common;

use common::{
    live_reference_run, pivotcal, run, run_bounded, run_json, s, simulated_rows, vrpn_reports,
    NamedBy,
};
use pivotcal_live::testing::{pivoting_poses, serve_vrpn, VrpnScript};
use pivotcal_live::vrpn::Mode;
use serde_json::{json, Value};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The schema file of the repository, as read at test time.
fn schema() -> &'static Value {
    static SCHEMA: OnceLock<Value> = OnceLock::new();
    SCHEMA.get_or_init(|| {
        let path = repo().join("docs/calibration.schema.json");
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    })
}

fn validator() -> &'static jsonschema::Validator {
    static VALIDATOR: OnceLock<jsonschema::Validator> = OnceLock::new();
    VALIDATOR.get_or_init(|| {
        jsonschema::draft202012::new(schema())
            .unwrap_or_else(|e| panic!("docs/calibration.schema.json does not compile: {e}"))
    })
}

/// Every schema violation of `instance`, as "location: problem".
fn violations(instance: &Value) -> Vec<String> {
    validator()
        .iter_errors(instance)
        .map(|e| format!("{}: {e}", e.instance_path()))
        .collect()
}

#[track_caller]
fn assert_valid(what: &str, instance: &Value) {
    let v = violations(instance);
    assert!(
        v.is_empty(),
        "{what}: the output does not match docs/calibration.schema.json:\n  {}\n{}",
        v.join("\n  "),
        serde_json::to_string_pretty(instance).unwrap()
    );
}

#[track_caller]
fn assert_invalid(what: &str, instance: &Value) {
    assert!(
        !validator().is_valid(instance),
        "{what}: validates, but must not"
    );
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `pivotcal simulate` into `dir/name.csv`.
fn simulate(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let csv = dir.join(format!("{name}.csv"));
    let mut args = vec!["simulate", "--out", s(&csv)];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    csv
}

/// The tool carried along a line from `from` to `to`, 40 mm up (tip out of any divot).
fn transit(from: [f64; 3], to: [f64; 3], n: usize, seed: u64) -> Vec<Vec<f64>> {
    let (seed, count) = (seed.to_string(), n.to_string());
    let mut rows = simulated_rows(&["--poses", &count, "--seed", &seed]);
    for (i, r) in rows.iter_mut().enumerate() {
        let f = i as f64 / n as f64;
        for k in 0..3 {
            r[1 + k] += (to[k] - from[k]) * f + if k == 2 { 40.0 } else { 0.0 };
        }
    }
    rows
}

/// Writes rows as a CSV with a fresh, increasing time column.
fn write_rows(path: &Path, rows: &[Vec<f64>]) -> PathBuf {
    let mut text = String::from("time,x,y,z,qw,qx,qy,qz\n");
    for (i, r) in rows.iter().enumerate() {
        let vals: Vec<String> = r[1..].iter().map(|v| format!("{v}")).collect();
        text.push_str(&format!("{:.4},{}\n", i as f64 * 0.01, vals.join(",")));
    }
    std::fs::write(path, text).unwrap();
    path.to_path_buf()
}

// The scenarios: each returns the real output of one run.

fn plain_run() -> Value {
    run_json(&["calibrate", s(&repo().join("data/sample.csv")), "--json"])
}

fn multi_pivot_run(dir: &Path) -> Value {
    let tip = "8,4,175";
    let (a, b) = ([400.0, -150.0, 1000.0], [430.0, -110.0, 1000.0]);
    let mut rows = transit([300.0, 0.0, 900.0], a, 40, 21);
    rows.extend(simulated_rows(&[
        "--poses",
        "300",
        "--tip",
        tip,
        "--pivot",
        "400,-150,1000",
        "--seed",
        "22",
    ]));
    rows.extend(transit(a, b, 40, 23));
    rows.extend(simulated_rows(&[
        "--poses",
        "300",
        "--tip",
        tip,
        "--pivot",
        "430,-110,1000",
        "--seed",
        "24",
    ]));
    let csv = write_rows(&dir.join("phantom.csv"), &rows);
    run_json(&["calibrate", s(&csv), "--multi-pivot", "--json"])
}

fn reference_run(dir: &Path) -> Value {
    let csv = simulate(
        dir,
        "moving",
        &[
            "--poses",
            "300",
            "--seed",
            "5",
            "--reference-motion",
            "100,20",
        ],
    );
    // The tool named, as a file of several tools needs: the result says which.
    run_json(&[
        "calibrate",
        s(&csv),
        "--tool",
        "stylus",
        "--reference",
        "reference",
        "--json",
    ])
}

fn spin_run(dir: &Path) -> Value {
    let tip = "10,-6,190";
    let pivot = simulate(dir, "pivot", &["--tip", tip, "--seed", "3"]);
    let spin = simulate(
        dir,
        "spin",
        &[
            "--tip",
            tip,
            "--cone",
            "0",
            "--rot-noise",
            "0.1",
            "--poses",
            "200",
            "--seed",
            "4",
        ],
    );
    run_json(&[
        "calibrate",
        s(&pivot),
        "--spin",
        s(&spin),
        "--tip-axes",
        "shaft",
        "--json",
    ])
}

fn trim_run(dir: &Path) -> Value {
    let pivot = [412.0, -150.5, 1020.0];
    let mut rows = transit([300.0, 0.0, 900.0], pivot, 50, 11);
    rows.extend(simulated_rows(&["--poses", "400", "--seed", "12"]));
    rows.extend(transit(pivot, [0.0, 0.0, 800.0], 30, 13));
    let csv = write_rows(&dir.join("messy.csv"), &rows);
    run_json(&["calibrate", s(&csv), "--trim", "--json"])
}

fn slips(dir: &Path) -> PathBuf {
    simulate(
        dir,
        "slips",
        &["--poses", "300", "--outliers", "0.3", "--seed", "8"],
    )
}

fn ransac_run(dir: &Path) -> Value {
    run_json(&["calibrate", s(&slips(dir)), "--robust", "ransac", "--json"])
}

/// A recording whose tracker resent frames: the repeats are skipped and counted.
fn repeated_run(dir: &Path) -> Value {
    let csv = simulate(dir, "clean", &["--poses", "200", "--seed", "9"]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        out += line;
        out += "\n";
        if i > 0 && i % 20 == 0 {
            out += line;
            out += "\n";
        }
    }
    let rep = dir.join("repeated.csv");
    std::fs::write(&rep, out).unwrap();
    run_json(&["calibrate", s(&rep), "--json"])
}

fn keys(v: &Value) -> BTreeSet<String> {
    v.as_object().unwrap().keys().cloned().collect()
}

#[test]
fn schema_is_draft_2020_12_strict_and_documented() {
    let schema = schema();
    assert_eq!(
        schema["$schema"],
        "https://json-schema.org/draft/2020-12/schema"
    );
    if let Err(e) = jsonschema::draft202012::meta::validate(schema) {
        panic!("docs/calibration.schema.json is not a valid draft 2020-12 schema: {e}");
    }
    validator();
    assert_eq!(schema["additionalProperties"], false);
    let required: BTreeSet<&str> = schema["required"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k.as_str().unwrap())
        .collect();
    // The keys the contract promises in every object, and `frame`, which the calibration
    // file always writes.
    let always = [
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
    assert_eq!(required, always.into_iter().collect());
    let props = schema["properties"].as_object().unwrap();
    for (key, p) in props {
        assert!(
            p["description"].as_str().is_some_and(|d| d.len() > 10),
            "{key} has no description"
        );
    }
    for key in required {
        assert!(props.contains_key(key), "required {key} not declared");
    }
    // The accounting and provenance keys are declared; these two are not to be.
    for key in ["version", "poses_rejected", "poses_trimmed", "noise_model"] {
        assert!(props.contains_key(key), "{key} not declared");
    }
    // The damaged copy below adds this key: it must stay undeclared.
    assert!(
        !props.contains_key("tip_length"),
        "tip_length must not be declared"
    );
}

#[test]
fn plain_run_and_its_out_file_validate_and_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let cal = dir.path().join("cal.json");
    let sample = repo().join("data/sample.csv");
    let printed = run_json(&["calibrate", s(&sample), "--json", "--out", s(&cal)]);
    assert_valid("calibrate data/sample.csv --json", &printed);
    let saved = read_json(&cal);
    assert_valid("calibrate --out cal.json (the file)", &saved);
    assert_eq!(saved, printed, "the --out file is the printed object");
    // The object the schema describes is the one digitize reads.
    let o = run(&["digitize", "--calibration", s(&cal), s(&sample)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(printed["frame"], "Tracker");
    assert_eq!(printed["method"], "one-step");
    assert_eq!(printed["robust"], "auto");
}

#[test]
fn multi_pivot_run_validates() {
    let dir = tempfile::tempdir().unwrap();
    let j = multi_pivot_run(dir.path());
    assert_valid("--multi-pivot", &j);
    assert_eq!(j["method"], "multi-pivot");
    for key in [
        "pivots",
        "pivot_poses",
        "pivot_covariances",
        "pivot_distances",
        "segments",
    ] {
        assert!(j.get(key).is_some(), "--multi-pivot wrote no {key}");
    }
    assert_eq!(
        j["pivots"].as_array().unwrap().len(),
        2,
        "{}",
        j["segments"]
    );
    assert!(j["pivot_distances"][0]["distance_sd"].as_f64().unwrap() > 0.0);
}

#[test]
fn reference_run_validates() {
    let dir = tempfile::tempdir().unwrap();
    let j = reference_run(dir.path());
    assert_valid("--reference", &j);
    assert_eq!(j["frame"], "Reference");
    assert!(j.get("reference_pairing").is_some());
    assert_eq!(j["tool"], "stylus");
}

#[test]
fn spin_run_validates() {
    let dir = tempfile::tempdir().unwrap();
    let j = spin_run(dir.path());
    assert_valid("--spin", &j);
    for key in [
        "shaft",
        "shaft_covariance",
        "shaft_sd_deg",
        "shaft_spin_deg",
        "shaft_to_tip_deg",
        "tip_transform",
    ] {
        assert!(j.get(key).is_some(), "--spin wrote no {key}");
    }
}

#[test]
fn trim_run_validates() {
    let dir = tempfile::tempdir().unwrap();
    let j = trim_run(dir.path());
    assert_valid("--trim", &j);
    assert!(j.get("trimmed").is_some());
    assert!(!j["outliers"].as_array().unwrap().is_empty());
}

#[test]
fn ransac_run_on_slips_validates() {
    let dir = tempfile::tempdir().unwrap();
    let j = ransac_run(dir.path());
    assert_valid("--robust ransac on slips", &j);
    assert_eq!(j["robust"], "ransac");
    assert!(j["outliers"].as_array().unwrap().len() > 50);
    assert!(!j["warnings"].as_array().unwrap().is_empty());
}

#[test]
fn repeated_poses_run_validates() {
    let dir = tempfile::tempdir().unwrap();
    let j = repeated_run(dir.path());
    assert_valid("recording with repeated frames", &j);
    assert!(j["skipped"].as_object().is_some_and(|m| !m.is_empty()));
}

#[test]
fn every_method_and_robust_choice_validates() {
    let dir = tempfile::tempdir().unwrap();
    let csv = slips(dir.path());
    for method in ["one-step", "weighted", "corrected", "two-step", "sphere"] {
        let j = run_json(&["calibrate", s(&csv), "--method", method, "--json"]);
        assert_valid(&format!("--method {method}"), &j);
        assert_eq!(j["method"], method);
    }
    for robust in ["auto", "none", "ransac", "irls", "sigma3"] {
        let j = run_json(&["calibrate", s(&csv), "--robust", robust, "--json"]);
        assert_valid(&format!("--robust {robust}"), &j);
        assert_eq!(j["robust"], robust);
    }
}

/// Every key the schema declares is written by one of the runs above: a declared key
/// nothing writes is a stale schema.
#[test]
fn every_declared_key_is_written_by_some_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let runs = [
        plain_run(),
        multi_pivot_run(d),
        reference_run(d),
        spin_run(d),
        trim_run(d),
        ransac_run(d),
        repeated_run(d),
        live_vrpn_run(d),
    ];
    let written: BTreeSet<String> = runs.iter().flat_map(keys).collect();
    for key in schema()["properties"].as_object().unwrap().keys() {
        assert!(
            written.contains(key),
            "{key} is declared but no run writes it"
        );
    }
}

/// `calibrate --live` on a fake VRPN server of 300 poses, with `--out`: the JSON
/// printed, after checking that the file saved is the same object and validates.
fn live_vrpn_run(d: &Path) -> Value {
    let cal = d.join("live.json");
    let script = VrpnScript {
        tracker: "Tracker0".into(),
        reports: vrpn_reports(
            &pivoting_poses(300, [0.0, 0.0, 0.18], [1.2, -0.4, 2.1]),
            1.0e9,
            0.001,
        ),
        per_datagram: 4,
        decoys: true,
        cut_after: None,
    };
    let (port, server) = serve_vrpn(Mode::Udp, script);
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("vrpn://Tracker0@127.0.0.1:{port}"),
        "--poses",
        "300",
        "--json",
        "--max-reconnects",
        "0",
        "--out",
        s(&cal),
    ]);
    let out = run_bounded(cmd, Duration::from_secs(30));
    server.join().unwrap().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let printed: Value = serde_json::from_slice(&out.stdout).unwrap();
    let saved = read_json(&cal);
    assert_valid("calibrate --live --out (the file)", &saved);
    assert_eq!(saved, printed);
    printed
}

#[test]
fn live_vrpn_run_and_its_out_file_validate() {
    let dir = tempfile::tempdir().unwrap();
    let printed = live_vrpn_run(dir.path());
    assert_valid("calibrate --live vrpn://", &printed);
    assert_eq!(printed["poses_used"], 300);
    assert_eq!(printed["live"]["connections"], 1);
}

#[test]
fn live_igtl_reference_run_validates() {
    let Some(j) = live_reference_run(200, NamedBy::Url) else {
        return;
    };
    assert_valid("calibrate --live igtl://...?reference=", &j);
    assert_eq!(j["frame"], "Reference");
    assert!(j["reference_pairing"].get("max_gap_s").is_some());
}

#[test]
fn damaged_copies_of_a_real_output_do_not_validate() {
    let real = plain_run();
    assert_valid("the real output", &real);
    let with = |f: &dyn Fn(&mut serde_json::Map<String, Value>)| {
        let mut v = real.clone();
        f(v.as_object_mut().unwrap());
        v
    };
    // An undocumented key.
    assert_invalid(
        "an unknown key",
        &with(&|m| {
            m.insert("tip_length".into(), json!(12.0));
        }),
    );
    // Wrong types.
    assert_invalid(
        "tip as a string",
        &with(&|m| {
            m.insert("tip".into(), json!("12.5 -7.25 198"));
        }),
    );
    assert_invalid(
        "poses_used as a fraction",
        &with(&|m| {
            m.insert("poses_used".into(), json!(299.5));
        }),
    );
    assert_invalid(
        "tip with two coordinates",
        &with(&|m| {
            m.insert("tip".into(), json!([1.0, 2.0]));
        }),
    );
    assert_invalid(
        "rms_distance as null",
        &with(&|m| {
            m.insert("rms_distance".into(), Value::Null);
        }),
    );
    assert_invalid(
        "an unknown method",
        &with(&|m| {
            m.insert("method".into(), json!("least-squares"));
        }),
    );
    assert_invalid(
        "outliers as a count",
        &with(&|m| {
            m.insert("outliers".into(), json!(3));
        }),
    );
    // A required key missing.
    assert_invalid(
        "no warnings",
        &with(&|m| {
            m.remove("warnings");
        }),
    );
    // An unknown key inside a nested object.
    assert_invalid(
        "an unknown ellipsoid key",
        &with(&|m| {
            m["tip_ellipsoid"]
                .as_object_mut()
                .unwrap()
                .insert("radius".into(), json!(0.1));
        }),
    );
    // What the schema allows: null covariance entries (not estimable), units, and the
    // keys declared ahead of the code, with their types; the same keys mistyped fail.
    assert_valid(
        "null covariance entries and a unit",
        &with(&|m| {
            m.insert(
                "tip_covariance".into(),
                json!([[null, null, null], [null, null, null], [null, null, null]]),
            );
            m.insert("units".into(), json!("mm"));
        }),
    );
    assert_valid(
        "the keys being added",
        &with(&|m| {
            m.insert("version".into(), json!("0.1.0"));
            m.insert("poses_rejected".into(), json!(0));
            m.insert("poses_trimmed".into(), json!(0));
            m.insert(
                "noise_model".into(),
                json!({"trans_sd": 0.2, "rot_sd_deg": 0.02}),
            );
        }),
    );
    assert_invalid(
        "version as a number",
        &with(&|m| {
            m.insert("version".into(), json!(1));
        }),
    );
    assert_invalid(
        "noise_model without rot_sd_deg",
        &with(&|m| {
            m.insert("noise_model".into(), json!({"trans_sd": 0.2}));
        }),
    );
    assert_invalid(
        "poses_rejected negative",
        &with(&|m| {
            m.insert("poses_rejected".into(), json!(-1));
        }),
    );
}
