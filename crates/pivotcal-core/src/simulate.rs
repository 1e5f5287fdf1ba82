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
use nalgebra::{Rotation3, Unit, UnitQuaternion, Vector3};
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
        let n = rel.poses.len().max(2) as f64 - 1.0;
        let mut tool = Vec::with_capacity(rel.poses.len());
        let mut reference = Vec::with_capacity(rel.poses.len());
        for (i, stylus_in_ref) in rel.poses.iter().enumerate() {
            let s = i as f64 / n;
            let (r_true, t_true) = reference_truth(motion, s);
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

/// The true pose of a reference drifting as `motion` says, at `s` in `[0, 1]` of the
/// recording (the path of [`Simulation::generate_with_reference`]).
fn reference_path(motion: &ReferenceMotion, s: f64) -> Pose<crate::Reference, crate::Tracker> {
    let (r, t) = reference_truth(motion, s);
    Pose::from_rotation(&r, t).expect("finite")
}

/// The rotation and translation of [`reference_path`]: a steady turn about a fixed
/// axis and a steady slide along a fixed direction from a fixed start, each growing
/// linearly with `s` to the motion's full amount.
fn reference_truth(motion: &ReferenceMotion, s: f64) -> (Rotation3<f64>, Vector3<f64>) {
    let axis = Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8));
    let direction = Vector3::new(0.6, 0.64, -0.48).normalize();
    let start = Vector3::new(-120.0, 35.0, -80.0);
    let r = Rotation3::from_axis_angle(&axis, motion.rotation_deg.to_radians() * s);
    (r, start + direction * motion.translation * s)
}

/// A phantom registration: a stylus visits several divots on a phantom in turn, is swept
/// to and fro in each (a smooth motion, as a hand makes, not independent random
/// orientations), and is carried between them; it is held still, out of any divot,
/// before the first visit and after the last. The phantom may carry a tracked reference
/// that drifts and jitters ([`PhantomRegistration::generate`]).
///
/// Ranges `(min, max)` are drawn uniformly per divot (or per transit).
#[derive(Clone, Debug, PartialEq)]
pub struct PhantomRegistration {
    /// Number of divots visited (each once, in order).
    pub divots: usize,
    /// Distance from each divot to the next (input units); no two divots are closer
    /// than the minimum.
    pub spacing: (f64, f64),
    /// Frames resting in each divot.
    pub dwell: (usize, usize),
    /// Angle the shaft is swept through in each divot, end to end (degrees).
    pub sweep_deg: (f64, f64),
    /// Frames carrying the tip from one divot to the next.
    pub transit: (usize, usize),
    /// Frames with the stylus held still (out of any divot) before the first divot and
    /// after the last.
    pub stationary: usize,
    /// True tip in the tool frame.
    pub tip: [f64; 3],
    /// The first divot in the phantom's frame (the tracker's, when the phantom carries
    /// no reference).
    pub first_divot: [f64; 3],
    /// Translation noise of the stylus poses, per coordinate (input units).
    pub noise: f64,
    /// Rotation noise of the stylus poses, per axis (degrees).
    pub rot_noise_deg: f64,
    /// Random seed: the same seed gives the same recording.
    pub seed: u64,
}

impl Default for PhantomRegistration {
    /// Eight divots 40-50 mm apart, 80-100 frames swept through 35-45 degrees in each,
    /// 10-20 frames of transit, 50 still frames at each end; the stylus of
    /// [`Simulation::default`]; the first divot about a metre in front of the tracker, as
    /// an optical tracker sees a phantom (and as the single divot of
    /// [`Simulation::default`] is).
    fn default() -> Self {
        let s = Simulation::default();
        PhantomRegistration {
            divots: 8,
            spacing: (40.0, 50.0),
            dwell: (80, 100),
            sweep_deg: (35.0, 45.0),
            transit: (10, 20),
            stationary: 50,
            tip: s.tip,
            first_divot: [60.0, 40.0, 980.0],
            noise: s.noise,
            rot_noise_deg: s.rot_noise_deg,
            seed: s.seed,
        }
    }
}

/// A simulated phantom registration: what the tracker reports and the truth.
#[derive(Clone, Debug)]
pub struct PhantomRecording {
    /// `StylusToTracker` as reported (noisy).
    pub tool: Vec<Pose<Tool, crate::Tracker>>,
    /// `ReferenceToTracker` as reported (noisy), when the phantom carries a reference.
    pub reference: Option<Vec<Pose<crate::Reference, crate::Tracker>>>,
    /// The true tip in the tool frame.
    pub tip: Point<Tool>,
    /// The true divots, in order of visit, in the phantom's frame: the reference's when
    /// there is one, else the tracker's (the phantom then stands still).
    pub pivots: Vec<Vector3<f64>>,
    /// The frames resting in each divot, `(first, last)` inclusive, in order of visit.
    pub visits: Vec<(usize, usize)>,
}

fn uniform<R: Rng>(rng: &mut R, (a, b): (f64, f64)) -> f64 {
    a + rng.random::<f64>() * (b - a)
}

fn uniform_count<R: Rng>(rng: &mut R, (a, b): (usize, usize)) -> usize {
    if b <= a {
        a
    } else {
        rng.random_range(a..=b)
    }
}

fn smoothstep(u: f64) -> f64 {
    u * u * (3.0 - 2.0 * u)
}

impl PhantomRegistration {
    /// The divots: a walk in the phantom's x-y plane (with a few units of height) from
    /// `first_divot`, each step within `spacing`, no divot closer than its minimum to
    /// an earlier one.
    fn layout<R: Rng>(&self, rng: &mut R) -> Vec<Vector3<f64>> {
        let mut pivots = vec![Vector3::from(self.first_divot)];
        while pivots.len() < self.divots {
            let last = *pivots.last().expect("one divot");
            let mut next = last;
            for _ in 0..200 {
                let d = uniform(rng, self.spacing);
                let a = rng.random::<f64>() * std::f64::consts::TAU;
                let dz = uniform(rng, (-0.1, 0.1)) * d;
                let step = Vector3::new(a.cos(), a.sin(), 0.0) * (d * d - dz * dz).sqrt()
                    + Vector3::new(0.0, 0.0, dz);
                next = last + step;
                if pivots
                    .iter()
                    .all(|p| (p - next).norm() >= self.spacing.0 * 0.999)
                {
                    break;
                }
            }
            pivots.push(next);
        }
        pivots
    }

    /// Generates the recording, the phantom carrying a reference that moves as `motion`
    /// says (its `noise` and `rot_noise_deg` are the jitter of the reported reference
    /// poses), or standing still in the tracker's frame with no reference (`None`).
    /// Deterministic for a given `seed`.
    pub fn generate(&self, motion: Option<&ReferenceMotion>) -> PhantomRecording {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x00D1_7075);
        let tip = Vector3::from(self.tip);
        let len = tip.norm();
        let shaft = if len > 0.0 { tip / len } else { Vector3::z() };
        let shaft_axis = Unit::new_normalize(shaft);
        // Tip pointing down (-Z of the phantom), the tool above the divot.
        let down = Rotation3::rotation_between(&shaft, &-Vector3::z()).unwrap_or_else(|| {
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        let pivots = self.layout(&mut rng);
        let route = self.route(&mut rng, &pivots, &shaft_axis, &down);
        let (tool, reference) = self.report(&mut rng, &route, &tip, motion);
        PhantomRecording {
            tool,
            reference: motion.is_some().then_some(reference),
            tip: Point::from_vector(tip),
            pivots,
            visits: route.visits,
        }
    }

    /// The stylus's true path in the phantom's frame: held still above the first divot,
    /// then for each divot a transit to it and a sweep in it, then a transit to the
    /// final hold above and aside of the last divot.
    fn route<R: Rng>(
        &self,
        rng: &mut R,
        pivots: &[Vector3<f64>],
        shaft_axis: &Unit<Vector3<f64>>,
        down: &Rotation3<f64>,
    ) -> Route {
        let up = Vector3::z();
        // Phantom-frame poses of the stylus (true): rotation and tip position.
        let mut path: Vec<(UnitQuaternion<f64>, Vector3<f64>)> = Vec::new();
        // Where the stylus is held still: 60 units above the first divot, and 60 above
        // and 40 aside of the last. Not twice at one point: two holds with the tip at
        // one point and the tool turned between them are, to any fit, a divot visited
        // twice (which a single-divot phantom then seemed to have a second of).
        let lifted = |k: usize, r: &UnitQuaternion<f64>, aside: f64| {
            (*r, pivots[k] + up * 60.0 + Vector3::x() * aside)
        };
        let mut visits = Vec::with_capacity(self.divots);
        let mut previous: Option<(UnitQuaternion<f64>, Vector3<f64>)> = None;
        for (k, pivot) in pivots.iter().enumerate() {
            let sweep = Sweep::draw(rng, self.sweep_deg);
            let dwell = uniform_count(rng, self.dwell).max(1);
            let first = sweep.pose_at(0.0, pivot, shaft_axis, down);
            let from = match previous {
                None => {
                    let hold = lifted(k, &first.0, 0.0);
                    for _ in 0..self.stationary {
                        path.push(hold);
                    }
                    hold
                }
                Some(p) => p,
            };
            let transit = uniform_count(rng, self.transit);
            for j in 0..transit {
                let u = (j + 1) as f64 / (transit + 1) as f64;
                let e = smoothstep(u);
                let r = from.0.slerp(&first.0, e);
                let p = from.1 * (1.0 - e)
                    + first.1 * e
                    + up * (15.0 * (std::f64::consts::PI * u).sin());
                path.push((r, p));
            }
            let begin = path.len();
            let span = dwell.saturating_sub(1).max(1) as f64;
            for j in 0..dwell {
                path.push(sweep.pose_at(j as f64 / span, pivot, shaft_axis, down));
            }
            visits.push((begin, path.len() - 1));
            previous = path.last().copied();
        }
        let end_hold = previous.map(|p| lifted(pivots.len() - 1, &p.0, 40.0));
        if let (Some(from), Some(hold)) = (previous, end_hold) {
            let transit = uniform_count(rng, self.transit);
            for j in 0..transit {
                let u = (j + 1) as f64 / (transit + 1) as f64;
                let e = smoothstep(u);
                path.push((from.0.slerp(&hold.0, e), from.1 * (1.0 - e) + hold.1 * e));
            }
        }
        let hold_start = path.len();
        if let Some(hold) = end_hold {
            for _ in 0..self.stationary {
                path.push(hold);
            }
        }
        Route {
            path,
            visits,
            hold_start,
        }
    }

    /// What the tracker reports of the route: each stylus pose carried into the
    /// tracker's frame by the (moving or still) phantom, with noise, and the phantom's
    /// reference poses with their jitter when there is a `motion`.
    #[allow(clippy::type_complexity)]
    fn report(
        &self,
        rng: &mut ChaCha8Rng,
        route: &Route,
        tip: &Vector3<f64>,
        motion: Option<&ReferenceMotion>,
    ) -> (
        Vec<Pose<Tool, crate::Tracker>>,
        Vec<Pose<crate::Reference, crate::Tracker>>,
    ) {
        let path = &route.path;
        let hold_start = route.hold_start;
        let n = path.len();
        let ref_true = |i: usize| match motion {
            Some(m) => reference_path(m, i as f64 / (n.max(2) - 1) as f64),
            None => Pose::identity(),
        };
        let t_noise = Normal::new(0.0, self.noise).expect("finite noise");
        let r_noise = Normal::new(0.0, self.rot_noise_deg.to_radians()).expect("finite noise");
        let (jt, jr) = motion.map_or((0.0, 0.0), |m| (m.noise, m.rot_noise_deg.to_radians()));
        let jt = Normal::new(0.0, jt).expect("finite jitter");
        let jr = Normal::new(0.0, jr).expect("finite jitter");
        let gauss3 = |d: &Normal<f64>, rng: &mut ChaCha8Rng| {
            Vector3::new(d.sample(rng), d.sample(rng), d.sample(rng))
        };
        let mut tool = Vec::with_capacity(n);
        let mut reference = Vec::with_capacity(n);
        // The stylus held still stays still in the tracker's frame while the phantom
        // moves on under it.
        let held_start = ref_true(0);
        let held_end = ref_true(hold_start);
        for (i, (q, p)) in path.iter().enumerate() {
            let r = q.to_rotation_matrix();
            let in_phantom =
                Pose::<Tool, crate::Reference>::from_rotation(&r, p - r * tip).expect("finite");
            let holder = if i < self.stationary {
                held_start
            } else if i >= hold_start {
                held_end
            } else {
                ref_true(i)
            };
            let truth: Pose<Tool, crate::Tracker> = holder * in_phantom;
            let noise_rot = Rotation3::new(gauss3(&r_noise, rng));
            let r_meas = noise_rot * Rotation3::from_matrix_unchecked(*truth.rotation());
            let t_meas = truth.translation() + gauss3(&t_noise, rng);
            tool.push(Pose::from_rotation(&r_meas, t_meas).expect("finite simulated pose"));
            if motion.is_some() {
                let rt = ref_true(i);
                let jitter = Rotation3::new(gauss3(&jr, rng));
                reference.push(
                    Pose::from_rotation(
                        &(jitter * Rotation3::from_matrix_unchecked(*rt.rotation())),
                        rt.translation() + gauss3(&jt, rng),
                    )
                    .expect("finite"),
                );
            }
        }
        (tool, reference)
    }
}

/// The stylus's true path through a phantom registration, in the phantom's frame.
struct Route {
    /// Rotation and tip position of every frame.
    path: Vec<(UnitQuaternion<f64>, Vector3<f64>)>,
    /// The frames resting in each divot, `(first, last)` inclusive.
    visits: Vec<(usize, usize)>,
    /// The first frame of the final hold.
    hold_start: usize,
}

/// How one divot is swept: about a base tilt, two tilt angles oscillating with
/// different periods (a Lissajous path over the cone), a slow turn in the fingers
/// about the shaft. Drawn once per divot so its poses are a function of time alone.
struct Sweep {
    base: Rotation3<f64>,
    grip: f64,
    amplitude: f64,
    cycles: [f64; 3],
    phases: [f64; 3],
    turn: f64,
}

impl Sweep {
    /// Draws one divot's sweep, its swept angle end to end within `sweep_deg`.
    fn draw<R: Rng>(rng: &mut R, sweep_deg: (f64, f64)) -> Sweep {
        let base_tilt = uniform(rng, (5.0, 20.0)).to_radians();
        let base_azimuth = rng.random::<f64>() * std::f64::consts::TAU;
        let grip = uniform(rng, (-30.0, 30.0)).to_radians();
        let amplitude = 0.5 * uniform(rng, sweep_deg).to_radians();
        let cycles = [
            uniform(rng, (0.6, 1.5)),
            uniform(rng, (0.6, 1.5)),
            uniform(rng, (0.3, 1.0)),
        ];
        let phases: [f64; 3] = std::array::from_fn(|_| rng.random::<f64>() * std::f64::consts::TAU);
        let turn = uniform(rng, (5.0, 20.0)).to_radians();
        let base = Rotation3::from_axis_angle(
            &Unit::new_normalize(Vector3::new(base_azimuth.cos(), base_azimuth.sin(), 0.0)),
            base_tilt,
        );
        Sweep {
            base,
            grip,
            amplitude,
            cycles,
            phases,
            turn,
        }
    }

    /// The stylus pose at `s` (0 to 1) through the dwell, the tip in `pivot`.
    fn pose_at(
        &self,
        s: f64,
        pivot: &Vector3<f64>,
        shaft_axis: &Unit<Vector3<f64>>,
        down: &Rotation3<f64>,
    ) -> (UnitQuaternion<f64>, Vector3<f64>) {
        let w = |i: usize| (std::f64::consts::TAU * self.cycles[i] * s + self.phases[i]).sin();
        let tilt = Rotation3::new(Vector3::new(
            self.amplitude * w(0),
            self.amplitude * w(1),
            0.0,
        ));
        let spin = Rotation3::from_axis_angle(shaft_axis, self.grip + self.turn * w(2));
        let r = tilt * self.base * down * spin;
        (UnitQuaternion::from_rotation_matrix(&r), *pivot)
    }
}
