//! The observation's Gestalt edges (`shaders/edges.wgsl`) and their distance map, the
//! evidence an object's outline is scored against: the blurred colour's gradient thinned
//! to its ridge and kept where it is sure or continues a sure edge (good continuation:
//! a faint stretch of a glass outline between two clear ones stays), joined by depth
//! steps and the figure's outline; then the distance of every pixel to the nearest
//! edge by jump flooding. [`edges_on_gpu`] runs the kernels in one submission;
//! the functions named after the kernels are their CPU twins, and
//! [`exact_edge_distance`] the exact transform jump flooding approximates.

use super::PerceptionError;
use super::kernels::{EDGE_ENTRY_POINTS, PerceptionKernels};
use super::layout::GpuEdgeParams;
use crate::render::GpuContext;
use crate::render::bind::read_buffer;
use crate::render::geometry::bind;
use glam::{Vec2, Vec3};
use wgpu::util::DeviceExt;

/// Not an edge.
pub const EDGE_NONE: u32 = 0;
/// A faint ridge: an edge only where it continues a sure one.
pub const EDGE_WEAK: u32 = 1;
/// An edge.
pub const EDGE_SURE: u32 = 2;
/// Hysteresis passes: a faint stretch is kept up to this many pixels from a sure edge.
pub const HYSTERESIS_PASSES: usize = 16;
/// Jump flooding's steps: from 8 (edges up to 15 pixels away are found, beyond the cap
/// of 8), with one extra pass of 1 that mends most of the method's rare misses.
pub const JUMPS: [u32; 5] = [8, 4, 2, 1, 1];
/// tan(67.5 degrees): the bounds of the four directions across an edge.
const TAN_67_5: f32 = 2.414_213_5;

/// What the edge kernels read of one observation.
#[derive(Clone, Copy, Debug)]
pub struct EdgeInputs<'a> {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// The blurred colour, row-major.
    pub blurred: &'a [Vec3],
    /// The figure's pixels.
    pub figure: &'a [bool],
    /// Camera z, metres (0: no return), or None without a depth image.
    pub depth: Option<&'a [f32]>,
    /// Colour gradient of a sure edge; half of it is a faint one.
    pub high: f32,
    /// A depth step between neighbours that is an edge, metres.
    pub depth_step: f32,
    /// Distances are cut here, pixels.
    pub cap: f32,
}

/// The edge kernels' results.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeMaps {
    /// [`EDGE_NONE`] or [`EDGE_SURE`] per pixel, after hysteresis (faint ridges that
    /// continue no sure edge are dropped).
    pub states: Vec<u32>,
    /// Distance to the nearest edge, pixels, at most the cap.
    pub distance: Vec<f32>,
}

/// Sobel gradient of the blurred colour's strongest channel (0 on the border).
pub fn colour_gradient(blurred: &[Vec3], width: usize, height: usize) -> Vec<Vec2> {
    let mut out = vec![Vec2::ZERO; width * height];
    for y in 1..height.saturating_sub(1) {
        for x in 1..width.saturating_sub(1) {
            let at = |dx: isize, dy: isize| {
                blurred[(y as isize + dy) as usize * width + (x as isize + dx) as usize]
            };
            let gx = (at(1, -1) + at(1, 0) * 2.0 + at(1, 1))
                - (at(-1, -1) + at(-1, 0) * 2.0 + at(-1, 1));
            let gy = (at(-1, 1) + at(0, 1) * 2.0 + at(1, 1))
                - (at(-1, -1) + at(0, -1) * 2.0 + at(1, -1));
            let m = gx * gx + gy * gy;
            let mut g = Vec2::new(gx.x, gy.x);
            let mut best = m.x;
            if m.y > best {
                g = Vec2::new(gx.y, gy.y);
                best = m.y;
            }
            if m.z > best {
                g = Vec2::new(gx.z, gy.z);
            }
            out[y * width + x] = g;
        }
    }
    out
}

fn magnitude(g: Vec2) -> f32 {
    (g.x * g.x + g.y * g.y).sqrt()
}

/// The neighbour offset across an edge of gradient `g`: its direction rounded to 0,
/// 45, 90 or 135 degrees.
pub fn across(g: Vec2) -> (isize, isize) {
    let (ax, ay) = (g.x.abs(), g.y.abs());
    if ay > TAN_67_5 * ax {
        (0, 1)
    } else if ax > TAN_67_5 * ay {
        (1, 0)
    } else if g.x * g.y > 0.0 {
        (1, 1)
    } else {
        (1, -1)
    }
}

/// Per pixel: sure (a depth step or a change of figure to the right or lower neighbour,
/// or a gradient ridge above `high`), weak (a ridge above `high / 2`) or none.
pub fn classify_edges(inp: &EdgeInputs, gradient: &[Vec2]) -> Vec<u32> {
    let (w, h) = (inp.width, inp.height);
    let mag = |x: isize, y: isize| {
        if x < 0 || y < 0 || x as usize >= w || y as usize >= h {
            0.0
        } else {
            magnitude(gradient[y as usize * w + x as usize])
        }
    };
    (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let neighbours = [(x + 1 < w).then(|| i + 1), (y + 1 < h).then(|| i + w)];
            let step = neighbours.iter().flatten().any(|&j| {
                inp.figure[j] != inp.figure[i]
                    || inp.depth.is_some_and(|d| {
                        d[i] > 0.0 && d[j] > 0.0 && (d[i] - d[j]).abs() > inp.depth_step
                    })
            });
            let m = magnitude(gradient[i]);
            let (dx, dy) = across(gradient[i]);
            let (xi, yi) = (x as isize, y as isize);
            let ridge = m > 0.0 && m >= mag(xi + dx, yi + dy) && m > mag(xi - dx, yi - dy);
            if step || (ridge && m > inp.high) {
                EDGE_SURE
            } else if ridge && m > 0.5 * inp.high {
                EDGE_WEAK
            } else {
                EDGE_NONE
            }
        })
        .collect()
}

/// One pass of hysteresis: a weak pixel with a sure 8-neighbour becomes sure.
pub fn grow_edges(states: &[u32], width: usize) -> Vec<u32> {
    let h = states.len() / width.max(1);
    (0..states.len())
        .map(|i| {
            let (x, y) = ((i % width) as isize, (i / width) as isize);
            let s = states[i];
            let sure_near = (-1..=1).any(|dy| {
                (-1..=1).any(|dx| {
                    let (nx, ny) = (x + dx, y + dy);
                    nx >= 0
                        && ny >= 0
                        && (nx as usize) < width
                        && (ny as usize) < h
                        && states[ny as usize * width + nx as usize] == EDGE_SURE
                })
            });
            if s == EDGE_WEAK && sure_near {
                EDGE_SURE
            } else {
                s
            }
        })
        .collect()
}

/// Euclidean distance (pixels, at most `cap`) from every pixel to the nearest sure
/// edge pixel, by search: the exact answer jump flooding approximates.
pub fn exact_edge_distance(states: &[u32], width: usize, cap: f32) -> Vec<f32> {
    let h = states.len() / width.max(1);
    let r = cap.ceil() as isize;
    (0..states.len())
        .map(|i| {
            let (x, y) = ((i % width) as isize, (i / width) as isize);
            let mut best = cap * cap;
            for ny in (y - r).max(0)..=(y + r).min(h as isize - 1) {
                for nx in (x - r).max(0)..=(x + r).min(width as isize - 1) {
                    if states[ny as usize * width + nx as usize] == EDGE_SURE {
                        best = best.min(((nx - x).pow(2) + (ny - y).pow(2)) as f32);
                    }
                }
            }
            best.sqrt().min(cap)
        })
        .collect()
}

/// The whole edge stage on the CPU: the reference [`edges_on_gpu`] is tested against.
pub fn edges_on_cpu(inp: &EdgeInputs) -> EdgeMaps {
    let gradient = colour_gradient(inp.blurred, inp.width, inp.height);
    let mut states = classify_edges(inp, &gradient);
    for _ in 0..HYSTERESIS_PASSES {
        states = grow_edges(&states, inp.width);
    }
    let states = sure_only(states);
    let distance = exact_edge_distance(&states, inp.width, inp.cap);
    EdgeMaps { states, distance }
}

fn storage(
    gpu: &GpuContext,
    label: &str,
    contents: &[u8],
    extra: wgpu::BufferUsages,
) -> wgpu::Buffer {
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents,
            usage: wgpu::BufferUsages::STORAGE | extra,
        })
}

/// Jump flooding packs a pixel's coordinates into 16 bits each, and the colour must fit
/// one storage binding.
pub(super) fn check_edge_image(
    gpu: &GpuContext,
    w: usize,
    h: usize,
) -> Result<(), PerceptionError> {
    if w == 0 || h == 0 || w > 0xffff || h > 0xffff {
        return Err(PerceptionError::Input(format!(
            "the edge kernels take images of 1 to 65535 pixels a side, not {w} x {h}"
        )));
    }
    let bytes = (w * h) as u64 * 16;
    let limit = gpu.device.limits().max_storage_buffer_binding_size;
    if bytes > limit {
        return Err(PerceptionError::Input(format!(
            "a {w} x {h} image needs {} MiB for its colour; the device binds at most {} MiB",
            bytes >> 20,
            limit >> 20
        )));
    }
    Ok(())
}

/// The edge kernels' storage: inputs, the gradient, two ping-pong buffers (`a`, `b`)
/// and the distance map.
pub(super) struct EdgeBuffers {
    colour: wgpu::Buffer,
    depth: wgpu::Buffer,
    gradient: wgpu::Buffer,
    pub(super) a: wgpu::Buffer,
    pub(super) b: wgpu::Buffer,
    distance: wgpu::Buffer,
}

impl EdgeBuffers {
    pub(super) fn upload(gpu: &GpuContext, inp: &EdgeInputs) -> EdgeBuffers {
        use wgpu::BufferUsages as U;
        let n = inp.width * inp.height;
        let colour: Vec<[f32; 4]> = (0..n)
            .map(|i| {
                let c = inp.blurred[i];
                [c.x, c.y, c.z, inp.figure[i] as u32 as f32]
            })
            .collect();
        let depth: Vec<f32> = inp.depth.map_or_else(|| vec![0.0; n], |d| d.to_vec());
        let zeros = vec![0u32; n];
        let zeroed = |label: &str, words: usize, extra: U| {
            storage(
                gpu,
                label,
                bytemuck::cast_slice(&zeros.repeat(words)),
                extra,
            )
        };
        EdgeBuffers {
            colour: storage(
                gpu,
                "edge colour",
                bytemuck::cast_slice(&colour),
                U::empty(),
            ),
            depth: storage(gpu, "edge depth", bytemuck::cast_slice(&depth), U::empty()),
            gradient: zeroed("edge gradient", 2, U::empty()),
            a: zeroed("edge ping", 1, U::COPY_SRC | U::COPY_DST),
            b: zeroed("edge pong", 1, U::COPY_SRC),
            distance: zeroed("edge distance", 1, U::COPY_SRC),
        }
    }

    /// A pass's bind group: it reads `a` and writes `b` (`a_to_b`), or the other way.
    pub(super) fn group(
        &self,
        gpu: &GpuContext,
        layout: &wgpu::BindGroupLayout,
        params: &wgpu::Buffer,
        a_to_b: bool,
    ) -> wgpu::BindGroup {
        let (src, dst) = if a_to_b {
            (&self.a, &self.b)
        } else {
            (&self.b, &self.a)
        };
        bind(
            gpu,
            layout,
            "edges",
            &[
                (0, params),
                (25, &self.colour),
                (26, &self.depth),
                (27, &self.gradient),
                (28, src),
                (29, dst),
                (30, &self.distance),
            ],
        )
    }
}

pub(super) fn edge_params(
    gpu: &GpuContext,
    inp: &EdgeInputs,
    jump: u32,
    by_similarity: bool,
) -> wgpu::Buffer {
    let p = GpuEdgeParams {
        width: inp.width as u32,
        height: inp.height as u32,
        jump,
        by_similarity: by_similarity as u32,
        high: inp.high,
        low: 0.5 * inp.high,
        depth_step: inp.depth_step,
        cap: inp.cap,
    };
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("edge params"),
            contents: bytemuck::bytes_of(&p),
            usage: wgpu::BufferUsages::UNIFORM,
        })
}

/// One compute pass of `steps` (kernel name, bind group), each over the whole image.
pub(super) fn record_passes(
    encoder: &mut wgpu::CommandEncoder,
    kernels: &PerceptionKernels,
    steps: &[(&str, &wgpu::BindGroup)],
    (width, height): (usize, usize),
) {
    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: Some("edges"),
        timestamp_writes: None,
    });
    for (name, g) in steps {
        let k = EDGE_ENTRY_POINTS
            .iter()
            .position(|e| e == name)
            .expect("an edge kernel");
        pass.set_pipeline(&kernels.edges.0[k]);
        pass.set_bind_group(0, *g, &[]);
        pass.dispatch_workgroups((width as u32).div_ceil(8), (height as u32).div_ceil(8), 1);
    }
}

/// Sure edges only: faint ridges that continued no sure edge are dropped.
fn sure_only(states: impl IntoIterator<Item = u32>) -> Vec<u32> {
    states
        .into_iter()
        .map(|s| if s == EDGE_SURE { s } else { EDGE_NONE })
        .collect()
}

/// Runs the edge kernels on the observation `inp` in one submission and reads back the
/// sure edges and their distance map.
pub fn edges_on_gpu(
    gpu: &GpuContext,
    kernels: &PerceptionKernels,
    inp: &EdgeInputs,
) -> Result<EdgeMaps, PerceptionError> {
    let size = (inp.width, inp.height);
    check_edge_image(gpu, size.0, size.1)?;
    let n = size.0 * size.1;
    let bufs = EdgeBuffers::upload(gpu, inp);
    let layout = &kernels.edges.1;
    let readback = |label: &str| {
        gpu.buffer(
            label,
            n as u64 * 4,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        )
    };
    let (states_out, distance_out) = (
        readback("edge states readback"),
        readback("edge distance readback"),
    );
    let fixed = edge_params(gpu, inp, 1, false);
    let (ab, ba) = (
        bufs.group(gpu, layout, &fixed, true),
        bufs.group(gpu, layout, &fixed, false),
    );
    let mut encoder = gpu.device.create_command_encoder(&Default::default());
    // Gradient and classes into b; hysteresis back and forth, an even number of passes,
    // so the sure edges end in b.
    let mut steps: Vec<(&str, &wgpu::BindGroup)> =
        vec![("colour_gradient", &ab), ("classify_edges", &ab)];
    for p in 0..HYSTERESIS_PASSES.next_multiple_of(2) {
        steps.push(("grow_edges", if p % 2 == 0 { &ba } else { &ab }));
    }
    record_passes(&mut encoder, kernels, &steps, size);
    encoder.copy_buffer_to_buffer(&bufs.b, 0, &states_out, 0, n as u64 * 4);
    // Seeds into a, then each jump flips; the last result is read by the distance.
    let jump_params: Vec<wgpu::Buffer> = JUMPS
        .iter()
        .map(|&j| edge_params(gpu, inp, j, false))
        .collect();
    let jump_groups: Vec<wgpu::BindGroup> = jump_params
        .iter()
        .enumerate()
        .map(|(k, p)| bufs.group(gpu, layout, p, k % 2 == 0))
        .collect();
    let mut steps: Vec<(&str, &wgpu::BindGroup)> = vec![("seed_edges", &ba)];
    steps.extend(jump_groups.iter().map(|g| ("jump_flood", g)));
    steps.push((
        "distance_to_edge",
        if JUMPS.len() % 2 == 1 { &ba } else { &ab },
    ));
    record_passes(&mut encoder, kernels, &steps, size);
    encoder.copy_buffer_to_buffer(&bufs.distance, 0, &distance_out, 0, n as u64 * 4);
    gpu.queue.submit([encoder.finish()]);
    let states: Vec<u32> = read_buffer(gpu, &states_out)?;
    let distance: Vec<f32> = read_buffer(gpu, &distance_out)?;
    Ok(EdgeMaps {
        states: sure_only(states.into_iter().take(n)),
        distance: distance.into_iter().take(n).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No depth, no figure, a sure edge from a gradient of 0.5.
    fn colour_only<'a>(
        width: usize,
        height: usize,
        blurred: &'a [Vec3],
        figure: &'a [bool],
    ) -> EdgeInputs<'a> {
        EdgeInputs {
            width,
            height,
            blurred,
            figure,
            depth: None,
            high: 0.5,
            depth_step: 0.02,
            cap: 8.0,
        }
    }

    #[test]
    fn a_step_is_thinned_to_a_one_pixel_ridge() {
        // A vertical colour step between columns 7 and 8: Sobel gives both columns the
        // same magnitude; the ridge keeps the left one.
        let (w, h) = (16, 12);
        let blurred: Vec<Vec3> = (0..w * h)
            .map(|i| Vec3::splat(if i % w >= 8 { 0.5 } else { 0.0 }))
            .collect();
        let figure = vec![false; w * h];
        let inp = colour_only(w, h, &blurred, &figure);
        let g = colour_gradient(&blurred, w, h);
        assert_eq!(g[3 * w + 7], g[3 * w + 8]);
        let classes = classify_edges(&inp, &g);
        for y in 0..h {
            let row: Vec<usize> = (0..w)
                .filter(|&x| classes[y * w + x] != EDGE_NONE)
                .collect();
            let expected = if y == 0 || y == h - 1 {
                vec![]
            } else {
                vec![7]
            };
            assert_eq!(row, expected, "row {y}");
        }
        let maps = edges_on_cpu(&inp);
        assert_eq!(maps.distance[3 * w + 7], 0.0);
        assert_eq!(maps.distance[3 * w + 10], 3.0);
        assert_eq!(maps.distance[3 * w + 15], 8.0);
    }

    #[test]
    fn hysteresis_keeps_a_faint_stretch_that_continues_a_sure_edge() {
        let row = [
            EDGE_SURE, EDGE_WEAK, EDGE_WEAK, EDGE_WEAK, EDGE_NONE, EDGE_WEAK, EDGE_WEAK,
        ];
        let mut s = row.to_vec();
        s = grow_edges(&s, row.len());
        assert_eq!(&s[..3], &[EDGE_SURE, EDGE_SURE, EDGE_WEAK]);
        for _ in 0..3 {
            s = grow_edges(&s, row.len());
        }
        assert_eq!(
            s,
            vec![
                EDGE_SURE, EDGE_SURE, EDGE_SURE, EDGE_SURE, EDGE_NONE, EDGE_WEAK, EDGE_WEAK
            ]
        );
    }

    #[test]
    fn a_faint_ridge_alone_is_not_an_edge() {
        let (w, h) = (16, 12);
        let blurred: Vec<Vec3> = (0..w * h)
            .map(|i| Vec3::splat(if i % w >= 8 { 0.07 } else { 0.0 }))
            .collect();
        let figure = vec![false; w * h];
        let inp = colour_only(w, h, &blurred, &figure);
        let maps = edges_on_cpu(&inp);
        assert!(maps.states.iter().all(|&s| s == EDGE_NONE));
        assert!(maps.distance.iter().all(|&d| d == 8.0));
    }

    #[test]
    fn the_exact_distance_is_euclidean_and_capped() {
        let mut s = vec![EDGE_NONE; 81];
        s[40] = EDGE_SURE;
        let d = exact_edge_distance(&s, 9, 3.0);
        assert_eq!(d[40], 0.0);
        assert_eq!(d[41], 1.0);
        assert!((d[50] - 2f32.sqrt()).abs() < 1e-6);
        assert_eq!(d[44], 3.0);
    }
}
