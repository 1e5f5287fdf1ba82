//! Writing recordings in the layouts that trackers and their software write, so that
//! tests can feed simulated recordings through the same readers as real files.

use crate::rot::matrix_to_quat;
use crate::{Recording, SimPose};
use std::io::{self, Write};

fn pose_cells(p: &SimPose) -> String {
    let q = matrix_to_quat(&p.r);
    format!(
        "{},{},{},{},{},{},{}",
        p.t.x, p.t.y, p.t.z, q[0], q[1], q[2], q[3]
    )
}

/// A CSV table: header `time,x,y,z,qw,qx,qy,qz` (seconds, mm, unit quaternion scalar
/// first), one row per tool pose seen; frames the tracker missed are left out. With a
/// reference, `reference_x,...,reference_qz` follow on each row: the latest reference
/// frame at the tool frame's time, as a tracker pairs them, and rows whose reference
/// was missing are left out too. Numbers are written with Rust's shortest round-trip
/// formatting, so reading them back gives the simulated values exactly.
pub fn write_csv(rec: &Recording, out: &mut impl Write) -> io::Result<()> {
    let with_ref = rec.reference.is_some();
    out.write_all(b"time,x,y,z,qw,qx,qy,qz")?;
    if with_ref {
        out.write_all(b",reference_x,reference_y,reference_z,reference_qw,reference_qx,reference_qy,reference_qz")?;
    }
    out.write_all(b"\n")?;
    for p in rec.tool.iter().flatten() {
        if with_ref {
            let Some(r) = rec.reference_at(p.time) else {
                continue;
            };
            writeln!(out, "{},{},{}", p.time, pose_cells(p), pose_cells(&r))?;
        } else {
            writeln!(out, "{},{}", p.time, pose_cells(p))?;
        }
    }
    Ok(())
}
