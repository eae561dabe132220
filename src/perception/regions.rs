//! The observation's Gestalt grouping (`shaders/regions.wgsl`), run once per image
//! between the per-pixel figure test and the edges: closure (a hole in the figure, a
//! part of the ground it encloses smaller than [`MAX_HOLE`] pixels, is figure: where
//! glass shows the support through it, or a highlight matches the support's colour; a
//! gap open to the ground between two objects stays ground), then the closed figure's
//! connected parts and its regions by proximity and similarity (8-neighbours of like
//! colour and depth), each labelled by its smallest pixel index, and figure-ground per
//! part (a part stands out when it is large enough to be an object, not noise).
//! [`regions_on_gpu`] runs the labelling kernels; [`region_labels`] is their CPU twin,
//! which gives the same bits, and [`close_figure`] the closure both share.

use super::PerceptionError;
use super::edges::{EdgeBuffers, EdgeInputs, check_edge_image, edge_params, record_passes};
use crate::perception::kernels::PerceptionKernels;
use crate::render::GpuContext;
use crate::render::bind::read_buffer;

/// Not in any region (not figure).
pub const NO_REGION: u32 = u32::MAX;

/// Join passes per submission; the labels are read back after each until they hold
/// still (an even number, so each submission ends in the same buffer). On the dataset's
/// images most labellings hold still within 8 passes and the slowest within about 30, so
/// short submissions waste fewer passes on the last, confirming one (4 against 16: about
/// 0.6x the time here).
const JOIN_PASSES: usize = 4;

/// The largest hole closure fills, pixels: a part of the ground smaller than the
/// smallest figure blob is noise in the figure, as a smaller figure part is noise on
/// the ground.
pub const MAX_HOLE: usize = 30;

/// The grouping's results.
#[derive(Clone, Debug, PartialEq)]
pub struct Regions {
    /// The figure after closure.
    pub closed: Vec<bool>,
    /// Per pixel, the smallest pixel index of its connected part of the closed figure
    /// (proximity alone), or [`NO_REGION`].
    pub objects: Vec<u32>,
    /// Per pixel, the smallest pixel index of its region (proximity and similarity), or
    /// [`NO_REGION`].
    pub labels: Vec<u32>,
}

/// The pixels of each label, each in ascending order, ordered by their smallest pixel.
pub fn members(labels: &[u32]) -> Vec<Vec<usize>> {
    let mut slot = std::collections::HashMap::new();
    let mut out: Vec<Vec<usize>> = Vec::new();
    for (i, &l) in labels.iter().enumerate() {
        if l != NO_REGION {
            let k = *slot.entry(l).or_insert_with(|| {
                out.push(Vec::new());
                out.len() - 1
            });
            out[k].push(i);
        }
    }
    out
}

impl Regions {
    /// The regions (proximity and similarity), as [`members`].
    pub fn members(&self) -> Vec<Vec<usize>> {
        members(&self.labels)
    }

    /// Figure-ground: the closed figure's connected parts of at least `min_pixels`
    /// pixels stand out from the ground (smaller ones are noise on it, not objects;
    /// a small region of an object, a highlight or a rim, stands out with it).
    pub fn standing_out(&self, min_pixels: usize) -> Vec<bool> {
        let mut out = vec![false; self.objects.len()];
        for r in members(&self.objects)
            .into_iter()
            .filter(|r| r.len() >= min_pixels)
        {
            for i in r {
                out[i] = true;
            }
        }
        out
    }
}

fn neighbours(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (x, y) = ((i % w) as isize, (i / w) as isize);
    (0..9).filter_map(move |k| {
        let (nx, ny) = (x + k % 3 - 1, y + k / 3 - 1);
        (nx >= 0 && ny >= 0 && (nx as usize) < w && (ny as usize) < h)
            .then(|| ny as usize * w + nx as usize)
    })
}

/// Closure of the figure from the labels of its ground's parts (by proximity, as
/// [`region_labels`] gives them for the complement): the parts of fewer than
/// [`MAX_HOLE`] pixels that touch no image border (so the figure encloses them) join
/// the figure.
pub fn close_figure(figure: &[bool], ground_parts: &[u32], w: usize, h: usize) -> Vec<bool> {
    let mut size = std::collections::HashMap::<u32, (usize, bool)>::new();
    for (i, &l) in ground_parts.iter().enumerate() {
        if l != NO_REGION {
            let (x, y) = (i % w, i / w);
            let e = size.entry(l).or_default();
            e.0 += 1;
            e.1 |= x == 0 || y == 0 || x + 1 == w || y + 1 == h;
        }
    }
    (0..w * h)
        .map(|i| {
            figure[i]
                || size
                    .get(&ground_parts[i])
                    .is_some_and(|&(n, border)| n < MAX_HOLE && !border)
        })
        .collect()
}

/// Whether neighbours `i` and `j` are alike (`shaders/regions.wgsl`, `alike`, with
/// `by_similarity` 1): colour
/// within a quarter of the faint-edge gradient per channel, depth within the depth
/// step where both return one.
pub fn alike(inp: &EdgeInputs, i: usize, j: usize) -> bool {
    let c = (inp.blurred[i] - inp.blurred[j]).abs();
    let tolerance = 0.25 * (0.5 * inp.high);
    let depth_apart = inp
        .depth
        .is_some_and(|d| d[i] > 0.0 && d[j] > 0.0 && (d[i] - d[j]).abs() > inp.depth_step);
    c.max_element() <= tolerance && !depth_apart
}

/// The regions of the `closed` figure, by search: each pixel labelled with the
/// smallest index of the pixels it reaches through 8-neighbours (alike ones only when
/// `by_similarity`).
pub fn region_labels(inp: &EdgeInputs, closed: &[bool], by_similarity: bool) -> Vec<u32> {
    let (w, h) = (inp.width, inp.height);
    let mut labels = vec![NO_REGION; w * h];
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !closed[start] || labels[start] != NO_REGION {
            continue;
        }
        labels[start] = start as u32;
        stack.push(start);
        while let Some(i) = stack.pop() {
            for j in neighbours(i, w, h) {
                if closed[j] && labels[j] == NO_REGION && (!by_similarity || alike(inp, i, j)) {
                    labels[j] = start as u32;
                    stack.push(j);
                }
            }
        }
    }
    labels
}

/// The grouping on the CPU: the reference [`regions_on_gpu`] is tested against.
pub fn regions_on_cpu(inp: &EdgeInputs) -> Regions {
    let (w, h) = (inp.width, inp.height);
    let ground: Vec<bool> = inp.figure.iter().map(|f| !f).collect();
    let closed = close_figure(inp.figure, &region_labels(inp, &ground, false), w, h);
    Regions {
        objects: region_labels(inp, &closed, false),
        labels: region_labels(inp, &closed, true),
        closed,
    }
}

/// Runs the grouping kernels on `inp` (its figure is the per-pixel test's): the ground's
/// parts, closed on the host ([`close_figure`]), then the closed figure's parts and its
/// regions; each labelling seeds in a first submission, then runs join passes in
/// submissions of 4 until the labels hold still.
pub fn regions_on_gpu(
    gpu: &GpuContext,
    kernels: &PerceptionKernels,
    inp: &EdgeInputs,
) -> Result<Regions, PerceptionError> {
    let size = (inp.width, inp.height);
    check_edge_image(gpu, size.0, size.1)?;
    let n = size.0 * size.1;
    let bufs = EdgeBuffers::upload(gpu, inp);
    let layout = &kernels.edges.1;
    let (proximity, similarity) = (
        edge_params(gpu, inp, 1, false),
        edge_params(gpu, inp, 1, true),
    );
    // Seeds go a to b; the joins go b to a and back, so every submission leaves the
    // labels in b.
    let label = |seed: &str, params: &wgpu::Buffer| -> Result<Vec<u32>, PerceptionError> {
        let (ab, ba) = (
            bufs.group(gpu, layout, params, true),
            bufs.group(gpu, layout, params, false),
        );
        let joins: Vec<(&str, &wgpu::BindGroup)> = (0..JOIN_PASSES)
            .map(|p| ("join_regions", if p % 2 == 0 { &ba } else { &ab }))
            .collect();
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        record_passes(&mut encoder, kernels, &[(seed, &ab)], size);
        let out = gpu.buffer(
            "region labels readback",
            n as u64 * 4,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        let mut labels: Option<Vec<u32>> = None;
        loop {
            record_passes(&mut encoder, kernels, &joins, size);
            encoder.copy_buffer_to_buffer(&bufs.b, 0, &out, 0, n as u64 * 4);
            gpu.queue.submit([encoder.finish()]);
            let now: Vec<u32> = read_buffer(gpu, &out)?.into_iter().take(n).collect();
            if labels.as_ref() == Some(&now) {
                return Ok(now);
            }
            labels = Some(now);
            encoder = gpu.device.create_command_encoder(&Default::default());
        }
    };
    let ground = label("seed_ground", &proximity)?;
    let closed = close_figure(inp.figure, &ground, size.0, size.1);
    let closed_words: Vec<u32> = closed.iter().map(|&c| c as u32).collect();
    let seeded = |params: &wgpu::Buffer| {
        gpu.queue
            .write_buffer(&bufs.a, 0, bytemuck::cast_slice(&closed_words));
        label("seed_regions", params)
    };
    let objects = seeded(&proximity)?;
    let labels = seeded(&similarity)?;
    Ok(Regions {
        closed,
        objects,
        labels,
    })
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

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn components_split_by_connectivity() {
        // Two diagonal pixels: one 8-connected component, two 4-connected ones.
        let mask = vec![true, false, false, true];
        assert_eq!(components(&mask, 2, true).len(), 1);
        assert_eq!(components(&mask, 2, false).len(), 2);
    }

    fn inputs<'a>(w: usize, h: usize, blurred: &'a [Vec3], figure: &'a [bool]) -> EdgeInputs<'a> {
        EdgeInputs {
            width: w,
            height: h,
            blurred,
            figure,
            depth: None,
            high: 0.4,
            depth_step: 0.02,
            cap: 8.0,
        }
    }

    #[test]
    fn closure_fills_holes_and_not_gaps_open_to_the_ground() {
        // A 14 x 10 block with a 2 x 2 hole and a 6 x 6 hole (36 pixels: too large),
        // and a notch cut in from its edge (open to the ground).
        let (w, h) = (20, 14);
        let inside = |x: usize, y: usize| (2..16).contains(&x) && (2..12).contains(&y);
        let small = |x: usize, y: usize| (3..5).contains(&x) && (3..5).contains(&y);
        let large = |x: usize, y: usize| (8..14).contains(&x) && (4..10).contains(&y);
        let notch = |x: usize, y: usize| x == 15 && (3..5).contains(&y);
        let figure: Vec<bool> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                inside(x, y) && !small(x, y) && !large(x, y) && !notch(x, y)
            })
            .collect();
        let blurred = vec![Vec3::ZERO; w * h];
        let inp = inputs(w, h, &blurred, &figure);
        let r = regions_on_cpu(&inp);
        for (i, (&closed, &was)) in r.closed.iter().zip(&figure).enumerate() {
            let (x, y) = (i % w, i / w);
            assert_eq!(closed, was || small(x, y), "pixel ({x}, {y})");
        }
        // A small part of the ground cut by the image border is not enclosed.
        let corner: Vec<bool> = (0..w * h).map(|i| i % w >= 2 || i / w >= 2).collect();
        let inp = inputs(w, h, &blurred, &corner);
        assert_eq!(regions_on_cpu(&inp).closed, corner);
    }

    #[test]
    fn regions_split_at_a_colour_step_and_join_across_a_gradual_change() {
        let (w, h) = (12, 6);
        // Columns 0-5 a slow ramp (0.01 per column), 6-11 a different colour.
        let blurred: Vec<Vec3> = (0..w * h)
            .map(|i| {
                let x = i % w;
                if x < 6 {
                    Vec3::splat(0.2 + 0.01 * x as f32)
                } else {
                    Vec3::new(0.8, 0.2, 0.2)
                }
            })
            .collect();
        let figure = vec![true; w * h];
        let inp = inputs(w, h, &blurred, &figure);
        let r = regions_on_cpu(&inp);
        let members = r.members();
        assert_eq!(members.len(), 2);
        assert_eq!(super::members(&r.objects).len(), 1);
        assert_eq!(members[0].len(), 36);
        assert_eq!(r.labels[5 * w + 11], 6);
        // The two regions are one object: it stands out whole or not at all.
        assert_eq!(r.standing_out(73).iter().filter(|&&s| s).count(), 0);
        assert_eq!(r.standing_out(72).iter().filter(|&&s| s).count(), 72);
    }
}
