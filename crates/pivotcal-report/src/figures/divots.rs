//! The divot layout: the measured pivots projected onto the plane of their two largest
//! principal directions, and, when they do not lie in one plane (divots on several
//! faces of a phantom), a second view along the second direction that shows their
//! depth. Both views share one scale, so distances read alike. Labels are placed apart
//! ([`crate::labels`]) with leader lines where the divots crowd.

use crate::labels::{place, text_height, text_width, Line, Placed, Rect, Wanted};
use crate::page::Figure;
use crate::svg::{
    divot_colour, fail, svg, text_style, tick, Area, Chart, Draw, GREY, LIGHT, WIDTH,
};
use nalgebra::{Matrix3, Vector3};
use pivotcal_engine::MultiPivotReport;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Height of the figure (px).
const HEIGHT: u32 = 476;
/// Font size of the divots' labels and of the distances.
const LABEL_FONT: u32 = 14;
const DISTANCE_FONT: u32 = 13;
/// Radius of a divot's marker (px).
const MARKER: i32 = 6;
/// Divots whose spread across their best plane is below this fraction of their spread
/// along it lie in one plane: one view is enough.
const FLAT: f64 = 0.12;
/// Pairs joined by a line and labelled with their distance, up to this many divots;
/// beyond, consecutive divots are joined and the summary's table gives the distances.
const ALL_PAIRS: usize = 4;

/// The pivots in the divots' principal frame: centred, along the directions of their
/// largest, middle and smallest spread.
struct Principal {
    coords: Vec<Vector3<f64>>,
    /// The spread (RMS) along each direction.
    spread: [f64; 3],
}

impl Principal {
    fn new(points: &[Vector3<f64>]) -> Self {
        let centre = points.iter().sum::<Vector3<f64>>() / points.len().max(1) as f64;
        let mut cov = Matrix3::zeros();
        for p in points {
            let d = p - centre;
            cov += d * d.transpose();
        }
        let eig = cov.symmetric_eigen();
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let axes = order.map(|k| eig.eigenvectors.column(k).into_owned());
        let coords = points
            .iter()
            .map(|p| {
                let d = p - centre;
                Vector3::new(d.dot(&axes[0]), d.dot(&axes[1]), d.dot(&axes[2]))
            })
            .collect();
        let n = points.len().max(1) as f64;
        let spread = order.map(|k| (eig.eigenvalues[k].max(0.0) / n).sqrt());
        Principal { coords, spread }
    }

    /// Whether the divots lie (nearly) in one plane.
    fn flat(&self) -> bool {
        self.spread[2] <= FLAT * self.spread[0]
    }

    /// Half the side of the views' square: every divot inside, with room for labels.
    fn extent(&self) -> f64 {
        self.coords
            .iter()
            .map(|c| c.x.abs().max(c.y.abs()).max(c.z.abs()))
            .fold(0.0, f64::max)
            .max(1e-9)
            * 1.3
    }
}

/// One view: the principal directions on its horizontal and vertical axes.
struct View {
    title: &'static str,
    across: usize,
    up: usize,
    x_desc: &'static str,
    y_desc: &'static str,
}

const FACE_ON: View = View {
    title: "face on",
    across: 0,
    up: 1,
    x_desc: "along the divots' main direction",
    y_desc: "across it, in their best plane",
};

const EDGE_ON: View = View {
    title: "edge on (depth out of that plane)",
    across: 0,
    up: 2,
    x_desc: "along the divots' main direction",
    y_desc: "out of their best plane",
};

/// The figure.
pub(crate) fn figure(mp: &MultiPivotReport, u: &str) -> Draw<Figure> {
    let principal = Principal::new(&mp.pivots);
    let views: Vec<&View> = if principal.flat() {
        vec![&FACE_ON]
    } else {
        vec![&FACE_ON, &EDGE_ON]
    };
    let svg = svg((WIDTH, HEIGHT), |root| {
        let panels: Vec<Area> = if views.len() == 1 {
            vec![root.clone()]
        } else {
            let (a, b) = root.split_horizontally(WIDTH / 2);
            vec![a, b]
        };
        for (k, (panel, view)) in panels.iter().zip(&views).enumerate() {
            draw_view(&root, panel, view, &principal, mp, u, k == 0)?;
        }
        Ok(())
    })?;
    let mut caption = if principal.flat() {
        "The measured divots in their best-fit plane".to_string()
    } else {
        format!(
            "The measured divots seen face on (left: the plane of their two largest principal directions) and edge on (right: their depth out of it, {:.1} {u} RMS), at one scale",
            principal.spread[2]
        )
    };
    if mp.pivots.len() <= ALL_PAIRS {
        caption += ", with the distances between them and their 95% intervals: compare them with the phantom's drawing.";
    } else {
        caption += ", each joined to the next visited; the summary's table gives every distance and its 95% interval: compare them with the phantom's drawing.";
    }
    Ok(Figure {
        id: "fig-divots",
        title: "Divot layout".to_string(),
        svg,
        caption,
    })
}

/// One view into `panel`, its labels drawn on `root` (pixel coordinates);
/// `distances`: label the lines with the distances.
fn draw_view(
    root: &Area,
    panel: &Area,
    view: &View,
    principal: &Principal,
    mp: &MultiPivotReport,
    u: &str,
    distances: bool,
) -> Draw {
    let extent = principal.extent();
    let (w, h) = panel.dim_in_pixel();
    let (top, bottom, left) = (10u32, 48u32, 72u32);
    // A square plot, centred in the panel.
    let side = (h - top - bottom).min(w.saturating_sub(left + 24));
    let spare = w - side - left;
    let mut chart = ChartBuilder::on(panel)
        .margin_top(top)
        .margin_left(spare / 2)
        .margin_right(spare - spare / 2)
        .x_label_area_size(bottom)
        .y_label_area_size(left)
        .caption(view.title, text_style(15))
        .build_cartesian_2d(-extent..extent, -extent..extent)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc(format!("{} ({u})", view.x_desc))
        .y_desc(format!("{} ({u})", view.y_desc))
        .x_label_formatter(&|v| tick(*v, extent))
        .y_label_formatter(&|v| tick(*v, extent))
        .label_style(text_style(13))
        .axis_desc_style(text_style(14))
        .light_line_style(WHITE)
        .bold_line_style(LIGHT)
        .draw()
        .map_err(fail)?;
    let xy: Vec<(f64, f64)> = principal
        .coords
        .iter()
        .map(|c| (c[view.across], c[view.up]))
        .collect();
    let pairs = pairs(mp);
    for &(a, b, _) in &pairs {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![xy[a], xy[b]],
                GREY.stroke_width(2),
            )))
            .map_err(fail)?;
    }
    for (k, p) in xy.iter().enumerate() {
        chart
            .draw_series(std::iter::once(Circle::new(
                *p,
                MARKER,
                divot_colour(k).filled(),
            )))
            .map_err(fail)?;
    }
    labels(root, &chart, &xy, &pairs, distances, u)
}

/// The pairs joined by a line: every pair for a few divots, else each to the next;
/// with the distance's label when there is one to show.
fn pairs(mp: &MultiPivotReport) -> Vec<(usize, usize, Option<String>)> {
    let all = mp.pivots.len() <= ALL_PAIRS;
    mp.pivot_distances
        .iter()
        .filter(|d| all || d.to == d.from + 1)
        .filter(|d| d.from < mp.pivots.len() && d.to < mp.pivots.len())
        .map(|d| {
            let text = all.then(|| match d.distance_sd {
                Some(sd) => format!("{:.3} ± {:.3}", d.distance, 1.96 * sd),
                None => format!("{:.3}", d.distance),
            });
            (d.from, d.to, text)
        })
        .collect()
}

/// The divots' labels, then the distances', placed apart inside the plot.
fn labels(
    root: &Area,
    chart: &Chart,
    xy: &[(f64, f64)],
    pairs: &[(usize, usize, Option<String>)],
    distances: bool,
    u: &str,
) -> Draw {
    let px = |p: &(f64, f64)| {
        let (x, y) = chart.backend_coord(p);
        (x as f64, y as f64)
    };
    let points: Vec<(f64, f64)> = xy.iter().map(px).collect();
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let bounds = Rect {
        x0: xr.start as f64 + 2.0,
        y0: yr.start as f64 + 2.0,
        x1: xr.end as f64 - 2.0,
        y1: yr.end as f64 - 2.0,
    };
    let mut texts: Vec<(String, u32, (f64, f64), bool)> = groups(&points)
        .into_iter()
        .map(|g| (name(&g), LABEL_FONT, points[g[0]], true))
        .collect();
    if distances {
        for (a, b, text) in pairs {
            if let Some(t) = text {
                let mid = (
                    0.5 * (points[*a].0 + points[*b].0),
                    0.5 * (points[*a].1 + points[*b].1),
                );
                texts.push((format!("{t} {u}"), DISTANCE_FONT, mid, false));
            }
        }
    }
    let wanted: Vec<Wanted> = texts
        .iter()
        .map(|(t, size, at, marked)| {
            let px = *size as f64 / 1.24;
            Wanted {
                at: *at,
                size: (text_width(t.chars().count(), px), text_height(px)),
                marked: *marked,
            }
        })
        .collect();
    let m = MARKER as f64 + 1.0;
    let markers: Vec<Rect> = points
        .iter()
        .map(|&(x, y)| Rect::centred(x, y, 2.0 * m, 2.0 * m))
        .collect();
    let lines: Vec<Line> = pairs
        .iter()
        .map(|&(a, b, _)| (points[a], points[b]))
        .collect();
    let placed = place(&wanted, &markers, &lines, bounds);
    for ((text, size, at, _), spot) in texts.iter().zip(&placed) {
        draw_label(root, text, *size, *at, spot)?;
    }
    Ok(())
}

/// The divots whose markers overlap in the view, in groups that share one label:
/// each divot joins the first group whose first marker its own overlaps.
fn groups(points: &[(f64, f64)]) -> Vec<Vec<usize>> {
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let near = 2.0 * MARKER as f64 - 1.0;
    for (k, p) in points.iter().enumerate() {
        let first = |g: &Vec<usize>| points[g[0]];
        match groups.iter_mut().find(|g| {
            let q = first(g);
            (p.0 - q.0).hypot(p.1 - q.1) < near
        }) {
            Some(g) => g.push(k),
            None => groups.push(vec![k]),
        }
    }
    groups
}

/// The label of a group of divots: "pivot 3", or "pivots 0, 1, 2".
fn name(group: &[usize]) -> String {
    match group {
        [k] => format!("pivot {k}"),
        _ => {
            let list: Vec<String> = group.iter().map(usize::to_string).collect();
            format!("pivots {}", list.join(", "))
        }
    }
}

/// A label at its spot, with a leader line from its point when it was pushed away.
fn draw_label(root: &Area, text: &str, size: u32, at: (f64, f64), spot: &Placed) -> Draw {
    let i = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
    if spot.leader {
        let end = spot.rect.nearest(at.0, at.1);
        root.draw(&PathElement::new(vec![i(at), i(end)], GREY.stroke_width(1)))
            .map_err(fail)?;
    }
    root.draw(&Text::new(
        text.to_string(),
        i(spot.centre),
        text_style(size).pos(Pos::new(HPos::Center, VPos::Center)),
    ))
    .map_err(fail)
}
