//! What the tip is doing at each frame: held in a divot, sweeping in it, travelling
//! between divots, slipped out, or free. The frames are divided up front so that the
//! truth (`divot_of_pose`) follows from the schedule, not from the noisy poses.

use nalgebra::Vector3;
use rand::Rng;

use crate::field::random_unit;

/// The tip's activity at one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Phase {
    /// In divot `divot`; `hold`: the tool is held still (no rotation).
    Visit {
        /// Index of the divot.
        divot: usize,
        /// Held still.
        hold: bool,
    },
    /// Between divot `from` and divot `to`, `s` of the way (0..1, exclusive).
    Transit {
        /// Divot left.
        from: usize,
        /// Divot approached.
        to: usize,
        /// Fraction of the way.
        s: f64,
    },
    /// No fixed point: the free hand.
    Free,
}

/// The frames of `n` divided among `divots` visits in turn, `transit_fraction` of them
/// in the transits between visits, with `hold_frames` still frames at both ends of each
/// visit (fewer when a visit is short: at least a tenth of each visit, and two frames,
/// are left to sweep).
pub(crate) fn phases(
    n: usize,
    divots: usize,
    transit_fraction: f64,
    hold_frames: usize,
    free: bool,
) -> Vec<Phase> {
    if free || divots == 0 {
        return vec![Phase::Free; n];
    }
    let transits = divots - 1;
    let transit_total = if transits > 0 {
        ((n as f64) * transit_fraction.clamp(0.0, 0.9)).round() as usize
    } else {
        0
    };
    let per_transit = transit_total.checked_div(transits).unwrap_or(0);
    let visit_total = n - per_transit * transits;
    let per_visit = visit_total / divots;
    let mut out = Vec::with_capacity(n);
    for d in 0..divots {
        let len = if d + 1 == divots {
            visit_total - per_visit * (divots - 1)
        } else {
            per_visit
        };
        let hold = hold_frames.min(len.saturating_sub((len / 10).max(2)) / 2);
        for j in 0..len {
            out.push(Phase::Visit {
                divot: d,
                hold: j < hold || j >= len - hold,
            });
        }
        if d + 1 < divots {
            for j in 0..per_transit {
                out.push(Phase::Transit {
                    from: d,
                    to: d + 1,
                    s: (j + 1) as f64 / (per_transit + 1) as f64,
                });
            }
        }
    }
    debug_assert_eq!(out.len(), n);
    out
}

/// Slip episodes: for about `fraction` of all frames, taken from the sweeping frames of
/// the visits, the tip's offset from its divot (2-20 mm, a short excursion of 3-8
/// frames that leaves and comes back). `None` where the tip is where the schedule says.
pub(crate) fn slips<R: Rng>(
    rng: &mut R,
    phases: &[Phase],
    fraction: f64,
) -> Vec<Option<Vector3<f64>>> {
    let n = phases.len();
    let mut out = vec![None; n];
    let eligible = |i: usize| matches!(phases[i], Phase::Visit { hold: false, .. });
    let target = ((n as f64) * fraction.clamp(0.0, 1.0)).round() as usize;
    let target = target.min((0..n).filter(|&i| eligible(i)).count());
    let mut placed = 0;
    // Random episodes first; a dense request packs them, then fills single frames.
    for _ in 0..20 * n {
        if placed >= target {
            break;
        }
        let len = rng.random_range(3..=8usize).min(target - placed);
        let start = rng.random_range(0..n.max(1));
        if start + len > n || !(start..start + len).all(|i| eligible(i) && out[i].is_none()) {
            continue;
        }
        let dir = random_unit(rng);
        let size = rng.random_range(4.0..20.0);
        for (j, slot) in out[start..start + len].iter_mut().enumerate() {
            // Out and back: at least half the size (>= 2 mm) on every frame.
            let w = 0.5 + 0.5 * (std::f64::consts::PI * (j + 1) as f64 / (len + 1) as f64).sin();
            *slot = Some(dir * size * w);
        }
        placed += len;
    }
    for (i, slot) in out.iter_mut().enumerate() {
        if placed >= target {
            break;
        }
        if eligible(i) && slot.is_none() {
            *slot = Some(random_unit(rng) * rng.random_range(2.0..20.0));
            placed += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn frames_divide_as_asked() {
        let p = phases(1000, 8, 0.25, 10, false);
        assert_eq!(p.len(), 1000);
        let transit = p
            .iter()
            .filter(|x| matches!(x, Phase::Transit { .. }))
            .count();
        assert!((245..=255).contains(&transit), "{transit}");
        let holds = p
            .iter()
            .filter(|x| matches!(x, Phase::Visit { hold: true, .. }))
            .count();
        assert_eq!(holds, 8 * 20);
        assert_eq!(
            p[0],
            Phase::Visit {
                divot: 0,
                hold: true
            }
        );
        assert_eq!(
            p[999],
            Phase::Visit {
                divot: 7,
                hold: true
            }
        );
        assert!(phases(10, 1, 0.5, 0, false).iter().all(|x| *x
            == Phase::Visit {
                divot: 0,
                hold: false
            }));
        assert!(phases(10, 3, 0.5, 0, true)
            .iter()
            .all(|x| *x == Phase::Free));
    }

    #[test]
    fn slips_cover_the_fraction_with_real_excursions() {
        let p = phases(500, 1, 0.0, 0, false);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let s = slips(&mut rng, &p, 0.4);
        let count = s.iter().filter(|x| x.is_some()).count();
        assert_eq!(count, 200);
        assert!(s.iter().flatten().all(|o| (2.0..=20.0).contains(&o.norm())));
    }
}
