//! The covariance of a pivot calibration from the recording itself: a delete-a-block
//! jackknife in time, which stays honest when the poses are not independent.
//!
//! The textbook covariance `s^2 (A^T A)^{-1}` and the noise-model covariance of
//! [`crate::NoiseEstimator`] both count every pose as an independent draw of a known
//! noise shape. Real recordings break both assumptions: an optical tracker's noise is
//! three times larger in depth than across, and a hand moves smoothly, so a tracker's
//! errors (which depend on where the markers are) change slowly from frame to frame.
//! Then 500 poses hold the information of far fewer, and the ellipsoid is several times
//! too small.
//!
//! What the recording does show is how the estimate moves when a stretch of it is left
//! out. For contiguous groups `g` of poses in time, with `N = sum J_i^T W_i J_i` the
//! normal matrix of the whole solve, `N_g` its part from group `g` and `S_g = sum_{i in
//! g} J_i^T W_i e_i` the group's score (`e_i` the residual, `J_i = [-I | R_i]`), leaving
//! the group out moves `[pivot; tip]` by exactly
//!
//! ```text
//! delta_g = (N - N_g)^{-1} S_g
//! ```
//!
//! (a rank-six update, so no refit). `V = (G - 1) / G sum_g delta_g delta_g^T` is the
//! delete-a-group jackknife covariance; with one pose a group it is the jackknife form
//! of the leverage-corrected sandwich, which holds for any noise shape, and with groups longer than the residuals' correlation
//! time it holds for correlated noise too. Its own uncertainty is that of `G` groups:
//! the tip's error against it follows Hotelling's `T^2(3, G - 1)`, so the ellipsoid's
//! radius uses `G - 1` degrees of freedom and small `G` gives honestly large ellipsoids.
//!
//! The group length comes from the data: the lag-1 correlation `rho` of the tip's
//! per-pose influence `z_i = [P S_i]_tip` gives an AR(1) correlation time `tau = (1 +
//! rho) / (1 - rho)` (1 for independent poses), and groups hold `1 + 4 (tau - 1)` poses,
//! with at least [`MIN_GROUPS`] groups.
//!
//! Everything streams: a pass adds each pose to one of at most [`MAX_BLOCKS`] base
//! blocks (43 numbers each) in O(1) time, and parts of a recording read in parallel
//! merge. What no recording can show, the tracker's systematic error over its volume, is
//! [`crate::accuracy`]'s.

use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

/// The most base blocks a pass keeps: the memory bound (about 1.4 MB), and the most
/// groups the jackknife can use. Longer recordings put several poses in a base block.
pub const MAX_BLOCKS: usize = 4096;

/// The fewest groups: with fewer the ellipsoid's radius (Hotelling with `G - 1` degrees
/// of freedom) grows without bound, and the groups say little about each other.
pub const MIN_GROUPS: usize = 5;

/// Poses a group holds per pose of correlation time beyond the first: long enough that
/// neighbouring groups' errors are nearly independent, short enough to leave many
/// groups (measured on simulated AR(1) tracker noise of lag-1 correlation 0.5 to 0.98;
/// what such groups still miss of the variance is allowed for in the AR(1) form).
pub const GROUP_PER_TAU: f64 = 4.0;

/// One stretch's share of a solve of `D` unknowns: its poses, its part of the normal
/// matrix and its score.
#[derive(Clone, Copy, Debug)]
struct Block<const D: usize> {
    n: u32,
    normal: SMatrix<f64, D, D>,
    score: SVector<f64, D>,
}

impl<const D: usize> Block<D> {
    fn zero() -> Self {
        Block {
            n: 0,
            normal: SMatrix::zeros(),
            score: SVector::zeros(),
        }
    }

    fn add(&mut self, other: &Block<D>) {
        self.n += other.n;
        self.normal += other.normal;
        self.score += other.score;
    }
}

/// The streaming accumulator of the block jackknife: feed it every pose of the solve
/// with its input index, its rotation and its residual at the final answer.
#[derive(Clone, Debug)]
pub struct TimeBlocks {
    /// Input indices per base block.
    width: usize,
    blocks: Vec<Block<6>>,
    /// Tip rows of `N^{-1}`, to form each pose's influence on the tip.
    tip_rows: nalgebra::Matrix3x6<f64>,
    lag: f64,
    sq: f64,
    prev: Option<Vector3<f64>>,
    n: u64,
    /// Whether the blocks hold whole weighted normal matrices (else only `-sum R`).
    weighted: bool,
    /// The block last added to and its range of input indices.
    current: (usize, usize, usize),
}

/// The jackknife's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockCovariance {
    /// Covariance of `[pivot; tip]`, squared input units, inflated by `nu / (nu - 2)`
    /// (`nu = groups - 1`) so that `3 F(3, dof)` with [`BlockCovariance::dof`] is its
    /// Hotelling radius: the covariance of the tip's error as the recording predicts it,
    /// the jackknife's own uncertainty included.
    pub covariance: Matrix6<f64>,
    /// The jackknife covariance itself (`sum delta_g delta_g^T`, with the AR(1)
    /// allowance for what groups of this length miss).
    pub jackknife: Matrix6<f64>,
    /// Groups of consecutive poses left out in turn.
    pub groups: usize,
    /// Poses the recording's correlation time spans (1 for independent poses).
    pub correlation_poses: f64,
    /// Lag-1 correlation of the tip's per-pose influence.
    pub lag1: f64,
    /// Degrees of freedom for the radius `3 F(3, dof)`: `groups - 3`.
    pub dof: usize,
    /// Groups of the length the correlation asks for that the recording holds; below
    /// [`MIN_GROUPS`] the groups are shorter than that and the ellipsoid may be small.
    pub stretches: f64,
}

impl TimeBlocks {
    /// Starts a pass over a recording of `total` input records (the largest input index
    /// plus one) for a solve whose normal matrix is `N` with inverse `p`.
    pub fn new(total: usize, p: &Matrix6<f64>) -> Self {
        let width = total.div_ceil(MAX_BLOCKS).max(1);
        TimeBlocks {
            width,
            blocks: vec![Block::zero(); total.div_ceil(width).max(1)],
            tip_rows: p.fixed_rows::<3>(3).into_owned(),
            lag: 0.0,
            sq: 0.0,
            prev: None,
            n: 0,
            weighted: false,
            current: (0, 0, 0),
        }
    }

    fn block(&mut self, index: usize) -> &mut Block<6> {
        // Indices come in increasing order: the block of the last one usually holds
        // this one too, and the division (tens of cycles) is only done at its end.
        let (k, lo, hi) = self.current;
        let k = if index >= lo && index < hi {
            k
        } else {
            let k = (index / self.width).min(self.blocks.len() - 1);
            let hi = if k + 1 == self.blocks.len() {
                usize::MAX
            } else {
                (k + 1) * self.width
            };
            self.current = (k, k * self.width, hi);
            k
        };
        &mut self.blocks[k]
    }

    fn influence(&mut self, score: &Vector6<f64>) {
        let z = self.tip_rows * score;
        if let Some(p) = self.prev {
            self.lag += z.dot(&p);
        }
        self.sq += z.norm_squared();
        self.prev = Some(z);
        self.n += 1;
    }

    /// Adds a pose of the unweighted solve: rotation `r`, residual `e = R tip + t -
    /// pivot`.
    #[inline]
    pub fn add(&mut self, index: usize, r: &Matrix3<f64>, e: &Vector3<f64>) {
        let rte = r.transpose() * e;
        let score = Vector6::new(-e.x, -e.y, -e.z, rte.x, rte.y, rte.z);
        let b = self.block(index);
        b.n += 1;
        // `J^T J = [I, -R; -R^T, R^T R]` with `R^T R = I`: only `-sum R` is summed here;
        // [`TimeBlocks::finish`] fills in the rest from it and the count.
        let mut v = b.normal.fixed_view_mut::<3, 3>(0, 3);
        v -= r;
        b.score += score;
        self.influence(&score);
    }

    /// Adds a pose of a weighted solve (weight `w`, the inverse of its residual's
    /// covariance).
    pub fn add_weighted(
        &mut self,
        index: usize,
        r: &Matrix3<f64>,
        e: &Vector3<f64>,
        w: &Matrix3<f64>,
    ) {
        let we = w * e;
        let rtwe = r.transpose() * we;
        let score = Vector6::new(-we.x, -we.y, -we.z, rtwe.x, rtwe.y, rtwe.z);
        let jtwj = crate::noise::jt_m_j(r, w);
        self.weighted = true;
        let b = self.block(index);
        b.n += 1;
        b.normal += jtwj;
        b.score += score;
        self.influence(&score);
    }

    /// Combines the passes over two parts of one recording (the same `total`); `other`
    /// is the part that follows in time.
    pub fn merge(&mut self, other: &Self) {
        for (a, b) in self.blocks.iter_mut().zip(&other.blocks) {
            a.add(b);
        }
        self.lag += other.lag;
        self.sq += other.sq;
        self.n += other.n;
        self.weighted |= other.weighted;
        if other.prev.is_some() {
            self.prev = other.prev;
        }
    }

    /// Poses added.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// True when no pose was added.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The jackknife over groups of the length the recording's correlation asks for,
    /// given the whole solve's normal matrix. `None` when fewer than [`MIN_GROUPS`]
    /// groups can be formed, or leaving a group out leaves the tip undetermined.
    pub fn finish(&self, normal: &Matrix6<f64>) -> Option<BlockCovariance> {
        let mut blocks = self.blocks.clone();
        if !self.weighted {
            for b in blocks.iter_mut().filter(|b| b.n > 0) {
                let n = f64::from(b.n);
                let minus_sum_r = b.normal.fixed_view::<3, 3>(0, 3).into_owned();
                b.normal
                    .fixed_view_mut::<3, 3>(3, 0)
                    .copy_from(&minus_sum_r.transpose());
                for k in 0..6 {
                    b.normal[(k, k)] = n;
                }
            }
        }
        let g = jackknife(&blocks, self.n, self.lag, self.sq, normal)?;
        Some(BlockCovariance {
            covariance: g.jack * g.inflation,
            jackknife: g.jack,
            groups: g.groups,
            correlation_poses: g.tau,
            lag1: g.lag1,
            dof: g.groups - 3,
            stretches: g.stretches,
        })
    }
}

/// The grouped jackknife of any solve.
struct Grouped<const D: usize> {
    jack: SMatrix<f64, D, D>,
    inflation: f64,
    groups: usize,
    tau: f64,
    lag1: f64,
    stretches: f64,
}

/// Groups the base blocks as the correlation asks and leaves each group out in turn.
fn jackknife<const D: usize>(
    blocks: &[Block<D>],
    n: u64,
    lag: f64,
    sq: f64,
    normal: &SMatrix<f64, D, D>,
) -> Option<Grouped<D>> {
    let n = n as f64;
    let lag1 = if sq > 0.0 {
        (lag / sq).clamp(0.0, 0.999)
    } else {
        0.0
    };
    let tau = (1.0 + lag1) / (1.0 - lag1);
    let filled: Vec<&Block<D>> = blocks.iter().filter(|b| b.n > 0).collect();
    let stretches = n / (1.0 + GROUP_PER_TAU * (tau - 1.0));
    let groups = (stretches.floor() as usize)
        .max(MIN_GROUPS)
        .min(filled.len());
    if groups < MIN_GROUPS {
        return None;
    }
    let mut jack = SMatrix::<f64, D, D>::zeros();
    let mut group = Block::<D>::zero();
    let mut done = 0usize;
    let mut taken = 0u64;
    for b in &filled {
        group.add(b);
        taken += u64::from(b.n);
        // Close group `done` once it holds its share of the poses.
        if taken as f64 >= (done + 1) as f64 * n / groups as f64 - 1e-9 {
            let rest = normal - group.normal;
            let delta = rest.cholesky()?.solve(&group.score);
            jack += delta * delta.transpose();
            done += 1;
            group = Block::zero();
        }
    }
    if done < MIN_GROUPS {
        return None;
    }
    let nu = (done - 1) as f64;
    // The delete-a-group jackknife's (G - 1) / G: leaving one of G groups out moves the
    // answer by about G / (G - 1) times that group's share of the error.
    let classic = (done - 1) as f64 / done as f64;
    let jack = (jack + jack.transpose()) * (0.5 * classic * ar1_shortfall(lag1, n / done as f64));
    Some(Grouped {
        jack,
        inflation: nu / (nu - 2.0),
        groups: done,
        tau,
        lag1,
        stretches,
    })
}

/// The block jackknife of the tip alone, for solves whose other unknowns are profiled
/// out (several divots: each divot's pivot is its poses' mean, so the tip solves
/// `sum (R_i - Rbar_k)^T ((R_i - Rbar_k) tip + t_i - tbar_k) = 0`). Feed each pose with
/// its centred rotation `R_i - Rbar_k` and its residual at the final answer.
#[derive(Clone, Debug)]
pub struct TipBlocks {
    width: usize,
    blocks: Vec<Block<3>>,
    p: Matrix3<f64>,
    lag: f64,
    sq: f64,
    prev: Option<Vector3<f64>>,
    n: u64,
}

impl TipBlocks {
    /// Starts a pass over `total` records for a tip whose normal matrix has inverse `p`.
    pub fn new(total: usize, p: &Matrix3<f64>) -> Self {
        let width = total.div_ceil(MAX_BLOCKS).max(1);
        TipBlocks {
            width,
            blocks: vec![Block::zero(); total.div_ceil(width).max(1)],
            p: *p,
            lag: 0.0,
            sq: 0.0,
            prev: None,
            n: 0,
        }
    }

    /// Adds a pose: input index, centred rotation, residual.
    pub fn add(&mut self, index: usize, centred: &Matrix3<f64>, e: &Vector3<f64>) {
        let score = centred.transpose() * e;
        let k = (index / self.width).min(self.blocks.len() - 1);
        let b = &mut self.blocks[k];
        b.n += 1;
        b.normal += centred.transpose() * centred;
        b.score += score;
        let z = self.p * score;
        if let Some(p) = self.prev {
            self.lag += z.dot(&p);
        }
        self.sq += z.norm_squared();
        self.prev = Some(z);
        self.n += 1;
    }

    /// Combines the passes over two parts of one recording (`other` follows in time).
    pub fn merge(&mut self, other: &Self) {
        for (a, b) in self.blocks.iter_mut().zip(&other.blocks) {
            a.add(b);
        }
        self.lag += other.lag;
        self.sq += other.sq;
        self.n += other.n;
        if other.prev.is_some() {
            self.prev = other.prev;
        }
    }

    /// The tip's covariance (inflated for the jackknife's own uncertainty, as
    /// [`BlockCovariance::covariance`]), its radius degrees of freedom, the groups and
    /// the correlation time; `None` as for [`TimeBlocks::finish`].
    pub fn finish(&self, normal: &Matrix3<f64>) -> Option<(Matrix3<f64>, usize, usize, f64)> {
        let g = jackknife(&self.blocks, self.n, self.lag, self.sq, normal)?;
        Some((g.jack * g.inflation, g.groups - 3, g.groups, g.tau))
    }
}

/// How much a group of `b` poses of an AR(1) series with lag-1 correlation `rho`
/// understates its share of the long-run variance: `b (1 + rho) / (1 - rho)` over the
/// variance of a sum of `b` terms, `b (1 + rho) / (1 - rho) - 2 rho (1 - rho^b) / (1 -
/// rho)^2`. Without it, groups of four correlation times still miss about 15% of the
/// variance, which costs the 95% ellipsoid about three points of coverage.
fn ar1_shortfall(rho: f64, b: f64) -> f64 {
    if rho <= 0.0 || b <= 1.0 {
        return 1.0;
    }
    let full = b * (1.0 + rho) / (1.0 - rho);
    let edge = 2.0 * rho * (1.0 - rho.powf(b)) / (1.0 - rho).powi(2);
    if full > edge {
        full / (full - edge)
    } else {
        1.0
    }
}

/// The block jackknife over poses in memory, in time order: each pose's rotation,
/// residual at the final answer and weight (`None` for an unweighted solve). `total`
/// bounds the indices (the poses' count, or the input's records when indices are
/// input indices).
pub fn block_covariance(
    poses: impl IntoIterator<Item = (usize, Matrix3<f64>, Vector3<f64>, Option<Matrix3<f64>>)> + Clone,
    total: usize,
) -> Option<BlockCovariance> {
    let mut normal = Matrix6::zeros();
    for (_, r, _, w) in poses.clone() {
        normal += crate::noise::jt_m_j(&r, &w.unwrap_or_else(Matrix3::identity));
    }
    let p = normal.try_inverse()?;
    let mut blocks = TimeBlocks::new(total, &p);
    for (i, r, e, w) in poses {
        match w {
            Some(w) => blocks.add_weighted(i, &r, &e, &w),
            None => blocks.add(i, &r, &e),
        }
    }
    blocks.finish(&normal)
}

/// One divot visit: the divot's index and its poses' rotations and residuals.
pub type Visit = (usize, Vec<(Matrix3<f64>, Vector3<f64>)>);

/// The jackknife of a several-divot solve (unknowns `[tip; pivot_0; ...; pivot_{k-1}]`),
/// in memory. Each divot's visits are cut into the same number of contiguous stretches
/// and group `j` is the `j`-th stretch of every visit, so that leaving a group out
/// never leaves a divot without poses. `visits` holds, in time order, each visit's
/// divot and its poses' rotations and residuals at the final answer.
pub fn multi_pivot_covariance(visits: &[Visit], divots: usize) -> Option<MultiPivotCovariance> {
    use nalgebra::{DMatrix, DVector};
    let d = 3 + 3 * divots;
    let add_pose = |normal: &mut DMatrix<f64>,
                    score: &mut DVector<f64>,
                    k: usize,
                    r: &Matrix3<f64>,
                    e: &Vector3<f64>| {
        let o = 3 + 3 * k;
        let rte = r.transpose() * e;
        for a in 0..3 {
            normal[(a, a)] += 1.0;
            normal[(o + a, o + a)] += 1.0;
            for b in 0..3 {
                // J = [R | -I]: tip-pivot block -R^T.
                normal[(a, o + b)] -= r[(b, a)];
                normal[(o + b, a)] -= r[(b, a)];
            }
            score[a] += rte[a];
            score[o + a] -= e[a];
        }
    };
    let mut normal = DMatrix::zeros(d, d);
    let mut total = DVector::zeros(d);
    let mut n = 0usize;
    for (k, poses) in visits {
        for (r, e) in poses {
            add_pose(&mut normal, &mut total, *k, r, e);
            n += 1;
        }
    }
    let p = normal.clone().try_inverse()?;
    // The tip's per-pose influence, for the correlation time.
    let (mut lag, mut sq) = (0.0, 0.0);
    let mut shortest = usize::MAX;
    for (k, poses) in visits {
        let o = 3 + 3 * k;
        let mut prev: Option<Vector3<f64>> = None;
        shortest = shortest.min(poses.len());
        for (r, e) in poses {
            let rte = r.transpose() * e;
            let z = p.fixed_view::<3, 3>(0, 0) * rte - p.fixed_view::<3, 3>(0, o) * e;
            if let Some(q) = prev {
                lag += z.dot(&q);
            }
            sq += z.norm_squared();
            prev = Some(z);
        }
    }
    let lag1 = if sq > 0.0 {
        (lag / sq).clamp(0.0, 0.999)
    } else {
        0.0
    };
    let tau = (1.0 + lag1) / (1.0 - lag1);
    let stretches = shortest as f64 / (1.0 + GROUP_PER_TAU * (tau - 1.0));
    let groups = (stretches.floor() as usize).max(MIN_GROUPS).min(shortest);
    if groups < MIN_GROUPS {
        return None;
    }
    let mut parts: Vec<(DMatrix<f64>, DVector<f64>)> =
        vec![(DMatrix::zeros(d, d), DVector::zeros(d)); groups];
    for (k, poses) in visits {
        let m = poses.len();
        for (i, (r, e)) in poses.iter().enumerate() {
            let g = (i * groups / m).min(groups - 1);
            let (nm, sc) = &mut parts[g];
            add_pose(nm, sc, *k, r, e);
        }
    }
    let mut jack = DMatrix::zeros(d, d);
    for (ng, sg) in &parts {
        let rest = &normal - ng;
        let delta = rest.cholesky()?.solve(sg);
        jack += &delta * delta.transpose();
    }
    let nu = (groups - 1) as f64;
    let per_group = n as f64 / (groups * visits.len().max(1)) as f64;
    let classic = (groups - 1) as f64 / groups as f64;
    let jack = (&jack + jack.transpose()) * (0.5 * classic * ar1_shortfall(lag1, per_group));
    Some(MultiPivotCovariance {
        covariance: jack * (nu / (nu - 2.0)),
        groups,
        correlation_poses: tau,
        dof: groups - 3,
    })
}

/// The jackknife's answer for several divots.
#[derive(Clone, Debug, PartialEq)]
pub struct MultiPivotCovariance {
    /// Covariance of `[tip; pivot_0; ...]`, inflated as [`BlockCovariance::covariance`].
    pub covariance: nalgebra::DMatrix<f64>,
    /// Stretches of every visit left out in turn.
    pub groups: usize,
    /// Poses the correlation time spans.
    pub correlation_poses: f64,
    /// Degrees of freedom for the radius `3 F(3, dof)`.
    pub dof: usize,
}
