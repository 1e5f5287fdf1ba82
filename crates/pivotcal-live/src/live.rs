//! [`LiveSource`]: poses of one tool from a source of any protocol, reconnecting when
//! the server goes away, until a stop flag is raised. A server that never answered is
//! not retried (unless the policy waits for it): that is a wrong address or a server not
//! started, and the source says so ([`LiveEvent::Unreachable`]).
//!
//! The source is a blocking iterator of [`LiveEvent`]s. No call blocks for long
//! (each poll of the connection waits at most about 50 ms), so a Ctrl-C handler
//! that sets the flag from [`LiveSource::stop_flag`] ends the iteration promptly and
//! cleanly (the connection is closed as its protocol says goodbye).

use crate::event::LiveEvent;
use crate::protocol::SourceSpec;
use crate::protocol::{Connection, EventSink};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The longest one poll of a connection waits for data, so that the stop flag is
/// seen this often.
const POLL_WAIT: Duration = Duration::from_millis(50);

/// When and how often to reconnect.
#[derive(Clone, Debug, PartialEq)]
pub struct ReconnectPolicy {
    /// Connection attempts after a failure or disconnect before giving up (`None`:
    /// forever, until stopped).
    pub max_attempts: Option<u32>,
    /// Wait before the first retry; doubles up to `max_delay`.
    pub initial_delay: Duration,
    /// Longest wait between attempts.
    pub max_delay: Duration,
    /// Time allowed for one connection attempt (TCP connect, VRPN connect-back,
    /// cookie).
    pub connect_timeout: Duration,
    /// How long to keep trying while the server has never answered (a server not up
    /// yet): `None` gives up after the first failed attempt, with
    /// [`LiveEvent::Unreachable`]. Reconnecting (`max_attempts`) is for connections
    /// that were made and then lost.
    pub wait_for_server: Option<Duration>,
}

impl Default for ReconnectPolicy {
    fn default() -> Self {
        ReconnectPolicy {
            max_attempts: None,
            initial_delay: Duration::from_millis(250),
            max_delay: Duration::from_secs(2),
            connect_timeout: Duration::from_secs(3),
            wait_for_server: None,
        }
    }
}

/// A live source of poses.
pub struct LiveSource {
    spec: SourceSpec,
    policy: ReconnectPolicy,
    stop: Arc<AtomicBool>,
    sink: EventSink,
    conn: Option<Box<dyn Connection>>,
    failures: u32,
    next_attempt: Instant,
    done: bool,
    /// Whether a connection was ever made.
    connected_once: bool,
    /// When the first connection attempt was made.
    first_attempt: Option<Instant>,
}

impl LiveSource {
    /// A source for `spec`; it connects on the first call to [`LiveSource::next_event`].
    pub fn new(spec: SourceSpec, policy: ReconnectPolicy) -> Self {
        LiveSource {
            sink: EventSink::new(&spec),
            spec,
            policy,
            stop: Arc::new(AtomicBool::new(false)),
            conn: None,
            failures: 0,
            next_attempt: Instant::now(),
            done: false,
            connected_once: false,
            first_attempt: None,
        }
    }

    /// The flag that stops the source (set it from a Ctrl-C handler).
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        self.stop.clone()
    }

    /// Uses an existing flag (e.g. one shared with a Ctrl-C handler) to stop.
    pub fn with_stop_flag(mut self, stop: Arc<AtomicBool>) -> Self {
        self.stop = stop;
        self
    }

    /// The source as given.
    pub fn spec(&self) -> &SourceSpec {
        &self.spec
    }

    /// The device whose poses are used, once known.
    pub fn tool(&self) -> Option<&str> {
        self.sink.tool()
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    fn schedule_retry(&mut self, reason: String) {
        self.failures += 1;
        if let Some(max) = self.policy.max_attempts {
            if self.failures > max {
                self.sink.push(LiveEvent::GaveUp {
                    reason: format!("{reason}; gave up after {max} reconnection attempts"),
                });
                self.done = true;
                return;
            }
        }
        let factor = 1u32 << (self.failures - 1).min(16);
        let delay = (self.policy.initial_delay)
            .checked_mul(factor)
            .unwrap_or(Duration::MAX)
            .min(self.policy.max_delay);
        self.next_attempt = Instant::now() + delay;
        self.sink.push(LiveEvent::Reconnecting {
            attempt: self.failures,
            delay_seconds: delay.as_secs_f64(),
        });
    }

    fn close(&mut self) {
        if let Some(mut c) = self.conn.take() {
            c.close();
        }
    }

    /// The next event, waiting for it; `None` once stopped or given up.
    pub fn next_event(&mut self) -> Option<LiveEvent> {
        loop {
            if let Some(e) = self.sink.pop() {
                return Some(e);
            }
            if self.done {
                return None;
            }
            if self.stopped() {
                self.close();
                // Tool poses held for a reference pose come out first (paired with what
                // is known), so a stop keeps every pose received.
                self.sink.disconnected();
                self.done = true;
                continue;
            }
            let Some(conn) = &mut self.conn else {
                self.connect();
                continue;
            };
            if let Err(reason) = conn.poll(POLL_WAIT, &mut self.sink) {
                self.close();
                self.sink.disconnected();
                self.sink.push(LiveEvent::Disconnected {
                    reason: reason.clone(),
                });
                self.schedule_retry(reason);
            }
        }
    }

    /// Connects when the next attempt is due (otherwise waits a little for it).
    fn connect(&mut self) {
        let now = Instant::now();
        if now < self.next_attempt {
            std::thread::sleep((self.next_attempt - now).min(POLL_WAIT));
            return;
        }
        let timeout = self.policy.connect_timeout.max(Duration::from_millis(1));
        let first = *self.first_attempt.get_or_insert(now);
        match self.spec.connect(timeout) {
            Ok(conn) => {
                self.connected_once = true;
                self.failures = 0;
                self.sink.connected();
                self.sink.push(LiveEvent::Connected {
                    peer: conn.peer().to_string(),
                });
                self.conn = Some(conn);
            }
            Err(reason) if !self.connected_once => {
                // Never connected: a server that is not there, not one that went away.
                let waited = first.elapsed();
                match self.policy.wait_for_server {
                    Some(wait) if waited < wait => {
                        self.failures += 1;
                        let factor = 1u32 << (self.failures - 1).min(16);
                        let delay = (self.policy.initial_delay)
                            .checked_mul(factor)
                            .unwrap_or(Duration::MAX)
                            .min(self.policy.max_delay)
                            .min(wait - waited);
                        self.next_attempt = Instant::now() + delay;
                        self.sink.push(LiveEvent::Waiting {
                            server: self.spec.address(),
                            attempt: self.failures,
                            delay_seconds: delay.as_secs_f64(),
                            reason,
                        });
                    }
                    _ => {
                        self.sink.push(LiveEvent::Unreachable {
                            server: self.spec.address(),
                            hint: self.spec.server_hint(),
                            reason,
                        });
                        self.done = true;
                    }
                }
            }
            Err(reason) => {
                if self.failures == 0 {
                    self.sink.push(LiveEvent::Disconnected {
                        reason: reason.clone(),
                    });
                }
                self.schedule_retry(reason);
            }
        }
    }
}

impl Iterator for LiveSource {
    type Item = LiveEvent;
    fn next(&mut self) -> Option<LiveEvent> {
        self.next_event()
    }
}

impl Drop for LiveSource {
    fn drop(&mut self) {
        self.close();
    }
}
