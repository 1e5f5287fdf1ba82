//! The `table` reader: delimited text tables with a header or named columns, headerless
//! matrix rows, statuses, broken rows, and splitting a table into parts.

use super::*;

#[test]
fn simulate_output_reads_with_time() {
    let text =
        format!("time,x,y,z,qw,qx,qy,qz\n0.00,1.5,2.5,3.5,{S},0,0,{S}\n0.01,-1,-2,-3,0,1,0,0\n");
    let f = fixture("sim.csv", text.as_bytes());
    let rec = open(&f, &opts()).unwrap();
    assert_eq!(rec.info().format, Format::TABLE);
    assert_eq!(rec.info().units, None);
    assert!(rec.info().has_time);
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 2);
    assert_eq!((r[0].index, r[0].line, r[0].time), (0, 2, Some(0.0)));
    assert_eq!((r[1].index, r[1].line, r[1].time), (1, 3, Some(0.01)));
    assert_pose(&r[0], RZ90, [1.5, 2.5, 3.5]);
    assert_pose(&r[1], RX180, [-1.0, -2.0, -3.0]);
    assert!(r[0].reference.is_none());
}

#[test]
fn quaternion_order_comes_from_names() {
    // Scalar-last with aliases, columns shuffled, tab separated.
    let text = format!("Pos_X\tqx\tqy\tqz\tq_w\tPos_Y\tPos_Z\n10\t0\t0\t{S}\t{S}\t20\t30\n");
    let f = fixture("t.tsv", text.as_bytes());
    let r = all(&open(&f, &opts()).unwrap()).unwrap();
    assert_pose(&r[0], RZ90, [10.0, 20.0, 30.0]);
}

#[test]
fn real_file_quirks_all_read() {
    // BOM, CRLF, comments, blank lines, multi-space separation, scientific notation
    // with three-digit exponents, trailing separators.
    let text = "\u{feff}# exported by some tracker\r\n\r\n  tx   ty   tz   q0   q1   q2   q3  \r\n\
                # a comment between rows\r\n\
                1.000e+001  2.0e+000\t 3.000e-001  0.000e+000 1.000e+000 0.0 0.0   \r\n\
                \r\n\
                1.149e-001 0 0 1 0 0 0\r\n";
    let f = fixture("quirks.txt", text.as_bytes());
    let r = all(&open(&f, &opts()).unwrap()).unwrap();
    assert_eq!(r.len(), 2);
    assert_eq!(r[0].line, 5);
    assert_eq!(r[1].line, 7);
    assert_pose(&r[0], RX180, [10.0, 2.0, 0.3]);
    assert_pose(&r[1], I3, [0.1149, 0.0, 0.0]);

    let text = "x;y;z;qw;qx;qy;qz;\n1,5;2;3;1;0;0;0;\n";
    let f = fixture("semi.csv", text.as_bytes());
    let r = all(&open(&f, &opts()).unwrap()).unwrap();
    assert_pose(&r[0], I3, [1.5, 2.0, 3.0]);

    // Decimal-comma cells of any length are numbers: 1,25 padded with zeros to 63, 64,
    // 65 and 200 characters (a fixed-size buffer once refused the longer ones).
    for len in [63, 64, 65, 200] {
        let cell = format!("1,25{}", "0".repeat(len - 4));
        assert_eq!(cell.len(), len);
        let text = format!("x;y;z;qw;qx;qy;qz\n{cell};2;3;1;0;0;0\n");
        let f = fixture("semi_long.csv", text.as_bytes());
        let r = all(&open(&f, &opts()).unwrap()).unwrap();
        assert_pose(&r[0], I3, [1.25, 2.0, 3.0]);
    }

    let text = "x, y, z, qw, qx, qy, qz,\n 1, 2, 3, 1, 0, 0, 0,\n";
    let f = fixture("trailing.csv", text.as_bytes());
    let r = all(&open(&f, &opts()).unwrap()).unwrap();
    assert_pose(&r[0], I3, [1.0, 2.0, 3.0]);
}

#[test]
fn matrix_columns_and_headerless_matrices() {
    let rows = |n: usize| {
        let mut m = vec![];
        for r in 0..3 {
            m.extend_from_slice(&RZ90[3 * r..3 * r + 3]);
            m.push([5.0, 6.0, 7.0][r]);
        }
        if n == 16 {
            m.extend_from_slice(&[0.0, 0.0, 0.0, 1.0]);
        }
        m.iter().map(|v| v.to_string()).collect::<Vec<_>>()
    };
    // Header m00..m23 in a scrambled order.
    let names: Vec<String> = (0..3)
        .flat_map(|r| (0..4).map(move |c| format!("M{r}{c}")))
        .collect();
    let vals = rows(12);
    let order: Vec<usize> = (0..12).rev().collect();
    let text = format!(
        "index,{}\n0,{}\n",
        order
            .iter()
            .map(|&i| names[i].clone())
            .collect::<Vec<_>>()
            .join(","),
        order
            .iter()
            .map(|&i| vals[i].clone())
            .collect::<Vec<_>>()
            .join(",")
    );
    let f = fixture("m.csv", text.as_bytes());
    let r = all(&open(&f, &opts()).unwrap()).unwrap();
    assert_pose(&r[0], RZ90, [5.0, 6.0, 7.0]);

    for n in [12, 16] {
        let line = rows(n).join(" ");
        let text = format!("{line}\n{line}\n");
        let f = fixture("m.txt", text.as_bytes());
        let rec = open(&f, &opts()).unwrap();
        let r = all(&rec).unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].line, 1);
        assert_pose(&r[1], RZ90, [5.0, 6.0, 7.0]);
    }
}

#[test]
fn headerless_seven_columns_explain_both_orders() {
    let f = fixture("seven.txt", b"1 2 3 1 0 0 0\n");
    let e = open(&f, &opts()).unwrap_err();
    assert!(
        matches!(&e, ReadError::NeedColumnNames { file, line: 1, numbers: 7 } if *file == f.path),
        "{e:?}"
    );
    let shown = e.to_string();
    assert!(shown.contains("x,y,z,qw,qx,qy,qz"), "{e}");
    assert!(shown.contains("x,y,z,qx,qy,qz,qw"), "{e}");

    // With --columns both orders read, and differ as they should.
    let text = format!("1 2 3 {S} 0 0 {S}\n");
    let f = fixture("seven.txt", text.as_bytes());
    let r = all(&open(&f, &cols("x,y,z,qw,qx,qy,qz")).unwrap()).unwrap();
    assert_pose(&r[0], RZ90, [1.0, 2.0, 3.0]);
    let text = "1 2 3 1 0 0 0\n";
    let f = fixture("seven.txt", text.as_bytes());
    let r = all(&open(&f, &cols("x,y,z,qx,qy,qz,qw")).unwrap()).unwrap();
    assert_pose(&r[0], RX180, [1.0, 2.0, 3.0]);
}

#[test]
fn columns_replace_a_header_line() {
    let f = fixture("h.csv", b"a,b,c,d,e,f,g\n1,2,3,0,0,0,1\n");
    let r = all(&open(&f, &cols("x,y,z,qx,qy,qz,qw")).unwrap()).unwrap();
    assert_eq!(r.len(), 1);
    assert_eq!(r[0].line, 2);
    assert_pose(&r[0], I3, [1.0, 2.0, 3.0]);
}

#[test]
fn comment_header_as_tum_writes_it() {
    let f = fixture(
        "traj.txt",
        b"# timestamp tx ty tz qx qy qz qw\n0.5 1 2 3 1 0 0 0\n",
    );
    let rec = open(&f, &opts()).unwrap();
    assert!(rec.info().has_time);
    let r = all(&rec).unwrap();
    assert_eq!(r[0].time, Some(0.5));
    assert_pose(&r[0], RX180, [1.0, 2.0, 3.0]);
}

#[test]
fn status_rows_are_skipped_with_the_value() {
    let text = "x,y,z,qw,qx,qy,qz,Status\n1,2,3,1,0,0,0,OK\n1,2,3,1,0,0,0,MISSING\n1,2,3,1,0,0,0,valid\n4,5,6,1,0,0,0,0\n1,2,3,1,0,0,0,TRUE\n,,,,,,,1\n";
    let f = fixture("s.csv", text.as_bytes());
    let r = all(&open(&f, &opts()).unwrap()).unwrap();
    assert_eq!(r.len(), 6);
    let ok: Vec<bool> = r.iter().map(|r| r.pose.is_ok()).collect();
    assert_eq!(ok, [true, false, true, false, true, false]);
    assert_eq!(skip(&r[1]), "status \"MISSING\"");
    assert_eq!(skip(&r[3]), "status \"0\"");
    assert_eq!(skip(&r[5]), "occluded (empty cells)");
    assert_eq!(
        r.iter().map(|r| r.index).collect::<Vec<_>>(),
        [0, 1, 2, 3, 4, 5]
    );
}

#[test]
fn broken_tables_name_file_line_and_problem() {
    let cases: &[(&str, Option<usize>, &[&str])] = &[
        (
            "x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\n1,2,3,1,0\n",
            Some(3),
            &["field", "truncated"],
        ),
        (
            "x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\n1,2,abc,1,0,0,0\n",
            Some(3),
            &["\"abc\"", "column 3 (\"z\")", "not a number"],
        ),
        (
            "x,y,z,qw,qx,qy,qz\n1,2,3,0.9,0,0,0\n",
            Some(2),
            &["quaternion norm is 0.900000"],
        ),
        (
            "x,y,z,qw,qx,qy,qz\n1,2,3,nan,0,0,0\n",
            Some(2),
            &["not a finite number"],
        ),
        ("x,y,z,qx,qy,qz\n1,2,3,0,0,0\n", Some(1), &["qw", "Euler"]),
        (
            "x,y,qw,qx,qy,qz\n1,2,1,0,0,0\n",
            Some(1),
            &["position column(s) z"],
        ),
        (
            "m00,m01,m02,m03,m10,m11,m12,m13,m20,m21,m22,m23\n2,0,0,0,0,2,0,0,0,0,2,0\n",
            Some(2),
            &["not orthonormal"],
        ),
        (
            "m00,m01,m02,m03,m10,m11,m12,m13,m20,m21,m22,m23\n1,0,0,0,0,1,0,0,0,0,-1,0\n",
            Some(2),
            &["reflection"],
        ),
        (
            "x,y,z,qw,qx,qy,qz\n1,2,3,1,,0,0\n",
            Some(2),
            &["empty cell", "qx"],
        ),
        ("", None, &["empty"]),
        ("# only a comment\n", None, &["empty"]),
        ("1 2 3 4 5\n", Some(1), &["5 numbers", "need names"]),
        (
            "0.5 1 2 3 1 0 0 0\n",
            Some(1),
            &["8 numbers per row and no header: the columns need names (time,x,y,z then the quaternion; its order is taken from names, never guessed)"],
        ),
        ("time 1 2 3 4 5 6 7\n", Some(1), &["does not name a pose"]),
        ("x,x,y,z,qw,qx,qy,qz\n", Some(1), &["both name x"]),
    ];
    for (text, line, words) in cases {
        let f = fixture("bad.csv", text.as_bytes());
        let e = match open(&f, &opts()) {
            Err(e) => e,
            Ok(rec) => all(&rec).expect_err(text),
        };
        assert_eq!(e.file(), f.path, "{text}");
        assert_eq!(e.line(), *line, "{text}: {e}");
        let shown = e.to_string();
        for w in *words {
            assert!(shown.contains(w), "{text:?}: message {shown:?} lacks {w:?}");
        }
        // Display puts file and line first, as compilers do, and names no option flag.
        let place = match line {
            Some(l) => format!("{}:{l}: ", f.path),
            None => format!("{}: ", f.path),
        };
        assert!(shown.starts_with(&place), "{shown}");
        assert!(!shown.contains("--"), "{shown}");
    }
}

/// A table's tool errors name the line of its header, here the third (after a comment
/// and a blank line), as the line the tools are read from.
#[test]
fn tool_errors_name_the_header_line() {
    let text = "# two tools\n\n\
                Stylus_x,Stylus_y,Stylus_z,Stylus_qw,Stylus_qx,Stylus_qy,Stylus_qz,\
                Ref_x,Ref_y,Ref_z,Ref_qw,Ref_qx,Ref_qy,Ref_qz\n\
                1,2,3,1,0,0,0,4,5,6,1,0,0,0\n";
    let f = fixture("two.csv", text.as_bytes());
    let e = open(&f, &opts()).unwrap_err();
    assert_eq!(e.line(), Some(3), "{e}");
    let e = open(
        &f,
        &ReadOptions {
            tool: Some("Probe".into()),
            ..opts()
        },
    )
    .unwrap_err();
    assert_eq!(e.line(), Some(3), "{e}");
    assert!(e.to_string().starts_with(&format!("{}:3: ", f.path)), "{e}");
}

/// Named columns over a headerless file with decimal commas (`;`-separated): the first
/// line is data, not a header, and each value reads with its comma as the point.
#[test]
fn named_columns_over_decimal_commas_keep_the_first_row() {
    let text = "1,5;2;3;1;0;0;0\n-4,25;5;6;0;1;0;0\n";
    let f = fixture("comma.csv", text.as_bytes());
    let r = all(&open(&f, &cols("x,y,z,qw,qx,qy,qz")).unwrap()).unwrap();
    assert_eq!(r.len(), 2);
    assert_pose(&r[0], I3, [1.5, 2.0, 3.0]);
    assert_pose(&r[1], RX180, [-4.25, 5.0, 6.0]);
}

/// A byte that is no digit right after a number's digits makes the cell no number, even
/// where it has the high bit set: here a Latin-1 degree sign (B0) after `3`, with enough
/// of the row after it for the eight-bytes-at-a-time digit scan.
#[test]
fn a_latin1_degree_sign_after_digits_is_not_a_number() {
    let f = fixture("deg.csv", b"x,y,z,qw,qx,qy,qz\n1,2,3\xb0,1,0,0,0\n");
    let e = all(&open(&f, &opts()).unwrap()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}:2: \"3\u{fffd}\" in column 3 (\"z\") is not a number",
            f.path
        )
    );
}

#[test]
fn reading_stops_at_the_first_error() {
    let f = fixture(
        "e.csv",
        b"x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\nbad\n1,2,3,1,0,0,0\n",
    );
    let items: Vec<_> = open(&f, &opts()).unwrap().records().unwrap().collect();
    assert_eq!(items.len(), 2);
    assert!(items[0].is_ok() && items[1].is_err());
}

/// A big table split in parts gives the same records as one pass, with part-relative
/// indices and absolute lines.
#[test]
fn chunks_concatenate_to_records() {
    let mut text = String::from("# header comment\ntime,x,y,z,qw,qx,qy,qz,status\n");
    let n = 20_000;
    for i in 0..n {
        let a = i as f64 * 0.001;
        let (s, c) = (a.sin(), a.cos());
        let status = if i % 97 == 0 { "INVALID" } else { "OK" };
        text.push_str(&format!(
            "{a},{i},{},{},{c},0,{s},0,{status}\n",
            2 * i,
            -(i as i64)
        ));
        if i % 1000 == 0 {
            text.push_str("# comment\n\n");
        }
    }
    let f = fixture("big.csv", text.as_bytes());
    let rec = open(&f, &opts()).unwrap();
    let whole = all(&rec).unwrap();
    assert_eq!(whole.len(), n);
    for parts in [1, 2, 3, 7] {
        let chunks = rec.chunks(parts).unwrap();
        if parts > 1 {
            assert_eq!(chunks.len(), parts, "the file is large enough to split");
        }
        let mut joined = Vec::new();
        for (part, c) in chunks.into_iter().enumerate() {
            let offset = joined.len();
            for (k, r) in c.enumerate() {
                let mut r = r.unwrap();
                assert_eq!(r.index, k);
                r.index += offset;
                if part > 0 {
                    // Lines of later parts count from the part's start (documented).
                    r.line = whole[r.index].line;
                }
                joined.push(r);
            }
        }
        assert_eq!(joined, whole, "{parts} parts");
    }
    // Asking again (second pass) gives the same split.
    assert_eq!(rec.chunks(2).unwrap().len(), 2);
}

/// An error in a later part still names its absolute line, counted on the error path.
#[test]
fn errors_in_later_chunks_name_the_absolute_line() {
    let mut text = String::from("# header comment\nx,y,z,qw,qx,qy,qz\n");
    let n = 30_000;
    let bad = 27_000;
    for i in 0..n {
        if i == bad {
            text.push_str("1,2,oops,1,0,0,0\n");
        } else {
            text.push_str(&format!("{i},2,3,1,0,0,0\n"));
        }
        if i % 500 == 0 {
            text.push_str("\n# every now and then a comment\n");
        }
    }
    let f = fixture("late_error.csv", text.as_bytes());
    let rec = open(&f, &opts()).unwrap();
    let sequential = all(&rec).unwrap_err();
    let chunks = rec.chunks(3).unwrap();
    assert_eq!(chunks.len(), 3);
    let errors: Vec<ReadError> = chunks
        .into_iter()
        .flatten()
        .filter_map(|r| r.err())
        .collect();
    assert_eq!(errors.len(), 1);
    assert_eq!(errors[0], sequential);
    let expect = text.lines().position(|l| l.contains("oops")).unwrap() + 1;
    assert_eq!(errors[0].line(), Some(expect));
}

#[test]
fn table_with_prefixed_reference_columns() {
    let text = format!(
        "time,stylus_x,stylus_y,stylus_z,stylus_qw,stylus_qx,stylus_qy,stylus_qz,stylus_status,ref_x,ref_y,ref_z,ref_qw,ref_qx,ref_qy,ref_qz,ref_status\n\
         0.0,10.5,-3,-1500,{S},0,0,{S},OK,0,0,-1000,0,1,0,0,OK\n\
         0.1,10.5,-3,-1500,{S},0,0,{S},OK,0,0,-1000,0,1,0,0,MISSING\n"
    );
    let f = fixture("two.csv", text.as_bytes());
    let rec = open(&f, &with_ref(None, "ref")).unwrap();
    let r = all(&rec).unwrap();
    assert_relative(&r[0]);
    assert_eq!(skip(&r[1]), "reference: status \"MISSING\"");
    let (role, wanted, present) = not_found(open(&f, &with_ref(None, "phantom")).unwrap_err());
    assert_eq!((role, wanted.as_str()), (ToolRole::Reference, "phantom"));
    assert_eq!(present, ["ref", "stylus"]);
}

#[test]
fn units_are_read_from_column_names() {
    let rows = format!("0,10.5,-3,-1500,{S},0,0,{S}\n");
    for (header, units) in [
        ("time,tx_mm,ty_mm,tz_mm,qw,qx,qy,qz", Some("mm")),
        ("time,X (mm),Y (mm),Z (mm),qw,qx,qy,qz", Some("mm")),
        ("time,x [m],y [m],z [m],qw,qx,qy,qz", Some("m")),
        ("time,pos_x_m,pos_y_m,pos_z_m,qw,qx,qy,qz", Some("m")),
        ("time_ms,pos_x_cm,pos_y_cm,pos_z_cm,q0,qx,qy,qz", Some("cm")),
        ("time,x,y,z,qw,qx,qy,qz", None),
    ] {
        let f = fixture("u.csv", format!("{header}\n{rows}").as_bytes());
        let rec = open(&f, &ReadOptions::default()).unwrap_or_else(|e| panic!("{header}: {e}"));
        assert_eq!(rec.info().units.as_deref(), units, "{header}");
        let r = all(&rec).unwrap();
        assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    }
    let f = fixture(
        "ms.csv",
        format!("time_ms,x_mm,y_mm,z_mm,qw,qx,qy,qz\n1500,10.5,-3,-1500,{S},0,0,{S}\n").as_bytes(),
    );
    assert_eq!(
        all(&open(&f, &ReadOptions::default()).unwrap()).unwrap()[0].time,
        Some(1.5)
    );
    // `m` is metres, not a time unit: `time_m` (minutes, perhaps) is not read as a time
    // in seconds, and the row has none.
    let f = fixture(
        "minutes.csv",
        format!("time_m,x,y,z,qw,qx,qy,qz\n{rows}").as_bytes(),
    );
    let rec = open(&f, &ReadOptions::default()).unwrap();
    assert!(!rec.info().has_time);
    let r = all(&rec).unwrap();
    assert_eq!(r[0].time, None);
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    let f = fixture(
        "mixed.csv",
        format!("x_mm,y_m,z_mm,qw,qx,qy,qz\n{rows}").as_bytes(),
    );
    let e = open(&f, &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Header { line: Some(1), problem, .. } if problem.contains("y_m") && problem.contains("different units")),
        "{e:?}"
    );
    // Stylus in mm, reference in m: refused, never composed.
    let f = fixture(
        "two.csv",
        format!("stylus_x_mm,stylus_y_mm,stylus_z_mm,stylus_qw,stylus_qx,stylus_qy,stylus_qz,ref_x_m,ref_y_m,ref_z_m,ref_qw,ref_qx,ref_qy,ref_qz\n10.5,-3,-1500,{S},0,0,{S},0,0,-1,0,1,0,0\n").as_bytes(),
    );
    let opts = ReadOptions {
        tool: Some("stylus".into()),
        reference: Some("ref".into()),
        ..ReadOptions::default()
    };
    let e = open(&f, &opts).unwrap_err();
    assert!(e.to_string().contains("mm and the reference's in m"), "{e}");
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

/// A table split in two parts where the middle of the file is a comment line longer
/// than the 1 MiB block the split point is searched with: the parts still meet at a
/// line boundary, so together they hold every record once, with the values written.
#[test]
fn a_split_at_a_comment_longer_than_a_block_keeps_every_record() {
    const MIB: usize = 1 << 20;
    let mut text = String::from("x,y,z,qw,qx,qy,qz\n");
    let data_start = text.len();
    let mut n = 0usize;
    let mut push_rows = |text: &mut String, bytes: usize| {
        let end = text.len() + bytes;
        while text.len() < end {
            text.push_str(&format!("{n:07},2,3,1,0,0,0\n"));
            n += 1;
        }
    };
    // 1.5 MiB of rows, a 1.5 MiB comment, 0.5 MiB of rows: the middle of the data (where
    // a two-part split looks for a line end) is a quarter of the way into the comment,
    // more than a block before its end.
    push_rows(&mut text, 3 * MIB / 2);
    let comment_start = text.len() - data_start;
    text.push('#');
    text.push_str(&"c".repeat(3 * MIB / 2 + 7));
    text.push('\n');
    let comment_end = text.len() - data_start;
    push_rows(&mut text, MIB / 2);
    let middle = (text.len() - data_start) / 2;
    assert!(middle > comment_start && comment_end - middle > MIB + MIB / 8);

    let f = fixture("long_comment.csv", text.as_bytes());
    let rec = open(&f, &ReadOptions::default()).unwrap();
    let chunks = rec.chunks(2).unwrap();
    assert_eq!(chunks.len(), 2);
    let mut xs = Vec::new();
    for c in chunks {
        for r in c {
            let r = r.unwrap();
            let p = r.pose.as_ref().unwrap_or_else(|s| panic!("skipped: {s}"));
            let m = p.to_row_major_4x4();
            assert_eq!([m[7], m[11]], [2.0, 3.0]);
            xs.push(m[3]);
        }
    }
    assert_eq!(xs, (0..n).map(|i| i as f64).collect::<Vec<_>>());
}
