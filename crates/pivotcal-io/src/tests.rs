//! The fixtures (written here to match real files, quirks included) and hand-written
//! truths that the reader tests share; the tests are in `tests/`, one file per subject:
//! each format's reader, opening a recording, stored calibrations, and the contract
//! every registered format keeps (`every_format`).
//!
//! Ground truth is written out by hand: a 90 degree rotation about z is the quaternion
//! `(w, x, y, z) = (cos 45, 0, 0, sin 45)` and the matrix `[[0,-1,0],[1,0,0],[0,0,1]]`;
//! 180 degrees about x is `(0, 1, 0, 0)` and `diag(1,-1,-1)`.

use super::*;
use std::io::Write;

mod every_format;

mod jsonl;

mod mat;

mod matrix_dir;

mod motive;

mod ndi;

mod opening;

mod plus;

mod ros;

mod stored;

mod table;

pub(crate) const S: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// Rz(90): row-major rotation.
pub(crate) const RZ90: [f64; 9] = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];

/// Rx(180).
pub(crate) const RX180: [f64; 9] = [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0];

pub(crate) struct Fixture {
    /// Keeps the directory (and file) alive for the test.
    pub _dir: tempfile::TempDir,
    pub path: String,
}

pub(crate) fn fixture(name: &str, content: &[u8]) -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::File::create(&path)
        .unwrap()
        .write_all(content)
        .unwrap();
    Fixture {
        path: path.to_string_lossy().into_owned(),
        _dir: dir,
    }
}

pub(crate) fn open(f: &Fixture, opts: &ReadOptions) -> Result<Recording, ReadError> {
    Recording::open(&f.path, opts)
}

pub(crate) fn all(rec: &Recording) -> Result<Vec<PoseRecord>, ReadError> {
    rec.records().unwrap().collect()
}

/// The names of tools, for comparing.
pub(crate) fn tool_names(tools: &[ToolName]) -> Vec<&str> {
    tools.iter().map(|t| t.name.as_str()).collect()
}

/// The names of the tools a [`ReadError::SeveralTools`] offers.
pub(crate) fn several(e: ReadError) -> Vec<String> {
    match e {
        ReadError::SeveralTools { tools, .. } => tools.into_iter().map(|t| t.name).collect(),
        e => panic!("not SeveralTools: {e:?}"),
    }
}

/// Role, name asked for, and names present of a [`ReadError::ToolNotFound`].
pub(crate) fn not_found(e: ReadError) -> (ToolRole, String, Vec<String>) {
    match e {
        ReadError::ToolNotFound {
            role,
            wanted,
            present,
            ..
        } => (role, wanted, present.into_iter().map(|t| t.name).collect()),
        e => panic!("not ToolNotFound: {e:?}"),
    }
}

/// The identity rotation, row-major.
pub(crate) const I3: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

/// Decimals as trackers write them, for bit-exact parser tests: a sign or none, 1 to
/// `max_digits` (at most 18) digits, a point anywhere among them or none; from a fixed
/// xorshift seed, so failures repeat.
pub(crate) fn random_decimals(count: usize, max_digits: u64) -> impl Iterator<Item = String> {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..count).map(move |_| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let digits = (x % max_digits) as usize + 1;
        let point = (x >> 8) as usize % (digits + 2);
        let mantissa = format!("{:018}", (x >> 5) % 1_000_000_000_000_000_000);
        let mant = &mantissa[mantissa.len() - digits..];
        let sign = if x & 1 == 1 { "-" } else { "" };
        if point <= digits {
            format!("{sign}{}.{}", &mant[..point], &mant[point..])
        } else {
            format!("{sign}{mant}")
        }
    })
}

pub(crate) fn assert_pose(r: &PoseRecord, rot: [f64; 9], t: [f64; 3]) {
    let p = r
        .pose
        .as_ref()
        .unwrap_or_else(|s| panic!("line {} skipped: {}", r.line, s));
    assert_matrix(&p.to_row_major_4x4(), rot, t, &format!("line {}", r.line));
}

/// A row-major 4x4 matrix has rotation `rot` (to 1e-9) and translation `t` (to 1e-12,
/// relative to values above 1).
pub(crate) fn assert_matrix(m: &[f64; 16], rot: [f64; 9], t: [f64; 3], what: &str) {
    let got_r = [m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]];
    let got_t = [m[3], m[7], m[11]];
    let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol * b.abs().max(1.0);
    assert!(
        got_r.iter().zip(rot).all(|(&a, b)| close(a, b, 1e-9)),
        "{what}: rotation {got_r:?} != {rot:?}"
    );
    assert!(
        got_t
            .iter()
            .zip(t)
            .all(|(&a, b)| (a - b).abs() < 1e-12 || close(a, b, 1e-12)),
        "{what}: translation {got_t:?} != {t:?}"
    );
}

/// Why a record is skipped, in words.
pub(crate) fn skip(r: &PoseRecord) -> String {
    match &r.pose {
        Err(s) => s.to_string(),
        Ok(_) => panic!("line {} is not skipped", r.line),
    }
}

fn opts() -> ReadOptions {
    ReadOptions::default()
}

fn cols(c: &str) -> ReadOptions {
    ReadOptions {
        columns: Some(c.split(',').map(str::to_string).collect()),
        ..ReadOptions::default()
    }
}

fn tool(t: &str) -> ReadOptions {
    ReadOptions {
        tool: Some(t.into()),
        ..opts()
    }
}

fn with_ref(t: Option<&str>, r: &str) -> ReadOptions {
    ReadOptions {
        tool: t.map(str::to_string),
        reference: Some(r.into()),
        ..opts()
    }
}

fn m16(r: [f64; 9], t: [f64; 3]) -> String {
    format!(
        "{} {} {} {} {} {} {} {} {} {} {} {} 0 0 0 1",
        r[0], r[1], r[2], t[0], r[3], r[4], r[5], t[1], r[6], r[7], r[8], t[2]
    )
}

/// `inverse(Rx180, (0,0,-1000)) * (Rz90, (10.5,-3,-1500))`, by hand: rotation
/// `Rx180 * Rz90`, translation `Rx180 * ((10.5,-3,-1500) - (0,0,-1000))`.
const REL_R: [f64; 9] = [0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0];

const REL_T: [f64; 3] = [10.5, 3.0, 500.0];

fn assert_relative(r: &PoseRecord) {
    let rel = r.relative().expect("reference read").expect("both usable");
    assert_matrix(&rel.to_row_major_4x4(), REL_R, REL_T, "relative pose");
}

// ---------------------------------------------------------------- PLUS

fn plus_mha(frames: &[(&str, &str, &str, &str)], binary: bool) -> Vec<u8> {
    // Header as PLUS 2.x writes it (old files: double spaces, trailing spaces).
    let mut s = String::from(
        "ObjectType = Image\nNDims = 3\nAnatomicalOrientation = RAI\nBinaryData = True\nBinaryDataByteOrderMSB = False\n\
         CenterOfRotation = 0 0 0\nCompressedData = False\nDimSize = 0 0 ",
    );
    s.push_str(&format!("{}\n", frames.len()));
    s.push_str(
        "ElementNumberOfChannels = 1\nElementSpacing = 1 1 1\nElementType = MET_UCHAR\nOffset = 0 0 0\n\
         TransformMatrix = 1 0 0 0 1 0 0 0 1\nUltrasoundImageOrientation = MF\nUltrasoundImageType = BRIGHTNESS\n",
    );
    for (i, (stylus, ss, reference, rs)) in frames.iter().enumerate() {
        s.push_str(&format!("Seq_Frame{i:04}_FrameNumber = {i}\n"));
        if !reference.is_empty() {
            s.push_str(&format!(
                "Seq_Frame{i:04}_ReferenceToTrackerTransform =  {reference} \n"
            ));
            s.push_str(&format!(
                "Seq_Frame{i:04}_ReferenceToTrackerTransformStatus = {rs}\n"
            ));
        }
        if !stylus.is_empty() {
            s.push_str(&format!(
                "Seq_Frame{i:04}_StylusToTrackerTransform = {stylus}  \n"
            ));
        }
        s.push_str(&format!(
            "Seq_Frame{i:04}_StylusToTrackerTransformStatus = {ss}\n"
        ));
        s.push_str(&format!(
            "Seq_Frame{i:04}_Timestamp = {}\n",
            10.0 + i as f64 * 0.05
        ));
        s.push_str(&format!("Seq_Frame{i:04}_ImageStatus = INVALID\n"));
    }
    s.push_str("ElementDataFile = LOCAL\n");
    let mut b = s.into_bytes();
    if binary {
        b.extend_from_slice(&[0, 255, 10, 13, 0x80, 0x81]);
        b.extend_from_slice(b"\nSeq_Frame0099_StylusToTrackerTransform = not read\n\xff\xfe");
    }
    b
}

// ---------------------------------------------------------------- NDI

/// As the Combined API sample writes it: two tools, 3 and 0 markers, one row with the
/// second tool missing.
fn ndi_csv() -> String {
    let mut s = String::from(
        "#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers,Marker0.Status,Tx,Ty,Tz,\
         Marker1.Status,Tx,Ty,Tz,Marker2.Status,Tx,Ty,Tz,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers\n",
    );
    let stylus = format!("8700340 s/n:3A0C1C00,1042,Port:1,0,OK,{S},0,0,{S},10.5,-3,-1500,0.1134,3,OK,1,2,3,OK,4,5,6,Missing,,,");
    let reference = "8700449 s/n:1B2C3D00,1042,Port:2,0,OK,0,1,0,0,0,0,-1000,0.0871,0";
    s.push_str(&format!("2,{stylus},{reference}\n"));
    s.push_str(&format!(
        "2,{stylus},8700449 s/n:1B2C3D00,1043,Port:2,0,Missing,,,,,,,,,0\n"
    ));
    s.push_str(&format!(
        "2,8700340 s/n:3A0C1C00,1044,Port:1,0,Missing,,,,,,,,,3,Missing,,,,Missing,,,,Missing,,,,{reference}\n"
    ));
    s
}

// ---------------------------------------------------------------- Motive

fn motive_csv(units: &str, parent: bool) -> String {
    let mut s = format!(
        "Format Version,1.23,Take Name,Take 2024-05-01 10.15.22 AM,Take Notes,,Capture Frame Rate,120.000000,Export Frame Rate,120.000000,\
         Capture Start Time,2024-05-01 10.15.22.190 AM,Capture Start Frame,0,Total Frames in Take,3,Total Exported Frames,3,\
         Rotation Type,Quaternion,Length Units,{units},Coordinate Space,Global\n\n"
    );
    let rb = "Rigid Body,".repeat(8);
    s.push_str(&format!(
        ",Type,{rb}{rb}Rigid Body Marker,Rigid Body Marker,Rigid Body Marker\n"
    ));
    s.push_str(&format!(
        ",Name,{}{}Stylus:Marker1,Stylus:Marker1,Stylus:Marker1\n",
        "Stylus,".repeat(8),
        "Phantom,".repeat(8)
    ));
    s.push_str(&format!(",ID,{}{}1,1,1\n", "1,".repeat(8), "2,".repeat(8)));
    if parent {
        s.push_str(&format!(",Parent,{}Stylus,Stylus,Stylus\n", ",".repeat(16)));
    }
    let block = "Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Mean Marker Error,";
    s.push_str(&format!(",,{block}{block}Position,Position,Position\n"));
    s.push_str("Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,,X,Y,Z,W,X,Y,Z,,X,Y,Z\n");
    // Stylus: Rz(90) as x,y,z,w = 0,0,S,S. Phantom: Rx(180) as 1,0,0,0.
    s.push_str(&format!(
        "0,0.000000,0,0,{S},{S},10.5,-3,-1500,0.0002,1,0,0,0,0,0,-1000,0.0001,1,2,3\n"
    ));
    s.push_str("1,0.008333,,,,,,,,,1,0,0,0,0,0,-1000,0.0001,,,\n");
    s.push_str(&format!(
        "2,0.016667,0,0,{S},{S},10.5,-3,-1500,0.0002,,,,,,,,,1,2,3\n"
    ));
    s
}

// ---------------------------------------------------------------- NDI ToolBox

/// `State,Tx,Ty,Tz` groups for `n` markers.
fn markers(n: usize, ok: bool) -> String {
    let g = if ok {
        "OK,1.5,2.5,3.5,"
    } else {
        "Missing,-3.697314E+028,-3.697314E+028,-3.697314E+028,"
    };
    g.repeat(n)
}

/// A generic rotation (30 deg about (1, 2, 3)/|.|, row-major), from Rodrigues' formula
/// (numpy); not its own transpose, so a transposed read fails.
const R: [f64; 9] = [
    0.875595017799836,
    -0.38175263483784205,
    0.29597008395861607,
    0.420031090899431,
    0.9043038598460277,
    -0.07621293686382875,
    -0.23855239986623264,
    0.1910483050485956,
    0.9521519299230138,
];

fn m44(r: [f64; 9], t: [f64; 3]) -> [[f64; 4]; 4] {
    [
        [r[0], r[1], r[2], t[0]],
        [r[3], r[4], r[5], t[1]],
        [r[6], r[7], r[8], t[2]],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

/// A data element: type, byte count, the bytes, padded to 8 bytes.
fn element(out: &mut Vec<u8>, kind: u32, data: &[u8]) {
    out.extend_from_slice(&kind.to_le_bytes());
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
    while !out.len().is_multiple_of(8) {
        out.push(0);
    }
}

fn poses() -> Vec<[[f64; 4]; 4]> {
    vec![
        m44(R, [1.5, -2.0, 300.25]),
        m44(I3, [4.0, 5.0, 6.0]),
        m44(R, [-7.0, 8.5, -9.0]),
    ]
}
