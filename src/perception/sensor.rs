//! The RGB-D sensor model: what a Kinect-class depth camera reports for a rendered
//! scene; the one source of its noise model ([`DepthSensor::sigma`]), which the
//! per-pixel likelihood ([`super::likelihood`]) reads real data through.
//!
//! Forward (synthetic observations): depth noise growing with distance (sigma = 0.003 +
//! 0.0014 z^2 m), no return at grazing incidence and, with some probability, along depth
//! discontinuities; on transparent surfaces either no return or the depth of what lies
//! behind the glass.

use super::PerceptionError;
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;

/// Parameters of the depth sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthSensor {
    /// Noise at zero range, metres.
    pub sigma0: f64,
    /// Growth of the noise with the squared range, 1/m.
    pub sigma2: f64,
    /// Nearest and farthest range with a return, metres.
    pub range: (f64, f64),
    /// No return when the surface is seen more obliquely than this (cosine of the angle
    /// between its normal and the ray).
    pub min_incidence_cos: f64,
    /// A depth step larger than this (metres) between neighbours is a discontinuity.
    pub edge_jump: f64,
    /// Probability of no return on a discontinuity pixel.
    pub edge_dropout: f64,
    /// Probability that a transparent surface returns nothing (else what is behind it).
    pub glass_dropout: f64,
}

impl Default for DepthSensor {
    fn default() -> Self {
        DepthSensor {
            sigma0: 0.003,
            sigma2: 0.0014,
            range: (0.3, 4.0),
            min_incidence_cos: 0.2,
            edge_jump: 0.03,
            edge_dropout: 0.5,
            glass_dropout: 0.7,
        }
    }
}

/// What the renderer knows about a view, per pixel, row-major (camera depth in metres, 0
/// where nothing is hit).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SensorInput {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Camera depth of the first surface.
    pub depth: Vec<f32>,
    /// |cos| of the angle between that surface's normal and the ray.
    pub incidence_cos: Vec<f32>,
    /// Whether that surface is transparent (a dielectric).
    pub transparent: Vec<bool>,
    /// Camera depth of the first opaque surface (what a sensor sees through glass).
    pub depth_behind: Vec<f32>,
}

impl DepthSensor {
    /// Standard deviation of a return at range `z` metres.
    pub fn sigma(&self, z: f64) -> f64 {
        self.sigma0 + self.sigma2 * z * z
    }

    /// [`DepthSensor::sigma`] in single precision, as the GPU kernels and the
    /// figure-ground split compute it.
    pub fn sigma_f32(&self, z: f32) -> f32 {
        self.sigma0 as f32 + self.sigma2 as f32 * z * z
    }

    /// A synthetic depth image (metres, 0 = no return) of `input`, seeded.
    pub fn observe(&self, input: &SensorInput, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = vec![0.0f32; input.width * input.height];
        for (i, pixel) in out.iter_mut().enumerate() {
            // Every pixel draws the same numbers, whatever happens to it: an image's noise
            // does not depend on the order of tests below.
            let (u_glass, u_edge, g) = (
                crate::random::unit_f64(&mut rng),
                crate::random::unit_f64(&mut rng),
                gaussian(&mut rng),
            );
            let mut z = input.depth[i] as f64;
            if input.transparent[i] {
                if u_glass < self.glass_dropout {
                    continue;
                }
                z = input.depth_behind[i] as f64;
            } else if (input.incidence_cos[i] as f64) < self.min_incidence_cos {
                continue;
            }
            if z <= 0.0 || z < self.range.0 || z > self.range.1 {
                continue;
            }
            if self.on_discontinuity(input, i) && u_edge < self.edge_dropout {
                continue;
            }
            *pixel = (z + self.sigma(z) * g) as f32;
        }
        out
    }

    fn on_discontinuity(&self, input: &SensorInput, i: usize) -> bool {
        let (w, h) = (input.width, input.height);
        let (x, y) = (i % w, i / w);
        let z = input.depth[i];
        let near = |j: usize| (input.depth[j] - z).abs() as f64 > self.edge_jump;
        (x > 0 && near(i - 1))
            || (x + 1 < w && near(i + 1))
            || (y > 0 && near(i - w))
            || (y + 1 < h && near(i + w))
    }
}

/// Reads a view's geometry from `input` (an EXR with channels Z: camera depth of the first
/// surface, B: of the first opaque one, T: 1 where the first surface is transparent, C:
/// |cos| of the incidence angle), observes it through `sensor` with `seed` and writes a
/// BOP depth image to `output.0`: 16-bit PNG, millimetres / `depth_scale`, 0 = no return
/// (an existing file only replaced when `output.1` forces it).
pub fn observe_exr(
    sensor: &DepthSensor,
    input: &std::path::Path,
    output: (&std::path::Path, &crate::io::OutputPolicy),
    seed: u64,
    depth_scale: f64,
) -> Result<(), PerceptionError> {
    use crate::render::image_files::read_exr_channel;
    let (output, policy) = output;
    if !(depth_scale.is_finite() && depth_scale > 0.0) {
        return Err(PerceptionError::Input(format!(
            "the depth scale must be a positive number, got {depth_scale}"
        )));
    }
    let (w, h, depth) = read_exr_channel(input, "Z")?;
    let channel = |name: &str| -> Result<Vec<f32>, PerceptionError> {
        let (cw, ch, v) = read_exr_channel(input, name)?;
        if (cw, ch) != (w, h) {
            return Err(PerceptionError::Input(format!(
                "{}: channel {name} is {cw} x {ch}, Z is {w} x {h}",
                input.display()
            )));
        }
        Ok(v)
    };
    let input_view = SensorInput {
        width: w as usize,
        height: h as usize,
        depth_behind: channel("B")?,
        transparent: channel("T")?.iter().map(|&t| t > 0.5).collect(),
        incidence_cos: channel("C")?,
        depth,
    };
    if let Some(i) = input_view.depth.iter().position(|z| !z.is_finite()) {
        return Err(PerceptionError::Input(format!(
            "{}: Z is not finite at pixel {} (row {}, column {})",
            input.display(),
            i,
            i / w as usize,
            i % w as usize
        )));
    }
    let z = sensor.observe(&input_view, seed);
    let units: Vec<u16> = z
        .iter()
        .map(|&m| {
            (m as f64 * 1000.0 / depth_scale)
                .round()
                .clamp(0.0, 65535.0) as u16
        })
        .collect();
    let image = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, units)
        .ok_or(PerceptionError::Input("depth image size".into()))?;
    let bytes = crate::render::image_files::png_bytes(image)
        .map_err(|e| PerceptionError::Image(format!("{}: {e}", output.display())))?;
    Ok(crate::io::write_new(output, &bytes, policy)?)
}

/// A standard normal draw (Box-Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = crate::random::unit_f64(rng).max(1e-300);
    let u2 = crate::random::unit_f64(rng);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(depth: f32, n: usize) -> SensorInput {
        SensorInput {
            width: n,
            height: n,
            depth: vec![depth; n * n],
            incidence_cos: vec![1.0; n * n],
            transparent: vec![false; n * n],
            depth_behind: vec![depth; n * n],
        }
    }

    #[test]
    fn noise_follows_the_range_model_and_the_seed() {
        let s = DepthSensor::default();
        assert!((s.sigma(2.0) - (0.003 + 0.0014 * 4.0)).abs() < 1e-15);
        assert_eq!(s.sigma_f32(2.0), 0.003f32 + 0.0014f32 * 2.0 * 2.0);
        assert!((s.sigma_f32(1.7) as f64 - s.sigma(1.7)).abs() < 1e-8);
        let input = flat(2.0, 100);
        let a = s.observe(&input, 3);
        assert_eq!(a, s.observe(&input, 3));
        assert_ne!(a, s.observe(&input, 4));
        let n = a.len() as f64;
        let mean = a.iter().map(|&z| z as f64).sum::<f64>() / n;
        let sd = (a.iter().map(|&z| (z as f64 - mean).powi(2)).sum::<f64>() / n).sqrt();
        // 10,000 draws: the standard deviation within 3 % of 8.6 mm, the mean within 0.3 mm.
        assert!((sd / s.sigma(2.0) - 1.0).abs() < 0.03, "{sd}");
        assert!((mean - 2.0).abs() < 3e-4, "{mean}");
    }

    #[test]
    fn glass_grazing_angles_and_edges_lose_returns() {
        let s = DepthSensor::default();
        let mut input = flat(1.0, 40);
        // Left half: glass in front of a wall at 1.5 m; one row seen at grazing angle.
        for y in 0..40 {
            for x in 0..20 {
                input.transparent[y * 40 + x] = true;
                input.depth_behind[y * 40 + x] = 1.5;
            }
        }
        for x in 20..40 {
            input.incidence_cos[5 * 40 + x] = 0.1;
        }
        let z = s.observe(&input, 1);
        let glass: Vec<f32> = (0..40)
            .flat_map(|y| (0..20).map(move |x| y * 40 + x))
            .map(|i| z[i])
            .collect();
        let holes = glass.iter().filter(|&&d| d == 0.0).count() as f64 / glass.len() as f64;
        assert!((holes - 0.7).abs() < 0.05, "{holes}");
        // Through the glass, returns are from the wall behind it.
        assert!(
            glass
                .iter()
                .filter(|&&d| d > 0.0)
                .all(|&d| (d - 1.5).abs() < 0.05)
        );
        assert!((20..40).all(|x| z[5 * 40 + x] == 0.0));
        // A 0.5 m step between two opaque halves drops about half the pixels along it.
        let mut step = flat(1.0, 40);
        for y in 0..40 {
            for x in 20..40 {
                step.depth[y * 40 + x] = 1.5;
            }
        }
        let z = s.observe(&step, 2);
        let edge = (0..40)
            .flat_map(|y| [y * 40 + 19, y * 40 + 20])
            .filter(|&i| z[i] == 0.0)
            .count();
        assert!((25..=55).contains(&edge), "{edge} of 80");
        assert!(
            z.iter()
                .enumerate()
                .filter(|(i, _)| i % 40 < 18)
                .all(|(_, &d)| d > 0.0)
        );
    }
}
