//! Bounded memory against hostile peers and files, through the binary: each run's
//! peak resident memory (the kernel's `ru_maxrss` of that one child, from `wait4`)
//! stays under 64 MiB, and each ends with a clear error or a reconnect.

mod common;

use common::*;
use pivotcal_live::igtl::body::{encode_message, transform_content, twelve_from_pose};
use pivotcal_live::testing::pivoting_poses;
use pivotcal_live::vrpn::wire;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The bound on every run's peak resident memory.
const PEAK_LIMIT_KIB: u64 = 64 * 1024;

struct Measured {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    peak_kib: u64,
}

/// Runs `cmd` to its end (killed past `limit`), reaping it with `wait4` to read its
/// peak resident memory. Linux keeps, in that figure, the high mark of the image that
/// `exec` replaced too, which is this test process's at the spawn: the figure is an
/// upper bound of the child's own peak, and the peers here stream what they send
/// rather than hold it.
#[allow(clippy::zombie_processes)] // reaped by wait4, which std's Child does not see
fn run_measured(mut cmd: Command, limit: Duration) -> Measured {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id() as libc::pid_t;
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value of the plain C struct.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    loop {
        // SAFETY: pid is our child, not reaped elsewhere (std's Child is never waited).
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break;
        }
        assert!(r == 0, "wait4: {}", std::io::Error::last_os_error());
        if start.elapsed() > limit {
            // SAFETY: killing our own unreaped child.
            unsafe { libc::kill(pid, libc::SIGKILL) };
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
    Measured {
        code,
        stdout: out.join().unwrap(),
        stderr: err.join().unwrap(),
        // Linux reports ru_maxrss in KiB.
        peak_kib: usage.ru_maxrss as u64,
    }
}

fn check(m: &Measured, code: i32, says: &[&str]) {
    assert_eq!(m.code, Some(code), "{}", m.stderr);
    for s in says {
        assert!(m.stderr.contains(s), "{s:?} not in: {}", m.stderr);
    }
    assert!(
        m.peak_kib < PEAK_LIMIT_KIB,
        "peak {} KiB: {}",
        m.peak_kib,
        m.stderr
    );
    eprintln!("peak resident memory {} KiB", m.peak_kib);
}

/// What a hostile peer does on one connection; a write error ends it (the client
/// refused the stream, as it should).
type Script = Box<dyn FnOnce(&mut TcpStream) -> std::io::Result<()> + Send>;

/// A script that writes `head`, then `times` times `chunk`.
fn stream(head: Vec<u8>, chunk: Vec<u8>, times: usize) -> Script {
    Box::new(move |s| {
        s.write_all(&head)?;
        for _ in 0..times {
            s.write_all(&chunk)?;
        }
        Ok(())
    })
}

/// A hostile peer: plays one script per connection on an ephemeral loopback port, then
/// closes it. What it sends is made as it is sent, never held whole: the test
/// process's own memory counts in the child's figure (see [`run_measured`]).
fn serve_hostile(scripts: Vec<Script>) -> (u16, std::thread::JoinHandle<()>) {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let thread = std::thread::spawn(move || {
        listener.set_nonblocking(true).unwrap();
        for script in scripts {
            // A client that never comes must not hang the test.
            let deadline = Instant::now() + Duration::from_secs(30);
            let mut s = loop {
                match listener.accept() {
                    Ok((s, _)) => break s,
                    Err(_) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(5))
                    }
                    Err(_) => return,
                }
            };
            s.set_nonblocking(false).unwrap();
            let _ = script(&mut s);
            let _ = s.shutdown(std::net::Shutdown::Write);
            // Reads what the client sent until it hangs up (so closing sends no reset).
            let mut rest = Vec::new();
            let _ = s.set_read_timeout(Some(Duration::from_secs(5)));
            let _ = s.read_to_end(&mut rest);
        }
    });
    (port, thread)
}

/// A TRANSFORM of `device` at `pose`.
fn transform(
    device: &str,
    pose: &pivotcal_core::Pose<pivotcal_core::Tool, pivotcal_core::Tracker>,
) -> Vec<u8> {
    encode_message(
        1,
        "TRANSFORM",
        device,
        1.0e9,
        &transform_content(&twelve_from_pose(pose)),
        &[],
    )
}

/// A message of `type_name` whose header announces a body of `size` bytes.
fn announcing(type_name: &str, size: u64) -> Vec<u8> {
    let mut m = encode_message(1, type_name, "Stylus", 1.0e9, &[], &[]);
    m[42..50].copy_from_slice(&size.to_be_bytes());
    m
}

#[test]
fn an_openigtlink_header_announcing_a_2_to_the_40_byte_body() {
    let junk = vec![0u8; 1 << 20];
    // A TRANSFORM that claims 2^40 bytes, then an IMAGE (a type that is skipped) that
    // claims as much, each followed by a stream of bytes.
    let (port, server) = serve_hostile(vec![
        stream(announcing("TRANSFORM", 1 << 40), junk.clone(), 64),
        stream(announcing("IMAGE", 1 << 40), junk, 64),
    ]);
    let dir = tempfile::tempdir().unwrap();
    let mut cmd = pivotcal();
    cmd.args([
        "record",
        &format!("igtl://127.0.0.1:{port}/Stylus"),
        "--max-reconnects",
        "1",
        "--out",
    ])
    .arg(dir.path().join("rec.csv"));
    let m = run_measured(cmd, Duration::from_secs(60));
    server.join().unwrap();
    check(
        &m,
        2,
        &[
            "a TRANSFORM message from device \"Stylus\" claims a body of 1099511627776 bytes (limit 1048576); refused as corrupt",
            "reconnected",
            "a IMAGE message from device \"Stylus\" claims a body of 1099511627776 bytes (limit 4294967296)",
            "gave up after 1 reconnection attempts",
        ],
    );
}

#[test]
fn a_vrpn_length_field_of_2_to_the_31() {
    let mut hello = wire::cookie().to_vec();
    for (id, kind, name) in [
        (0, wire::SENDER_DESCRIPTION, "Tracker0"),
        (0, wire::TYPE_DESCRIPTION, wire::POS_QUAT_TYPE),
    ] {
        hello.extend(wire::encode_message(
            0.0,
            id,
            kind,
            0,
            &wire::description_payload(name),
        ));
    }
    let mut huge = wire::encode_message(1.0e9, 0, 0, 1, &[0u8; wire::POS_QUAT_SIZE]);
    huge[..4].copy_from_slice(&(1u32 << 31).to_be_bytes());
    hello.extend(huge);
    let (port, server) = serve_hostile(vec![stream(hello, vec![0u8; 1 << 20], 64)]);
    let dir = tempfile::tempdir().unwrap();
    let mut cmd = pivotcal();
    cmd.args([
        "record",
        &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
        "--max-reconnects",
        "0",
        "--out",
    ])
    .arg(dir.path().join("rec.csv"));
    let m = run_measured(cmd, Duration::from_secs(60));
    server.join().unwrap();
    check(
        &m,
        2,
        &[
            "a VRPN message claims a length of 2147483648 bytes (must be 24..1048576); the stream is garbage or out of step",
            "gave up after 0 reconnection attempts",
        ],
    );
}

#[test]
fn endless_metadata() {
    let poses = pivoting_poses(40, [0.0, 0.0, 150.0], [10.0, 20.0, -1000.0]);
    // First an image-metadata message that announces 4 GiB - 1 and streams 256 MiB,
    // then the connection ends mid-message; after the reconnect, tool poses each
    // carrying nearly the 1 MiB a decoded body may hold in v3 metadata.
    let tool_messages: Script = Box::new(move |s| {
        let keys: Vec<(String, String)> = (0..8000)
            .map(|i| (format!("Key{i:05}"), "v".repeat(110)))
            .collect();
        let metadata: Vec<(&str, &str)> =
            keys.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        for (i, p) in poses.iter().enumerate() {
            let m = encode_message(
                2,
                "TRANSFORM",
                "Stylus",
                1.0e9 + i as f64 * 0.01,
                &transform_content(&twelve_from_pose(p)),
                &metadata,
            );
            assert!(m.len() > 1_000_000 && m.len() < (1 << 20) + 58);
            s.write_all(&m)?;
        }
        Ok(())
    });
    let (port, server) = serve_hostile(vec![
        stream(
            announcing("IMGMETA", u32::MAX as u64),
            vec![0u8; 1 << 20],
            256,
        ),
        tool_messages,
    ]);
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args([
        "record",
        &format!("igtl://127.0.0.1:{port}/Stylus"),
        "--poses",
        "40",
        "--max-reconnects",
        "1",
        "--out",
    ])
    .arg(&rec);
    let m = run_measured(cmd, Duration::from_secs(120));
    server.join().unwrap();
    check(
        &m,
        0,
        &[
            "the connection closed in the middle of a message (skipped IMGMETA body from \"Stylus\": 268435456 of 4294967295 bytes received)",
            "reconnected",
            "recorded 40 pose(s)",
        ],
    );
    assert_eq!(read_rows(&rec).len(), 40);
}

#[test]
fn a_million_distinct_device_names() {
    let poses = pivoting_poses(50, [0.0, 0.0, 150.0], [10.0, 20.0, -1000.0]);
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let server = std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        let mut batch = Vec::new();
        for i in 0..1_000_000u32 {
            batch.extend(transform(&format!("Device{i}"), &poses[i as usize % 50]));
            if batch.len() > 1 << 20 {
                s.write_all(&batch).unwrap();
                batch.clear();
            }
        }
        for p in &poses {
            batch.extend(transform("Stylus", p));
        }
        s.write_all(&batch).unwrap();
        let _ = s.shutdown(std::net::Shutdown::Write);
        // Reads what the client sent until it hangs up (so closing sends no reset).
        let mut sink = Vec::new();
        let _ = s.read_to_end(&mut sink);
    });
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args([
        "record",
        &format!("igtl://127.0.0.1:{port}/Stylus"),
        "--max-reconnects",
        "0",
        "--out",
    ])
    .arg(&rec);
    let m = run_measured(cmd, Duration::from_secs(300));
    server.join().unwrap();
    // The server closed after its last pose: the run ends there, with all 50 poses.
    check(
        &m,
        2,
        &[
            "also receiving device \"Device0\", ignored (using \"Stylus\")",
            "also receiving more than 256 other devices; no more are named (using \"Stylus\")",
            "the server closed the connection",
            "the 50 received are in",
        ],
    );
    assert!(
        !m.stderr.contains("\"Device300\""),
        "every device named: {} bytes of stderr",
        m.stderr.len()
    );
    assert_eq!(read_rows(&rec).len(), 50);
    let _ = m.stdout;
}

#[test]
fn a_plus_header_line_of_1_gb() {
    // A sparse file: the header's fourth line runs on for a GiB of NUL bytes that take
    // no disk space.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.mha");
    let mut f = std::fs::File::create(&path).unwrap();
    f.write_all(
        b"ObjectType = Image\nNDims = 3\nSeq_Frame0000_StylusToTrackerTransform = 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\nSeq_Frame0000_Comment = ",
    )
    .unwrap();
    f.set_len(1 << 30).unwrap();
    drop(f);
    let mut cmd = pivotcal();
    cmd.arg("calibrate").arg(&path);
    let m = run_measured(cmd, Duration::from_secs(120));
    check(&m, 2, &["huge.mha", "line 4 is longer than 16 MiB"]);
}

/// A level-5 MAT-file header (116 bytes of text, subsystem offset, version, "IM").
fn mat_header() -> Vec<u8> {
    let mut out = vec![b' '; 116];
    out[..19].copy_from_slice(b"MATLAB 5.0 MAT-file");
    out.extend_from_slice(&[0; 8]);
    out.extend_from_slice(&0x0100u16.to_le_bytes());
    out.extend_from_slice(b"IM");
    out
}

/// A zlib stream that inflates to `n` zero bytes (rounded up to 258), written by hand
/// from RFC 1950/1951: one final block of fixed Huffman codes, a literal 0 and then
/// back-references of length 258 at distance 1 (13 bits each), so a few MB inflate to
/// more than a GiB. The stream ends early (no end-of-block, no Adler-32): a reader that
/// inflates it all never gets there.
fn zlib_bomb(n: u64) -> Vec<u8> {
    struct Bits {
        out: Vec<u8>,
        acc: u64,
        len: u32,
    }
    impl Bits {
        /// `count` bits of `v`, least significant first (deflate's header fields).
        fn lsb(&mut self, v: u64, count: u32) {
            self.acc |= v << self.len;
            self.len += count;
            while self.len >= 8 {
                self.out.push(self.acc as u8);
                self.acc >>= 8;
                self.len -= 8;
            }
        }
        /// A Huffman code of `count` bits, most significant first.
        fn code(&mut self, v: u64, count: u32) {
            for i in (0..count).rev() {
                self.lsb((v >> i) & 1, 1);
            }
        }
    }
    let mut b = Bits {
        out: vec![0x78, 0x01],
        acc: 0,
        len: 0,
    };
    b.lsb(1, 1); // BFINAL
    b.lsb(1, 2); // BTYPE 01: fixed codes
    b.code(0x30, 8); // literal 0
    for _ in 0..n.div_ceil(258) {
        b.code(0b1100_0101, 8); // length symbol 285: 258 bytes
        b.code(0, 5); // distance code 0: distance 1
    }
    b.lsb(0, 7);
    b.out
}

/// A MAT-file too large to be read into memory whole (2 GiB, sparse) is refused before
/// it is read.
#[test]
fn a_mat_file_of_2_gib() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.mat");
    let mut f = std::fs::File::create(&path).unwrap();
    f.write_all(&mat_header()).unwrap();
    f.set_len(2 << 30).unwrap();
    drop(f);
    let mut cmd = pivotcal();
    cmd.arg("calibrate").arg(&path);
    let m = run_measured(cmd, Duration::from_secs(120));
    check(
        &m,
        2,
        &["huge.mat", "2147483648 bytes", "save the poses as CSV"],
    );
}

/// A compressed variable of a few MB that inflates past a GiB (a zlib bomb) is refused
/// while it is inflated and counted, not after it is held in memory.
#[test]
fn a_mat_variable_that_inflates_past_a_gib() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bomb.mat");
    let stream = zlib_bomb((1 << 30) + (64 << 20));
    assert!(stream.len() < 8 << 20, "{} bytes", stream.len());
    let mut bytes = mat_header();
    bytes.extend_from_slice(&15u32.to_le_bytes()); // miCOMPRESSED
    bytes.extend_from_slice(&(stream.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&stream);
    std::fs::write(&path, bytes).unwrap();
    let mut cmd = pivotcal();
    cmd.arg("calibrate").arg(&path);
    let m = run_measured(cmd, Duration::from_secs(120));
    check(
        &m,
        2,
        &["bomb.mat", "variable 1", "inflates past 1073741824 bytes"],
    );
}
