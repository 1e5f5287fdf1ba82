//! The figures of the pages, one file each, and which of them a calibration's page
//! shows.

pub(crate) mod coverage;
pub(crate) mod divots;
pub(crate) mod ellipsoid;
pub(crate) mod histogram;
pub(crate) mod reference;
pub(crate) mod region;
pub(crate) mod residuals;
pub(crate) mod segments;

use crate::page::Figure;
use crate::svg::Draw;
use pivotcal_engine::{Report, ReportData};

/// The figures of a calibration's page (`report` is `None` for a refusal), lengths in
/// `u`, the moving reference named `reference`.
pub(crate) fn of_calibration(
    report: Option<&Report>,
    data: &ReportData,
    u: &str,
    reference: Option<&str>,
) -> Draw<Vec<Figure>> {
    let mut figures = Vec::new();
    if let Some(res) = &data.residuals {
        figures.push(residuals::figure(res, data, u)?);
        figures.push(histogram::figure(res, u)?);
    }
    figures.push(coverage::figure(&data.coverage, report.is_none())?);
    if let Some(r) = report {
        if let Some(e) = &r.tip_ellipsoid {
            figures.push(ellipsoid::figure(e, u)?);
        }
        if let Some(mp) = &r.multi_pivot {
            figures.push(segments::figure(mp, data)?);
            if mp.pivots.len() >= 2 {
                figures.push(divots::figure(mp, u)?);
            }
        }
    }
    if let Some(columns) = &data.reference {
        figures.push(reference::figure(columns, data, u, reference)?);
    }
    Ok(figures)
}
