//! The contract every registered format keeps, tested once for all of them: the same
//! two poses, written by hand in each format's own syntax, are recognised as that
//! format, read back as written, read the same when the format is named, and split into
//! parts that concatenate to the whole. A format added to the registry without a sample here
//! fails the test by name.

use super::*;

/// The two poses of every sample: Rz(90) at (10.5, -3, -1500), and Rx(180) at (1, 2, 3).
const POSES: [([f64; 9], [f64; 3]); 2] = [(RZ90, [10.5, -3.0, -1500.0]), (RX180, [1.0, 2.0, 3.0])];

/// `[w, x, y, z]` of [`POSES`]' rotations, by hand (see `tests.rs`).
const QUATERNIONS: [[f64; 4]; 2] = [[S, 0.0, 0.0, S], [0.0, 1.0, 0.0, 0.0]];

/// A pose as 16 row-major numbers.
fn row_major(r: [f64; 9], t: [f64; 3]) -> [f64; 16] {
    [
        r[0], r[1], r[2], t[0], r[3], r[4], r[5], t[1], r[6], r[7], r[8], t[2], 0.0, 0.0, 0.0, 1.0,
    ]
}

/// `n` numbers joined by `sep`.
fn joined(v: &[f64], sep: &str) -> String {
    v.iter().map(f64::to_string).collect::<Vec<_>>().join(sep)
}

/// A fixture directory of one 4x4 text matrix per pose, in name order.
fn matrix_dir() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    for (i, (r, t)) in POSES.iter().enumerate() {
        let m = row_major(*r, *t);
        let text: String = m.chunks(4).map(|row| joined(row, " ") + "\n").collect();
        std::fs::write(dir.path().join(format!("pose_{i:03}.txt")), text).unwrap();
    }
    Fixture {
        path: dir.path().to_string_lossy().into_owned(),
        _dir: dir,
    }
}

/// A level-5 MAT-file with one `4 x 4 x 2` double variable `poses`, written from the
/// MAT-file specification: the 128-byte header, then a miMATRIX element holding the
/// array flags, the dimensions, the name and the column-major data.
fn mat() -> Vec<u8> {
    fn element(out: &mut Vec<u8>, kind: u32, data: &[u8]) {
        out.extend_from_slice(&kind.to_le_bytes());
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(data);
        out.resize(out.len().next_multiple_of(8), 0);
    }
    let mut data = Vec::new();
    for (r, t) in POSES {
        let m = row_major(r, t);
        for c in 0..4 {
            for row in 0..4 {
                data.extend_from_slice(&m[4 * row + c].to_le_bytes());
            }
        }
    }
    let mut body = Vec::new();
    // Array flags: class 6 (mxDOUBLE_CLASS), no flags.
    element(&mut body, 6, &[6, 0, 0, 0, 0, 0, 0, 0]);
    let dims: Vec<u8> = [4i32, 4, 2].iter().flat_map(|d| d.to_le_bytes()).collect();
    element(&mut body, 5, &dims);
    element(&mut body, 1, b"poses");
    element(&mut body, 9, &data);
    let mut out = vec![b' '; 116];
    out[..24].copy_from_slice(b"MATLAB 5.0 MAT-file test");
    out.extend_from_slice(&[0; 8]);
    out.extend_from_slice(&0x0100u16.to_le_bytes());
    out.extend_from_slice(b"IM");
    element(&mut out, 14, &body);
    out
}

/// The sample of `format`: the file (or directory) holding [`POSES`] in its syntax.
fn sample(format: Format) -> Fixture {
    let [(_, t1), (_, t2)] = POSES;
    let [q1, q2] = QUATERNIONS;
    match format.name() {
        "table" => fixture(
            "sample.csv",
            format!(
                "time,x,y,z,qw,qx,qy,qz\n0,{},{}\n0.01,{},{}\n",
                joined(&t1, ","),
                joined(&q1, ","),
                joined(&t2, ","),
                joined(&q2, ",")
            )
            .as_bytes(),
        ),
        "matrix-dir" => matrix_dir(),
        "plus" => {
            let mut s = String::from(
                "ObjectType = Image\nNDims = 3\nBinaryData = True\nDimSize = 0 0 2\nElementType = MET_UCHAR\n",
            );
            for (i, (r, t)) in POSES.iter().enumerate() {
                let m = joined(&row_major(*r, *t), " ");
                s.push_str(&format!(
                    "Seq_Frame{i:04}_StylusToTrackerTransform = {m}\nSeq_Frame{i:04}_StylusToTrackerTransformStatus = OK\nSeq_Frame{i:04}_Timestamp = {i}\n"
                ));
            }
            s.push_str("ElementDataFile = LOCAL\n");
            fixture("sample.igs.mha", s.as_bytes())
        }
        "ndi" => {
            let mut s = String::from(
                "#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers\n",
            );
            for (frame, (q, t)) in [(q1, t1), (q2, t2)].iter().enumerate() {
                s.push_str(&format!(
                    "1,8700340 s/n:3A0C1C00,{frame},Port:1,0,OK,{},{},0.1,3\n",
                    joined(q, ","),
                    joined(t, ",")
                ));
            }
            fixture("sample_ndi.csv", s.as_bytes())
        }
        "motive" => {
            let mut s = String::from(
                "Format Version,1.23,Take Name,sample,Rotation Type,Quaternion,Length Units,Millimeters,Coordinate Space,Global\n\n",
            );
            s.push_str(&format!(",Type,{}\n", ["Rigid Body"; 7].join(",")));
            s.push_str(&format!(",Name,{}\n", ["Stylus"; 7].join(",")));
            s.push_str(",,Rotation,Rotation,Rotation,Rotation,Position,Position,Position\n");
            s.push_str("Frame,Time (Seconds),X,Y,Z,W,X,Y,Z\n");
            for (frame, (q, t)) in [(q1, t1), (q2, t2)].iter().enumerate() {
                // Motive writes the quaternion x, y, z, w.
                s.push_str(&format!(
                    "{frame},{},{},{},{},{},{}\n",
                    frame as f64 / 100.0,
                    q[1],
                    q[2],
                    q[3],
                    q[0],
                    joined(t, ",")
                ));
            }
            fixture("sample_take.csv", s.as_bytes())
        }
        "ros" => {
            let mut s = String::from(
                "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x,field.pose.position.y,field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n",
            );
            for (i, (q, t)) in [(q1, t1), (q2, t2)].iter().enumerate() {
                let stamp = 1_700_000_000_000_000_000u64 + i as u64 * 10_000_000;
                s.push_str(&format!(
                    "{stamp},{i},{stamp},world,{},{},{},{},{}\n",
                    joined(t, ","),
                    q[1],
                    q[2],
                    q[3],
                    q[0]
                ));
            }
            fixture("sample_pose.csv", s.as_bytes())
        }
        "jsonl" => {
            let line = |q: &[f64; 4], t: &[f64; 3]| {
                format!(
                    "{{\"t\": [{}], \"q\": [{}]}}\n",
                    joined(t, ", "),
                    joined(q, ", ")
                )
            };
            fixture(
                "sample.jsonl",
                (line(&q1, &t1) + &line(&q2, &t2)).as_bytes(),
            )
        }
        "mat" => fixture("sample.mat", &mat()),
        other => panic!("format {other} has no sample in tests/every_format.rs: add one"),
    }
}

/// What a record says, without its index (which restarts in each part).
fn seen(r: &PoseRecord) -> (usize, Option<f64>, Option<[f64; 16]>) {
    let pose = r.pose.as_ref().ok().map(|p| p.to_row_major_4x4());
    (r.line, r.time, pose)
}

#[test]
fn every_registered_format_reads_its_sample_of_the_two_poses() {
    for &format in Format::ALL {
        let name = format.name();
        let f = sample(format);
        let detected = Recording::open(&f.path, &ReadOptions::default())
            .unwrap_or_else(|e| panic!("{name}: the sample does not open: {e}"));
        assert_eq!(
            detected.info().format,
            format,
            "{name}: detected as another format"
        );
        let records = all(&detected).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(records.len(), 2, "{name}: {records:?}");
        for (r, (rot, t)) in records.iter().zip(POSES) {
            assert_pose(r, rot, t);
        }
        assert_eq!(
            records.iter().map(|r| r.index).collect::<Vec<_>>(),
            [0, 1],
            "{name}"
        );

        let forced = ReadOptions {
            format: Some(format),
            ..ReadOptions::default()
        };
        let named = Recording::open(&f.path, &forced).unwrap();
        assert_eq!(all(&named).unwrap(), records, "{name}: named, not detected");
        assert_eq!(name.parse::<Format>().unwrap(), format, "{name}");

        for n in 1..=3 {
            let parts = detected.chunks(n).unwrap();
            assert!(!parts.is_empty() && parts.len() <= n, "{name}: {n} parts");
            let joined: Vec<_> = parts
                .into_iter()
                .flat_map(|p| p.map(|r| seen(&r.unwrap())).collect::<Vec<_>>())
                .collect();
            let whole: Vec<_> = records.iter().map(seen).collect();
            assert_eq!(joined, whole, "{name}: {n} parts");
        }
        list_tools(&f.path, &ReadOptions::default())
            .unwrap_or_else(|e| panic!("{name}: its tools cannot be listed: {e}"));
    }
}

// ---------------------------------------------------------------- no input makes a reader panic

mod never_panics {
    use super::*;
    use proptest::prelude::*;

    fn drain(bytes: &[u8], opts: &ReadOptions) {
        let f = fixture("any.csv", bytes);
        if let Ok(rec) = open(&f, opts) {
            for r in rec.records().unwrap().take(10_000) {
                let _ = r;
            }
            for part in rec.chunks(3).unwrap() {
                for r in part.take(10_000) {
                    let _ = r;
                }
            }
        }
    }

    /// Headers of every format, to reach each reader's row parsing.
    const HEADS: [&str; 10] = [
        "time,x,y,z,qw,qx,qy,qz\n",
        "m00 m01 m02 m03 m10 m11 m12 m13 m20 m21 m22 m23\n",
        "ObjectType = Image\nSeq_Frame0000_StylusToTrackerTransform = ",
        "#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers\n2,",
        "Format Version,1.23,Rotation Type,Quaternion\n\n,Type,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body\n,Name,A,A,A,A,A,A,A\n,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position\nFrame,Time,X,Y,Z,W,X,Y,Z\n",
        "%time,field.header.stamp,field.pose.position.x,field.pose.position.y,field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n",
        "{\"t\": [",
        "",
        "Tools,Port 1: A  s/n:1,Frame,Face,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,Markers,Port 2: B  s/n:2,Frame,Face,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,Markers\n2,Port 1: A,",
        "Format Version,1.21,Rotation Type,Quaternion,Length Units,Meters\n\n,,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body\n,,A,A,A,A,A,A,A,A\n,,1,1,1,1,1,1,1,1\n,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Error Per Marker\nFrame,Time,X,Y,Z,W,X,Y,Z,\n",
    ];

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

        #[test]
        fn arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            drain(&bytes, &ReadOptions::default());
        }

        #[test]
        fn text_after_each_header(head in 0usize..10, body in "[0-9eE+\\-., ;\t\n\r#\"a-zOKNV:=_{}\\[\\]]{0,400}", tool in proptest::option::of("[A-Za-z0-9:]{1,6}")) {
            let mut bytes = HEADS[head].as_bytes().to_vec();
            bytes.extend_from_slice(body.as_bytes());
            drain(&bytes, &ReadOptions::default());
            drain(&bytes, &ReadOptions { tool: tool.clone(), ..ReadOptions::default() });
            drain(&bytes, &ReadOptions { tool, reference: Some("A".into()), ..ReadOptions::default() });
            for &f in Format::ALL {
                drain(&bytes, &ReadOptions { format: Some(f), ..ReadOptions::default() });
            }
        }
    }
}

/// A UTF-8 byte-order mark (Windows exports) reads the same in every line-based format:
/// the line reader strips it once for all of them.
#[test]
fn a_byte_order_mark_changes_nothing_in_any_format() {
    let good = m16(RZ90, [10.5, -3.0, -1500.0]);
    let plus = plus_mha(&[(&good, "OK", "", ""), (&good, "OK", "", "")], true);
    let cases: Vec<(&str, Vec<u8>, ReadOptions)> = vec![
        ("bom.igs.mha", plus, opts()),
        ("bom_ndi.csv", ndi_csv().into_bytes(), tool("1")),
        (
            "bom_take.csv",
            motive_csv("Millimeters", true).into_bytes(),
            tool("Stylus"),
        ),
    ];
    for (name, bytes, o) in cases {
        let plain = fixture(name, &bytes);
        let want = all(&open(&plain, &o).unwrap()).unwrap();
        let mut with_bom = b"\xEF\xBB\xBF".to_vec();
        with_bom.extend_from_slice(&bytes);
        let bom = fixture(&format!("x{name}"), &with_bom);
        let rec = open(&bom, &o).unwrap_or_else(|e| panic!("{name} with a BOM: {e}"));
        assert_eq!(all(&rec).unwrap(), want, "{name}");
    }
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

/// A format's `Debug` form names it by its `--format` name (`plus`, `table`).
#[test]
fn debug_of_a_format_names_it() {
    assert_eq!(format!("{:?}", Format::PLUS), "Format(plus)");
    assert_eq!(format!("{:?}", Format::TABLE), "Format(table)");
}
