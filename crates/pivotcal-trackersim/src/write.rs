//! Writing recordings in the layouts that trackers and their software write, so that
//! tests can feed simulated recordings through the same readers as real files. Numbers
//! are written with Rust's shortest round-trip formatting: reading them back gives the
//! simulated values exactly.

use crate::rot::matrix_to_quat;
use crate::{Recording, SimPose};
use nalgebra::Vector3;
use std::io::{self, Write};

fn pose_cells(p: &SimPose, sep: &str) -> String {
    let q = matrix_to_quat(&p.r);
    [p.t.x, p.t.y, p.t.z, q[0], q[1], q[2], q[3]]
        .map(|x| x.to_string())
        .join(sep)
}

/// A CSV table: header `time,x,y,z,qw,qx,qy,qz` (seconds, mm, unit quaternion scalar
/// first), one row per tool pose seen; frames the tracker missed are left out. With a
/// reference, `reference_x,...,reference_qz` follow on each row: the latest reference
/// frame at the tool frame's time, as a tracker pairs them, and rows whose reference
/// was missing are left out too (read with `--reference reference`).
pub fn write_csv(rec: &Recording, out: &mut impl Write) -> io::Result<()> {
    let with_ref = rec.reference.is_some();
    out.write_all(b"time,x,y,z,qw,qx,qy,qz")?;
    if with_ref {
        out.write_all(
            b",reference_x,reference_y,reference_z,reference_qw,reference_qx,reference_qy,reference_qz",
        )?;
    }
    out.write_all(b"\n")?;
    let paired = rec.paired_reference();
    for (i, p) in rec.tool.iter().enumerate() {
        let Some(p) = p else {
            continue;
        };
        if with_ref {
            let Some(r) = paired[i] else {
                continue;
            };
            writeln!(
                out,
                "{},{},{}",
                p.time,
                pose_cells(p, ","),
                pose_cells(&r, ",")
            )?;
        } else {
            writeln!(out, "{},{}", p.time, pose_cells(p, ","))?;
        }
    }
    Ok(())
}

/// The row-major 4x4 of a pose, as PLUS writes transforms.
fn matrix16(p: &SimPose) -> String {
    let mut cells = Vec::with_capacity(16);
    for i in 0..3 {
        for j in 0..3 {
            cells.push(p.r[(i, j)].to_string());
        }
        cells.push(p.t[i].to_string());
    }
    cells.extend(["0", "0", "0", "1"].map(String::from));
    cells.join(" ")
}

const IDENTITY16: &str = "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1";

/// A PLUS sequence metafile (`.mha`) holding tracking only: the MetaIO image header with
/// zero-sized frames (`DimSize = 0 0 N`, `ElementDataFile = LOCAL` and no data), and per
/// frame `StylusToTrackerTransform` with its status (`OK`, or `MISSING` over an identity
/// matrix, as PLUS writes a tool out of view) and the timestamp. With a reference, every
/// frame also holds `ReferenceToTrackerTransform`: PLUS writes every transform at every
/// frame, the latest reference pose at the frame's time.
pub fn write_plus_mha(rec: &Recording, out: &mut impl Write) -> io::Result<()> {
    let n = rec.tool.len();
    write!(
        out,
        "ObjectType = Image\nNDims = 3\nAnatomicalOrientation = RAI\nBinaryData = True\n\
         BinaryDataByteOrderMSB = False\nCenterOfRotation = 0 0 0\nCompressedData = False\n\
         DimSize = 0 0 {n}\nElementNumberOfChannels = 1\nElementSpacing = 1 1 1\n\
         ElementType = MET_UCHAR\nOffset = 0 0 0\nTransformMatrix = 1 0 0 0 1 0 0 0 1\n\
         UltrasoundImageOrientation = MF\nUltrasoundImageType = BRIGHTNESS\n"
    )?;
    let times = rec.tool_times();
    let paired = rec.paired_reference();
    for (i, (pose, time)) in rec.tool.iter().zip(&times).enumerate() {
        writeln!(out, "Seq_Frame{i:04}_FrameNumber = {i}")?;
        if rec.reference.is_some() {
            match paired[i] {
                Some(r) => {
                    writeln!(
                        out,
                        "Seq_Frame{i:04}_ReferenceToTrackerTransform = {}",
                        matrix16(&r)
                    )?;
                    writeln!(
                        out,
                        "Seq_Frame{i:04}_ReferenceToTrackerTransformStatus = OK"
                    )?;
                }
                None => {
                    writeln!(
                        out,
                        "Seq_Frame{i:04}_ReferenceToTrackerTransform = {IDENTITY16}"
                    )?;
                    writeln!(
                        out,
                        "Seq_Frame{i:04}_ReferenceToTrackerTransformStatus = MISSING"
                    )?;
                }
            }
        }
        match pose {
            Some(p) => {
                writeln!(
                    out,
                    "Seq_Frame{i:04}_StylusToTrackerTransform = {}",
                    matrix16(p)
                )?;
                writeln!(out, "Seq_Frame{i:04}_StylusToTrackerTransformStatus = OK")?;
            }
            None => {
                writeln!(
                    out,
                    "Seq_Frame{i:04}_StylusToTrackerTransform = {IDENTITY16}"
                )?;
                writeln!(
                    out,
                    "Seq_Frame{i:04}_StylusToTrackerTransformStatus = MISSING"
                )?;
            }
        }
        writeln!(out, "Seq_Frame{i:04}_Timestamp = {time}")?;
        writeln!(out, "Seq_Frame{i:04}_UnfilteredTimestamp = {time}")?;
    }
    out.write_all(b"ElementDataFile = LOCAL\n")
}

/// One tool of an NDI export.
#[derive(Clone, Debug)]
pub struct NdiTool<'a> {
    /// Port number (`Port 1`).
    pub port: u32,
    /// The tool's description after the port, as ToolBox names it
    /// (`NDI 8700340  s/n:34801403`).
    pub info: String,
    /// Its poses, one per frame; every tool of a file has the same number of frames.
    pub poses: &'a [Option<SimPose>],
    /// Its markers in the tool frame, written (from the reported pose) after each block
    /// as ToolBox does; empty to write none.
    pub markers: &'a [Vector3<f64>],
}

/// The value NDI writes in the cells of a tool it did not see.
const NDI_PLACEHOLDER: &str = "-3.697314E+028";

/// An NDI ToolBox (NDI Track) export, tab-separated, of several tools tracked together:
/// one header line naming each tool's block by its `Port N: <info>` cell, then per frame
/// the tool count and each tool's block (`Frame`, `Time [sec]`, `Face`, `State` `OK` or
/// `Missing`, `Q0,Qx,Qy,Qz`, `Tx,Ty,Tz`, `Error`, `Markers` and a `State,Tx,Ty,Tz` group
/// per marker). A missing tool's cells hold NDI's placeholder. Frame times are the first
/// tool's. `Error` (the marker fit's RMS) is not simulated and written as 0.
pub fn write_ndi_tools(tools: &[NdiTool<'_>], out: &mut impl Write) -> io::Result<()> {
    let Some(first) = tools.first() else {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, "no tools"));
    };
    let frames = first.poses.len();
    if tools.iter().any(|t| t.poses.len() != frames) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "every tool needs the same number of frames",
        ));
    }
    let mut header = vec!["Tools".to_string()];
    for t in tools {
        header.push(format!("Port {}: {}", t.port, t.info));
        header.extend(
            [
                "Frame",
                "Time [sec]",
                "Face",
                "State",
                "Q0",
                "Qx",
                "Qy",
                "Qz",
                "Tx",
                "Ty",
                "Tz",
                "Error",
                "Markers",
            ]
            .map(String::from),
        );
        for _ in t.markers {
            header.extend(["State", "Tx", "Ty", "Tz"].map(String::from));
        }
    }
    writeln!(out, "{}", header.join("\t"))?;
    let times = crate::frame_times(first.poses);
    for (i, time) in times.iter().enumerate() {
        let mut row = vec![tools.len().to_string()];
        for t in tools {
            row.push(format!("Port {}: {}", t.port, t.info));
            row.push((1000 + i).to_string());
            row.push(time.to_string());
            row.push("1".into());
            match &t.poses[i] {
                Some(p) => {
                    row.push("OK".into());
                    row.push(pose_cells_ndi(p));
                    row.push("0".into());
                    row.push(t.markers.len().to_string());
                    for m in t.markers {
                        let x = p.apply(m);
                        row.push(format!("OK\t{}\t{}\t{}", x.x, x.y, x.z));
                    }
                }
                None => {
                    row.push("Missing".into());
                    row.push([NDI_PLACEHOLDER; 7].join("\t"));
                    row.push("0".into());
                    row.push(t.markers.len().to_string());
                    for _ in t.markers {
                        row.push(format!(
                            "Missing\t{NDI_PLACEHOLDER}\t{NDI_PLACEHOLDER}\t{NDI_PLACEHOLDER}"
                        ));
                    }
                }
            }
        }
        writeln!(out, "{}", row.join("\t"))?;
    }
    Ok(())
}

/// `Q0 Qx Qy Qz Tx Ty Tz`, tab-separated: NDI puts the quaternion first.
fn pose_cells_ndi(p: &SimPose) -> String {
    let q = matrix_to_quat(&p.r);
    [q[0], q[1], q[2], q[3], p.t.x, p.t.y, p.t.z]
        .map(|x| x.to_string())
        .join("\t")
}

/// A recording as an NDI ToolBox export: the tool on port 1 (`NDI 8700340`), and with a
/// reference, the reference on port 2 (`NDI 8700339`), resampled at the tool's frames
/// (the latest reference frame, as a tracker reporting both in one frame would).
pub fn write_ndi_tsv(rec: &Recording, out: &mut impl Write) -> io::Result<()> {
    let stylus = NdiTool {
        port: 1,
        info: "NDI 8700340  s/n:34801403".into(),
        poses: &rec.tool,
        markers: &[],
    };
    match &rec.reference {
        None => write_ndi_tools(&[stylus], out),
        Some(_) => {
            let times = rec.tool_times();
            let reference: Vec<Option<SimPose>> = rec
                .paired_reference()
                .into_iter()
                .zip(&times)
                .map(|(p, &t)| p.map(|p| SimPose { time: t, ..p }))
                .collect();
            let refr = NdiTool {
                port: 2,
                info: "NDI 8700339  s/n:34801777".into(),
                poses: &reference,
                markers: &[],
            };
            write_ndi_tools(&[stylus, refr], out)
        }
    }
}
