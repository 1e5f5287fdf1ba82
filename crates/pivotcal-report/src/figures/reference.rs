//! A moving reference's motion over time: how far it moved and turned from its first
//! pose.

use crate::page::Figure;
use crate::svg::{fail, svg, text_style, tick, Area, Draw, BLUE, LIGHT, WIDTH};
use crate::time_axis::TimeAxis;
use pivotcal_engine::report_data::{ReferenceColumn, Span};
use pivotcal_engine::ReportData;
use plotters::prelude::*;

/// The figure; `name` is the reference's.
pub(crate) fn figure(
    columns: &[ReferenceColumn],
    data: &ReportData,
    u: &str,
    name: Option<&str>,
) -> Draw<Figure> {
    let axis = TimeAxis::new(data, columns.len());
    let top_of = |pick: fn(&ReferenceColumn) -> Span| {
        columns
            .iter()
            .map(pick)
            .filter(|s| !s.is_empty())
            .map(|s| s.max)
            .fold(0.0, f64::max)
    };
    let displacement: fn(&ReferenceColumn) -> Span = |c| c.displacement;
    let angle: fn(&ReferenceColumn) -> Span = |c| c.angle_deg;
    let svg = svg((WIDTH, 460), |root| {
        let (upper, lower) = root.split_vertically(230);
        let moved = format!("moved from its start ({u})");
        panel(
            &upper,
            columns,
            &axis,
            top_of(displacement),
            &moved,
            displacement,
        )?;
        let turned = "turned from its start (deg)";
        panel(&lower, columns, &axis, top_of(angle), turned, angle)
    })?;
    let name = name.unwrap_or("the reference");
    Ok(Figure {
        id: "fig-reference",
        title: "Reference motion over time".to_string(),
        svg,
        caption: format!("How far {name} (the tracked phantom carrying the divot) moved and turned during the recording, relative to its first pose. The calibration is in its frame, so smooth motion is taken out; a sudden jump means it was bumped or poorly tracked there."),
    })
}

/// One plot over time: each column's range of `pick` and its middle.
fn panel(
    area: &Area,
    columns: &[ReferenceColumn],
    axis: &TimeAxis,
    top: f64,
    desc: &str,
    pick: fn(&ReferenceColumn) -> Span,
) -> Draw {
    let top = if top > 0.0 { top * 1.1 } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .margin_right(20)
        .x_label_area_size(44)
        .y_label_area_size(72)
        .build_cartesian_2d(0f64..axis.end(), 0f64..top)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc(axis.desc())
        .y_desc(desc)
        .y_label_formatter(&|v| tick(*v, top))
        .label_style(text_style(13))
        .axis_desc_style(text_style(14))
        .light_line_style(WHITE)
        .bold_line_style(LIGHT)
        .x_label_formatter(&|v| axis.tick(*v))
        .draw()
        .map_err(fail)?;
    let spans: Vec<(f64, Span)> = columns
        .iter()
        .enumerate()
        .filter(|(_, c)| !pick(c).is_empty())
        .map(|(k, c)| (axis.column(k).0, pick(c)))
        .collect();
    chart
        .draw_series(
            spans.iter().filter(|(_, s)| s.max > s.min).map(|(x, s)| {
                PathElement::new(vec![(*x, s.min), (*x, s.max)], BLUE.stroke_width(2))
            }),
        )
        .map_err(fail)?;
    chart
        .draw_series(LineSeries::new(
            spans.iter().map(|(x, s)| (*x, 0.5 * (s.min + s.max))),
            BLUE.stroke_width(2),
        ))
        .map_err(fail)?;
    Ok(())
}
