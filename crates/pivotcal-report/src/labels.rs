//! Labels placed apart: each label goes at the first of a ring of candidate spots
//! around its point, nearest first, whose box is inside the plot and clear of every
//! label placed before it, of every marked point and of the lines drawn between the
//! points; a label pushed away from its point gets a leader line back to it. A line may
//! cross a label when no spot near its point is clear of it (text over a thin line
//! still reads; text under another label does not). Greedy and deterministic, enough
//! for tens of labels.

/// A box in pixels: left, top, right, bottom.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    /// The box of size `w` by `h` centred on `(x, y)`.
    pub(crate) fn centred(x: f64, y: f64, w: f64, h: f64) -> Self {
        Rect {
            x0: x - w / 2.0,
            y0: y - h / 2.0,
            x1: x + w / 2.0,
            y1: y + h / 2.0,
        }
    }

    /// Whether the two boxes share any area.
    #[cfg(test)]
    pub(crate) fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    /// Whether `self` lies inside `o`.
    fn inside(&self, o: &Rect) -> bool {
        self.x0 >= o.x0 && self.x1 <= o.x1 && self.y0 >= o.y0 && self.y1 <= o.y1
    }

    /// The point of the box nearest to `(x, y)`.
    pub(crate) fn nearest(&self, x: f64, y: f64) -> (f64, f64) {
        (x.clamp(self.x0, self.x1), y.clamp(self.y0, self.y1))
    }
}

/// The width in pixels a label of `chars` characters at font size `px` may take: wide
/// enough for the widest common sans-serif faces' digits (0.64 em), with a margin.
pub(crate) fn text_width(chars: usize, px: f64) -> f64 {
    0.64 * px * chars as f64 + 4.0
}

/// The height in pixels of a line of text at font size `px`, with a margin.
pub(crate) fn text_height(px: f64) -> f64 {
    1.25 * px + 2.0
}

/// A label to place: its point, its box's size, and whether the point is one of the
/// marked points (a label beside it, with no leader line, must then be nearer to it
/// than to any other, so it is not read as another's).
pub(crate) struct Wanted {
    pub at: (f64, f64),
    pub size: (f64, f64),
    pub marked: bool,
}

/// Where a label went: its box's centre, and whether it needs a leader line.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Placed {
    pub centre: (f64, f64),
    pub rect: Rect,
    pub leader: bool,
}

/// Gaps (px) between a point and its label's box tried in turn; past the first, a
/// leader line joins them.
const RINGS: [f64; 9] = [9.0, 20.0, 34.0, 50.0, 70.0, 94.0, 124.0, 164.0, 214.0];

/// Rings searched for a spot that no line crosses; past them, a spot clear of labels and
/// markers is taken even if a line crosses it, rather than moving farther away.
const LINE_FREE_RINGS: usize = 2;

/// What crossing a line costs, per pixel of the line inside the box, against a pixel of
/// box overlapping another box or a marker.
const LINE_COST: f64 = 4.0;

/// A straight line drawn in the plot: its two ends (px).
pub(crate) type Line = ((f64, f64), (f64, f64));

/// Places `labels` inside `bounds`, clear of each other, of `obstacles` (the points'
/// markers) and, where a spot near the point allows, of `lines`. A label with no clear
/// spot goes to the spot overlapping least.
pub(crate) fn place(
    labels: &[Wanted],
    obstacles: &[Rect],
    lines: &[Line],
    bounds: Rect,
) -> Vec<Placed> {
    let mut placed: Vec<Placed> = Vec::with_capacity(labels.len());
    for l in labels {
        let spot = best_spot(l, &placed, obstacles, lines, bounds).unwrap_or_else(|| {
            let rect = Rect::centred(l.at.0, l.at.1, l.size.0, l.size.1);
            Placed {
                centre: l.at,
                rect,
                leader: false,
            }
        });
        placed.push(spot);
    }
    placed
}

/// The spot of label `l` given the labels `placed` before it: the first, ring by ring,
/// that overlaps nothing; else the cheapest.
fn best_spot(
    l: &Wanted,
    placed: &[Placed],
    obstacles: &[Rect],
    lines: &[Line],
    bounds: Rect,
) -> Option<Placed> {
    // (overlap area, whole cost, spot)
    let mut best: Option<(f64, f64, Placed)> = None;
    for (ring, gap) in RINGS.iter().enumerate() {
        if ring == LINE_FREE_RINGS && best.as_ref().is_some_and(|b| b.0 == 0.0) {
            break;
        }
        for (dx, dy) in directions(ring) {
            let (w, h) = l.size;
            let centre = (l.at.0 + dx * (gap + w / 2.0), l.at.1 + dy * (gap + h / 2.0));
            let rect = Rect::centred(centre.0, centre.1, w, h);
            if !rect.inside(&bounds) {
                continue;
            }
            let spot = Placed {
                centre,
                rect,
                leader: ring > 0,
            };
            if l.marked && !spot.leader && !nearest_is_own(&rect, l.at, obstacles) {
                continue;
            }
            let clash = placed
                .iter()
                .map(|p| overlap_area(&rect, &p.rect))
                .chain(obstacles.iter().map(|o| overlap_area(&rect, o)))
                .sum::<f64>();
            let crossing: f64 = lines.iter().map(|&(a, b)| inside_length(&rect, a, b)).sum();
            let cost = clash + LINE_COST * crossing;
            if best.as_ref().is_none_or(|b| cost < b.1) {
                best = Some((clash, cost, spot));
            }
            if cost == 0.0 {
                return Some(spot);
            }
        }
    }
    best.map(|b| b.2)
}

/// The length of the segment from `a` to `b` inside `rect` (Liang-Barsky clipping).
pub(crate) fn inside_length(rect: &Rect, a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - rect.x0),
        (dx, rect.x1 - a.0),
        (-dy, a.1 - rect.y0),
        (dy, rect.y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return 0.0;
            }
        } else if p < 0.0 {
            t0 = t0.max(q / p);
        } else {
            t1 = t1.min(q / p);
        }
    }
    if t1 <= t0 {
        return 0.0;
    }
    (t1 - t0) * dx.hypot(dy)
}

/// Whether `rect` is nearer to the point `own` than to any other marked point (by a
/// few pixels at least).
fn nearest_is_own(rect: &Rect, own: (f64, f64), marks: &[Rect]) -> bool {
    let gap = |p: (f64, f64)| {
        let (x, y) = rect.nearest(p.0, p.1);
        (x - p.0).hypot(y - p.1)
    };
    let mine = gap(own);
    marks
        .iter()
        .map(|m| (0.5 * (m.x0 + m.x1), 0.5 * (m.y0 + m.y1)))
        .filter(|&c| (c.0 - own.0).hypot(c.1 - own.1) > 0.5)
        .all(|c| gap(c) > mine + 4.0)
}

/// Unit-ish directions tried at ring `ring`: right, below, above, left, then the
/// diagonals (a label reads best beside its point), more of them farther out.
fn directions(ring: usize) -> Vec<(f64, f64)> {
    let mut d = vec![(1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (-1.0, 0.0)];
    let s = std::f64::consts::FRAC_1_SQRT_2;
    d.extend([(s, s), (-s, s), (s, -s), (-s, -s)]);
    if ring >= 3 {
        for k in 0..16 {
            let a = (k as f64 + 0.5) / 16.0 * std::f64::consts::TAU;
            d.push((a.cos(), a.sin()));
        }
    }
    d
}

fn overlap_area(a: &Rect, b: &Rect) -> f64 {
    let w = (a.x1.min(b.x1) - a.x0.max(b.x0)).max(0.0);
    let h = (a.y1.min(b.y1) - a.y0.max(b.y0)).max(0.0);
    w * h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn length_inside_a_box() {
        let r = Rect {
            x0: 0.0,
            y0: 0.0,
            x1: 10.0,
            y1: 4.0,
        };
        let near = |a: f64, b: f64| (a - b).abs() < 1e-12;
        // Across the whole width, along an edge's inside, from inside, missing it.
        assert!(near(inside_length(&r, (-5.0, 2.0), (15.0, 2.0)), 10.0));
        assert!(near(inside_length(&r, (5.0, 2.0), (5.0, 100.0)), 2.0));
        assert!(near(
            inside_length(&r, (-1.0, -1.0), (5.0, 5.0)),
            4.0 * 2f64.sqrt()
        ));
        assert!(near(inside_length(&r, (2.0, 1.0), (3.0, 1.0)), 1.0));
        assert_eq!(inside_length(&r, (-5.0, 5.0), (15.0, 5.0)), 0.0);
        assert_eq!(inside_length(&r, (11.0, -3.0), (20.0, 9.0)), 0.0);
        assert_eq!(inside_length(&r, (-4.0, 0.0), (0.0, 8.0)), 0.0);
    }

    /// A point with lines leaving it to the right, the left and below, and a row of
    /// points joined by a line: each label sits beside its point (no leader), off every
    /// line.
    #[test]
    fn labels_keep_off_the_lines() {
        let bounds = Rect {
            x0: 0.0,
            y0: 0.0,
            x1: 600.0,
            y1: 400.0,
        };
        let star = (300.0, 200.0);
        let lines: Vec<Line> = vec![
            (star, (500.0, 200.0)),
            (star, (100.0, 200.0)),
            (star, (300.0, 380.0)),
            ((50.0, 60.0), (250.0, 60.0)),
        ];
        let points = [star, (50.0, 60.0), (150.0, 60.0), (250.0, 60.0)];
        let labels: Vec<Wanted> = points
            .iter()
            .map(|&at| Wanted {
                at,
                size: (50.0, 14.0),
                marked: true,
            })
            .collect();
        let marks: Vec<Rect> = points
            .iter()
            .map(|&(x, y)| Rect::centred(x, y, 12.0, 12.0))
            .collect();
        let placed = place(&labels, &marks, &lines, bounds);
        for (p, at) in placed.iter().zip(points) {
            assert!(!p.leader, "{at:?}: {p:?}");
            for &(a, b) in &lines {
                assert_eq!(inside_length(&p.rect, a, b), 0.0, "{at:?}: {p:?}");
            }
        }
        // Above the star: the only side no line leaves by.
        assert!(placed[0].rect.y1 < star.1);
    }

    /// Twenty labels on one point, and a grid of points closer than a label's width:
    /// no two boxes overlap, none covers a point, all stay inside.
    #[test]
    fn crowded_labels_stay_apart() {
        let bounds = Rect {
            x0: 0.0,
            y0: 0.0,
            x1: 600.0,
            y1: 400.0,
        };
        for points in [
            vec![(300.0, 200.0); 20],
            (0..16)
                .map(|k| (280.0 + 8.0 * (k % 4) as f64, 180.0 + 8.0 * (k / 4) as f64))
                .collect::<Vec<_>>(),
        ] {
            let labels: Vec<Wanted> = points
                .iter()
                .map(|&at| Wanted {
                    at,
                    size: (50.0, 14.0),
                    marked: true,
                })
                .collect();
            let marks: Vec<Rect> = points
                .iter()
                .map(|&(x, y)| Rect::centred(x, y, 6.0, 6.0))
                .collect();
            let placed = place(&labels, &marks, &[], bounds);
            for (i, a) in placed.iter().enumerate() {
                assert!(a.rect.inside(&bounds));
                for b in &placed[i + 1..] {
                    assert!(!a.rect.overlaps(&b.rect), "{a:?} {b:?}");
                }
                for m in &marks {
                    assert!(!a.rect.overlaps(m), "{a:?} covers {m:?}");
                }
            }
        }
    }
}
