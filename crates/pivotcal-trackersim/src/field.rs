//! Field distortion: a smooth, systematic position error `d(x)` over the working
//! volume, as an optical tracker's calibration residue or an electromagnetic tracker's
//! metal-induced distortion produce. Unlike noise it is the same every time the tool
//! comes back to the same place, so it makes errors correlated along a smooth motion.

use nalgebra::Vector3;
use rand::Rng;

/// Number of plane waves summed; a handful gives a field without visible periodicity.
const COMPONENTS: usize = 6;
/// Shortest and longest wavelength of the field (mm): smooth on the scale of a tool.
const WAVELENGTH_MM: (f64, f64) = (300.0, 1500.0);
/// Grid points per axis used to scale the field to its RMS.
const GRID: usize = 16;

/// One plane wave: `amplitude * sin(k . x + phase)`.
#[derive(Clone, Debug)]
struct Wave {
    k: Vector3<f64>,
    phase: f64,
    amplitude: Vector3<f64>,
}

/// A smooth random displacement field `d(x)` (mm), the sum of a few plane waves of
/// wavelength 300-1500 mm, scaled so that its 3D RMS over a cube equals a given value.
#[derive(Clone, Debug)]
pub struct Field {
    waves: Vec<Wave>,
}

impl Field {
    /// A random field whose 3D RMS `sqrt(mean |d|^2)` over the cube of side `size`
    /// centred at `center` is `rms` (a grid average, so exact to its quadrature).
    pub fn new<R: Rng>(rng: &mut R, rms: f64, center: Vector3<f64>, size: f64) -> Field {
        let mut waves = Vec::with_capacity(COMPONENTS);
        for _ in 0..COMPONENTS {
            let dir = random_unit(rng);
            let wavelength = rng.random_range(WAVELENGTH_MM.0..WAVELENGTH_MM.1);
            let amplitude = Vector3::new(normal(rng), normal(rng), normal(rng));
            waves.push(Wave {
                k: dir * (std::f64::consts::TAU / wavelength),
                phase: rng.random_range(0.0..std::f64::consts::TAU),
                amplitude,
            });
        }
        let mut field = Field { waves };
        let now = field.rms_over_cube(center, size);
        let scale = if now > 0.0 { rms / now } else { 0.0 };
        for w in &mut field.waves {
            w.amplitude *= scale;
        }
        field
    }

    /// The displacement at `x` (mm): a point truly at `x` is measured at `x + d(x)`.
    pub fn at(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.waves
            .iter()
            .map(|w| w.amplitude * (w.k.dot(x) + w.phase).sin())
            .sum()
    }

    /// Half the curl of the field at `x` (radians): the small rotation that the field
    /// applies to a small body there, which an electromagnetic sensor's orientation
    /// picks up along with its position.
    pub fn rotation_at(&self, x: &Vector3<f64>) -> Vector3<f64> {
        // Exact derivative of each wave: grad of amplitude_j sin(k.x + p) is
        // amplitude_j cos(k.x + p) k, so curl = sum cos(.) k x amplitude.
        self.waves
            .iter()
            .map(|w| w.k.cross(&w.amplitude) * (w.k.dot(x) + w.phase).cos())
            .sum::<Vector3<f64>>()
            * 0.5
    }

    /// The 3D RMS of the field over a cube, on a regular grid of cell centres.
    pub fn rms_over_cube(&self, center: Vector3<f64>, size: f64) -> f64 {
        let mut sum = 0.0;
        let step = size / GRID as f64;
        let lo = center - Vector3::repeat(size / 2.0 - step / 2.0);
        for i in 0..GRID {
            for j in 0..GRID {
                for k in 0..GRID {
                    let x = lo + Vector3::new(i as f64, j as f64, k as f64) * step;
                    sum += self.at(&x).norm_squared();
                }
            }
        }
        (sum / (GRID * GRID * GRID) as f64).sqrt()
    }
}

/// A standard normal draw.
pub(crate) fn normal<R: Rng>(rng: &mut R) -> f64 {
    rng.sample(rand_distr::StandardNormal)
}

/// A direction uniform on the sphere.
pub(crate) fn random_unit<R: Rng>(rng: &mut R) -> Vector3<f64> {
    loop {
        let v = Vector3::new(normal(rng), normal(rng), normal(rng));
        let n: f64 = v.norm();
        if n > 1e-9 {
            return v / n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn rms_over_random_points_matches_the_request() {
        let center = Vector3::new(0.0, 0.0, -1500.0);
        for seed in 0..5u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let field = Field::new(&mut rng, 0.8, center, 1000.0);
            // Independent of the grid that scaled it: uniform random points.
            let mut probe = ChaCha8Rng::seed_from_u64(1000 + seed);
            let n = 20_000;
            let mut sum = 0.0;
            for _ in 0..n {
                let x = center
                    + Vector3::new(
                        probe.random_range(-500.0..500.0),
                        probe.random_range(-500.0..500.0),
                        probe.random_range(-500.0..500.0),
                    );
                sum += field.at(&x).norm_squared();
            }
            let rms = (sum / n as f64).sqrt();
            assert!((rms / 0.8 - 1.0).abs() < 0.1, "seed {seed}: {rms}");
        }
    }

    #[test]
    fn rotation_is_half_the_numerical_curl() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let field = Field::new(&mut rng, 1.0, Vector3::new(0.0, 0.0, -1500.0), 1000.0);
        let x = Vector3::new(40.0, -60.0, -1400.0);
        let h = 1e-3;
        let d = |i: usize, j: usize| {
            let mut e = Vector3::zeros();
            e[j] = h;
            (field.at(&(x + e))[i] - field.at(&(x - e))[i]) / (2.0 * h)
        };
        let curl = Vector3::new(d(2, 1) - d(1, 2), d(0, 2) - d(2, 0), d(1, 0) - d(0, 1));
        assert!((field.rotation_at(&x) - curl * 0.5).norm() < 1e-8);
        assert!(field.rotation_at(&x).norm() > 0.0);
    }
}
