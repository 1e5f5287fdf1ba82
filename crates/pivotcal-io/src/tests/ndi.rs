//! The `ndi` reader: NDI Combined API CSV and NDI ToolBox CSV and TSV exports.

use super::*;

const PH: &str = "-3.697314E+028";

/// An NDI ToolBox export: the stylus on port 2 (4 markers), the reference on port 3
/// (4 markers, or 20 when it has too few in view), trailing empty columns, every state.
pub(crate) fn toolbox(sep: &str) -> String {
    let block = |port: &str, name: &str, m: usize| {
        let mut b = format!("{port}: {name},Frame,Face,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,Markers,");
        b.push_str(&"State,Tx,Ty,Tz,".repeat(m));
        b
    };
    let stylus = "Port 2: NDI 8700339  s/n:34801403";
    let reference = "Port 3: NDI 8700449  s/n:34801777";
    let ok = |name: &str, q: &str, t: &str, m: usize| {
        format!("{name},1042,1,OK,{q},{t},0.1134,{m},{}", markers(m, true))
    };
    let bad = |name: &str, state: &str, m: usize| {
        format!(
            "{name},1043,1,{state},{PH},{PH},{PH},{PH},{PH},{PH},{PH},0.0000,{m},{}",
            markers(m, false)
        )
    };
    let rz = format!("{S},0,0,{S}");
    let rx = "0,1,0,0";
    let mut rows = vec![format!(
        "Tools,{}{},,,",
        block("Port 2", "NDI 8700339  s/n:34801403", 4),
        block("Port 3", "NDI 8700449  s/n:34801777", 4)
    )];
    rows.push(format!(
        "2,{}{},,,",
        ok(stylus, &rz, "10.5,-3,-1500", 4),
        ok(reference, rx, "0,0,-1000", 4)
    ));
    rows.push(format!(
        "2,{}{},,,",
        ok(stylus, &rz, "10.5,-3,-1500", 4),
        bad(reference, "Too Few Markers", 20)
    ));
    rows.push(format!(
        "2,{}{},,,",
        bad(stylus, "Missing", 4),
        ok(reference, rx, "0,0,-1000", 4)
    ));
    rows.push(format!(
        "2,{}{},,,",
        bad(stylus, "Interference", 4),
        ok(reference, rx, "0,0,-1000", 4)
    ));
    rows.push(format!(
        "2,{}{},,,",
        bad(stylus, "Too Few Markers", 20),
        ok(reference, rx, "0,0,-1000", 4)
    ));
    let mut s = rows.join("\n") + "\n";
    if sep != "," {
        s = s.replace(',', sep);
    }
    s
}

#[test]
fn ndi_two_tools_by_port_or_info() {
    let f = fixture("track.csv", ndi_csv().as_bytes());
    let e = open(&f, &opts()).unwrap_err();
    match &e {
        ReadError::SeveralTools { line, tools, .. } => {
            assert_eq!(*line, Some(2));
            assert_eq!(
                tools,
                &[
                    ToolName::new("Port:1", Some("8700340 s/n:3A0C1C00".into())),
                    ToolName::new("Port:2", Some("8700449 s/n:1B2C3D00".into())),
                ]
            );
        }
        e => panic!("{e:?}"),
    }
    assert!(
        e.to_string()
            .ends_with("Port:1 (8700340 s/n:3A0C1C00), Port:2 (8700449 s/n:1B2C3D00)"),
        "{e}"
    );
    let (_, wanted, present) = not_found(open(&f, &tool("7")).unwrap_err());
    assert_eq!(wanted, "7");
    assert_eq!(present, ["Port:1", "Port:2"]);

    let rec = open(&f, &tool("Port:1")).unwrap();
    assert_eq!(rec.info().format, Format::NDI);
    assert_eq!(rec.info().units.as_deref(), Some("mm"));
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 3);
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    assert_pose(&r[1], RZ90, [10.5, -3.0, -1500.0]);
    assert_eq!(skip(&r[2]), "status \"Missing\"");
    assert_eq!((r[0].line, r[2].line), (2, 4));

    let r = all(&open(&f, &tool("8700449")).unwrap()).unwrap();
    assert_pose(&r[0], RX180, [0.0, 0.0, -1000.0]);
    let r = all(&open(&f, &tool("1b2c3d00")).unwrap()).unwrap();
    assert_pose(&r[0], RX180, [0.0, 0.0, -1000.0]);
    assert!(r[1].pose.is_err());

    let r = all(&open(&f, &with_ref(None, "2")).unwrap()).unwrap();
    assert_relative(&r[0]);
    assert_eq!(skip(&r[1]), "reference: status \"Missing\"");
    assert_eq!(skip(&r[2]), "tool: status \"Missing\"");
}

#[test]
fn ndi_broken_rows() {
    let mut text = ndi_csv();
    text.push_str("2,8700340 s/n:3A0C1C00,1045,Port:1,0,OK,1,0,0,0,1,2\n");
    let f = fixture("cut.csv", text.as_bytes());
    let e = all(&open(&f, &tool("1")).unwrap()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Parse { line: 5, problem, .. } if problem.contains("truncated")),
        "{e:?}"
    );

    let text = "#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers\n\
                1,T,1,Port:1,0,OK,1,0,0,0,1,2,x3,0.1,0\n";
    let f = fixture("num.csv", text.as_bytes());
    let e = all(&open(&f, &opts()).unwrap()).unwrap_err();
    assert!(
        matches!(&e, ReadError::NotANumber { line: 2, field, text, .. } if text == "x3" && field == "Tz (column 13)"),
        "{e:?}"
    );

    let f = fixture(
        "hdr.csv",
        b"#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error\n",
    );
    let e = open(&f, &opts()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Header { line: Some(1), problem, .. } if problem.contains("not followed by any data row")),
        "{e:?}"
    );
}

#[test]
fn ndi_toolbox_blocks_found_by_their_port_cells() {
    for (name, sep) in [("toolbox.csv", ","), ("toolbox.tsv", "\t")] {
        let f = fixture(name, toolbox(sep).as_bytes());
        let e = open(&f, &ReadOptions::default()).unwrap_err();
        assert_eq!(several(e), ["Port 2", "Port 3"], "{name}");
        let (_, wanted, present) = not_found(open(&f, &tool("8700000")).unwrap_err());
        assert_eq!((wanted.as_str(), present.len()), ("8700000", 2));
        for pick in ["8700339", "34801403", "Port 2", "2"] {
            let rec = open(&f, &tool(pick)).unwrap();
            assert_eq!(rec.info().format, Format::NDI, "{name}");
            assert_eq!(rec.info().units.as_deref(), Some("mm"));
            let r = all(&rec).unwrap();
            assert_eq!(r.len(), 5, "{name} {pick}");
            assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
            assert_pose(&r[1], RZ90, [10.5, -3.0, -1500.0]);
            assert_eq!(skip(&r[2]), "status \"Missing\"");
            assert_eq!(skip(&r[3]), "status \"Interference\"");
            assert_eq!(skip(&r[4]), "status \"Too Few Markers\"");
        }
        // The reference's block moves when the stylus has 20 marker groups.
        let r = all(&open(&f, &tool("34801777")).unwrap()).unwrap();
        assert_pose(&r[0], RX180, [0.0, 0.0, -1000.0]);
        assert_eq!(skip(&r[1]), "status \"Too Few Markers\"");
        assert_pose(&r[4], RX180, [0.0, 0.0, -1000.0]);
        let with_ref = ReadOptions {
            tool: Some("8700339".into()),
            reference: Some("8700449".into()),
            ..ReadOptions::default()
        };
        let r = all(&open(&f, &with_ref).unwrap()).unwrap();
        let rel = r[0].relative().unwrap().unwrap();
        crate::tests::assert_matrix(
            &rel.to_row_major_4x4(),
            [0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0],
            [10.5, 3.0, 500.0],
            "relative pose",
        );
        assert_eq!(skip(&r[1]), "reference: status \"Too Few Markers\"");
        assert_eq!(skip(&r[2]), "tool: status \"Missing\"");
    }
}

#[test]
fn ndi_toolbox_broken_rows_name_the_line() {
    let mut text = toolbox(",");
    // A row cut inside the second block.
    let cut = text
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .take(40)
        .collect::<Vec<_>>()
        .join(",");
    text.push_str(&cut);
    text.push('\n');
    let f = fixture("cut.csv", text.as_bytes());
    let e = all(&open(&f, &tool("2")).unwrap()).unwrap_err();
    assert_eq!(e.line(), Some(7), "{e}");
    assert!(e.to_string().contains("Port 3"), "{e}");

    let text = toolbox(",").replacen("2,Port 2", "3,Port 2", 1);
    let f = fixture("count.csv", text.as_bytes());
    let e = all(&open(&f, &tool("2")).unwrap()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Parse { line: 2, problem, .. } if problem.contains("says 3 tool(s) but holds 2")),
        "{e:?}"
    );
    let text = toolbox(",").replace("Q0,Qx", "Q9,Qx");
    let f = fixture("q.csv", text.as_bytes());
    let e = open(&f, &tool("2")).unwrap_err();
    assert!(
        matches!(&e, ReadError::Header { line: Some(1), problem, .. } if problem.contains("Q0")),
        "{e:?}"
    );
}

/// A cell that is not a number names its column counted from the row's first cell, as a
/// spreadsheet shows it: Port 3's block starts at column 31 (after the tool count and
/// Port 2's 13 cells and 4 marker groups of 4), so its Tz is column 41.
#[test]
fn ndi_toolbox_a_bad_number_names_its_column_in_the_row() {
    let text = toolbox(",").replacen("0,0,-1000", "0,0,-1000.0.0", 1);
    let f = fixture("tz.csv", text.as_bytes());
    let e = all(&open(&f, &tool("3")).unwrap()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}:2: \"-1000.0.0\" in Tz (column 41) of Port 3 is not a number",
            f.path
        )
    );
}

/// A ToolBox block with a `Time [sec]` column (after `Frame`) gives each row its time,
/// that of the tool's block; the other columns are found by name as without it.
#[test]
fn ndi_toolbox_time_column() {
    let port = "Port 1: NDI 8700339  s/n:34801403";
    let text = format!(
        "Tools,{port},Frame,Time [sec],Face,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,Markers,\n\
         1,{port},1042,0.25,1,OK,{S},0,0,{S},10.5,-3,-1500,0.1134,0,\n\
         1,{port},1043,0.5,1,OK,0,1,0,0,1,2,3,0.1134,0,\n"
    );
    let f = fixture("time.csv", text.as_bytes());
    let rec = open(&f, &ReadOptions::default()).unwrap();
    assert!(rec.info().has_time);
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 2);
    assert_eq!((r[0].time, r[1].time), (Some(0.25), Some(0.5)));
    assert_pose(&r[0], RZ90, [10.5, -3.0, -1500.0]);
    assert_pose(&r[1], RX180, [1.0, 2.0, 3.0]);
}

/// A ToolBox header whose first block lacks a column is refused naming each column it
/// lacks, by its name: here `Tx`, then `Tz`.
#[test]
fn ndi_toolbox_header_names_the_missing_column() {
    let port = "Port 1: NDI 8700339  s/n:34801403";
    for (columns, missing) in [("Ty,Tz", "Tx"), ("Tx,Ty", "Tz")] {
        let text = format!(
            "Tools,{port},Frame,Face,State,Q0,Qx,Qy,Qz,{columns},Error,Markers,\n\
             1,{port},1042,1,OK,1,0,0,0,10.5,-3,0.1134,0,\n"
        );
        let f = fixture("lack.csv", text.as_bytes());
        let e = open(&f, &ReadOptions::default()).unwrap_err();
        assert!(
            e.to_string()
                .ends_with(&format!("lacks the column(s) {missing}")),
            "{columns}: {e}"
        );
    }
}
