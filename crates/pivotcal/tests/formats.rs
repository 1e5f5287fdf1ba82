//! Older and vendor-tool layouts end to end: a recording simulated with a known tip
//! (pivotcal_core::Simulation) is written in the layout, and `pivotcal calibrate FILE
//! --json` must give that tip, with the units the file states.
mod common;

use common::{run, run_json};
use nalgebra::{UnitQuaternion, Vector3};
use pivotcal_core::{Pose, ReferenceMotion, Simulation, Tool, Tracker};
use std::path::Path;

fn calibrate(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["calibrate"];
    all.extend_from_slice(args);
    all.push("--json");
    run_json(&all)
}

fn vec3(j: &serde_json::Value) -> Vector3<f64> {
    Vector3::from_fn(|k, _| j[k].as_f64().unwrap())
}

/// The reported tip is the truth within `tol`.
fn assert_tip(j: &serde_json::Value, truth: &Vector3<f64>, tol: f64) {
    let err = (vec3(&j["tip"]) - truth).norm();
    assert!(
        err < tol,
        "tip {} off the truth {truth:?} by {err}",
        j["tip"]
    );
}

fn sim(poses: usize, seed: u64) -> Simulation {
    Simulation {
        poses,
        seed,
        ..Default::default()
    }
}

/// `(x, y, z, w)` of a pose's rotation.
fn xyzw<F: pivotcal_core::Frame>(p: &Pose<F, Tracker>) -> [f64; 4] {
    let q = UnitQuaternion::from_matrix(p.rotation());
    [q.i, q.j, q.k, q.w]
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// A Motive 1.21 export in metres: the stylus and a static phantom, unlabelled label
/// rows, `Error Per Marker` / `Marker Quality` columns, one occluded frame.
fn motive_121(poses: &[Pose<Tool, Tracker>]) -> String {
    let mut s = String::from(
        "Format Version,1.21,Take Name,Take 2019-03-12 02.41.07 PM,Capture Frame Rate,120.000000,Export Frame Rate,120.000000,\
         Capture Start Time,2019-03-12 02.41.07.467 PM,Total Frames in Take,0,Total Exported Frames,0,\
         Rotation Type,Quaternion,Length Units,Meters,Coordinate Space,Global\n\n",
    );
    s.push_str(&format!(",,{}\n", ["Rigid Body"; 18].join(",")));
    s.push_str(&format!(
        ",,{},{}\n",
        ["Stylus"; 9].join(","),
        ["Phantom"; 9].join(",")
    ));
    s.push_str(&format!(
        ",,{},{}\n",
        ["1"; 9].join(","),
        ["2"; 9].join(",")
    ));
    let block = "Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Error Per Marker,Marker Quality";
    s.push_str(&format!(",,{block},{block}\n"));
    s.push_str("Frame,Time,X,Y,Z,W,X,Y,Z,,,X,Y,Z,W,X,Y,Z,,\n");
    for (i, p) in poses.iter().enumerate() {
        let [x, y, z, w] = xyzw(p);
        let t = p.translation() / 1000.0;
        let stylus = if i == 7 {
            ",,,,,,,,".to_string()
        } else {
            format!("{x},{y},{z},{w},{},{},{},0.000212,0.998", t.x, t.y, t.z)
        };
        s.push_str(&format!(
            "{i},{:.6},{stylus},0,0,0,1,0.1,0.2,-0.9,0.000101,1\n",
            i as f64 / 120.0
        ));
    }
    s
}

#[test]
fn motive_121_export_calibrates_in_its_metres() {
    let dir = tempfile::tempdir().unwrap();
    let rec = sim(300, 11).generate::<Tracker>();
    let f = write(dir.path(), "Take 121.csv", &motive_121(&rec.poses));
    let j = calibrate(&[&f, "--tool", "Stylus"]);
    assert_eq!(j["units"], "m");
    assert_eq!(j["poses_total"], 300);
    assert_eq!(j["poses_used"], 299);
    assert_eq!(
        j["skipped"]["occluded (empty cells)"], 1,
        "{}",
        j["skipped"]
    );
    assert!(
        j["input"].as_str().unwrap().contains("1.21"),
        "{}",
        j["input"]
    );
    assert_tip(&j, &(rec.tip.coords / 1000.0), 1e-4);
}

/// `State,Tx,Ty,Tz` marker groups.
fn groups(n: usize, state: &str) -> String {
    let v = if state == "OK" {
        "1.5,2.5,3.5"
    } else {
        "-3.697314E+028,-3.697314E+028,-3.697314E+028"
    };
    (0..n).map(|_| format!("{state},{v},")).collect()
}

/// One ToolBox block of a tool in state `state` (4 marker groups, 20 when "Too Few
/// Markers"), with its pose when OK.
fn block<F: pivotcal_core::Frame>(
    port: &str,
    frame: usize,
    state: &str,
    p: &Pose<F, Tracker>,
) -> String {
    if state == "OK" {
        let [x, y, z, w] = xyzw(p);
        let t = p.translation();
        format!(
            "{port},{frame},1,OK,{w},{x},{y},{z},{},{},{},0.1134,4,{}",
            t.x,
            t.y,
            t.z,
            groups(4, "OK")
        )
    } else {
        let m = if state == "Too Few Markers" { 20 } else { 4 };
        let ph = "-3.697314E+028";
        format!(
            "{port},{frame},1,{state},{ph},{ph},{ph},{ph},{ph},{ph},{ph},0.0000,{m},{}",
            groups(m, "Missing")
        )
    }
}

/// An NDI ToolBox export: the stylus (port 2) pivoting in a divot on the reference
/// (port 3), which moves; every state for both tools on some rows.
fn toolbox(
    stylus: &[Pose<Tool, Tracker>],
    reference: &[Pose<pivotcal_core::Reference, Tracker>],
) -> String {
    let s_port = "Port 2: NDI 8700339  s/n:34801403";
    let r_port = "Port 3: NDI 8700449  s/n:34801777";
    let head = |port: &str| {
        format!(
            "{port},Frame,Face,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,Markers,{}",
            "State,Tx,Ty,Tz,".repeat(4)
        )
    };
    let mut s = format!("Tools,{}{},,\n", head(s_port), head(r_port));
    let states = ["Missing", "Interference", "Too Few Markers"];
    for (i, (p, r)) in stylus.iter().zip(reference).enumerate() {
        let ss = if i % 50 == 3 {
            states[(i / 50) % 3]
        } else {
            "OK"
        };
        let rs = if i % 50 == 27 {
            states[(i / 50) % 3]
        } else {
            "OK"
        };
        s.push_str(&format!(
            "2,{}{},,\n",
            block(s_port, 1000 + i, ss, p),
            block(r_port, 1000 + i, rs, r)
        ));
    }
    s
}

#[test]
fn ndi_toolbox_csv_and_tsv_calibrate_with_and_without_the_reference() {
    use nalgebra::{Rotation3, Unit};
    use pivotcal_core::Reference;
    let dir = tempfile::tempdir().unwrap();
    let mut rec = sim(300, 12).generate_with_reference(&ReferenceMotion::default());
    // A generic reference rotation (123 deg about a skew axis on top of the drift), so
    // that a transposed or inverted reference cannot give the same answer.
    let offset = Rotation3::from_axis_angle(
        &Unit::new_normalize(Vector3::new(0.48, -0.6, 0.64)),
        123f64.to_radians(),
    );
    let d = Vector3::new(15.0, -25.0, 40.0);
    let offset_pose = Pose::<Reference, Reference>::from_rotation(&offset, d).unwrap();
    rec.reference = rec.reference.iter().map(|r| *r * offset_pose).collect();
    let moved = offset.inverse() * (rec.pivot.coords - d);
    rec.pivot = pivotcal_core::Point::new(moved.x, moved.y, moved.z);
    let transposed: Vec<Pose<Reference, Tracker>> = rec
        .reference
        .iter()
        .map(|r| {
            Pose::from_rotation(
                &Rotation3::from_matrix_unchecked(r.rotation().transpose()),
                *r.translation(),
            )
            .unwrap()
        })
        .collect();
    // Read with the reference transposed, the file does not give the tip.
    let bad = write(
        dir.path(),
        "transposed.csv",
        &toolbox(&rec.tool, &transposed),
    );
    let o = run(&[
        "calibrate",
        &bad,
        "--tool",
        "8700339",
        "--reference",
        "8700449",
        "--json",
        "--robust",
        "none",
    ]);
    if o.status.code() == Some(0) {
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let err = (vec3(&j["tip"]) - rec.tip.coords).norm();
        assert!(
            err > 5.0,
            "a transposed reference gave the tip within {err}"
        );
    } else {
        assert_eq!(
            o.status.code(),
            Some(3),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let text = toolbox(&rec.tool, &rec.reference);
    for (name, text) in [
        ("track.csv", text.clone()),
        ("track.tsv", text.replace(',', "\t")),
    ] {
        let f = write(dir.path(), name, &text);
        // In the reference's frame, by the tool number and by the serial number.
        for (tool, reference) in [("8700339", "8700449"), ("34801403", "Port 3")] {
            let j = calibrate(&[&f, "--tool", tool, "--reference", reference]);
            assert_eq!(j["frame"], "Reference");
            assert_eq!(j["units"], "mm");
            assert_eq!(j["poses_total"], 300);
            // 6 rows of each tool are not OK, 2 of each state.
            assert_eq!(j["poses_used"], 288, "{name}: {}", j["skipped"]);
            assert_eq!(
                j["skipped"]["tool: status \"Interference\""], 2,
                "{}",
                j["skipped"]
            );
            assert_eq!(
                j["skipped"]["reference: status \"Too Few Markers\""], 2,
                "{}",
                j["skipped"]
            );
            assert_tip(&j, &rec.tip.coords, 0.2);
            let pivot = (vec3(&j["pivot"]) - rec.pivot.coords).norm();
            assert!(pivot < 0.3, "{name}: pivot off by {pivot}");
        }
        // Without the reference the stylus alone counts its own states.
        let o = run(&["calibrate", &f, "--tool", "2", "--json", "--robust", "none"]);
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(j["poses_used"], 294, "{}", j["skipped"]);
        for state in ["Missing", "Interference", "Too Few Markers"] {
            assert_eq!(
                j["skipped"][format!("status \"{state}\"")],
                2,
                "{}",
                j["skipped"]
            );
        }
    }
}

#[test]
fn unit_named_columns_give_the_units() {
    let dir = tempfile::tempdir().unwrap();
    let rec = sim(200, 13).generate::<Tracker>();
    for (header, scale, units) in [
        ("time,tx_mm,ty_mm,tz_mm,qw,qx,qy,qz", 1.0, "mm"),
        ("time,X (mm),Y (mm),Z (mm),qw,qx,qy,qz", 1.0, "mm"),
        ("time,x [m],y [m],z [m],qw,qx,qy,qz", 1e-3, "m"),
        ("time,pos_x_m,pos_y_m,pos_z_m,qw,qx,qy,qz", 1e-3, "m"),
    ] {
        let mut s = format!("{header}\n");
        for (i, p) in rec.poses.iter().enumerate() {
            let [x, y, z, w] = xyzw(p);
            let t = p.translation() * scale;
            s.push_str(&format!(
                "{},{},{},{},{w},{x},{y},{z}\n",
                i as f64 * 0.01,
                t.x,
                t.y,
                t.z
            ));
        }
        let f = write(dir.path(), "units.csv", &s);
        let j = calibrate(&[&f]);
        assert_eq!(j["units"], units, "{header}");
        assert_tip(&j, &(rec.tip.coords * scale), 0.2 * scale);
    }
}
