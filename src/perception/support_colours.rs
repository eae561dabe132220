//! The support's colours: a uniform table has one, a checkerboard tablecloth or a
//! printed marker board several. Each colour is a mode of the support's pixels, weighed
//! by its share of them; where two modes meet, the image's blur mixes them, so the
//! blends between two modes are the support too. The figure-ground split and the colour
//! evidence read the support through this model, so a textured support is not figure.

use super::regions::components;
use glam::Vec3;

/// A colour is a mode of the support when it covers at least this share of the
/// support's pixels; rarer colours on it (print, a stain) are its noise.
pub const MIN_MODE_SHARE: f32 = 0.15;
/// At most this many modes (a checkerboard's two, a third for print or a seam).
pub const MAX_MODES: usize = 3;
/// A colour scattered in at least this many patches over the support is its texture.
pub const MIN_PATCHES: usize = 8;
/// Pixels of the smallest patch counted (fewer are noise or a blend).
const MIN_PATCH_PIXELS: usize = 4;
/// A pixel is explained by a model within this squared Mahalanobis distance (3 sigma
/// per channel).
pub const EXPLAINED: f32 = 9.0;

/// A Gaussian colour model per channel (of the blurred image).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColourModel {
    /// Mean sRGB.
    pub mean: Vec3,
    /// Robust standard deviation per channel (1.4826 MAD), at least 0.01.
    pub sigma: Vec3,
}

impl ColourModel {
    /// The model of `colours` (median and MAD), or None when there are none.
    pub fn fit(colours: &[Vec3]) -> Option<ColourModel> {
        if colours.is_empty() {
            return None;
        }
        let median = |f: &dyn Fn(&Vec3) -> f32| {
            let mut v: Vec<f32> = colours.iter().map(f).collect();
            v.sort_by(f32::total_cmp);
            v[v.len() / 2]
        };
        let mean = Vec3::new(median(&|c| c.x), median(&|c| c.y), median(&|c| c.z));
        let sigma = Vec3::new(
            median(&|c| (c.x - mean.x).abs()),
            median(&|c| (c.y - mean.y).abs()),
            median(&|c| (c.z - mean.z).abs()),
        ) * 1.4826;
        Some(ColourModel {
            mean,
            sigma: sigma.max(Vec3::splat(0.01)),
        })
    }

    /// Squared Mahalanobis distance of `c`.
    pub fn distance2(&self, c: Vec3) -> f32 {
        ((c - self.mean) / self.sigma).length_squared()
    }

    /// log p(c) under the model of a surface that may lie in shadow (or a little more
    /// light): the model's colour scaled by the brightness in [0.4, 1.1] closest to `c`.
    pub fn log_density_shaded(&self, c: Vec3) -> f32 {
        let s = (c.dot(self.mean) / self.mean.length_squared().max(1e-6)).clamp(0.4, 1.1);
        ColourModel {
            mean: self.mean * s,
            sigma: (self.sigma * s).max(Vec3::splat(0.01)),
        }
        .log_density(c)
    }

    /// log p(c) under the model.
    pub fn log_density(&self, c: Vec3) -> f32 {
        let norm = self.sigma.x.ln() + self.sigma.y.ln() + self.sigma.z.ln();
        -0.5 * self.distance2(c) - norm - 1.5 * (std::f32::consts::TAU).ln()
    }
}

/// The support's colour modes with their shares (summing to 1).
#[derive(Clone, Debug, PartialEq)]
pub struct SupportColours {
    /// (share, model), the commonest first.
    pub modes: Vec<(f32, ColourModel)>,
}

impl SupportColours {
    /// The support's colours from the (blurred) colours of its pixels `on` in an
    /// image `width` wide; None when there are none. A colour other than the commonest
    /// is a mode of the support only when it is its texture: scattered over it in at
    /// least [`MIN_PATCHES`] patches (a checkerboard's squares, a board's markers), not
    /// one patch (an object, a highlight, a shadow). A support with one mode is modelled
    /// as before, by the median and MAD of all its pixels.
    pub fn fit(blurred: &[Vec3], on: &[bool], width: usize) -> Option<SupportColours> {
        let colours: Vec<Vec3> = (0..on.len())
            .filter(|&i| on[i])
            .map(|i| blurred[i])
            .collect();
        let all = ColourModel::fit(&colours)?;
        let min_count = (MIN_MODE_SHARE * colours.len() as f32).ceil() as usize;
        let mut modes: Vec<(usize, ColourModel)> = Vec::new();
        for (count, m) in peel_modes(&colours, min_count.max(1), MAX_MODES * 2) {
            let a_shade_of_one = modes
                .iter()
                .any(|(_, k)| shaded_distance2(k, m.mean) < EXPLAINED);
            let texture = modes.is_empty() || patches(blurred, on, width, &m) >= MIN_PATCHES;
            if !a_shade_of_one && texture && modes.len() < MAX_MODES {
                modes.push((count, m));
            }
        }
        if modes.len() < 2 {
            return Some(SupportColours {
                modes: vec![(1.0, all)],
            });
        }
        let total: usize = modes.iter().map(|(c, _)| c).sum();
        Some(SupportColours {
            modes: modes
                .into_iter()
                .map(|(c, m)| (c as f32 / total as f32, m))
                .collect(),
        })
    }

    /// More than one colour: a textured support.
    pub fn is_textured(&self) -> bool {
        self.modes.len() > 1
    }

    /// The commonest colour's model.
    pub fn dominant(&self) -> ColourModel {
        self.modes[0].1
    }

    /// The models a pixel may be drawn from, with their log shares: each mode, and each
    /// pair's blend nearest `c`.
    fn candidates(&self, c: Vec3) -> Vec<(f32, ColourModel)> {
        let mut out: Vec<(f32, ColourModel)> =
            self.modes.iter().map(|&(w, m)| (w.ln(), m)).collect();
        for (i, &(wa, a)) in self.modes.iter().enumerate() {
            for &(wb, b) in &self.modes[i + 1..] {
                out.push((wa.min(wb).ln(), blend_nearest(&a, &b, c)));
            }
        }
        out
    }

    /// log p(c) of a support pixel that may lie in shadow (or a little more light): the
    /// best of its modes and blends, each shaded as [`ColourModel::log_density_shaded`].
    /// With one mode, that mode's shaded density.
    pub fn log_density_shaded(&self, c: Vec3) -> f32 {
        self.candidates(c)
            .into_iter()
            .map(|(lw, m)| lw + m.log_density_shaded(c))
            .fold(f32::NEG_INFINITY, f32::max)
    }

    /// Whether `c` is one of the support's colours or a blend of two, unshaded.
    pub fn explains(&self, c: Vec3) -> bool {
        self.candidates(c)
            .iter()
            .any(|(_, m)| m.distance2(c) < EXPLAINED)
    }
}

impl SupportColours {
    /// The mode that explains `c` best, if one does (a blend is none).
    fn mode_of(&self, c: Vec3) -> Option<usize> {
        self.modes
            .iter()
            .enumerate()
            .map(|(k, (_, m))| (k, m.distance2(c)))
            .filter(|&(_, d)| d < EXPLAINED)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k)
    }

    /// Where a textured support's texture breaks off inside `region` of an image
    /// `width` wide: a patch of one of its colours wider than its squares (a white plate
    /// on a cream-and-wood cloth). The support explains each pixel's colour there, but
    /// not their sameness: the texture's scale is the median run of one colour along
    /// the rows, and a window around the pixel four times as wide holding one colour
    /// alone is no part of it (twice would do on a flat view; perspective enlarges the
    /// near squares). None on a uniform support.
    pub fn texture_breaks(
        &self,
        blurred: &[Vec3],
        region: &[bool],
        width: usize,
    ) -> Option<Vec<bool>> {
        if !self.is_textured() {
            return None;
        }
        let n = region.len();
        let height = n / width.max(1);
        let label: Vec<Option<usize>> = (0..n)
            .map(|i| {
                if region[i] {
                    self.mode_of(blurred[i])
                } else {
                    None
                }
            })
            .collect();
        let run = median_run(&label, region, width)?;
        // Twice the median: a near square seen larger in perspective still fits no window.
        let r = (2 * run).clamp(3, 32);
        let counts: Vec<Vec<u32>> = (0..self.modes.len())
            .map(|k| {
                integral(
                    &label.iter().map(|&l| l == Some(k)).collect::<Vec<_>>(),
                    width,
                )
            })
            .collect();
        let window = |i: usize| {
            let (x, y) = (i % width, i / width);
            let (x0, y0) = (x.saturating_sub(r), y.saturating_sub(r));
            let (x1, y1) = ((x + r + 1).min(width), (y + r + 1).min(height));
            (x0, y0, x1, y1)
        };
        // The mode each uniform window holds, at its centre.
        let uniform: Vec<Option<usize>> = (0..n)
            .map(|i| {
                let (x0, y0, x1, y1) = window(i);
                let per: Vec<u32> = counts
                    .iter()
                    .map(|t| box_sum(t, width, x0, y0, x1, y1))
                    .collect();
                let total: u32 = per.iter().sum();
                let area = ((x1 - x0) * (y1 - y0)) as u32;
                label[i].filter(|&k| 2 * total >= area && per[k] as f32 >= 0.97 * total as f32)
            })
            .collect();
        // Every pixel of a uniform window's colour is of the patch, so the patch reaches
        // its outline, not only where a whole window fits inside it.
        let centres: Vec<Vec<u32>> = (0..self.modes.len())
            .map(|k| {
                integral(
                    &uniform.iter().map(|&u| u == Some(k)).collect::<Vec<_>>(),
                    width,
                )
            })
            .collect();
        Some(
            (0..n)
                .map(|i| {
                    let (x0, y0, x1, y1) = window(i);
                    label[i].is_some_and(|k| box_sum(&centres[k], width, x0, y0, x1, y1) > 0)
                })
                .collect(),
        )
    }
}

/// The sum of a summed-area table over [x0, x1) x [y0, y1).
fn box_sum(t: &[u32], width: usize, x0: usize, y0: usize, x1: usize, y1: usize) -> u32 {
    let at = |x: usize, y: usize| t[y * (width + 1) + x];
    at(x1, y1) + at(x0, y0) - at(x0, y1) - at(x1, y0)
}

/// The median length of the runs of one label along the rows inside `region` (a run
/// cut by the region's edge tells nothing of the scale).
fn median_run(label: &[Option<usize>], region: &[bool], width: usize) -> Option<usize> {
    let mut runs = Vec::new();
    for (row, inside) in label.chunks(width).zip(region.chunks(width)) {
        let mut start = 0;
        for x in 1..=row.len() {
            if x == row.len() || row[x] != row[start] {
                let bounded = start > 0 && x < row.len() && inside[start - 1] && inside[x];
                if row[start].is_some() && bounded {
                    runs.push(x - start);
                }
                start = x;
            }
        }
    }
    runs.sort_unstable();
    runs.get(runs.len() / 2).copied()
}

/// The summed-area table of `mask` (`width + 1` columns, a zero row and column first).
fn integral(mask: &[bool], width: usize) -> Vec<u32> {
    let height = mask.len() / width.max(1);
    let mut t = vec![0u32; (width + 1) * (height + 1)];
    for y in 0..height {
        let mut row = 0u32;
        for x in 0..width {
            row += mask[y * width + x] as u32;
            t[(y + 1) * (width + 1) + x + 1] = t[y * (width + 1) + x + 1] + row;
        }
    }
    t
}

/// The 4-connected patches of at least [`MIN_PATCH_PIXELS`] of the pixels `on` that
/// `m` explains.
fn patches(blurred: &[Vec3], on: &[bool], width: usize, m: &ColourModel) -> usize {
    let mask: Vec<bool> = (0..on.len())
        .map(|i| on[i] && m.distance2(blurred[i]) < EXPLAINED)
        .collect();
    components(&mask, width, false)
        .iter()
        .filter(|c| c.len() >= MIN_PATCH_PIXELS)
        .count()
}

/// Squared Mahalanobis distance of `c` from `m` in the light that brings it nearest
/// (brightness in [0.4, 1.1], as the shaded density).
fn shaded_distance2(m: &ColourModel, c: Vec3) -> f32 {
    let s = (c.dot(m.mean) / m.mean.length_squared().max(1e-6)).clamp(0.4, 1.1);
    ColourModel {
        mean: m.mean * s,
        sigma: (m.sigma * s).max(Vec3::splat(0.01)),
    }
    .distance2(c)
}

/// The blend `(1 - t) a + t b` (means and sigmas alike) nearest `c`, t in [0, 1],
/// nearness measured in the two models' mean sigma.
pub fn blend_nearest(a: &ColourModel, b: &ColourModel, c: Vec3) -> ColourModel {
    let s = (a.sigma + b.sigma) * 0.5;
    let (d, e) = ((b.mean - a.mean) / s, (c - a.mean) / s);
    let t = (e.dot(d) / d.length_squared().max(1e-12)).clamp(0.0, 1.0);
    ColourModel {
        mean: a.mean.lerp(b.mean, t),
        sigma: a.sigma.lerp(b.sigma, t),
    }
}

/// The modes of `colours`, commonest first, at most `max`: the most populated colour
/// cell (and its neighbours) gives a model, the colours it explains are removed, and so
/// on while a model explains at least `min_count` colours. Each with its count.
pub fn peel_modes(colours: &[Vec3], min_count: usize, max: usize) -> Vec<(usize, ColourModel)> {
    const LEVELS: f32 = 8.0;
    let cell = |c: Vec3| {
        let q = (c * LEVELS)
            .floor()
            .clamp(Vec3::ZERO, Vec3::splat(LEVELS - 1.0));
        (q.x as i32, q.y as i32, q.z as i32)
    };
    let mut left: Vec<Vec3> = colours.to_vec();
    let mut out = Vec::new();
    while out.len() < max {
        let mut hist = std::collections::HashMap::<(i32, i32, i32), usize>::new();
        for &c in &left {
            *hist.entry(cell(c)).or_default() += 1;
        }
        let Some((&top, _)) = hist.iter().max_by_key(|(k, v)| (**v, **k)) else {
            break;
        };
        let near = |c: Vec3| {
            let k = cell(c);
            (k.0 - top.0).abs() <= 1 && (k.1 - top.1).abs() <= 1 && (k.2 - top.2).abs() <= 1
        };
        let members: Vec<Vec3> = left.iter().copied().filter(|&c| near(c)).collect();
        let Some(model) = ColourModel::fit(&members) else {
            break;
        };
        let explained = left
            .iter()
            .filter(|&&c| model.distance2(c) < EXPLAINED)
            .count();
        if explained < min_count {
            break;
        }
        left.retain(|&c| model.distance2(c) >= EXPLAINED);
        out.push((explained, model));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noisy(c: Vec3, k: usize) -> Vec3 {
        // A deterministic spread of +-0.01 per channel.
        let f = |j: usize| ((k * 7 + j * 13) % 21) as f32 / 1000.0 - 0.01;
        c + Vec3::new(f(0), f(1), f(2))
    }

    #[test]
    fn a_uniform_support_is_its_median_and_mad() {
        let wood = Vec3::new(0.77, 0.68, 0.58);
        // A 40 x 40 table, its lower rows in shadow (the same colour in less light, not
        // a mode of its own), with a red object of one patch on it.
        let red = Vec3::new(0.75, 0.3, 0.27);
        let c: Vec<Vec3> = (0..1600)
            .map(|k| match (k % 40, k / 40) {
                (10..30, 5..25) => noisy(red, k),
                (_, 30..) => noisy(wood * 0.6, k),
                _ => noisy(wood, k),
            })
            .collect();
        let s = SupportColours::fit(&c, &[true; 1600], 40).unwrap();
        assert_eq!(s.modes, vec![(1.0, ColourModel::fit(&c).unwrap())]);
        assert!(!s.is_textured());
    }

    #[test]
    fn a_checkerboard_explains_both_squares_and_their_blends_only() {
        let (wood, cream) = (Vec3::new(0.77, 0.68, 0.58), Vec3::new(0.93, 0.92, 0.88));
        // 8 x 8 pixel squares on a 64 x 64 support, a column of blends between them.
        let c: Vec<Vec3> = (0..4096)
            .map(|k| {
                let (x, y) = (k % 64, k / 64);
                if x % 8 == 7 {
                    noisy(wood.lerp(cream, (y % 10) as f32 / 10.0), k)
                } else if (x / 8 + y / 8) % 2 == 0 {
                    noisy(wood, k)
                } else {
                    noisy(cream, k)
                }
            })
            .collect();
        let s = SupportColours::fit(&c, &[true; 4096], 64).unwrap();
        assert!(s.is_textured(), "{:?}", s.modes);
        assert!((s.dominant().mean - wood).length() < 0.02);
        for t in [0.0, 0.3, 0.5, 0.8, 1.0] {
            assert!(s.explains(wood.lerp(cream, t)), "blend {t}");
        }
        let red_mug = Vec3::new(0.75, 0.3, 0.27);
        assert!(!s.explains(red_mug));
        assert!(s.log_density_shaded(wood.lerp(cream, 0.5)) > s.log_density_shaded(red_mug) + 20.0);
        // One Gaussian over both squares is wide: it cannot tell the mug from the cloth
        // as sharply.
        let one = ColourModel::fit(&c).unwrap();
        let margin = |d: &dyn Fn(Vec3) -> f32| d(wood) - d(red_mug);
        assert!(
            margin(&|x| s.log_density_shaded(x)) > margin(&|x| one.log_density_shaded(x)) + 5.0
        );
    }

    #[test]
    fn a_plate_of_one_squares_colour_breaks_the_checkerboard() {
        let (wood, cream) = (Vec3::new(0.77, 0.68, 0.58), Vec3::new(0.93, 0.92, 0.88));
        let (w, h) = (160usize, 120usize);
        let plate = |x: usize, y: usize| (x as f32 - 100.0).hypot(y as f32 - 60.0) < 30.0;
        let c: Vec<Vec3> = (0..w * h)
            .map(|k| {
                let (x, y) = (k % w, k / w);
                if plate(x, y) || (x / 6 + y / 6) % 2 == 1 {
                    noisy(cream, k)
                } else {
                    noisy(wood, k)
                }
            })
            .collect();
        let on = vec![true; w * h];
        let s = SupportColours::fit(&c, &on, w).unwrap();
        let breaks = s.texture_breaks(&c, &on, w).unwrap();
        assert!(breaks[60 * w + 100], "the plate's middle");
        // Off the plate, only the cream squares that touch it join its patch.
        let near = |x: usize, y: usize| (x as f32 - 100.0).hypot(y as f32 - 60.0) < 30.0 + 12.0;
        let on_cloth = (0..w * h)
            .filter(|&k| breaks[k] && !near(k % w, k / w))
            .count();
        assert_eq!(on_cloth, 0);
        let in_plate = (0..w * h).filter(|&k| plate(k % w, k / w)).count();
        let found = (0..w * h).filter(|&k| breaks[k]).count();
        assert!(found * 10 > 8 * in_plate, "{found} of {in_plate}");
        // A uniform support has no texture to break.
        let plain = vec![wood; w * h];
        assert!(
            SupportColours::fit(&plain, &on, w)
                .unwrap()
                .texture_breaks(&plain, &on, w)
                .is_none()
        );
    }

    #[test]
    fn the_blend_nearest_lies_between_its_ends() {
        let a = ColourModel {
            mean: Vec3::ZERO,
            sigma: Vec3::splat(0.02),
        };
        let b = ColourModel {
            mean: Vec3::ONE,
            sigma: Vec3::splat(0.04),
        };
        let m = blend_nearest(&a, &b, Vec3::splat(0.25));
        assert!((m.mean - Vec3::splat(0.25)).length() < 1e-6);
        assert!((m.sigma - Vec3::splat(0.025)).length() < 1e-6);
        assert_eq!(blend_nearest(&a, &b, Vec3::splat(2.0)).mean, Vec3::ONE);
        assert_eq!(blend_nearest(&a, &b, Vec3::splat(-1.0)).mean, Vec3::ZERO);
    }

    #[test]
    fn a_shadow_on_the_support_is_still_the_support() {
        let m = ColourModel {
            mean: Vec3::new(0.6, 0.45, 0.3),
            sigma: Vec3::splat(0.02),
        };
        let shadow = m.mean * 0.6;
        assert!(
            m.log_density_shaded(shadow) > m.log_density_shaded(Vec3::new(0.6, 0.1, 0.1)) + 20.0
        );
        assert!(m.log_density(shadow) < m.log_density_shaded(shadow) - 20.0);
    }

    #[test]
    fn colour_model_is_robust_to_a_few_outliers() {
        let mut c = vec![Vec3::new(0.5, 0.4, 0.3); 90];
        c.extend(vec![Vec3::ONE; 10]);
        let m = ColourModel::fit(&c).unwrap();
        assert!((m.mean - Vec3::new(0.5, 0.4, 0.3)).length() < 1e-6);
        assert!(m.distance2(Vec3::ONE) > 100.0);
    }
}
