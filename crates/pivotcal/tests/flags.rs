//! Options of `--help` that had no test of their own, each checked against a truth that
//! does not come from the code under test: the simulation's list of slipped poses, the
//! identity of weighted and plain least squares under equal weights, the parameters a
//! phantom simulation was asked for.

mod live_common;

use live_common::{run, simulate};
use serde_json::Value;
use std::path::Path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(args: &[&str]) -> Value {
    let o = run(args);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn indices(v: &Value) -> Vec<u64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect()
}

/// `--threshold X`: the poses farther than X from the pivot are the outliers. Slips are
/// 2-20 mm and the noise 0.2 mm, so with X = 1 the rejected poses are exactly the
/// simulation's slipped ones; with X above every slip, none is rejected and the answer
/// is the plain one.
#[test]
fn threshold_rejects_exactly_the_poses_beyond_it() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(
        dir.path(),
        "slips",
        &["--poses", "300", "--outliers", "0.2", "--seed", "4"],
    );
    let slipped = indices(&truth["slipped"]);
    assert!(slipped.len() > 30);
    for robust in ["ransac", "irls"] {
        let j = json(&[
            "calibrate",
            s(&csv),
            "--json",
            "--robust",
            robust,
            "--threshold",
            "1",
        ]);
        assert_eq!(indices(&j["outliers"]), slipped, "--robust {robust}");
        let tip = (0..3)
            .map(|k| (j["tip"][k].as_f64().unwrap() - truth["tip"][k].as_f64().unwrap()).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(tip < 0.3, "--robust {robust}: tip off by {tip}");
    }
    let plain = json(&["calibrate", s(&csv), "--json", "--robust", "none"]);
    let wide = json(&[
        "calibrate",
        s(&csv),
        "--json",
        "--robust",
        "ransac",
        "--threshold",
        "100",
    ]);
    assert_eq!(indices(&wide["outliers"]), Vec::<u64>::new());
    for k in 0..3 {
        let (a, b) = (
            wide["tip"][k].as_f64().unwrap(),
            plain["tip"][k].as_f64().unwrap(),
        );
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
}

/// `--threshold` with an outlier handling that has no use for it is refused (exit 2,
/// naming both options) rather than ignored, so no one believes a limit was applied.
#[test]
fn threshold_is_refused_where_it_would_be_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "t", &["--poses", "100", "--seed", "2"]);
    for (extra, named) in [
        (&["--robust", "sigma3"][..], "--robust sigma3"),
        (&["--robust", "none"][..], "--robust none"),
        (&["--multi-pivot"][..], "--multi-pivot"),
    ] {
        let mut args = vec!["calibrate", s(&csv), "--json", "--threshold", "2"];
        args.extend_from_slice(extra);
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{named}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("--threshold") && err.contains(named),
            "{named}: {err}"
        );
        assert!(out.stdout.is_empty(), "{named}: an answer was printed");
    }
}

/// `--robust sigma3` (PLUS's rule) through the command: it finds the slips without a
/// threshold, and says which rule it used.
#[test]
fn sigma3_finds_the_slips() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(
        dir.path(),
        "slips",
        &["--poses", "400", "--outliers", "0.1", "--seed", "8"],
    );
    let j = json(&["calibrate", s(&csv), "--json", "--robust", "sigma3"]);
    assert_eq!(j["robust"], "sigma3");
    let out = indices(&j["outliers"]);
    for k in indices(&truth["slipped"]) {
        assert!(out.contains(&k), "slipped pose {k} kept: {out:?}");
    }
    // Clean poses rejected at most at the rule's own rate (3 sigma of a 3D distance).
    assert!(
        out.len() <= truth["slipped"].as_array().unwrap().len() + 8,
        "{out:?}"
    );
}

/// `--seed`: the same seed gives the same answer, byte for byte.
#[test]
fn seed_makes_the_random_methods_repeatable() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(
        dir.path(),
        "slips",
        &["--poses", "300", "--outliers", "0.3", "--seed", "5"],
    );
    for robust in ["ransac", "auto"] {
        let a = run(&[
            "calibrate",
            s(&csv),
            "--json",
            "--robust",
            robust,
            "--seed",
            "17",
        ]);
        let b = run(&[
            "calibrate",
            s(&csv),
            "--json",
            "--robust",
            robust,
            "--seed",
            "17",
        ]);
        assert_eq!(a.status.code(), Some(0));
        assert_eq!(a.stdout, b.stdout, "--robust {robust}");
    }
}

/// `--trans-noise` and `--rot-noise` for `--method weighted`: with no rotation noise (1e-9 deg)
/// every pose has the same weight, so the answer is plain least squares exactly; with
/// a large rotation noise the weights differ and so does the answer.
#[test]
fn given_noise_sets_the_weights_of_weighted() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(
        dir.path(),
        "rec",
        &[
            "--poses",
            "300",
            "--rot-noise",
            "0.2",
            "--cone",
            "40",
            "--seed",
            "6",
        ],
    );
    let plain = json(&["calibrate", s(&csv), "--json", "--robust", "none"]);
    let tip = |j: &Value| [0, 1, 2].map(|k| j["tip"][k].as_f64().unwrap());
    let equal = json(&[
        "calibrate",
        s(&csv),
        "--json",
        "--method",
        "weighted",
        "--robust",
        "none",
        "--trans-noise",
        "0.2",
        "--rot-noise",
        "1e-9",
    ]);
    let (a, b) = (tip(&equal), tip(&plain));
    for k in 0..3 {
        assert!(
            (a[k] - b[k]).abs() < 1e-6,
            "equal weights: {a:?} vs plain {b:?}"
        );
    }
    let weighted = json(&[
        "calibrate",
        s(&csv),
        "--json",
        "--method",
        "weighted",
        "--robust",
        "none",
        "--trans-noise",
        "0.01",
        "--rot-noise",
        "0.5",
    ]);
    let c = tip(&weighted);
    let d = (0..3).map(|k| (c[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    assert!(
        d > 1e-4,
        "weights that differ change the answer: {c:?} vs {b:?}"
    );
}

/// `simulate --divots` with `--divot-spacing`, `--dwell`, `--transit`, `--stationary`:
/// the truth and the recording are what was asked for.
#[test]
fn phantom_simulation_follows_its_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(
        dir.path(),
        "phantom",
        &[
            "--divots",
            "4",
            "--divot-spacing",
            "35",
            "--dwell",
            "60",
            "--transit",
            "25",
            "--stationary",
            "40",
            "--sweep",
            "30",
        ],
    );
    let segs = truth["segments"].as_array().unwrap();
    assert_eq!(segs.len(), 4);
    let first = |k: usize| segs[k]["first"].as_u64().unwrap();
    let last = |k: usize| segs[k]["last"].as_u64().unwrap();
    assert!(
        first(0) >= 40,
        "held still 40 frames before the first divot"
    );
    for k in 0..4 {
        assert_eq!(last(k) - first(k) + 1, 60, "dwell of divot {k}");
        if k > 0 {
            assert_eq!(first(k) - last(k - 1) - 1, 25, "transit before divot {k}");
        }
    }
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count() as u64 - 1;
    assert_eq!(rows, truth["poses"].as_u64().unwrap());
    assert!(
        rows - (last(3) + 1) >= 40,
        "held still 40 frames after the last"
    );
    for d in truth["pivot_distances"].as_array().unwrap() {
        let (from, to) = (d["from"].as_u64().unwrap(), d["to"].as_u64().unwrap());
        if to == from + 1 {
            assert!((d["distance"].as_f64().unwrap() - 35.0).abs() < 1e-9, "{d}");
        }
    }
    // The command finds those divots and distances.
    let j = json(&["calibrate", s(&csv), "--json", "--multi-pivot"]);
    assert_eq!(j["pivots"].as_array().unwrap().len(), 4);
}

/// `digitize` from stdin (`-`) with `--out`: row k is `R_k * tip + t_k` of the
/// calibration's tip, computed here; `--mean` prints the mean of those points, their
/// standard deviation per axis (n - 1), the RMS distance from the mean, and the
/// standard error of the mean (the RMS over the axes of sd / sqrt(n)).
#[test]
fn digitize_from_stdin_to_a_file_and_its_mean_and_spread() {
    use pivotcal_testkit::oracle::read_csv;
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "200", "--seed", "12"]);
    let cal = dir.path().join("cal.json");
    let j = json(&["calibrate", s(&csv), "--json", "--out", s(&cal)]);
    let tip = [0, 1, 2].map(|k| j["tip"][k].as_f64().unwrap());
    let poses = read_csv(&csv);
    let points: Vec<[f64; 3]> = poses.iter().map(|p| p.apply(tip)).collect();

    let out = dir.path().join("tips.csv");
    let input = std::fs::read(&csv).unwrap();
    let o = live_common::run_stdin(
        &["digitize", "--calibration", s(&cal), "--out", s(&out), "-"],
        &input,
    );
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.stdout.is_empty(), "--out: nothing on stdout");
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time,x,y,z"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), points.len());
    for (k, (r, p)) in rows.iter().zip(&points).enumerate() {
        for a in 0..3 {
            assert!((r[1 + a] - p[a]).abs() < 1e-9, "row {k}: {r:?} vs {p:?}");
        }
    }

    let o = live_common::run_stdin(
        &["digitize", "--calibration", s(&cal), "--mean", "-"],
        &input,
    );
    assert_eq!(o.status.code(), Some(0));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let nums = |prefix: &str| -> Vec<f64> {
        let line = text
            .lines()
            .find(|l| l.starts_with(prefix))
            .unwrap_or_else(|| panic!("{text}"));
        line[prefix.len()..]
            .split(|c: char| c.is_whitespace() || c == ';' || c == ',')
            .filter_map(|w| w.parse().ok())
            .collect()
    };
    let n = points.len() as f64;
    let mean = [0, 1, 2].map(|a| points.iter().map(|p| p[a]).sum::<f64>() / n);
    let sd = [0, 1, 2]
        .map(|a| (points.iter().map(|p| (p[a] - mean[a]).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    let rms = (points
        .iter()
        .map(|p| (0..3).map(|a| (p[a] - mean[a]).powi(2)).sum::<f64>())
        .sum::<f64>()
        / n)
        .sqrt();
    let sem = (sd.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
    let shown_mean = nums("mean point (Tracker)");
    let shown_sd = nums("sd per axis");
    let shown = nums("rms distance from mean");
    for a in 0..3 {
        assert!((shown_mean[a] - mean[a]).abs() <= 0.0005 + 1e-9, "{text}");
        assert!(
            (shown_sd[a] - sd[a]).abs() <= 0.00005 + 1e-9,
            "sd {a}: {text}"
        );
    }
    assert!(
        (shown[0] - rms).abs() <= 0.00005 + 1e-9,
        "rms {rms}: {text}"
    );
    assert!(
        (shown[1] - sem).abs() <= 0.000005 + 1e-9,
        "sem {sem}: {text}"
    );
    assert_eq!(shown[2], n, "{text}");
}

/// The poses of `pivotcal_live::testing::pivoting_poses` as a fake VRPN server's script.
fn vrpn_stream(n: usize) -> (u16, std::thread::JoinHandle<Result<usize, String>>) {
    use pivotcal_live::testing::{pivoting_poses, serve_vrpn, VrpnScript};
    use pivotcal_live::vrpn::wire::PosQuat;
    let reports = pivoting_poses(n, [5.0, 3.0, 150.0], [100.0, 20.0, -900.0])
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let q = p.quaternion();
            let t = p.translation();
            (
                1.0e9 + i as f64 * 0.01,
                PosQuat {
                    sensor: 0,
                    position: [t.x, t.y, t.z],
                    quaternion_xyzw: [q.i, q.j, q.k, q.w],
                },
            )
        })
        .collect();
    serve_vrpn(
        pivotcal_live::vrpn::Mode::TcpOnly,
        VrpnScript {
            tracker: "Tracker0".into(),
            reports,
            per_datagram: 1,
            decoys: false,
            cut_after: None,
        },
    )
}

/// `--min-coverage`: with a confidence target met at once, the live run stops as soon
/// as the coverage asked for is seen (long before the stream ends); a coverage no
/// motion can give (170 degrees) is never met, so the run reaches the end of the stream
/// short of its target: exit 2.
#[test]
fn min_coverage_decides_when_a_live_run_stops() {
    let run_live = |coverage: &str| {
        let (port, server) = vrpn_stream(400);
        let o = run(&[
            "calibrate",
            "--live",
            &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
            "--until-ci",
            "1000",
            "--min-coverage",
            coverage,
            "--max-reconnects",
            "0",
            "--json",
        ]);
        let _ = server.join();
        o
    };
    let o = run_live("3");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: Value = serde_json::from_slice(&o.stdout).unwrap();
    let n = j["poses_total"].as_u64().unwrap();
    assert!(n < 400, "stopped at the coverage, after {n} poses");
    let o = run_live("170");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
}

/// `--connect-timeout S`: a server that never answers the handshake ends the run after
/// S seconds (exit 2), not after the default 3 s or a longer timeout.
#[test]
fn connect_timeout_bounds_one_connection_attempt() {
    let dir = tempfile::tempdir().unwrap();
    let silent = live_common::ReservedPort::new().unanswered();
    let attempt = |timeout: &str| {
        let t = std::time::Instant::now();
        let o = run(&[
            "record",
            &format!("igtl://127.0.0.1:{}/X", silent.port()),
            "--connect-timeout",
            timeout,
            "--out",
            s(&dir.path().join("rec.csv")),
        ]);
        (o, t.elapsed())
    };
    let (o, quick) = attempt("0.5");
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // Ten times the timeout asked for, and below the 8 s of the second run.
    assert!(quick < std::time::Duration::from_secs(5), "{quick:?}");
    let (o, slow) = attempt("8");
    assert_eq!(o.status.code(), Some(2));
    assert!(slow >= std::time::Duration::from_secs(8), "{slow:?}");
}

/// Rows whose status is not OK are counted in `outliers` by their input index (and in
/// `skipped`), and `poses_total = poses_used + len(outliers)`.
#[test]
fn status_rows_are_listed_in_outliers() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "120", "--seed", "2"]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let bad = [0usize, 7, 8, 50, 119];
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 {
            out += &format!("{line},status\n");
        } else {
            let st = if bad.contains(&(i - 1)) {
                "MISSING"
            } else {
                "OK"
            };
            out += &format!("{line},{st}\n");
        }
    }
    let f = dir.path().join("status.csv");
    std::fs::write(&f, out).unwrap();
    let j = json(&["calibrate", s(&f), "--json"]);
    assert_eq!(
        indices(&j["outliers"]),
        bad.iter().map(|&b| b as u64).collect::<Vec<_>>()
    );
    assert_eq!(j["poses_total"], 120);
    assert_eq!(j["poses_used"], 115);
    let skipped: u64 = j["skipped"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(skipped, 5, "{}", j["skipped"]);
}

/// A recording of 60,000 poses (beyond any buffer of the readers) through the binary,
/// from a file and from stdin: every pose used, the known tip.
#[test]
fn a_long_recording_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, truth) = simulate(dir.path(), "long", &["--poses", "60000", "--seed", "9"]);
    let j = json(&["calibrate", s(&csv), "--json"]);
    assert_eq!(j["poses_used"], 60000);
    let err = (0..3)
        .map(|k| (j["tip"][k].as_f64().unwrap() - truth["tip"][k].as_f64().unwrap()).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(err < 0.05, "tip off by {err}");
    let o = live_common::run_stdin(&["calibrate", "-", "--json"], &std::fs::read(&csv).unwrap());
    let k: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(k["tip"], j["tip"], "stdin reads the same");
}
