//! Named scenarios: the everyday tools, and the recordings that one pivot cannot fit
//! (several divots, a divot that moved, two tools in one stream, no fixed point, a
//! phantom registration), each with its truth.

use crate::hand::Motion;
use crate::reference::ReferenceSpec;
use crate::scenario::{Camera, Scenario, Sensor};
use crate::tools;
use crate::{Recording, SimPose};
use nalgebra::Vector3;

/// Two tools' poses interleaved in one stream, frame by frame.
#[derive(Clone, Debug)]
pub struct Interleaved {
    /// The merged stream. `recording.tip` is tool 0's; `pivots[k]` is tool k's divot and
    /// `divot_of_pose == Some(k)` marks tool k's poses in its divot.
    pub recording: Recording,
    /// Each tool's true tip (tool frame).
    pub tips: [Vector3<f64>; 2],
    /// Which tool each pose of the stream is from.
    pub tool_of_pose: Vec<usize>,
}

/// Two different tools (the NDI-like stylus and a six-marker body, two tips, two
/// divots 80 mm apart) reported alternately in one stream, as a tracker streaming two
/// tools under one name would: even frames tool 0, odd frames tool 1, at twice the rate.
pub fn interleaved_tools(seed: u64) -> Interleaved {
    let a = Scenario {
        seed,
        poses: 250,
        ..Scenario::default()
    };
    let b_tool = tools::six_marker();
    let b = Scenario {
        seed: seed ^ 0x5eed_0001,
        poses: 250,
        divots: vec![a.divots[0] + Vector3::new(80.0, 10.0, -20.0)],
        ..Scenario::default().with_tool(&b_tool)
    };
    let ra = a.generate();
    let rb = b.generate();
    let half = 0.5 / a.rate_hz;
    let mut tool = Vec::with_capacity(500);
    let mut divot_of_pose = Vec::with_capacity(500);
    let mut tool_of_pose = Vec::with_capacity(500);
    for i in 0..ra.tool.len() {
        tool.push(ra.tool[i]);
        divot_of_pose.push(ra.divot_of_pose[i]);
        tool_of_pose.push(0);
        tool.push(rb.tool[i].map(|p| SimPose {
            time: p.time + half,
            ..p
        }));
        divot_of_pose.push(rb.divot_of_pose[i].map(|_| 1));
        tool_of_pose.push(1);
    }
    Interleaved {
        recording: Recording {
            tool,
            reference: None,
            tip: ra.tip,
            pivots: vec![ra.pivots[0], rb.pivots[0]],
            divot_of_pose,
            distortion_rms: 0.0,
        },
        tips: [ra.tip, rb.tip],
        tool_of_pose,
    }
}

impl Scenario {
    /// The default: a four-marker passive stylus (NDI 8700340-like, tip at 160 mm) on
    /// an NDI Polaris-like camera (0.09 mm lateral, 0.27 mm depth), 500 poses at 40 Hz
    /// swept by hand over a 30 degree cone in one divot 1.5 m from the camera.
    pub fn ndi_stylus() -> Scenario {
        Scenario::default()
    }

    /// An electromagnetic pointer (sensor in the handle, tip at 160 mm) in an Aurora-like
    /// field generator's volume (a 500 mm cube 250 mm in front of it): 0.7 mm position
    /// and 0.3 degree orientation noise, and a 1.5 mm RMS field distortion.
    pub fn em_sensor() -> Scenario {
        let tool = tools::em_pointer();
        Scenario {
            tip: tool.tip,
            facing: tool.facing,
            sensor: Sensor::Em {
                position_sd: 0.7,
                orientation_sd_deg: 0.3,
            },
            distortion_rms: 1.5,
            camera: Camera {
                volume_center: Vector3::new(0.0, 0.0, -250.0),
                volume_size: 500.0,
            },
            spin_deg: 60.0,
            divots: vec![Vector3::new(10.0, -15.0, -260.0)],
            ..Scenario::default()
        }
    }

    /// `k` divots 60 mm around a circle (alternately 10 mm higher), visited in turn, 20%
    /// of the poses in transit between them and 5 frames held still at the ends of each
    /// visit: the multi-pivot case. `pivots` has `k` entries.
    pub fn several_divots(k: usize) -> Scenario {
        let c = Scenario::default().divots[0];
        let divots = (0..k)
            .map(|j| {
                let a = std::f64::consts::TAU * j as f64 / k.max(1) as f64;
                c + Vector3::new(
                    60.0 * a.cos(),
                    60.0 * a.sin(),
                    if j % 2 == 1 { 10.0 } else { 0.0 },
                )
            })
            .collect();
        Scenario {
            poses: 200 * k.max(1),
            divots,
            transit_fraction: if k > 1 { 0.2 } else { 0.0 },
            hold_frames: 5,
            ..Scenario::default()
        }
    }

    /// A divot that itself moves mid-recording: the phantom is bumped 5 mm after half
    /// the poses, with no reference to follow it. Two pivots, 5 mm apart; the first half
    /// of the poses in divot 0, the second in divot 1, no transit.
    pub fn moved_divot() -> Scenario {
        let p = Scenario::default().divots[0];
        Scenario {
            divots: vec![p, p + Vector3::new(3.0, 4.0, 0.0)],
            transit_fraction: 0.0,
            ..Scenario::default()
        }
    }

    /// Free-hand motion with no fixed point: the tip wanders up to 80 mm while the tool
    /// turns as in a sweep. No pivots; every `divot_of_pose` is `None`.
    pub fn no_pivot() -> Scenario {
        Scenario {
            free_hand_mm: 80.0,
            ..Scenario::default()
        }
    }

    /// A phantom registration as a PLUS recording holds it: 8 landmark divots on two
    /// faces of a phantom 135 mm apart (not coplanar), each swept over a 40 degree cone,
    /// 25% of the 1000 frames (20 Hz) in transit between landmarks, 10 still frames at
    /// both ends of each visit, and a reference clamped to the phantom that drifts 100 mm
    /// and turns 10 degrees over the recording and jitters 1.5 mm RMS. The pivots are in
    /// the reference frame.
    pub fn phantom_registration() -> Scenario {
        let c = Scenario::default().divots[0];
        // Face A (a plane facing the camera) and face B, 135 mm along x and 35 mm lower,
        // tilted: the eight points span three dimensions.
        let face_a = [(0.0, 0.0), (50.0, 0.0), (0.0, 45.0), (50.0, 45.0)];
        let mut divots: Vec<Vector3<f64>> = face_a
            .iter()
            .map(|&(x, y)| c + Vector3::new(x, y, 0.0))
            .collect();
        divots.extend(
            face_a
                .iter()
                .map(|&(x, y)| c + Vector3::new(135.0 + 0.5 * x, y, -35.0 - 0.8 * x)),
        );
        Scenario {
            poses: 1000,
            rate_hz: 20.0,
            cone_deg: 40.0,
            divots,
            transit_fraction: 0.25,
            hold_frames: 10,
            motion: Motion::Smooth { speed_deg_s: 35.0 },
            reference: Some(ReferenceSpec {
                rate_hz: 20.0,
                lag_s: 0.0,
                jitter_mm: 1.5,
                travel_mm: 100.0,
                rotation_deg: 10.0,
                ..ReferenceSpec::default()
            }),
            ..Scenario::default()
        }
    }

    /// The tip slips 2-20 mm out of the divot, in short excursions, in 40% of the poses.
    pub fn slipping_tip() -> Scenario {
        Scenario {
            slip_fraction: 0.4,
            ..Scenario::default()
        }
    }

    /// The tool rocked about one axis only (no spin, no second direction): the tip's
    /// component along that axis is not determined by the poses.
    pub fn single_axis() -> Scenario {
        Scenario {
            motion: Motion::SingleAxis { speed_deg_s: 20.0 },
            ..Scenario::default()
        }
    }

    /// The tip rests still in the divot most of the time: 40% of the poses held at the
    /// start and 40% at the end, the sweep in the middle fifth.
    pub fn resting_tip() -> Scenario {
        Scenario {
            hold_frames: 200,
            ..Scenario::default()
        }
    }

    /// A moving reference reported at its own rate (30 Hz against the tool's 40 Hz) and
    /// 50 ms late: pairing each tool pose with the latest reference frame mixes times.
    pub fn lagging_reference() -> Scenario {
        Scenario {
            reference: Some(ReferenceSpec {
                rate_hz: 30.0,
                lag_s: 0.05,
                ..ReferenceSpec::default()
            }),
            ..Scenario::default()
        }
    }

    /// Four landmarks visited in turn with transits: [`Scenario::several_divots`] with
    /// `k = 4`.
    pub fn four_landmarks() -> Scenario {
        Scenario::several_divots(4)
    }
}
