//! The `matrix-dir` reader: a directory of 4x4 matrix text files, in name order.

use super::*;

#[test]
fn matrix_directory_in_name_order() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: String| std::fs::write(dir.path().join(name), text).unwrap();
    let rows = |r: [f64; 9], t: [f64; 3]| {
        let v: Vec<String> = m16(r, t).split(' ').map(str::to_string).collect();
        v.chunks(4).map(|c| c.join(" ") + "\n").collect::<String>()
    };
    write("002.txt", rows(RX180, [4.0, 5.0, 6.0]));
    write("001.txt", rows(RZ90, [1.0, 2.0, 3.0]));
    write(".hidden", "junk".into());
    write("README.md", "not a matrix".into());
    let p = dir.path().to_str().unwrap();
    let rec = Recording::open(p, &opts()).unwrap();
    assert_eq!(rec.info().format, Format::MATRIX_DIR);
    let r: Vec<PoseRecord> = rec.records().unwrap().map(Result::unwrap).collect();
    assert_eq!(r.len(), 2);
    assert_pose(&r[0], RZ90, [1.0, 2.0, 3.0]);
    assert_pose(&r[1], RX180, [4.0, 5.0, 6.0]);
    let parts = rec.chunks(2).unwrap();
    assert_eq!(parts.len(), 2);
    let second: Vec<PoseRecord> = parts
        .into_iter()
        .nth(1)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!((second[0].index, second[0].line), (0, 2));

    write("003.txt", "1 0 0\n0 1 0\n".into());
    let e = Recording::open(p, &opts())
        .unwrap()
        .records()
        .unwrap()
        .find_map(Result::err)
        .unwrap();
    assert!(
        matches!(&e, ReadError::Parse { file, line: 3, problem } if file.ends_with("/003.txt") && problem.contains("6 numbers")),
        "{e:?}"
    );
}

/// A file in a matrix directory too large to be one matrix (over 1 MiB) is refused as
/// that file's record, the second here (a sparse file: no data is written).
#[test]
fn matrix_directory_names_the_file_too_large() {
    let dir = tempfile::tempdir().unwrap();
    let rows = |r: [f64; 9], t: [f64; 3]| {
        let v: Vec<String> = m16(r, t).split(' ').map(str::to_string).collect();
        v.chunks(4).map(|c| c.join(" ") + "\n").collect::<String>()
    };
    std::fs::write(dir.path().join("001.txt"), rows(RZ90, [1.0, 2.0, 3.0])).unwrap();
    let big = std::fs::File::create(dir.path().join("002.txt")).unwrap();
    big.set_len((1 << 20) + 1).unwrap();
    drop(big);
    let p = dir.path().to_str().unwrap();
    let e = Recording::open(p, &opts())
        .unwrap()
        .records()
        .unwrap()
        .find_map(Result::err)
        .unwrap();
    assert!(
        matches!(&e, ReadError::Parse { file, line: 2, problem } if file.ends_with("/002.txt") && problem.contains("too large")),
        "{e:?}"
    );
}

/// The last file of a matrix directory, cut short (no end of line) while being written,
/// is a record skipped in its place; the same damage in a middle file is an error naming
/// that file.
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
    // Its place is the third file's: index 2, line (file number) 3.
    assert_eq!((recs[2].index, recs[2].line), (2, 3));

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
