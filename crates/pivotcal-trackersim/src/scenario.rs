//! A scenario: everything that decides a recording (tool, sensor, hand, field,
//! divots, reference, seed), and its generation. One seed gives one recording; the
//! random streams of the field, the hand, the schedule and the noise are separate, so
//! changing the noise leaves the motion as it was.

use crate::em;
use crate::field::Field;
use crate::hand::{attitudes, Attitude, Motion};
use crate::optical;
use crate::reference::{ReferenceSpec, Trajectory};
use crate::rot::{frame_to_frame, rotation_between, rotation_vector};
use crate::schedule::{phases, slips, Phase};
use crate::tools::{self, Tool};
use crate::{Recording, SimPose};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

/// How the tracker measures a tool.
#[derive(Clone, Debug)]
pub enum Sensor {
    /// Optical tool: markers (tool frame), fitted per frame by Kabsch from noisy marker
    /// positions. Noise sd in mm: `lateral_sd` on camera x and y, `depth_sd` on camera z.
    /// A frame with fewer than three markers seen is reported missing.
    Optical {
        /// Marker centres in the tool frame (mm).
        markers: Vec<Vector3<f64>>,
        /// Marker noise across the image (camera x and y), mm.
        lateral_sd: f64,
        /// Marker noise along the line of sight (camera z), mm.
        depth_sd: f64,
        /// Probability that a marker is not seen in a frame.
        missing_marker_prob: f64,
    },
    /// Electromagnetic 6DOF sensor: position noise sd (mm per coordinate) and
    /// orientation noise sd (deg per axis).
    Em {
        /// Position noise, mm per coordinate.
        position_sd: f64,
        /// Orientation noise, degrees per axis.
        orientation_sd_deg: f64,
    },
    /// Independent isotropic pose noise (the textbook model), for comparison.
    Isotropic {
        /// Translation noise, mm per coordinate.
        trans_sd: f64,
        /// Rotation noise, degrees per axis.
        rot_sd_deg: f64,
    },
}

impl Sensor {
    /// An NDI Polaris-like camera measuring `tool`'s markers: 0.09 mm lateral, 0.27 mm
    /// in depth (the depth error of a stereo camera at 1.5 m is about three times the
    /// lateral one), no markers lost.
    pub fn polaris(tool: &Tool) -> Sensor {
        Sensor::Optical {
            markers: tool.markers.clone(),
            lateral_sd: 0.09,
            depth_sd: 0.27,
            missing_marker_prob: 0.0,
        }
    }

    /// This sensor without noise (and without lost markers).
    pub fn noiseless(&self) -> Sensor {
        match self {
            Sensor::Optical { markers, .. } => Sensor::Optical {
                markers: markers.clone(),
                lateral_sd: 0.0,
                depth_sd: 0.0,
                missing_marker_prob: 0.0,
            },
            Sensor::Em { .. } => Sensor::Em {
                position_sd: 0.0,
                orientation_sd_deg: 0.0,
            },
            Sensor::Isotropic { .. } => Sensor::Isotropic {
                trans_sd: 0.0,
                rot_sd_deg: 0.0,
            },
        }
    }

    /// The pose reported for true pose `(r, t)`, `None` when the tool is not seen.
    /// `markers` replaces the optical geometry (a reference measured by the same camera).
    pub(crate) fn measure<R: Rng>(
        &self,
        rng: &mut R,
        pose: (&Matrix3<f64>, &Vector3<f64>),
        markers: Option<&[Vector3<f64>]>,
        field: Option<&Field>,
    ) -> Option<(Matrix3<f64>, Vector3<f64>)> {
        match self {
            Sensor::Optical {
                markers: own,
                lateral_sd,
                depth_sd,
                missing_marker_prob,
            } => {
                let m = markers.unwrap_or(own);
                let seen = optical::observe(
                    rng,
                    m,
                    pose,
                    *lateral_sd,
                    *depth_sd,
                    *missing_marker_prob,
                    field,
                );
                optical::fit(m, &seen)
            }
            Sensor::Em {
                position_sd,
                orientation_sd_deg,
            } => Some(em::em(rng, pose, *position_sd, *orientation_sd_deg, field)),
            Sensor::Isotropic {
                trans_sd,
                rot_sd_deg,
            } => Some(em::isotropic(rng, pose, *trans_sd, *rot_sd_deg, field)),
        }
    }
}

/// Where the tracker looks. The tracker frame is the camera's (or the EM field
/// generator's): z is the depth axis, the camera at the origin looking down -z, so the
/// working volume is in front of it at negative z.
#[derive(Clone, Debug)]
pub struct Camera {
    /// The centre of the working volume in the tracker frame (mm).
    pub volume_center: Vector3<f64>,
    /// The side of the working-volume cube (mm), over which the distortion's RMS is set.
    pub volume_size: f64,
}

impl Default for Camera {
    fn default() -> Camera {
        Camera {
            volume_center: Vector3::new(0.0, 0.0, -1500.0),
            volume_size: 1000.0,
        }
    }
}

impl Camera {
    /// The unit direction from the working volume's centre toward the camera.
    pub fn toward_camera(&self) -> Vector3<f64> {
        let c = -self.volume_center;
        if c.norm() > 1e-9 {
            c.normalize()
        } else {
            Vector3::z()
        }
    }
}

/// Everything that decides a recording. `Scenario::default()` is a 4-marker passive
/// stylus on an NDI-like camera, pivoted by hand in one divot for 500 poses.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Seed of every random draw.
    pub seed: u64,
    /// Number of tool frames.
    pub poses: usize,
    /// Tool frame rate (Hz; trackers report at 20-60 Hz).
    pub rate_hz: f64,
    /// Largest tilt of the shaft from its mean direction (deg).
    pub cone_deg: f64,
    /// Largest spin of the tool about its shaft (deg); an optical tool cannot turn its
    /// markers away from the camera, so this stays well below 90.
    pub spin_deg: f64,
    /// The mean shaft direction (from the tip toward the tool) in the tracker frame.
    pub shaft_dir: Vector3<f64>,
    /// True tip in the tool frame (mm).
    pub tip: Vector3<f64>,
    /// The direction in the tool frame that faces the camera at rest.
    pub facing: Vector3<f64>,
    /// How the tracker measures the tool.
    pub sensor: Sensor,
    /// How the hand moves the tool.
    pub motion: Motion,
    /// 3D RMS (mm) over the working volume of the field distortion; 0 for none.
    pub distortion_rms: f64,
    /// Seed of the distortion field alone (`None`: drawn from `seed`). Recordings made
    /// in one tracker share its field: give them one `field_seed` and their own `seed`s.
    pub field_seed: Option<u64>,
    /// Where the tracker looks.
    pub camera: Camera,
    /// Round translations and rotation entries to f32, as trackers with single precision
    /// output do.
    pub float32: bool,
    /// Fraction of all poses in which the tip has slipped 2-20 mm out of its divot (in
    /// short excursions during the sweeps).
    pub slip_fraction: f64,
    /// Divot positions (mm) in the tracker frame at the start of the recording, visited
    /// in turn. With a reference they move with it.
    pub divots: Vec<Vector3<f64>>,
    /// Fraction of the poses spent travelling between consecutive divots.
    pub transit_fraction: f64,
    /// Frames held still at the start and at the end of each divot visit.
    pub hold_frames: usize,
    /// Greater than 0: no fixed point at all, the tip wanders smoothly up to this far
    /// (mm) from where it starts.
    pub free_hand_mm: f64,
    /// A moving reference that the divots are fixed to.
    pub reference: Option<ReferenceSpec>,
    /// Lag-1 correlation of the tool's pose noise from frame to frame (0: independent
    /// frames). A tracker that filters its output, or vibration slower than the frame
    /// rate, makes each frame's random error an AR(1) continuation of the last one's;
    /// the field distortion is not affected.
    pub noise_correlation: f64,
}

impl Default for Scenario {
    fn default() -> Scenario {
        let tool = tools::ndi_stylus();
        Scenario {
            seed: 0,
            poses: 500,
            rate_hz: 40.0,
            cone_deg: 30.0,
            spin_deg: 30.0,
            shaft_dir: Vector3::new(0.0, 0.9, 0.45).normalize(),
            tip: tool.tip,
            facing: tool.facing,
            sensor: Sensor::polaris(&tool),
            motion: Motion::default(),
            distortion_rms: 0.0,
            field_seed: None,
            camera: Camera::default(),
            float32: false,
            slip_fraction: 0.0,
            divots: vec![Vector3::new(12.5, -37.0, -1480.0)],
            transit_fraction: 0.0,
            hold_frames: 0,
            free_hand_mm: 0.0,
            reference: None,
            noise_correlation: 0.0,
        }
    }
}

/// Independent random streams drawn from the seed.
struct Streams {
    field: ChaCha8Rng,
    hand: ChaCha8Rng,
    schedule: ChaCha8Rng,
    noise: ChaCha8Rng,
    reference: ChaCha8Rng,
    reference_noise: ChaCha8Rng,
    free: ChaCha8Rng,
}

impl Streams {
    fn new(seed: u64) -> Streams {
        let mut master = ChaCha8Rng::seed_from_u64(seed);
        let mut next = || ChaCha8Rng::seed_from_u64(master.random());
        Streams {
            field: next(),
            hand: next(),
            schedule: next(),
            noise: next(),
            reference: next(),
            reference_noise: next(),
            free: next(),
        }
    }
}

/// The AR(1) state of a tool's pose noise: the error of the last frame, as a rotation
/// vector and a translation.
#[derive(Default)]
struct Correlated {
    last: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl Correlated {
    /// The reported pose whose error against the noise-free measurement `clean` is
    /// `rho` times the last frame's error plus `sqrt(1 - rho^2)` times this frame's
    /// fresh error (`noisy` against `clean`), so each error keeps its variance.
    fn carry(
        &mut self,
        noisy: (Matrix3<f64>, Vector3<f64>),
        clean: Option<(Matrix3<f64>, Vector3<f64>)>,
        rho: f64,
    ) -> (Matrix3<f64>, Vector3<f64>) {
        let Some((rc, tc)) = clean else {
            return noisy;
        };
        let d = noisy.0 * rc.transpose();
        let axial = Vector3::new(
            d[(2, 1)] - d[(1, 2)],
            d[(0, 2)] - d[(2, 0)],
            d[(1, 0)] - d[(0, 1)],
        ) * 0.5;
        let sin = axial.norm().min(1.0);
        let rot = if sin > 0.0 {
            axial * (sin.asin() / sin)
        } else {
            axial
        };
        let fresh = (rot, noisy.1 - tc);
        let keep = (1.0 - rho * rho).sqrt();
        let err = match self.last {
            Some((lr, lt)) => (lr * rho + fresh.0 * keep, lt * rho + fresh.1 * keep),
            None => fresh,
        };
        self.last = Some(err);
        (crate::rot::rotation_vector(&err.0) * rc, tc + err.1)
    }
}

fn round32(r: Matrix3<f64>, t: Vector3<f64>) -> (Matrix3<f64>, Vector3<f64>) {
    (r.map(|x| x as f32 as f64), t.map(|x| x as f32 as f64))
}

impl Scenario {
    /// The same tool with another geometry: its markers (kept noise settings), tip and
    /// facing direction.
    pub fn with_tool(mut self, tool: &Tool) -> Scenario {
        self.tip = tool.tip;
        self.facing = tool.facing;
        if let Sensor::Optical { markers, .. } = &mut self.sensor {
            markers.clone_from(&tool.markers);
        }
        self
    }

    /// The distortion field this scenario's recording uses, when it has one.
    pub fn field(&self) -> Option<Field> {
        (self.distortion_rms > 0.0).then(|| {
            let mut s = Streams::new(self.field_seed.unwrap_or(self.seed));
            Field::new(
                &mut s.field,
                self.distortion_rms,
                self.camera.volume_center,
                self.camera.volume_size,
            )
        })
    }

    /// The tool's orientation for a hand attitude: the rest orientation (shaft along
    /// `shaft_dir`, `facing` turned toward the camera) spun about the shaft, then tilted.
    fn orientation(
        &self,
        rest: &Matrix3<f64>,
        basis: &(Vector3<f64>, Vector3<f64>),
        a: &Attitude,
    ) -> Matrix3<f64> {
        let s0 = self.shaft_dir.normalize();
        let u_tool = -self.tip.normalize();
        let theta = a.tilt.norm();
        let shaft = if theta > 0.0 {
            let d = (basis.0 * a.tilt.x + basis.1 * a.tilt.y) / theta;
            s0 * theta.cos() + d * theta.sin()
        } else {
            s0
        };
        rotation_between(&s0, &shaft) * rest * rotation_vector(&(u_tool * a.spin))
    }

    /// Generates the recording: true poses from the schedule and the hand, then what
    /// the tracker reports of them.
    pub fn generate(&self) -> Recording {
        let n = self.poses;
        let dt = 1.0 / self.rate_hz;
        let mut s = Streams::new(self.seed);
        let field = self.field();
        let toward = self.camera.toward_camera();
        let s0 = self.shaft_dir.normalize();
        let (rest, basis) = self.rest_and_basis(&s0, &toward);

        // What the tip does, frame by frame.
        let free = self.free_hand_mm > 0.0 || self.divots.is_empty();
        let phase = phases(
            n,
            self.divots.len(),
            self.transit_fraction,
            self.hold_frames,
            free,
        );
        let slipped = slips(&mut s.schedule, &phase, self.slip_fraction);
        let (att, tick_of) = self.hand_ticks(&mut s.hand, &phase, dt);

        let duration = n.saturating_sub(1) as f64 * dt;
        let start = self
            .divots
            .first()
            .copied()
            .unwrap_or(self.camera.volume_center);
        let trajectory = self.reference.as_ref().map(|spec| {
            Trajectory::new(
                &mut s.reference,
                spec,
                start + spec.offset,
                toward,
                duration,
            )
        });
        let place = TipPlacement {
            fixed: self.fixed_divots(trajectory.as_ref()),
            trajectory: trajectory.as_ref(),
            s0,
            start,
            wander: Wander::new(&mut s.free, self.free_hand_mm),
        };

        let mut tool = Vec::with_capacity(n);
        let mut divot_of_pose = Vec::with_capacity(n);
        let quiet = self.sensor.noiseless();
        let mut correlated = Correlated::default();
        for i in 0..n {
            let time = i as f64 * dt;
            let r = self.orientation(&rest, &basis, &att[tick_of[i]]);
            let (tip_tracker, divot) = place.tip(&phase[i], slipped[i], time);
            let t = tip_tracker - r * self.tip;
            let mut reported = self
                .sensor
                .measure(&mut s.noise, (&r, &t), None, field.as_ref());
            if self.noise_correlation > 0.0 {
                reported = reported.map(|noisy| {
                    correlated.carry(
                        noisy,
                        quiet.measure(&mut s.noise, (&r, &t), None, field.as_ref()),
                        self.noise_correlation,
                    )
                });
            }
            tool.push(reported.map(|(r, t)| {
                let (r, t) = if self.float32 { round32(r, t) } else { (r, t) };
                SimPose { time, r, t }
            }));
            divot_of_pose.push(divot);
        }

        let reference = match (&self.reference, &trajectory) {
            (Some(spec), Some(tr)) => Some(self.reported_reference(
                spec,
                tr,
                &mut s.reference_noise,
                duration,
                field.as_ref(),
            )),
            _ => None,
        };

        Recording {
            tool,
            reference,
            tip: self.tip,
            pivots: if free { Vec::new() } else { place.fixed },
            divot_of_pose,
            distortion_rms: if field.is_some() {
                self.distortion_rms
            } else {
                0.0
            },
        }
    }

    /// The tool's rest orientation (its facing side toward the camera, the tip along
    /// the shaft `s0`) and the tilt basis across the shaft, the first axis toward the
    /// camera where the shaft is not.
    fn rest_and_basis(
        &self,
        s0: &Vector3<f64>,
        toward: &Vector3<f64>,
    ) -> (Matrix3<f64>, (Vector3<f64>, Vector3<f64>)) {
        let u_tool = -self.tip.normalize();
        let rest = frame_to_frame(&u_tool, &self.facing, s0, toward);
        let b1 = {
            let b = toward - s0 * s0.dot(toward);
            if b.norm() > 1e-9 {
                b.normalize()
            } else {
                s0.cross(&Vector3::x()).normalize()
            }
        };
        (rest, (b1, s0.cross(&b1)))
    }

    /// The hand's attitudes and, for every frame, the one it is at: the hand advances
    /// only on frames that are not held still.
    fn hand_ticks(
        &self,
        hand: &mut ChaCha8Rng,
        phase: &[Phase],
        dt: f64,
    ) -> (Vec<Attitude>, Vec<usize>) {
        let moving: Vec<bool> = phase
            .iter()
            .map(|p| !matches!(p, Phase::Visit { hold: true, .. }))
            .collect();
        let ticks = moving.iter().filter(|&&m| m).count().max(1);
        let att = attitudes(hand, &self.motion, ticks, dt, self.cone_deg, self.spin_deg);
        let mut tick = 0usize;
        let tick_of: Vec<usize> = moving
            .iter()
            .map(|&m| {
                let k = tick.min(ticks - 1);
                if m {
                    tick += 1;
                }
                k
            })
            .collect();
        (att, tick_of)
    }

    /// Divots in the frame they are fixed in: the reference's, or the tracker's.
    fn fixed_divots(&self, trajectory: Option<&Trajectory>) -> Vec<Vector3<f64>> {
        match trajectory {
            Some(tr) => {
                let (r0, t0) = tr.start();
                self.divots
                    .iter()
                    .map(|d| r0.transpose() * (d - t0))
                    .collect()
            }
            None => self.divots.clone(),
        }
    }

    /// The reference's frames as the tracker reports them, at its own rate and lag.
    fn reported_reference(
        &self,
        spec: &ReferenceSpec,
        tr: &Trajectory,
        rng: &mut ChaCha8Rng,
        duration: f64,
        field: Option<&Field>,
    ) -> Vec<Option<SimPose>> {
        let frames = (duration * spec.rate_hz).floor() as usize + 1;
        let markers = &spec.tool.markers;
        (0..frames)
            .map(|j| {
                let time = j as f64 / spec.rate_hz;
                let (r, t) = tr.pose(time - spec.lag_s);
                let m = if markers.len() >= 3 {
                    Some(markers.as_slice())
                } else {
                    None
                };
                self.sensor.measure(rng, (&r, &t), m, field).map(|(r, t)| {
                    let (r, t) = if self.float32 { round32(r, t) } else { (r, t) };
                    SimPose { time, r, t }
                })
            })
            .collect()
    }

    /// Poses of a tool that lies still at `pose` (tool -> tracker) during this
    /// scenario's recording, as the same tracker reports it (same sensor, field and
    /// float rounding, its own noise stream `stream`), at the tool's frame times: the
    /// other tools of a multi-tool recording.
    pub fn still_tool(
        &self,
        tool: &Tool,
        pose: (Matrix3<f64>, Vector3<f64>),
        stream: u64,
    ) -> Vec<Option<SimPose>> {
        let field = self.field();
        let mut rng =
            ChaCha8Rng::seed_from_u64(self.seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let markers = (tool.markers.len() >= 3).then_some(tool.markers.as_slice());
        (0..self.poses)
            .map(|i| {
                let time = i as f64 / self.rate_hz;
                self.sensor
                    .measure(&mut rng, (&pose.0, &pose.1), markers, field.as_ref())
                    .map(|(r, t)| {
                        let (r, t) = if self.float32 { round32(r, t) } else { (r, t) };
                        SimPose { time, r, t }
                    })
            })
            .collect()
    }

    /// The true pose of the reference (reference -> tracker) at time `t`, when the
    /// scenario has one: the truth behind [`Recording::reference`], without its lag
    /// or noise.
    pub fn reference_truth(&self, t: f64) -> Option<(Matrix3<f64>, Vector3<f64>)> {
        let spec = self.reference.as_ref()?;
        let mut s = Streams::new(self.seed);
        let duration = self.poses.saturating_sub(1) as f64 / self.rate_hz;
        let start = self
            .divots
            .first()
            .copied()
            .unwrap_or(self.camera.volume_center);
        let tr = Trajectory::new(
            &mut s.reference,
            spec,
            start + spec.offset,
            self.camera.toward_camera(),
            duration,
        );
        Some(tr.pose(t))
    }
}

/// Where the tip is in the tracker's frame, frame by frame: in its divot (or slipped
/// from it), carried between divots, or wandering free.
struct TipPlacement<'a> {
    /// The divots in the frame they are fixed in.
    fixed: Vec<Vector3<f64>>,
    /// The reference carrying the divots, if any.
    trajectory: Option<&'a Trajectory>,
    /// The shaft direction at rest.
    s0: Vector3<f64>,
    /// Where the tip starts: the first divot, or the middle of the volume.
    start: Vector3<f64>,
    /// The free hand's wandering.
    wander: Wander,
}

impl TipPlacement<'_> {
    /// The tip in the tracker's frame at `time`, in `phase` (slipped by `slipped`),
    /// with the divot it rests in.
    fn tip(
        &self,
        phase: &Phase,
        slipped: Option<Vector3<f64>>,
        time: f64,
    ) -> (Vector3<f64>, Option<usize>) {
        let fixed = &self.fixed;
        let (local, divot) = match *phase {
            Phase::Visit { divot, .. } => match slipped {
                Some(offset) => (fixed[divot] + offset, None),
                None => (fixed[divot], Some(divot)),
            },
            Phase::Transit { from, to, s } => {
                // Lift the tip off the surface on the way, toward the shaft side.
                let ease = 0.5 - 0.5 * (std::f64::consts::PI * s).cos();
                let lift = 25.0 * (std::f64::consts::PI * s).sin();
                let up = match self.trajectory {
                    Some(tr) => tr.start().0.transpose() * self.s0,
                    None => self.s0,
                };
                (
                    fixed[from] + (fixed[to] - fixed[from]) * ease + up * lift,
                    None,
                )
            }
            Phase::Free => (self.start + self.wander.at(time), None),
        };
        let tip_tracker = match phase {
            Phase::Free => local,
            _ => match self.trajectory {
                Some(tr) => {
                    let (r, tt) = tr.pose(time);
                    r * local + tt
                }
                None => local,
            },
        };
        (tip_tracker, divot)
    }
}

/// The free hand's tip path: a few slow random sinusoids, at most `range` mm from the
/// start.
struct Wander {
    terms: Vec<(Vector3<f64>, f64, f64)>,
    scale: f64,
}

impl Wander {
    fn new<R: Rng>(rng: &mut R, range: f64) -> Wander {
        let terms: Vec<(Vector3<f64>, f64, f64)> = (0..4)
            .map(|_| {
                (
                    crate::field::random_unit(rng),
                    TAU * rng.random_range(0.05..0.3),
                    rng.random_range(0.0..TAU),
                )
            })
            .collect();
        // Each term moves at most 2 from its start: the sum at most 8.
        let scale = range / 8.0;
        Wander { terms, scale }
    }

    fn at(&self, t: f64) -> Vector3<f64> {
        self.terms
            .iter()
            .map(|(d, w, p)| d * ((w * t + p).sin() - p.sin()))
            .sum::<Vector3<f64>>()
            * self.scale
    }
}
