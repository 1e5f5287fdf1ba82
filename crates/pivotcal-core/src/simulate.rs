//! Recordings with a known answer, for tests, benchmarks and `pivotcal simulate`.
//!
//! The tool pivots about `pivot` with its tip (tool frame) at `tip`: each pose tilts the
//! shaft (the tool-frame direction of `tip`) to a random direction within `cone_deg` of
//! the vertical, uniformly over the cone's solid angle, and spins it about the shaft by
//! a random angle (a HiBall wand or stylus turned in the fingers). Noise: isotropic
//! Gaussian on the translation (`noise`, input units per coordinate) and a small random
//! rotation (`rot_noise_deg` per axis) applied in the tracker frame. A fraction of poses
//! can be "slips": the tip leaves the divot by 2-20 units in a random direction.

use crate::frame::{Frame, Tool};
use crate::point::Point;
use crate::pose::Pose;
use nalgebra::{Rotation3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};

/// Parameters of a simulated pivot recording.
#[derive(Clone, Debug, PartialEq)]
pub struct Simulation {
    /// Number of poses.
    pub poses: usize,
    /// Half-angle of the cone the shaft sweeps (degrees).
    pub cone_deg: f64,
    /// Spin about the shaft: each pose turns by a uniform angle in `[-spin_deg, spin_deg]`.
    pub spin_deg: f64,
    /// Translation noise, standard deviation per coordinate (input units).
    pub noise: f64,
    /// Rotation noise, standard deviation per axis (degrees).
    pub rot_noise_deg: f64,
    /// Fraction of poses whose tip slipped out of the divot.
    pub outlier_fraction: f64,
    /// Slip size range (input units).
    pub slip_range: (f64, f64),
    /// True tip in the tool frame.
    pub tip: [f64; 3],
    /// True pivot in the tracker frame.
    pub pivot: [f64; 3],
    /// Random seed: the same seed gives the same recording.
    pub seed: u64,
}

impl Default for Simulation {
    /// Like a HiBall wand: ~200 mm tip offset, 0.2 mm and 0.02 deg noise, 30 deg cone,
    /// full spin about the shaft.
    fn default() -> Self {
        Simulation {
            poses: 500,
            cone_deg: 30.0,
            spin_deg: 180.0,
            noise: 0.2,
            rot_noise_deg: 0.02,
            outlier_fraction: 0.0,
            slip_range: (2.0, 20.0),
            tip: [12.5, -7.25, 198.0],
            pivot: [412.0, -150.5, 1020.0],
            seed: 1,
        }
    }
}

/// A simulated recording: the noisy poses, which are slips, and the truth.
#[derive(Clone, Debug)]
pub struct SimulatedRecording<W: Frame> {
    /// The measured poses.
    pub poses: Vec<Pose<Tool, W>>,
    /// `true` for poses whose tip slipped (outliers by construction).
    pub slipped: Vec<bool>,
    /// The true tip.
    pub tip: Point<Tool>,
    /// The true pivot.
    pub pivot: Point<W>,
}

fn random_unit<R: Rng>(rng: &mut R) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            StandardNormal.sample(rng),
            StandardNormal.sample(rng),
            StandardNormal.sample(rng),
        );
        let n: f64 = v.norm();
        if n > 1e-9 {
            return v / n;
        }
    }
}

impl Simulation {
    /// Generates the recording. Deterministic for a given `seed`.
    pub fn generate<W: Frame>(&self) -> SimulatedRecording<W> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let tip = Vector3::from(self.tip);
        let pivot = Vector3::from(self.pivot);
        let len = tip.norm();
        let shaft = if len > 0.0 { tip / len } else { Vector3::z() };
        // Base orientation: the tool above the pivot, tip pointing down (-Z tracker).
        let base = Rotation3::rotation_between(&shaft, &-Vector3::z()).unwrap_or_else(|| {
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        let cos_max = self.cone_deg.to_radians().cos();
        let rot_noise = Normal::new(0.0, self.rot_noise_deg.to_radians()).expect("finite noise");
        let t_noise = Normal::new(0.0, self.noise).expect("finite noise");
        let shaft_axis = Unit::new_normalize(shaft);
        let mut poses = Vec::with_capacity(self.poses);
        let mut slipped = Vec::with_capacity(self.poses);
        for _ in 0..self.poses {
            // Tilt: direction uniform over the spherical cap of half-angle cone_deg.
            let cos_theta: f64 = 1.0 - rng.random::<f64>() * (1.0 - cos_max);
            let theta = cos_theta.clamp(-1.0, 1.0).acos();
            let phi = rng.random::<f64>() * std::f64::consts::TAU;
            let tilt_axis = Unit::new_normalize(Vector3::new(phi.cos(), phi.sin(), 0.0));
            let tilt = Rotation3::from_axis_angle(&tilt_axis, theta);
            let spin_angle = (rng.random::<f64>() * 2.0 - 1.0) * self.spin_deg.to_radians();
            let spin = Rotation3::from_axis_angle(&shaft_axis, spin_angle);
            let r_true = tilt * base * spin;
            let t_true = pivot - r_true * tip;
            let noise_rot = Rotation3::new(Vector3::new(
                rot_noise.sample(&mut rng),
                rot_noise.sample(&mut rng),
                rot_noise.sample(&mut rng),
            ));
            let r_meas = noise_rot * r_true;
            let mut t_meas = t_true
                + Vector3::new(
                    t_noise.sample(&mut rng),
                    t_noise.sample(&mut rng),
                    t_noise.sample(&mut rng),
                );
            let slip = rng.random::<f64>() < self.outlier_fraction;
            if slip {
                let size = self.slip_range.0
                    + rng.random::<f64>() * (self.slip_range.1 - self.slip_range.0);
                t_meas += random_unit(&mut rng) * size;
            }
            poses.push(Pose::from_rotation(&r_meas, t_meas).expect("finite simulated pose"));
            slipped.push(slip);
        }
        SimulatedRecording {
            poses,
            slipped,
            tip: Point::from_vector(tip),
            pivot: Point::from_vector(pivot),
        }
    }
}

/// How a tracked reference (a phantom or patient carrying the divot) moves during a
/// simulated recording: a steady drift of `translation` units and `rotation_deg` degrees
/// from the first pose to the last, plus Gaussian jitter on the reference's pose as the
/// tracker reports it.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceMotion {
    /// Total drift of the reference origin over the recording (input units).
    pub translation: f64,
    /// Total rotation of the reference over the recording (degrees).
    pub rotation_deg: f64,
    /// Translation noise of the reported reference pose, per coordinate.
    pub noise: f64,
    /// Rotation noise of the reported reference pose, per axis (degrees).
    pub rot_noise_deg: f64,
}

impl Default for ReferenceMotion {
    /// 100 mm and 20 degrees over the recording, 0.1 mm and 0.01 degree jitter.
    fn default() -> Self {
        ReferenceMotion {
            translation: 100.0,
            rotation_deg: 20.0,
            noise: 0.1,
            rot_noise_deg: 0.01,
        }
    }
}

/// A simulated recording with a moving reference: what the tracker reports for the
/// stylus and for the reference, frame by frame, and the truth in the reference frame.
#[derive(Clone, Debug)]
pub struct SimulatedReferenceRecording {
    /// `StylusToTracker` as reported (noisy).
    pub tool: Vec<Pose<Tool, crate::Tracker>>,
    /// `ReferenceToTracker` as reported (noisy).
    pub reference: Vec<Pose<crate::Reference, crate::Tracker>>,
    /// The true tip in the tool frame.
    pub tip: Point<Tool>,
    /// The true pivot (the divot) in the reference frame.
    pub pivot: Point<crate::Reference>,
}

impl Simulation {
    /// A recording in which the divot sits on a moving reference: the stylus pivots
    /// about `pivot` in the reference's frame (with this simulation's noise) while the
    /// reference drifts as `motion` says. Deterministic for a given `seed`.
    pub fn generate_with_reference(&self, motion: &ReferenceMotion) -> SimulatedReferenceRecording {
        let rel = self.generate::<crate::Reference>();
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x0005_EED0_F2EF);
        let t_noise = Normal::new(0.0, motion.noise).expect("finite noise");
        let r_noise = Normal::new(0.0, motion.rot_noise_deg.to_radians()).expect("finite noise");
        let axis = Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8));
        let direction = Vector3::new(0.6, 0.64, -0.48).normalize();
        let start = Vector3::new(-120.0, 35.0, -80.0);
        let n = rel.poses.len().max(2) as f64 - 1.0;
        let mut tool = Vec::with_capacity(rel.poses.len());
        let mut reference = Vec::with_capacity(rel.poses.len());
        for (i, stylus_in_ref) in rel.poses.iter().enumerate() {
            let s = i as f64 / n;
            let r_true = Rotation3::from_axis_angle(&axis, motion.rotation_deg.to_radians() * s);
            let t_true = start + direction * motion.translation * s;
            let ref_true = Pose::<crate::Reference, crate::Tracker>::from_rotation(&r_true, t_true)
                .expect("finite");
            tool.push(ref_true * *stylus_in_ref);
            let jitter = Rotation3::new(Vector3::new(
                r_noise.sample(&mut rng),
                r_noise.sample(&mut rng),
                r_noise.sample(&mut rng),
            ));
            let t_meas = t_true
                + Vector3::new(
                    t_noise.sample(&mut rng),
                    t_noise.sample(&mut rng),
                    t_noise.sample(&mut rng),
                );
            reference.push(Pose::from_rotation(&(jitter * r_true), t_meas).expect("finite"));
        }
        SimulatedReferenceRecording {
            tool,
            reference,
            tip: rel.tip,
            pivot: rel.pivot,
        }
    }
}
