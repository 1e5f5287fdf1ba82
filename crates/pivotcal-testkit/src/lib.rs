//! The test harness of the pivotcal workspace, shared by every test binary (a
//! dev-dependency, never published).
//!
//! - Every spawned process runs under a deadline: [`run_bounded`] and
//!   [`run_bounded_stdin`] wait for it and fail the test if it outlives its deadline
//!   (killing it first), [`spawn_bounded`] gives a running child for tests that signal it,
//!   and [`Peer`] kills a server process when the test ends.
//! - Peers: [`peer_missing`] fails a test whose peer is missing under CI (`CI` set to
//!   `true` or `1`, any case) and otherwise skips it with a notice written to the
//!   terminal.
//! - Ports without a release-and-race: [`ReservedPort`] holds a bound loopback port that
//!   refuses connections until it is handed to a server ([`ReservedPort::listen`]);
//!   [`spawn_peer_on_port`] starts an external server on a port outside the kernel's
//!   ephemeral range and starts it again on another port if it could not bind, checking
//!   that the process listening is the one started.
//! - [`simulate`]: a `pivotcal simulate` recording and its truth.

#![deny(missing_docs)]

use std::collections::HashSet;
use std::io::{Read, Write};
use std::net::{Ipv4Addr, SocketAddrV4, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::Mutex;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The deadline of a single run of the binary when a test gives none: far beyond a
/// debug build's run on a loaded 2-core machine, so only a hang reaches it.
pub const DEADLINE: Duration = Duration::from_secs(120);

/// Whether this run is on CI: `CI` set to `true` or `1`, in any case (what CI
/// services set).
pub fn on_ci() -> bool {
    std::env::var("CI")
        .map(|v| matches!(v.trim().to_ascii_lowercase().as_str(), "true" | "1"))
        .unwrap_or(false)
}

/// True when the peer is missing and the test should return: on CI a missing peer is
/// a failure, never a skip. Elsewhere the skip is announced on the terminal itself
/// (written to stderr directly, which the test harness does not capture, so plain
/// `cargo test` shows it beside the test that passed without running).
pub fn peer_missing(what: &str) -> bool {
    peer_missing_with(what, ".ci/setup-live.sh")
}

/// [`peer_missing`], naming the setup script that installs the peer.
pub fn peer_missing_with(what: &str, setup: &str) -> bool {
    if on_ci() {
        panic!("peer missing on CI: {what} (run {setup})");
    }
    let _ = writeln!(
        std::io::stderr(),
        "NOTICE: test skipped, peer missing: {what} (run {setup}; on CI this fails)"
    );
    true
}

/// Reads a pipe to its end on a thread.
fn drain<R: Read + Send + 'static>(r: Option<R>) -> Option<JoinHandle<Vec<u8>>> {
    r.map(|mut r| {
        std::thread::spawn(move || {
            let mut v = Vec::new();
            let _ = r.read_to_end(&mut v);
            v
        })
    })
}

/// Waits for `child` until `deadline` (polling, so the process is never signalled after
/// it was reaped); `None` if it is still running then.
fn wait_until(child: &mut Child, deadline: Instant) -> Option<ExitStatus> {
    let mut nap = Duration::from_millis(1);
    loop {
        if let Some(status) = child.try_wait().expect("wait for a child process") {
            return Some(status);
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(nap);
        nap = (nap * 2).min(Duration::from_millis(20));
    }
}

fn describe(cmd: &Command) -> String {
    let mut s = cmd.get_program().to_string_lossy().into_owned();
    for a in cmd.get_args() {
        s.push(' ');
        s.push_str(&a.to_string_lossy());
    }
    s
}

/// Runs `cmd` to its end with stdin closed, stdout and stderr captured; fails the test
/// (after killing the process) if it runs past `limit`.
pub fn run_bounded(cmd: Command, limit: Duration) -> Output {
    run_bounded_stdin(cmd, None, limit)
}

/// [`run_bounded`] with `input` written to the process's stdin (then closed); `None`
/// closes stdin at once. A process that stops reading early is not an error.
pub fn run_bounded_stdin(mut cmd: Command, input: Option<&[u8]>, limit: Duration) -> Output {
    let what = describe(&cmd);
    cmd.stdin(if input.is_some() {
        Stdio::piped()
    } else {
        Stdio::null()
    })
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let deadline = Instant::now() + limit;
    let mut child = cmd
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
    let writer = match (input, child.stdin.take()) {
        (Some(bytes), Some(mut sin)) => {
            let bytes = bytes.to_vec();
            Some(std::thread::spawn(move || {
                // The program may stop reading early (an error on line 1): EPIPE is fine.
                let _ = sin.write_all(&bytes);
            }))
        }
        _ => None,
    };
    let out = drain(child.stdout.take());
    let err = drain(child.stderr.take());
    let status = wait_until(&mut child, deadline);
    let Some(status) = status else {
        let _ = child.kill();
        let _ = child.wait();
        let err = err
            .map(|h| h.join().unwrap_or_default())
            .unwrap_or_default();
        panic!(
            "{what} did not finish within {limit:?} (killed); its stderr:\n{}",
            String::from_utf8_lossy(&err)
        );
    };
    if let Some(w) = writer {
        let _ = w.join();
    }
    Output {
        status,
        stdout: out
            .map(|h| h.join().unwrap_or_default())
            .unwrap_or_default(),
        stderr: err
            .map(|h| h.join().unwrap_or_default())
            .unwrap_or_default(),
    }
}

/// A child process running under a deadline, its stdout and stderr captured: for tests
/// that signal it while it runs. It is killed when dropped.
pub struct Bounded {
    child: Child,
    what: String,
    deadline: Instant,
    limit: Duration,
    out: Option<JoinHandle<Vec<u8>>>,
    err: Option<JoinHandle<Vec<u8>>>,
}

/// Starts `cmd` with stdin closed and its output captured; [`Bounded::wait`] fails the
/// test if it is still running `limit` after it started.
pub fn spawn_bounded(mut cmd: Command, limit: Duration) -> Bounded {
    let what = describe(&cmd);
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
    let out = drain(child.stdout.take());
    let err = drain(child.stderr.take());
    Bounded {
        child,
        what,
        deadline: Instant::now() + limit,
        limit,
        out,
        err,
    }
}

impl Bounded {
    /// The process id.
    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// Whether it has exited (without waiting).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.child.try_wait().expect("wait for a child process")
    }

    /// Sends the signal `name` (`INT`, `TERM`, `KILL`, ...) to the process, if it is
    /// still running (a process already reaped is never signalled).
    pub fn signal(&mut self, name: &str) {
        if self.exited().is_some() {
            return;
        }
        let ok = Command::new("kill")
            .args([format!("-{name}"), self.child.id().to_string()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        assert!(ok, "kill -{name} {} failed", self.child.id());
    }

    /// Waits for the end (failing the test past the deadline) and returns its output.
    pub fn wait(mut self) -> Output {
        let status = wait_until(&mut self.child, self.deadline);
        let Some(status) = status else {
            let _ = self.child.kill();
            let _ = self.child.wait();
            panic!(
                "{} did not finish within {:?} (killed)",
                self.what, self.limit
            );
        };
        Output {
            status,
            stdout: self
                .out
                .take()
                .map(|h| h.join().unwrap_or_default())
                .unwrap_or_default(),
            stderr: self
                .err
                .take()
                .map(|h| h.join().unwrap_or_default())
                .unwrap_or_default(),
        }
    }
}

impl Drop for Bounded {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A server process killed (by its own handle, so never another process) when dropped.
pub struct Peer(pub Child);

impl Peer {
    /// Starts `exe` with `args`, stdin closed, stdout discarded, stderr to `stderr`.
    pub fn spawn(exe: &Path, args: &[String], stderr: Stdio) -> Peer {
        let child = Command::new(exe)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(stderr)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", exe.display()));
        Peer(child)
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A loopback port held by a bound socket that does not listen: connections to it are
/// refused, and no other socket (of this or another test) can take the port, until it
/// is handed to a server with [`ReservedPort::listen`].
pub struct ReservedPort {
    socket: socket2::Socket,
    port: u16,
}

impl ReservedPort {
    /// Binds a fresh loopback port (the kernel picks it).
    pub fn new() -> ReservedPort {
        use socket2::{Domain, Protocol, Socket, Type};
        let socket = Socket::new(Domain::IPV4, Type::STREAM, Some(Protocol::TCP))
            .expect("create a TCP socket");
        let addr = SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0);
        socket.bind(&addr.into()).expect("bind a loopback port");
        let port = socket
            .local_addr()
            .ok()
            .and_then(|a| a.as_socket())
            .map(|a| a.port())
            .expect("the bound port");
        ReservedPort { socket, port }
    }

    /// The port.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Starts listening on the port (the socket never left the test's hands).
    pub fn listen(self) -> std::io::Result<TcpListener> {
        self.socket.listen(128)?;
        Ok(self.socket.into())
    }

    /// A port whose connection attempts are never answered: it listens with a backlog
    /// of one that one connection (held here) fills and nothing accepts, so the kernel
    /// drops every further handshake and a client's connect waits for its timeout.
    pub fn unanswered(self) -> Unanswered {
        self.socket.listen(0).expect("listen");
        let filler = TcpStream::connect(("127.0.0.1", self.port)).expect("fill the backlog");
        Unanswered {
            port: self.port,
            _listener: self.socket,
            _filler: filler,
        }
    }
}

/// A port that never answers a connection attempt ([`ReservedPort::unanswered`]).
pub struct Unanswered {
    port: u16,
    _listener: socket2::Socket,
    _filler: TcpStream,
}

impl Unanswered {
    /// The port.
    pub fn port(&self) -> u16 {
        self.port
    }
}

impl Default for ReservedPort {
    fn default() -> Self {
        ReservedPort::new()
    }
}

/// Ports this process has handed to peers (never handed out twice).
static HANDED: Mutex<Option<HashSet<u16>>> = Mutex::new(None);

/// The kernel's ephemeral port range, where `bind(:0)` and outgoing connections take
/// their ports.
fn ephemeral_range() -> (u16, u16) {
    std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|t| {
            let mut it = t.split_whitespace().map(|x| x.parse::<u16>().ok());
            Some((it.next()??, it.next()??))
        })
        .unwrap_or((32768, 60999))
}

/// A port for a peer that takes a port number: outside the ephemeral range (so no
/// `bind(:0)` of another test and no outgoing connection is given it), not handed out
/// before by this process, and free when it was picked.
fn peer_port() -> u16 {
    let (lo, hi) = ephemeral_range();
    let (a, b) = if lo > 12000 {
        (10000u32, lo as u32)
    } else {
        (hi as u32 + 1, 65536)
    };
    let mut seed = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
        ^ ((std::process::id() as u64) << 32);
    let mut handed = HANDED.lock().unwrap_or_else(|e| e.into_inner());
    let handed = handed.get_or_insert_with(HashSet::new);
    loop {
        // xorshift64*
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        let port = (a + (seed.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 33) as u32 % (b - a)) as u16;
        if handed.contains(&port) || TcpListener::bind(("127.0.0.1", port)).is_err() {
            continue;
        }
        handed.insert(port);
        return port;
    }
}

/// Socket inodes listening on TCP `port` (IPv4 and IPv6), from `/proc/net`.
fn listening_inodes(port: u16) -> Option<Vec<String>> {
    let mut found = Vec::new();
    let mut any = false;
    for table in ["/proc/net/tcp", "/proc/net/tcp6"] {
        let Ok(text) = std::fs::read_to_string(table) else {
            continue;
        };
        any = true;
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() < 10 || f[3] != "0A" {
                continue;
            }
            let local_port = f[1]
                .rsplit(':')
                .next()
                .and_then(|p| u16::from_str_radix(p, 16).ok());
            if local_port == Some(port) {
                found.push(f[9].to_string());
            }
        }
    }
    any.then_some(found)
}

/// Whether process `pid` holds a socket listening on `port`: `Some(false)` when another
/// process does, `None` when it cannot be told (no `/proc`) and something accepts.
fn listens(pid: u32, port: u16) -> Option<bool> {
    let Some(inodes) = listening_inodes(port) else {
        return TcpStream::connect(("127.0.0.1", port)).ok().map(|_| true);
    };
    if inodes.is_empty() {
        return None;
    }
    let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?;
    let owned = fds.flatten().any(|fd| {
        std::fs::read_link(fd.path())
            .map(|l| {
                let l = l.to_string_lossy();
                inodes.iter().any(|i| l == format!("socket:[{i}]"))
            })
            .unwrap_or(false)
    });
    Some(owned)
}

/// Starts an external server that takes its port as an argument (`make(port)` builds
/// its command) and returns it once it listens, with its port. The port is outside the
/// ephemeral range; a server that exits before listening (the port was taken after it
/// was picked), or a port on which another process listens, is tried again on another
/// port. Fails the test if the server never listens within 30 s.
pub fn spawn_peer_on_port(mut make: impl FnMut(u16) -> Command) -> (Peer, u16) {
    let start = Instant::now();
    let mut tries = Vec::new();
    while start.elapsed() < Duration::from_secs(30) {
        let port = peer_port();
        let mut cmd = make(port);
        let what = describe(&cmd);
        let child = cmd
            .stdin(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
        let mut peer = Peer(child);
        loop {
            if let Some(status) = peer.0.try_wait().ok().flatten() {
                tries.push(format!("{what}: exited ({status}) before listening"));
                break;
            }
            match listens(peer.0.id(), port) {
                Some(true) => return (peer, port),
                Some(false) => {
                    tries.push(format!("{what}: another process listens on {port}"));
                    break;
                }
                None => {}
            }
            if start.elapsed() > Duration::from_secs(30) {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    panic!("no peer listened within 30 s: {tries:?}");
}

/// Waits until something accepts TCP connections on the loopback port (10 s at most).
pub fn wait_listening(port: u16) {
    let start = Instant::now();
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "peer never listened on {port}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Where `.ci/setup-live.sh` puts the built OpenIGTLink examples.
pub fn igtl_example(name: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("PIVOTCAL_IGTL_EXAMPLES")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/pivotcal/igtl-examples"))
        })?;
    let p = dir.join("bin").join(name);
    p.is_file().then_some(p)
}

/// Whether `python3 -c "import MODULES"` works (`modules` comma-separated).
pub fn have_python(modules: &str) -> bool {
    let mut cmd = Command::new("python3");
    cmd.args(["-c", &format!("import {modules}")]);
    succeeds_within(cmd, Duration::from_secs(60))
}

/// Whether `cmd` starts and exits 0 within `limit` (output discarded; a command that
/// cannot start, or is still running then, is killed and counts as a failure): for
/// probing whether a tool is installed.
pub fn succeeds_within(mut cmd: Command, limit: Duration) -> bool {
    let Ok(mut child) = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
    else {
        return false;
    };
    match wait_until(&mut child, Instant::now() + limit) {
        Some(status) => status.success(),
        None => {
            let _ = child.kill();
            let _ = child.wait();
            false
        }
    }
}

/// Whether pyigtl and numpy import.
pub fn have_pyigtl() -> bool {
    have_python("pyigtl, numpy")
}

/// Runs `BIN simulate --out DIR/NAME.csv --truth DIR/NAME.truth.json EXTRA...` and
/// returns the recording's path and the truth it wrote.
pub fn simulate(
    bin: &Path,
    dir: &Path,
    name: &str,
    extra: &[&str],
) -> (PathBuf, serde_json::Value) {
    let csv = dir.join(format!("{name}.csv"));
    let truth = dir.join(format!("{name}.truth.json"));
    let mut cmd = Command::new(bin);
    cmd.arg("simulate")
        .arg("--out")
        .arg(&csv)
        .arg("--truth")
        .arg(&truth)
        .args(extra);
    let o = run_bounded(cmd, DEADLINE);
    assert!(
        o.status.success(),
        "simulate {extra:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let t = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap())
        .expect("the truth file is JSON");
    (csv, t)
}

/// Rows of a recorded CSV (`time,x,y,z,qw,qx,qy,qz`, the header checked), each with 8
/// numbers; fails the test on a row that is not whole.
pub fn read_rows(path: &Path) -> Vec<[f64; 8]> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time,x,y,z,qw,qx,qy,qz"));
    lines
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.parse().unwrap_or_else(|_| panic!("bad field in {l:?}")))
                .collect();
            assert_eq!(v.len(), 8, "{l:?}");
            [v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7]]
        })
        .collect()
}

/// A second implementation of the one-step least squares and its figures, written
/// plainly on arrays (no nalgebra, nothing of pivotcal-core): the oracle the library's
/// and the command's answers are compared with.
// Matrix code by index reads as the formulas do.
#[allow(clippy::needless_range_loop)]
pub mod oracle {
    /// A pose as plain arrays: the rotation's rows and the translation.
    #[derive(Clone, Copy, Debug)]
    pub struct PlainPose {
        /// Rotation, `r[row][col]`.
        pub r: [[f64; 3]; 3],
        /// Translation.
        pub t: [f64; 3],
    }

    impl PlainPose {
        /// The pose of a unit quaternion `(w, x, y, z)` (normalised here) and a translation.
        pub fn from_quaternion(q: [f64; 4], t: [f64; 3]) -> PlainPose {
            let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
            let [w, x, y, z] = q.map(|v| v / n);
            let r = [
                [
                    1.0 - 2.0 * (y * y + z * z),
                    2.0 * (x * y - w * z),
                    2.0 * (x * z + w * y),
                ],
                [
                    2.0 * (x * y + w * z),
                    1.0 - 2.0 * (x * x + z * z),
                    2.0 * (y * z - w * x),
                ],
                [
                    2.0 * (x * z - w * y),
                    2.0 * (y * z + w * x),
                    1.0 - 2.0 * (x * x + y * y),
                ],
            ];
            PlainPose { r, t }
        }

        /// `R * p + t`.
        pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
            let mut o = self.t;
            for (i, oi) in o.iter_mut().enumerate() {
                for (j, pj) in p.iter().enumerate() {
                    *oi += self.r[i][j] * pj;
                }
            }
            o
        }
    }

    /// The one-step answer and everything derived from it.
    #[derive(Clone, Debug)]
    pub struct Plain {
        /// Tip, tool frame.
        pub tip: [f64; 3],
        /// Pivot, tracker frame.
        pub pivot: [f64; 3],
        /// `sqrt(sum |r|^2 / 3n)`.
        pub rms_component: f64,
        /// `sqrt(sum |r|^2 / n)`.
        pub rms_distance: f64,
        /// `sum |r| / n`.
        pub mean_distance: f64,
        /// `max |r|`.
        pub max_distance: f64,
        /// `sum |r|^2 / (3n - 6)`.
        pub residual_variance: f64,
        /// `residual_variance * (A^T A)^-1` of the stacked system `[R_i, -I] x = -t_i`:
        /// rows and columns 0..3 the tip, 3..6 the pivot.
        pub covariance: [[f64; 6]; 6],
    }

    impl Plain {
        /// The tip's 3x3 covariance.
        pub fn tip_covariance(&self) -> [[f64; 3]; 3] {
            let c = &self.covariance;
            [0, 1, 2].map(|i| [0, 1, 2].map(|j| c[i][j]))
        }
        /// The pivot's 3x3 covariance.
        pub fn pivot_covariance(&self) -> [[f64; 3]; 3] {
            let c = &self.covariance;
            [3, 4, 5].map(|i| [3, 4, 5].map(|j| c[i][j]))
        }
    }

    /// Inverts a symmetric positive definite matrix by Gauss-Jordan elimination with
    /// partial pivoting.
    pub fn invert<const N: usize>(m: [[f64; N]; N]) -> [[f64; N]; N] {
        let mut a = m;
        let mut inv = [[0.0; N]; N];
        for (i, row) in inv.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        for col in 0..N {
            let p = (col..N)
                .max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))
                .unwrap();
            a.swap(col, p);
            inv.swap(col, p);
            let d = a[col][col];
            assert!(d.abs() > 1e-300, "singular matrix");
            for j in 0..N {
                a[col][j] /= d;
                inv[col][j] /= d;
            }
            for r in 0..N {
                if r != col {
                    let f = a[r][col];
                    for j in 0..N {
                        a[r][j] -= f * a[col][j];
                        inv[r][j] -= f * inv[col][j];
                    }
                }
            }
        }
        inv
    }

    /// Solves `R_i * tip + t_i = pivot` by least squares through the normal equations
    /// of the stacked 3n x 6 system, and computes the figures of its residuals.
    pub fn one_step(poses: &[PlainPose]) -> Plain {
        let mut ata = [[0.0; 6]; 6];
        let mut atb = [0.0; 6];
        for p in poses {
            // Rows k of A: [R[k][0..3], -e_k]; b_k = -t_k.
            for k in 0..3 {
                let mut row = [0.0; 6];
                row[..3].copy_from_slice(&p.r[k]);
                row[3 + k] = -1.0;
                let b = -p.t[k];
                for i in 0..6 {
                    atb[i] += row[i] * b;
                    for j in 0..6 {
                        ata[i][j] += row[i] * row[j];
                    }
                }
            }
        }
        let inv = invert(ata);
        let mut x = [0.0; 6];
        for i in 0..6 {
            for j in 0..6 {
                x[i] += inv[i][j] * atb[j];
            }
        }
        let tip = [x[0], x[1], x[2]];
        let pivot = [x[3], x[4], x[5]];
        let (mut sq, mut sum, mut max) = (0.0f64, 0.0f64, 0.0f64);
        for p in poses {
            let q = p.apply(tip);
            let d2: f64 = (0..3).map(|k| (q[k] - pivot[k]).powi(2)).sum();
            sq += d2;
            sum += d2.sqrt();
            max = max.max(d2.sqrt());
        }
        let n = poses.len() as f64;
        let var = sq / (3.0 * n - 6.0);
        let covariance = inv.map(|row| row.map(|v| v * var));
        Plain {
            tip,
            pivot,
            rms_component: (sq / (3.0 * n)).sqrt(),
            rms_distance: (sq / n).sqrt(),
            mean_distance: sum / n,
            max_distance: max,
            residual_variance: var,
            covariance,
        }
    }

    /// Poses of a `time,x,y,z,qw,qx,qy,qz` CSV (the header skipped).
    pub fn read_csv(path: &std::path::Path) -> Vec<PlainPose> {
        std::fs::read_to_string(path)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                PlainPose::from_quaternion([v[4], v[5], v[6], v[7]], [v[1], v[2], v[3]])
            })
            .collect()
    }

    /// The relative difference `|a - b| / max(|b|, floor)`.
    pub fn rel(a: f64, b: f64, floor: f64) -> f64 {
        (a - b).abs() / b.abs().max(floor)
    }
}

/// How long a peer just started may take to say its port.
pub const PEER_START: Duration = Duration::from_secs(30);

/// Starts the pyigtl pivot server of `pivotcal-live/tests/peers` with `args` (stderr
/// discarded unless `show_stderr`); returns it and the port it printed on its first
/// line (`PORT n`). A server that prints nothing within [`PEER_START`] (stuck importing,
/// or waiting on a port) fails the test instead of hanging it: the line is read on a
/// thread and waited for with a deadline.
pub fn start_pyigtl(args: &[&str], show_stderr: bool) -> (Peer, u16) {
    use std::io::{BufRead, BufReader};
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../pivotcal-live/tests/peers/pyigtl_pivot_server.py"
    );
    let mut child = Command::new("python3")
        .arg(script)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(if show_stderr {
            Stdio::inherit()
        } else {
            Stdio::null()
        })
        .spawn()
        .expect("python3");
    let stdout = child.stdout.take().expect("piped stdout");
    // Dropping the peer (on a panic below) kills the server, which ends the reader.
    let peer = Peer(child);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut line = String::new();
        let got = BufReader::new(stdout).read_line(&mut line).map(|_| line);
        let _ = tx.send(got);
    });
    let line = match rx.recv_timeout(PEER_START) {
        Ok(Ok(line)) => line,
        Ok(Err(e)) => panic!("reading the pyigtl server's port: {e}"),
        Err(_) => panic!("the pyigtl server said nothing within {PEER_START:?}"),
    };
    let port = line
        .trim()
        .strip_prefix("PORT ")
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("the pyigtl server said {line:?}, not its port"));
    (peer, port)
}

/// A fuzz target's entry point: bytes in, no panic whatever they are.
pub type FuzzEntry = fn(&[u8]);

/// Replays the fuzz corpora and crash reproducers under `fuzz/` (`fuzz/corpus/NAME`,
/// `fuzz/reproducers/NAME`) of every target in `targets` through its entry point, on
/// stable: no input may make one panic. Each target must have a corpus (a target
/// renamed or added without one fails). `what` names the entry points in the message.
pub fn replay_fuzz_inputs(targets: &[(&str, FuzzEntry)], what: &str) {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    let mut failed = Vec::new();
    for (name, entry) in targets {
        let mut corpus = 0;
        let mut files = Vec::new();
        for kind in ["corpus", "reproducers"] {
            let Ok(dir) = std::fs::read_dir(fuzz.join(kind).join(name)) else {
                continue;
            };
            for e in dir {
                let p = e.expect("a directory entry").path();
                if p.is_file() {
                    files.push(p);
                    corpus += usize::from(kind == "corpus");
                }
            }
        }
        assert!(corpus > 0, "no corpus for the fuzz target {name}");
        files.sort();
        for f in files {
            let data = std::fs::read(&f).expect("a corpus file");
            if std::panic::catch_unwind(|| entry(&data)).is_err() {
                failed.push(f.display().to_string());
            }
        }
    }
    assert!(failed.is_empty(), "{what} panicked on: {failed:#?}");
}
