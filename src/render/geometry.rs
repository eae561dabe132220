//! The geometry-only stage: first hit (depth, instance, normal) of many views, no
//! shading, into typed targets that stay on the GPU (`shaders/render_geometry.wgsl`,
//! layout in `shaders/targets.wgsl`). [`GeometryKernels`] holds every pipeline of the
//! geometry, hypothesis and score kernels, built once per device; [`GeometryBatch`]
//! uploads a set of views once and records their render into the caller's encoder.

use super::RenderError;
use super::batch::{ParticleScene, pack_scenes};
use super::bind::{bind_with_textures, read_buffer};
use super::gpu::GpuContext;
use super::layout::GpuTargetFrame;
use super::mesh_library::{GpuMeshLibrary, TexelTexture};
use super::pipelines::{BACKGROUND_TEXELS, MOVED_TEXELS, TILE_TEXELS, kernel, kernel_with_layout};
pub use super::roi::Roi;
pub use super::shaders::geometry_source;
use super::tile_list::{NO_ENTRY, entry_grid};
use glam::{Vec2, Vec3};
use wgpu::util::DeviceExt;

/// Side of the square pixel tile one workgroup covers (WGSL `TILE`).
pub const TILE: u32 = 8;

/// The dispatch record of `count` images of `roi` starting at image `first`.
pub fn target_frame(
    width: u32,
    height: u32,
    roi: Roi,
    first: u32,
    count: u32,
    moved_count: u32,
    tolerance: f32,
) -> GpuTargetFrame {
    let (rw, rh) = roi.target_size();
    GpuTargetFrame {
        width,
        height,
        roi_x: roi.x,
        roi_y: roi.y,
        roi_width: rw,
        roi_height: rh,
        step: roi.step,
        image_count: count,
        first_image: first,
        moved_count,
        tolerance,
        tiles_x: rw.div_ceil(TILE),
    }
}

/// Workgroups of one tiled dispatch: (tiles per image, images).
pub fn tile_groups(frame: &GpuTargetFrame) -> (u32, u32) {
    let tiles = frame.roi_width.div_ceil(TILE) * frame.roi_height.div_ceil(TILE);
    (tiles, frame.image_count)
}

/// The target pixels of `roi` whose rays may see image points between `lo` and `hi`
/// (image pixels, continuous), as (x0 | y0 << 16, x1 | y1 << 16) with x1 and y1
/// exclusive; a margin of two image pixels on each side covers rounding.
pub fn target_rect(lo: Vec2, hi: Vec2, roi: Roi) -> [u32; 2] {
    let (tw, th) = roi.target_size();
    let (step, half) = (roi.step as f32, (roi.step / 2) as f32);
    let first = |v: f32, o: u32, n: u32| {
        (((v - 2.0 - o as f32 - half) / step).floor().max(0.0) as u32).min(n)
    };
    let end = |v: f32, o: u32, n: u32| {
        (((v + 2.0 - o as f32 - half) / step).ceil().max(-1.0) as i64 + 1).clamp(0, n as i64) as u32
    };
    let (x0, y0) = (first(lo.x, roi.x, tw), first(lo.y, roi.y, th));
    let (x1, y1) = (end(hi.x, roi.x, tw), end(hi.y, roi.y, th));
    [x0 | (y0 << 16), x1 | (y1 << 16)]
}

/// The 8 x 8 tiles of `roi`'s targets that a visible instance of `scene` may cover, as
/// column | row << 16, row by row: those its object box, projected through the scene's
/// camera at `width` x `height`, overlaps; every tile where a box reaches from in front
/// of the camera to within 1 mm of its plane, none for a box wholly behind it.
///
/// Why: render_geometry runs one workgroup per listed tile and the others stay
/// background. A SIMD driver that masks lanes instead of branching (lavapipe) runs a
/// workgroup whose rays all miss through the whole walk, every loop body at least once.
pub fn covered_tiles(
    scene: &ParticleScene,
    mesh_bounds: &[(Vec3, Vec3)],
    (width, height): (u32, u32),
    roi: Roi,
) -> Vec<u32> {
    let (tw, th) = roi.target_size();
    let (cols, rows) = (tw.div_ceil(TILE), th.div_ceil(TILE));
    let mut covered = vec![false; (cols * rows) as usize];
    let k = scene.camera.projection.intrinsics(width, height);
    let camera_from_world = scene.camera.world_from_camera.inverse();
    for (i, inst) in scene.instances.iter().enumerate() {
        if !scene.visible.get(i).copied().unwrap_or(true) {
            continue;
        }
        let Some(&(lo, hi)) = mesh_bounds.get(inst.mesh) else {
            continue;
        };
        let camera_from_object = camera_from_world * inst.world_from_object;
        let corners =
            crate::scene::box_corners(lo, hi).map(|p| camera_from_object.transform_point3(p));
        let rect = if corners.iter().all(|q| q.z <= 0.0) {
            continue;
        } else if corners.iter().any(|q| q.z < 1e-3) {
            [0, tw | (th << 16)]
        } else {
            let (mut plo, mut phi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
            for q in &corners {
                let p = k.pixel(*q);
                plo = plo.min(p);
                phi = phi.max(p);
            }
            target_rect(plo, phi, roi)
        };
        let (x0, y0, x1, y1) = (
            rect[0] & 0xffff,
            rect[0] >> 16,
            rect[1] & 0xffff,
            rect[1] >> 16,
        );
        if x1 <= x0 || y1 <= y0 {
            continue;
        }
        for row in y0 / TILE..y1.div_ceil(TILE) {
            for col in x0 / TILE..x1.div_ceil(TILE) {
                covered[(row * cols + col) as usize] = true;
            }
        }
    }
    (0..rows)
        .flat_map(|row| (0..cols).map(move |col| (col, row)))
        .filter(|&(col, row)| covered[(row * cols + col) as usize])
        .map(|(col, row)| col | (row << 16))
        .collect()
}

/// Every pipeline of the geometry, hypothesis and score kernels, and their layouts.
pub struct GeometryKernels {
    pub(crate) geometry: (wgpu::ComputePipeline, wgpu::BindGroupLayout),
    pub(crate) hypotheses: (wgpu::ComputePipeline, wgpu::BindGroupLayout),
    /// clear_splat, splat_depth, splat_id, compose_splat, over `hypotheses`' layout.
    pub(crate) splat: Vec<wgpu::ComputePipeline>,
    pub(crate) score: (wgpu::ComputePipeline, wgpu::BindGroupLayout),
    pub(crate) finish: wgpu::ComputePipeline,
    /// render_and_score (`shaders/hypothesis_scores.wgsl`) and its layout, where the
    /// device has subgroup operations.
    pub(crate) hypothesis_scores: Option<(wgpu::ComputePipeline, wgpu::BindGroupLayout)>,
    /// The raster path's draw and compose pipelines (none where the adapter cannot draw
    /// into its targets).
    pub(crate) raster: Option<super::raster::RasterKernels>,
}

/// Library and view bindings 1..6 (read-only) shared by the geometry kernels.
const SCENE_BINDINGS: [(u32, bool); 6] = [
    (1, true),
    (2, true),
    (3, true),
    (4, true),
    (5, true),
    (6, true),
];

impl GeometryKernels {
    /// Compiles the kernels for `gpu`.
    pub fn new(gpu: &GpuContext) -> GeometryKernels {
        let targets = [(7, false), (8, false), (9, false)];
        let geometry = kernel(
            gpu,
            "render_geometry",
            &[&SCENE_BINDINGS[..], &targets, &[(TILE_TEXELS, true)]].concat(),
            &["render_geometry"],
        );
        let hypothesis_bindings = [
            &SCENE_BINDINGS[..],
            &targets,
            &[(10, true), (11, true), (12, true), (13, true)],
        ]
        .concat();
        let hypotheses = kernel(
            gpu,
            "render_hypotheses",
            &hypothesis_bindings,
            &["render_hypotheses"],
        );
        let hypothesis_scores = hypothesis_score_kernel(gpu);
        let splat = kernel_with_layout(
            gpu,
            "splat",
            &hypotheses.1,
            &["clear_splat", "splat_depth", "splat_id", "compose_splat"],
        );
        let (score, finish) = depth_score_kernels(gpu);
        GeometryKernels {
            geometry: (geometry.0.into_iter().next().expect("one"), geometry.1),
            hypotheses: (hypotheses.0.into_iter().next().expect("one"), hypotheses.1),
            splat,
            score,
            finish,
            hypothesis_scores,
            raster: super::raster::RasterKernels::new(gpu),
        }
    }
}

/// The fused render-and-score kernel, where the device has subgroups. It traces only the
/// moved instances, so it binds neither the static instances nor their top-level BVH
/// (4, 5).
fn hypothesis_score_kernel(
    gpu: &GpuContext,
) -> Option<(wgpu::ComputePipeline, wgpu::BindGroupLayout)> {
    gpu.device
        .features()
        .contains(wgpu::Features::SUBGROUP)
        .then(|| {
            let (mut p, layout) = kernel(
                gpu,
                "render_and_score",
                &[
                    (1, true),
                    (2, true),
                    (3, true),
                    (6, true),
                    (MOVED_TEXELS, true),
                    (15, false),
                    (BACKGROUND_TEXELS, true),
                    (TILE_TEXELS, true),
                ],
                &["render_and_score"],
            );
            (p.pop().expect("one entry point"), layout)
        })
}

/// The bench's depth score: its per-hypothesis pass (with its layout) and the finish.
fn depth_score_kernels(
    gpu: &GpuContext,
) -> (
    (wgpu::ComputePipeline, wgpu::BindGroupLayout),
    wgpu::ComputePipeline,
) {
    let (mut pipelines, layout) = kernel(
        gpu,
        "score",
        &[(7, true), (10, true), (14, true), (15, false), (16, false)],
        &["score_hypotheses", "finish_scores"],
    );
    let finish = pipelines.pop().expect("two entry points");
    let score = pipelines.pop().expect("two entry points");
    ((score, layout), finish)
}

/// A bind group of `layout` over `(binding, buffer)` pairs.
pub(crate) fn bind(
    gpu: &GpuContext,
    layout: &wgpu::BindGroupLayout,
    label: &str,
    buffers: &[(u32, &wgpu::Buffer)],
) -> wgpu::BindGroup {
    bind_with_textures(gpu, layout, label, buffers, &[])
}

/// [`bind`] with `(binding, texel texture)` pairs besides the buffers.
pub(crate) fn bind_texels(
    gpu: &GpuContext,
    layout: &wgpu::BindGroupLayout,
    label: &str,
    texels: &[(u32, &TexelTexture)],
    buffers: &[(u32, &wgpu::Buffer)],
) -> wgpu::BindGroup {
    let views: Vec<(u32, &wgpu::TextureView)> = texels.iter().map(|&(b, t)| (b, &t.view)).collect();
    bind_with_textures(gpu, layout, label, buffers, &views)
}

/// Typed targets of consecutive images of one ROI, on the GPU.
pub struct GeometryTargets {
    /// The dispatch record that wrote them (image range, ROI).
    pub frame: GpuTargetFrame,
    /// Camera z, metres, 0: nothing hit.
    pub depth: wgpu::Buffer,
    /// glTF node + 1, 0: background.
    pub instance: wgpu::Buffer,
    /// World normal, octahedral snorm16 pairs.
    pub normal: wgpu::Buffer,
}

/// One target image read back.
#[derive(Clone, Debug, PartialEq)]
pub struct GeometryImage {
    /// Target width.
    pub width: u32,
    /// Target height.
    pub height: u32,
    /// Camera z, metres, 0: nothing hit.
    pub depth: Vec<f32>,
    /// glTF node + 1, 0: background.
    pub instance: Vec<u32>,
    /// World normal (zero where nothing was hit).
    pub normal: Vec<Vec3>,
}

/// Inverse of WGSL `pack_normal` (octahedral encoding), for images read back.
pub fn unpack_normal(bits: u32) -> Vec3 {
    let snorm = |b: u32| ((b & 0xffff) as u16 as i16 as f32 / 32767.0).max(-1.0);
    let (x, y) = (snorm(bits), snorm(bits >> 16));
    let mut n = Vec3::new(x, y, 1.0 - x.abs() - y.abs());
    let t = (-n.z).max(0.0);
    n.x += if n.x >= 0.0 { -t } else { t };
    n.y += if n.y >= 0.0 { -t } else { t };
    n.normalize_or_zero()
}

impl GeometryTargets {
    /// Zeroed targets for `count` images of `roi`.
    pub fn new(gpu: &GpuContext, frame: GpuTargetFrame, label: &str) -> GeometryTargets {
        let size =
            (frame.roi_width as u64 * frame.roi_height as u64 * frame.image_count as u64 * 4)
                .max(4);
        let make = |what: &str| {
            gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("{label} {what}")),
                size,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        GeometryTargets {
            frame,
            depth: make("depth"),
            instance: make("instance"),
            normal: make("normal"),
        }
    }

    /// Reads every image back (for files and tests).
    pub fn read(&self, gpu: &GpuContext) -> Result<Vec<GeometryImage>, RenderError> {
        let copy = |b: &wgpu::Buffer| -> Result<Vec<u32>, RenderError> {
            let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("targets readback"),
                size: b.size(),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let mut enc = gpu.device.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(b, 0, &staging, 0, b.size());
            gpu.queue.submit([enc.finish()]);
            read_buffer(gpu, &staging)
        };
        let (depth, instance, normal) = (
            copy(&self.depth)?,
            copy(&self.instance)?,
            copy(&self.normal)?,
        );
        let n = (self.frame.roi_width * self.frame.roi_height) as usize;
        Ok((0..self.frame.image_count as usize)
            .map(|k| GeometryImage {
                width: self.frame.roi_width,
                height: self.frame.roi_height,
                depth: depth[k * n..(k + 1) * n]
                    .iter()
                    .map(|&b| f32::from_bits(b))
                    .collect(),
                instance: instance[k * n..(k + 1) * n].to_vec(),
                normal: normal[k * n..(k + 1) * n]
                    .iter()
                    .zip(&instance[k * n..(k + 1) * n])
                    .map(|(&b, &id)| {
                        if id == 0 {
                            Vec3::ZERO
                        } else {
                            unpack_normal(b)
                        }
                    })
                    .collect(),
            })
            .collect())
    }
}

/// The most images of `roi` one dispatch may cover on this device: each target buffer
/// fits one storage binding and the images fit the workgroup grid's second dimension.
pub fn images_per_dispatch(gpu: &GpuContext, roi: Roi) -> Result<u32, RenderError> {
    let per_image = roi.target_pixels() * 4;
    let max_dim = gpu.limits.max_compute_workgroups_per_dimension as u64;
    let (rw, rh) = roi.target_size();
    let tiles = rw.div_ceil(TILE) as u64 * rh.div_ceil(TILE) as u64;
    if tiles > max_dim || per_image > gpu.max_storage_binding() {
        return Err(RenderError::Input(format!(
            "a {} x {} region of interest needs {tiles} tiles of {TILE} x {TILE} pixels and {per_image} bytes per target; this device allows {max_dim} tiles and {} bytes per binding: use a smaller region or a larger step",
            roi.width,
            roi.height,
            gpu.max_storage_binding()
        )));
    }
    Ok((gpu.max_storage_binding() / per_image).min(max_dim).max(1) as u32)
}

/// The work list of render_geometry for a chunk of images, given each image's covered
/// tiles: the (image, tile) entries padded to their dispatch grid, the grid, and how
/// many entries are real.
fn tile_work_list(
    gpu: &GpuContext,
    covered: &[Vec<u32>],
) -> Result<(TexelTexture, (u32, u32), u32), RenderError> {
    let mut entries: Vec<[u32; 2]> = covered
        .iter()
        .enumerate()
        .flat_map(|(n, tiles)| tiles.iter().map(move |&tile| [n as u32, tile]))
        .collect();
    let listed = entries.len() as u32;
    let max_dim = gpu.limits.max_compute_workgroups_per_dimension;
    let grid = entry_grid(listed, max_dim).ok_or_else(|| {
        RenderError::Input(format!(
            "{listed} tiles to render exceed this device's grid of {max_dim} x {max_dim} workgroups"
        ))
    })?;
    // Whole texels, and never an empty texture.
    entries.resize(
        ((grid.0 * grid.1) as usize).max(1).next_multiple_of(2),
        [NO_ENTRY; 2],
    );
    let list = TexelTexture::new(gpu, "render_geometry tiles", bytemuck::cast_slice(&entries))?;
    Ok((list, grid, listed))
}

/// A set of views of scenes over one library, uploaded once; each render records one
/// `render_geometry` dispatch per chunk of views into the caller's encoder.
pub struct GeometryBatch {
    /// The ROI every view renders.
    pub roi: Roi,
    /// The targets, one per chunk of views, in view order.
    pub targets: Vec<GeometryTargets>,
    /// The packed views (binding 6, 5 texels each).
    pub(crate) views: TexelTexture,
    /// Their instances (binding 4, 6 texels each), in each view's TLAS leaf order.
    pub(crate) instances: TexelTexture,
    /// Their top-level BVHs (binding 5, 2 texels per node).
    pub(crate) tlas: TexelTexture,
    /// Per chunk: its bind group, its work list's dispatch grid, and whether some tile
    /// is not listed (its targets are cleared first).
    chunks: Vec<(wgpu::BindGroup, (u32, u32), bool)>,
}

impl GeometryBatch {
    /// Packs and uploads `scenes` (each seen through its camera at `width` x `height`)
    /// and allocates their targets over `roi`.
    pub fn new(
        gpu: &GpuContext,
        kernels: &GeometryKernels,
        library: &GpuMeshLibrary,
        mesh_bounds: &[(Vec3, Vec3)],
        scenes: &[ParticleScene],
        (width, height): (u32, u32),
        roi: Roi,
    ) -> Result<GeometryBatch, RenderError> {
        if width == 0 || height == 0 || roi.width == 0 || roi.height == 0 {
            return Err(RenderError::Input(
                "the image and its region of interest must be at least 1 x 1".into(),
            ));
        }
        let packed = pack_scenes(scenes, mesh_bounds, width, height)?;
        let (views, instances, tlas) = packed.upload_records(gpu)?;
        let per = images_per_dispatch(gpu, roi)?;
        let (tw, th) = roi.target_size();
        let all_tiles = tw.div_ceil(TILE) * th.div_ceil(TILE);
        let covered: Vec<Vec<u32>> = scenes
            .iter()
            .map(|s| covered_tiles(s, mesh_bounds, (width, height), roi))
            .collect();
        let mut targets = Vec::new();
        let mut chunks = Vec::new();
        let mut first = 0u32;
        while (first as usize) < scenes.len() {
            let count = per.min(scenes.len() as u32 - first);
            let frame = target_frame(width, height, roi, first, count, 0, 0.0);
            let t = GeometryTargets::new(gpu, frame, "geometry");
            let uniform = gpu
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("target frame"),
                    contents: bytemuck::bytes_of(&frame),
                    usage: wgpu::BufferUsages::UNIFORM,
                });
            let (list, grid, listed) =
                tile_work_list(gpu, &covered[first as usize..][..count as usize])?;
            let bind = bind_texels(
                gpu,
                &kernels.geometry.1,
                "render_geometry",
                &[
                    (1, &library.nodes),
                    (2, &library.triangles),
                    (3, &library.meshes),
                    (4, &instances),
                    (5, &tlas),
                    (6, &views),
                    (TILE_TEXELS, &list),
                ],
                &[
                    (0, &uniform),
                    (7, &t.depth),
                    (8, &t.instance),
                    (9, &t.normal),
                ],
            );
            chunks.push((bind, grid, listed < count * all_tiles));
            targets.push(t);
            first += count;
        }
        Ok(GeometryBatch {
            roi,
            targets,
            views,
            instances,
            tlas,
            chunks,
        })
    }

    /// Records the render of every view into `encoder`: the targets of tiles no
    /// instance covers are cleared (background), the others rendered.
    pub fn record(&self, kernels: &GeometryKernels, encoder: &mut wgpu::CommandEncoder) {
        for (t, (_, _, partial)) in self.targets.iter().zip(&self.chunks) {
            if *partial {
                for b in [&t.depth, &t.instance, &t.normal] {
                    encoder.clear_buffer(b, 0, None);
                }
            }
        }
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("render_geometry"),
            timestamp_writes: None,
        });
        pass.set_pipeline(&kernels.geometry.0);
        for (b, (x, y), _) in &self.chunks {
            if *x > 0 {
                pass.set_bind_group(0, b, &[]);
                pass.dispatch_workgroups(*x, *y, 1);
            }
        }
    }

    /// Renders, waits and reads every view back.
    pub fn render_and_read(
        &self,
        gpu: &GpuContext,
        kernels: &GeometryKernels,
    ) -> Result<Vec<GeometryImage>, RenderError> {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.record(kernels, &mut enc);
        gpu.queue.submit([enc.finish()]);
        let mut out = Vec::new();
        for t in &self.targets {
            out.extend(t.read(gpu)?);
        }
        Ok(out)
    }
}
