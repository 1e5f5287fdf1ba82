//! The confidence region of a check's change of the tip, about the measured change,
//! with no change (×) and the tolerance (a circle about it).

use super::ellipsoid::{projections, Marks};
use crate::page::{num, Figure};
use crate::svg::Draw;
use nalgebra::Vector3;
use pivotcal_engine::{EllipsoidReport, VerifyReport};

/// The figure.
pub(crate) fn figure(e: &EllipsoidReport, r: &VerifyReport, u: &str) -> Draw<Figure> {
    let marks = Marks {
        centre: Vector3::from(r.change),
        quantity: "change of the tip",
        circle: r.tolerance.filter(|t| *t > 0.0),
    };
    let svg = projections(e, &marks, u)?;
    let mut caption = format!(
        "The {:.0}% confidence region of the tip's change (semi-axes {}, {}, {} {u}) seen along each tool axis, about the measured change (dot); × is no change.",
        e.level * 100.0,
        num(e.semi_axes[0]),
        num(e.semi_axes[1]),
        num(e.semi_axes[2])
    );
    if r.tolerance.is_some() {
        caption += " Unchanged needs the whole region inside the red dashed circle (the tolerance) in every view; changed, the whole region outside it.";
    } else {
        caption += " A region that holds the × is a tip that may not have moved.";
    }
    Ok(Figure {
        id: "fig-region",
        title: "The change's 95% confidence region".to_string(),
        svg,
        caption,
    })
}
