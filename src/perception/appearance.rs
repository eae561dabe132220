//! An object's own appearance as evidence: the colours its model carries (PLY vertex
//! colours) against the image's, compared in chromaticity (r, g) = (R, G) / (R + G + B),
//! which shading and the light's brightness leave alone. A pixel's term is
//! log p(chromaticity | the model's colours) - log p(chromaticity | the image's): a
//! pixel more typical of the model than of the image at large speaks for it, one the
//! model never shows against it.

use glam::{Vec2, Vec3};

/// Bins per chromaticity axis (0.0625 wide).
pub const BINS: usize = 16;
/// Pixels and vertices darker than this mean channel (sRGB) have no reliable
/// chromaticity: noise and black print decide it.
pub const DARK: f32 = 0.08;
/// Share of each density that is uniform over the chromaticity triangle: the lighting's
/// colour and the sensor's white balance move a model's colours a little.
pub const FLOOR: f32 = 0.1;

/// The chromaticity of `c`, if it is bright enough to have one.
pub fn chromaticity(c: Vec3) -> Option<Vec2> {
    let s = c.x + c.y + c.z;
    (s >= 3.0 * DARK).then(|| Vec2::new(c.x / s, c.y / s))
}

/// A density over chromaticity: a histogram of [`BINS`] x [`BINS`] cells over
/// r, g in [0, 1], each sample spread over its cell's 3 x 3 neighbourhood, mixed with
/// [`FLOOR`] of uniform.
#[derive(Clone, Debug, PartialEq)]
pub struct ChromaDensity {
    /// log density per cell, row-major in g.
    log_p: Vec<f32>,
}

fn cell(c: Vec2) -> (usize, usize) {
    let k = |x: f32| ((x * BINS as f32) as usize).min(BINS - 1);
    (k(c.x.clamp(0.0, 1.0)), k(c.y.clamp(0.0, 1.0)))
}

impl ChromaDensity {
    /// The density of the chromaticities of `colours` (the dark ones skipped), or None
    /// when none has one.
    pub fn of(colours: impl IntoIterator<Item = Vec3>) -> Option<ChromaDensity> {
        let mut counts = vec![0.0f32; BINS * BINS];
        let mut n = 0usize;
        for c in colours.into_iter().filter_map(chromaticity) {
            let (x, y) = cell(c);
            for dy in -1i32..=1 {
                for dx in -1i32..=1 {
                    let (cx, cy) = (x as i32 + dx, y as i32 + dy);
                    if (0..BINS as i32).contains(&cx) && (0..BINS as i32).contains(&cy) {
                        counts[cy as usize * BINS + cx as usize] += 1.0;
                    }
                }
            }
            n += 1;
        }
        if n == 0 {
            return None;
        }
        let total: f32 = counts.iter().sum();
        // The triangle r + g <= 1 covers about half the cells.
        let uniform = 2.0 / (BINS * BINS) as f32;
        Some(ChromaDensity {
            log_p: counts
                .iter()
                .map(|&c| ((1.0 - FLOOR) * c / total + FLOOR * uniform).ln())
                .collect(),
        })
    }

    /// log p of chromaticity `c` (per cell).
    pub fn log_p(&self, c: Vec2) -> f32 {
        let (x, y) = cell(c);
        self.log_p[y * BINS + x]
    }
}

/// The appearance term of one pixel of (blurred) colour `c` seen where the model is:
/// log p(c | the model's colours) - log p(c | the image's), clamped to +-`clamp`; 0
/// where the pixel is too dark to have a chromaticity.
pub fn appearance_llr(model: &ChromaDensity, image: &ChromaDensity, c: Vec3, clamp: f32) -> f32 {
    chromaticity(c).map_or(0.0, |ch| {
        (model.log_p(ch) - image.log_p(ch)).clamp(-clamp, clamp)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chromaticity_ignores_brightness_and_darkness_has_none() {
        let c = Vec3::new(0.6, 0.3, 0.1);
        let a = chromaticity(c).unwrap();
        assert!((a - chromaticity(c * 0.5).unwrap()).length() < 1e-6);
        assert!((a - Vec2::new(0.6, 0.3)).length() < 1e-6);
        assert_eq!(chromaticity(Vec3::splat(0.05)), None);
    }

    #[test]
    fn a_blue_model_is_found_in_blue_and_refused_in_yellow() {
        let blue = Vec3::new(0.1, 0.2, 0.7);
        let yellow = Vec3::new(0.8, 0.7, 0.1);
        let model = ChromaDensity::of(vec![blue; 50]).unwrap();
        // An image mostly grey, with some of each.
        let mut image = vec![Vec3::splat(0.5); 800];
        image.extend(vec![blue; 100]);
        image.extend(vec![yellow; 100]);
        let image = ChromaDensity::of(image).unwrap();
        let here = |c| appearance_llr(&model, &image, c, 1.0);
        assert_eq!(here(blue * 0.6), 1.0);
        assert_eq!(here(yellow), -1.0);
        assert!(here(Vec3::splat(0.5)) < 0.0);
        assert_eq!(here(Vec3::splat(0.02)), 0.0);
        // A grey model says nothing for or against grey beyond the image's own share.
        let grey = ChromaDensity::of(vec![Vec3::splat(0.7); 10]).unwrap();
        assert!(appearance_llr(&grey, &image, Vec3::splat(0.4), 5.0) > 0.0);
        assert!(appearance_llr(&grey, &image, blue, 5.0) < -1.0);
    }
}
