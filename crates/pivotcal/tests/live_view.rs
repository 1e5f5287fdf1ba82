//! What `calibrate --live` shows: the view redrawn in place on a terminal (run inside
//! tmux, a real terminal emulator, and read back with `capture-pane`), and plain lines
//! when stderr is not a terminal.

mod common;

use common::*;
use pivotcal_live::testing::{serve_vrpn, VrpnScript};
use pivotcal_live::vrpn::wire::PosQuat;
use pivotcal_live::vrpn::Mode;
use pivotcal_trackersim::Scenario;
use std::process::Command;
use std::time::{Duration, Instant};

/// A fake VRPN server (TCP) streaming two simulated hands pivoting two optical styluses,
/// as sensors 0 and 1 of one tracker, interleaved.
fn stream_two(poses: usize) -> (u16, std::thread::JoinHandle<Result<usize, String>>) {
    let hands: Vec<_> = [11, 12]
        .map(|seed| {
            Scenario {
                poses,
                seed,
                ..Scenario::default()
            }
            .generate()
        })
        .into_iter()
        .map(|rec| rec.tool.into_iter().flatten().collect::<Vec<_>>())
        .collect();
    let mut reports = Vec::new();
    for i in 0..hands[0].len().min(hands[1].len()) {
        for (sensor, hand) in hands.iter().enumerate() {
            let p = &hand[i];
            let q = nalgebra::UnitQuaternion::from_matrix(&p.r);
            reports.push((
                1.0e9 + p.time,
                PosQuat {
                    sensor: sensor as i32,
                    position: [p.t.x, p.t.y, p.t.z],
                    quaternion_xyzw: [q.i, q.j, q.k, q.w],
                },
            ));
        }
    }
    serve_vrpn(
        Mode::TcpOnly,
        VrpnScript {
            tracker: "Tracker0".into(),
            reports,
            per_datagram: 2,
            decoys: false,
            cut_after: None,
        },
    )
}

fn have_tmux() -> bool {
    Command::new("tmux")
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// A tmux server of this test's own (its own socket), killed when dropped.
struct Tmux {
    socket: String,
}

impl Tmux {
    fn cmd(&self, args: &[&str]) -> std::process::Output {
        Command::new("tmux")
            .arg("-L")
            .arg(&self.socket)
            .args(args)
            .output()
            .expect("tmux runs")
    }

    fn capture(&self) -> String {
        String::from_utf8_lossy(&self.cmd(&["capture-pane", "-p", "-t", "view"]).stdout)
            .into_owned()
    }

    /// Captures until `ok` holds (or 30 s have passed); returns the last capture.
    fn wait_for(&self, ok: impl Fn(&str) -> bool) -> String {
        let start = Instant::now();
        loop {
            let text = self.capture();
            if ok(&text) || start.elapsed() > Duration::from_secs(30) {
                return text;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.cmd(&["kill-server"]);
    }
}

/// What only the view has: the map's labels and the guidance beside it.
fn shows_view(text: &str) -> bool {
    text.contains("right +x") && text.contains("next: tilt the top of the tool")
}

#[test]
fn the_view_fits_80x24_follows_a_resize_and_ends_cleanly_on_ctrl_c() {
    if !have_tmux() {
        assert!(peer_missing_with("tmux", ".ci/setup-live.sh"));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("answer.txt");
    let rc = dir.path().join("rc.txt");
    let (port, _server) = stream(60_000);
    let command = format!(
        "{} calibrate --live vrpn+tcp://Tracker0@127.0.0.1:{port} --until-ci 0.001 --max-reconnects 0 > {} ; echo $? > {}; sleep 60",
        env!("CARGO_BIN_EXE_pivotcal"),
        out.display(),
        rc.display()
    );
    let tmux = Tmux {
        socket: format!("pivotcal-view-{}", std::process::id()),
    };
    let started = tmux.cmd(&[
        "new-session",
        "-d",
        "-s",
        "view",
        "-x",
        "80",
        "-y",
        "24",
        "bash",
        "-c",
        &command,
    ]);
    assert!(started.status.success(), "{started:?}");
    let text = tmux.wait_for(|t| shows_view(t) && t.contains("tip ["));
    assert!(shows_view(&text), "{text}");
    for line in text.lines() {
        assert!(line.chars().count() <= 80, "{line:?} in\n{text}");
    }
    // Progress towards the target, the map (braille dots and the not yet covered
    // disc), where to tilt, the tip and the residual.
    assert!(
        text.contains("95% radius") && text.contains("-> 0.001 ["),
        "{text}"
    );
    assert!(
        text.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c)) && text.contains('·'),
        "{text}"
    );
    assert!(
        text.contains("to about") && text.contains("(the X)"),
        "{text}"
    );
    assert!(
        text.contains("rms_distance") && text.contains("last poses"),
        "{text}"
    );
    println!("80x24 capture:\n{text}");

    // Too small for the view: one plain progress line instead.
    assert!(tmux
        .cmd(&["resize-window", "-t", "view", "-x", "60", "-y", "16"])
        .status
        .success());
    let small = tmux.wait_for(|t| !shows_view(t) && t.contains("coverage"));
    assert!(!shows_view(&small), "{small}");
    for line in small.lines() {
        assert!(line.chars().count() <= 60, "{line:?} in\n{small}");
    }
    // Back to a larger terminal: the view again, fitting its width.
    assert!(tmux
        .cmd(&["resize-window", "-t", "view", "-x", "100", "-y", "30"])
        .status
        .success());
    let large = tmux.wait_for(shows_view);
    assert!(shows_view(&large), "{large}");
    for line in large.lines() {
        assert!(line.chars().count() <= 100, "{line:?} in\n{large}");
    }

    // Ctrl-C: the view is cleared, the summary is said, and the answer is printed.
    assert!(tmux
        .cmd(&["send-keys", "-t", "view", "C-c"])
        .status
        .success());
    let start = Instant::now();
    while !rc.exists() && start.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(100));
    }
    let code = std::fs::read_to_string(&rc).unwrap_or_default();
    let end = tmux.capture();
    assert_eq!(code.trim(), "0", "{end}");
    assert!(end.contains("stopped by Ctrl-C"), "{end}");
    assert!(
        !end.contains("(the X)"),
        "the view was left on the terminal:\n{end}"
    );
    let answer = std::fs::read_to_string(&out).unwrap();
    assert!(answer.contains("tip"), "{answer}");
}

#[test]
fn without_a_terminal_the_progress_is_plain_lines() {
    let (port, _server) = stream(3000);
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
        "--poses",
        "2500",
        "--max-reconnects",
        "0",
    ]);
    let out = run_bounded(cmd, Duration::from_secs(60));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    // No escape sequences, no view: lines that say the same in words.
    assert!(!err.contains('\u{1b}'), "{err}");
    assert!(!err.contains("(the X)"), "{err}");
    let progress: Vec<&str> = err
        .lines()
        .filter(|l| l.contains(" poses | coverage "))
        .collect();
    assert!(!progress.is_empty(), "{err}");
    let last = progress.last().unwrap();
    assert!(
        last.contains("95% radius") && last.contains("next: tilt the top "),
        "{err}"
    );
}

#[test]
fn two_tools_show_a_block_each_in_80x24_and_end_on_ctrl_c_with_both_answers() {
    if !have_tmux() {
        assert!(peer_missing_with("tmux", ".ci/setup-live.sh"));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("answer.txt");
    let rc = dir.path().join("rc.txt");
    let (port, _server) = stream_two(40_000);
    let command = format!(
        "{} calibrate --live 'vrpn+tcp://Tracker0@127.0.0.1:{port}?sensor=0,1' --until-ci 0.001 --max-reconnects 0 > {} ; echo $? > {}; sleep 60",
        env!("CARGO_BIN_EXE_pivotcal"),
        out.display(),
        rc.display()
    );
    let tmux = Tmux {
        socket: format!("pivotcal-view2-{}", std::process::id()),
    };
    let started = tmux.cmd(&[
        "new-session",
        "-d",
        "-s",
        "view",
        "-x",
        "80",
        "-y",
        "24",
        "bash",
        "-c",
        &command,
    ]);
    assert!(started.status.success(), "{started:?}");
    let both = |t: &str| {
        ["Tracker0 sensor 0: ", "Tracker0 sensor 1: "]
            .iter()
            .all(|name| {
                t.lines()
                    .any(|l| l.starts_with(name) && l.contains("-> 0.001 ["))
            })
            && t.matches("next: tilt the top").count() == 2
    };
    let text = tmux.wait_for(|t| both(t) && t.matches("tip [").count() == 2);
    assert!(both(&text), "{text}");
    assert!(text.contains("2 tools, 0 done"), "{text}");
    for line in text.lines() {
        assert!(line.chars().count() <= 80, "{line:?} in\n{text}");
    }
    println!("80x24 capture, two tools:\n{text}");
    assert!(tmux
        .cmd(&["send-keys", "-t", "view", "C-c"])
        .status
        .success());
    let start = Instant::now();
    while !rc.exists() && start.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(100));
    }
    let end = tmux.capture();
    assert_eq!(
        std::fs::read_to_string(&rc).unwrap_or_default().trim(),
        "0",
        "{end}"
    );
    assert!(end.contains("stopped by Ctrl-C"), "{end}");
    let answer = std::fs::read_to_string(&out).unwrap();
    assert!(
        answer.contains("== tool Tracker0 sensor 0 ==")
            && answer.contains("== tool Tracker0 sensor 1 =="),
        "{answer}"
    );
}
