//! What `calibrate --live` shows while the user pivots.
//!
//! On a terminal of at least [`MIN_COLS`] x [`MIN_ROWS`], a few lines redrawn in place
//! (through the session's indicatif progress display, which already redraws in place,
//! prints news above itself and clears itself at the end): the progress towards the
//! stop, a map of the tilt directions covered, where to tilt next, the tip with its
//! radius, the residual now against the run's, and the news. Otherwise (a pipe, a log
//! file, a terminal too small) one plain line a second.
//!
//! The map is the engine's [`TiltMap`]: the tilts of the tool's top around the mean
//! shaft direction in an equal-area projection, drawn in braille dots (2 x 4 per
//! character), `·` where the disc has no pose yet, `X` where the guidance asks for.

use crate::session::LiveSession;
use pivotcal_engine::guide::{Side, TiltMap};
use pivotcal_engine::LiveStatus;
use std::collections::VecDeque;

/// The narrowest terminal the view fits.
pub const MIN_COLS: u16 = 70;
/// The lowest terminal the view fits (its lines, a connection line, the cursor's).
pub const MIN_ROWS: u16 = 18;
/// The map's size in characters (braille: twice as many dots across, four times down,
/// so the disc is round on a terminal's cells).
const MAP_COLS: usize = 18;
const MAP_ROWS: usize = 9;
/// News lines kept on the view.
const NOTES: usize = 3;

/// The view's state between redraws: the news so far.
#[derive(Default)]
pub struct Shown {
    notes: VecDeque<String>,
}

impl Shown {
    /// Says `text` as it happens (above the view, so it stays in the scrollback) and
    /// keeps it on the view.
    pub fn note(&mut self, session: &LiveSession, text: String) {
        session.say(&format!("warning: {text}"));
        if self.notes.len() == NOTES {
            self.notes.pop_front();
        }
        self.notes.push_back(text);
    }

    /// Redraws: the view when the terminal holds it, else the plain line.
    pub fn draw(&self, session: &mut LiveSession, status: &LiveStatus, poses: Option<u64>) {
        let notes: Vec<&str> = self.notes.iter().map(String::as_str).collect();
        let lines = session
            .terminal_size()
            .and_then(|size| render(status, session.elapsed(), &notes, size));
        match lines {
            Some(text) => session.show_view(text),
            None => {
                session.hide_view(poses);
                session.set_message(plain(status));
            }
        }
    }
}

/// One tool of a run of several, as the view shows it.
pub struct ToolShown<'a> {
    /// The device's name.
    pub device: &'a str,
    /// Its calibration's state.
    pub status: LiveStatus,
    /// Why it stopped, once it did (it takes no more poses).
    pub stopped: Option<String>,
}

impl Shown {
    /// Redraws a run of several tools: a compact block per tool when the terminal holds
    /// them, else one plain line per tool, each naming its tool.
    pub fn draw_many(
        &self,
        session: &mut LiveSession,
        tools: &[ToolShown<'_>],
        poses: Option<u64>,
    ) {
        let notes: Vec<&str> = self.notes.iter().map(String::as_str).collect();
        let lines = session
            .terminal_size()
            .and_then(|size| render_many(tools, session.elapsed(), &notes, size));
        match lines {
            Some(text) => session.show_view(text),
            None => {
                session.hide_view(poses);
                let lines = tools.iter().map(plain_tool).collect();
                session.set_messages(lines);
            }
        }
    }
}

/// One tool's plain line: its name, its poses, and [`plain`] (or why it stopped).
pub fn plain_tool(t: &ToolShown<'_>) -> String {
    let done = t
        .stopped
        .as_ref()
        .map(|s| format!(" | done: {s}"))
        .unwrap_or_default();
    format!(
        "{}: {} poses {}{done}",
        t.device,
        t.status.poses,
        plain(&t.status)
    )
}

/// Rows a tool's block takes in [`render_many`].
const TOOL_ROWS: usize = 3;

/// The lines of a run of several tools for a terminal of `(cols, rows)`: the time,
/// then per tool its progress towards its own stop, its tip and residual, and where to
/// tilt it next; `None` when they do not fit.
pub fn render_many(
    tools: &[ToolShown<'_>],
    elapsed: f64,
    notes: &[&str],
    (cols, rows): (u16, u16),
) -> Option<String> {
    let needed = 1 + tools.len() * TOOL_ROWS + notes.len() + 2;
    if cols < MIN_COLS || usize::from(rows) < needed {
        return None;
    }
    let width = usize::from(cols) - 1;
    let spin = SPINNER[(elapsed * 10.0) as usize % SPINNER.len()];
    let done = tools.iter().filter(|t| t.stopped.is_some()).count();
    let mut lines = vec![format!(
        "{spin} {elapsed:.0} s  {} tools, {done} done (each stops on its own; Ctrl-C stops all)",
        tools.len()
    )];
    for t in tools {
        let s = &t.status;
        let mut head = format!("{}: {} poses", t.device, s.poses);
        if let Some(target) = s.rule.until_ci {
            let (radius, fraction) = match s.radius {
                Some(r) if r > 0.0 => (format!("{r:.3}"), (target / r).powi(2).min(1.0)),
                _ => ("--".into(), 0.0),
            };
            let quick = if s.radius_is_full { "" } else { "~" };
            head += &format!(
                "  95% radius {quick}{radius} -> {target} {} {:.0}%",
                bar(fraction, 10),
                fraction * 100.0
            );
        }
        if let Some(n) = s.rule.poses {
            head += &format!("  {}/{n} poses", s.poses);
        }
        lines.push(head);
        let mut tip = format!("  {}", tip_line(s));
        if let Some(run) = s.rms_distance {
            tip += &format!("  rms {run:.3}");
        }
        lines.push(tip);
        lines.push(match (&t.stopped, &s.guidance) {
            (Some(why), _) => format!("  done: {why}"),
            (None, Some(g)) => format!("  next: {g}"),
            (None, None) => "  next: tilt the tool in every direction".into(),
        });
    }
    lines.extend(notes.iter().map(|n| format!("! {n}")));
    let lines: Vec<String> = lines
        .iter()
        .map(|l| l.trim_end().chars().take(width).collect())
        .collect();
    Some(lines.join("\n"))
}

/// The one-line form: coverage, tip, radius, residuals and where to tilt next.
pub fn plain(s: &LiveStatus) -> String {
    let c = s.coverage_deg;
    let mut line = format!("| coverage {:.1}/{:.1}/{:.1} deg", c[0], c[1], c[2]);
    if let (Some(t), Some(r)) = (s.tip, s.radius) {
        line += &format!(
            " | tip [{:.3} {:.3} {:.3}] 95% radius {:.3}",
            t.x, t.y, t.z, r
        );
    }
    if let Some(target) = s.rule.until_ci {
        line += &format!(" of {target}");
    }
    if let (Some(run), Some(now)) = (s.rms_distance, s.recent_rms_distance) {
        line += &format!(" | rms_distance {run:.3} (last poses {now:.3})");
    }
    if let Some(g) = &s.guidance {
        line += &format!(" | next: {g}");
    }
    line
}

/// The view's lines for a terminal of `(cols, rows)`, or `None` when it does not fit.
pub fn render(
    s: &LiveStatus,
    elapsed: f64,
    notes: &[&str],
    (cols, rows): (u16, u16),
) -> Option<String> {
    if cols < MIN_COLS || rows < MIN_ROWS {
        return None;
    }
    // The last column is left empty: a terminal wraps a line that fills it.
    let width = usize::from(cols) - 1;
    let mut lines = vec![header(s, elapsed), tip_line(s), residual_line(s)];
    let map = map_block(s.map.as_ref(), s.guidance.as_ref().map(|g| g.target));
    let panel = panel(s, notes);
    let map_width = map.first().map_or(0, |l| l.chars().count());
    for i in 0..map.len().max(panel.len()) {
        let left = map.get(i).cloned().unwrap_or_default();
        let pad = map_width - left.chars().count();
        let right = panel.get(i).map_or("", String::as_str);
        lines.push(format!("{left}{}  {right}", " ".repeat(pad)));
    }
    let lines: Vec<String> = lines
        .iter()
        .map(|l| l.trim_end().chars().take(width).collect())
        .collect();
    Some(lines.join("\n"))
}

const SPINNER: [char; 10] = ['⠋', '⠙', '⠹', '⠸', '⠼', '⠴', '⠦', '⠧', '⠇', '⠏'];

/// Progress towards each stop the rule has.
fn header(s: &LiveStatus, elapsed: f64) -> String {
    let spin = SPINNER[(elapsed * 10.0) as usize % SPINNER.len()];
    let mut line = format!("{spin} {elapsed:.0} s  {} poses", s.poses);
    if let Some(target) = s.rule.until_ci {
        let (radius, fraction) = match s.radius {
            Some(r) if r > 0.0 => (format!("{r:.3}"), (target / r).powi(2).min(1.0)),
            _ => ("--".into(), 0.0),
        };
        let quick = if s.radius_is_full { "" } else { "~" };
        line += &format!(
            "  95% radius {quick}{radius} -> {target} {} {:.0}%",
            bar(fraction, 16),
            fraction * 100.0
        );
    }
    if let Some(n) = s.rule.poses {
        line += &format!("  {}/{n} poses", s.poses);
    }
    if let Some(t) = s.rule.seconds {
        line += &format!("  {:.0}/{t} s", elapsed.min(t));
    }
    if s.rule == Default::default() {
        line += "  (Ctrl-C stops)";
    }
    line
}

fn bar(fraction: f64, width: usize) -> String {
    let full = ((fraction.clamp(0.0, 1.0) * width as f64).round() as usize).min(width);
    format!("[{}{}]", "█".repeat(full), "░".repeat(width - full))
}

fn tip_line(s: &LiveStatus) -> String {
    match (s.tip, s.radius) {
        (Some(t), Some(r)) => format!(
            "tip [{:.3} {:.3} {:.3}]  95% radius {r:.3}{}",
            t.x,
            t.y,
            t.z,
            if s.radius_is_full {
                ""
            } else {
                " (least squares; the full calibration follows)"
            }
        ),
        _ => "tip: pivot the tool about its tip, tilting it in every direction".into(),
    }
}

/// The residual of the last poses against the whole run's: the run's is the tracker's
/// noise (with the tip held still), so a recent one well above it is the tip moving.
fn residual_line(s: &LiveStatus) -> String {
    let (Some(run), Some(now)) = (s.rms_distance, s.recent_rms_distance) else {
        return String::new();
    };
    let verdict = if now > 2.0 * run.max(1e-12) {
        "the tip is moving: keep it in the divot"
    } else {
        "at the noise"
    };
    format!("rms_distance {run:.3}, last poses {now:.3}: {verdict}")
}

/// The guidance, the coverage and the news, beside the map.
fn panel(s: &LiveStatus, notes: &[&str]) -> Vec<String> {
    let mut out = vec![String::new()];
    match &s.guidance {
        Some(g) => {
            out.push("next: tilt the top of the tool".into());
            let sides: Vec<String> = g
                .sides
                .iter()
                .map(|d| {
                    // The side itself in capitals: "TOWARDS the tracker (+z)".
                    let word = d.word();
                    let (side, rest) = word.split_once(' ').unwrap_or((word, ""));
                    let rest = if rest.is_empty() {
                        String::new()
                    } else {
                        format!(" {rest}")
                    };
                    format!("{}{rest} ({})", side.to_uppercase(), d.axis_name())
                })
                .collect();
            out.push(format!("  {}", sides.join(" and ")));
            out.push(format!("  to about {:.0} deg (the X)", g.tilt_deg));
        }
        None => out.push("next: tilt the tool in every direction".into()),
    }
    out.push(String::new());
    let c = s.coverage_deg;
    let need = s.rule.min_coverage_deg.unwrap_or(3.0);
    out.push(format!(
        "coverage {:.0}/{:.0}/{:.0} deg (needs {need})",
        c[0], c[1], c[2]
    ));
    if let Some(m) = &s.map {
        out.push(format!(
            "tilts up to {:.0} deg; edge {:.0}",
            m.max_tilt_deg, m.edge_deg
        ));
    }
    if s.rejected > 0 {
        out.push(format!("{} poses rejected (slips)", s.rejected));
    }
    out.extend(notes.iter().map(|n| format!("! {n}")));
    out
}

fn label(side: Side) -> String {
    let word = match side {
        Side::Towards => "towards",
        Side::Away => "away",
        other => other.word(),
    };
    format!("{word} {}", side.axis_name())
}

/// The map with its four sides labelled.
fn map_block(map: Option<&TiltMap>, target: Option<[f64; 2]>) -> Vec<String> {
    let (h, v) = map.map_or((Side::Right, Side::Up), |m| (m.horizontal, m.vertical));
    let (left, right) = (label(h.opposite()), label(h));
    let gutter = left.chars().count() + 1;
    let centred = |text: String| {
        let n = text.chars().count();
        let pad = gutter + MAP_COLS.saturating_sub(n) / 2;
        format!("{}{text}", " ".repeat(pad))
    };
    let cells = map_cells(map, target);
    let mid = MAP_ROWS / 2;
    let mut out = vec![centred(label(v))];
    for (i, row) in cells.iter().enumerate() {
        let (l, r) = if i == mid {
            (left.as_str(), right.as_str())
        } else {
            ("", "")
        };
        out.push(format!("{l:>w$} {row} {r}", w = gutter - 1));
    }
    out.push(centred(label(v.opposite())));
    let width = out.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    out.iter()
        .map(|l| format!("{l:<width$}"))
        .collect::<Vec<_>>()
}

/// The disc in braille: one dot per pose's tilt (several poses share a dot).
fn map_cells(map: Option<&TiltMap>, target: Option<[f64; 2]>) -> Vec<String> {
    let (dw, dh) = (MAP_COLS * 2, MAP_ROWS * 4);
    let mut dots = vec![vec![false; dw]; dh];
    let to_dot = |p: [f64; 2]| {
        let x = ((p[0] + 1.0) / 2.0 * (dw as f64 - 1.0)).round();
        let y = ((1.0 - p[1]) / 2.0 * (dh as f64 - 1.0)).round();
        (
            x.clamp(0.0, dw as f64 - 1.0) as usize,
            y.clamp(0.0, dh as f64 - 1.0) as usize,
        )
    };
    for p in map.map_or(&[][..], |m| &m.points) {
        let (x, y) = to_dot(*p);
        dots[y][x] = true;
    }
    let target_cell = target.map(|t| {
        let (x, y) = to_dot(t);
        (x / 2, y / 4)
    });
    (0..MAP_ROWS)
        .map(|row| {
            (0..MAP_COLS)
                .map(|col| cell(&dots, row, col, target_cell))
                .collect()
        })
        .collect()
}

fn cell(dots: &[Vec<bool>], row: usize, col: usize, target: Option<(usize, usize)>) -> char {
    if target == Some((col, row)) {
        return 'X';
    }
    // Bits of a braille character: the left column's dots 1-3 and 7, the right's 4-6
    // and 8, top to bottom.
    const BITS: [[u32; 4]; 2] = [[0x01, 0x02, 0x04, 0x40], [0x08, 0x10, 0x20, 0x80]];
    let mut bits = 0;
    for (dx, column) in BITS.iter().enumerate() {
        for (dy, bit) in column.iter().enumerate() {
            if dots[row * 4 + dy][col * 2 + dx] {
                bits |= bit;
            }
        }
    }
    if bits > 0 {
        return char::from_u32(0x2800 + bits).unwrap_or('#');
    }
    // The cell's centre on the unit disc.
    let x = (col as f64 + 0.5) / MAP_COLS as f64 * 2.0 - 1.0;
    let y = (row as f64 + 0.5) / MAP_ROWS as f64 * 2.0 - 1.0;
    if x.hypot(y) > 1.0 {
        ' '
    } else if row == MAP_ROWS / 2 && col == MAP_COLS / 2 {
        '+'
    } else {
        '·'
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use pivotcal_engine::guide::Guidance;
    use pivotcal_engine::StopRule;

    fn status() -> LiveStatus {
        LiveStatus {
            poses: 1234,
            tip: Some(Vector3::new(10.011, -4.985, 150.037)),
            radius: Some(0.2),
            radius_is_full: true,
            rms_distance: Some(0.35),
            recent_rms_distance: Some(0.36),
            coverage_deg: [20.0, 18.0, 9.0],
            rejected: 12,
            map: Some(TiltMap {
                mean_direction: Vector3::z(),
                horizontal: Side::Right,
                vertical: Side::Up,
                edge_deg: 45.0,
                points: vec![[0.0, 0.0], [0.99, 0.0], [0.0, -0.99]],
                max_tilt_deg: 30.0,
            }),
            guidance: Some(Guidance {
                sides: vec![Side::Left, Side::Up],
                target: [-0.5, 0.5],
                tilt_deg: 25.0,
            }),
            rule: StopRule {
                until_ci: Some(0.1),
                ..StopRule::default()
            },
        }
    }

    #[test]
    fn the_view_fits_80_by_24_and_not_60_by_20() {
        let text = render(&status(), 12.0, &["the tip slipped"], (80, 24)).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines.len() <= 16, "{text}");
        assert!(lines.iter().all(|l| l.chars().count() < 80), "{text}");
        assert!(text.contains("LEFT (-x) and UP (+y)"), "{text}");
        assert!(text.contains("[████░░░░░░░░░░░░] 25%"), "{text}");
        assert!(text.contains("! the tip slipped"), "{text}");
        assert!(render(&status(), 12.0, &[], (60, 20)).is_none());
        assert!(render(&status(), 12.0, &[], (80, 12)).is_none());
    }

    #[test]
    fn the_disc_has_its_points_and_the_target() {
        let text = render(&status(), 0.0, &[], (80, 24)).unwrap();
        // The right-hand point is a braille dot at the disc's right edge, the target an
        // X up and to the left of the centre.
        let map_rows: Vec<&str> = text.lines().skip(4).take(MAP_ROWS).collect();
        let mid = map_rows[MAP_ROWS / 2];
        assert!(
            mid.contains("left -x") && mid.contains("right +x"),
            "{text}"
        );
        let x_row = map_rows.iter().position(|r| r.contains('X')).unwrap();
        assert!(x_row < MAP_ROWS / 2, "{text}");
        assert!(map_rows
            .iter()
            .any(|r| r.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c))));
    }
}
