//! The mistakes users make, through the binary: each is named in the words of the
//! mistake, and the way out is given. Ground truth comes from `pivotcal simulate`
//! (its truth file) or from the definition computed here independently.

mod live_common;

use live_common::{pivotcal, run_bounded};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Duration;

fn run(args: &[&str]) -> Output {
    let mut c = pivotcal();
    c.args(args);
    run_bounded(c, Duration::from_secs(120))
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[track_caller]
fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}\n{}", stdout(o), stderr(o));
    stdout(o)
}

fn json(o: &Output) -> Value {
    serde_json::from_str(&ok(o)).unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(o)))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A simulated recording (CSV `time,x,y,z,qw,qx,qy,qz`, mm) and its truth.
fn simulate(dir: &Path, name: &str, extra: &[&str]) -> (PathBuf, Value) {
    live_common::simulate(dir, name, extra)
}

/// The rows of a simulated CSV: `[time, x, y, z, qw, qx, qy, qz]`.
fn rows(csv: &Path) -> Vec<[f64; 8]> {
    std::fs::read_to_string(csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            std::array::from_fn(|k| v[k])
        })
        .collect()
}

fn vec3(v: &Value) -> [f64; 3] {
    std::array::from_fn(|k| v[k].as_f64().unwrap())
}

fn matrix4(v: &Value) -> [[f64; 4]; 4] {
    std::array::from_fn(|r| std::array::from_fn(|c| v[r][c].as_f64().unwrap()))
}

fn numbers(text: &str) -> Vec<f64> {
    text.split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect()
}

/// The same recording as a ROS `rostopic echo -p` CSV of PoseStamped, in metres.
fn write_ros_metres(from: &Path, to: &Path) {
    let mut text = String::from("%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x,field.pose.position.y,field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n");
    for (i, r) in rows(from).iter().enumerate() {
        let ns = (r[0] * 1e9) as u64 + 1_000_000_000;
        text += &format!(
            "{ns},{i},{ns},world,{},{},{},{},{},{},{}\n",
            r[1] / 1000.0,
            r[2] / 1000.0,
            r[3] / 1000.0,
            r[5],
            r[6],
            r[7],
            r[4]
        );
    }
    std::fs::write(to, text).unwrap();
}

// ------------------------------------------------------------------ --out, read back

#[test]
fn out_with_an_unknown_extension_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "100"]);
    for name in ["cal.yaml", "cal"] {
        let out = dir.path().join(name);
        let res = dir.path().join(format!("{name}.res.csv"));
        let o = run(&[
            "calibrate",
            s(&csv),
            "--out",
            s(&out),
            "--residuals",
            s(&res),
        ]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        let e = stderr(&o);
        for word in [".json", ".xml", ".tfm", ".txt", "--out-format"] {
            assert!(e.contains(word), "{name}: {e}");
        }
        assert!(!out.exists(), "{name} was written");
        assert!(!res.exists(), "the residuals of {name} were written");
        assert!(stdout(&o).is_empty(), "{}", stdout(&o));
    }
    // Refused before connecting, live too (nothing listens on port 1).
    let o = run(&[
        "calibrate",
        "--live",
        "igtl://127.0.0.1:1/Stylus",
        "--out",
        s(&dir.path().join("live.yaml")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("cannot tell the format"),
        "{}",
        stderr(&o)
    );
    // With --out-format the name is the user's business.
    let out = dir.path().join("cal.yaml");
    ok(&run(&[
        "calibrate",
        s(&csv),
        "--out",
        s(&out),
        "--out-format",
        "json",
    ]));
    let j: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert!(j["tip"].is_array());
}

#[test]
fn digitize_reads_every_file_calibrate_writes_and_refuses_others() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(dir.path(), "rec", &["--poses", "200", "--seed", "3"]);
    let tips = |cal: &Path| -> Vec<f64> {
        numbers(&ok(&run(&["digitize", "--calibration", s(cal), s(&csv)])).replace(',', " "))
    };
    for axes in ["identity", "shaft"] {
        let json_cal = dir.path().join(format!("{axes}.json"));
        ok(&run(&[
            "calibrate",
            s(&csv),
            "--tip-axes",
            axes,
            "--out",
            s(&json_cal),
        ]));
        let want = tips(&json_cal);
        assert_eq!(want.len(), 200 * 4, "time,x,y,z per pose");
        for ext in ["xml", "txt", "tfm"] {
            let cal = dir.path().join(format!("{axes}.{ext}"));
            ok(&run(&[
                "calibrate",
                s(&csv),
                "--tip-axes",
                axes,
                "--out",
                s(&cal),
            ]));
            let got = tips(&cal);
            assert_eq!(got.len(), want.len(), "{ext}");
            let worst = got
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-9,
                "{axes}.{ext}: tip positions differ by {worst}"
            );
        }
        // And they are the divot, within the noise.
        let mean = ok(&run(&[
            "digitize",
            "--calibration",
            s(&dir.path().join(format!("{axes}.tfm"))),
            "--mean",
            s(&csv),
        ]));
        let p = numbers(mean.lines().next().unwrap());
        let tp = vec3(&truth["pivot"]);
        let d = (0..3).map(|k| (p[k] - tp[k]).powi(2)).sum::<f64>().sqrt();
        assert!(d < 0.2, "{axes}: mean point {p:?} vs divot {tp:?}");
    }
    // Anything else is refused, saying what is read; a .txt that is not a matrix names
    // its problem instead of a parser's.
    for (name, text) in [("cal.yaml", "tip: [1, 2, 3]\n"), ("rec.csv.bak", "1 2 3\n")] {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let o = run(&["digitize", "--calibration", s(&path), s(&csv)]);
        assert_eq!(o.status.code(), Some(2), "{name}");
        let e = stderr(&o);
        for word in [name, ".json", ".xml", ".txt", ".tfm"] {
            assert!(e.contains(word), "{name}: {e}");
        }
    }
    let path = dir.path().join("short.txt");
    std::fs::write(&path, "1 0 0 0\n0 1 0 0\n").unwrap();
    let o = run(&["digitize", "--calibration", s(&path), s(&csv)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("8 number(s), not the 16"),
        "{}",
        stderr(&o)
    );
    let path = dir.path().join("matrix.json");
    std::fs::write(&path, "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n").unwrap();
    let o = run(&["digitize", "--calibration", s(&path), s(&csv)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not JSON"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("expected struct"), "{}", stderr(&o));
}

/// `L * inverse(M) * L` with `L = diag(-1, -1, 1)`, computed here from the definition.
fn itk_from_parent(m: &[[f64; 4]; 4]) -> [f64; 12] {
    let l = [-1.0, -1.0, 1.0];
    let mut a = [0.0; 12];
    for r in 0..3 {
        for c in 0..3 {
            // inverse rotation is the transpose.
            a[3 * r + c] = l[r] * m[c][r] * l[c];
        }
        let back: f64 = (0..3).map(|k| m[k][r] * m[k][3]).sum();
        a[9 + r] = -l[r] * back;
    }
    a
}

#[test]
fn every_output_holds_one_tip_to_tool_transform() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "150", "--seed", "9"]);
    for axes in [None, Some("identity"), Some("shaft")] {
        let tag = axes.unwrap_or("default");
        let out = |ext: &str| dir.path().join(format!("{tag}.{ext}"));
        let mut args = vec!["calibrate", s(&csv), "--json"];
        if let Some(a) = axes {
            args.extend(["--tip-axes", a]);
        }
        let j = json(&run(&args));
        assert_eq!(j["tip_axes"], axes.unwrap_or("identity"));
        let m = matrix4(&j["tip_transform"]);
        let tip = vec3(&j["tip"]);
        for k in 0..3 {
            assert_eq!(m[k][3], tip[k], "{tag}: translation is the tip");
        }
        assert_eq!(m[3], [0.0, 0.0, 0.0, 1.0]);
        let len = tip.iter().map(|v| v * v).sum::<f64>().sqrt();
        for k in 0..3 {
            let want = if axes == Some("shaft") {
                tip[k] / len
            } else {
                f64::from(k == 2)
            };
            assert!((m[k][2] - want).abs() < 1e-12, "{tag}: Z column {m:?}");
        }
        for ext in ["txt", "xml", "tfm"] {
            let mut a = args.clone();
            let path = out(ext);
            a.extend(["--out", s(&path)]);
            ok(&run(&a));
        }
        let txt = numbers(&std::fs::read_to_string(out("txt")).unwrap());
        assert_eq!(
            txt,
            m.iter().flatten().copied().collect::<Vec<_>>(),
            "{tag}.txt"
        );
        let xml = std::fs::read_to_string(out("xml")).unwrap();
        assert!(xml.contains("TipToTool"), "{xml}");
        let start = xml.find("Matrix=\"").unwrap() + 8;
        let end = start + xml[start..].find('"').unwrap();
        assert_eq!(
            numbers(&xml[start..end]),
            m.iter().flatten().copied().collect::<Vec<_>>(),
            "{tag}.xml"
        );
        let tfm = std::fs::read_to_string(out("tfm")).unwrap();
        let params = numbers(
            tfm.lines()
                .find_map(|l| l.strip_prefix("Parameters:"))
                .unwrap(),
        );
        let want = itk_from_parent(&m);
        for k in 0..12 {
            assert!(
                (params[k] - want[k]).abs() < 1e-9,
                "{tag}.tfm: {params:?} vs {want:?}"
            );
        }
    }
    // The guide to the outputs names the transform as the files hold it.
    let guide = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/formats.md"
    ))
    .unwrap();
    assert!(
        !guide.contains("tool-to-tip"),
        "docs/formats.md says tool-to-tip"
    );
    assert!(guide.contains("TipToTool"));
}

// ------------------------------------------------------------------------- units

#[test]
fn metre_scale_output_keeps_its_digits_and_states_its_units() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "300", "--seed", "2"]);
    let ros = dir.path().join("rec_ros.csv");
    write_ros_metres(&csv, &ros);
    let j = json(&run(&["calibrate", s(&ros), "--json"]));
    assert_eq!(j["units"], "m");
    let text = ok(&run(&["calibrate", s(&ros)]));
    let line = |start: &str| {
        text.lines()
            .find(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("no {start:?} in\n{text}"))
            .to_string()
    };
    let tip_line = line("tip (Tool)");
    assert!(tip_line.trim_end().ends_with(" m"), "{tip_line}");
    let printed = numbers(&tip_line);
    let tip = vec3(&j["tip"]);
    for k in 0..3 {
        // At least 4 significant digits of every coordinate (the tip's smallest is
        // a few mm, 0.00x m).
        let rel = (printed[k] - tip[k]).abs() / tip[k].abs();
        assert!(rel < 5e-4, "{tip_line}: {} vs {}", printed[k], tip[k]);
    }
    let semi: Vec<f64> = text
        .lines()
        .filter(|l| l.contains("along ["))
        .map(|l| numbers(l)[0])
        .collect();
    let want = &j["tip_ellipsoid"]["semi_axes"];
    assert_eq!(semi.len(), 3, "{text}");
    for k in 0..3 {
        let w = want[k].as_f64().unwrap();
        assert!(w > 0.0 && w < 1e-3, "a metre-scale ellipsoid {w}");
        assert!(
            (semi[k] - w).abs() / w < 1e-3,
            "semi-axis {} vs {w}",
            semi[k]
        );
    }
    for name in [
        "rms_component",
        "rms_distance",
        "mean_distance",
        "max_distance",
    ] {
        let l = line(name);
        let v = numbers(&l)[0];
        let w = j[name].as_f64().unwrap();
        assert!((v - w).abs() / w < 1e-3, "{l} vs {w}");
        assert!(l.trim_end().ends_with(" m"), "{l}");
    }
    // digitize states them too, and keeps the digits of a metre-scale point.
    let cal = dir.path().join("cal.json");
    ok(&run(&["calibrate", s(&ros), "--out", s(&cal)]));
    let o = run(&["digitize", "--calibration", s(&cal), "--mean", s(&ros)]);
    let text = ok(&o);
    assert!(stderr(&o).contains("Tracker frame, m"), "{}", stderr(&o));
    let first = text.lines().next().unwrap();
    assert!(first.ends_with(" m"), "{first}");
    let p = numbers(first);
    let pivot = vec3(&j["pivot"]);
    for k in 0..3 {
        assert!((p[k] - pivot[k]).abs() < 2e-5, "{first} vs {pivot:?}");
    }
    assert!(!text.contains(" 0.0000 "), "{text}");
}

#[test]
fn digitize_warns_of_mixed_units_and_of_a_hold_that_is_not_this_tools() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "300", "--seed", "4"]);
    let cal = dir.path().join("cal.json");
    ok(&run(&["calibrate", s(&csv), "--out", s(&cal)]));
    // The calibration said mm, the poses say m.
    let mut j: Value = serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    j["units"] = "mm".into();
    let mm = dir.path().join("cal_mm.json");
    std::fs::write(&mm, j.to_string()).unwrap();
    let ros = dir.path().join("rec_ros.csv");
    write_ros_metres(&csv, &ros);
    let o = run(&["digitize", "--calibration", s(&mm), "--mean", s(&ros)]);
    ok(&o);
    let e = stderr(&o);
    assert!(
        e.contains("the calibration is in mm but the poses are in m"),
        "{e}"
    );
    // Units that agree, or that one side does not state, say nothing.
    let o = run(&["digitize", "--calibration", s(&mm), "--mean", s(&csv)]);
    assert!(!stderr(&o).contains("units"), "{}", stderr(&o));

    // A hold (tip in one divot, the hand wobbling 5 degrees) of a tool whose tip is
    // 25 mm away from the calibrated one: the positions spread many times the
    // calibration's residual.
    let (other, _) = simulate(
        dir.path(),
        "other",
        &[
            "--poses",
            "200",
            "--cone",
            "5",
            "--tip",
            "12.5,-7.25,173",
            "--seed",
            "5",
        ],
    );
    let o = run(&["digitize", "--calibration", s(&cal), "--mean", s(&other)]);
    ok(&o);
    let e = stderr(&o);
    assert!(
        e.contains("times the calibration's rms_distance")
            && e.contains("this calibration is not this tool's"),
        "{e}"
    );
    // The right tool's hold says nothing.
    let (same, _) = simulate(
        dir.path(),
        "same",
        &["--poses", "200", "--cone", "5", "--seed", "6"],
    );
    let o = run(&["digitize", "--calibration", s(&cal), "--mean", s(&same)]);
    ok(&o);
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    // A PLUS .xml holds mean_distance (Error): the same check.
    let xml = dir.path().join("cal.xml");
    ok(&run(&["calibrate", s(&csv), "--out", s(&xml)]));
    let o = run(&["digitize", "--calibration", s(&xml), "--mean", s(&other)]);
    assert!(
        stderr(&o).contains("times the calibration's mean_distance"),
        "{}",
        stderr(&o)
    );
}

// --------------------------------------------------------------------- tilt, spin

/// `acos(mean cos)` of a tilt uniform over the solid angle of a cone of half-angle
/// `cone`: the mean cosine is `(1 + cos cone) / 2`.
fn tilt_of_filled_cone(cone_deg: f64) -> f64 {
    ((1.0 + cone_deg.to_radians().cos()) / 2.0)
        .acos()
        .to_degrees()
}

/// `acos(sin s / s)` for a spin uniform within `+-s` (90 for a spin all the way round).
fn spin_of_uniform(s_deg: f64) -> f64 {
    if s_deg >= 180.0 {
        return 90.0;
    }
    let s = s_deg.to_radians();
    (s.sin() / s).acos().to_degrees()
}

#[test]
fn tilt_and_spin_are_reported_apart() {
    let dir = tempfile::tempdir().unwrap();
    for (cone, spin, tol_spin) in [(30.0, 20.0, 1.0), (2.0, 180.0, 6.0), (30.0, 180.0, 6.0)] {
        let (csv, _) = simulate(
            dir.path(),
            "rec",
            &[
                "--poses",
                "600",
                "--cone",
                &cone.to_string(),
                "--spin",
                &spin.to_string(),
                "--seed",
                "7",
            ],
        );
        let j = json(&run(&["calibrate", s(&csv), "--json"]));
        let tilt = j["tilt_deg"].as_f64().unwrap();
        let widest = j["tilt_max_deg"].as_f64().unwrap();
        let sp = j["spin_deg"].as_f64().unwrap();
        let want = tilt_of_filled_cone(cone);
        assert!(
            (tilt - want).abs() < 0.05 * cone + 0.1,
            "cone {cone}: tilt {tilt} vs {want}"
        );
        assert!(
            widest > 0.9 * cone && widest < 1.1 * cone + 0.2,
            "cone {cone}: widest {widest}"
        );
        assert!(
            (sp - spin_of_uniform(spin)).abs() < tol_spin,
            "spin {spin}: {sp} vs {}",
            spin_of_uniform(spin)
        );
        // The old figure is there and mixes both.
        assert!(j["orientation_spread_deg"].as_f64().unwrap() > tilt);
        let warned = j["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().starts_with("little tilt"));
        assert_eq!(warned, cone < 10.0, "cone {cone}: {:?}", j["warnings"]);
        let text = ok(&run(&["calibrate", s(&csv)]));
        let line = text.lines().find(|l| l.starts_with("tilt ")).unwrap();
        assert!(
            line.contains(&format!("{tilt:.1} deg"))
                && line.contains(&format!("widest {widest:.1} deg")),
            "{line}"
        );
        let line = text.lines().find(|l| l.starts_with("spin ")).unwrap();
        assert!(line.contains(&format!("{sp:.1} deg")), "{line}");
        assert!(!text.contains("orientation spread"), "{text}");
    }
    // What the guide to the uncertainty asks for is what a 20-40 degree cone prints.
    let guide = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/methods.md"
    ))
    .unwrap();
    assert!(
        guide.contains("widest tilt of 20–40"),
        "docs/methods.md guidance"
    );
    assert!(
        guide.contains(&format!("evenly reads {:.0}", tilt_of_filled_cone(30.0))),
        "docs/methods.md gives the tilt of a filled 30 degree cone"
    );
}

// ------------------------------------------------------- inverted poses, quaternions

/// Rotation matrix of a unit quaternion `[w, x, y, z]` (the textbook formula).
fn rot(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [w, x, y, z] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// The recording with every pose inverted (`TrackerToTool`), as 3x4 matrix columns.
fn write_inverted(from: &Path, to: &Path) {
    let mut text = String::from("time,m00,m01,m02,m03,m10,m11,m12,m13,m20,m21,m22,m23\n");
    for r in rows(from) {
        let m = rot([r[4], r[5], r[6], r[7]]);
        let t = [r[1], r[2], r[3]];
        let mut row = vec![r[0]];
        // Inverse: R^T, -R^T t; row i of R^T is column i of R.
        for (i, _) in t.iter().enumerate() {
            let col = [m[0][i], m[1][i], m[2][i]];
            let back: f64 = col.iter().zip(&t).map(|(a, b)| a * b).sum();
            row.extend([col[0], col[1], col[2], -back]);
        }
        let cells: Vec<String> = row.iter().map(|v| v.to_string()).collect();
        text += &(cells.join(",") + "\n");
    }
    std::fs::write(to, text).unwrap();
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

fn warnings(j: &Value) -> Vec<String> {
    j["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn inverted_poses_are_named_and_read_with_invert() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(dir.path(), "rec", &["--poses", "300", "--seed", "11"]);
    let inv = dir.path().join("inverted.csv");
    write_inverted(&csv, &inv);
    // As read: it fits, with tip and pivot swapped, and says so.
    let j = json(&run(&["calibrate", s(&inv), "--json"]));
    assert!(
        dist(vec3(&j["tip"]), vec3(&truth["pivot"])) < 1.0,
        "{}",
        j["tip"]
    );
    let w = warnings(&j);
    assert!(
        w.iter()
            .any(|w| w.starts_with("the poses look inverted (TrackerToTool)")),
        "{w:?}"
    );
    let text = stderr(&run(&["calibrate", s(&inv)])) + &ok(&run(&["calibrate", s(&inv)]));
    assert!(
        text.contains("(read them inverted with --invert)"),
        "{text}"
    );
    // With --invert: the truth, and no such warning.
    let j = json(&run(&["calibrate", s(&inv), "--invert", "--json"]));
    assert!(
        dist(vec3(&j["tip"]), vec3(&truth["tip"])) < 0.15,
        "{}",
        j["tip"]
    );
    assert!(dist(vec3(&j["pivot"]), vec3(&truth["pivot"])) < 0.15);
    assert!(
        !warnings(&j).iter().any(|w| w.contains("inverted")),
        "{:?}",
        warnings(&j)
    );
    // A recording the right way round is not accused; --invert on it is undone.
    let j = json(&run(&["calibrate", s(&csv), "--json"]));
    assert!(!warnings(&j).iter().any(|w| w.contains("inverted")));
    let o = run(&["calibrate", s(&csv), "--invert"]);
    assert!(
        ok(&o).contains("(they were read with --invert: leave it out)"),
        "{}",
        stdout(&o)
    );
    // digitize reads with --invert too: the tip positions are the divot.
    let cal = dir.path().join("cal.json");
    ok(&run(&["calibrate", s(&inv), "--invert", "--out", s(&cal)]));
    let mean = ok(&run(&[
        "digitize",
        "--calibration",
        s(&cal),
        "--invert",
        "--mean",
        s(&inv),
    ]));
    let p = numbers(mean.lines().next().unwrap());
    assert!(
        dist([p[0], p[1], p[2]], vec3(&truth["pivot"])) < 0.1,
        "{mean}"
    );
}

#[test]
fn live_poses_are_inverted_with_invert() {
    use pivotcal_live::testing::{pivoting_poses, serve_vrpn, VrpnScript};
    use pivotcal_live::vrpn::wire::PosQuat;
    use pivotcal_live::vrpn::Mode;
    let (tip, pivot) = ([0.0, 0.0, 0.18], [1.2, -0.4, 2.1]);
    let reports: Vec<(f64, PosQuat)> = pivoting_poses(300, tip, pivot)
        .iter()
        .enumerate()
        .map(|(i, p)| (i as f64 * 0.01, PosQuat::from_pose(0, &p.inverted())))
        .collect();
    for invert in [false, true] {
        let script = VrpnScript {
            tracker: "Tracker0".into(),
            reports: reports.clone(),
            per_datagram: 4,
            decoys: false,
            cut_after: None,
        };
        let (port, server) = serve_vrpn(Mode::TcpOnly, script);
        let mut cmd = pivotcal();
        cmd.args([
            "calibrate",
            "--live",
            &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
            "--poses",
            "300",
            "--json",
            "--max-reconnects",
            "0",
        ]);
        if invert {
            cmd.arg("--invert");
        }
        let o = run_bounded(cmd, Duration::from_secs(30));
        let _ = server.join();
        let j = json(&o);
        if invert {
            assert!(dist(vec3(&j["tip"]), tip) < 1e-6, "{}", j["tip"]);
            assert!(dist(vec3(&j["pivot"]), pivot) < 1e-6, "{}", j["pivot"]);
        } else {
            assert!(dist(vec3(&j["tip"]), pivot) < 1e-6, "{}", j["tip"]);
            assert!(
                warnings(&j).iter().any(|w| w.contains("look inverted")),
                "{:?}",
                warnings(&j)
            );
        }
    }
}

/// The rows with quaternion components written in another order, headerless.
fn write_reordered(from: &Path, to: &Path, order: [usize; 4]) {
    let mut text = String::new();
    for r in rows(from) {
        let q = [r[4], r[5], r[6], r[7]];
        text += &format!(
            "{},{},{},{},{},{},{},{}\n",
            r[0], r[1], r[2], r[3], q[order[0]], q[order[1]], q[order[2]], q[order[3]]
        );
    }
    std::fs::write(to, text).unwrap();
}

#[test]
fn a_wrong_quaternion_order_is_named_with_the_columns_that_fix_it() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(dir.path(), "rec", &["--poses", "300", "--seed", "12"]);
    // Scalar-first data (as the simulation writes it) read as scalar-last, and the
    // other way round.
    let first = dir.path().join("wxyz.csv");
    write_reordered(&csv, &first, [0, 1, 2, 3]);
    let last = dir.path().join("xyzw.csv");
    write_reordered(&csv, &last, [1, 2, 3, 0]);
    for (file, wrong, right, order) in [
        (
            &first,
            "time,x,y,z,qx,qy,qz,qw",
            "time,x,y,z,qw,qx,qy,qz",
            "w, x, y, z (scalar first)",
        ),
        (
            &last,
            "time,x,y,z,qw,qx,qy,qz",
            "time,x,y,z,qx,qy,qz,qw",
            "x, y, z, w (scalar last)",
        ),
    ] {
        let o = run(&["calibrate", s(file), "--columns", wrong]);
        let text = ok(&o);
        assert!(
            text.contains(&format!("the quaternions hold {order}")),
            "{text}"
        );
        assert!(text.contains(&format!("(--columns {right})")), "{text}");
        assert!(!text.contains("--invert"), "{text}");
        // The advice works.
        let j = json(&run(&["calibrate", s(file), "--columns", right, "--json"]));
        assert!(dist(vec3(&j["tip"]), vec3(&truth["tip"])) < 0.15);
        assert!(warnings(&j).is_empty(), "{:?}", warnings(&j));
    }
    // Named by a header, the advice says where to rename them.
    let header = dir.path().join("header.csv");
    let body = std::fs::read_to_string(&first).unwrap();
    std::fs::write(&header, format!("time,x,y,z,qx,qy,qz,qw\n{body}")).unwrap();
    let text = ok(&run(&["calibrate", s(&header)]));
    assert!(
        text.contains("name the quaternion columns in the order the file holds them, w, x, y, z (scalar first) (in its header, or with --columns)"),
        "{text}"
    );
}

#[test]
fn inverted_poses_with_a_moving_reference_are_found_by_their_residuals() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("ref.csv");
    let truth = dir.path().join("ref.truth.json");
    ok(&run(&[
        "simulate",
        "--poses",
        "300",
        "--reference-motion",
        "100,20",
        "--seed",
        "13",
        "--out",
        s(&csv),
        "--truth",
        s(&truth),
    ]));
    let truth: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    // Invert both tools' poses: conjugate quaternion, translation -R^T t.
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let mut out = lines.next().unwrap().to_string() + "\n";
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        let mut row = vec![v[0]];
        for g in [1, 8] {
            let (t, q) = (
                [v[g], v[g + 1], v[g + 2]],
                [v[g + 3], v[g + 4], v[g + 5], v[g + 6]],
            );
            let m = rot(q);
            let back: Vec<f64> = (0..3)
                .map(|i| -(0..3).map(|k| m[k][i] * t[k]).sum::<f64>())
                .collect();
            row.extend(back);
            row.extend([q[0], -q[1], -q[2], -q[3]]);
        }
        let cells: Vec<String> = row.iter().map(|x| x.to_string()).collect();
        out += &(cells.join(",") + "\n");
    }
    let inv = dir.path().join("ref_inverted.csv");
    std::fs::write(&inv, out).unwrap();
    let text = ok(&run(&["calibrate", s(&inv), "--reference", "reference"]));
    assert!(
        text.contains("the poses are inverted (TrackerToTool)") && text.contains("(--invert)"),
        "{text}"
    );
    let j = json(&run(&[
        "calibrate",
        s(&inv),
        "--reference",
        "reference",
        "--invert",
        "--json",
    ]));
    assert!(
        dist(vec3(&j["tip"]), vec3(&truth["tip"])) < 0.2,
        "{}",
        j["tip"]
    );
}

// ---------------------------------------------------------------- a cut last line

/// A recording in each text format, from the same simulated poses: the file's text for
/// `rows` (the first `keep` of them), and where the last record starts.
fn in_format(format: &str, rows: &[[f64; 8]]) -> String {
    let m16 = |r: &[f64; 8]| {
        let m = rot([r[4], r[5], r[6], r[7]]);
        format!(
            "{} {} {} {} {} {} {} {} {} {} {} {} 0 0 0 1",
            m[0][0],
            m[0][1],
            m[0][2],
            r[1],
            m[1][0],
            m[1][1],
            m[1][2],
            r[2],
            m[2][0],
            m[2][1],
            m[2][2],
            r[3]
        )
    };
    let mut s = String::new();
    match format {
        "table" => {
            s += "time,x,y,z,qw,qx,qy,qz\n";
            for r in rows {
                s += &format!(
                    "{},{},{},{},{},{},{},{}\n",
                    r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7]
                );
            }
        }
        "jsonl" => {
            for r in rows {
                s += &format!(
                    "{{\"time\": {}, \"t\": [{}, {}, {}], \"q\": [{}, {}, {}, {}]}}\n",
                    r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7]
                );
            }
        }
        "ndi" => {
            s += "#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers\n";
            for (i, r) in rows.iter().enumerate() {
                s += &format!(
                    "1,8700340 s/n:3A0C1C00,{},Port:1,0,OK,{},{},{},{},{},{},{},0.1134,3\n",
                    1000 + i,
                    r[4],
                    r[5],
                    r[6],
                    r[7],
                    r[1],
                    r[2],
                    r[3]
                );
            }
        }
        "motive" => {
            s += "Format Version,1.23,Take Name,Take,Rotation Type,Quaternion,Length Units,Millimeters,Coordinate Space,Global\n\n";
            s += &format!(",Type,{}\n", ["Rigid Body"; 8].join(","));
            s += &format!(",Name,{}\n", ["Stylus"; 8].join(","));
            s += &format!(",ID,{}\n", ["1"; 8].join(","));
            s += ",,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Mean Marker Error\n";
            s += "Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,\n";
            for (i, r) in rows.iter().enumerate() {
                s += &format!(
                    "{i},{},{},{},{},{},{},{},{},0.0002\n",
                    r[0], r[5], r[6], r[7], r[4], r[1], r[2], r[3]
                );
            }
        }
        "plus" => {
            s += "ObjectType = Image\nNDims = 3\nAnatomicalOrientation = RAI\nBinaryData = True\n";
            s += &format!("DimSize = 0 0 {}\nElementType = MET_UCHAR\n", rows.len());
            for (i, r) in rows.iter().enumerate() {
                s += &format!("Seq_Frame{i:04}_StylusToTrackerTransform = {}\n", m16(r));
                s += &format!("Seq_Frame{i:04}_StylusToTrackerTransformStatus = OK\n");
                s += &format!("Seq_Frame{i:04}_Timestamp = {}\n", r[0]);
            }
            s += PLUS_END;
        }
        "ros" => {
            s += "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x,field.pose.position.y,field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n";
            for (i, r) in rows.iter().enumerate() {
                let ns = (r[0] * 1e9) as u64 + 1_000_000_000;
                s += &format!(
                    "{ns},{i},{ns},world,{},{},{},{},{},{},{}\n",
                    r[1] / 1000.0,
                    r[2] / 1000.0,
                    r[3] / 1000.0,
                    r[5],
                    r[6],
                    r[7],
                    r[4]
                );
            }
        }
        other => panic!("{other}"),
    }
    s
}

/// The line that ends a PLUS sequence file's header (the image data follows).
const PLUS_END: &str = "ElementDataFile = LOCAL\n";

/// `text` with its last line cut to `fraction` of its length, without an end of line.
fn cut(text: &str, fraction: f64) -> String {
    let last = text[..text.len() - 1].rfind('\n').unwrap() + 1;
    let len = text.len() - 1 - last;
    text[..last + (len as f64 * fraction) as usize].to_string()
}

#[test]
fn a_recording_whose_last_line_was_cut_is_read_without_it_in_every_text_format() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "150", "--seed", "21"]);
    let all = rows(&csv);
    for (format, ext) in [
        ("table", "csv"),
        ("jsonl", "jsonl"),
        ("ndi", "csv"),
        ("motive", "csv"),
        ("plus", "mha"),
        ("ros", "csv"),
    ] {
        let whole = in_format(format, &all);
        let shorter = in_format(format, &all[..all.len() - 1]);
        let p_short = dir.path().join(format!("{format}_short.{ext}"));
        std::fs::write(&p_short, &shorter).unwrap();
        let want = json(&run(&["calibrate", s(&p_short), "--json"]));
        // A PLUS file cut while written has not reached the line that ends its header.
        let unfinished = whole.trim_end_matches(PLUS_END).to_string();
        for (k, fraction) in [0.3, 0.5, 0.75].into_iter().enumerate() {
            let bytes = k;
            let p_cut = dir.path().join(format!("{format}_cut{bytes}.{ext}"));
            std::fs::write(&p_cut, cut(&unfinished, fraction)).unwrap();
            let o = run(&["calibrate", s(&p_cut), "--json"]);
            let j = json(&o);
            assert_eq!(j["poses_used"], all.len() - 1, "{format} cut {bytes}");
            assert_eq!(
                j["poses_total"],
                all.len(),
                "{format}: the cut line is a record read"
            );
            assert_eq!(
                j["tip"], want["tip"],
                "{format} cut {bytes}: the rest is read as is"
            );
            let w = warnings(&j);
            assert!(
                w.iter()
                    .any(|w| w.starts_with("the last line (") && w.contains("was cut short")),
                "{format} cut {bytes}: {w:?}"
            );
            // The table says it too, and digitize and verify.
            let text = ok(&run(&["calibrate", s(&p_cut)]));
            assert!(text.contains("was cut short"), "{format}: {text}");
        }
        // A cut anywhere else is still an error naming the line (a pose's line: PLUS
        // skips header lines it does not know).
        let lines: Vec<&str> = whole.lines().collect();
        let k = if format == "plus" {
            lines
                .iter()
                .rposition(|l| l.contains("_StylusToTrackerTransform ="))
                .unwrap()
                - 3
        } else {
            lines.len() - 5
        };
        let mut broken: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        broken[k] = broken[k][..broken[k].len() / 2].to_string();
        let p_mid = dir.path().join(format!("{format}_mid.{ext}"));
        std::fs::write(&p_mid, broken.join("\n") + "\n").unwrap();
        let o = run(&["calibrate", s(&p_mid)]);
        assert_eq!(o.status.code(), Some(2), "{format}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(&format!("{format}_mid.{ext}:{}", k + 1)),
            "{format}: {}",
            stderr(&o)
        );
        // And a bad last line that was written whole (it ends its line) is an error.
        let last_pose = lines
            .iter()
            .rposition(|l| format != "plus" || l.contains("_StylusToTrackerTransform ="))
            .unwrap();
        let mut whole_bad = shorter.trim_end_matches(PLUS_END).to_string();
        whole_bad += &lines[last_pose][..lines[last_pose].len() / 2];
        whole_bad += "\n";
        if format == "plus" {
            whole_bad += PLUS_END;
        }
        let p_bad = dir.path().join(format!("{format}_bad.{ext}"));
        std::fs::write(&p_bad, whole_bad).unwrap();
        let o = run(&["calibrate", s(&p_bad)]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{format}: a whole bad last line: {}",
            stderr(&o)
        );
    }
    // digitize and verify say so as well.
    let p_cut = dir.path().join("table_cut1.csv");
    let cal = dir.path().join("cal.json");
    ok(&run(&["calibrate", s(&csv), "--out", s(&cal)]));
    let o = run(&["digitize", "--calibration", s(&cal), "--mean", s(&p_cut)]);
    ok(&o);
    assert!(stderr(&o).contains("was cut short"), "{}", stderr(&o));
    let o = run(&["verify", "--calibration", s(&cal), s(&p_cut)]);
    assert!(ok(&o).contains("was cut short"), "{}", stdout(&o));
    // A directory of matrix files whose last file was cut while written.
    let mdir = dir.path().join("matrices");
    std::fs::create_dir(&mdir).unwrap();
    for (i, r) in all.iter().enumerate() {
        let m = rot([r[4], r[5], r[6], r[7]]);
        let mut t = format!(
            "{} {} {} {}\n{} {} {} {}\n{} {} {} {}\n0 0 0 1\n",
            m[0][0],
            m[0][1],
            m[0][2],
            r[1],
            m[1][0],
            m[1][1],
            m[1][2],
            r[2],
            m[2][0],
            m[2][1],
            m[2][2],
            r[3]
        );
        if i + 1 == all.len() {
            t.truncate(t.len() / 2);
        }
        std::fs::write(mdir.join(format!("{i:04}.txt")), t).unwrap();
    }
    let j = json(&run(&["calibrate", s(&mdir), "--json"]));
    assert_eq!(j["poses_used"], all.len() - 1);
    assert!(
        warnings(&j).iter().any(|w| w.contains("was cut short")),
        "{:?}",
        warnings(&j)
    );
}

// ------------------------------------------------------- a tracker that never answered

#[test]
fn a_tracker_that_never_answered_ends_at_once_and_says_where_to_look() {
    // Bound but not listening: refused, and no other test can take the port.
    let reserved = live_common::ReservedPort::new();
    let port = reserved.port();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec.csv");
    let igtl = format!("igtl://127.0.0.1:{port}/StylusToTracker");
    let vrpn = format!("vrpn+tcp://Tracker0@127.0.0.1:{port}");
    let cal = dir.path().join("cal.json");
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "50"]);
    ok(&run(&["calibrate", s(&csv), "--out", s(&cal)]));
    for (args, hint) in [
        (
            vec!["record", igtl.as_str(), "--out", s(&out)],
            "is PLUS Server / Slicer's OpenIGTLink connector running, on that port?",
        ),
        (
            vec!["calibrate", "--live", igtl.as_str()],
            "OpenIGTLink connector",
        ),
        (
            vec![
                "digitize",
                "--live",
                igtl.as_str(),
                "--calibration",
                s(&cal),
            ],
            "OpenIGTLink connector",
        ),
        (
            vec!["record", vrpn.as_str(), "--out", s(&out)],
            "is the VRPN server (vrpn_server",
        ),
    ] {
        let start = std::time::Instant::now();
        let o = run(&args);
        let took = start.elapsed();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(took < Duration::from_secs(5), "{args:?} took {took:?}");
        let e = stderr(&o);
        assert!(
            e.contains(&format!("could not connect to 127.0.0.1:{port} — ")) && e.contains(hint),
            "{args:?}: {e}"
        );
        assert!(!e.contains("reconnecting"), "{args:?}: {e}");
    }
}

#[test]
fn wait_waits_for_a_server_that_is_not_up_yet() {
    use pivotcal_live::igtl::IgtlClient;
    use pivotcal_live::testing::{pivoting_poses, serve_tcp_scripts_later, FakeServer};
    // Refused until the server listens on the very socket held since the start.
    let reserved = live_common::ReservedPort::new();
    let port = reserved.port();
    let poses: Vec<_> = pivoting_poses(80, [0.0, 0.0, 150.0], [10.0, 20.0, -900.0])
        .into_iter()
        .enumerate()
        .map(|(i, p)| (i as f64 * 0.01, p))
        .collect();
    let server = serve_tcp_scripts_later(
        move || reserved.listen(),
        Duration::from_millis(1500),
        IgtlClient::poses_script(&poses),
    );
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let o = run(&[
        "record",
        &format!("igtl://127.0.0.1:{port}/Stylus"),
        "--wait=20",
        "--poses",
        "80",
        "--out",
        s(&rec),
    ]);
    server.join().unwrap().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("waiting for 127.0.0.1:{port} to answer")),
        "{}",
        stderr(&o)
    );
    assert_eq!(live_common::read_rows(&rec).len(), 80);
    // A bad --wait is refused.
    let o = run(&[
        "record",
        "igtl://127.0.0.1:1/X",
        "--wait=-3",
        "--out",
        s(&rec),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--wait=-3"), "{}", stderr(&o));
}

#[test]
fn a_live_run_that_gives_up_before_its_target_fails_and_says_so() {
    use pivotcal_live::igtl::IgtlClient;
    use pivotcal_live::testing::{pivoting_poses, FakeServer};
    // Tracker-like noise on the translation (0.1 mm, a fixed sequence).
    let noise = |i: usize, k: usize| ((i * 7919 + k * 104729) % 2001) as f64 / 10000.0 - 0.1;
    let poses: Vec<_> = pivoting_poses(120, [0.0, 0.0, 150.0], [10.0, 20.0, -900.0])
        .into_iter()
        .enumerate()
        .map(|(i, p)| {
            let t = p.translation() + nalgebra::Vector3::new(noise(i, 0), noise(i, 1), noise(i, 2));
            let p = pivotcal_core::Pose::new(*p.rotation(), t).unwrap();
            (i as f64 * 0.01, p)
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    // The server sends 120 poses and closes; nothing comes back.
    let (source, server) = IgtlClient::serve(IgtlClient::poses_script(&poses));
    let o = run(&[
        "record",
        &source,
        "--poses",
        "1000",
        "--max-reconnects",
        "0",
        "--out",
        s(&rec),
    ]);
    let _ = server.join();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("the source gave up after 120 pose(s) of the 1000 asked for (--poses)"),
        "{e}"
    );
    assert!(
        e.contains(&format!("the 120 received are in {}", s(&rec))),
        "{e}"
    );
    assert_eq!(live_common::read_rows(&rec).len(), 120);
    // calibrate --live: the result of what arrived is shown, not saved, exit 2.
    let (source, server) = IgtlClient::serve(IgtlClient::poses_script(&poses));
    let cal = dir.path().join("cal.json");
    let o = run(&[
        "calibrate",
        "--live",
        &source,
        "--poses",
        "1000",
        "--max-reconnects",
        "0",
        "--out",
        s(&cal),
        "--record",
        s(&rec),
    ]);
    let _ = server.join();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("tip (Tool)"),
        "{}\n{}",
        stdout(&o),
        stderr(&o)
    );
    let e = stderr(&o);
    assert!(
        e.contains("gave up after 120 pose(s)") && e.contains("was not saved"),
        "{e}"
    );
    assert!(!cal.exists(), "an incomplete calibration was saved");
    // Reaching the target is success, as before.
    let (source, server) = IgtlClient::serve(IgtlClient::poses_script(&poses));
    let o = run(&["record", &source, "--poses", "100", "--out", s(&rec)]);
    let _ = server.join();
    assert!(o.status.success(), "{}", stderr(&o));
}
