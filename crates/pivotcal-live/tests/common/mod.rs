//! Helpers shared by the integration tests: the workspace's harness
//! (`pivotcal-testkit`: peers, ports, deadlines) and collecting what a source says.
#![allow(dead_code, unused_imports)]

pub use pivotcal_testkit::{
    have_pyigtl, igtl_example, on_ci, peer_missing, run_bounded, spawn_peer_on_port,
    wait_listening, Peer, ReservedPort,
};

use pivotcal_live::{LiveEvent, LivePose, LiveSource, ReconnectPolicy, SourceSpec};
use std::process::Command;
use std::time::{Duration, Instant};

/// Starts the pyigtl pivot server with `args`; returns it and its port.
pub fn start_pyigtl(args: &[&str]) -> (Peer, u16) {
    pivotcal_testkit::start_pyigtl(args, true)
}

/// A policy for tests: quick retries, bounded.
pub fn test_policy(max_attempts: u32) -> ReconnectPolicy {
    ReconnectPolicy {
        max_attempts: Some(max_attempts),
        initial_delay: Duration::from_millis(100),
        max_delay: Duration::from_millis(300),
        connect_timeout: Duration::from_secs(3),
        wait_for_server: None,
    }
}

/// [`test_policy`] that also waits up to 10 s for a server just started to listen.
pub fn waiting_policy(max_attempts: u32) -> ReconnectPolicy {
    ReconnectPolicy {
        wait_for_server: Some(Duration::from_secs(10)),
        ..test_policy(max_attempts)
    }
}

/// Everything a source said, until it stops by itself, `max_poses` poses arrived, or
/// `limit` passed.
pub struct Collected {
    pub poses: Vec<LivePose>,
    pub events: Vec<LiveEvent>,
}

impl Collected {
    pub fn count(&self, f: impl Fn(&LiveEvent) -> bool) -> usize {
        self.events.iter().filter(|e| f(e)).count()
    }
    pub fn notices(&self) -> Vec<String> {
        self.events
            .iter()
            .filter_map(|e| match e {
                LiveEvent::Notice(n) => Some(n.clone()),
                LiveEvent::Disconnected { reason }
                | LiveEvent::Waiting { reason, .. }
                | LiveEvent::Unreachable { reason, .. } => Some(reason.clone()),
                _ => None,
            })
            .collect()
    }

    /// Panics unless a notice or disconnect reason says `text`.
    #[track_caller]
    pub fn assert_told(&self, text: &str) {
        let told = self.notices();
        assert!(
            told.iter().any(|n| n.contains(text)),
            "nothing says {text:?}: {told:?}"
        );
    }
}

pub fn collect(
    source: &str,
    policy: ReconnectPolicy,
    max_poses: usize,
    limit: Duration,
) -> Collected {
    let spec: SourceSpec = source.parse().unwrap();
    let mut src = LiveSource::new(spec, policy);
    let stop = src.stop_flag();
    let start = Instant::now();
    let mut out = Collected {
        poses: Vec::new(),
        events: Vec::new(),
    };
    while let Some(e) = src.next_event() {
        if let LiveEvent::Pose(p) = &e {
            out.poses.push(p.clone());
        }
        out.events.push(e);
        if out.poses.len() >= max_poses || start.elapsed() > limit {
            stop.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    }
    out
}
