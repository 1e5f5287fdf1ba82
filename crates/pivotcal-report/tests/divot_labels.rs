//! The divot layout's labels stay apart whatever the divots' geometry: the page of a
//! phantom registration as a PLUS recording holds it (eight divots on two faces 135 mm
//! apart, not in one plane) and of divots a few millimetres apart (their markers
//! touching). The labels' boxes are read back out of the page's SVG, sized from their
//! text and font size as a browser's sans-serif draws them (at most 0.64 em per
//! character, 1.2 em high), and no two may overlap, nor may one cover a divot's marker
//! or, where the divots leave room, lie across a line joining two of them.
//! With `PIVOTCAL_REPORT_SHOTS` set, the pages are also written there to look at.

use nalgebra::Vector3;
use pivotcal_engine::{calibrate_with_data, FileSource, Options, Report, ReportData};
use pivotcal_io::ReadOptions;
use pivotcal_trackersim::{write_plus_mha, Scenario};

/// The phantom registration calibrated with `--multi-pivot` in its reference's frame.
fn phantom() -> (Report, ReportData) {
    let rec = Scenario::phantom_registration().generate();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("phantom.mha");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    write_plus_mha(&rec, &mut f).unwrap();
    drop(f);
    let read = ReadOptions {
        tool: Some("Stylus".into()),
        reference: Some("Reference".into()),
        ..ReadOptions::default()
    };
    let source = FileSource::open(path.to_str().unwrap(), &read).unwrap();
    let options = Options {
        multi_pivot: true,
        reference: Some("Reference".into()),
        ..Options::default()
    };
    let out = calibrate_with_data(&source, &options, &pivotcal_report::layout());
    let report = out.result.unwrap();
    assert_eq!(report.multi_pivot.as_ref().unwrap().pivots.len(), 8);
    (report, out.data.unwrap().unwrap())
}

/// A text element of the SVG: its anchor, font size and text.
#[derive(Debug)]
struct Label {
    x: f64,
    y: f64,
    dy: String,
    anchor: String,
    size: f64,
    text: String,
}

impl Label {
    /// The box the text takes (left, top, right, bottom).
    fn rect(&self) -> [f64; 4] {
        let w = 0.64 * self.size * self.text.chars().count() as f64;
        let h = 1.2 * self.size;
        let left = match self.anchor.as_str() {
            "middle" => self.x - w / 2.0,
            "end" => self.x - w,
            _ => self.x,
        };
        // The baseline sits dy below y; the box reaches 0.9 em above it, 0.3 below.
        let dy = match self.dy.as_str() {
            "0.5ex" => 0.25 * self.size,
            "0.76em" => 0.76 * self.size,
            "-0.5ex" => -0.25 * self.size,
            d => panic!("dy {d}"),
        };
        let base = self.y + dy;
        let top = base - 0.9 * self.size;
        [left, top, left + w, top + h]
    }
}

fn attr(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(tag[start..end].to_string())
}

/// The SVG of the divot-layout figure.
fn divot_figure(page: &str) -> &str {
    let start = page
        .find("<figure id=\"fig-divots\">")
        .expect("the divot figure");
    let end = page[start..].find("</figure>").unwrap() + start;
    &page[start..end]
}

/// The text elements of `svg` whose text satisfies `keep`.
fn labels(svg: &str, keep: impl Fn(&str) -> bool) -> Vec<Label> {
    let mut out = Vec::new();
    for part in svg.split("<text").skip(1) {
        let (tag, rest) = part.split_once('>').unwrap();
        let text = rest.split("</text>").next().unwrap().trim().to_string();
        if !keep(&text) {
            continue;
        }
        let num = |n: &str| attr(tag, n).unwrap().parse::<f64>().unwrap();
        out.push(Label {
            x: num("x"),
            y: num("y"),
            dy: attr(tag, "dy").unwrap(),
            anchor: attr(tag, "text-anchor").unwrap(),
            size: num("font-size"),
            text,
        });
    }
    out
}

/// The divots' markers: the filled circles of radius 6.
fn markers(svg: &str) -> Vec<(f64, f64)> {
    svg.split("<circle")
        .skip(1)
        .filter_map(|part| {
            let tag = part.split_once('>')?.0;
            (attr(tag, "r")? == "6").then(|| {
                let n = |k: &str| attr(tag, k).unwrap().parse::<f64>().unwrap();
                (n("cx"), n("cy"))
            })
        })
        .collect()
}

/// The lines joining divots: the grey polylines two pixels wide, as their two ends.
fn joins(svg: &str) -> Vec<[(f64, f64); 2]> {
    svg.split("<polyline")
        .skip(1)
        .filter_map(|part| {
            let tag = part.split_once('>')?.0;
            if attr(tag, "stroke-width")? != "2" || attr(tag, "stroke")? != "#8C8C8C" {
                return None;
            }
            let p: Vec<(f64, f64)> = attr(tag, "points")?
                .split_whitespace()
                .map(|xy| {
                    let (x, y) = xy.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect();
            (p.len() == 2).then(|| [p[0], p[1]])
        })
        .collect()
}

/// Whether the segment crosses the inside of the box (sampled every half pixel, which
/// a box a line's width tall cannot slip between).
fn crosses(r: &[f64; 4], [a, b]: [(f64, f64); 2]) -> bool {
    let n = ((b.0 - a.0).hypot(b.1 - a.1) * 2.0).ceil().max(1.0) as usize;
    (0..=n).any(|k| {
        let t = k as f64 / n as f64;
        let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        x > r[0] + 0.5 && x < r[2] - 0.5 && y > r[1] + 0.5 && y < r[3] - 0.5
    })
}

fn overlap(a: &[f64; 4], b: &[f64; 4]) -> bool {
    a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3]
}

/// Renders the page and checks its divot labels; returns how many there are. With
/// `off_lines`, no label may lie across a line joining two divots either.
fn check(name: &str, report: &Report, data: &ReportData, off_lines: bool) -> usize {
    let page =
        pivotcal_report::render_calibration(&pivotcal_report::Context::of(report), report, data)
            .unwrap();
    if let Some(dir) = std::env::var_os("PIVOTCAL_REPORT_SHOTS") {
        std::fs::write(
            std::path::Path::new(&dir).join(format!("{name}.html")),
            &page,
        )
        .unwrap();
    }
    let svg = divot_figure(&page);
    let is_label = |t: &str| t.starts_with("pivot") || t.contains('±');
    let found = labels(svg, is_label);
    let n = report.multi_pivot.as_ref().unwrap().pivots.len();
    let views = if svg.contains("edge on") { 2 } else { 1 };
    // Every divot named once in each view ("pivot 3", or "pivots 0, 1" for markers on
    // top of one another).
    let mut named: Vec<usize> = found
        .iter()
        .filter_map(|l| {
            l.text
                .strip_prefix("pivots ")
                .or(l.text.strip_prefix("pivot "))
        })
        .flat_map(|list| list.split(", ").map(|k| k.parse::<usize>().unwrap()))
        .collect();
    named.sort_unstable();
    let want: Vec<usize> = (0..n).flat_map(|k| std::iter::repeat_n(k, views)).collect();
    assert_eq!(named, want, "{name}: {found:?}");
    let rects: Vec<[f64; 4]> = found.iter().map(Label::rect).collect();
    for i in 0..rects.len() {
        for j in i + 1..rects.len() {
            assert!(
                !overlap(&rects[i], &rects[j]),
                "{name}: {:?} and {:?} overlap",
                found[i],
                found[j]
            );
        }
        for (x, y) in markers(svg) {
            let dot = [x - 6.0, y - 6.0, x + 6.0, y + 6.0];
            assert!(
                !overlap(&rects[i], &dot),
                "{name}: {:?} covers a divot",
                found[i]
            );
        }
    }
    if off_lines {
        let lines = joins(svg);
        assert!(!lines.is_empty(), "{name}: no line joins the divots");
        for (l, r) in found.iter().zip(&rects) {
            for line in &lines {
                assert!(!crosses(r, *line), "{name}: {l:?} lies across {line:?}");
            }
        }
    }
    found.len()
}

#[test]
fn phantom_on_two_faces_has_two_views_and_labels_apart() {
    let (report, data) = phantom();
    let page =
        pivotcal_report::render_calibration(&pivotcal_report::Context::of(&report), &report, &data)
            .unwrap();
    // Two faces 135 mm apart: not one plane, so a second view shows the depth.
    assert!(divot_figure(&page).contains("edge on"));
    check("phantom", &report, &data, true);
}

/// The phantom's divots moved to a few millimetres apart, three of them within half a
/// millimetre of each other, and eight on top of one another: labels with leader lines.
#[test]
fn close_divots_keep_their_labels_apart() {
    let (report, data) = phantom();
    let layouts: [Vec<Vector3<f64>>; 3] = [
        (0..8)
            .map(|k| Vector3::new(3.0 * (k % 4) as f64, 2.5 * (k / 4) as f64, 0.2 * k as f64))
            .collect(),
        (0..8)
            .map(|k| match k {
                0..=2 => Vector3::new(0.2 * k as f64, 0.1, 0.0),
                _ => Vector3::new(4.0 + k as f64, 2.0 * (k % 2) as f64, 1.0),
            })
            .collect(),
        (0..8)
            .map(|k| {
                Vector3::new(0.05 * k as f64, 0.0, 0.0)
                    + Vector3::new(0.0, 0.0, 4.0 * (k % 2) as f64)
            })
            .collect(),
    ];
    for (k, pivots) in layouts.into_iter().enumerate() {
        let mut r = report.clone();
        let mp = r.multi_pivot.as_mut().unwrap();
        for d in &mut mp.pivot_distances {
            d.distance = (pivots[d.from] - pivots[d.to]).norm();
        }
        mp.pivots = pivots;
        check(&format!("close{k}"), &r, &data, k == 0);
    }
    // Three divots: every distance labelled too, and still apart.
    let mut r = report.clone();
    let mp = r.multi_pivot.as_mut().unwrap();
    mp.pivots = vec![
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(2.0, 0.5, 0.0),
        Vector3::new(1.0, 2.0, 0.0),
    ];
    mp.pivot_poses.truncate(3);
    mp.pivot_covariances.truncate(3);
    mp.pivot_distances.retain(|d| d.to < 3);
    let n = check("three", &r, &data, true);
    assert_eq!(n, 3 + 3, "three divots and three distances");
    // Eight divots on one point: one label names them all.
    let mut r = report.clone();
    r.multi_pivot.as_mut().unwrap().pivots = vec![Vector3::new(1.0, 2.0, 3.0); 8];
    assert_eq!(check("one-point", &r, &data, false), 1);
}

/// Writes the phantom registration as PLUS to `PIVOTCAL_PHANTOM_OUT` when set, to try
/// the command on (`cargo test -p pivotcal-report write_phantom -- --ignored`).
#[test]
#[ignore]
fn write_phantom() {
    let Some(path) = std::env::var_os("PIVOTCAL_PHANTOM_OUT") else {
        return;
    };
    let rec = Scenario::phantom_registration().generate();
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    write_plus_mha(&rec, &mut f).unwrap();
}
