//! Does the guidance help? A simulated hand that reads the guidance words and tilts as
//! they say, against a hand that tilts at random within the same cone, both pivoting
//! the simulator's optical stylus until the live calibration's 95% radius reaches the
//! target. The figure is the ratio of the median poses each needs:
//!
//! ```sh
//! cargo test -p pivotcal-engine --test live_guidance -- --nocapture
//! ```

use nalgebra::{Rotation3, Unit, Vector3};
use pivotcal_core::{Pose, Tool, Tracker};
use pivotcal_engine::{LiveCalibration, Options, StopReason, StopRule};
use pivotcal_trackersim::{Motion, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Poses per burst: the hand holds a tilt for half a second (at 40 Hz) before it reads
/// the guidance again.
const BURST: usize = 20;
/// The widest tilt the hand reaches (deg), less the wobble of a burst about its aim.
const CONE_DEG: f64 = 27.0;
const WOBBLE_DEG: f64 = 3.0;
/// The target radius (mm) and the most poses a run may take.
const TARGET: f64 = 0.2;
const MAX_POSES: usize = 20_000;

/// The hand's rest: the default stylus's mean shaft direction.
fn rest() -> Vector3<f64> {
    Scenario::default().shaft_dir.normalize()
}

/// The shaft tilted from the rest by `theta_deg` towards `towards` (a tracker-frame
/// direction; its part along the rest is ignored).
fn tilted(towards: Vector3<f64>, theta_deg: f64) -> Vector3<f64> {
    let s0 = rest();
    let d = towards - s0 * s0.dot(&towards);
    if d.norm() < 1e-9 {
        return s0;
    }
    let axis = Unit::new_normalize(s0.cross(&d));
    Rotation3::from_axis_angle(&axis, theta_deg.to_radians()) * s0
}

/// What the guidance words ask for, read as a person would: each side word is a
/// tracker axis (right +x, up +y, towards the tracker +z), the number before "deg" the
/// tilt.
fn read_guidance(text: &str) -> (Vector3<f64>, f64) {
    let words: Vec<&str> = text
        .split(|c: char| !c.is_alphanumeric() && c != '.')
        .filter(|w| !w.is_empty())
        .collect();
    let mut towards = Vector3::zeros();
    for w in &words {
        towards += match *w {
            "right" => Vector3::x(),
            "left" => -Vector3::x(),
            "up" => Vector3::y(),
            "down" => -Vector3::y(),
            "towards" => Vector3::z(),
            "away" => -Vector3::z(),
            _ => Vector3::zeros(),
        };
    }
    let deg = words
        .windows(2)
        .find(|w| w[1] == "deg")
        .and_then(|w| w[0].parse().ok())
        .unwrap_or(CONE_DEG);
    (towards, deg)
}

/// Half a second of pivoting about the aim `shaft`: the simulator's hand wobbling a
/// few degrees about it and spinning the tool, measured by the optical tracker.
fn burst(shaft: Vector3<f64>, seed: u64, t0: f64) -> Vec<(f64, Pose<Tool, Tracker>)> {
    let rec = Scenario {
        poses: BURST,
        seed,
        cone_deg: WOBBLE_DEG,
        shaft_dir: shaft,
        motion: Motion::Smooth { speed_deg_s: 30.0 },
        ..Scenario::default()
    }
    .generate();
    rec.tool
        .iter()
        .flatten()
        .map(|p| (t0 + p.time, Pose::new(p.r, p.t).expect("a rotation")))
        .collect()
}

/// A tilt uniform over the cone's cap.
fn random_aim(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let cos_max = CONE_DEG.to_radians().cos();
    let theta = (1.0 - rng.random::<f64>() * (1.0 - cos_max)).acos();
    let phi = rng.random_range(0.0..std::f64::consts::TAU);
    let s0 = rest();
    let e1 = s0.cross(&Vector3::x()).normalize();
    let e2 = s0.cross(&e1);
    tilted(e1 * phi.cos() + e2 * phi.sin(), theta.to_degrees())
}

/// How the hand chooses its next tilt.
#[derive(Clone, Copy, PartialEq)]
enum Hand {
    /// As the guidance words say.
    Guided,
    /// Uniformly over the cone's cap.
    Random,
    /// In a random direction, always at the cone's edge: what the guidance's "to
    /// about N deg" alone would give, without its direction.
    RandomAtEdge,
}

/// Poses a run needs to reach the target.
fn run(seed: u64, hand: Hand) -> usize {
    let rule = StopRule {
        until_ci: Some(TARGET),
        ..StopRule::default()
    };
    let mut live = LiveCalibration::<Tracker>::new("sim", Options::default(), rule, None);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut t = 0.0;
    for k in 0u64.. {
        let guidance = live.status().guidance.map(|g| g.to_string());
        let aim = match (&guidance, hand) {
            (Some(text), Hand::Guided) => {
                let (towards, deg) = read_guidance(text);
                tilted(towards, deg.min(CONE_DEG))
            }
            (Some(_), Hand::RandomAtEdge) => {
                let d = random_aim(&mut rng) - rest();
                tilted(d, CONE_DEG)
            }
            _ => random_aim(&mut rng),
        };
        for (time, pose) in burst(aim, seed * 100_000 + k, t) {
            t = time + 0.025;
            if let Some(stop) = live.push(time, time, &pose, None).stop {
                assert!(matches!(stop, StopReason::Radius { .. }), "{stop:?}");
                return live.len() as usize;
            }
        }
        if live.len() as usize >= MAX_POSES {
            return MAX_POSES;
        }
    }
    unreachable!()
}

fn median(mut v: Vec<usize>) -> f64 {
    v.sort_unstable();
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2] as f64
    } else {
        (v[n / 2 - 1] + v[n / 2]) as f64 / 2.0
    }
}

#[test]
fn a_hand_following_the_guidance_needs_at_most_0_7_of_the_poses() {
    let runs = 41;
    let poses = |hand| (1..=runs).map(|s| run(s, hand)).collect::<Vec<usize>>();
    let (guided, random, edge) = (
        poses(Hand::Guided),
        poses(Hand::Random),
        poses(Hand::RandomAtEdge),
    );
    let (g, r, e) = (median(guided.clone()), median(random.clone()), median(edge));
    println!(
        "to a 95% radius of {TARGET} mm, median over {runs} runs: guided {g} poses, random in the cone {r} (ratio {:.2}), random at the cone's edge {e} (ratio {:.2})",
        g / r,
        g / e
    );
    assert!(r < MAX_POSES as f64, "the random hand never got there");
    assert!(g <= 0.7 * r, "guided {g} against random {r}");
}

#[test]
fn the_words_read_back_as_the_tracker_axes() {
    let (d, deg) =
        read_guidance("tilt the top left and towards the tracker (-x +z) to about 24 deg");
    assert_eq!(d, Vector3::new(-1.0, 0.0, 1.0));
    assert_eq!(deg, 24.0);
}
