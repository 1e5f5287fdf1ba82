//! An ellipsoid seen along each tool axis: the tip's 95% ellipsoid, and (for a check)
//! the confidence region of the tip's change ([`super::region`]).

use crate::page::Figure;
use crate::svg::{fail, svg, text_style, tick, Area, Draw, BLUE, LIGHT, RED, WIDTH};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use pivotcal_engine::EllipsoidReport;
use plotters::prelude::*;
use std::f64::consts::TAU;

/// What the three projections of an ellipsoid mark besides its outline.
pub(crate) struct Marks<'a> {
    /// The ellipsoid's centre (tool frame, relative to the plots' origin).
    pub centre: Vector3<f64>,
    /// What the axes measure ("offset", "change of the tip").
    pub quantity: &'a str,
    /// A radius about the origin to draw (a tolerance).
    pub circle: Option<f64>,
}

/// An ellipsoid (semi-axes and their tool-frame directions) seen along each tool axis:
/// three panels, each the ellipse of its shadow, the origin marked with a cross and
/// the centre with a dot when it is elsewhere.
pub(crate) fn projections(e: &EllipsoidReport, marks: &Marks, u: &str) -> Draw<String> {
    // P = A diag(s^2) A^T; the shadow on a coordinate plane is the ellipse of P's 2x2
    // block.
    let a = Matrix3::from_columns(&[
        Vector3::from(e.axes[0]),
        Vector3::from(e.axes[1]),
        Vector3::from(e.axes[2]),
    ]);
    let s2 = Matrix3::from_diagonal(&Vector3::from(e.semi_axes).map(|s| s * s));
    let p = a * s2 * a.transpose();
    let c = marks.centre;
    let largest = e.semi_axes.iter().copied().fold(0.0, f64::max);
    let extent = (0..3)
        .map(|k| c[k].abs() + largest)
        .fold(largest, f64::max)
        .max(marks.circle.unwrap_or(0.0))
        * 1.25;
    let extent = if extent > 0.0 && extent.is_finite() {
        extent
    } else {
        1.0
    };
    let planes = [(0usize, 1usize, 2usize), (0, 2, 1), (1, 2, 0)];
    svg((WIDTH, 350), |root| {
        let panels = root.split_evenly((1, 3));
        for (panel, &plane) in panels.iter().zip(&planes) {
            shadow(panel, &p, plane, extent, marks, u)?;
        }
        Ok(())
    })
}

/// One panel: the shadow of the ellipsoid of covariance-like `p` on the plane of tool
/// axes `(i, j)`, seen along `k`.
fn shadow(
    panel: &Area,
    p: &Matrix3<f64>,
    (i, j, k): (usize, usize, usize),
    extent: f64,
    marks: &Marks,
    u: &str,
) -> Draw {
    let names = ["X", "Y", "Z"];
    let c = marks.centre;
    let block = Matrix2::new(p[(i, i)], p[(i, j)], p[(j, i)], p[(j, j)]);
    let l = block
        .cholesky()
        .map(|c| c.l())
        .unwrap_or_else(Matrix2::zeros);
    let outline: Vec<(f64, f64)> = (0..=120)
        .map(|s| {
            let t = s as f64 / 120.0 * TAU;
            let v = l * Vector2::new(t.cos(), t.sin());
            (c[i] + v.x, c[j] + v.y)
        })
        .collect();
    let mut chart = ChartBuilder::on(panel)
        .margin(8)
        .caption(
            format!("{}-{} (seen along tool {})", names[i], names[j], names[k]),
            text_style(14),
        )
        .x_label_area_size(44)
        .y_label_area_size(62)
        .build_cartesian_2d(-extent..extent, -extent..extent)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc(format!("tool {} {} ({u})", names[i], marks.quantity))
        .y_desc(format!("tool {} {} ({u})", names[j], marks.quantity))
        .label_style(text_style(11))
        .axis_desc_style(text_style(13))
        .light_line_style(WHITE)
        .bold_line_style(LIGHT)
        .x_labels(5)
        .y_labels(5)
        .x_label_formatter(&|v| tick(*v, extent))
        .y_label_formatter(&|v| tick(*v, extent))
        .draw()
        .map_err(fail)?;
    if let Some(r) = marks.circle {
        let ring: Vec<(f64, f64)> = (0..=120)
            .map(|s| {
                let t = s as f64 / 120.0 * TAU;
                (r * t.cos(), r * t.sin())
            })
            .collect();
        chart
            .draw_series(DashedLineSeries::new(ring, 6, 4, RED.stroke_width(2)))
            .map_err(fail)?;
    }
    chart
        .draw_series(std::iter::once(Polygon::new(
            outline.clone(),
            BLUE.mix(0.18).filled(),
        )))
        .map_err(fail)?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            outline,
            BLUE.stroke_width(2),
        )))
        .map_err(fail)?;
    chart
        .draw_series(std::iter::once(Cross::new(
            (0.0, 0.0),
            5,
            BLACK.stroke_width(2),
        )))
        .map_err(fail)?;
    if c.norm() > 0.0 {
        chart
            .draw_series(std::iter::once(Circle::new((c[i], c[j]), 4, BLUE.filled())))
            .map_err(fail)?;
    }
    Ok(())
}

/// The tip's 95% ellipsoid.
pub(crate) fn figure(e: &EllipsoidReport, u: &str) -> Draw<Figure> {
    let marks = Marks {
        centre: Vector3::zeros(),
        quantity: "offset",
        circle: None,
    };
    let svg = projections(e, &marks, u)?;
    let caption = format!(
        "The tip's 95% confidence ellipsoid (semi-axes {:.4}, {:.4}, {:.4} {u}) seen along each tool axis, centred on the tip (×). A long thin shape means the tool was not rotated enough across that direction.",
        e.semi_axes[0], e.semi_axes[1], e.semi_axes[2]
    );
    Ok(Figure {
        id: "fig-ellipsoid",
        title: "The tip's 95% ellipsoid".to_string(),
        svg,
        caption,
    })
}
