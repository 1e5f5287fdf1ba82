//! Labels placed apart: each label goes at the first of a ring of candidate spots
//! around its point, nearest first, whose box is inside the plot and clear of every
//! label placed before it and of every marked point; a label pushed away from its point
//! gets a leader line back to it. Greedy and deterministic, enough for tens of labels.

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

/// Places `labels` inside `bounds`, clear of each other and of `obstacles` (the points'
/// markers). A label with no clear spot goes to the spot overlapping least.
pub(crate) fn place(labels: &[Wanted], obstacles: &[Rect], bounds: Rect) -> Vec<Placed> {
    let mut placed: Vec<Placed> = Vec::with_capacity(labels.len());
    for l in labels {
        let mut best: Option<(f64, Placed)> = None;
        'rings: for (ring, gap) in RINGS.iter().enumerate() {
            for (dx, dy) in directions(ring) {
                let (w, h) = l.size;
                let centre = (l.at.0 + dx * (gap + w / 2.0), l.at.1 + dy * (gap + h / 2.0));
                let rect = Rect::centred(centre.0, centre.1, w, h);
                if !rect.inside(&bounds) {
                    continue;
                }
                let clash = placed
                    .iter()
                    .map(|p| overlap_area(&rect, &p.rect))
                    .chain(obstacles.iter().map(|o| overlap_area(&rect, o)))
                    .sum::<f64>();
                let spot = Placed {
                    centre,
                    rect,
                    leader: ring > 0,
                };
                if l.marked && !spot.leader && !nearest_is_own(&rect, l.at, obstacles) {
                    continue;
                }
                if best.as_ref().is_none_or(|(c, _)| clash < *c) {
                    best = Some((clash, spot));
                }
                if clash == 0.0 {
                    break 'rings;
                }
            }
        }
        let (_, spot) = best.unwrap_or_else(|| {
            let rect = Rect::centred(l.at.0, l.at.1, l.size.0, l.size.1);
            (
                0.0,
                Placed {
                    centre: l.at,
                    rect,
                    leader: false,
                },
            )
        });
        placed.push(spot);
    }
    placed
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
            let placed = place(&labels, &marks, bounds);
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
