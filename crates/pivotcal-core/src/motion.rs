//! How well a recording's motion determines the tip, judged without units.
//!
//! The covariance of the rotation matrices, `C = S_RR / n`, is unitless. Its
//! eigenvectors are tool-frame directions; `sqrt(eigenvalue)` is, for small angles, the
//! RMS rotation (in radians) that moves that direction, i.e. how much the motion tells
//! about the tip's coordinate along it. A rotation about one fixed axis `a` leaves
//! `(R_i - Rbar) a = 0`, so its eigenvalue vanishes and the tip along `a` is
//! unobservable. These angles are the same whether the data are in mm or m, which
//! makes them the criterion for refusing a recording.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// Below this RMS angle (degrees) about every axis, all poses count as one orientation.
pub const REFUSE_SPREAD_DEG: f64 = 1.0;
/// Below this RMS angle (degrees) for the weakest direction, the recording is refused as
/// rotation about a single axis.
pub const REFUSE_AXIS_DEG: f64 = 1.0;
/// Below this overall spread (degrees), a warning says the motion is small.
pub const WARN_SPREAD_DEG: f64 = 5.0;
/// Below this RMS angle (degrees) for the weakest direction, a warning names it.
pub const WARN_AXIS_DEG: f64 = 3.0;

/// The motion of a recording, from the centred rotation sums.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// Orientation spread: approximately the RMS angle of the poses from their mean
    /// orientation, in degrees (`sqrt(trace(C) / 2)`).
    pub spread_deg: f64,
    /// RMS rotation angle, in degrees, seen by each of the three tool-frame directions
    /// in `directions`, strongest first.
    pub direction_spread_deg: [f64; 3],
    /// Unit tool-frame directions (columns), strongest first; the last is the one the
    /// motion determines worst.
    pub directions: Matrix3<f64>,
}

impl Motion {
    /// From `S_RR` and the number of poses.
    pub fn from_s_rr(s_rr: &Matrix3<f64>, n: u64) -> Motion {
        let c = if n > 0 {
            s_rr / n as f64
        } else {
            Matrix3::zeros()
        };
        let c = (c + c.transpose()) * 0.5;
        let eig = SymmetricEigen::new(c);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let mut directions = Matrix3::zeros();
        let mut spread = [0.0; 3];
        for (k, &i) in order.iter().enumerate() {
            directions.set_column(k, &eig.eigenvectors.column(i));
            spread[k] = eig.eigenvalues[i].max(0.0).sqrt().to_degrees();
        }
        let trace = c.trace().max(0.0);
        Motion {
            spread_deg: (trace / 2.0).sqrt().to_degrees(),
            direction_spread_deg: spread,
            directions,
        }
    }

    /// The tool-frame direction the motion determines worst, with a sign fixed so that
    /// its largest component is positive (stable messages).
    pub fn weakest_direction(&self) -> Vector3<f64> {
        canonical_sign(self.directions.column(2).into_owned())
    }
}

/// Flips a direction so that its largest-magnitude component is positive.
pub fn canonical_sign(v: Vector3<f64>) -> Vector3<f64> {
    let i = v.iamax();
    if v[i] < 0.0 {
        -v
    } else {
        v
    }
}
