//! The orientation coverage: where the followed direction pointed, on an equal-area map
//! of the hemisphere about its mean (the directions still to tilt towards marked), and
//! the spin about it.

use crate::page::{v3, Figure};
use crate::svg::{
    fail, legend, svg, text_style, Area, Chart, Draw, BLUE, GREY, LIGHT, ORANGE, RED, WIDTH,
};
use pivotcal_engine::report_data::{AxisKind, Coverage, SECTORS, SPIN_BINS, TILT_TARGET_DEG};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::f64::consts::{SQRT_2, TAU};
use std::fmt::Write as _;

/// Equal-area radius of a tilt (degrees).
pub(crate) fn rho(tilt_deg: f64) -> f64 {
    2.0 * (tilt_deg.to_radians() / 2.0).sin()
}

/// Tilt (degrees) of an equal-area radius.
pub(crate) fn tilt_of(rho: f64) -> f64 {
    (2.0 * (rho / 2.0).clamp(-1.0, 1.0).asin()).to_degrees()
}

/// A tool-frame direction by name: an axis when it is one, else its coordinates.
fn tool_axis_name(v: &[f64; 3]) -> String {
    let names = ["X", "Y", "Z"];
    let k = (0..3)
        .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()))
        .unwrap_or(0);
    let sign = if v[k] < 0.0 { "-" } else { "+" };
    if v[k].abs() > 0.99 {
        format!("tool {sign}{}", names[k])
    } else {
        format!("tool [{}]", v3(v, 2))
    }
}

/// A shade of blue for a cell holding `count` of at most `max` poses (log scale).
fn density(count: u32, max: u32) -> RGBColor {
    let t = if max > 1 {
        ((count as f64).ln() / (max as f64).ln()).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let t = 0.2 + 0.65 * t;
    let lerp = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * t).round() as u8;
    RGBColor(lerp(222, 8), lerp(235, 48), lerp(247, 107))
}

/// The map's extent and its cells: the engine's fine grid merged into 15 to 49 cells
/// across the view, fewer for fewer poses, in odd blocks centred on the middle cell
/// (the mean direction).
struct Map {
    /// The largest tilt shown (degrees) and its radius.
    view_tilt: f64,
    r_max: f64,
    /// Half the plot's width (a margin past `r_max`).
    view: f64,
    /// A merged cell's width, and the lower left corner of cell (0, 0).
    cell: f64,
    origin: f64,
    /// Merged cells across, their counts (row-major) and the largest count.
    coarse: usize,
    merged: Vec<u32>,
    max: u32,
}

impl Map {
    fn new(c: &Coverage) -> Self {
        let view_tilt = [30.0, 45.0, 60.0, 90.0]
            .into_iter()
            .find(|&t| t >= c.max_tilt_deg.max(TILT_TARGET_DEG) + 2.0)
            .unwrap_or(90.0);
        let r_max = rho(view_tilt);
        let g = c.grid;
        let h = 2.0 * SQRT_2 / g as f64;
        let across = ((c.poses as f64).sqrt() * 1.2).clamp(14.0, 48.0);
        let mut factor = ((2.0 * r_max / h) / across).ceil().max(1.0) as usize;
        if factor.is_multiple_of(2) {
            factor += 1;
        }
        let centre = g / 2;
        let off = (factor / 2 + factor - centre % factor) % factor;
        let coarse = (g + off).div_ceil(factor);
        let mut merged = vec![0u32; coarse * coarse];
        for j in 0..g {
            for i in 0..g {
                merged[((j + off) / factor) * coarse + (i + off) / factor] += c.cells[j * g + i];
            }
        }
        Map {
            view_tilt,
            r_max,
            view: r_max * 1.22,
            cell: h * factor as f64,
            origin: -SQRT_2 - off as f64 * h,
            coarse,
            max: merged.iter().copied().max().unwrap_or(0),
            merged,
        }
    }

    /// The rings of equal tilt drawn (degrees).
    fn rings(&self) -> Vec<f64> {
        [15.0, 30.0, 45.0, 60.0, 90.0]
            .into_iter()
            .filter(|&t| t <= self.view_tilt)
            .collect()
    }
}

/// The figure; `refused` when the calibration was refused.
pub(crate) fn figure(c: &Coverage, refused: bool) -> Draw<Figure> {
    let map = Map::new(c);
    let axis_name = tool_axis_name(&c.axis);
    let what = match c.axis_kind {
        AxisKind::Tip => format!("the tip direction ({axis_name})"),
        AxisKind::Shaft => format!("the measured shaft ({axis_name})"),
        AxisKind::RotationAxis => format!("{axis_name}, the one axis the tool turned about"),
        _ => format!("{axis_name}, the direction the motion shows worst"),
    };
    let svg = svg((WIDTH, 470), |root| {
        let (left, right) = root.split_horizontally(MAP_PANEL);
        map_panel(&left, c, &map, &what)?;
        spin_panel(&right, c, &axis_name)
    })?;
    Ok(Figure {
        id: "fig-coverage",
        title: "Orientation coverage".to_string(),
        svg,
        caption: caption(c, refused, &what),
    })
}

/// Width of the map's panel (px): the map's square and, right of it, room for the
/// legend, which so covers no direction the tool may have pointed in.
const MAP_PANEL: u32 = 630;

/// The map's frame in `area`: its title and the axes' names centred on a square plot
/// at the left (the map's circles stay round), the plot's range reaching right past the
/// square (`view` on each side of the centre) into room for the legend, which so covers
/// no direction the tool may have pointed in. No axis line: the tilt scale is the map's.
fn map_frame<'a, 'b>(
    area: &'a Area<'b>,
    view: f64,
    title: &str,
    c: &Coverage,
) -> Draw<Chart<'a, 'b>> {
    let (margin, below, left, head) = (8u32, 44u32, 58u32, 26u32);
    let (w, h) = area.dim_in_pixel();
    let side = h.saturating_sub(2 * margin + below + head).max(1);
    let plot_w = w.saturating_sub(2 * margin + left).max(side);
    let x_end = -view + 2.0 * view * f64::from(plot_w) / f64::from(side);
    let centre = (margin + left + side / 2) as i32;
    let named = |text: String, at: (i32, i32), size: u32, v: VPos| {
        area.draw(&Text::new(
            text,
            at,
            text_style(size).pos(Pos::new(HPos::Center, v)),
        ))
        .map_err(fail)
    };
    named(title.to_string(), (centre, margin as i32), 15, VPos::Top)?;
    named(
        format!(
            "tilt (deg) towards azimuth 180 | 0 ({})",
            tool_axis_name(&c.azimuth_zero)
        ),
        (centre, (h - margin) as i32),
        13,
        VPos::Bottom,
    )?;
    let mut chart = ChartBuilder::on(area)
        .margin(margin)
        .margin_top(margin + head)
        .x_label_area_size(below)
        .y_label_area_size(left)
        .build_cartesian_2d(-view..x_end, -view..view)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(0)
        .y_labels(0)
        .axis_style(WHITE)
        .y_desc("tilt (deg) towards azimuth 270 | 90")
        .axis_desc_style(text_style(13))
        .draw()
        .map_err(fail)?;
    Ok(chart)
}

/// The left panel: the equal-area map.
fn map_panel(area: &Area, c: &Coverage, map: &Map, what: &str) -> Draw {
    let mut chart = map_frame(area, map.view, &format!("Where {} pointed", short(what)), c)?;
    tilt_scale(&mut chart, map)?;
    wedges(&mut chart, c, map)?;
    cells(&mut chart, map)?;
    rings(&mut chart, map)?;
    if c.axis_kind == AxisKind::RotationAxis || c.max_tilt_deg < 1.0 {
        let r_max = map.r_max;
        chart
            .draw_series(std::iter::once(Circle::new(
                (0.0, 0.0),
                8,
                RED.stroke_width(2),
            )))
            .map_err(fail)?;
        chart
            .draw_series(std::iter::once(Text::new(
                "every pose pointed here",
                (r_max * 0.05, -r_max * 0.08),
                text_style(14)
                    .color(&RED)
                    .pos(Pos::new(HPos::Left, VPos::Top)),
            )))
            .map_err(fail)?;
    }
    legend(&mut chart, 12, 1.0)
}

/// Tilt scale along the axes, at the rings (equal-area: not evenly spaced).
fn tilt_scale(chart: &mut Chart, map: &Map) -> Draw {
    let view = map.view;
    let mut keys: Vec<f64> = map
        .rings()
        .iter()
        .flat_map(|&t| [-rho(t), rho(t)])
        .collect();
    keys.push(0.0);
    keys.sort_by(f64::total_cmp);
    for &k in &keys {
        let label = format!("{:.0}°", tilt_of(k.abs()));
        chart
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                (k, -view),
                text_style(12).pos(Pos::new(HPos::Center, VPos::Bottom)),
            )))
            .map_err(fail)?;
        if k != 0.0 {
            chart
                .draw_series(std::iter::once(Text::new(
                    label,
                    (-view, k),
                    text_style(12).pos(Pos::new(HPos::Left, VPos::Center)),
                )))
                .map_err(fail)?;
        }
    }
    Ok(())
}

/// Sectors still to tilt towards: orange wedges from the target ring outwards.
fn wedges(chart: &mut Chart, c: &Coverage, map: &Map) -> Draw {
    let needs = c.needs_tilt();
    if needs.is_empty() {
        return Ok(());
    }
    let (r_in, r_max) = (rho(TILT_TARGET_DEG), map.r_max);
    let wedge = |k: usize| {
        let a0 = k as f64 / SECTORS as f64 * TAU;
        let a1 = (k + 1) as f64 / SECTORS as f64 * TAU;
        let arc = |r: f64, s: usize| {
            let a = a0 + (a1 - a0) * s as f64 / 8.0;
            (r * a.cos(), r * a.sin())
        };
        let mut pts: Vec<(f64, f64)> = (0..=8).map(|s| arc(r_max, s)).collect();
        pts.extend((0..=8).rev().map(|s| arc(r_in, s)));
        Polygon::new(pts, ORANGE.mix(0.25).filled())
    };
    chart
        .draw_series(needs.iter().map(|&k| wedge(k)))
        .map_err(fail)?
        .label("to tilt this way")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], ORANGE.mix(0.4).filled()));
    Ok(())
}

/// The poses: cells shaded by count.
fn cells(chart: &mut Chart, map: &Map) -> Draw {
    let (view, cell, origin, coarse) = (map.view, map.cell, map.origin, map.coarse);
    let cells: Vec<(usize, usize, u32)> = (0..coarse)
        .flat_map(|j| (0..coarse).map(move |i| (i, j)))
        .map(|(i, j)| (i, j, map.merged[j * coarse + i]))
        .filter(|&(i, j, n)| {
            let cx = origin + (i as f64 + 0.5) * cell;
            let cy = origin + (j as f64 + 0.5) * cell;
            n > 0 && cx.abs() < view && cy.abs() < view
        })
        .collect();
    let max = map.max;
    chart
        .draw_series(cells.iter().map(|&(i, j, n)| {
            let x0 = (origin + i as f64 * cell).max(-view);
            let y0 = (origin + j as f64 * cell).max(-view);
            let x1 = (origin + (i + 1) as f64 * cell).min(view);
            let y1 = (origin + (j + 1) as f64 * cell).min(view);
            Rectangle::new([(x0, y0), (x1, y1)], density(n, max).filled())
        }))
        .map_err(fail)?
        .label("poses (darker: more)")
        .legend(move |(x, y)| {
            Rectangle::new([(x, y - 5), (x + 16, y + 5)], density(max, max).filled())
        });
    Ok(())
}

/// Rings of equal tilt (the target's orange), spokes of azimuth and their names.
fn rings(chart: &mut Chart, map: &Map) -> Draw {
    let r_max = map.r_max;
    let ring = |t: f64| {
        (0..=120)
            .map(|k| {
                let a = k as f64 / 120.0 * TAU;
                (rho(t) * a.cos(), rho(t) * a.sin())
            })
            .collect::<Vec<_>>()
    };
    chart
        .draw_series((0..SECTORS).map(|k| {
            let a = k as f64 / SECTORS as f64 * TAU;
            PathElement::new(
                vec![(0.0, 0.0), (r_max * a.cos(), r_max * a.sin())],
                GREY.mix(0.35),
            )
        }))
        .map_err(fail)?;
    for t in map.rings().into_iter().filter(|&t| t != TILT_TARGET_DEG) {
        chart
            .draw_series(std::iter::once(PathElement::new(
                ring(t),
                GREY.stroke_width(1),
            )))
            .map_err(fail)?;
    }
    chart
        .draw_series(std::iter::once(PathElement::new(
            ring(TILT_TARGET_DEG),
            ORANGE.stroke_width(2),
        )))
        .map_err(fail)?
        .label(format!("{TILT_TARGET_DEG:.0}° target tilt"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], ORANGE.stroke_width(2)));
    for (deg, anchor) in [
        (0.0, Pos::new(HPos::Left, VPos::Center)),
        (90.0, Pos::new(HPos::Center, VPos::Bottom)),
        (180.0, Pos::new(HPos::Right, VPos::Center)),
        (270.0, Pos::new(HPos::Center, VPos::Top)),
    ] {
        let a = f64::to_radians(deg);
        chart
            .draw_series(std::iter::once(Text::new(
                format!("az {deg:.0}"),
                (r_max * 1.03 * a.cos(), r_max * 1.03 * a.sin()),
                text_style(12).color(&GREY).pos(anchor),
            )))
            .map_err(fail)?;
    }
    Ok(())
}

/// The right panel: the spin about the followed direction.
fn spin_panel(area: &Area, c: &Coverage, axis_name: &str) -> Draw {
    let top = (c.spin.iter().copied().max().unwrap_or(0) as f64 * 1.12).max(1.0);
    let mut spin = ChartBuilder::on(area)
        .margin(10)
        .margin_left(24)
        .margin_right(20)
        .caption(format!("Spin about {axis_name}"), text_style(15))
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(-180f64..180f64, 0f64..top)
        .map_err(fail)?;
    spin.configure_mesh()
        .x_desc("spin from the mean orientation (deg)")
        .y_desc("poses per 10 deg")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(text_style(13))
        .axis_desc_style(text_style(14))
        .light_line_style(WHITE)
        .bold_line_style(LIGHT)
        .x_labels(9)
        .draw()
        .map_err(fail)?;
    let w = 360.0 / SPIN_BINS as f64;
    spin.draw_series(
        c.spin
            .iter()
            .enumerate()
            .filter(|(_, &n)| n > 0)
            .map(|(k, &n)| {
                let x0 = -180.0 + k as f64 * w;
                Rectangle::new([(x0, 0.0), (x0 + w, n as f64)], BLUE.mix(0.6).filled())
            }),
    )
    .map_err(fail)?;
    Ok(())
}

fn caption(c: &Coverage, refused: bool, what: &str) -> String {
    let needs = c.needs_tilt();
    let mut caption = if refused && c.axis_kind == AxisKind::RotationAxis {
        format!("Left: where {what} pointed, on an equal-area map of the hemisphere: it never moved, because the tool only turned about it (right: how far). Tilt the tool 20-40 degrees in every direction about its tip.")
    } else if needs.is_empty() {
        format!("Left: where {what} pointed, on an equal-area map of the hemisphere around its mean direction (rings of equal tilt; equal areas hold equal shares of directions). Good coverage fills a disc out to 20-40 degrees. Right: the spin about it.")
    } else if needs.len() == SECTORS {
        format!("Left: where {what} pointed, on an equal-area map of the hemisphere. No direction reached {TILT_TARGET_DEG:.0} degrees of tilt: tilt further, in every direction (orange). Right: the spin about it.")
    } else {
        format!("Left: where {what} pointed, on an equal-area map of the hemisphere. Orange wedges are directions that did not reach {TILT_TARGET_DEG:.0} degrees of tilt: tilt the tool that way too. Right: the spin about it.")
    };
    if c.beyond_horizon > 0 {
        let _ = write!(
            caption,
            " {} poses were tilted more than 90 degrees (not drawn).",
            c.beyond_horizon
        );
    }
    caption
}

/// The followed direction's name without its explanation.
fn short(what: &str) -> String {
    what.split(" (")
        .next()
        .unwrap_or(what)
        .split(',')
        .next()
        .unwrap_or(what)
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use pivotcal_engine::report_data::column_of;

    #[test]
    fn equal_area_radius_round_trips() {
        for t in [0.0, 15.0, 30.0, 89.0] {
            assert!((tilt_of(rho(t)) - t).abs() < 1e-9);
        }
        // Equal area: the cap of tilt t has area 2 pi (1 - cos t) = pi rho^2.
        let t = 40f64.to_radians();
        let r = rho(40.0);
        assert!((2.0 * (1.0 - t.cos()) - r * r).abs() < 1e-12);
    }

    #[test]
    fn columns_cover_the_input() {
        assert_eq!(column_of(0, 820, 1_000_000), 0);
        assert_eq!(column_of(999_999, 820, 1_000_000), 819);
    }
}
