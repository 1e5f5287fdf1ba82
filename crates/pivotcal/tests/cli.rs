//! The `pivotcal` binary end to end: simulate -> calibrate -> digitize, the JSON schema,
//! and every error path with its exit code and message.

mod common;

use common::{indices, json, run, run_json, run_stdin, s, simulate, stderr, stdout};
use std::path::Path;

fn vec3(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().expect("array");
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn calibrate_simulated_recording_recovers_truth_with_schema() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(dir.path(), "rec", &["--poses", "400", "--seed", "3"]);
    let o = run(&["calibrate", csv.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = json(&o);
    for key in [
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
    ] {
        assert!(j.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(j["poses_total"], 400);
    assert_eq!(j["poses_used"], 400);
    assert_eq!(j["method"], "one-step");
    let err = dist(vec3(&j["tip"]), vec3(&truth["tip"]));
    // 0.2 mm noise, 400 poses: the tip error is a few hundredths of a millimetre.
    assert!(err < 0.15, "tip error {err}");
    assert!(dist(vec3(&j["pivot"]), vec3(&truth["pivot"])) < 0.15);
    // rms_component of 0.2 mm Gaussian noise plus 0.02 deg at ~200 mm.
    let rc = j["rms_component"].as_f64().unwrap();
    assert!((0.18..0.26).contains(&rc), "rms_component {rc}");
    let rd = j["rms_distance"].as_f64().unwrap();
    assert!((rd / rc - 3f64.sqrt()).abs() < 1e-9);
    assert!(j["mean_distance"].as_f64().unwrap() <= rd);
    assert!(j["max_distance"].as_f64().unwrap() >= rd);
}

#[test]
fn human_output_names_every_figure() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "100"]);
    let o = run(&["calibrate", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    for word in [
        "rms_component",
        "rms_distance",
        "mean_distance",
        "max_distance",
        "95% ellipsoid",
        "tilt ",
        "spin ",
        "weakest direction",
        "100 used of 100 read",
    ] {
        assert!(s.contains(word), "missing {word:?} in\n{s}");
    }
    // The line on what the ellipsoid covers names the tracker's systematic error, an
    // error of the tracker and not one of the four figures.
    let s = s.replace("the tracker's systematic error", "");
    let bare_rms = s
        .to_lowercase()
        .split(|c: char| !(c.is_alphanumeric() || c == '_'))
        .any(|tok| tok == "rms" || tok == "error");
    assert!(!bare_rms, "a bare RMS or error in\n{s}");
}

#[test]
fn stdin_and_out_file_round_trip_into_digitize() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(dir.path(), "rec", &["--poses", "300", "--seed", "5"]);
    let cal = dir.path().join("cal.json");
    let o = run_stdin(
        &["calibrate", "-", "--out", cal.to_str().unwrap()],
        &std::fs::read(&csv).unwrap(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // Digitize the same poses: every tip lands on the pivot (within the noise).
    let o = run(&[
        "digitize",
        "--calibration",
        cal.to_str().unwrap(),
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time,x,y,z"));
    let pivot = vec3(&truth["pivot"]);
    let mut n = 0;
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        assert!(dist([v[1], v[2], v[3]], pivot) < 2.0, "{line}");
        n += 1;
    }
    assert_eq!(n, 300);
    let o = run(&[
        "digitize",
        "--calibration",
        cal.to_str().unwrap(),
        "--mean",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    let first = s.lines().next().unwrap();
    let nums: Vec<f64> = first
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    assert!(dist([nums[0], nums[1], nums[2]], pivot) < 0.1, "{s}");
}

#[test]
fn residuals_file_has_one_row_per_pose() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "50"]);
    let res = dir.path().join("res.csv");
    let o = run(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--json",
        "--residuals",
        res.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = json(&o);
    let text = std::fs::read_to_string(&res).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows[0], "index,used,distance,rx,ry,rz");
    assert_eq!(rows.len(), 51);
    let mut sum_sq = 0.0;
    for row in &rows[1..] {
        let v: Vec<f64> = row.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v[1], 1.0);
        assert!((v[2] - (v[3] * v[3] + v[4] * v[4] + v[5] * v[5]).sqrt()).abs() < 1e-9);
        sum_sq += v[2] * v[2];
    }
    let rd = (sum_sq / 50.0).sqrt();
    assert!((rd - j["rms_distance"].as_f64().unwrap()).abs() < 1e-9);
}

/// Writes `time,x,y,z,qw,qx,qy,qz` rows from (angle about `axis`, translation) pairs.
fn write_rows(path: &Path, rows: &[[f64; 8]]) {
    let mut s = String::from("time,x,y,z,qw,qx,qy,qz\n");
    for r in rows {
        s += &format!(
            "{},{},{},{},{},{},{},{}\n",
            r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7]
        );
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn duplicates_are_dropped_and_reported_unless_kept() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "60"]);
    // Repeat every third data line (trackers resend their last frame).
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut out = String::new();
    let mut repeats = Vec::new();
    let mut index = 0usize;
    for (i, line) in text.lines().enumerate() {
        out += line;
        out += "\n";
        if i == 0 {
            continue;
        }
        index += 1;
        if i % 3 == 0 {
            out += line;
            out += "\n";
            repeats.push(index);
            index += 1;
        }
    }
    let dup = dir.path().join("dup.csv");
    std::fs::write(&dup, out).unwrap();
    let j = json(&run(&["calibrate", dup.to_str().unwrap(), "--json"]));
    assert_eq!(j["poses_total"], 60 + repeats.len());
    assert_eq!(j["poses_used"], 60);
    let outliers: Vec<usize> = j["outliers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(outliers, repeats);
    let j = json(&run(&[
        "calibrate",
        dup.to_str().unwrap(),
        "--json",
        "--keep-duplicates",
    ]));
    assert_eq!(j["poses_used"], 60 + repeats.len());
}

#[test]
fn duplicates_at_every_position_match_sequential_semantics() {
    // Large enough that the reader splits the file across threads; a run of identical
    // rows at every point means one of them straddles any chunk boundary.
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "20000", "--seed", "11"]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        out += line;
        out += "\n";
        if i > 0 {
            out += line;
            out += "\n";
        }
    }
    let dup = dir.path().join("dup.csv");
    std::fs::write(&dup, out).unwrap();
    let j = json(&run(&["calibrate", dup.to_str().unwrap(), "--json"]));
    assert_eq!(j["poses_total"], 40000);
    assert_eq!(j["poses_used"], 20000);
    let outliers = j["outliers"].as_array().unwrap();
    assert_eq!(outliers.len(), 20000);
    assert!(outliers
        .iter()
        .enumerate()
        .all(|(k, v)| v.as_u64().unwrap() as usize == 2 * k + 1));
}

fn quat_about(axis: [f64; 3], angle: f64) -> [f64; 4] {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let s = (angle / 2.0).sin() / n;
    [(angle / 2.0).cos(), axis[0] * s, axis[1] * s, axis[2] * s]
}

#[test]
fn single_axis_rotation_is_refused_with_exit_3_naming_the_axis() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hinge.csv");
    // Rotation about tool-frame z only (a spin), tip on that axis: z is unobservable.
    let rows: Vec<[f64; 8]> = (0..50)
        .map(|i| {
            let q = quat_about([0.0, 0.0, 1.0], i as f64 * 0.1);
            [i as f64, 10.0, 20.0, 30.0, q[0], q[1], q[2], q[3]]
        })
        .collect();
    write_rows(&path, &rows);
    let o = run(&["calibrate", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("single axis") && e.contains("[0.0000, 0.0000, 1.0000]"),
        "{e}"
    );
}

#[test]
fn same_orientation_is_refused_in_any_units() {
    let dir = tempfile::tempdir().unwrap();
    for scale in [1.0, 0.001] {
        let path = dir.path().join("static.csv");
        let rows: Vec<[f64; 8]> = (0..30)
            .map(|i| {
                [
                    i as f64,
                    scale * (100.0 + 0.1 * i as f64),
                    scale * 5.0,
                    scale * 3.0,
                    1.0,
                    0.0,
                    0.0,
                    0.0,
                ]
            })
            .collect();
        write_rows(&path, &rows);
        let o = run(&["calibrate", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
        assert!(stderr(&o).contains("same orientation"), "{}", stderr(&o));
    }
}

#[test]
fn too_few_poses_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("one.csv");
    write_rows(&path, &[[0.0, 1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0]]);
    let o = run(&["calibrate", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3));
    assert!(stderr(&o).contains("usable pose"), "{}", stderr(&o));
}

#[test]
fn max_rms_distance_limit_exits_4() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "100"]);
    let o = run(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--max-rms-distance",
        "0.01",
    ]);
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert!(stderr(&o).contains("rms_distance"));
    let o = run(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--max-rms-distance",
        "10",
    ]);
    assert_eq!(o.status.code(), Some(0));
}

#[test]
fn bad_input_exits_2_naming_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.csv");
    let o = run(&["calibrate", missing.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("nope.csv"), "{}", stderr(&o));

    let bad = dir.path().join("bad.csv");
    std::fs::write(
        &bad,
        "time,x,y,z,qw,qx,qy,qz\n0,1,2,3,1,0,0,0\n1,1,2,oops,1,0,0,0\n",
    )
    .unwrap();
    let o = run(&["calibrate", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("bad.csv:3"), "{e}");

    let norm = dir.path().join("norm.csv");
    std::fs::write(&norm, "x,y,z,qw,qx,qy,qz\n1,2,3,0.9,0,0,0\n").unwrap();
    let o = run(&["calibrate", norm.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("norm.csv:2") && stderr(&o).contains("quaternion"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn seven_headerless_columns_explain_both_quaternion_orders() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("seven.txt");
    std::fs::write(&p, "1 2 3 1 0 0 0\n1 2 3 1 0 0 0\n").unwrap();
    let o = run(&["calibrate", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("x,y,z,qw,qx,qy,qz") && e.contains("x,y,z,qx,qy,qz,qw"),
        "{e}"
    );
}

#[test]
fn unknown_method_and_bad_calibration_file_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "20"]);
    let o = run(&["calibrate", csv.to_str().unwrap(), "--method", "magic"]);
    assert_eq!(o.status.code(), Some(2));
    let cal = dir.path().join("cal.json");
    std::fs::write(&cal, "{\"tip\": [1, 2]}").unwrap();
    let o = run(&[
        "digitize",
        "--calibration",
        cal.to_str().unwrap(),
        csv.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cal.json"), "{}", stderr(&o));
}

#[test]
fn every_subcommand_has_help_with_an_example() {
    for sub in ["calibrate", "digitize", "simulate"] {
        let o = run(&[sub, "--help"]);
        assert!(o.status.success());
        assert!(
            stdout(&o).contains("Example"),
            "{sub} --help has no example"
        );
    }
}

#[test]
fn out_picks_the_format_by_extension_or_out_format() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "100"]);
    let csv = csv.to_str().unwrap();
    let j = json(&run(&["calibrate", csv, "--json"]));
    let tip = vec3(&j["tip"]);
    let mean = j["mean_distance"].as_f64().unwrap();

    let xml = dir.path().join("cal.xml");
    assert!(run(&["calibrate", csv, "--out", xml.to_str().unwrap()])
        .status
        .success());
    let x = std::fs::read_to_string(&xml).unwrap();
    assert!(
        x.contains("From=\"StylusTip\" To=\"Stylus\"") && x.contains("Date=\""),
        "{x}"
    );
    let err: f64 = x
        .split("Error=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((err - mean).abs() < 1e-9, "PLUS Error is the mean distance");
    let matrix: Vec<f64> = x
        .split("Matrix=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(matrix.len(), 16);
    assert!(
        (matrix[3] - tip[0]).abs() < 1e-9
            && (matrix[7] - tip[1]).abs() < 1e-9
            && (matrix[11] - tip[2]).abs() < 1e-9
    );

    let txt = dir.path().join("cal.txt");
    assert!(run(&["calibrate", csv, "--out", txt.to_str().unwrap()])
        .status
        .success());
    let m: Vec<f64> = std::fs::read_to_string(&txt)
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(m.len(), 16);
    assert!((m[11] - tip[2]).abs() < 1e-9 && m[15] == 1.0);

    let tfm = dir.path().join("cal.tfm");
    assert!(run(&["calibrate", csv, "--out", tfm.to_str().unwrap()])
        .status
        .success());
    assert!(std::fs::read_to_string(&tfm)
        .unwrap()
        .starts_with("#Insight Transform File V1.0"));

    // --out-format overrides the extension; the JSON reads back into digitize.
    let forced = dir.path().join("cal.txt.out");
    assert!(run(&[
        "calibrate",
        csv,
        "--out",
        forced.to_str().unwrap(),
        "--out-format",
        "json"
    ])
    .status
    .success());
    let back: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&forced).unwrap()).unwrap();
    assert_eq!(vec3(&back["tip"]), tip);
    let o = run(&[
        "calibrate",
        csv,
        "--out",
        forced.to_str().unwrap(),
        "--out-format",
        "pdf",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

/// `plan` and `simulate` refuse the values the library refuses, each message naming the
/// option as typed, the value and what it must be (exit 2); the edges are taken.
#[test]
fn plan_and_simulate_word_the_librarys_checks_with_their_options() {
    for (args, shown) in [
        (
            &[
                "plan", "--noise", "0", "--length", "200", "--cone", "30", "--poses", "50",
            ][..],
            "--noise 0: must be a positive number",
        ),
        (
            &[
                "plan",
                "--noise",
                "0.2",
                "--rot-noise=-1",
                "--length",
                "200",
                "--cone",
                "30",
                "--poses",
                "50",
            ],
            "--rot-noise -1: must be zero or a positive number",
        ),
        (
            &[
                "plan", "--noise", "0.2", "--length", "200", "--cone", "85", "--poses", "50",
            ],
            "--cone 85: must be above 0 and at most 80 degrees",
        ),
        (
            &[
                "plan", "--noise", "0.2", "--length", "200", "--cone", "30", "--poses", "2",
            ],
            "--poses 2: must be at least 3",
        ),
        (
            &["simulate", "--cone", "95"],
            "--cone 95: must be between 0 and 90 degrees",
        ),
        (
            &["simulate", "--spin", "200"],
            "--spin 200: must be between 0 and 180 degrees",
        ),
        (
            &["simulate", "--outliers", "1.5"],
            "--outliers 1.5: must be between 0 and 1",
        ),
        (
            &["simulate", "--divots", "0"],
            "--divots 0: must be at least 1",
        ),
        (
            &["simulate", "--divots", "2", "--sweep", "10,130"],
            "--sweep 130: must be between 0 and 120 degrees",
        ),
    ] {
        let o = run(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(shown), "{args:?}: {}", stderr(&o));
    }
    let o = run(&[
        "simulate",
        "--poses",
        "10",
        "--cone",
        "90",
        "--spin",
        "0",
        "--outliers",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// Rows whose status is not OK are counted in `outliers` by their input index (and in
/// `skipped`), and `poses_total = poses_used + len(outliers)`.
#[test]
fn status_rows_are_listed_in_outliers() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "120", "--seed", "2"]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let bad = [0usize, 7, 8, 50, 119];
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 {
            out += &format!("{line},status\n");
        } else {
            let st = if bad.contains(&(i - 1)) {
                "MISSING"
            } else {
                "OK"
            };
            out += &format!("{line},{st}\n");
        }
    }
    let f = dir.path().join("status.csv");
    std::fs::write(&f, out).unwrap();
    let j = run_json(&["calibrate", s(&f), "--json"]);
    assert_eq!(
        indices(&j["outliers"]),
        bad.iter().map(|&b| b as u64).collect::<Vec<_>>()
    );
    assert_eq!(j["poses_total"], 120);
    assert_eq!(j["poses_used"], 115);
    let skipped: u64 = j["skipped"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(skipped, 5, "{}", j["skipped"]);
}

/// A recording of 60,000 poses (beyond any buffer of the readers) through the binary,
/// from a file and from stdin: every pose used, the known tip.
#[test]
fn a_long_recording_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(dir.path(), "long", &["--poses", "60000", "--seed", "9"]);
    let j = run_json(&["calibrate", s(&csv), "--json"]);
    assert_eq!(j["poses_used"], 60000);
    let err = (0..3)
        .map(|k| (j["tip"][k].as_f64().unwrap() - truth["tip"][k].as_f64().unwrap()).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(err < 0.05, "tip off by {err}");
    let o = common::run_stdin(&["calibrate", "-", "--json"], &std::fs::read(&csv).unwrap());
    let k: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(k["tip"], j["tip"], "stdin reads the same");
}
