//! Edges of the readers and the calibration files that the format tests pass by: MAT
//! files written here from the MAT-file specification (not by the crate that reads
//! them), cut and damaged matrix directories, quoted tables, a reflection in a stored
//! transform, and the words that name a format or a layout.

use crate::tests::{all, assert_pose, fixture, open, skip, I3};
use crate::*;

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

/// A level-5 MAT-file with one real double variable (column-major data), as the
/// MAT-File Format document lays it out: a 128-byte header (text, subsystem offset,
/// version 0x0100, "IM"), then a miMATRIX element holding array flags (mxDOUBLE_CLASS),
/// dimensions, name and the real part (miDOUBLE), each sub-element padded to 8 bytes.
fn mat_file(name: &str, dims: &[usize], column_major: &[f64]) -> Vec<u8> {
    fn element(out: &mut Vec<u8>, kind: u32, data: &[u8]) {
        out.extend_from_slice(&kind.to_le_bytes());
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(data);
        while !out.len().is_multiple_of(8) {
            out.push(0);
        }
    }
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
    let mut out = vec![b' '; 116];
    out[..24].copy_from_slice(b"MATLAB 5.0 MAT-file test");
    out.extend_from_slice(&[0; 8]);
    out.extend_from_slice(&0x0100u16.to_le_bytes());
    out.extend_from_slice(b"IM");
    out.extend_from_slice(&14u32.to_le_bytes());
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

fn poses() -> Vec<[[f64; 4]; 4]> {
    vec![
        m44(R, [1.5, -2.0, 300.25]),
        m44(I3, [4.0, 5.0, 6.0]),
        m44(R, [-7.0, 8.5, -9.0]),
    ]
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
    let mut data = Vec::new();
    for m in poses() {
        for c in 0..4 {
            for row in &m {
                data.push(row[c]);
            }
        }
    }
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

#[test]
fn a_cut_last_matrix_file_is_left_out_and_a_damaged_middle_one_is_an_error() {
    let text = |m: [[f64; 4]; 4]| -> String {
        m.iter()
            .map(|r| format!("{} {} {} {}\n", r[0], r[1], r[2], r[3]))
            .collect()
    };
    let p = poses();
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, s: &str| std::fs::write(dir.path().join(name), s).unwrap();
    write("001.txt", &text(p[0]));
    write("002.txt", &text(p[1]));
    let cut = text(p[2]);
    write("003.txt", &cut[..cut.len() / 2]);
    let path = dir.path().to_str().unwrap();
    let rec = Recording::open(path, &ReadOptions::default()).unwrap();
    let recs: Vec<PoseRecord> = rec.records().unwrap().map(Result::unwrap).collect();
    assert_eq!(recs.len(), 3);
    assert_pose(&recs[0], R, [1.5, -2.0, 300.25]);
    assert_pose(&recs[1], I3, [4.0, 5.0, 6.0]);
    assert!(skip(&recs[2]).contains("cut"), "{}", skip(&recs[2]));

    // The same damage in a file that is not the last is an error naming the file.
    write("004.txt", &text(p[0]));
    let rec = Recording::open(path, &ReadOptions::default()).unwrap();
    let e = rec
        .records()
        .unwrap()
        .find_map(Result::err)
        .expect("a damaged middle file is an error");
    assert!(e.to_string().contains("003.txt"), "{e}");
}

#[test]
fn quoted_csv_cells_and_headers_read() {
    let text = "\"time\",\"x\",\"y\",\"z\",\"qw\",\"qx\",\"qy\",\"qz\"\n\
                \"0.5\",\"1.5\",\"-2\",\"300.25\",\"1\",\"0\",\"0\",\"0\"\n\
                \"0.6\",\"4\",\"5\",\"6\",\"0.7071067811865476\",\"0\",\"0\",\"0.7071067811865476\"\n";
    let f = fixture("quoted.csv", text.as_bytes());
    let recs = all(&open(&f, &ReadOptions::default()).unwrap()).unwrap();
    assert_eq!(recs.len(), 2);
    assert_pose(&recs[0], I3, [1.5, -2.0, 300.25]);
    assert_pose(&recs[1], crate::tests::RZ90, [4.0, 5.0, 6.0]);
    assert_eq!(recs[1].time, Some(0.6));
}

/// A header with position and most quaternion columns and one stray matrix name is a
/// quaternion table missing `qz`, not an incomplete matrix.
#[test]
fn a_partial_quaternion_header_names_the_missing_quaternion_column() {
    let f = fixture("partial.csv", b"x,y,z,qw,qx,qy,m00\n1,2,3,1,0,0,0\n");
    let e = open(&f, &ReadOptions::default())
        .and_then(|r| all(&r))
        .unwrap_err()
        .to_string();
    assert!(e.contains("qz"), "{e}");
    assert!(!e.contains("matrix columns are incomplete"), "{e}");
}

#[test]
fn a_reflection_is_not_a_stored_transform() {
    let mut m = m44(I3, [1.0, 2.0, 150.0]);
    m[2][2] = -1.0;
    let txt: String = m
        .iter()
        .map(|r| format!("{} {} {} {}\n", r[0], r[1], r[2], r[3]))
        .collect();
    let Err(e) = export::read_matrix_txt(&txt) else {
        panic!("a reflection is refused");
    };
    assert!(e.contains("reflection"), "{e}");
    // A generic rotation with one axis reversed is a reflection too.
    let mut g = m44(R, [1.0, 2.0, 150.0]);
    for row in g.iter_mut().take(3) {
        row[0] = -row[0];
    }
    let txt: String = g
        .iter()
        .map(|r| format!("{} {} {} {}\n", r[0], r[1], r[2], r[3]))
        .collect();
    let Err(e) = export::read_matrix_txt(&txt) else {
        panic!("a generic reflection is refused");
    };
    assert!(e.contains("reflection"), "{e}");
    // The same with a proper rotation reads.
    m[2][2] = 1.0;
    let txt: String = m
        .iter()
        .map(|r| format!("{} {} {} {}\n", r[0], r[1], r[2], r[3]))
        .collect();
    assert!(export::read_matrix_txt(&txt).is_ok());
}

#[test]
fn output_format_aliases() {
    use export::OutFormat;
    for (alias, f) in [
        ("xml", OutFormat::PlusXml),
        ("plus", OutFormat::PlusXml),
        ("itk", OutFormat::ItkTfm),
        ("slicer", OutFormat::ItkTfm),
        ("matrix", OutFormat::MatrixTxt),
    ] {
        assert_eq!(alias.parse::<OutFormat>().ok(), Some(f), "{alias}");
    }
}

#[test]
fn stored_matrices_keep_their_numbers_and_nan_is_null() {
    let m = nalgebra::Matrix3::new(1.0, 2.0, 3.0, 4.0, f64::NAN, 6.0, 7.0, 8.0, 9.0);
    assert_eq!(
        calfile::matrix_json(&m),
        [
            [Some(1.0), Some(2.0), Some(3.0)],
            [Some(4.0), None, Some(6.0)],
            [Some(7.0), Some(8.0), Some(9.0)]
        ]
    );
}

#[test]
fn every_format_has_a_description_of_its_own() {
    let mut seen = std::collections::HashSet::new();
    for f in Format::ALL {
        let d = f.description();
        assert!(d.len() > 20, "{}: {d:?}", f.name());
        assert!(seen.insert(d), "{} shares its description", f.name());
    }
    assert!(Format::ROS.description().contains("rostopic"));
}
