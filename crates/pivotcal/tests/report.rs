//! `calibrate --report FILE.html` and `verify --report FILE.html` through the binary,
//! rendered by headless Chromium (Debian's `chromium`, installed by
//! `.ci/setup-report.sh`): a clean recording, one with slips, a multi-pivot recording on
//! a moving reference, a refused one and a live run; checks of an unchanged and a bent
//! tip, and a refused check. Each page must render with no console message, fetch nothing, show the tip's
//! numbers and every figure with its title; each is screenshotted (to
//! `PIVOTCAL_REPORT_SHOTS` when set, to look at). The page's size does not grow with
//! the number of poses.

mod common;

use common::{json, run, run_bounded, s, simulate, vrpn_reports};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// Chromium, or `None` (a failure on CI) when it is missing.
fn chromium() -> Option<PathBuf> {
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .flat_map(|d| ["chromium", "chromium-browser"].map(|n| d.join(n)))
            .find(|p| p.is_file())
    });
    if found.is_none() {
        common::peer_missing_with("chromium", ".ci/setup-report.sh");
    }
    found
}

/// Headless flags: no first-run work, no background requests, and no network at all
/// (every host name resolves to nothing), so a page that tried to fetch would fail.
fn headless(chromium: &Path, profile: &Path) -> Command {
    let mut c = Command::new(chromium);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-default-apps",
        "--disable-extensions",
        "--no-first-run",
        "--no-pings",
        "--hide-scrollbars",
        "--proxy-server=127.0.0.1:9",
        "--host-resolver-rules=MAP * ~NOTFOUND",
        "--enable-logging=stderr",
        "--v=0",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

/// What Chromium made of a page: its DOM after loading, and a screenshot.
struct Rendered {
    dom: String,
}

fn render(chromium: &Path, page: &Path, shot: &Path, height: u32) -> Rendered {
    let profile = tempfile::tempdir().unwrap();
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    let mut dump = headless(chromium, profile.path());
    dump.args(["--dump-dom", &url]);
    let out = run_bounded(dump, Duration::from_secs(90));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "chromium --dump-dom failed: {stderr}");
    let console: Vec<&str> = stderr.lines().filter(|l| l.contains("CONSOLE")).collect();
    assert!(console.is_empty(), "console messages: {console:?}");
    let dom = String::from_utf8(out.stdout).unwrap();
    let mut snap = headless(chromium, profile.path());
    snap.arg(format!("--window-size=1100,{height}"))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(&url);
    let out = run_bounded(snap, Duration::from_secs(90));
    assert!(
        out.status.success(),
        "chromium --screenshot failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let png = std::fs::read(shot).unwrap();
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 20_000,
        "screenshot {} is {} bytes",
        shot.display(),
        png.len()
    );
    if let Some(dir) = std::env::var_os("PIVOTCAL_REPORT_SHOTS") {
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(shot, Path::new(&dir).join(shot.file_name().unwrap())).unwrap();
        std::fs::copy(page, Path::new(&dir).join(page.file_name().unwrap())).unwrap();
    }
    Rendered { dom }
}

/// The page fetches nothing: no script, style sheet, image, frame or font from
/// elsewhere (inline SVG only; its `xmlns` is a name, not a fetch).
fn assert_self_contained(html: &str) {
    let lower = html.to_ascii_lowercase();
    for bad in [
        "<script", "<link", "<img", "<iframe", "<object", "<embed", " src=", "href=", "url(",
        "@import",
    ] {
        assert!(!lower.contains(bad), "the page contains {bad:?}");
    }
}

/// The figures' titles, in order, from the rendered DOM.
fn figure_titles(dom: &str) -> Vec<String> {
    dom.split("<figure")
        .skip(1)
        .map(|f| {
            let start = f.find("<h2>").expect("a figure without a title") + 4;
            let end = f[start..].find("</h2>").unwrap() + start;
            f[start..end].to_string()
        })
        .collect()
}

/// Each figure holds an SVG with axis descriptions (text) and a caption.
fn assert_figures_complete(dom: &str) {
    for f in dom.split("<figure").skip(1) {
        let f = &f[..f.find("</figure>").unwrap()];
        assert!(
            f.contains("<svg"),
            "a figure without a drawing: {}",
            &f[..200]
        );
        let caption = f.split("<figcaption>").nth(1).unwrap_or("");
        assert!(caption.len() > 40, "a figure without a caption");
        assert!(f.matches("<text").count() >= 4, "a figure without labels");
    }
}

/// The texts of the SVG drawings (axis labels, ticks, legends), trimmed.
fn svg_texts(dom: &str) -> Vec<String> {
    dom.split("<text")
        .skip(1)
        .filter_map(|t| {
            let start = t.find('>')? + 1;
            let end = t[start..].find("</text>")? + start;
            Some(t[start..end].trim().to_string())
        })
        .collect()
}

/// How many SVG texts are exactly `text`.
fn count_text(dom: &str, text: &str) -> usize {
    svg_texts(dom).iter().filter(|t| *t == text).count()
}

/// The numbers in the element with `id`.
fn numbers_of(dom: &str, id: &str) -> Vec<f64> {
    let key = format!("id=\"{id}\">");
    let start = dom.find(&key).unwrap_or_else(|| panic!("no #{id}")) + key.len();
    let end = dom[start..].find('<').unwrap() + start;
    dom[start..end]
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect()
}

fn verdict(dom: &str) -> String {
    let start = dom.find("id=\"verdict\">").expect("no verdict") + 13;
    let end = dom[start..].find("</p>").unwrap() + start;
    dom[start..end].to_string()
}

fn vec3(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [0, 1, 2].map(|k| a[k].as_f64().unwrap())
}

fn dist(a: [f64; 3], b: &[f64]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// The page's tip equals the JSON's (to the digits shown), which is near the truth.
fn assert_tip(dom: &str, j: &serde_json::Value, truth: &[f64], tol: f64) {
    let shown = numbers_of(dom, "tip");
    let tip = vec3(&j["tip"]);
    assert_eq!(shown.len(), 3);
    for k in 0..3 {
        assert!(
            (shown[k] - tip[k]).abs() <= 0.00005 + 1e-12,
            "page {shown:?}, JSON {tip:?}"
        );
    }
    assert!(dist(tip, truth) < tol, "tip {tip:?}, truth {truth:?}");
}

fn truth_tip(t: &serde_json::Value) -> Vec<f64> {
    vec3(&t["tip"]).to_vec()
}

const BASIC: [&str; 4] = [
    "Residual per pose over time",
    "Residual histogram against the noise model",
    "Orientation coverage",
    "The tip's 95% ellipsoid",
];

#[test]
fn clean_recording_report() {
    let Some(chromium) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(dir.path(), "clean", &["--poses", "2000", "--seed", "21"]);
    let page = dir.path().join("clean.html");
    let o = run(&["calibrate", s(&csv), "--json", "--report", s(&page)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&o);
    let html = std::fs::read_to_string(&page).unwrap();
    assert_self_contained(&html);
    let r = render(&chromium, &page, &dir.path().join("clean.png"), 3400);
    assert_eq!(figure_titles(&r.dom), BASIC);
    assert_figures_complete(&r.dom);
    assert_tip(&r.dom, &j, &truth_tip(&truth), 0.3);
    assert!(verdict(&r.dom).starts_with("Good"), "{}", verdict(&r.dom));
    let semi = numbers_of(&r.dom, "semi-axes");
    let want = &j["tip_ellipsoid"]["semi_axes"];
    assert!((semi[0] - want[0].as_f64().unwrap()).abs() < 1e-4);
    // The noise model's limit is drawn, and the summary has the input's accounting.
    assert!(r.dom.contains("noise model's 99.9% limit"));
    assert!(r
        .dom
        .contains("2000 read, 2000 used, 0 skipped, 0 rejected"));
    assert!(r.dom.contains("19.99 s"), "duration missing");
    // The recording has a time column: the residuals are drawn against time, and the
    // last tick is at the recording's end (2000 poses at 100 Hz).
    assert_eq!(count_text(&r.dom, "time from the first record (s)"), 1);
    assert!(!r.dom.contains("input index"));
    assert_eq!(count_text(&r.dom, "18.0"), 1);
    assert_eq!(count_text(&r.dom, "22.0"), 0);

    // Without the time column the same poses are drawn against their index, and the
    // axis says why.
    let text = std::fs::read_to_string(&csv).unwrap();
    let untimed: String = text
        .lines()
        .map(|l| format!("{}\n", &l[l.find(',').unwrap() + 1..]))
        .collect();
    let untimed_csv = dir.path().join("untimed.csv");
    std::fs::write(&untimed_csv, untimed).unwrap();
    let page = dir.path().join("untimed.html");
    let o = run(&["calibrate", s(&untimed_csv), "--report", s(&page)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(&page).unwrap();
    assert_eq!(
        count_text(
            &html,
            "pose (input index: the recording has no time column)"
        ),
        1
    );
    assert!(!html.contains("time from the first record"));
}

#[test]
fn recording_with_slips_marks_them() {
    let Some(chromium) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(
        dir.path(),
        "slips",
        &["--poses", "3000", "--outliers", "0.05", "--seed", "4"],
    );
    let page = dir.path().join("slips.html");
    let o = run(&["calibrate", s(&csv), "--json", "--report", s(&page)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&o);
    let r = render(&chromium, &page, &dir.path().join("slips.png"), 3400);
    assert_self_contained(&std::fs::read_to_string(&page).unwrap());
    assert_eq!(figure_titles(&r.dom), BASIC);
    assert_figures_complete(&r.dom);
    assert_tip(&r.dom, &j, &truth_tip(&truth), 0.3);
    let rejected = j["poses_rejected"].as_u64().unwrap();
    let slipped = truth["slipped"].as_array().unwrap().len() as u64;
    assert!(rejected >= slipped * 9 / 10, "{rejected} of {slipped}");
    assert!(r.dom.contains(&format!("{rejected} rejected")));
    assert!(r.dom.contains("rejected as slips"));
    let v = verdict(&r.dom);
    assert!(
        v.starts_with("Check the warnings") && v.contains("rejected"),
        "{v}"
    );
}

/// A stylus pivoted in two divots 50 mm apart on a phantom whose reference drifts 100
/// mm and 20 degrees: the divots' figures and the reference's motion.
#[test]
fn multi_pivot_recording_with_a_moving_reference() {
    use nalgebra::{Rotation3, Unit, Vector3};
    use pivotcal_core::{Pose, Reference, Simulation, Tool, Tracker};
    let Some(chromium) = chromium() else { return };
    let tip = [8.0, 4.0, 175.0];
    let (a, b) = ([40.0, -15.0, 10.0], [70.0, 25.0, 10.0]);
    let seg = |pivot: [f64; 3], seed: u64| {
        Simulation {
            poses: 400,
            tip,
            pivot,
            seed,
            ..Simulation::default()
        }
        .generate::<Reference>()
        .poses
    };
    let in_a = seg(a, 31);
    let in_b = seg(b, 32);
    let last = *in_a.last().unwrap().rotation();
    let transit = (0..40).map(|k| {
        let f = k as f64 / 39.0;
        let p = Vector3::from(a) * (1.0 - f)
            + Vector3::from(b) * f
            + Vector3::new(0.0, 0.0, 20.0 * (std::f64::consts::PI * f).sin());
        Pose::<Tool, Reference>::new(last, p - last * Vector3::from(tip)).unwrap()
    });
    let relative: Vec<_> = in_a.iter().copied().chain(transit).chain(in_b).collect();
    let n = relative.len() as f64 - 1.0;
    let axis = Unit::new_normalize(Vector3::new(0.2, 0.9, -0.4));
    let fields = |t: &Vector3<f64>, q: nalgebra::UnitQuaternion<f64>| {
        format!("{},{},{},{},{},{},{}", t.x, t.y, t.z, q.w, q.i, q.j, q.k)
    };
    let mut text = String::from("time,stylus_x,stylus_y,stylus_z,stylus_qw,stylus_qx,stylus_qy,stylus_qz,ref_x,ref_y,ref_z,ref_qw,ref_qx,ref_qy,ref_qz\n");
    for (i, rel) in relative.iter().enumerate() {
        let f = i as f64 / n;
        let reference = Pose::<Reference, Tracker>::from_rotation(
            &Rotation3::from_axis_angle(&axis, 20f64.to_radians() * f),
            Vector3::new(300.0, -100.0, 900.0) + Vector3::new(0.6, -0.48, 0.64) * (100.0 * f),
        )
        .unwrap();
        let stylus: Pose<Tool, Tracker> = reference * *rel;
        text += &format!(
            "{},{},{}\n",
            i as f64 * 0.01,
            fields(stylus.translation(), stylus.quaternion()),
            fields(reference.translation(), reference.quaternion())
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("phantom.csv");
    std::fs::write(&csv, text).unwrap();
    let page = dir.path().join("multi.html");
    let o = run(&[
        "calibrate",
        s(&csv),
        "--tool",
        "stylus",
        "--reference",
        "ref",
        "--multi-pivot",
        "--json",
        "--report",
        s(&page),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&o);
    let r = render(&chromium, &page, &dir.path().join("multi.png"), 5200);
    assert_self_contained(&std::fs::read_to_string(&page).unwrap());
    let mut want: Vec<&str> = BASIC.to_vec();
    want.extend([
        "Divots along the recording",
        "Divot layout",
        "Reference motion over time",
    ]);
    assert_eq!(figure_titles(&r.dom), want);
    assert_figures_complete(&r.dom);
    assert_tip(&r.dom, &j, &tip, 0.3);
    // The divots' distance as the JSON gives it, with its uncertainty, near the truth.
    let d = j["pivot_distances"][0]["distance"].as_f64().unwrap();
    assert!((d - 50.0).abs() < 0.2, "{d}");
    let sd = j["pivot_distances"][0]["distance_sd"].as_f64().unwrap();
    assert!(
        r.dom.contains(&format!(
            "{d:.4}</span><br>± <span class=\"num\">{:.4}</span>",
            1.96 * sd
        )),
        "distance {d:.4} with its 95% interval not shown"
    );
    assert!(r.dom.contains("Pivots (Reference frame)"));
    assert!(r.dom.contains(">ref<"), "reference not named");
    // The residuals, the divots' segments and the reference's two plots are all drawn
    // against time (840 records at 100 Hz).
    assert_eq!(count_text(&r.dom, "time from the first record (s)"), 4);
    assert!(!r.dom.contains("input index"));
}

/// A tool spun about one axis only: exit 3, and the page still says why and shows the
/// coverage with that axis.
#[test]
fn refused_recording_still_writes_the_report() {
    let Some(chromium) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("time,x,y,z,qw,qx,qy,qz\n");
    // Spinning about tool Z, which is also the tip's direction: R tip = tip.
    for k in 0..400 {
        let th = (k as f64 * 0.9 - 180.0).to_radians();
        text += &format!(
            "{},{},{},{},{},0,0,{}\n",
            k as f64 * 0.01,
            10.0,
            20.0,
            30.0 - 150.0,
            (th / 2.0).cos(),
            (th / 2.0).sin()
        );
    }
    let csv = dir.path().join("spin_only.csv");
    std::fs::write(&csv, text).unwrap();
    let page = dir.path().join("refused.html");
    let o = run(&["calibrate", s(&csv), "--report", s(&page)]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let r = render(&chromium, &page, &dir.path().join("refused.png"), 1800);
    assert_self_contained(&std::fs::read_to_string(&page).unwrap());
    assert_eq!(figure_titles(&r.dom), ["Orientation coverage"]);
    assert_figures_complete(&r.dom);
    let v = verdict(&r.dom);
    assert_eq!(v, "Refused: the tool rotated about a single axis only");
    assert!(r.dom.contains("every pose pointed here"));
    assert!(r
        .dom
        .contains("tool +Z, the one axis the tool turned about"));
    assert!(r.dom.contains("400 read, 400 usable"));

    // Two divots without --multi-pivot, the tip at the second with no transit: refused
    // as a divot that moved; the page shows the residuals of the plain least-squares
    // fit it refused.
    let (a, _) = simulate(dir.path(), "a", &["--poses", "400", "--pivot", "0,0,0"]);
    let (b, _) = simulate(
        dir.path(),
        "b",
        &["--poses", "400", "--seed", "2", "--pivot", "50,0,0"],
    );
    let text = std::fs::read_to_string(&a).unwrap()
        + &std::fs::read_to_string(&b)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| format!("{l}\n"))
            .collect::<String>();
    let two = dir.path().join("two.csv");
    std::fs::write(&two, text).unwrap();
    let page = dir.path().join("two_divots.html");
    let o = run(&["calibrate", s(&two), "--report", s(&page)]);
    assert_eq!(o.status.code(), Some(3));
    let r = render(&chromium, &page, &dir.path().join("two_divots.png"), 2600);
    assert_eq!(
        figure_titles(&r.dom),
        [
            "Residual per pose over time (plain least squares; refused)",
            "Residual histogram (plain least squares; refused)",
            "Orientation coverage"
        ]
    );
    assert_figures_complete(&r.dom);
    assert_eq!(
        verdict(&r.dom),
        "Refused: the divot moved during the recording"
    );
}

/// `--live`: the page is written when the run ends, from the poses received.
#[test]
fn live_run_writes_the_report_at_the_end() {
    use pivotcal_live::testing::{pivoting_poses, serve_vrpn, VrpnScript};
    use pivotcal_live::vrpn::Mode;
    let Some(chromium) = chromium() else { return };
    let tip = [0.01, -0.02, 0.18];
    let pivot = [1.2, -0.4, 2.1];
    let reports = vrpn_reports(&pivoting_poses(400, tip, pivot), 1.0e9, 0.01);
    let script = VrpnScript {
        tracker: "Tracker0".into(),
        reports,
        per_datagram: 4,
        decoys: false,
        cut_after: None,
    };
    let (port, server) = serve_vrpn(Mode::Udp, script);
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("live.html");
    let source = format!("vrpn://Tracker0@127.0.0.1:{port}");
    let o = run(&[
        "calibrate",
        "--live",
        &source,
        "--poses",
        "400",
        "--json",
        "--max-reconnects",
        "0",
        "--report",
        s(&page),
    ]);
    server.join().unwrap().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&o);
    let r = render(&chromium, &page, &dir.path().join("live.png"), 3400);
    assert_self_contained(&std::fs::read_to_string(&page).unwrap());
    assert_eq!(figure_titles(&r.dom), BASIC);
    assert_figures_complete(&r.dom);
    assert_tip(&r.dom, &j, &tip, 1e-6);
    assert!(r.dom.contains(&format!("{source} (live)")));
    assert!(r.dom.contains("400 read, 400 used"));
}

/// The page's size is bounded: 20,000 and 200,000 poses give the same size within a
/// few percent, well under 2 MB. (The longer recording is the shorter one ten times over
/// with fresh times: simulating 200,000 poses in a debug build takes most of a minute.)
#[test]
fn report_size_does_not_grow_with_the_poses() {
    let dir = tempfile::tempdir().unwrap();
    let (short, _) = simulate(dir.path(), "n20k", &["--poses", "20000", "--seed", "8"]);
    let text = std::fs::read_to_string(&short).unwrap();
    let mut lines = text.lines();
    let mut long = format!("{}\n", lines.next().unwrap());
    let rows: Vec<&str> = lines.collect();
    for k in 0..200_000 {
        let row = rows[k % rows.len()];
        let rest = &row[row.find(',').unwrap()..];
        long += &format!("{:.2}{rest}\n", k as f64 * 0.01);
    }
    let long_path = dir.path().join("n200k.csv");
    std::fs::write(&long_path, long).unwrap();
    let mut sizes = Vec::new();
    for (csv, name) in [(&short, "n20k.html"), (&long_path, "n200k.html")] {
        let page = dir.path().join(name);
        let o = run(&["calibrate", s(csv), "--report", s(&page)]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        sizes.push(std::fs::metadata(&page).unwrap().len() as f64);
    }
    assert!(sizes[1] < 2.0e6, "{sizes:?}");
    assert!(
        (sizes[1] / sizes[0] - 1.0).abs() < 0.05,
        "20k poses: {} bytes, 200k: {} bytes",
        sizes[0],
        sizes[1]
    );
}

/// Calibrates a simulated recording of tip `TIP` and writes the calibration to
/// `cal.json`.
fn stored_calibration(dir: &Path) -> PathBuf {
    let (csv, _) = simulate(
        dir,
        "calibration",
        &["--poses", "2000", "--seed", "3", "--tip", "10,5,180"],
    );
    let cal = dir.join("cal.json");
    let o = run(&["calibrate", s(&csv), "--out", s(&cal)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    cal
}

const TIP: [f64; 3] = [10.0, 5.0, 180.0];

const VERIFY_FIGURES: [&str; 4] = [
    "Residual per pose over time against the stored tip",
    "Residual histogram against the stored tip",
    "Orientation coverage",
    "The change's 95% confidence region",
];

/// The page's numbers are the JSON's, to the digits shown.
fn assert_numbers(dom: &str, id: &str, want: &[f64]) {
    let shown = numbers_of(dom, id);
    assert_eq!(shown.len(), want.len(), "#{id}");
    for (a, b) in shown.iter().zip(want) {
        assert!(
            (a - b).abs() <= 0.00005 + 1e-12,
            "#{id}: page {shown:?}, JSON {want:?}"
        );
    }
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// `verify --report`: an unchanged tip and a tip bent by 1.44 mm (exit 4, the page
/// written all the same) against a stored calibration, each page with the stored tip,
/// the change and its interval as the JSON gives them, near the simulated truth.
#[test]
fn verify_report_shows_the_change() {
    let Some(chromium) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let cal = stored_calibration(dir.path());
    let stored: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    let bent = [10.0, 5.8, 181.2];
    for (name, tip, seed, code, verdict_start) in [
        ("unchanged", TIP, "4", 0, "Unchanged: the tip moved "),
        ("bent", bent, "5", 4, "Changed: the tip moved "),
    ] {
        let tip_arg = format!("{},{},{}", tip[0], tip[1], tip[2]);
        let (csv, _) = simulate(
            dir.path(),
            name,
            &["--poses", "400", "--seed", seed, "--tip", &tip_arg],
        );
        let page = dir.path().join(format!("verify_{name}.html"));
        let o = run(&[
            "verify",
            "--calibration",
            s(&cal),
            s(&csv),
            "--tolerance",
            "0.5",
            "--json",
            "--report",
            s(&page),
        ]);
        assert_eq!(
            o.status.code(),
            Some(code),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let j = json(&o);
        let html = std::fs::read_to_string(&page).unwrap();
        assert_self_contained(&html);
        let r = render(
            &chromium,
            &page,
            &dir.path().join(format!("verify_{name}.png")),
            3600,
        );
        assert_eq!(figure_titles(&r.dom), VERIFY_FIGURES, "{name}");
        assert_figures_complete(&r.dom);
        let v = verdict(&r.dom);
        assert!(v.starts_with(verdict_start), "{name}: {v}");
        assert!(v.contains("tolerance 0.5"), "{v}");
        assert_numbers(&r.dom, "stored-tip", &numbers(&stored["tip"]));
        assert_numbers(&r.dom, "distance", &[j["distance"].as_f64().unwrap()]);
        assert_numbers(&r.dom, "interval", &numbers(&j["interval"]));
        assert_numbers(&r.dom, "change", &numbers(&j["change"]));
        assert_numbers(&r.dom, "tip-now", &numbers(&j["tip"]));
        // The truth: the change of the simulated tip lies in the interval.
        let truth = dist(tip, &numbers(&stored["tip"]));
        let interval = numbers(&j["interval"]);
        assert!(
            interval[0] <= truth && truth <= interval[1],
            "{name}: true change {truth}, interval {interval:?}"
        );
        assert!(
            r.dom.contains(s(&cal)),
            "the stored calibration is not named"
        );
        assert!(r.dom.contains(&format!("{} (", csv.display())) || r.dom.contains(s(&csv)));
        assert!(r.dom.contains("400 read, 400 used, 0 skipped"));
        assert_eq!(count_text(&r.dom, "time from the first record (s)"), 1);
        // The residuals against the stored tip: within the recording's noise for the
        // unchanged tip, far beyond it (most of them) for the bent one.
        assert!(r.dom.contains("noise model's 99.9% limit"));
        assert!(r
            .dom
            .contains("from the divot (the point the stored tip fits best)."));
        assert!(r
            .dom
            .contains("its uncertainty is included in the interval"));
    }
}

/// A check that cannot run (two poses: no noise estimate) exits 3 and still writes its
/// page, saying why and showing the poses it had.
#[test]
fn refused_verify_still_writes_the_report() {
    let Some(chromium) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let cal = stored_calibration(dir.path());
    let (csv, _) = simulate(dir.path(), "short", &["--poses", "2", "--seed", "6"]);
    let page = dir.path().join("verify_refused.html");
    let o = run(&[
        "verify",
        "--calibration",
        s(&cal),
        s(&csv),
        "--report",
        s(&page),
    ]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let r = render(
        &chromium,
        &page,
        &dir.path().join("verify_refused.png"),
        2400,
    );
    assert_self_contained(&std::fs::read_to_string(&page).unwrap());
    assert_eq!(
        figure_titles(&r.dom),
        &VERIFY_FIGURES[..3],
        "the refused check's figures"
    );
    assert_figures_complete(&r.dom);
    assert_eq!(
        verdict(&r.dom),
        "Refused: 2 pose(s): at least 3 are needed to tell a change from the noise"
    );
    assert!(r.dom.contains("2 read, 2 usable"));
    assert!(r.dom.contains("none: the check was refused"));
    // No interval was computed, so the page does not speak of one.
    assert!(!r.dom.contains("included in the interval"));
    assert!(r.dom.contains("the file holds its uncertainty"));
}

/// The daily check on a tracked phantom: a still hold in the divot the calibration was
/// made in, with the tip bent 1.5 mm, against the stored pivot (exit 4). The page adds
/// the reference's motion, and the change it shows is the simulated bend.
#[test]
fn verify_report_in_the_same_divot_of_a_moving_reference() {
    let Some(chromium) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let tip = "10,5,180";
    let (long, _) = simulate(
        dir.path(),
        "phantom",
        &[
            "--poses",
            "1500",
            "--seed",
            "31",
            "--tip",
            tip,
            "--reference-motion",
            "100,20",
        ],
    );
    let cal = dir.path().join("cal.json");
    let o = run(&[
        "calibrate",
        s(&long),
        "--reference",
        "reference",
        "--out",
        s(&cal),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (hold, _) = simulate(
        dir.path(),
        "hold",
        &[
            "--poses",
            "120",
            "--cone",
            "0",
            "--spin",
            "0",
            "--seed",
            "32",
            "--tip",
            "11.5,5,180",
            "--reference-motion",
            "100,20",
        ],
    );
    let page = dir.path().join("verify_reference.html");
    let o = run(&[
        "verify",
        "--calibration",
        s(&cal),
        s(&hold),
        "--reference",
        "reference",
        "--same-divot",
        "--tolerance",
        "0.5",
        "--json",
        "--report",
        s(&page),
    ]);
    assert_eq!(
        o.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j = json(&o);
    let r = render(
        &chromium,
        &page,
        &dir.path().join("verify_reference.png"),
        4200,
    );
    assert_self_contained(&std::fs::read_to_string(&page).unwrap());
    let mut want = VERIFY_FIGURES.to_vec();
    want.push("Reference motion over time");
    assert_eq!(figure_titles(&r.dom), want);
    assert_figures_complete(&r.dom);
    assert!(verdict(&r.dom).starts_with("Changed: the tip moved "));
    let shown = numbers_of(&r.dom, "change");
    assert_numbers(&r.dom, "change", &numbers(&j["change"]));
    assert!(dist([1.5, 0.0, 0.0], &shown) < 0.2, "{shown:?}");
    assert!(r.dom.contains("against the stored pivot (the same divot)"));
    assert!(r.dom.contains(">reference<"), "reference not named");
    // The residuals are measured from the stored pivot, and the caption says which
    // point it is (not both that it could be).
    assert!(r
        .dom
        .contains("with the stored tip, from the stored pivot (checked in the same divot"));
    assert!(!r.dom.contains("fits best"));
}
