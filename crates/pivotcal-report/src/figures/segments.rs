//! The divots along the recording: a bar for each stretch resting in one divot.

use crate::page::Figure;
use crate::svg::{divot_colour, fail, svg, text_style, Draw, LIGHT, WIDTH};
use crate::time_axis::TimeAxis;
use pivotcal_engine::{MultiPivotReport, ReportData};
use plotters::prelude::*;

/// The figure.
pub(crate) fn figure(mp: &MultiPivotReport, data: &ReportData) -> Draw<Figure> {
    let axis = TimeAxis::new(data, data.columns());
    let k = mp.pivots.len().max(1);
    let svg = svg((WIDTH, 120 + 40 * k as u32), |root| {
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .margin_right(20)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(0f64..axis.end(), -0.5f64..(k as f64 - 0.5))
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc(axis.desc())
            .y_desc("divot (pivot index)")
            .y_labels(k)
            .y_label_formatter(&|v| {
                let r = v.round();
                if (v - r).abs() < 1e-6 && r >= 0.0 {
                    format!("pivot {r:.0}")
                } else {
                    String::new()
                }
            })
            .x_label_formatter(&|v| axis.tick(*v))
            .label_style(text_style(13))
            .axis_desc_style(text_style(14))
            .light_line_style(WHITE)
            .bold_line_style(LIGHT)
            .draw()
            .map_err(fail)?;
        chart
            .draw_series(mp.segments.iter().map(|s| {
                let y = s.pivot as f64;
                Rectangle::new(
                    [
                        (axis.index(s.first), y - 0.32),
                        (axis.index(s.last + 1), y + 0.32),
                    ],
                    divot_colour(s.pivot).filled(),
                )
            }))
            .map_err(fail)?;
        Ok(())
    })?;
    Ok(Figure {
        id: "fig-segments",
        title: "Divots along the recording".to_string(),
        svg,
        caption: "Each bar is a stretch of poses resting in one divot, coloured by divot; the gaps are the moves between divots, left out of the fit. A divot split into many short bars means the tip did not rest still.".to_string(),
    })
}
