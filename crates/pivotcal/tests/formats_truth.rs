//! Every input format calibrated end to end through the binary against the known tip of
//! a simulation (pivotcal_core::Simulation: generic rotations, cone and spin), and
//! `--reference` on every format that has one, with a reference whose rotation is
//! generic (a fixed 123 degree offset about a skew axis on top of its drift), so that a
//! transposed or inverted reference gives a wrong tip: each reference fixture is also
//! written with the reference's rotation transposed, and that file must not give the tip.

mod common;

use common::run;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use pivotcal_core::{Frame, Pose, Reference, ReferenceMotion, Simulation, Tool, Tracker};
use std::path::Path;

fn calibrate(args: &[&str]) -> std::process::Output {
    let mut all = vec!["calibrate"];
    all.extend_from_slice(args);
    all.push("--json");
    run(&all)
}

fn calibrated(args: &[&str]) -> serde_json::Value {
    let o = calibrate(args);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn vec3(j: &serde_json::Value) -> Vector3<f64> {
    Vector3::from_fn(|k, _| j[k].as_f64().unwrap())
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// `[w, x, y, z]` of a pose's rotation.
fn wxyz<A: Frame, B: Frame>(p: &Pose<A, B>) -> [f64; 4] {
    let q = UnitQuaternion::from_matrix(p.rotation());
    [q.w, q.i, q.j, q.k]
}

/// The 16 numbers of a pose's 4x4 matrix, row-major, translation scaled by `scale`.
fn m16<A: Frame, B: Frame>(p: &Pose<A, B>, scale: f64) -> String {
    let r = p.rotation();
    let t = p.translation() * scale;
    format!(
        "{} {} {} {} {} {} {} {} {} {} {} {} 0 0 0 1",
        r[(0, 0)],
        r[(0, 1)],
        r[(0, 2)],
        t.x,
        r[(1, 0)],
        r[(1, 1)],
        r[(1, 2)],
        t.y,
        r[(2, 0)],
        r[(2, 1)],
        r[(2, 2)],
        t.z
    )
}

/// A recording of 300 poses: stylus poses in the tracker, and with a reference the
/// reference's poses (its rotation generic: the simulated drift times a fixed offset)
/// and the truth's pivot in that reference's frame.
struct Fixture {
    tool: Vec<Pose<Tool, Tracker>>,
    reference: Vec<Pose<Reference, Tracker>>,
    /// The reference with its rotation transposed (the classic mistake).
    transposed: Vec<Pose<Reference, Tracker>>,
    tip: Vector3<f64>,
    pivot_ref: Vector3<f64>,
}

fn fixture(seed: u64) -> Fixture {
    let sim = Simulation {
        poses: 300,
        seed,
        ..Simulation::default()
    };
    let rec = sim.generate_with_reference(&ReferenceMotion::default());
    let axis = nalgebra::Unit::new_normalize(Vector3::new(0.48, -0.6, 0.64));
    let offset = Rotation3::from_axis_angle(&axis, 123f64.to_radians());
    let offset_pose =
        Pose::<Reference, Reference>::from_rotation(&offset, Vector3::new(15.0, -25.0, 40.0))
            .unwrap();
    // New reference frame: p_ref_old = offset * p_new + d, so ReferenceToTracker' =
    // ReferenceToTracker * offset_pose, and the pivot moves to offset_pose^-1 * pivot.
    let reference: Vec<_> = rec.reference.iter().map(|r| *r * offset_pose).collect();
    let pivot_ref = offset.inverse() * (rec.pivot.coords - Vector3::new(15.0, -25.0, 40.0));
    let transposed = reference
        .iter()
        .map(|r| {
            Pose::from_rotation(
                &Rotation3::from_matrix_unchecked(r.rotation().transpose()),
                *r.translation(),
            )
            .unwrap()
        })
        .collect();
    // The offset is far from its own transpose: a transposed reference is another frame.
    assert!((offset.matrix() - offset.matrix().transpose()).norm() > 1.0);
    Fixture {
        tool: rec.tool,
        reference,
        transposed,
        tip: rec.tip.coords,
        pivot_ref,
    }
}

/// Without a reference: the stylus alone, pivot in the tracker frame.
fn plain_fixture(seed: u64) -> (Vec<Pose<Tool, Tracker>>, Vector3<f64>, Vector3<f64>) {
    let rec = Simulation {
        poses: 300,
        seed,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    (rec.poses, rec.tip.coords, rec.pivot.coords)
}

/// The answer is the truth: tip (tool frame) and pivot within `tol` (in the file's unit).
#[track_caller]
fn assert_truth(
    what: &str,
    j: &serde_json::Value,
    tip: &Vector3<f64>,
    pivot: &Vector3<f64>,
    tol: f64,
) {
    let et = (vec3(&j["tip"]) - tip).norm();
    let ep = (vec3(&j["pivot"]) - pivot).norm();
    assert!(
        et < tol && ep < 2.0 * tol,
        "{what}: tip {} (truth {tip:?}, off {et}), pivot {} (truth {pivot:?}, off {ep})",
        j["tip"],
        j["pivot"]
    );
}

/// A file read with a transposed reference does not give the truth: refused, or a tip
/// far off.
#[track_caller]
fn assert_wrong(what: &str, args: &[&str], tip: &Vector3<f64>, tol: f64) {
    let o = calibrate(args);
    if o.status.code() == Some(0) {
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let et = (vec3(&j["tip"]) - tip).norm();
        assert!(
            et > 20.0 * tol,
            "{what}: a transposed reference gave the tip within {et}"
        );
    } else {
        assert_eq!(
            o.status.code(),
            Some(3),
            "{what}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

fn table(tool: &[Pose<Tool, Tracker>], reference: Option<&[Pose<Reference, Tracker>]>) -> String {
    let mut s = String::from(if reference.is_some() {
        "time,stylus_x,stylus_y,stylus_z,stylus_qw,stylus_qx,stylus_qy,stylus_qz,reference_x,reference_y,reference_z,reference_qw,reference_qx,reference_qy,reference_qz\n"
    } else {
        "time,x,y,z,qw,qx,qy,qz\n"
    });
    for (i, p) in tool.iter().enumerate() {
        let t = p.translation();
        let [w, x, y, z] = wxyz(p);
        s += &format!(
            "{},{},{},{},{w},{x},{y},{z}",
            i as f64 * 0.01,
            t.x,
            t.y,
            t.z
        );
        if let Some(r) = reference {
            let t = r[i].translation();
            let [w, x, y, z] = wxyz(&r[i]);
            s += &format!(",{},{},{},{w},{x},{y},{z}", t.x, t.y, t.z);
        }
        s += "\n";
    }
    s
}

fn plus(
    tool: &[Pose<Tool, Tracker>],
    reference: Option<&[Pose<Reference, Tracker>]>,
    nrrd: bool,
) -> String {
    let sep = if nrrd { ":=" } else { " = " };
    let mut s = if nrrd {
        format!(
            "NRRD0004\ntype: unsigned char\ndimension: 3\nsizes: 1 1 {}\nencoding: raw\n",
            tool.len()
        )
    } else {
        format!(
            "ObjectType = Image\nNDims = 3\nAnatomicalOrientation = RAI\nBinaryData = True\nDimSize = 1 1 {}\nElementType = MET_UCHAR\n",
            tool.len()
        )
    };
    for (i, p) in tool.iter().enumerate() {
        s += &format!(
            "Seq_Frame{i:04}_StylusToTrackerTransform{sep}{}\n",
            m16(p, 1.0)
        );
        s += &format!("Seq_Frame{i:04}_StylusToTrackerTransformStatus{sep}OK\n");
        if let Some(r) = reference {
            s += &format!(
                "Seq_Frame{i:04}_ReferenceToTrackerTransform{sep}{}\n",
                m16(&r[i], 1.0)
            );
            s += &format!("Seq_Frame{i:04}_ReferenceToTrackerTransformStatus{sep}OK\n");
        }
        s += &format!("Seq_Frame{i:04}_Timestamp{sep}{}\n", i as f64 * 0.02);
    }
    s += if nrrd {
        "\n"
    } else {
        "ElementDataFile = LOCAL\n"
    };
    s
}

/// A Motive export (1.23, millimetres) with the stylus and, when given, a phantom.
fn motive(tool: &[Pose<Tool, Tracker>], reference: Option<&[Pose<Reference, Tracker>]>) -> String {
    let bodies = if reference.is_some() { 2 } else { 1 };
    let mut s = String::from("Format Version,1.23,Take Name,Take,Rotation Type,Quaternion,Length Units,Millimeters,Coordinate Space,Global\n\n");
    let rep = |v: &str| [v; 8].join(",");
    let mut names = rep("Stylus");
    let mut ids = rep("1");
    if bodies == 2 {
        names += &format!(",{}", rep("Phantom"));
        ids += &format!(",{}", rep("2"));
    }
    s += &format!(",Type,{}\n", vec![rep("Rigid Body"); bodies].join(","));
    s += &format!(",Name,{names}\n,ID,{ids}\n");
    let block = "Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Mean Marker Error";
    s += &format!(",,{}\n", vec![block; bodies].join(","));
    s += &format!(
        "Frame,Time (Seconds),{}\n",
        vec!["X,Y,Z,W,X,Y,Z,"; bodies].join(",")
    );
    let cells = |q: [f64; 4], t: Vector3<f64>| {
        format!(
            "{},{},{},{},{},{},{},0.0002",
            q[1], q[2], q[3], q[0], t.x, t.y, t.z
        )
    };
    for (i, p) in tool.iter().enumerate() {
        s += &format!(
            "{i},{},{}",
            i as f64 / 120.0,
            cells(wxyz(p), *p.translation())
        );
        if let Some(r) = reference {
            s += &format!(",{}", cells(wxyz(&r[i]), *r[i].translation()));
        }
        s += "\n";
    }
    s
}

#[test]
fn every_format_gives_the_known_tip() {
    let dir = tempfile::tempdir().unwrap();
    let (poses, tip, pivot) = plain_fixture(31);
    let tol = 0.3;

    let f = write(dir.path(), "rec.csv", &table(&poses, None));
    assert_truth("table", &calibrated(&[&f]), &tip, &pivot, tol);
    // Tab-separated, quaternion columns in another order (read by name).
    let mut tsv = String::from("time\tqx\tqy\tqz\tqw\tx\ty\tz\n");
    for (i, p) in poses.iter().enumerate() {
        let [w, x, y, z] = wxyz(p);
        let t = p.translation();
        tsv += &format!("{i}\t{x}\t{y}\t{z}\t{w}\t{}\t{}\t{}\n", t.x, t.y, t.z);
    }
    let f = write(dir.path(), "rec.tsv", &tsv);
    assert_truth("tsv, xyzw", &calibrated(&[&f]), &tip, &pivot, tol);

    let mut jsonl = String::new();
    for (i, p) in poses.iter().enumerate() {
        let [w, x, y, z] = wxyz(p);
        let t = p.translation();
        jsonl += &format!(
            "{{\"time\": {i}, \"t\": [{}, {}, {}], \"q\": [{w}, {x}, {y}, {z}]}}\n",
            t.x, t.y, t.z
        );
    }
    let f = write(dir.path(), "rec.jsonl", &jsonl);
    assert_truth("jsonl", &calibrated(&[&f]), &tip, &pivot, tol);

    // ROS (rostopic echo -p of a PoseStamped): metres, x y z w.
    let mut ros = String::from("%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x,field.pose.position.y,field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n");
    for (i, p) in poses.iter().enumerate() {
        let [w, x, y, z] = wxyz(p);
        let t = p.translation() / 1000.0;
        let ns = 1_700_000_000_000_000_000u64 + i as u64 * 10_000_000;
        ros += &format!(
            "{ns},{i},{ns},world,{},{},{},{x},{y},{z},{w}\n",
            t.x, t.y, t.z
        );
    }
    let f = write(dir.path(), "rec_ros.csv", &ros);
    let j = calibrated(&[&f]);
    assert_eq!(j["units"], "m");
    assert_truth("ros", &j, &(tip / 1000.0), &(pivot / 1000.0), tol / 1000.0);

    for (name, nrrd) in [("rec.igs.mha", false), ("rec.igs.nrrd", true)] {
        let f = write(dir.path(), name, &plus(&poses, None, nrrd));
        let j = calibrated(&[&f]);
        assert_eq!(j["units"], "mm", "{name}");
        assert_truth(name, &j, &tip, &pivot, tol);
    }

    let f = write(dir.path(), "take.csv", &motive(&poses, None));
    assert_truth("motive", &calibrated(&[&f]), &tip, &pivot, tol);

    let mdir = dir.path().join("matrices");
    std::fs::create_dir(&mdir).unwrap();
    for (i, p) in poses.iter().enumerate() {
        let m = m16(p, 1.0)
            .split(' ')
            .collect::<Vec<_>>()
            .chunks(4)
            .map(|c| c.join(" "))
            .collect::<Vec<_>>()
            .join("\n");
        std::fs::write(mdir.join(format!("frame_{i:04}.txt")), m + "\n").unwrap();
    }
    assert_truth(
        "matrix directory",
        &calibrated(&[mdir.to_str().unwrap()]),
        &tip,
        &pivot,
        tol,
    );
}

#[test]
fn reference_in_every_format_that_has_one_gives_the_known_tip_and_pivot() {
    let dir = tempfile::tempdir().unwrap();
    let fx = fixture(32);
    let tol = 0.3;
    type Writer = fn(&[Pose<Tool, Tracker>], &[Pose<Reference, Tracker>]) -> String;
    let formats: [(&str, Writer, &[&str]); 4] = [
        (
            "ref.csv",
            |t, r| table(t, Some(r)),
            &["--reference", "reference"],
        ),
        (
            "ref.igs.mha",
            |t, r| plus(t, Some(r), false),
            &["--tool", "Stylus", "--reference", "Reference"],
        ),
        (
            "ref.igs.nrrd",
            |t, r| plus(t, Some(r), true),
            &["--tool", "Stylus", "--reference", "Reference"],
        ),
        (
            "take_ref.csv",
            |t, r| motive(t, Some(r)),
            &["--tool", "Stylus", "--reference", "Phantom"],
        ),
    ];
    for (name, writer, opts) in formats {
        let f = write(dir.path(), name, &writer(&fx.tool, &fx.reference));
        let mut args = vec![f.as_str()];
        args.extend_from_slice(opts);
        let j = calibrated(&args);
        assert_eq!(j["frame"], "Reference", "{name}");
        assert_truth(name, &j, &fx.tip, &fx.pivot_ref, tol);
        let bad = write(
            dir.path(),
            &format!("transposed_{name}"),
            &writer(&fx.tool, &fx.transposed),
        );
        // Plain least squares (no outlier search) is enough to show the wrong frame.
        let mut args = vec![bad.as_str(), "--robust", "none"];
        args.extend_from_slice(opts);
        assert_wrong(name, &args, &fx.tip, tol);
    }
}
