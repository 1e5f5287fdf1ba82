//! A moving reference: a marker frame clamped to the phantom, which the divots move
//! with. It drifts smoothly (a patient or phantom pushed while recording), jitters
//! (breathing, a hand on the table) and is reported at its own rate with a lag, so
//! that pairing it with the tool's poses is part of what is tested.

use crate::field::random_unit;
use crate::rot::{frame_to_frame, rotation_vector};
use crate::tools::{self, Tool};
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use std::f64::consts::{PI, TAU};

/// How the reference moves and is reported.
#[derive(Clone, Debug)]
pub struct ReferenceSpec {
    /// The reference's own report rate (Hz); its frames are not the tool's.
    pub rate_hz: f64,
    /// Seconds by which the tool leads the reference: the reference pose stamped `t`
    /// is where the reference was at `t - lag_s`.
    pub lag_s: f64,
    /// 3D RMS (mm) of the reference's jitter: a real motion of 0.5-3 Hz that the divots
    /// share.
    pub jitter_mm: f64,
    /// Distance (mm) the reference drifts, smoothly, from the first frame to the last.
    pub travel_mm: f64,
    /// Angle (deg) the reference turns, smoothly, from the first frame to the last.
    pub rotation_deg: f64,
    /// Its marker geometry (used with an optical sensor).
    pub tool: Tool,
    /// Where the reference's origin sits relative to the first divot, in the tracker
    /// frame at the start (mm).
    pub offset: Vector3<f64>,
}

impl Default for ReferenceSpec {
    fn default() -> ReferenceSpec {
        ReferenceSpec {
            rate_hz: 30.0,
            lag_s: 0.0,
            jitter_mm: 1.5,
            travel_mm: 100.0,
            rotation_deg: 10.0,
            tool: tools::reference_frame(),
            offset: Vector3::new(-90.0, -70.0, 30.0),
        }
    }
}

/// The reference's true pose (reference -> tracker) as a function of time.
#[derive(Clone, Debug)]
pub(crate) struct Trajectory {
    r0: Matrix3<f64>,
    t0: Vector3<f64>,
    travel: Vector3<f64>,
    turn: Vector3<f64>,
    duration: f64,
    /// Per axis, `(amplitude, omega, phase)` sinusoids.
    jitter: Vec<[(f64, f64, f64); 3]>,
}

/// Jitter sinusoids per axis.
const JITTER_TERMS: usize = 3;

impl Trajectory {
    pub(crate) fn new<R: Rng>(
        rng: &mut R,
        spec: &ReferenceSpec,
        start: Vector3<f64>,
        toward_camera: Vector3<f64>,
        duration: f64,
    ) -> Trajectory {
        // The plate faces the camera; its in-plane direction is arbitrary.
        let up = if toward_camera.y.abs() < 0.9 {
            Vector3::y()
        } else {
            Vector3::x()
        };
        let r0 = frame_to_frame(&spec.tool.facing, &Vector3::z(), &toward_camera, &up);
        let mut travel = random_unit(rng);
        // Drift mostly across the image: a phantom slides on a table.
        travel -= toward_camera * travel.dot(&toward_camera) * 0.7;
        let travel = travel.normalize() * spec.travel_mm;
        let turn = random_unit(rng) * spec.rotation_deg.to_radians();
        let raw: Vec<[(f64, f64, f64); 3]> = (0..JITTER_TERMS)
            .map(|_| {
                [0, 1, 2].map(|_| {
                    (
                        rng.random_range(0.5..1.0),
                        TAU * rng.random_range(0.5..3.0),
                        rng.random_range(0.0..TAU),
                    )
                })
            })
            .collect();
        // Mean square of a sum of sinusoids of distinct frequencies: sum of a^2 / 2.
        let ms: f64 = raw.iter().flatten().map(|(a, _, _)| a * a / 2.0).sum();
        let k = if ms > 0.0 {
            spec.jitter_mm / ms.sqrt()
        } else {
            0.0
        };
        let jitter = raw
            .into_iter()
            .map(|terms| terms.map(|(a, w, p)| (a * k, w, p)))
            .collect();
        Trajectory {
            r0,
            t0: start,
            travel,
            turn,
            duration,
            jitter,
        }
    }

    /// Smooth 0 -> 1 over the recording (a half cosine), 0 before it and 1 after.
    fn ease(&self, t: f64) -> f64 {
        if self.duration <= 0.0 {
            return 0.0;
        }
        let s = (t / self.duration).clamp(0.0, 1.0);
        0.5 - 0.5 * (PI * s).cos()
    }

    /// The jitter displacement at time `t`.
    pub(crate) fn jitter_at(&self, t: f64) -> Vector3<f64> {
        let mut j = Vector3::zeros();
        for terms in &self.jitter {
            for (axis, (a, w, p)) in terms.iter().enumerate() {
                j[axis] += a * (w * t + p).sin();
            }
        }
        j
    }

    /// The true pose at time `t`.
    pub(crate) fn pose(&self, t: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let e = self.ease(t);
        let r = rotation_vector(&(self.turn * e)) * self.r0;
        (r, self.t0 + self.travel * e + self.jitter_at(t))
    }

    /// The pose at the start, without jitter: the frame in which the scenario's divot
    /// positions are given.
    pub(crate) fn start(&self) -> (Matrix3<f64>, Vector3<f64>) {
        (self.r0, self.t0)
    }
}
