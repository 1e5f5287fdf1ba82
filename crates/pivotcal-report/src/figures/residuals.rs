//! The residual of each pose over time: the poses used as a band (or dots when few),
//! the rejected and the cut-away ones marked, the skipped records along the bottom and
//! the noise model's limit.

use crate::page::Figure;
use crate::svg::{
    draw_keys, fail, keys_height, svg, text_style, tick, Chart, Draw, Key, Mark, BLUE, DARK_BLUE,
    GREY, LIGHT, ORANGE, RED, WIDTH,
};
use crate::time_axis::TimeAxis;
use pivotcal_engine::report_data::{Basis, Column, Residuals, Span, LIMIT_LEVEL};
use pivotcal_engine::ReportData;
use plotters::prelude::*;
use std::fmt::Write as _;

/// The figure.
pub(crate) fn figure(res: &Residuals, data: &ReportData, u: &str) -> Draw<Figure> {
    let axis = TimeAxis::new(data, res.columns.len());
    let (top, all_max) = scale(res);
    let dense = data.total > 2 * res.columns.len().max(1);
    let keys = keys(res, dense, top, u);
    // The legend above the plot, from the plot's left edge (margin and label area).
    let left = 12 + 72;
    let band = keys_height(&keys, WIDTH, left);
    let svg = svg((WIDTH, 380 + band), |root| {
        let (head, body) = root.split_vertically(band);
        draw_keys(&head, &keys, left)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(12)
            .margin_right(20)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(0f64..axis.end(), 0f64..top)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc(axis.desc())
            .y_desc(format!("tip-to-pivot distance |r| ({u})"))
            .label_style(text_style(14))
            .axis_desc_style(text_style(15))
            .light_line_style(WHITE)
            .bold_line_style(LIGHT)
            .x_label_formatter(&|v| axis.tick(*v))
            .y_label_formatter(&|v| tick(*v, top))
            .draw()
            .map_err(fail)?;
        skipped(&mut chart, res, &axis, top)?;
        if dense {
            used_band(&mut chart, res, &axis, top)?;
        } else {
            used_dots(&mut chart, res, &axis, top)?;
        }
        not_used(&mut chart, res, &axis, top)?;
        if let Some(l) = res.limit.filter(|&l| l < top) {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, l), (axis.end(), l)],
                    8,
                    5,
                    RED.stroke_width(2),
                ))
                .map_err(fail)?;
        }
        Ok(())
    })?;
    let mut caption = caption(res);
    if all_max > top {
        let _ = write!(
            caption,
            " The axis is cut at {top:.3} {u}: triangles at the top mark poses beyond it (up to {all_max:.3} {u})."
        );
    }
    Ok(Figure {
        id: "fig-residuals",
        title: title(res.basis),
        svg,
        caption,
    })
}

/// The top of the axis and the largest distance: the axis holds every pose unless a
/// few lie far above the poses used (or the limit), then it is cut at three times that.
fn scale(res: &Residuals) -> (f64, f64) {
    let max_of = |f: &dyn Fn(&Column) -> f64| res.columns.iter().map(f).fold(0.0f64, f64::max);
    let used_max = max_of(&|c| if c.used.is_empty() { 0.0 } else { c.used.max });
    let all_max = max_of(&|c| {
        [c.used, c.rejected, c.trimmed]
            .iter()
            .filter(|s| !s.is_empty())
            .map(|s| s.max)
            .fold(0.0, f64::max)
    });
    let nominal = used_max.max(res.limit.map_or(0.0, |l| 1.25 * l));
    let top = if all_max <= 3.0 * nominal {
        all_max.max(nominal) * 1.06
    } else {
        3.0 * nominal
    };
    let top = if top > 0.0 && top.is_finite() {
        top
    } else {
        1.0
    };
    (top, all_max)
}

/// Skipped records: grey ticks along the bottom.
fn skipped(chart: &mut Chart, res: &Residuals, axis: &TimeAxis, top: f64) -> Draw {
    let tick = top * 0.025;
    let columns: Vec<usize> = (0..res.columns.len())
        .filter(|&c| res.columns[c].skipped > 0)
        .collect();
    if columns.is_empty() {
        return Ok(());
    }
    chart
        .draw_series(columns.iter().map(|&c| {
            let (x, w) = axis.column(c);
            Rectangle::new([(x - w, 0.0), (x + w, tick)], GREY.filled())
        }))
        .map_err(fail)?;
    Ok(())
}

/// The used poses' lowest and highest of each column, cut at the axis's top.
fn used(res: &Residuals, axis: &TimeAxis, top: f64) -> Vec<(f64, f64, f64)> {
    res.columns
        .iter()
        .enumerate()
        .filter(|(_, c)| !c.used.is_empty())
        .map(|(k, c)| (axis.column(k).0, c.used.min, c.used.max.min(top)))
        .collect()
}

/// Many poses per pixel column: each column's lowest-to-highest band and its RMS.
fn used_band(chart: &mut Chart, res: &Residuals, axis: &TimeAxis, top: f64) -> Draw {
    chart
        .draw_series(used(res, axis, top).iter().map(|&(x, lo, hi)| {
            PathElement::new(vec![(x, lo), (x, hi)], BLUE.mix(0.55).stroke_width(2))
        }))
        .map_err(fail)?;
    let rms: Vec<(f64, f64)> = res
        .columns
        .iter()
        .enumerate()
        .filter(|(_, c)| !c.used.is_empty())
        .map(|(k, c)| (axis.column(k).0, c.used.rms().min(top)))
        .collect();
    chart
        .draw_series(LineSeries::new(rms, DARK_BLUE.stroke_width(1)))
        .map_err(fail)?;
    Ok(())
}

/// Few poses: one dot each (a column holds two at most).
fn used_dots(chart: &mut Chart, res: &Residuals, axis: &TimeAxis, top: f64) -> Draw {
    let used = used(res, axis, top);
    chart
        .draw_series(
            used.iter()
                .map(|&(x, _, hi)| Circle::new((x, hi), 2, BLUE.mix(0.8).filled())),
        )
        .map_err(fail)?;
    chart
        .draw_series(
            used.iter()
                .filter(|(_, lo, hi)| lo < hi)
                .map(|&(x, lo, _)| Circle::new((x, lo), 2, BLUE.mix(0.8).filled())),
        )
        .map_err(fail)?;
    Ok(())
}

/// The poses cut away as motion (orange) and rejected as slips (red); those beyond the
/// axis as triangles at its top.
fn not_used(chart: &mut Chart, res: &Residuals, axis: &TimeAxis, top: f64) -> Draw {
    let marks = |pick: &dyn Fn(&Column) -> Span| {
        res.columns
            .iter()
            .enumerate()
            .filter(|(_, c)| !pick(c).is_empty())
            .map(|(k, c)| (axis.column(k).0, pick(c)))
            .collect::<Vec<_>>()
    };
    for (spans, colour) in [
        (marks(&|c| c.trimmed), ORANGE),
        (marks(&|c| c.rejected), RED),
    ] {
        if spans.is_empty() {
            continue;
        }
        chart
            .draw_series(spans.iter().filter(|(_, s)| s.min < s.max).map(|(x, s)| {
                PathElement::new(
                    vec![(*x, s.min.min(top)), (*x, s.max.min(top))],
                    colour.stroke_width(2),
                )
            }))
            .map_err(fail)?;
        chart
            .draw_series(
                spans
                    .iter()
                    .filter(|(_, s)| s.max > top)
                    .map(|(x, _)| TriangleMarker::new((*x, top * 0.985), 6, colour.filled())),
            )
            .map_err(fail)?;
        chart
            .draw_series(
                spans
                    .iter()
                    .filter(|(_, s)| s.max <= top)
                    .map(|(x, s)| Circle::new((*x, s.max), 3, colour.filled())),
            )
            .map_err(fail)?;
    }
    Ok(())
}

/// The legend: the series the plot draws, in the order drawn.
fn keys(res: &Residuals, dense: bool, top: f64, u: &str) -> Vec<Key> {
    let any = |f: &dyn Fn(&Column) -> bool| res.columns.iter().any(f);
    let key = |mark, style: ShapeStyle, text: &str| Key {
        mark,
        style,
        text: text.to_string(),
    };
    let mut keys = Vec::new();
    if any(&|c| c.skipped > 0) {
        keys.push(key(
            Mark::Bar,
            GREY.filled(),
            "records skipped (invalid status or repeats)",
        ));
    }
    if any(&|c| !c.used.is_empty()) {
        if dense {
            keys.push(key(
                Mark::Bar,
                BLUE.mix(0.55).filled(),
                "poses used: lowest to highest in each pixel column",
            ));
            keys.push(key(
                Mark::Line,
                DARK_BLUE.stroke_width(1),
                "RMS distance in each pixel column",
            ));
        } else {
            keys.push(key(Mark::Dot, BLUE.filled(), "poses used"));
        }
    }
    if any(&|c| !c.trimmed.is_empty()) {
        keys.push(key(
            Mark::Dot,
            ORANGE.filled(),
            "cut away as motion (not used)",
        ));
    }
    if any(&|c| !c.rejected.is_empty()) {
        keys.push(key(Mark::Dot, RED.filled(), "rejected as slips (not used)"));
    }
    if let Some(l) = res.limit.filter(|&l| l < top) {
        let text = format!(
            "noise model's {:.1}% limit ({l:.3} {u})",
            LIMIT_LEVEL * 100.0
        );
        keys.push(key(Mark::Dashed, RED.stroke_width(2), &text));
    }
    keys
}

/// What the reader looks for, by what the distances are measured against.
fn caption(res: &Residuals) -> String {
    let any = |f: &dyn Fn(&Column) -> bool| res.columns.iter().any(f);
    match res.basis {
        Basis::Calibration => {
            let mut c = "Each pose's distance from the pivot with the calibrated tip.".to_string();
            if res.limit.is_some() {
                c += " Clean pivoting stays below the red dashed line (the fitted noise model puts 99.9% of distances below it).";
            } else {
                c += " Look for jumps or drifts (a slipping tip, a moving divot).";
            }
            if any(&|c| !c.rejected.is_empty()) {
                c += " Red points were rejected as slips.";
            }
            if any(&|c| !c.trimmed.is_empty()) {
                c += " Orange points were cut away as motion (between divots, or before and after the pivoting).";
            }
            c
        }
        Basis::StoredTip { from_stored_pivot } => {
            let mut c = if from_stored_pivot {
                "Each pose's distance, with the stored tip, from the stored pivot (checked in the same divot, not moved since the calibration)."
            } else {
                "Each pose's distance, with the stored tip, from the divot (the point the stored tip fits best)."
            }
            .to_string();
            if res.limit.is_some() {
                c += " An unchanged tip stays below the red dashed line (this recording's own noise puts 99.9% of distances below it); a moved tip lifts the distances where the tool tilted most.";
            } else {
                c += " The recording gives no noise level to compare them with.";
            }
            c
        }
        _ => "Each pose's distance under the plain least-squares fit of every pose, which the robust step then refused: distances far above the tracker's noise, or in groups, mean the poses do not share one pivot (a second divot, or slips).".to_string(),
    }
}

fn title(basis: Basis) -> String {
    match basis {
        Basis::Calibration => "Residual per pose over time".to_string(),
        Basis::StoredTip { .. } => "Residual per pose over time against the stored tip".to_string(),
        _ => "Residual per pose over time (plain least squares; refused)".to_string(),
    }
}
