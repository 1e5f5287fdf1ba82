//! The browser view of `calibrate --live --view`: a page served on the loopback (or the
//! address asked for) that follows the run — the coverage map filling in, the residuals
//! over time, the 95% radius against the target, the guidance words — and becomes the
//! report page when the run ends.
//!
//! The server is the standard library's `TcpListener` answering two GET routes, one
//! thread per request: the page is for one person at the tracker, so a crate's worth of
//! HTTP (keep-alive, chunking, TLS) would buy nothing. The page needs nothing from the
//! network: its script asks `/live` for the view's fragment three times a second and
//! swaps it in, and reloads itself once the fragment says the report is ready. The
//! first fragment is in the page itself, so a page loaded without running its script
//! shows the run as it was at that moment.
//!
//! A browser that goes away costs nothing: every request is answered on its own thread
//! and a failed write is dropped. A port that cannot be listened on is said once, and
//! the recording goes on without the page.

use pivotcal_engine::LiveStatus;
use std::fmt::Write as _;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

/// The default address: the loopback, a port the system picks.
pub const DEFAULT_ADDR: &str = "127.0.0.1:0";

/// Samples of the residual kept per tool; past this, every other one is dropped, so
/// the plot covers the whole run at a resolution that halves as it grows.
const HISTORY: usize = 600;

/// Points of the coverage map drawn per tool: enough to show its shape.
const MAP_POINTS: usize = 1500;

/// One tool's residuals over time.
#[derive(Default)]
struct History {
    /// (seconds, rms_distance of the run, of the last poses).
    samples: Vec<(f64, f64, f64)>,
    /// Keep one sample in this many (doubles as the history is thinned).
    every: usize,
    seen: usize,
}

impl History {
    fn push(&mut self, sample: (f64, f64, f64)) {
        self.every = self.every.max(1);
        self.seen += 1;
        if !self.seen.is_multiple_of(self.every) {
            return;
        }
        self.samples.push(sample);
        if self.samples.len() >= HISTORY {
            let thinned = self.samples.iter().step_by(2).copied().collect();
            self.samples = thinned;
            self.every *= 2;
        }
    }
}

#[derive(Default)]
struct State {
    /// The view's fragment, as `/live` and the page show it.
    fragment: String,
    histories: Vec<History>,
    /// The report pages of the run (one per tool), once it has ended.
    pages: Vec<(String, String)>,
    done: bool,
}

struct Server {
    url: String,
    state: Mutex<State>,
}

static SERVER: OnceLock<Arc<Server>> = OnceLock::new();

/// Checks an address for `--view` (`HOST:PORT`, `[::1]:PORT`) before anything starts.
pub fn check_addr(addr: &str) -> Result<(), String> {
    let port = addr
        .rsplit_once(':')
        .filter(|(host, _)| !host.is_empty())
        .map(|(_, port)| port);
    match port.map(str::parse::<u16>) {
        Some(Ok(_)) => Ok(()),
        _ => Err(format!(
            "--view {addr}: give the address as HOST:PORT (127.0.0.1:8080, [::1]:8080; 0 as the port lets the system pick one), or --view alone for 127.0.0.1 on a free port"
        )),
    }
}

/// Starts serving the page at `addr`; says where on stderr. When the address cannot be
/// listened on, says why and returns: the recording goes on without the page.
pub fn start(addr: &str) {
    let listener = match TcpListener::bind(addr) {
        Ok(l) => l,
        Err(e) => {
            let why = if e.kind() == std::io::ErrorKind::AddrInUse {
                "the port is in use (another program, or another pivotcal --view); choose another with --view HOST:PORT".to_string()
            } else {
                e.to_string()
            };
            eprintln!(
                "pivotcal: warning: --view {addr}: cannot serve the page: {why}; the recording goes on without it"
            );
            return;
        }
    };
    let url = match listener.local_addr() {
        Ok(a) => format!("http://{a}/"),
        Err(_) => format!("http://{addr}/"),
    };
    eprintln!("pivotcal: live view at {url} (open it in a browser)");
    let server = Arc::new(Server {
        url,
        state: Mutex::new(State {
            fragment: "<p>waiting for the first poses</p>".into(),
            ..State::default()
        }),
    });
    if SERVER.set(server.clone()).is_err() {
        return;
    }
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let server = server.clone();
            std::thread::spawn(move || answer(&server, stream));
        }
    });
}

/// Whether the page is being served.
pub fn active() -> bool {
    SERVER.get().is_some()
}

/// One tool as the page shows it.
pub struct Tool<'a> {
    /// Its name (empty for the source's one tool).
    pub name: &'a str,
    /// Its calibration's state.
    pub status: &'a LiveStatus,
    /// Why it stopped, once it did.
    pub stopped: Option<String>,
}

/// The run's state now, `elapsed` seconds in.
pub fn update(tools: &[Tool<'_>], elapsed: f64) {
    let Some(server) = SERVER.get() else { return };
    let Ok(mut state) = server.state.lock() else {
        return;
    };
    if state.histories.len() < tools.len() {
        state.histories.resize_with(tools.len(), History::default);
    }
    let mut html = String::new();
    for (k, t) in tools.iter().enumerate() {
        if let (Some(run), Some(now)) = (t.status.rms_distance, t.status.recent_rms_distance) {
            state.histories[k].push((elapsed, run, now));
        }
        section(&mut html, t, &state.histories[k], elapsed);
    }
    state.fragment = html;
}

/// The run has ended: its report page (one per tool; `tool` names it among several).
pub fn finish(tool: Option<&str>, page: String) {
    let Some(server) = SERVER.get() else { return };
    if let Ok(mut state) = server.state.lock() {
        state
            .pages
            .push((tool.unwrap_or_default().to_string(), page));
        state.done = true;
    }
}

/// After the run: the page shows the report until Ctrl-C. A run that ended without
/// one (no connection, nothing received) does not wait.
pub fn linger() {
    let Some(server) = SERVER.get() else { return };
    if !server.state.lock().is_ok_and(|s| s.done) {
        return;
    }
    let seen = crate::session::CTRL_C.load(Ordering::SeqCst);
    eprintln!(
        "pivotcal: the page at {} now shows the report; Ctrl-C ends",
        server.url
    );
    while crate::session::CTRL_C.load(Ordering::SeqCst) == seen {
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Answers one request; a browser that went away is no error.
fn answer(server: &Server, mut stream: TcpStream) {
    let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
    let _ = stream.set_write_timeout(Some(Duration::from_secs(5)));
    let mut request = Vec::new();
    let mut buf = [0u8; 2048];
    while !request.windows(4).any(|w| w == b"\r\n\r\n") && request.len() < 16 * 1024 {
        match stream.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => request.extend_from_slice(&buf[..n]),
        }
    }
    let text = String::from_utf8_lossy(&request);
    let path = text
        .lines()
        .next()
        .and_then(|l| l.strip_prefix("GET "))
        .and_then(|l| l.split_whitespace().next())
        .unwrap_or("");
    let (status, body) = route(server, path);
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: text/html; charset=utf-8\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    );
    let _ = stream.write_all(head.as_bytes());
    let _ = stream.write_all(body.as_bytes());
}

fn route(server: &Server, path: &str) -> (&'static str, String) {
    let Ok(state) = server.state.lock() else {
        return ("500 Internal Server Error", String::new());
    };
    let (route, _) = path.split_once('?').unwrap_or((path, ""));
    match route {
        "/" if state.done => match state.pages.as_slice() {
            [(_, page)] => ("200 OK", page.clone()),
            pages => ("200 OK", index(pages)),
        },
        "/" => ("200 OK", page_of(&state.fragment)),
        "/live" if state.done => ("200 OK", "done".into()),
        "/live" => ("200 OK", state.fragment.clone()),
        r => match r
            .strip_prefix("/report/")
            .and_then(|k| k.parse::<usize>().ok())
            .and_then(|k| state.pages.get(k))
        {
            Some((_, page)) => ("200 OK", page.clone()),
            None => ("404 Not Found", "not found".into()),
        },
    }
}

/// The reports of several tools: a link to each.
fn index(pages: &[(String, String)]) -> String {
    let mut links = String::from("<h2>the reports</h2><ul>");
    for (k, (tool, _)) in pages.iter().enumerate() {
        let _ = write!(links, "<li><a href=\"/report/{k}\">{}</a></li>", esc(tool));
    }
    links += "</ul>";
    page_of(&links).replace("<script>", "<script>var done=1;")
}

/// The live page around a fragment of the view.
fn page_of(fragment: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>pivotcal: live calibration</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>pivotcal: live calibration</h1>\n<div id=\"live\">{fragment}</div>\n<script>{SCRIPT}</script>\n</body>\n</html>\n"
    )
}

const STYLE: &str = "body{font-family:sans-serif;margin:1em 2em;color:#222}section{margin-bottom:2em}.row{display:flex;flex-wrap:wrap;gap:2em}.next{font-size:1.6em;font-weight:bold;color:#08306b}.bar{width:24em;height:1em;border:1px solid #888}.bar div{height:100%;background:#1f77b4}svg{border:1px solid #ddd}";

/// Polls `/live` and swaps the fragment in (counting the swaps in the body's
/// `data-updates`); reloads once the report is ready.
const SCRIPT: &str = "(function(){if(typeof done!=='undefined')return;var n=0;function tick(){var x=new XMLHttpRequest();x.open('GET','/live?'+Date.now());x.onload=function(){if(x.status!==200)return;if(x.responseText==='done'){location.reload();return;}document.getElementById('live').innerHTML=x.responseText;document.body.setAttribute('data-updates',++n);};x.onloadend=function(){setTimeout(tick,300);};x.send();}setTimeout(tick,300);})();";

/// One tool's part of the view.
fn section(html: &mut String, t: &Tool<'_>, history: &History, elapsed: f64) {
    let s = t.status;
    let _ = write!(html, "<section>");
    if !t.name.is_empty() {
        let _ = write!(html, "<h2>{}</h2>", esc(t.name));
    }
    let _ = write!(
        html,
        "<p class=\"poses\">{} poses, {elapsed:.0} s</p>",
        s.poses
    );
    let next = match (&t.stopped, &s.guidance) {
        (Some(why), _) => format!("done: {why}"),
        (None, Some(g)) => format!("next: {g}"),
        (None, None) => "next: tilt the tool in every direction".into(),
    };
    let _ = write!(html, "<p class=\"next\">{}</p>", esc(&next));
    radius(html, s);
    let _ = write!(html, "<div class=\"row\">");
    map_svg(html, s);
    residual_svg(html, history);
    let _ = write!(html, "</div></section>");
}

/// The 95% radius against the target, with a bar filling as `(target / radius)^2`.
fn radius(html: &mut String, s: &LiveStatus) {
    let r = s.radius.map_or("--".into(), |r| format!("{r:.3}"));
    let tip = s
        .tip
        .map(|t| format!("tip [{:.3} {:.3} {:.3}], ", t.x, t.y, t.z))
        .unwrap_or_default();
    match (s.rule.until_ci, s.radius) {
        (Some(target), Some(radius)) if radius > 0.0 => {
            let fraction = (target / radius).powi(2).min(1.0);
            let _ = write!(
                html,
                "<p class=\"radius\">{tip}95% radius {r} against the target {target}: {:.0}%</p><div class=\"bar\"><div style=\"width:{:.1}%\"></div></div>",
                fraction * 100.0,
                fraction * 100.0
            );
        }
        _ => {
            let _ = write!(html, "<p class=\"radius\">{tip}95% radius {r}</p>");
        }
    }
}

/// The coverage map: each pose's tilt on the equal-area disc, and the X to aim for.
fn map_svg(html: &mut String, s: &LiveStatus) {
    let size = 260.0;
    let (c, rad) = (size / 2.0, size / 2.0 - 20.0);
    let _ = write!(
        html,
        "<svg class=\"map\" width=\"{size}\" height=\"{size}\" viewBox=\"0 0 {size} {size}\"><circle cx=\"{c}\" cy=\"{c}\" r=\"{rad}\" fill=\"#f4f4f4\" stroke=\"#888\"/>"
    );
    if let Some(m) = &s.map {
        let step = m.points.len().div_ceil(MAP_POINTS).max(1);
        for p in m.points.iter().step_by(step) {
            let _ = write!(
                html,
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"1.5\" fill=\"#1f77b4\"/>",
                c + p[0] * rad,
                c - p[1] * rad
            );
        }
        let (h, v) = (m.horizontal, m.vertical);
        let _ = write!(
            html,
            "<text x=\"{c}\" y=\"14\" text-anchor=\"middle\" font-size=\"11\">{} {}</text><text x=\"{size}\" y=\"{c}\" text-anchor=\"end\" font-size=\"11\">{} {}</text><text x=\"{c}\" y=\"{}\" text-anchor=\"middle\" font-size=\"11\">edge {:.0} deg</text>",
            v.word(),
            v.axis_name(),
            h.word(),
            h.axis_name(),
            size - 4.0,
            m.edge_deg
        );
    }
    if let Some(g) = &s.guidance {
        let (x, y) = (c + g.target[0] * rad, c - g.target[1] * rad);
        let _ = write!(
            html,
            "<text x=\"{x:.1}\" y=\"{y:.1}\" text-anchor=\"middle\" dominant-baseline=\"middle\" font-size=\"20\" fill=\"#d62728\">X</text>"
        );
    }
    let _ = write!(html, "</svg>");
}

/// The residuals over time: the run's RMS distance and that of the last poses.
fn residual_svg(html: &mut String, history: &History) {
    let (w, h) = (420.0, 260.0);
    let _ = write!(
        html,
        "<svg class=\"residuals\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\"><text x=\"6\" y=\"14\" font-size=\"11\">rms_distance over time: the run's (blue), the last poses' (orange)</text>"
    );
    let samples = &history.samples;
    if let (Some(first), Some(last)) = (samples.first(), samples.last()) {
        let top = samples
            .iter()
            .map(|s| s.1.max(s.2))
            .fold(0.0f64, f64::max)
            .max(1e-9);
        let span = (last.0 - first.0).max(1e-9);
        let xy = |t: f64, v: f64| {
            (
                10.0 + (t - first.0) / span * (w - 20.0),
                h - 10.0 - v / top * (h - 40.0),
            )
        };
        for (pick, colour) in [(1usize, "#1f77b4"), (2, "#ff7f0e")] {
            let points: Vec<String> = samples
                .iter()
                .map(|s| {
                    let v = if pick == 1 { s.1 } else { s.2 };
                    let (x, y) = xy(s.0, v);
                    format!("{x:.1},{y:.1}")
                })
                .collect();
            let _ = write!(
                html,
                "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\" points=\"{}\"/>",
                points.join(" ")
            );
        }
        let _ = write!(
            html,
            "<text x=\"{}\" y=\"28\" text-anchor=\"end\" font-size=\"11\">top {top:.3}; now {:.3}, last poses {:.3}</text>",
            w - 6.0,
            last.1,
            last.2
        );
    }
    let _ = write!(html, "</svg>");
}

/// Text for HTML.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    #[test]
    fn addresses_need_a_port() {
        assert!(super::check_addr("127.0.0.1:8080").is_ok());
        assert!(super::check_addr("[::1]:0").is_ok());
        assert!(super::check_addr("127.0.0.1").is_err());
        assert!(super::check_addr(":80").is_err());
        assert!(super::check_addr("host:http").is_err());
    }
}
