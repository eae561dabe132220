//! What an observation says before any hypothesis is tried: the support surface the
//! narrative's objects rest on (its height from depth, its image region from depth or
//! colour), how unlike that surface each pixel's colour is (figure against ground), and
//! the blobs of figure where objects may stand.
//!
//! Frames: the renderer's world (metres, +Y up; see `bop_frames`), pixel (u, v) with its
//! centre at BOP's integer coordinates.

use super::PerceptionError;
use super::edges::{EdgeInputs, EdgeMaps, colour_gradient, edges_on_cpu, edges_on_gpu};
use super::observation::Observation;
use super::regions::{Regions, regions_on_cpu, regions_on_gpu};
use super::sensor::DepthSensor;
use crate::perception::kernels::PerceptionKernels;
use crate::render::GpuContext;
use glam::{Vec2, Vec3};

/// The support surface's height (renderer world y): the most populated 5 mm layer of
/// the observed points, refined to the mean of the points within 1 cm of it. None
/// without depth or with fewer than 200 returns.
pub fn support_height_from_depth(obs: &Observation) -> Option<f32> {
    let depth = obs.depth.as_ref()?;
    const BIN: f32 = 0.005;
    let heights: Vec<f32> = depth
        .iter()
        .enumerate()
        .filter(|&(_, &z)| z > 0.0)
        .map(|(i, &z)| obs.world_point(i, z).y)
        .filter(|y| y.is_finite() && y.abs() < 10.0)
        .collect();
    if heights.len() < 200 {
        return None;
    }
    let mut hist = std::collections::HashMap::<i32, usize>::new();
    for &y in &heights {
        *hist.entry((y / BIN).floor() as i32).or_default() += 1;
    }
    // Neighbouring layers together: noise spreads a plane over a few bins.
    let votes = |b: i32| {
        (b - 1..=b + 1)
            .map(|x| hist.get(&x).copied().unwrap_or(0))
            .sum::<usize>()
    };
    let best = hist
        .keys()
        .copied()
        .max_by_key(|&b| (votes(b), std::cmp::Reverse(b)))?;
    let centre = (best as f32 + 0.5) * BIN;
    let near: Vec<f32> = heights
        .into_iter()
        .filter(|y| (y - centre).abs() < 0.01)
        .collect();
    Some(near.iter().sum::<f32>() / near.len().max(1) as f32)
}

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

/// A box blur of radius `r` (separable), which the colour tests see through the
/// sensor's and the path tracer's per-pixel noise.
pub fn box_blur(rgb: &[Vec3], width: usize, height: usize, r: usize) -> Vec<Vec3> {
    let pass = |src: &[Vec3], horizontal: bool| -> Vec<Vec3> {
        let mut out = vec![Vec3::ZERO; src.len()];
        for y in 0..height {
            for x in 0..width {
                let (mut sum, mut n) = (Vec3::ZERO, 0.0);
                let (c, len) = if horizontal { (x, width) } else { (y, height) };
                for t in c.saturating_sub(r)..(c + r + 1).min(len) {
                    let i = if horizontal {
                        y * width + t
                    } else {
                        t * width + x
                    };
                    sum += src[i];
                    n += 1.0;
                }
                out[y * width + x] = sum / n;
            }
        }
        out
    };
    pass(&pass(rgb, true), false)
}

/// The pixels of the largest 4-connected component of `mask`.
pub fn largest_component(mask: &[bool], width: usize) -> Vec<bool> {
    components(mask, width, false)
        .into_iter()
        .max_by_key(|c| c.len())
        .map(|c| {
            let mut out = vec![false; mask.len()];
            for i in c {
                out[i] = true;
            }
            out
        })
        .unwrap_or_else(|| vec![false; mask.len()])
}

/// Connected components of `mask` (4- or 8-connected), each its pixel indices.
pub fn components(mask: &[bool], width: usize, eight: bool) -> Vec<Vec<usize>> {
    let height = mask.len() / width.max(1);
    let mut label = vec![false; mask.len()];
    let mut out = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || label[start] {
            continue;
        }
        let mut stack = vec![start];
        label[start] = true;
        let mut comp = Vec::new();
        while let Some(i) = stack.pop() {
            comp.push(i);
            let (x, y) = ((i % width) as i64, (i / width) as i64);
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    if (dx == 0 && dy == 0) || (!eight && dx != 0 && dy != 0) {
                        continue;
                    }
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                        continue;
                    }
                    let j = ny as usize * width + nx as usize;
                    if mask[j] && !label[j] {
                        label[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        out.push(comp);
    }
    out
}

/// The convex hull (counter-clockwise in image coordinates with y down, Andrew's
/// monotone chain) of points.
pub fn convex_hull(mut points: Vec<Vec2>) -> Vec<Vec2> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let cross = |o: Vec2, a: Vec2, b: Vec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<Vec2> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
            Box::new(points.iter())
        } else {
            Box::new(points.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Whether `p` lies inside (or on) the convex polygon `hull` from [`convex_hull`].
pub fn inside_hull(hull: &[Vec2], p: Vec2) -> bool {
    hull.len() >= 3
        && (0..hull.len()).all(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            (b - a).perp_dot(p - a) >= -0.5
        })
}

/// A region of figure: where something other than the support may stand.
#[derive(Clone, Debug, PartialEq)]
pub struct Blob {
    /// Its pixels' count.
    pub pixels: usize,
    /// Mean pixel position (u, v).
    pub centroid: Vec2,
    /// The middle of its lowest row (largest v): where an object resting on the support
    /// touches it, nearest the camera.
    pub bottom: Vec2,
    /// Median depth of its returns, metres, if it has at least a few.
    pub depth: Option<f32>,
    /// Fraction of its pixels with no depth return (glass shows as holes).
    pub no_return: f32,
}

/// Everything the fit needs to know of an observation, computed once.
#[derive(Clone, Debug)]
pub struct Evidence {
    /// The support's height (renderer world y), if depth gave it.
    pub support_height: Option<f32>,
    /// Pixels of the support surface itself.
    pub ground: Vec<bool>,
    /// Pixels inside the support's image region (the convex hull of its pixels): where
    /// the colour test applies.
    pub support: Vec<bool>,
    /// The support's colour model.
    pub ground_colour: Option<ColourModel>,
    /// The colour models of the other large uniform regions (a wall, the floor).
    pub background_colours: Vec<ColourModel>,
    /// log p(colour | some object) - log p(colour | what is behind it): the support
    /// inside its region, the most likely large region outside (clamped to [-4, 4]
    /// inside, [-1, 4] outside).
    pub colour_llr: Vec<f32>,
    /// Figure: pixels above the support (depth) or unlike it (colour) or holes in the
    /// depth, inside its region.
    pub figure: Vec<bool>,
    /// Connected figure regions, largest first.
    pub blobs: Vec<Blob>,
    /// Distance (pixels, at most [`EDGE_DISTANCE_CAP`]) to the nearest edge: a colour
    /// gradient's ridge, a depth step or the figure's outline (`edges`).
    pub edge_distance: Vec<f32>,
}

/// Edge distances are capped: beyond a few pixels an outline is simply wrong.
pub const EDGE_DISTANCE_CAP: f32 = 8.0;

/// Colour gradient of a sure edge: `4x` the support's median gradient (its noise), at
/// least 0.02.
pub fn edge_threshold(gradient: &[Vec2], ground: &[bool]) -> f32 {
    let mut noise: Vec<f32> = (0..gradient.len())
        .filter(|&i| ground[i])
        .map(|i| gradient[i].length())
        .collect();
    noise.sort_by(f32::total_cmp);
    4.0 * noise
        .get(noise.len() / 2)
        .copied()
        .unwrap_or(0.02)
        .max(0.005)
}

/// A depth step between neighbouring pixels that is an edge, metres.
const DEPTH_EDGE: f32 = 0.02;

/// Clamp of the colour log-likelihood ratio: one pixel's colour is weak evidence (noise,
/// shadows, refraction), many together are strong.
pub const COLOUR_LLR_CLAMP: f32 = 2.0;
/// Smallest blob, pixels.
const MIN_BLOB: usize = 30;

/// Explains the observation's pixels by a support surface and figure on it (the Gestalt
/// figure-ground split): depth gives the plane, the plane's pixels give the support's
/// colour, the colour test and depth give the figure.
pub fn figure_ground(obs: &Observation) -> Evidence {
    let Ok(ev) = figure_ground_with(
        obs,
        |inp| Ok::<_, std::convert::Infallible>(regions_on_cpu(inp)),
        |inp| Ok(edges_on_cpu(inp)),
    );
    ev
}

/// [`figure_ground`] with the edge stage on the GPU (`shaders/edges.wgsl`).
pub fn figure_ground_on_gpu(
    gpu: &GpuContext,
    kernels: &PerceptionKernels,
    obs: &Observation,
) -> Result<Evidence, PerceptionError> {
    figure_ground_with(
        obs,
        |inp| regions_on_gpu(gpu, kernels, inp),
        |inp| edges_on_gpu(gpu, kernels, inp),
    )
}

/// The support surface's pixels, one connected region: at the support's height where
/// there is depth, else of the colour of the middle of the view.
fn ground_pixels(obs: &Observation, blurred: &[Vec3], support_height: Option<f32>) -> Vec<bool> {
    let (w, h) = (obs.width, obs.height);
    let n = w * h;
    let mut ground = vec![false; n];
    match (&obs.depth, support_height) {
        (Some(depth), Some(y0)) => {
            // Figure-ground runs before any fit: it reads depth through the default
            // sensor, not the fit's pixel model.
            let sensor = DepthSensor::default();
            for i in 0..n {
                let z = depth[i];
                if z > 0.0 {
                    let tol = 0.01f32.max(3.0 * sensor.sigma_f32(z));
                    ground[i] = (obs.world_point(i, z).y - y0).abs() < tol;
                }
            }
        }
        _ => {
            // No depth: the surface the camera looks at fills the middle of the view;
            // its colour is the middle third's median.
            let centre: Vec<Vec3> = (h / 3..2 * h / 3)
                .flat_map(|y| (w / 3..2 * w / 3).map(move |x| y * w + x))
                .map(|i| blurred[i])
                .collect();
            if let Some(model) = ColourModel::fit(&centre) {
                for i in 0..n {
                    ground[i] = model.distance2(blurred[i]) < 9.0;
                }
            }
        }
    }
    largest_component(&ground, w)
}

/// The support's region: inside the convex hull of the ground pixels.
fn support_region(ground: &[bool], w: usize, h: usize) -> Vec<bool> {
    // The hull from each row's outermost ground pixels (the same hull, fewer points).
    let mut edge_points = Vec::new();
    for y in 0..h {
        let row = &ground[y * w..(y + 1) * w];
        if let (Some(a), Some(b)) = (row.iter().position(|&g| g), row.iter().rposition(|&g| g)) {
            edge_points.push(Vec2::new(a as f32, y as f32));
            edge_points.push(Vec2::new(b as f32, y as f32));
        }
    }
    let hull = convex_hull(edge_points);
    (0..w * h)
        .map(|i| inside_hull(&hull, Vec2::new((i % w) as f32, (i / w) as f32)))
        .collect()
}

fn figure_ground_with<E>(
    obs: &Observation,
    region_stage: impl FnOnce(&EdgeInputs) -> Result<Regions, E>,
    edge_stage: impl FnOnce(&EdgeInputs) -> Result<EdgeMaps, E>,
) -> Result<Evidence, E> {
    let (w, h) = (obs.width, obs.height);
    let n = w * h;
    let blurred = box_blur(&obs.rgb, w, h, 2);
    let support_height = support_height_from_depth(obs);
    let ground = ground_pixels(obs, &blurred, support_height);
    let ground_colour = ColourModel::fit(
        &(0..n)
            .filter(|&i| ground[i])
            .map(|i| blurred[i])
            .collect::<Vec<_>>(),
    );
    let support = support_region(&ground, w, h);
    let not_ground: Vec<usize> = (0..n).filter(|&i| !ground[i]).collect();
    let background_colours = uniform_regions(&blurred, &not_ground, n, ground_colour);
    // Inside the support's region only the support can be behind an object; outside it
    // any large region (a wall, the floor) may be, and an object there that looks like
    // one of them is weak evidence against it.
    let colour_llr: Vec<f32> = (0..n)
        .map(|i| {
            let c = blurred[i];
            // The support also lies in the objects' shadows.
            let on_ground = ground_colour.map(|m| m.log_density_shaded(c));
            let best = if support[i] {
                on_ground
            } else {
                on_ground
                    .into_iter()
                    .chain(background_colours.iter().map(|m| m.log_density(c)))
                    .reduce(f32::max)
            };
            match best {
                Some(b) if support[i] => (-b).clamp(-COLOUR_LLR_CLAMP, COLOUR_LLR_CLAMP),
                Some(b) => (-b).clamp(-1.0, COLOUR_LLR_CLAMP),
                None => 0.0,
            }
        })
        .collect();
    let seen_figure = figure_mask(obs, support_height, &ground, &support, &colour_llr);
    let high = edge_threshold(&colour_gradient(&blurred, w, h), &ground);
    let inputs = |figure| EdgeInputs {
        width: w,
        height: h,
        blurred: &blurred,
        figure,
        depth: obs.depth.as_deref(),
        high,
        depth_step: DEPTH_EDGE,
        cap: EDGE_DISTANCE_CAP,
    };
    // Gestalt grouping: the figure closed, grouped into regions by proximity and
    // similarity; the regions that stand out are the figure, and its blobs.
    let regions = region_stage(&inputs(&seen_figure))?;
    let figure = regions.standing_out(MIN_BLOB);
    let mut blobs: Vec<Blob> = regions
        .members()
        .into_iter()
        .filter(|c| c.len() >= MIN_BLOB)
        .map(|c| blob_of(obs, &c))
        .collect();
    blobs.sort_by_key(|b| std::cmp::Reverse(b.pixels));
    let edge_distance = edge_stage(&inputs(&figure))?.distance;
    Ok(Evidence {
        edge_distance,
        support_height,
        ground,
        support,
        ground_colour,
        background_colours,
        colour_llr,
        figure,
        blobs,
    })
}

/// Figure pixels: a return above the support whose foot on the support lies in its
/// region (so the wall behind the table is not figure), a hole in the depth inside the
/// region, or a colour clearly unlike the support's inside it.
fn figure_mask(
    obs: &Observation,
    support_height: Option<f32>,
    ground: &[bool],
    support: &[bool],
    colour_llr: &[f32],
) -> Vec<bool> {
    let (w, h) = (obs.width, obs.height);
    let on_support = |p: Vec3| {
        obs.project(p).is_some_and(|q| {
            let (u, v) = (q.x.round(), q.y.round());
            u >= 0.0
                && v >= 0.0
                && (u as usize) < w
                && (v as usize) < h
                && support[v as usize * w + u as usize]
        })
    };
    (0..w * h)
        .map(|i| {
            if ground[i] {
                return false;
            }
            let by_colour = support[i] && colour_llr[i] >= 0.75 * COLOUR_LLR_CLAMP;
            match (&obs.depth, support_height) {
                (Some(depth), Some(y0)) => {
                    let z = depth[i];
                    if z <= 0.0 {
                        return support[i];
                    }
                    let p = obs.world_point(i, z);
                    let above = p.y > y0 + 0.015 && on_support(Vec3::new(p.x, y0, p.z));
                    above || (by_colour && p.y > y0 - 0.01)
                }
                _ => by_colour,
            }
        })
        .collect()
}

/// Colour models of the large uniform regions among `pixels` (more than 6 % of the
/// `total` image each, at most three): the most populated colour cell's pixels give a
/// model, the pixels it explains are removed, and so on. Regions like `skip` (the
/// support's) are left out.
fn uniform_regions(
    blurred: &[Vec3],
    pixels: &[usize],
    total: usize,
    skip: Option<ColourModel>,
) -> Vec<ColourModel> {
    const LEVELS: f32 = 8.0;
    let cell = |c: Vec3| {
        let q = (c * LEVELS)
            .floor()
            .clamp(Vec3::ZERO, Vec3::splat(LEVELS - 1.0));
        (q.x as i32, q.y as i32, q.z as i32)
    };
    let mut left: Vec<usize> = pixels.to_vec();
    let mut out = Vec::new();
    while out.len() < 3 {
        let mut hist = std::collections::HashMap::<(i32, i32, i32), usize>::new();
        for &i in &left {
            *hist.entry(cell(blurred[i])).or_default() += 1;
        }
        let Some((&top, _)) = hist.iter().max_by_key(|(k, v)| (**v, **k)) else {
            break;
        };
        let near = |c: Vec3| {
            let k = cell(c);
            (k.0 - top.0).abs() <= 1 && (k.1 - top.1).abs() <= 1 && (k.2 - top.2).abs() <= 1
        };
        let members: Vec<Vec3> = left
            .iter()
            .map(|&i| blurred[i])
            .filter(|&c| near(c))
            .collect();
        let Some(model) = ColourModel::fit(&members) else {
            break;
        };
        let explained: Vec<usize> = left
            .iter()
            .copied()
            .filter(|&i| model.distance2(blurred[i]) < 9.0)
            .collect();
        if explained.len() * 100 < 6 * total {
            break;
        }
        left.retain(|&i| model.distance2(blurred[i]) >= 9.0);
        if skip.is_none_or(|g| g.distance2(model.mean) > 9.0) {
            out.push(model);
        }
    }
    out
}

fn blob_of(obs: &Observation, pixels: &[usize]) -> Blob {
    let w = obs.width;
    let centroid = pixels
        .iter()
        .map(|&i| Vec2::new((i % w) as f32, (i / w) as f32))
        .sum::<Vec2>()
        / pixels.len() as f32;
    let max_v = pixels.iter().map(|&i| i / w).max().unwrap_or(0);
    let low: Vec<f32> = pixels
        .iter()
        .filter(|&&i| i / w + 2 >= max_v)
        .map(|&i| (i % w) as f32)
        .collect();
    let bottom = Vec2::new(
        low.iter().sum::<f32>() / low.len().max(1) as f32,
        max_v as f32,
    );
    let (mut depths, mut holes) = (Vec::new(), 0usize);
    if let Some(d) = &obs.depth {
        for &i in pixels {
            if d[i] > 0.0 {
                depths.push(d[i]);
            } else {
                holes += 1;
            }
        }
    }
    depths.sort_by(f32::total_cmp);
    Blob {
        pixels: pixels.len(),
        centroid,
        bottom,
        depth: (depths.len() >= 5).then(|| depths[depths.len() / 2]),
        no_return: holes as f32 / pixels.len() as f32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_contains_its_square_and_not_beyond() {
        let pts = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(10.0, 0.0),
            Vec2::new(10.0, 10.0),
            Vec2::new(0.0, 10.0),
            Vec2::new(5.0, 5.0),
        ];
        let hull = convex_hull(pts);
        assert_eq!(hull.len(), 4);
        assert!(inside_hull(&hull, Vec2::new(5.0, 9.0)));
        assert!(inside_hull(&hull, Vec2::new(0.0, 0.0)));
        assert!(!inside_hull(&hull, Vec2::new(11.0, 5.0)));
        assert!(!inside_hull(&hull, Vec2::new(5.0, -2.0)));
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
    fn components_split_by_connectivity() {
        // Two diagonal pixels: one 8-connected component, two 4-connected ones.
        let mask = vec![true, false, false, true];
        assert_eq!(components(&mask, 2, true).len(), 1);
        assert_eq!(components(&mask, 2, false).len(), 2);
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
