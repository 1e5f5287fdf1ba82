//! [`LiveSource`]: poses of one tool from any source, reconnecting when the server
//! goes away, until a stop flag is raised.
//!
//! The source is a blocking iterator of [`LiveEvent`]s. No call blocks for long
//! (reads wait about 50 ms), so a Ctrl-C handler that sets the flag from
//! [`LiveSource::stop_flag`] ends the iteration promptly and cleanly (the OpenIGTLink
//! client says STP_TDATA before closing).

use crate::event::LiveEvent;
use crate::igtl::{IgtlClient, IgtlOptions};
use crate::select::Selector;
use crate::source::SourceSpec;
use crate::vrpn::VrpnClient;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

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
}

impl Default for ReconnectPolicy {
    fn default() -> Self {
        ReconnectPolicy {
            max_attempts: None,
            initial_delay: Duration::from_millis(250),
            max_delay: Duration::from_secs(2),
            connect_timeout: Duration::from_secs(3),
        }
    }
}

enum Connection {
    Igtl(IgtlClient),
    Vrpn(VrpnClient),
}

/// A live source of poses.
pub struct LiveSource {
    spec: SourceSpec,
    policy: ReconnectPolicy,
    stop: Arc<AtomicBool>,
    selector: Selector,
    conn: Option<Connection>,
    pending: VecDeque<LiveEvent>,
    failures: u32,
    next_attempt: Instant,
    done: bool,
}

impl LiveSource {
    /// A source for `spec`; it connects on the first call to [`LiveSource::next_event`].
    pub fn new(spec: SourceSpec, policy: ReconnectPolicy) -> Self {
        let selector = match &spec {
            SourceSpec::Igtl {
                device,
                reference,
                max_gap,
                ..
            } => Selector::new(device.clone(), reference.clone(), *max_gap),
            SourceSpec::Vrpn {
                tracker, sensor, ..
            } => Selector::new(Some(VrpnClient::label(tracker, *sensor)), None, 0.0),
        };
        LiveSource {
            spec,
            policy,
            stop: Arc::new(AtomicBool::new(false)),
            selector,
            conn: None,
            pending: VecDeque::new(),
            failures: 0,
            next_attempt: Instant::now(),
            done: false,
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
        self.selector.tool()
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    fn connect(&mut self) -> Result<Connection, String> {
        let timeout = self.policy.connect_timeout;
        match &self.spec {
            SourceSpec::Igtl {
                host,
                port,
                resolution_ms,
                ..
            } => {
                let options = IgtlOptions {
                    tdata_resolution_ms: *resolution_ms,
                    start_tdata: true,
                };
                IgtlClient::connect(host, *port, &options, timeout)
                    .map(Connection::Igtl)
                    .map_err(|e| format!("cannot connect to OpenIGTLink server {host}:{port}: {e}"))
            }
            SourceSpec::Vrpn {
                host,
                port,
                tracker,
                sensor,
                mode,
            } => VrpnClient::connect(host, *port, tracker, *sensor, *mode, timeout)
                .map(Connection::Vrpn)
                .map_err(|e| format!("cannot connect to VRPN server {host}:{port}: {e}")),
        }
    }

    fn schedule_retry(&mut self, reason: String) {
        self.failures += 1;
        if let Some(max) = self.policy.max_attempts {
            if self.failures > max {
                self.pending.push_back(LiveEvent::GaveUp {
                    reason: format!("{reason}; gave up after {max} reconnection attempts"),
                });
                self.done = true;
                return;
            }
        }
        let factor = 1u32 << (self.failures - 1).min(16);
        let delay = (self.policy.initial_delay * factor).min(self.policy.max_delay);
        self.next_attempt = Instant::now() + delay;
        self.pending.push_back(LiveEvent::Reconnecting {
            attempt: self.failures,
            delay_seconds: delay.as_secs_f64(),
        });
    }

    fn close(&mut self) {
        match self.conn.take() {
            Some(Connection::Igtl(mut c)) => c.close(),
            Some(Connection::Vrpn(mut c)) => c.close(),
            None => {}
        }
    }

    /// The next event, waiting for it; `None` once stopped or given up.
    pub fn next_event(&mut self) -> Option<LiveEvent> {
        loop {
            if let Some(e) = self.pending.pop_front() {
                return Some(e);
            }
            if self.done {
                return None;
            }
            if self.stopped() {
                self.close();
                self.done = true;
                return None;
            }
            match &mut self.conn {
                None => {
                    let now = Instant::now();
                    if now < self.next_attempt {
                        std::thread::sleep(
                            (self.next_attempt - now).min(Duration::from_millis(50)),
                        );
                        continue;
                    }
                    match self.connect() {
                        Ok(c) => {
                            let peer = match &c {
                                Connection::Igtl(c) => c.peer().to_string(),
                                Connection::Vrpn(c) => c.peer().to_string(),
                            };
                            self.failures = 0;
                            self.selector.reset();
                            self.conn = Some(c);
                            self.pending.push_back(LiveEvent::Connected { peer });
                        }
                        Err(reason) => {
                            if self.failures == 0 {
                                self.pending.push_back(LiveEvent::Disconnected {
                                    reason: reason.clone(),
                                });
                            }
                            self.schedule_retry(reason);
                        }
                    }
                }
                Some(conn) => {
                    let result = match conn {
                        Connection::Igtl(c) => c
                            .poll(&mut self.selector, &mut self.pending)
                            .map_err(|e| e.to_string()),
                        Connection::Vrpn(c) => c
                            .poll(&mut self.selector, &mut self.pending)
                            .map_err(|e| e.to_string()),
                    };
                    if let Err(reason) = result {
                        self.close();
                        self.pending.push_back(LiveEvent::Disconnected {
                            reason: reason.clone(),
                        });
                        self.schedule_retry(reason);
                    }
                }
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
