//! A value a person gave that a plan or a simulation cannot take, as a typed error
//! ([`InputError`]: the parameter, the value, the rule). Both front ends (the command
//! line and Python) run the same checks (`crate::checks`), so that they refuse the same
//! values; each words the error with its own name of the parameter ([`Param`]:
//! `--rot-noise`, `rot_noise`). This module names nothing else of the crate, so that
//! the plan's and the simulation's errors can carry it.

use std::fmt;

/// A parameter of a plan or a simulation, named by each front end its own way.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Param {
    /// Translation noise of the tracker.
    Noise,
    /// Rotation noise of the tracker (degrees).
    RotNoise,
    /// Distance from the tool's origin to the tip.
    Length,
    /// Half-angle of the cone the shaft sweeps (degrees).
    Cone,
    /// Spin about the shaft (degrees).
    Spin,
    /// The 95% tip uncertainty wanted.
    TargetCi,
    /// Poses planned or simulated.
    Poses,
    /// The tracker's stated RMS accuracy.
    TrackerAccuracy,
    /// Fraction of poses that slip.
    Outliers,
    /// The true tip of a simulation.
    Tip,
    /// The true pivot (first divot) of a simulation.
    Pivot,
    /// The drift of a simulated moving reference.
    ReferenceMotion,
    /// The jitter of a simulated moving reference.
    ReferenceJitter,
    /// Divots of a simulated phantom registration.
    Divots,
    /// Distance between neighbouring divots.
    DivotSpacing,
    /// Frames resting in each divot.
    Dwell,
    /// Angle swept in each divot (degrees).
    Sweep,
}

/// What a value must be.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Rule {
    /// A finite number above zero.
    Positive,
    /// Zero or a finite number above it.
    NonNegative,
    /// A finite number from `low` (excluded when `low_open`) to `high`, in `unit`.
    Between {
        /// The smallest value.
        low: f64,
        /// The largest value.
        high: f64,
        /// Whether `low` itself is refused.
        low_open: bool,
        /// The unit, for people (`degrees`), or empty.
        unit: &'static str,
    },
    /// A count of at least this.
    AtLeast(usize),
    /// A count of at most this.
    AtMost(usize),
    /// Finite numbers.
    Finite,
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Rule::Positive => f.write_str("must be a positive number"),
            Rule::NonNegative => f.write_str("must be zero or a positive number"),
            Rule::Between {
                low,
                high,
                low_open,
                unit,
            } => {
                let unit = if unit.is_empty() {
                    String::new()
                } else {
                    format!(" {unit}")
                };
                if low_open {
                    write!(f, "must be above {low} and at most {high}{unit}")
                } else {
                    write!(f, "must be between {low} and {high}{unit}")
                }
            }
            Rule::AtLeast(n) => write!(f, "must be at least {n}"),
            Rule::AtMost(n) => write!(f, "must be at most {n}"),
            Rule::Finite => f.write_str("must be finite numbers"),
        }
    }
}

/// A value that a plan or a simulation cannot take: which parameter, the value given
/// (the offending coordinate, for a point) and what it must be. The message leaves
/// the parameter's name to the front end: `{name} {error}`.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("{value}: {rule}")]
pub struct InputError {
    /// The parameter.
    pub param: Param,
    /// The value given.
    pub value: f64,
    /// What it must be.
    pub rule: Rule,
}

impl Rule {
    fn holds(self, v: f64) -> bool {
        match self {
            Rule::Positive => v.is_finite() && v > 0.0,
            Rule::NonNegative => v.is_finite() && v >= 0.0,
            Rule::Between {
                low,
                high,
                low_open,
                ..
            } => v.is_finite() && v <= high && if low_open { v > low } else { v >= low },
            Rule::AtLeast(n) => v >= n as f64,
            Rule::AtMost(n) => v <= n as f64,
            Rule::Finite => v.is_finite(),
        }
    }
}

/// `value` under `rule`, or the error naming `param`.
pub(crate) fn check(param: Param, value: f64, rule: Rule) -> Result<(), InputError> {
    if rule.holds(value) {
        Ok(())
    } else {
        Err(InputError { param, value, rule })
    }
}

/// Each coordinate of `point` finite.
pub(crate) fn finite(param: Param, point: &[f64]) -> Result<(), InputError> {
    point
        .iter()
        .try_for_each(|&v| check(param, v, Rule::Finite))
}

pub(crate) const fn degrees(low: f64, high: f64, low_open: bool) -> Rule {
    Rule::Between {
        low,
        high,
        low_open,
        unit: "degrees",
    }
}

/// The most poses a simulation makes (about 13 GB of poses in memory).
pub const MAX_SIMULATED_POSES: usize = 100_000_000;

/// The widest sweep in a divot of a phantom registration (degrees).
pub const MAX_SWEEP_DEG: f64 = 120.0;
