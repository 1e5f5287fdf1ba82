//! A recording whose last line was cut while written, in every text format and as a
//! directory of matrix files, through the binary: read without that line (the tip of
//! the file that never had it) and said in the JSON, the table, `digitize` and `verify`;
//! a line cut anywhere else, or a bad last line written whole, is an error naming it.

mod common;

use common::{ok, ok_json, rows, run, s, simulate, stderr, stdout};
use serde_json::Value;

// ---------------------------------------------------------------- a cut last line

/// A recording in each text format, from the same simulated poses: the file's text for
/// `rows` (the first `keep` of them), and where the last record starts.
fn in_format(format: &str, rows: &[[f64; 8]]) -> String {
    let m16 = |r: &[f64; 8]| {
        let m = rot([r[4], r[5], r[6], r[7]]);
        format!(
            "{} {} {} {} {} {} {} {} {} {} {} {} 0 0 0 1",
            m[0][0],
            m[0][1],
            m[0][2],
            r[1],
            m[1][0],
            m[1][1],
            m[1][2],
            r[2],
            m[2][0],
            m[2][1],
            m[2][2],
            r[3]
        )
    };
    let mut s = String::new();
    match format {
        "table" => {
            s += "time,x,y,z,qw,qx,qy,qz\n";
            for r in rows {
                s += &format!(
                    "{},{},{},{},{},{},{},{}\n",
                    r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7]
                );
            }
        }
        "jsonl" => {
            for r in rows {
                s += &format!(
                    "{{\"time\": {}, \"t\": [{}, {}, {}], \"q\": [{}, {}, {}, {}]}}\n",
                    r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7]
                );
            }
        }
        "ndi" => {
            s += "#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers\n";
            for (i, r) in rows.iter().enumerate() {
                s += &format!(
                    "1,8700340 s/n:3A0C1C00,{},Port:1,0,OK,{},{},{},{},{},{},{},0.1134,3\n",
                    1000 + i,
                    r[4],
                    r[5],
                    r[6],
                    r[7],
                    r[1],
                    r[2],
                    r[3]
                );
            }
        }
        "motive" => {
            s += "Format Version,1.23,Take Name,Take,Rotation Type,Quaternion,Length Units,Millimeters,Coordinate Space,Global\n\n";
            s += &format!(",Type,{}\n", ["Rigid Body"; 8].join(","));
            s += &format!(",Name,{}\n", ["Stylus"; 8].join(","));
            s += &format!(",ID,{}\n", ["1"; 8].join(","));
            s += ",,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Mean Marker Error\n";
            s += "Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,\n";
            for (i, r) in rows.iter().enumerate() {
                s += &format!(
                    "{i},{},{},{},{},{},{},{},{},0.0002\n",
                    r[0], r[5], r[6], r[7], r[4], r[1], r[2], r[3]
                );
            }
        }
        "plus" => {
            s += "ObjectType = Image\nNDims = 3\nAnatomicalOrientation = RAI\nBinaryData = True\n";
            s += &format!("DimSize = 0 0 {}\nElementType = MET_UCHAR\n", rows.len());
            for (i, r) in rows.iter().enumerate() {
                s += &format!("Seq_Frame{i:04}_StylusToTrackerTransform = {}\n", m16(r));
                s += &format!("Seq_Frame{i:04}_StylusToTrackerTransformStatus = OK\n");
                s += &format!("Seq_Frame{i:04}_Timestamp = {}\n", r[0]);
            }
            s += PLUS_END;
        }
        "ros" => {
            s += "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x,field.pose.position.y,field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n";
            for (i, r) in rows.iter().enumerate() {
                let ns = (r[0] * 1e9) as u64 + 1_000_000_000;
                s += &format!(
                    "{ns},{i},{ns},world,{},{},{},{},{},{},{}\n",
                    r[1] / 1000.0,
                    r[2] / 1000.0,
                    r[3] / 1000.0,
                    r[5],
                    r[6],
                    r[7],
                    r[4]
                );
            }
        }
        other => panic!("{other}"),
    }
    s
}

/// The line that ends a PLUS sequence file's header (the image data follows).
const PLUS_END: &str = "ElementDataFile = LOCAL\n";

/// `text` with its last line cut to `fraction` of its length, without an end of line.
fn cut(text: &str, fraction: f64) -> String {
    let last = text[..text.len() - 1].rfind('\n').unwrap() + 1;
    let len = text.len() - 1 - last;
    text[..last + (len as f64 * fraction) as usize].to_string()
}

#[test]
fn a_recording_whose_last_line_was_cut_is_read_without_it_in_every_text_format() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "150", "--seed", "21"]);
    let all = rows(&csv);
    for (format, ext) in [
        ("table", "csv"),
        ("jsonl", "jsonl"),
        ("ndi", "csv"),
        ("motive", "csv"),
        ("plus", "mha"),
        ("ros", "csv"),
    ] {
        let whole = in_format(format, &all);
        let shorter = in_format(format, &all[..all.len() - 1]);
        let p_short = dir.path().join(format!("{format}_short.{ext}"));
        std::fs::write(&p_short, &shorter).unwrap();
        let want = ok_json(&run(&["calibrate", s(&p_short), "--json"]));
        // A PLUS file cut while written has not reached the line that ends its header.
        let unfinished = whole.trim_end_matches(PLUS_END).to_string();
        for (k, fraction) in [0.3, 0.5, 0.75].into_iter().enumerate() {
            let bytes = k;
            let p_cut = dir.path().join(format!("{format}_cut{bytes}.{ext}"));
            std::fs::write(&p_cut, cut(&unfinished, fraction)).unwrap();
            let o = run(&["calibrate", s(&p_cut), "--json"]);
            let j = ok_json(&o);
            assert_eq!(j["poses_used"], all.len() - 1, "{format} cut {bytes}");
            assert_eq!(
                j["poses_total"],
                all.len(),
                "{format}: the cut line is a record read"
            );
            assert_eq!(
                j["tip"], want["tip"],
                "{format} cut {bytes}: the rest is read as is"
            );
            let w = warnings(&j);
            assert!(
                w.iter()
                    .any(|w| w.starts_with("the last line (") && w.contains("was cut short")),
                "{format} cut {bytes}: {w:?}"
            );
            // The table says it too, and digitize and verify.
            let text = ok(&run(&["calibrate", s(&p_cut)]));
            assert!(text.contains("was cut short"), "{format}: {text}");
        }
        // A cut anywhere else is still an error naming the line (a pose's line: PLUS
        // skips header lines it does not know).
        let lines: Vec<&str> = whole.lines().collect();
        let k = if format == "plus" {
            lines
                .iter()
                .rposition(|l| l.contains("_StylusToTrackerTransform ="))
                .unwrap()
                - 3
        } else {
            lines.len() - 5
        };
        let mut broken: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        broken[k] = broken[k][..broken[k].len() / 2].to_string();
        let p_mid = dir.path().join(format!("{format}_mid.{ext}"));
        std::fs::write(&p_mid, broken.join("\n") + "\n").unwrap();
        let o = run(&["calibrate", s(&p_mid)]);
        assert_eq!(o.status.code(), Some(2), "{format}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(&format!("{format}_mid.{ext}:{}", k + 1)),
            "{format}: {}",
            stderr(&o)
        );
        // And a bad last line that was written whole (it ends its line) is an error.
        let last_pose = lines
            .iter()
            .rposition(|l| format != "plus" || l.contains("_StylusToTrackerTransform ="))
            .unwrap();
        let mut whole_bad = shorter.trim_end_matches(PLUS_END).to_string();
        whole_bad += &lines[last_pose][..lines[last_pose].len() / 2];
        whole_bad += "\n";
        if format == "plus" {
            whole_bad += PLUS_END;
        }
        let p_bad = dir.path().join(format!("{format}_bad.{ext}"));
        std::fs::write(&p_bad, whole_bad).unwrap();
        let o = run(&["calibrate", s(&p_bad)]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{format}: a whole bad last line: {}",
            stderr(&o)
        );
    }
    // digitize and verify say so as well.
    let p_cut = dir.path().join("table_cut1.csv");
    let cal = dir.path().join("cal.json");
    ok(&run(&["calibrate", s(&csv), "--out", s(&cal)]));
    let o = run(&["digitize", "--calibration", s(&cal), "--mean", s(&p_cut)]);
    ok(&o);
    assert!(stderr(&o).contains("was cut short"), "{}", stderr(&o));
    let o = run(&["verify", "--calibration", s(&cal), s(&p_cut)]);
    assert!(ok(&o).contains("was cut short"), "{}", stdout(&o));
    // A directory of matrix files whose last file was cut while written.
    let mdir = dir.path().join("matrices");
    std::fs::create_dir(&mdir).unwrap();
    for (i, r) in all.iter().enumerate() {
        let m = rot([r[4], r[5], r[6], r[7]]);
        let mut t = format!(
            "{} {} {} {}\n{} {} {} {}\n{} {} {} {}\n0 0 0 1\n",
            m[0][0],
            m[0][1],
            m[0][2],
            r[1],
            m[1][0],
            m[1][1],
            m[1][2],
            r[2],
            m[2][0],
            m[2][1],
            m[2][2],
            r[3]
        );
        if i + 1 == all.len() {
            t.truncate(t.len() / 2);
        }
        std::fs::write(mdir.join(format!("{i:04}.txt")), t).unwrap();
    }
    let j = ok_json(&run(&["calibrate", s(&mdir), "--json"]));
    assert_eq!(j["poses_used"], all.len() - 1);
    assert!(
        warnings(&j).iter().any(|w| w.contains("was cut short")),
        "{:?}",
        warnings(&j)
    );
}

/// Rotation matrix of a unit quaternion `[w, x, y, z]` (the textbook formula).
fn rot(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [w, x, y, z] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

fn warnings(j: &Value) -> Vec<String> {
    j["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect()
}
