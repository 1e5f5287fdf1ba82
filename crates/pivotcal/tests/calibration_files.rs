//! The calibration files `calibrate --out` writes, through the binary: an extension it
//! does not know is refused before anything is written, every format holds the one
//! tip-to-tool transform, metre-scale output keeps its digits and states its units, and
//! `digitize --calibration` reads each of them back (and refuses other files), warning
//! where the units or the hold do not fit. Ground truth comes from `pivotcal simulate`
//! (its truth file) or from the definition computed here independently.

mod common;

use common::{ok, ok_json, rows, run, run_json, s, simulate, stderr, stdout};
use serde_json::Value;
use std::path::Path;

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
        let j = ok_json(&run(&args));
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
    let j = ok_json(&run(&["calibrate", s(&ros), "--json"]));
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

/// `digitize` from stdin (`-`) with `--out`: row k is `R_k * tip + t_k` of the
/// calibration's tip, computed here; `--mean` prints the mean of those points, their
/// standard deviation per axis (n - 1), the RMS distance from the mean, and the
/// standard error of the mean (the RMS over the axes of sd / sqrt(n)).
#[test]
fn digitize_from_stdin_to_a_file_and_its_mean_and_spread() {
    use pivotcal_testkit::oracle::read_csv;
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "200", "--seed", "12"]);
    let cal = dir.path().join("cal.json");
    let j = run_json(&["calibrate", s(&csv), "--json", "--out", s(&cal)]);
    let tip = [0, 1, 2].map(|k| j["tip"][k].as_f64().unwrap());
    let poses = read_csv(&csv);
    let points: Vec<[f64; 3]> = poses.iter().map(|p| p.apply(tip)).collect();

    let out = dir.path().join("tips.csv");
    let input = std::fs::read(&csv).unwrap();
    let o = common::run_stdin(
        &["digitize", "--calibration", s(&cal), "--out", s(&out), "-"],
        &input,
    );
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.stdout.is_empty(), "--out: nothing on stdout");
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time,x,y,z"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), points.len());
    for (k, (r, p)) in rows.iter().zip(&points).enumerate() {
        for a in 0..3 {
            assert!((r[1 + a] - p[a]).abs() < 1e-9, "row {k}: {r:?} vs {p:?}");
        }
    }

    let o = common::run_stdin(
        &["digitize", "--calibration", s(&cal), "--mean", "-"],
        &input,
    );
    assert_eq!(o.status.code(), Some(0));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let nums = |prefix: &str| -> Vec<f64> {
        let line = text
            .lines()
            .find(|l| l.starts_with(prefix))
            .unwrap_or_else(|| panic!("{text}"));
        line[prefix.len()..]
            .split(|c: char| c.is_whitespace() || c == ';' || c == ',')
            .filter_map(|w| w.parse().ok())
            .collect()
    };
    let n = points.len() as f64;
    let mean = [0, 1, 2].map(|a| points.iter().map(|p| p[a]).sum::<f64>() / n);
    let sd = [0, 1, 2]
        .map(|a| (points.iter().map(|p| (p[a] - mean[a]).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    let rms = (points
        .iter()
        .map(|p| (0..3).map(|a| (p[a] - mean[a]).powi(2)).sum::<f64>())
        .sum::<f64>()
        / n)
        .sqrt();
    let sem = (sd.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
    let shown_mean = nums("mean point (Tracker)");
    let shown_sd = nums("sd per axis");
    let shown = nums("rms distance from mean");
    for a in 0..3 {
        assert!((shown_mean[a] - mean[a]).abs() <= 0.0005 + 1e-9, "{text}");
        assert!(
            (shown_sd[a] - sd[a]).abs() <= 0.00005 + 1e-9,
            "sd {a}: {text}"
        );
    }
    assert!(
        (shown[0] - rms).abs() <= 0.00005 + 1e-9,
        "rms {rms}: {text}"
    );
    assert!(
        (shown[1] - sem).abs() <= 0.000005 + 1e-9,
        "sem {sem}: {text}"
    );
    assert_eq!(shown[2], n, "{text}");
}
