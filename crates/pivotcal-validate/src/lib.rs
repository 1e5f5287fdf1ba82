//! Monte Carlo validation of pivotcal's estimators against independent truth.
//!
//! Each trial simulates a recording with a known tip ([`pivotcal_core::Simulation`]):
//! a random tool (tip 150-250 mm from the tool origin), a random pivot, the condition's
//! number of poses, cone, noise and slips. Every method calibrates it; we score the tip
//! error against the truth, against the Cramér–Rao bound of that very recording's clean
//! poses (the bound an oracle that knew which poses slipped would face), and check
//! whether the reported 95% ellipsoid contains the truth. Nothing is compared with the
//! code's own output.
#![deny(missing_docs)]

pub mod trackers;

use nalgebra::Vector3;
use pivotcal_core::confidence_radius_squared;
use pivotcal_core::crb::tip_bound;
use pivotcal_core::{NoiseModel, Pose, Simulation, Tool, Tracker};
use pivotcal_engine::{Method, Options, Poses, Report, Robust};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Translation noise of every condition (mm per coordinate).
pub const TRANS_NOISE: f64 = 0.2;

/// One simulated condition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Condition {
    /// Poses per recording.
    pub poses: usize,
    /// Cone half-angle (degrees).
    pub cone_deg: f64,
    /// Rotation noise (degrees per axis).
    pub rot_deg: f64,
    /// Fraction of slipped poses (slips of 2-20 mm).
    pub slips: f64,
}

/// One row of the accuracy table: an estimator with an outlier handling, both from the
/// engine's registries ([`Method::ALL`], [`Robust::ALL`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Row {
    /// The estimator.
    pub method: Method,
    /// The outlier handling.
    pub robust: Robust,
}

/// The rows of the table: the default first, then every other outlier handling with
/// the default estimator, then every other estimator with the default outlier handling.
pub fn rows() -> Vec<Row> {
    let default = Row::DEFAULT;
    let robust = Robust::ALL
        .into_iter()
        .filter(|&r| r != default.robust)
        .map(|robust| Row { robust, ..default });
    let methods = Method::ALL
        .into_iter()
        .filter(|&m| m != default.method)
        .map(|method| Row { method, ..default });
    std::iter::once(default)
        .chain(robust)
        .chain(methods)
        .collect()
}

impl Row {
    /// What `pivotcal calibrate` does without options.
    pub const DEFAULT: Row = Row {
        method: Method::OneStep,
        robust: Robust::Auto,
    };

    /// The plain one-step least squares, every pose.
    pub const PLAIN: Row = Row {
        method: Method::OneStep,
        robust: Robust::None,
    };

    /// The row's title: the command line's options.
    pub fn name(&self) -> String {
        let default = if *self == Row::DEFAULT {
            " (default)"
        } else {
            ""
        };
        format!(
            "--method {} --robust {}{default}",
            self.method.name(),
            self.robust.name()
        )
    }

    /// Calibrates a recording the way `pivotcal calibrate` does with this row's options
    /// (the engine's [`pivotcal_engine::calibrate`], nothing else).
    pub fn calibrate(
        &self,
        poses: &[Pose<Tool, Tracker>],
        seed: u64,
    ) -> Result<Report, pivotcal_engine::Error> {
        let options = Options {
            method: self.method,
            robust: self.robust,
            seed,
            ..Options::default()
        };
        pivotcal_engine::calibrate(&Poses::new("trial", poses), &options)
    }
}

/// Accumulated scores of one method in one condition.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Score {
    /// Trials run.
    pub trials: usize,
    /// Trials refused (exit 3 in the CLI).
    pub refused: usize,
    /// Sum of squared tip errors of the answered trials.
    pub sum_sq: f64,
    /// Sum of tip error vectors (tool frame) of the answered trials.
    pub sum_err: Vector3<f64>,
    /// Answered trials whose 95% ellipsoid contains the true tip.
    pub covered: usize,
    /// Answered trials that are wrong (error above 5 sqrt(trace CRB)) and confident (the
    /// truth outside the 99.9% ellipsoid).
    pub confident_wrong: usize,
    /// Sum of `trace(CRB)` of the answered trials.
    pub crb_trace: f64,
}

impl Score {
    fn merge(&mut self, o: &Score) {
        self.trials += o.trials;
        self.refused += o.refused;
        self.sum_sq += o.sum_sq;
        self.sum_err += o.sum_err;
        self.covered += o.covered;
        self.confident_wrong += o.confident_wrong;
        self.crb_trace += o.crb_trace;
    }

    /// Answered trials.
    pub fn answered(&self) -> usize {
        self.trials - self.refused
    }

    /// RMS 3D tip error (mm).
    pub fn rms(&self) -> f64 {
        (self.sum_sq / self.answered().max(1) as f64).sqrt()
    }

    /// RMS error over `sqrt(mean trace(CRB))`.
    pub fn ratio(&self) -> f64 {
        (self.sum_sq / self.crb_trace).sqrt()
    }

    /// Norm of the mean error vector (mm).
    pub fn bias(&self) -> f64 {
        self.sum_err.norm() / self.answered().max(1) as f64
    }

    /// Fraction of answered trials covered by the 95% ellipsoid.
    pub fn coverage(&self) -> f64 {
        self.covered as f64 / self.answered().max(1) as f64
    }

    /// Fraction of trials refused.
    pub fn refusal_rate(&self) -> f64 {
        self.refused as f64 / self.trials.max(1) as f64
    }
}

/// The recording of trial `trial` of a condition: a random tool and pivot.
pub fn simulation(cond: &Condition, cond_index: usize, trial: usize) -> Simulation {
    let seed = (cond_index as u64) << 32 | trial as u64;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x005e_ed0f_f5e7_u64);
    let len: f64 = rng.random_range(150.0..250.0);
    let x: f64 = rng.random_range(-15.0..15.0);
    let y: f64 = rng.random_range(-15.0..15.0);
    let z = (len * len - x * x - y * y).sqrt();
    Simulation {
        poses: cond.poses,
        cone_deg: cond.cone_deg,
        spin_deg: 180.0,
        noise: TRANS_NOISE,
        rot_noise_deg: cond.rot_deg,
        outlier_fraction: cond.slips,
        slip_range: (2.0, 20.0),
        tip: [x, y, z],
        pivot: [
            rng.random_range(-300.0..300.0),
            rng.random_range(-300.0..300.0),
            rng.random_range(800.0..1200.0),
        ],
        seed,
    }
}

/// Runs one trial of every row; returns one score per row (same order).
pub fn trial(
    cond: &Condition,
    cond_index: usize,
    trial_index: usize,
    methods: &[Row],
) -> Vec<Score> {
    let sim = simulation(cond, cond_index, trial_index);
    let rec = sim.generate::<Tracker>();
    let clean: Vec<Pose<Tool, Tracker>> = rec
        .poses
        .iter()
        .zip(&rec.slipped)
        .filter(|(_, &s)| !s)
        .map(|(p, _)| *p)
        .collect();
    let noise = NoiseModel::from_degrees(sim.noise, sim.rot_noise_deg);
    let crb = tip_bound(&clean, &rec.tip.coords, &noise).map(|c| c.trace());
    methods
        .iter()
        .map(|m| {
            let mut s = Score {
                trials: 1,
                ..Score::default()
            };
            match (m.calibrate(&rec.poses, trial_index as u64), crb) {
                (Ok(cal), Some(crb)) => {
                    let e = cal.tip - rec.tip.coords;
                    s.sum_sq = e.norm_squared();
                    s.sum_err = e;
                    s.crb_trace = crb;
                    let m2 = cal
                        .tip_covariance
                        .try_inverse()
                        .map(|w| e.dot(&(w * e)))
                        .unwrap_or(f64::INFINITY);
                    if m2 <= confidence_radius_squared(0.95, cal.dof) {
                        s.covered = 1;
                    }
                    if e.norm() > 5.0 * crb.sqrt() && m2 > confidence_radius_squared(0.999, cal.dof)
                    {
                        s.confident_wrong = 1;
                    }
                }
                _ => s.refused = 1,
            }
            s
        })
        .collect()
}

/// Runs `trials` trials of every condition on `threads` threads. Returns
/// `scores[condition][method]`. Deterministic: the same arguments give the same table.
pub fn run(
    conditions: &[Condition],
    methods: &[Row],
    trials: usize,
    threads: usize,
) -> Vec<Vec<Score>> {
    let jobs: Vec<(usize, usize)> = (0..conditions.len())
        .flat_map(|c| (0..trials).map(move |t| (c, t)))
        .collect();
    let next = AtomicUsize::new(0);
    let results = Mutex::new(vec![
        vec![Score::default(); methods.len()];
        conditions.len()
    ]);
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| {
                let mut local = vec![vec![Score::default(); methods.len()]; conditions.len()];
                loop {
                    let j = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(c, t)) = jobs.get(j) else { break };
                    for (acc, s) in local[c]
                        .iter_mut()
                        .zip(trial(&conditions[c], c, t, methods))
                    {
                        acc.merge(&s);
                    }
                }
                let mut all = results.lock().expect("no panics while holding the lock");
                for (a, l) in all.iter_mut().zip(&local) {
                    for (x, y) in a.iter_mut().zip(l) {
                        x.merge(y);
                    }
                }
            });
        }
    });
    results.into_inner().expect("threads finished")
}

/// The grid of conditions, chosen so 1000 trials run in minutes: every clean
/// combination of n = 30, 100, 1000, cone 10/20/30/45 and rotation noise 0/0.03/0.1
/// deg, then slip fractions 0.1-0.5 at cone 30 and 0.03 deg for each n.
pub fn grid() -> Vec<Condition> {
    let mut g = Vec::new();
    for &poses in &[30, 100, 1000] {
        for &rot_deg in &[0.0, 0.03, 0.1] {
            for &cone_deg in &[10.0, 20.0, 30.0, 45.0] {
                g.push(Condition {
                    poses,
                    cone_deg,
                    rot_deg,
                    slips: 0.0,
                });
            }
        }
    }
    for &poses in &[30, 100, 1000] {
        for &slips in &[0.1, 0.2, 0.3, 0.4, 0.5] {
            g.push(Condition {
                poses,
                cone_deg: 30.0,
                rot_deg: 0.03,
                slips,
            });
        }
    }
    g
}

/// The clean condition a slipped one is compared with (same n, cone, noise).
pub fn clean_twin(conditions: &[Condition], c: &Condition) -> Option<usize> {
    conditions.iter().position(|o| {
        o.slips == 0.0 && o.poses == c.poses && o.cone_deg == c.cone_deg && o.rot_deg == c.rot_deg
    })
}

/// The Markdown report: one table per method, one row per condition.
pub fn markdown(
    conditions: &[Condition],
    methods: &[Row],
    scores: &[Vec<Score>],
    trials: usize,
) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "Trials per condition: {trials}. Translation noise {TRANS_NOISE} mm; tip 150-250 mm from the tool origin; full spin about the shaft; slips of 2-20 mm.\n\
         `RMS` is the RMS 3D tip error; `/CRB` divides it by `sqrt(mean trace(CRB))`, the Cramér–Rao bound of each recording's clean poses; \
         `bias` is the norm of the mean error vector; `cover` the fraction of answers whose 95% ellipsoid holds the true tip; \
         `refused` the fraction refused (exit 3); `wrong` the fraction of trials answered confidently wrong (error > 5 sqrt(trace CRB) and truth outside the 99.9% ellipsoid); \
         `/clean` the RMS over that of the same condition without slips.\n\n"
    ));
    for (mi, m) in methods.iter().enumerate() {
        out.push_str(&format!("### {}\n\n", m.name()));
        out.push_str("| n | cone | rot noise | slips | RMS (mm) | /CRB | bias (mm) | cover | refused | wrong | /clean |\n");
        out.push_str("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
        for (ci, c) in conditions.iter().enumerate() {
            let s = &scores[ci][mi];
            let vs_clean = if c.slips > 0.0 {
                clean_twin(conditions, c)
                    .map(|k| format!("{:.3}", s.rms() / scores[k][mi].rms()))
                    .unwrap_or_default()
            } else {
                String::new()
            };
            let answered = s.answered() > 0;
            let f = |v: f64, p: usize| {
                if answered {
                    format!("{v:.p$}")
                } else {
                    "-".into()
                }
            };
            out.push_str(&format!(
                "| {} | {} | {} | {:.0}% | {} | {} | {} | {} | {:.3} | {:.3} | {} |\n",
                c.poses,
                c.cone_deg,
                c.rot_deg,
                c.slips * 100.0,
                f(s.rms(), 4),
                f(s.ratio(), 3),
                f(s.bias(), 4),
                f(s.coverage(), 3),
                s.refusal_rate(),
                s.confident_wrong as f64 / s.trials.max(1) as f64,
                vs_clean
            ));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_covers_95_percent_under_rotation_noise() {
        // Reduced version of the table's coverage target: 200 trials, n = 100, cone 30,
        // rotation noise 0.1 deg (0.35 mm at the tip, above the 0.2 mm translation
        // noise). Binomial sd of the rate at 200 trials is 0.015.
        let cond = Condition {
            poses: 100,
            cone_deg: 30.0,
            rot_deg: 0.1,
            slips: 0.0,
        };
        let s = &run(&[cond], &[Row::DEFAULT, Row::PLAIN], 200, 2)[0];
        assert!(
            (0.91..=0.985).contains(&s[0].coverage()),
            "auto coverage {}",
            s[0].coverage()
        );
        // And the plain formula is visibly optimistic there (about 87%).
        assert!(
            s[1].coverage() < s[0].coverage(),
            "plain {} vs auto {}",
            s[1].coverage(),
            s[0].coverage()
        );
        assert!(s[0].ratio() < 1.2, "RMS/CRB {}", s[0].ratio());
    }

    #[test]
    fn robust_default_with_slips() {
        // 40% slips: the default finds the consensus, its error stays near the bound of
        // the clean poses; 50%: answered correctly or refused, never confidently wrong.
        let conds = [
            Condition {
                poses: 100,
                cone_deg: 30.0,
                rot_deg: 0.03,
                slips: 0.4,
            },
            Condition {
                poses: 100,
                cone_deg: 30.0,
                rot_deg: 0.03,
                slips: 0.5,
            },
        ];
        let s = run(&conds, &[Row::DEFAULT, Row::PLAIN], 40, 2);
        assert!(s[0][0].ratio() < 1.3, "40%: RMS/CRB {}", s[0][0].ratio());
        assert!(
            s[0][1].ratio() > 5.0,
            "plain one-step should break: {}",
            s[0][1].ratio()
        );
        assert_eq!(s[1][0].confident_wrong, 0);
        assert!(
            s[1][0].answered() == 0 || s[1][0].ratio() < 1.5,
            "50%: {}",
            s[1][0].ratio()
        );
    }
}
