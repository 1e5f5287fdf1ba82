//! The hand: how the tool's shaft tilts about the tip and spins about itself over time.
//! Real pivoting is a smooth sweep, so consecutive poses are close; the independent
//! draw of the textbooks is kept for comparison.

use nalgebra::Vector2;
use rand::Rng;
use std::f64::consts::{PI, TAU};

/// How the tool is moved about the tip.
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    /// Each pose drawn independently: the shaft uniform in the cone (uniform over the
    /// spherical cap), the spin about the shaft uniform in `+-spin_deg`.
    Independent,
    /// A hand: the tilt direction and the spin vary smoothly with time, a sum of a few
    /// random low-frequency circular and elliptical sweeps whose largest tilt is the
    /// cone's, at a mean shaft speed of `speed_deg_s` (hands pivot at about 10-60 deg/s).
    Smooth {
        /// Mean angular speed of the shaft (deg/s).
        speed_deg_s: f64,
    },
    /// Rocking about one fixed axis perpendicular to the mean shaft (no spin): the
    /// rotation leaves the tip's component along that axis undetermined.
    SingleAxis {
        /// Mean angular speed of the shaft (deg/s).
        speed_deg_s: f64,
    },
}

impl Default for Motion {
    fn default() -> Motion {
        Motion::Smooth { speed_deg_s: 30.0 }
    }
}

/// The hand's state at one instant: the shaft's tilt from the mean shaft direction as a
/// vector in the plane perpendicular to it (radians; its length is the tilt angle), and
/// the spin about the shaft (radians).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Attitude {
    pub tilt: Vector2<f64>,
    pub spin: f64,
}

/// Sweeps summed by the smooth hand.
const SWEEPS: usize = 4;

/// The attitude at `ticks` instants `dt` apart.
pub(crate) fn attitudes<R: Rng>(
    rng: &mut R,
    motion: &Motion,
    ticks: usize,
    dt: f64,
    cone_deg: f64,
    spin_deg: f64,
) -> Vec<Attitude> {
    let cone = cone_deg.to_radians();
    let spin = spin_deg.to_radians();
    match motion {
        Motion::Independent => (0..ticks)
            .map(|_| {
                let cos_t = 1.0 - rng.random::<f64>() * (1.0 - cone.cos());
                let theta = cos_t.clamp(-1.0, 1.0).acos();
                let phi = rng.random_range(0.0..TAU);
                let psi = if spin > 0.0 {
                    rng.random_range(-spin..spin)
                } else {
                    0.0
                };
                Attitude {
                    tilt: Vector2::new(phi.cos(), phi.sin()) * theta,
                    spin: psi,
                }
            })
            .collect(),
        Motion::SingleAxis { speed_deg_s } => {
            let omega = if cone > 0.0 {
                speed_deg_s.to_radians() * PI / (2.0 * cone)
            } else {
                0.0
            };
            let phase = rng.random_range(0.0..TAU);
            (0..ticks)
                .map(|i| Attitude {
                    tilt: Vector2::new(cone * (omega * i as f64 * dt + phase).sin(), 0.0),
                    spin: 0.0,
                })
                .collect()
        }
        Motion::Smooth { speed_deg_s } => {
            smooth(rng, ticks, dt, cone, spin, speed_deg_s.to_radians())
        }
    }
}

/// One random sweep: an ellipse traced at angular frequency `omega`.
struct Sweep {
    omega: f64,
    amplitude: f64,
    phase: f64,
    /// +-pi/2: circling one way or the other; in between: an ellipse.
    quadrature: f64,
}

fn smooth<R: Rng>(
    rng: &mut R,
    ticks: usize,
    dt: f64,
    cone: f64,
    spin: f64,
    speed: f64,
) -> Vec<Attitude> {
    let sweeps: Vec<Sweep> = (0..SWEEPS)
        .map(|_| Sweep {
            omega: TAU * rng.random_range(0.05..0.4),
            amplitude: rng.random_range(0.4..1.0),
            phase: rng.random_range(0.0..TAU),
            quadrature: rng.random_range(0.3..1.0)
                * if rng.random_bool(0.5) { 1.0 } else { -1.0 }
                * PI
                / 2.0,
        })
        .collect();
    let spins: Vec<(f64, f64, f64)> = (0..SWEEPS)
        .map(|_| {
            (
                TAU * rng.random_range(0.05..0.4),
                rng.random_range(0.4..1.0),
                rng.random_range(0.0..TAU),
            )
        })
        .collect();
    let raw = |time_scale: f64| -> (Vec<Vector2<f64>>, Vec<f64>) {
        let tilt = (0..ticks)
            .map(|i| {
                let t = i as f64 * dt * time_scale;
                sweeps
                    .iter()
                    .map(|s| {
                        let a = s.omega * t + s.phase;
                        Vector2::new(a.cos(), (a + s.quadrature).sin()) * s.amplitude
                    })
                    .sum::<Vector2<f64>>()
            })
            .collect::<Vec<_>>();
        let psi = (0..ticks)
            .map(|i| {
                let t = i as f64 * dt * time_scale;
                spins
                    .iter()
                    .map(|(w, a, p)| a * (w * t + p).sin())
                    .sum::<f64>()
            })
            .collect();
        (tilt, psi)
    };
    // Scale the tilts so the largest reaches the cone, then time so the mean speed is
    // the hand's; the largest tilt depends a little on the time scale, so twice.
    let mut time_scale = 1.0;
    let mut result = Vec::new();
    for _ in 0..3 {
        let (tilt, psi) = raw(time_scale);
        let max_tilt = tilt.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let max_spin = psi.iter().map(|p| p.abs()).fold(0.0, f64::max);
        let k = if max_tilt > 0.0 { cone / max_tilt } else { 0.0 };
        let ks = if max_spin > 0.0 { spin / max_spin } else { 0.0 };
        result = tilt
            .iter()
            .zip(&psi)
            .map(|(v, p)| Attitude {
                tilt: v * k,
                spin: p * ks,
            })
            .collect::<Vec<_>>();
        if ticks < 2 || speed <= 0.0 {
            break;
        }
        let path: f64 = result
            .windows(2)
            .map(|w| (w[1].tilt - w[0].tilt).norm())
            .sum();
        let mean_speed = path / ((ticks - 1) as f64 * dt);
        if mean_speed <= 0.0 {
            break;
        }
        time_scale *= speed / mean_speed;
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn mean_speed_deg_s(a: &[Attitude], dt: f64) -> f64 {
        let path: f64 = a.windows(2).map(|w| (w[1].tilt - w[0].tilt).norm()).sum();
        path.to_degrees() / ((a.len() - 1) as f64 * dt)
    }

    #[test]
    fn smooth_hand_sweeps_the_cone_at_the_asked_speed() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let a = attitudes(
            &mut rng,
            &Motion::Smooth { speed_deg_s: 30.0 },
            500,
            0.025,
            30.0,
            20.0,
        );
        let max = a
            .iter()
            .map(|x| x.tilt.norm().to_degrees())
            .fold(0.0, f64::max);
        assert!((max - 30.0).abs() < 1.0, "max tilt {max}");
        let speed = mean_speed_deg_s(&a, 0.025);
        assert!((speed - 30.0).abs() < 3.0, "speed {speed}");
        // Frame to frame the shaft moves about speed/rate: under 2 degrees here.
        for w in a.windows(2) {
            assert!((w[1].tilt - w[0].tilt).norm().to_degrees() < 3.0);
        }
        let max_spin = a
            .iter()
            .map(|x| x.spin.abs().to_degrees())
            .fold(0.0, f64::max);
        assert!((max_spin - 20.0).abs() < 1e-6);
    }

    #[test]
    fn independent_draws_stay_in_the_cone_and_fill_it() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let a = attitudes(&mut rng, &Motion::Independent, 4000, 0.025, 30.0, 45.0);
        let tilts: Vec<f64> = a.iter().map(|x| x.tilt.norm().to_degrees()).collect();
        assert!(tilts.iter().all(|&t| t <= 30.0 + 1e-9));
        // Uniform over the cap: half of the cap's area lies beyond this angle.
        let half = (1.0 - (1.0 - 30f64.to_radians().cos()) / 2.0)
            .acos()
            .to_degrees();
        let beyond = tilts.iter().filter(|&&t| t > half).count() as f64 / 4000.0;
        assert!((beyond - 0.5).abs() < 0.04, "{beyond}");
    }

    #[test]
    fn single_axis_rocks_in_one_plane() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let a = attitudes(
            &mut rng,
            &Motion::SingleAxis { speed_deg_s: 20.0 },
            400,
            0.025,
            30.0,
            45.0,
        );
        assert!(a.iter().all(|x| x.tilt.y == 0.0 && x.spin == 0.0));
        let speed = mean_speed_deg_s(&a, 0.025);
        assert!((speed - 20.0).abs() < 3.0, "{speed}");
    }
}
