//! The writers' files read back, through small parsers written here, to the poses that
//! were written.

use nalgebra::{Matrix3, Vector3};
use pivotcal_trackersim::rot::quat_to_matrix;
use pivotcal_trackersim::{
    write_csv, write_ndi_tools, write_ndi_tsv, write_plus_mha, NdiTool, Scenario, SimPose,
};

fn with_missing() -> Scenario {
    let mut s = Scenario {
        poses: 120,
        ..Scenario::default()
    };
    if let pivotcal_trackersim::Sensor::Optical {
        missing_marker_prob,
        ..
    } = &mut s.sensor
    {
        *missing_marker_prob = 0.25;
    }
    s
}

fn text(f: impl FnOnce(&mut Vec<u8>) -> std::io::Result<()>) -> String {
    let mut buf = Vec::new();
    f(&mut buf).unwrap();
    String::from_utf8(buf).unwrap()
}

fn num(s: &str) -> f64 {
    s.trim()
        .parse()
        .unwrap_or_else(|_| panic!("not a number: {s:?}"))
}

fn same(p: &SimPose, r: &Matrix3<f64>, t: &Vector3<f64>) {
    assert!((p.r - r).norm() < 1e-12, "{} vs {}", p.r, r);
    assert_eq!(p.t, *t);
}

#[test]
fn csv_reads_back() {
    let rec = with_missing().generate();
    assert!(rec.tool.iter().any(Option::is_none));
    let csv = text(|b| write_csv(&rec, b));
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("time,x,y,z,qw,qx,qy,qz"));
    let seen: Vec<&SimPose> = rec.tool.iter().flatten().collect();
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), seen.len());
    for (row, p) in rows.iter().zip(seen) {
        let c: Vec<f64> = row.split(',').map(num).collect();
        assert_eq!(c.len(), 8);
        assert_eq!(c[0], p.time);
        same(
            p,
            &quat_to_matrix([c[4], c[5], c[6], c[7]]),
            &Vector3::new(c[1], c[2], c[3]),
        );
    }
}

#[test]
fn csv_with_a_reference_pairs_the_latest_frame() {
    let rec = Scenario::lagging_reference().generate();
    let csv = text(|b| write_csv(&rec, b));
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 15);
    assert_eq!(header[8], "reference_x");
    assert_eq!(header[11], "reference_qw");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(num).collect()).collect();
    assert!(rows.len() >= 490);
    let refs = rec.reference.as_ref().unwrap();
    for c in &rows {
        let r = rec.reference_at(c[0]).unwrap();
        assert!(r.time <= c[0] && c[0] - r.time < 1.0 / 30.0 + 1e-9);
        same(
            &r,
            &quat_to_matrix([c[11], c[12], c[13], c[14]]),
            &Vector3::new(c[8], c[9], c[10]),
        );
        assert!(refs.iter().flatten().any(|q| q.time == r.time));
    }
}

/// `Seq_FrameNNNN_Field = value` lines of a PLUS file, by frame.
fn plus_frames(text: &str) -> Vec<std::collections::BTreeMap<String, String>> {
    let mut frames: Vec<std::collections::BTreeMap<String, String>> = Vec::new();
    for line in text.lines() {
        let (k, v) = line.split_once('=').expect("key = value");
        let (k, v) = (k.trim(), v.trim());
        if let Some(rest) = k.strip_prefix("Seq_Frame") {
            let (n, field) = rest.split_once('_').unwrap();
            let n: usize = n.parse().unwrap();
            if frames.len() <= n {
                frames.resize(n + 1, Default::default());
            }
            frames[n].insert(field.to_string(), v.to_string());
        }
    }
    frames
}

fn matrix(v: &str) -> (Matrix3<f64>, Vector3<f64>) {
    let c: Vec<f64> = v.split_whitespace().map(num).collect();
    assert_eq!(c.len(), 16);
    assert_eq!(&c[12..], &[0.0, 0.0, 0.0, 1.0]);
    (
        Matrix3::new(c[0], c[1], c[2], c[4], c[5], c[6], c[8], c[9], c[10]),
        Vector3::new(c[3], c[7], c[11]),
    )
}

#[test]
fn plus_metafile_reads_back() {
    let rec = with_missing().generate();
    let mha = text(|b| write_plus_mha(&rec, b));
    assert!(mha.starts_with("ObjectType = Image\n"));
    assert!(mha.contains("DimSize = 0 0 120\n"));
    assert!(mha.ends_with("ElementDataFile = LOCAL\n"));
    let frames = plus_frames(&mha);
    assert_eq!(frames.len(), 120);
    for (i, (f, p)) in frames.iter().zip(&rec.tool).enumerate() {
        assert_eq!(f["FrameNumber"], i.to_string());
        assert!(!f.contains_key("ReferenceToTrackerTransform"));
        match p {
            Some(p) => {
                assert_eq!(f["StylusToTrackerTransformStatus"], "OK");
                let (r, t) = matrix(&f["StylusToTrackerTransform"]);
                same(p, &r, &t);
                assert_eq!(num(&f["Timestamp"]), p.time);
            }
            None => {
                assert_eq!(f["StylusToTrackerTransformStatus"], "MISSING");
                assert!((num(&f["Timestamp"]) - i as f64 / 40.0).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn plus_metafile_holds_the_reference_at_every_frame() {
    let rec = Scenario::phantom_registration().generate();
    let frames = plus_frames(&text(|b| write_plus_mha(&rec, b)));
    assert_eq!(frames.len(), 1000);
    for (f, p) in frames.iter().zip(&rec.tool) {
        let time = num(&f["Timestamp"]);
        let want = rec.reference_at(time);
        assert_eq!(
            f["ReferenceToTrackerTransformStatus"] == "OK",
            want.is_some()
        );
        if let Some(want) = want {
            let (r, t) = matrix(&f["ReferenceToTrackerTransform"]);
            same(&want, &r, &t);
        }
        assert_eq!(f["StylusToTrackerTransformStatus"] == "OK", p.is_some());
    }
}

/// A ToolBox row's tool blocks: `(port cell, state, q, t, markers)`.
type Block = (String, String, [f64; 4], [f64; 3], Vec<[f64; 3]>);

fn ndi_rows(text: &str) -> (Vec<String>, Vec<Vec<Block>>) {
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split('\t')
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| {
            let c: Vec<&str> = l.split('\t').collect();
            let n: usize = c[0].parse().unwrap();
            let mut at = 1;
            (0..n)
                .map(|_| {
                    // Port, Frame, Time, Face, State, Q0..Qz, Tx..Tz, Error, Markers.
                    let state = c[at + 4].to_string();
                    let ok = state == "OK";
                    let v = |k: usize| if ok { num(c[at + k]) } else { f64::NAN };
                    let q = [v(5), v(6), v(7), v(8)];
                    let t = [v(9), v(10), v(11)];
                    let m: usize = c[at + 13].parse().unwrap();
                    let markers = (0..m)
                        .map(|j| {
                            let g = at + 14 + 4 * j;
                            [num(c[g + 1]), num(c[g + 2]), num(c[g + 3])]
                        })
                        .collect();
                    let block = (c[at].to_string(), state, q, t, markers);
                    at += 14 + 4 * m;
                    block
                })
                .collect()
        })
        .collect();
    (header, rows)
}

#[test]
fn ndi_export_reads_back() {
    let rec = with_missing().generate();
    let (header, rows) = ndi_rows(&text(|b| write_ndi_tsv(&rec, b)));
    assert_eq!(header[0], "Tools");
    assert!(header[1].starts_with("Port 1: NDI 8700340"));
    assert_eq!(rows.len(), 120);
    for (row, p) in rows.iter().zip(&rec.tool) {
        assert_eq!(row.len(), 1);
        let (port, state, q, t, _) = &row[0];
        assert!(port.starts_with("Port 1:"));
        match p {
            Some(p) => {
                assert_eq!(state, "OK");
                same(p, &quat_to_matrix(*q), &Vector3::from(*t));
            }
            None => assert_eq!(state, "Missing"),
        }
    }
}

#[test]
fn ndi_export_of_a_stylus_and_two_still_tools() {
    let s = Scenario {
        poses: 60,
        ..Scenario::default()
    };
    let rec = s.generate();
    let stylus = pivotcal_trackersim::tools::ndi_stylus();
    let frame = pivotcal_trackersim::tools::reference_frame();
    let a = s.still_tool(
        &frame,
        (Matrix3::identity(), Vector3::new(150.0, 20.0, -1550.0)),
        1,
    );
    let b = s.still_tool(
        &frame,
        (Matrix3::identity(), Vector3::new(-150.0, 40.0, -1450.0)),
        2,
    );
    let tools = [
        NdiTool {
            port: 1,
            info: "NDI 8700340  s/n:34801403".into(),
            poses: &rec.tool,
            markers: &stylus.markers,
        },
        NdiTool {
            port: 2,
            info: "NDI 8700339  s/n:34801777".into(),
            poses: &a,
            markers: &frame.markers,
        },
        NdiTool {
            port: 3,
            info: "NDI 8700449  s/n:34802001".into(),
            poses: &b,
            markers: &frame.markers,
        },
    ];
    let (header, rows) = ndi_rows(&text(|buf| write_ndi_tools(&tools, buf)));
    assert_eq!(header.iter().filter(|h| h.starts_with("Port ")).count(), 3);
    assert_eq!(rows.len(), 60);
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), 3);
        for (k, (port, state, q, t, markers)) in row.iter().enumerate() {
            assert!(port.starts_with(&format!("Port {}:", k + 1)));
            assert_eq!(state, "OK");
            let p = tools[k].poses[i].unwrap();
            same(&p, &quat_to_matrix(*q), &Vector3::from(*t));
            assert_eq!(markers.len(), tools[k].markers.len());
            for (m, x) in tools[k].markers.iter().zip(markers) {
                assert!((p.apply(m) - Vector3::from(*x)).norm() < 1e-9);
            }
        }
    }
}
