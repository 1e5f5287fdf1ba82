//! The four error figures of docs/conventions.md, accumulated in one pass over residuals.
//!
//! Three different quantities are all called "RMS" by peers; we never print a bare
//! "RMS". For residuals `r_i = R_i tip + t_i - pivot`:
//! `rms_component = sqrt(sum |r|^2 / 3n)` (scikit-surgerycalibration, MITK),
//! `rms_distance = sqrt(sum |r|^2 / n)`, `mean_distance = sum |r| / n` (PLUS "error",
//! SlicerIGT "RMSE"), `max_distance = max |r|`.

use nalgebra::Vector3;
use serde::Serialize;

/// The four named error figures.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ErrorFigures {
    /// `sqrt(sum |r_i|^2 / (3n))`.
    pub rms_component: f64,
    /// `sqrt(sum |r_i|^2 / n)`.
    pub rms_distance: f64,
    /// `sum |r_i| / n`.
    pub mean_distance: f64,
    /// `max |r_i|`.
    pub max_distance: f64,
}

/// Streaming accumulator of residuals.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ResidualStats {
    n: u64,
    sum_sq: f64,
    sum_dist: f64,
    max_dist: f64,
}

impl ResidualStats {
    /// Empty.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one residual vector; returns its length.
    #[inline]
    pub fn add(&mut self, r: &Vector3<f64>) -> f64 {
        let sq = r.norm_squared();
        let d = sq.sqrt();
        self.n += 1;
        self.sum_sq += sq;
        self.sum_dist += d;
        if d > self.max_dist {
            self.max_dist = d;
        }
        d
    }

    /// Combines two halves.
    pub fn merge(&mut self, other: &Self) {
        self.n += other.n;
        self.sum_sq += other.sum_sq;
        self.sum_dist += other.sum_dist;
        self.max_dist = self.max_dist.max(other.max_dist);
    }

    /// Number of residuals.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Sum of squared residual lengths.
    pub fn sum_squares(&self) -> f64 {
        self.sum_sq
    }

    /// The four figures (zeros when empty).
    pub fn figures(&self) -> ErrorFigures {
        if self.n == 0 {
            return ErrorFigures {
                rms_component: 0.0,
                rms_distance: 0.0,
                mean_distance: 0.0,
                max_distance: 0.0,
            };
        }
        let n = self.n as f64;
        ErrorFigures {
            rms_component: (self.sum_sq / (3.0 * n)).sqrt(),
            rms_distance: (self.sum_sq / n).sqrt(),
            mean_distance: self.sum_dist / n,
            max_distance: self.max_dist,
        }
    }
}
