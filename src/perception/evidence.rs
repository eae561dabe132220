//! What an observation says before any hypothesis is tried: the support surface the
//! narrative's objects rest on (its height from depth, its image region from depth or
//! colour), how unlike that surface each pixel's colour is (figure against ground), and
//! the blobs of figure where objects may stand.
//!
//! Frames: the renderer's world (metres, +Y up; see `bop_frames`), pixel (u, v) with its
//! centre at BOP's integer coordinates.

use super::PerceptionError;
use super::appearance::ChromaDensity;
use super::edges::{EdgeInputs, EdgeMaps, colour_gradient, edges_on_cpu, edges_on_gpu};
use super::observation::Observation;
use super::regions::largest_component;
use super::regions::{Regions, regions_on_cpu, regions_on_gpu};
use super::sensor::DepthSensor;
use super::support_colours::{ColourModel, SupportColours, peel_modes};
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
    /// The support's colours.
    pub ground_colour: Option<SupportColours>,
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
    /// The observed colour, blurred as the colour tests see it.
    pub blurred: Vec<Vec3>,
    /// The density of the image's chromaticities: what a pixel looks like at large, the
    /// reference an object's appearance is weighed against.
    pub image_chroma: Option<ChromaDensity>,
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
            // its colours are the middle third's.
            let centre: Vec<bool> = (0..n)
                .map(|i| {
                    (h / 3..2 * h / 3).contains(&(i / w)) && (w / 3..2 * w / 3).contains(&(i % w))
                })
                .collect();
            if let Some(model) = SupportColours::fit(blurred, &centre, w) {
                for i in 0..n {
                    ground[i] = model.explains(blurred[i]);
                }
                // A patch of one of a textured support's colours wider than its
                // squares is no part of it.
                if let Some(breaks) = model.texture_breaks(blurred, &ground, w) {
                    for i in 0..n {
                        ground[i] &= !breaks[i];
                    }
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
    let ground_colour = SupportColours::fit(&blurred, &ground, w);
    let support = support_region(&ground, w, h);
    let not_ground: Vec<usize> = (0..n).filter(|&i| !ground[i]).collect();
    let background_colours = uniform_regions(&blurred, &not_ground, n, ground_colour.as_ref());
    let breaks = ground_colour
        .as_ref()
        .and_then(|g| g.texture_breaks(&blurred, &support, w));
    let colour_llr = colour_evidence(
        &blurred,
        &support,
        ground_colour.as_ref(),
        &background_colours,
        breaks.as_deref(),
    );
    let seen_figure = figure_mask(obs, support_height, &ground, &support, &colour_llr);
    let edge_colours = untextured(&blurred, &ground, ground_colour.as_ref(), breaks.as_deref());
    let high = edge_threshold(&colour_gradient(&edge_colours, w, h), &ground);
    let inputs = |figure| EdgeInputs {
        width: w,
        height: h,
        blurred: &edge_colours,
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
        image_chroma: ChromaDensity::of(blurred.iter().copied()),
        blurred,
    })
}

/// The colours the edges are found in: on a textured support, its pixels in its
/// commonest colour, since the edges between its squares are the support's texture, not
/// an object's outline (the figure's outline stays an edge); otherwise `blurred`.
fn untextured(
    blurred: &[Vec3],
    ground: &[bool],
    support: Option<&SupportColours>,
    breaks: Option<&[bool]>,
) -> Vec<Vec3> {
    match (support.filter(|s| s.is_textured()), breaks) {
        (Some(s), Some(breaks)) => {
            let flat = s.dominant().mean;
            (0..blurred.len())
                .map(|i| {
                    if ground[i] && !breaks[i] {
                        flat
                    } else {
                        blurred[i]
                    }
                })
                .collect()
        }
        _ => blurred.to_vec(),
    }
}

/// log p(colour | some object) - log p(colour | what is behind it) per pixel. Inside
/// the support's region only the support can be behind an object; outside it any large
/// region (a wall, the floor) may be, and an object there that looks like one of them
/// is weak evidence against it. Where a textured support's texture breaks off, the
/// support cannot show what is seen: as strong as a colour unlike it.
fn colour_evidence(
    blurred: &[Vec3],
    support: &[bool],
    ground_colour: Option<&SupportColours>,
    background_colours: &[ColourModel],
    breaks: Option<&[bool]>,
) -> Vec<f32> {
    (0..blurred.len())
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
            let llr = match best {
                Some(b) if support[i] => (-b).clamp(-COLOUR_LLR_CLAMP, COLOUR_LLR_CLAMP),
                Some(b) => (-b).clamp(-1.0, COLOUR_LLR_CLAMP),
                None => 0.0,
            };
            if breaks.is_some_and(|b| b[i]) {
                COLOUR_LLR_CLAMP
            } else {
                llr
            }
        })
        .collect()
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
/// `total` image each, at most three), as [`peel_modes`]. Regions of the support's
/// colours (`skip`) are left out.
fn uniform_regions(
    blurred: &[Vec3],
    pixels: &[usize],
    total: usize,
    skip: Option<&SupportColours>,
) -> Vec<ColourModel> {
    let colours: Vec<Vec3> = pixels.iter().map(|&i| blurred[i]).collect();
    peel_modes(&colours, (6 * total).div_ceil(100), 8)
        .into_iter()
        .map(|(_, m)| m)
        .filter(|m| skip.is_none_or(|g| !g.explains(m.mean)))
        .take(3)
        .collect()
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
}
