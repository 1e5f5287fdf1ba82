//! A test whose peer is missing never passes in silence: on CI (`CI` = `true` or `1`,
//! any case) it fails; elsewhere it is skipped with a notice that plain `cargo test`
//! shows (the harness captures a passing test's `print!` output, not this notice).
//! Checked by running this test binary's own probe test in a child process. Every
//! test binary of the workspace calls the same `peer_missing`, so one check holds for all.

use std::process::Command;

/// A test that calls `peer_missing` when asked to (and passes otherwise).
#[test]
fn probe_missing_peer() {
    if std::env::var_os("PIVOTCAL_PROBE_MISSING_PEER").is_some() {
        // What a peer test does: skip (return) or, on CI, fail.
        let skipped = pivotcal_testkit::peer_missing("the probe's peer");
        assert!(skipped);
    }
}

fn probe(ci: Option<&str>) -> std::process::Output {
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.args(["--exact", "probe_missing_peer", "--test-threads", "1"])
        .env("PIVOTCAL_PROBE_MISSING_PEER", "1")
        .env_remove("CI");
    if let Some(v) = ci {
        c.env("CI", v);
    }
    pivotcal_testkit::run_bounded(c, std::time::Duration::from_secs(120))
}

#[test]
fn a_missing_peer_fails_on_ci_and_is_announced_elsewhere() {
    for ci in ["true", "1", "TRUE", "True"] {
        let o = probe(Some(ci));
        assert!(!o.status.success(), "CI={ci}: a missing peer passed");
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("peer missing on CI: the probe's peer"),
            "CI={ci}: {}",
            String::from_utf8_lossy(&o.stdout)
        );
    }
    for ci in [None, Some("false"), Some("0"), Some("")] {
        let o = probe(ci);
        assert!(
            o.status.success(),
            "CI={ci:?}: {}",
            String::from_utf8_lossy(&o.stdout)
        );
        // Without --nocapture, the notice is still on the terminal (stderr).
        assert!(
            String::from_utf8_lossy(&o.stderr)
                .contains("NOTICE: test skipped, peer missing: the probe's peer"),
            "CI={ci:?}: no notice in {:?}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}
