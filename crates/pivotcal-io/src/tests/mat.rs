//! The `mat` reader: MATLAB level-5 MAT-files, written here from the MAT-file
//! specification (not by the crate that reads them), in every pose layout.

use super::*;

/// A level-5 MAT-file with one real double variable (column-major data), as the
/// MAT-File Format document lays it out: a 128-byte header (text, subsystem offset,
/// version 0x0100, "IM"), then a miMATRIX element holding array flags (mxDOUBLE_CLASS),
/// dimensions, name and the real part (miDOUBLE), each sub-element padded to 8 bytes.
fn mat_file(name: &str, dims: &[usize], column_major: &[f64]) -> Vec<u8> {
    let mut out = mat_header();
    out.extend_from_slice(&matrix_element(name, dims, column_major));
    out
}

/// The 128-byte header of a level-5 MAT-file, little-endian.
fn mat_header() -> Vec<u8> {
    let mut out = vec![b' '; 116];
    out[..24].copy_from_slice(b"MATLAB 5.0 MAT-file test");
    out.extend_from_slice(&[0; 8]);
    out.extend_from_slice(&0x0100u16.to_le_bytes());
    out.extend_from_slice(b"IM");
    out
}

/// The miMATRIX (14) element of a real double variable, tag included.
fn matrix_element(name: &str, dims: &[usize], column_major: &[f64]) -> Vec<u8> {
    assert_eq!(dims.iter().product::<usize>(), column_major.len());
    let mut body = Vec::new();
    let flags: Vec<u8> = [6u32, 0].iter().flat_map(|w| w.to_le_bytes()).collect();
    element(&mut body, 6, &flags);
    let d: Vec<u8> = dims
        .iter()
        .flat_map(|&v| (v as i32).to_le_bytes())
        .collect();
    element(&mut body, 5, &d);
    element(&mut body, 1, name.as_bytes());
    let v: Vec<u8> = column_major.iter().flat_map(|v| v.to_le_bytes()).collect();
    element(&mut body, 9, &v);
    let mut out = Vec::new();
    element(&mut out, 14, &body);
    out
}

/// `inner` (a whole element) as MATLAB v7 stores it: a miCOMPRESSED (15) element, not
/// padded, holding a zlib stream (RFC 1950: header 78 01, Adler-32 at the end) of one
/// stored deflate block (RFC 1951: BFINAL 1, BTYPE 00, LEN, NLEN, the bytes).
fn compressed(inner: &[u8]) -> Vec<u8> {
    let len = u16::try_from(inner.len()).expect("one stored block");
    let (mut a, mut b) = (1u32, 0u32);
    for &byte in inner {
        a = (a + u32::from(byte)) % 65521;
        b = (b + a) % 65521;
    }
    let mut z = vec![0x78, 0x01, 0x01];
    z.extend_from_slice(&len.to_le_bytes());
    z.extend_from_slice(&(!len).to_le_bytes());
    z.extend_from_slice(inner);
    z.extend_from_slice(&((b << 16) | a).to_be_bytes());
    let mut out = Vec::new();
    out.extend_from_slice(&15u32.to_le_bytes());
    out.extend_from_slice(&(z.len() as u32).to_le_bytes());
    out.extend_from_slice(&z);
    out
}

/// [`poses`] as a `4 x 4 x 3` variable's data, column-major page by page.
fn pages() -> Vec<f64> {
    let mut data = Vec::new();
    for m in poses() {
        for c in 0..4 {
            for row in &m {
                data.push(row[c]);
            }
        }
    }
    data
}

fn check(recs: &[PoseRecord]) {
    assert_eq!(recs.len(), 3);
    assert_pose(&recs[0], R, [1.5, -2.0, 300.25]);
    assert_pose(&recs[1], I3, [4.0, 5.0, 6.0]);
    assert_pose(&recs[2], R, [-7.0, 8.5, -9.0]);
}

fn read_mat(bytes: &[u8]) -> Result<(SourceInfo, Vec<PoseRecord>), ReadError> {
    let f = fixture("poses.mat", bytes);
    let rec = open(&f, &ReadOptions::default())?;
    let recs = all(&rec)?;
    Ok((rec.info().clone(), recs))
}

#[test]
fn mat_pages_4x4xn() {
    let data = pages();
    let (info, recs) = read_mat(&mat_file("T", &[4, 4, 3], &data)).unwrap();
    check(&recs);
    assert!(
        info.description.contains("4x4 matrix per page"),
        "{}",
        info.description
    );
}

#[test]
fn mat_stacked_4n_x_4_and_3n_x_4() {
    // 12 x 4: four rows per pose (each fourth row 0 0 0 1), 12 also divisible by 3.
    let stacked: Vec<[f64; 4]> = poses().into_iter().flatten().collect();
    let col_major = |rows: &[[f64; 4]]| -> Vec<f64> {
        (0..4)
            .flat_map(|c| rows.iter().map(move |r| r[c]))
            .collect()
    };
    let (_, recs) = read_mat(&mat_file("T", &[12, 4], &col_major(&stacked))).unwrap();
    check(&recs);
    // 9 x 4: three rows per pose.
    let three: Vec<[f64; 4]> = poses()
        .into_iter()
        .flat_map(|m| [m[0], m[1], m[2]])
        .collect();
    let (_, recs) = read_mat(&mat_file("T", &[9, 4], &col_major(&three))).unwrap();
    check(&recs);
}

/// A `12 x 4` variable is both `4n x 4` and `3n x 4`: it is four-row blocks only when
/// every fourth row is `0 0 0 1`; here the fourth row is the second pose's first row, so
/// it reads as four `[R t]` blocks of three rows.
#[test]
fn mat_12_x_4_without_0001_rows_is_four_three_row_blocks() {
    let mut four = poses();
    four.push(m44(R, [0.5, 0.25, -0.125]));
    let rows: Vec<[f64; 4]> = four.iter().flat_map(|m| [m[0], m[1], m[2]]).collect();
    let data: Vec<f64> = (0..4)
        .flat_map(|c| rows.iter().map(move |r| r[c]))
        .collect();
    let (_, recs) = read_mat(&mat_file("T", &[12, 4], &data)).unwrap();
    assert_eq!(recs.len(), 4);
    check(&recs[..3]);
    assert_pose(&recs[3], R, [0.5, 0.25, -0.125]);
}

/// Trailing singleton dimensions say nothing (the MAT-file format allows them; MATLAB
/// drops them, other writers may not): a `4 x 4 x 3 x 1` variable is the three pages
/// of a `4 x 4 x 3` one.
#[test]
fn mat_trailing_singleton_dimensions_are_dropped() {
    let (_, recs) = read_mat(&mat_file("T", &[4, 4, 3, 1], &pages())).unwrap();
    check(&recs);
}

#[test]
fn mat_rows_of_16_row_major_with_a_missing_pose() {
    let mut rows: Vec<[f64; 16]> = poses()
        .iter()
        .map(|m| std::array::from_fn(|i| m[i / 4][i % 4]))
        .collect();
    rows.insert(1, [f64::NAN; 16]);
    let data: Vec<f64> = (0..16)
        .flat_map(|c| rows.iter().map(move |r| r[c]))
        .collect();
    let (_, recs) = read_mat(&mat_file("T", &[4, 16], &data)).unwrap();
    assert_eq!(recs.len(), 4);
    assert_pose(&recs[0], R, [1.5, -2.0, 300.25]);
    assert!(recs[1].pose.is_err(), "the NaN row is a missing pose");
    assert_pose(&recs[2], I3, [4.0, 5.0, 6.0]);
    assert_pose(&recs[3], R, [-7.0, 8.5, -9.0]);
}

#[test]
fn mat_rows_of_16_column_major() {
    let rows: Vec<[f64; 16]> = poses()
        .iter()
        .map(|m| std::array::from_fn(|i| m[i % 4][i / 4]))
        .collect();
    let data: Vec<f64> = (0..16)
        .flat_map(|c| rows.iter().map(move |r| r[c]))
        .collect();
    let (_, recs) = read_mat(&mat_file("T", &[3, 16], &data)).unwrap();
    check(&recs);
}

#[test]
fn mat_names_the_layouts_it_accepts() {
    let e = read_mat(&mat_file("T", &[5, 5], &[0.0; 25]))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("5x5") && e.contains("4x4xn") && e.contains("n x 7"),
        "{e}"
    );
}

/// Rows of 7 (x, y, z, qx, qy, qz, qw as ROS writes them, scalar last) read in the
/// order the column names give: the first row is Rz(90) about (1.5, -2, 300.25), the
/// second Rx(180) about (4, 5, 6). Without names, or with names that do not say where
/// each of the seven is, the file is refused with the reason.
#[test]
fn mat_rows_of_7_read_in_the_named_order() {
    use crate::tests::{RX180, RZ90, S};
    let rows = [
        [1.5, -2.0, 300.25, 0.0, 0.0, S, S],
        [4.0, 5.0, 6.0, 1.0, 0.0, 0.0, 0.0],
    ];
    let data: Vec<f64> = (0..7)
        .flat_map(|c| rows.iter().map(move |r| r[c]))
        .collect();
    let f = fixture("rows7.mat", &mat_file("P", &[2, 7], &data));
    let named = |names: &str| ReadOptions {
        columns: Some(names.split(',').map(str::to_string).collect()),
        ..ReadOptions::default()
    };
    let recs = all(&open(&f, &named("x,y,z,qx,qy,qz,qw")).unwrap()).unwrap();
    assert_eq!(recs.len(), 2);
    assert_pose(&recs[0], RZ90, [1.5, -2.0, 300.25]);
    assert_pose(&recs[1], RX180, [4.0, 5.0, 6.0]);

    let e = open(&f, &ReadOptions::default()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("{}: variable \"P\" holds 2 x 7 rows of position and quaternion, whose column order a MAT-file does not state: the quaternion order cannot be guessed (x,y,z,qw,qx,qy,qz is scalar first; x,y,z,qx,qy,qz,qw is scalar last), so the 7 columns need names", f.path)
    );
    for (names, problem) in [
        (
            "x,y,z,qx,qy,qz",
            "an n x 7 variable needs 7 names (x, y, z, qw, qx, qy, qz in its order), not 6",
        ),
        (
            "x,y,z,qx,qy,qz,w",
            "\"w\" is none of x, y, z, qw, qx, qy, qz",
        ),
        (
            "x,y,z,qx,qy,qz,stylus_qw",
            "\"stylus_qw\" is none of x, y, z, qw, qx, qy, qz",
        ),
        ("x,y,z,qx,qy,qx,qw", "\"qx\" is named twice"),
    ] {
        let e = open(&f, &named(names)).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("{}: the column names given do not fit: {problem}", f.path),
            "{names}"
        );
    }
}

/// An empty `0 x 4` variable (`zeros(0, 4)`) holds no stacked matrices: asked for by
/// name, it is refused as no pose layout, not read as a recording of no poses.
#[test]
fn mat_an_empty_variable_is_no_pose_layout() {
    let f = fixture("empty.mat", &mat_file("T", &[0, 4], &[]));
    let opts = ReadOptions {
        variable: Some("T".into()),
        ..ReadOptions::default()
    };
    let e = open(&f, &opts).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("{}: variable \"T\" holds no poses: a 0x4 variable is not a pose layout (4x4xn, 3x4xn, 4n x 4, 3n x 4, n x 16 or n x 7); variables in the file: T (0x4)", f.path)
    );
}

/// A variable saved with `-v7` (a miCOMPRESSED element) reads as the same variable
/// uncompressed; a top-level element that is neither miMATRIX nor miCOMPRESSED (here
/// miINT8, type 1) is refused, naming the element, its byte and its type.
#[test]
fn mat_compressed_variables_read_and_other_elements_are_refused() {
    let data = pages();
    let mut bytes = mat_header();
    bytes.extend_from_slice(&compressed(&matrix_element("T", &[4, 4, 3], &data)));
    let (_, recs) = read_mat(&bytes).unwrap();
    check(&recs);

    let mut bytes = mat_header();
    element(&mut bytes, 1, b"not a variable");
    bytes.extend_from_slice(&matrix_element("T", &[4, 4, 3], &data));
    let f = fixture("int8.mat", &bytes);
    let e = open(&f, &ReadOptions::default()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("{}: data element 1 (at byte 128) is of type 1, not a variable (miMATRIX 14 or miCOMPRESSED 15)", f.path)
    );
}

/// A variable named in the options is the one read from a MAT-file; naming a variable
/// for a format without variables (a table) is refused, naming the format.
#[test]
fn a_variable_is_chosen_in_a_mat_file_and_refused_elsewhere() {
    let data = pages();
    let opts = ReadOptions {
        variable: Some("T".into()),
        ..ReadOptions::default()
    };
    let f = fixture("named.mat", &mat_file("T", &[4, 4, 3], &data));
    check(&all(&open(&f, &opts).unwrap()).unwrap());

    let f = fixture("t.csv", b"x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\n");
    let e = open(&f, &opts).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: variables apply to MAT-files; this file is read as table",
            f.path
        )
    );
}
