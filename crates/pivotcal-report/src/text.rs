//! Words and numbers the command's text output and the page share, so both say the
//! same thing the same way.

use nalgebra::Matrix3;
use pivotcal_engine::Report;

/// Decimals that give `x` about `significant` significant digits (0 to 12): a
/// metre-scale recording prints as many digits as a millimetre-scale one.
pub fn decimals(x: f64, significant: i32) -> usize {
    if !(x.is_finite() && x != 0.0) {
        return 4;
    }
    (significant - 1 - x.abs().log10().floor() as i32).clamp(0, 12) as usize
}

/// A small figure (an error, a spread, a semi-axis) with 4 significant digits, never
/// rounded to zero.
pub fn sig(x: f64) -> String {
    format!("{x:.*}", decimals(x, 4))
}

/// What the tip's ellipsoid (and the covariances) cover, in words for a table or a
/// page: with the tracker's stated accuracy, or this recording's noise alone, then
/// `advice`, how the caller gives the accuracy (a command's flag, a function's
/// argument).
pub fn covers_line(r: &Report, advice: &str) -> Option<String> {
    let u = r
        .units
        .as_ref()
        .map(|u| format!(" {u}"))
        .unwrap_or_default();
    let uncertainty = r.uncertainty.as_ref()?;
    Some(match uncertainty.tracker_accuracy {
        Some(a) => format!(
            "includes the tracker's stated accuracy ({a}{u} RMS, {})",
            uncertainty.tracker_kind.unwrap_or("optical")
        ),
        None => format!(
            "covers this recording's noise only (not the tracker's systematic error: {advice})"
        ),
    })
}

/// The 95% quantile of the chi-square distribution with 3 degrees of freedom, square
/// rooted: a 3-D normal's 95% ellipsoid has semi-axes this many sd.
const CHI3_95_SQRT: f64 = 2.795_483_482_915_108;

/// The largest semi-axis of a point's 95% ellipsoid from its covariance (`None` when
/// the covariance holds a non-finite entry).
pub fn pivot_radius95(covariance: &Matrix3<f64>) -> Option<f64> {
    if !covariance.iter().all(|x| x.is_finite()) {
        return None;
    }
    let largest = covariance.symmetric_eigen().eigenvalues.max().max(0.0);
    Some(CHI3_95_SQRT * largest.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_of_a_diagonal_covariance() {
        // sd 0.1, 0.2, 0.3: the largest semi-axis is 0.3 times sqrt(7.8147), the
        // chi-square(3) 95% quantile.
        let c = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.01, 0.04, 0.09));
        let r = pivot_radius95(&c).unwrap();
        assert!(
            (r - 0.3 * 7.814_727_903_251_178f64.sqrt()).abs() < 1e-12,
            "{r}"
        );
        assert_eq!(pivot_radius95(&Matrix3::from_element(f64::NAN)), None);
    }

    #[test]
    fn four_significant_digits() {
        assert_eq!(sig(0.012_345_6), "0.01235");
        assert_eq!(sig(123.456), "123.5");
        assert_eq!(decimals(0.0, 4), 4);
    }
}
