//! Files holding several tools, through the binary: without `--tool` the only tool that
//! turns is calibrated and named (NDI ToolBox export of 3 tools, PLUS sequence of a
//! stylus and a reference at rest), `--tool all` gives one result per tool that turns
//! (a JSON array, a table block each, one `--out` file each), and a file where several
//! or none turn is refused with each tool and what it does. The truth is the
//! simulator's tip of each pivoting tool.

mod common;

use common::{run, run_ok, run_stdin, stderr};
use nalgebra::{Rotation3, Unit, UnitQuaternion, Vector3};
use pivotcal_core::{Pose, Simulation, Tool, Tracker};
use std::path::Path;

fn vec3(j: &serde_json::Value) -> Vector3<f64> {
    Vector3::from_fn(|k, _| j[k].as_f64().unwrap())
}

#[track_caller]
fn assert_tip(j: &serde_json::Value, truth: &Vector3<f64>) {
    let err = (vec3(&j["tip"]) - truth).norm();
    assert!(
        err < 0.5,
        "tip {} off the truth {truth:?} by {err}",
        j["tip"]
    );
}

/// A pivoting stylus of the simulator (300 poses): its poses and its true tip.
fn pivoting(seed: u64) -> (Vec<Pose<Tool, Tracker>>, Vector3<f64>) {
    let rec = Simulation {
        poses: 300,
        seed,
        tip: [10.0 + seed as f64, -5.0, 150.0 + 3.0 * seed as f64],
        ..Simulation::default()
    }
    .generate::<Tracker>();
    (rec.poses, rec.tip.coords)
}

/// A tool lying still: one pose with a tracker's noise of about 0.05 degree and 0.05 mm.
fn at_rest(n: usize, seed: f64) -> Vec<Pose<Tool, Tracker>> {
    let axis = Unit::new_normalize(Vector3::new(0.2, 0.9, -0.3 + seed));
    let base = Rotation3::from_axis_angle(&axis, 1.0 + seed);
    (0..n)
        .map(|i| {
            let a = 0.05f64.to_radians() * (i as f64 * 1.3 + seed).sin();
            let b = 0.05f64.to_radians() * (i as f64 * 0.7).cos();
            let r = base * Rotation3::from_euler_angles(a, b, -a);
            let t = Vector3::new(50.0 * seed, -120.0, -1100.0) + Vector3::repeat(a * 50.0);
            Pose::from_rotation(&r, t).unwrap()
        })
        .collect()
}

/// An NDI ToolBox CSV export of tools tracked together (ports 1, 2, 3...), 4 markers
/// each.
fn toolbox(tools: &[&[Pose<Tool, Tracker>]]) -> String {
    let port = |k: usize| format!("Port {}: NDI 870033{k}  s/n:3480140{k}", k + 1);
    let mut s = String::from("Tools");
    for k in 0..tools.len() {
        s += &format!(
            ",{},Frame,Face,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,Markers{}",
            port(k),
            ",State,Tx,Ty,Tz".repeat(4)
        );
    }
    s += "\n";
    for i in 0..tools[0].len() {
        s += &tools.len().to_string();
        for (k, poses) in tools.iter().enumerate() {
            let p = &poses[i];
            let q = UnitQuaternion::from_matrix(p.rotation());
            let t = p.translation();
            s += &format!(
                ",{},{},1,OK,{},{},{},{},{},{},{},0.11,4{}",
                port(k),
                1000 + i,
                q.w,
                q.i,
                q.j,
                q.k,
                t.x,
                t.y,
                t.z,
                ",OK,1.5,2.5,3.5".repeat(4)
            );
        }
        s += "\n";
    }
    s
}

/// A PLUS sequence metafile of a stylus and a reference, frame by frame.
fn plus(stylus: &[Pose<Tool, Tracker>], reference: &[Pose<Tool, Tracker>]) -> String {
    let m16 = |p: &Pose<Tool, Tracker>| {
        let (r, t) = (p.rotation(), p.translation());
        (0..3)
            .map(|i| format!("{} {} {} {}", r[(i, 0)], r[(i, 1)], r[(i, 2)], t[i]))
            .collect::<Vec<_>>()
            .join(" ")
            + " 0 0 0 1"
    };
    let mut s = format!(
        "ObjectType = Image\nNDims = 3\nAnatomicalOrientation = RAI\nBinaryData = True\nDimSize = 1 1 {}\nElementType = MET_UCHAR\n",
        stylus.len()
    );
    for (i, (p, r)) in stylus.iter().zip(reference).enumerate() {
        s += &format!("Seq_Frame{i:04}_StylusToTrackerTransform = {}\n", m16(p));
        s += &format!("Seq_Frame{i:04}_StylusToTrackerTransformStatus = OK\n");
        s += &format!("Seq_Frame{i:04}_ReferenceToTrackerTransform = {}\n", m16(r));
        s += &format!("Seq_Frame{i:04}_ReferenceToTrackerTransformStatus = OK\n");
        s += &format!("Seq_Frame{i:04}_Timestamp = {}\n", i as f64 * 0.02);
    }
    s + "ElementDataFile = LOCAL\n"
}

/// The object satisfies docs/calibration.schema.json (which forbids undeclared keys).
#[track_caller]
fn assert_schema(j: &serde_json::Value) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/calibration.schema.json");
    let schema: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let v = jsonschema::draft202012::new(&schema).unwrap();
    let errors: Vec<String> = v.iter_errors(j).map(|e| e.to_string()).collect();
    assert!(errors.is_empty(), "{errors:?}");
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn the_only_tool_that_turns_is_calibrated_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let (stylus, tip) = pivoting(3);
    let f = write(
        dir.path(),
        "three.csv",
        &toolbox(&[&at_rest(300, 0.1), &stylus, &at_rest(300, 0.4)]),
    );
    let o = run_ok(&["calibrate", &f, "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_tip(&j, &tip);
    assert_eq!(j["tool"], "Port 2");
    assert_schema(&j);
    let e = stderr(&o);
    assert!(
        e.contains("tool Port 2 (NDI 8700331 s/n:34801401): the only one that moves"),
        "{e}"
    );
    assert!(
        e.contains("Port 1 stands still") && e.contains("Port 3 stands still"),
        "{e}"
    );

    // PLUS: the stylus pivots, the reference lies still.
    let (stylus, tip) = pivoting(4);
    let f = write(dir.path(), "rec.mha", &plus(&stylus, &at_rest(300, 0.2)));
    let o = run_ok(&["calibrate", &f, "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_tip(&j, &tip);
    assert_eq!(j["tool"], "Stylus");
    let e = stderr(&o);
    assert!(
        e.contains("tool Stylus: the only one that moves") && e.contains("Reference stands still"),
        "{e}"
    );
    // From stdin the file cannot be read once per tool: the error says what to do.
    let text = toolbox(&[&at_rest(50, 0.1), &pivoting(3).0[..50]]);
    let o = run_stdin(&["calibrate", "-"], text.as_bytes());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("name one with --tool NAME (or give the file's path"),
        "{}",
        stderr(&o)
    );
    // Named, the reference is still the reference, and the stylus is chosen.
    let o = run_ok(&["calibrate", &f, "--json", "--reference", "Reference"]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["frame"], "Reference");
}

#[test]
fn tool_all_gives_one_result_per_tool_that_turns() {
    let dir = tempfile::tempdir().unwrap();
    let (a, tip_a) = pivoting(5);
    let (b, tip_b) = pivoting(6);
    assert!((tip_a - tip_b).norm() > 1.0, "two tools, two tips");
    let f = write(
        dir.path(),
        "two.csv",
        &toolbox(&[&a, &at_rest(300, 0.3), &b]),
    );
    // Without --tool: refused, each tool with what it does.
    let o = run(&["calibrate", &f]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    for what in [
        "several turn",
        "Port 1 (NDI 8700330 s/n:34801400): turns",
        "Port 2 (NDI 8700331 s/n:34801401): stands still",
        "Port 3 (NDI 8700332 s/n:34801402): turns",
        "--tool all",
    ] {
        assert!(e.contains(what), "{what}: {e}");
    }

    let out = dir.path().join("cal.json");
    let o = run_ok(&[
        "calibrate",
        &f,
        "--tool",
        "all",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON array");
    let list = j.as_array().expect("an array");
    assert_eq!(list.len(), 2, "{j}");
    assert_eq!(list[0]["tool"], "Port 1");
    assert_eq!(list[1]["tool"], "Port 3");
    assert_tip(&list[0], &tip_a);
    assert_tip(&list[1], &tip_b);
    list.iter().for_each(assert_schema);
    // One file per tool, named on stderr, each holding that tool's calibration.
    let e = stderr(&o);
    for (port, tip) in [("Port_1", tip_a), ("Port_3", tip_b)] {
        let p = dir.path().join(format!("cal.{port}.json"));
        assert!(e.contains(p.to_str().unwrap()), "{e}");
        let saved: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        assert_tip(&saved, &tip);
    }
    assert!(!out.exists(), "no file without a tool name");
    assert!(e.contains("Port 2 (") || e.contains("not Port 2"), "{e}");

    // The table: one block per tool.
    let o = run_ok(&["calibrate", &f, "--tool", "all"]);
    let text = String::from_utf8_lossy(&o.stdout);
    let blocks: Vec<&str> = text.split("== tool ").skip(1).collect();
    assert_eq!(blocks.len(), 2, "{text}");
    assert!(blocks[0].starts_with("Port 1 ==") && blocks[1].starts_with("Port 3 =="));
    for (block, tip) in blocks.iter().zip([tip_a, tip_b]) {
        let line = block.lines().find(|l| l.starts_with("tip (Tool)")).unwrap();
        let v: Vec<f64> = line
            .split_whitespace()
            .filter_map(|w| w.parse().ok())
            .collect();
        assert!(
            (Vector3::new(v[0], v[1], v[2]) - tip).norm() < 0.5,
            "{line}"
        );
    }

    // PLUS, one tool turns: an array of one.
    let (stylus, tip) = pivoting(7);
    let f = write(dir.path(), "rec.mha", &plus(&stylus, &at_rest(300, 0.2)));
    let o = run_ok(&["calibrate", &f, "--tool", "all", "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j.as_array().map(Vec::len), Some(1), "{j}");
    assert_eq!(j[0]["tool"], "Stylus");
    assert_tip(&j[0], &tip);
}

#[test]
fn a_file_where_no_tool_turns_is_refused_with_each_tool() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(
        dir.path(),
        "still.csv",
        &toolbox(&[&at_rest(100, 0.1), &at_rest(100, 0.5)]),
    );
    for extra in [&[][..], &["--tool", "all"][..]] {
        let mut args = vec!["calibrate", f.as_str()];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains("none of the"), "{e}");
        assert!(
            e.contains("Port 1 (NDI 8700330 s/n:34801400): stands still")
                && e.contains("Port 2 (NDI 8700331 s/n:34801401): stands still"),
            "{e}"
        );
        assert!(o.stdout.is_empty());
    }
}
