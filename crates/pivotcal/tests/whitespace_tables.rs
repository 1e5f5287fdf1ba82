//! A whitespace-separated table reads exactly as the CSV of the same numbers: the
//! recording simulated with a known tip, written both ways (blanks and tabs in runs, a
//! comment and a blank line among the rows), calibrates to the same bits, and to the
//! truth. The whitespace table takes the reader's fused fast path, the CSV too.
mod common;

use common::run_ok;

#[test]
fn a_whitespace_table_calibrates_to_the_bits_of_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("rec.csv");
    let txt = dir.path().join("rec.txt");
    let truth = dir.path().join("truth.json");
    let (csv_s, txt_s, truth_s) = (
        csv.to_str().unwrap(),
        txt.to_str().unwrap(),
        truth.to_str().unwrap(),
    );
    run_ok(&[
        "simulate",
        "--poses",
        "3000",
        "--seed",
        "5",
        "--outliers",
        "0.05",
        "--out",
        csv_s,
        "--truth",
        truth_s,
    ]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let gaps = [" ", "\t", "  ", " \t "];
    let mut out = String::new();
    for (k, line) in text.lines().enumerate() {
        if k == 10 {
            out.push_str("# the tool was put down here\n\n");
        }
        if k % 7 == 3 {
            out.push(' ');
        }
        for (c, cell) in line.split(',').enumerate() {
            if c > 0 {
                out.push_str(gaps[(k + c) % gaps.len()]);
            }
            out.push_str(cell);
        }
        if k % 5 == 1 {
            out.push('\t');
        }
        out.push('\n');
    }
    std::fs::write(&txt, out).unwrap();

    let parse = |b: &[u8]| -> serde_json::Value { serde_json::from_slice(b).unwrap() };
    let mut from_csv = parse(&run_ok(&["calibrate", csv_s, "--json"]).stdout);
    let mut from_txt = parse(&run_ok(&["calibrate", txt_s, "--json"]).stdout);
    let input = from_txt["input"].as_str().unwrap().to_string();
    assert!(input.contains("blank-separated"), "{input}");
    for j in [&mut from_csv, &mut from_txt] {
        j.as_object_mut().unwrap().remove("input");
    }
    assert_eq!(from_csv, from_txt);

    // And the answer is the simulation's: the slips found, the tip within its noise.
    let truth = parse(&std::fs::read(&truth).unwrap());
    let tip = &from_txt["tip"];
    let err: f64 = (0..3)
        .map(|k| (tip[k].as_f64().unwrap() - truth["tip"][k].as_f64().unwrap()).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(err < 0.1, "tip off the truth by {err} mm");
    let outliers: Vec<u64> = serde_json::from_value(from_txt["outliers"].clone()).unwrap();
    let slipped: Vec<u64> = serde_json::from_value(truth["slipped"].clone()).unwrap();
    assert!(slipped.len() > 100);
    let missed = slipped.iter().filter(|i| !outliers.contains(i)).count();
    assert!(
        missed * 20 < slipped.len(),
        "{missed} of {} slips not found",
        slipped.len()
    );
}
