//! The residuals' histogram against the noise model: the poses used, those not used
//! stacked on them, the distances the noise alone would give and the limit.

use crate::page::Figure;
use crate::svg::{
    draw_keys, fail, keys_height, svg, text_style, tick, Chart, Draw, Key, Mark, BLUE, LIGHT, RED,
    WIDTH,
};
use pivotcal_engine::report_data::{Basis, Residuals, LIMIT_LEVEL};
use plotters::prelude::*;
use std::fmt::Write as _;

/// The figure.
pub(crate) fn figure(res: &Residuals, u: &str) -> Draw<Figure> {
    let h = &res.histogram;
    let range = h.width * h.used.len().max(1) as f64;
    let curve = expected(res, range);
    let top_bar = h
        .used
        .iter()
        .zip(&h.not_used)
        .map(|(a, b)| a + b)
        .max()
        .unwrap_or(0) as f64;
    let top_curve = curve.iter().map(|p| p.1).fold(0.0, f64::max);
    let top = (top_bar.max(top_curve) * 1.12).max(1.0);
    let keys = keys(res, range);
    // The legend above the plot, from the plot's left edge (margin and label area).
    let left = 12 + 72;
    let band = keys_height(&keys, WIDTH, left);
    let svg = svg((WIDTH, 340 + band), |root| {
        let (head, body) = root.split_vertically(band);
        draw_keys(&head, &keys, left)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(12)
            .margin_right(20)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(0f64..range, 0f64..top)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc(format!("tip-to-pivot distance |r| ({u})"))
            .x_label_formatter(&|v| tick(*v, range))
            .y_desc("poses per bin")
            .y_labels((top.floor() as usize + 1).min(10))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style(text_style(14))
            .axis_desc_style(text_style(15))
            .light_line_style(WHITE)
            .bold_line_style(LIGHT)
            .draw()
            .map_err(fail)?;
        bars(&mut chart, res)?;
        if res.model.is_some() {
            chart
                .draw_series(LineSeries::new(curve.clone(), BLACK.stroke_width(2)))
                .map_err(fail)?;
        }
        if let Some(l) = res.limit.filter(|&l| l < range) {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(l, 0.0), (l, top)],
                    8,
                    5,
                    RED.stroke_width(2),
                ))
                .map_err(fail)?;
        }
        Ok(())
    })?;
    let mut caption = caption(res);
    if h.used_beyond + h.not_used_beyond > 0 {
        let _ = write!(
            caption,
            " Beyond the axis ({range:.3} {u}): {} used and {} rejected or cut away.",
            h.used_beyond, h.not_used_beyond
        );
    }
    Ok(Figure {
        id: "fig-histogram",
        title: title(res),
        svg,
        caption,
    })
}

/// The legend: the series the plot draws, in the order drawn.
fn keys(res: &Residuals, range: f64) -> Vec<Key> {
    let key = |mark, style: ShapeStyle, text: &str| Key {
        mark,
        style,
        text: text.to_string(),
    };
    let mut keys = vec![key(Mark::Bar, BLUE.mix(0.6).filled(), "poses used")];
    if res.histogram.not_used.iter().any(|&c| c > 0) {
        keys.push(key(
            Mark::Bar,
            RED.mix(0.7).filled(),
            "rejected or cut away (stacked)",
        ));
    }
    if let Some(m) = &res.model {
        let label = if m.fitted {
            "expected from the fitted noise model"
        } else if matches!(res.basis, Basis::StoredTip { .. }) {
            "expected from this recording's noise (unchanged tip)"
        } else {
            "expected from the residual variance (isotropic noise)"
        };
        keys.push(key(Mark::Line, BLACK.stroke_width(2), label));
    }
    if res.limit.is_some_and(|l| l < range) {
        let text = format!("{:.1}% limit", LIMIT_LEVEL * 100.0);
        keys.push(key(Mark::Dashed, RED.stroke_width(2), &text));
    }
    keys
}

/// The poses per bin the noise model expects, over `0..range`.
fn expected(res: &Residuals, range: f64) -> Vec<(f64, f64)> {
    let h = &res.histogram;
    let n_used: u64 = h.used.iter().sum::<u64>() + h.used_beyond;
    let expected = |x: f64| -> f64 {
        res.model.map_or(0.0, |m| {
            n_used as f64 * (m.cdf(x + h.width / 2.0) - m.cdf((x - h.width / 2.0).max(0.0)))
        })
    };
    (0..=240)
        .map(|k| {
            let x = range * k as f64 / 240.0;
            (x, expected(x))
        })
        .collect()
}

/// The bars: the poses used, those rejected or cut away stacked on them.
fn bars(chart: &mut Chart, res: &Residuals) -> Draw {
    let h = &res.histogram;
    chart
        .draw_series(
            h.used
                .iter()
                .enumerate()
                .filter(|(_, &c)| c > 0)
                .map(|(k, &c)| {
                    let x0 = k as f64 * h.width;
                    Rectangle::new(
                        [(x0, 0.0), (x0 + h.width, c as f64)],
                        BLUE.mix(0.6).filled(),
                    )
                }),
        )
        .map_err(fail)?;
    if h.not_used.iter().any(|&c| c > 0) {
        chart
            .draw_series(
                h.not_used
                    .iter()
                    .enumerate()
                    .filter(|(_, &c)| c > 0)
                    .map(|(k, &c)| {
                        let x0 = k as f64 * h.width;
                        let base = h.used[k] as f64;
                        Rectangle::new(
                            [(x0, base), (x0 + h.width, base + c as f64)],
                            RED.mix(0.7).filled(),
                        )
                    }),
            )
            .map_err(fail)?;
    }
    Ok(())
}

fn caption(res: &Residuals) -> String {
    if matches!(res.basis, Basis::StoredTip { .. }) {
        if res.model.is_some() {
            "With an unchanged tip the bars follow the black curve (the distances this recording's noise alone gives); bars beyond it mean the stored tip no longer fits the pivoting.".to_string()
        } else {
            "The distances with the stored tip; the recording gives no noise level to compare them with.".to_string()
        }
    } else if res.model.is_some() {
        "The bars should follow the black curve (the distances the fitted noise would give); a long tail or a second hump means slips or a moving divot.".to_string()
    } else {
        "The distances under the refused plain least-squares fit: one hump is noise, a second hump or a long tail means slips or a second divot.".to_string()
    }
}

fn title(res: &Residuals) -> String {
    if matches!(res.basis, Basis::StoredTip { .. }) {
        "Residual histogram against the stored tip".to_string()
    } else if res.model.is_some() {
        "Residual histogram against the noise model".to_string()
    } else {
        "Residual histogram (plain least squares; refused)".to_string()
    }
}
