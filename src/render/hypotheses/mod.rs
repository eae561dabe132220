//! The hypothesis stage: K pose hypotheses of a few moved instances of one particle
//! scene, rendered geometry-only and scored against an observed depth image, all in one
//! submission, with only K scores read back.
//!
//! Everything that does not change between hypotheses is uploaded once: the mesh
//! library, the view and, as the static layer, a full-frame render of the scene without
//! the moved instances. A hypothesis is K x M instance records (a texel texture written
//! with `queue.write_texture`, in place while K and the ROI stay), so a refinement step costs one small upload. Its
//! pixels trace only the moved instances, no farther than the static layer, inside one
//! region of interest shared by the batch: scores over the same pixels are comparable.

use super::RenderError;
use super::batch::{ParticleScene, gpu_instance};
use super::geometry::{
    GeometryBatch, GeometryKernels, GeometryTargets, Roi, images_per_dispatch, target_frame,
};
use super::gpu::GpuContext;

use super::layout::{GpuHypothesisScore, GpuInstance, GpuTargetFrame};
use super::mesh_library::{GpuMeshLibrary, RasterRange, TexelTexture};
use super::raster::raster_poses;
use super::trace_batch::TraceBatch;
use crate::scene::{Camera, Material};
use glam::{Affine3A, Vec3};
use std::mem::size_of;

mod buffers;
mod colour;
mod culling;
mod depth_score;
mod region;
mod render_methods;
#[cfg(test)]
mod tests;

use buffers::{
    BackFaceCulling, COUNTS, ChunkInputs, FusedBuffers, RasterBuffers, background_texture,
};

/// How the stage renders its hypotheses' moved instances; all three give the targets of
/// the ray tracer's first hits (the raster path up to triangle edges and depth rounding).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum HypothesisRender {
    /// Each target pixel walks the moved instances' BVHs (`shaders/hypotheses.wgsl`).
    Walk,
    /// Each (triangle, hypothesis) runs the rays of the pixels it covers (`splat.wgsl`).
    Splat,
    /// The device's rasteriser draws every hypothesis into an atlas tile (`raster.wgsl`).
    #[default]
    Raster,
}

impl std::str::FromStr for HypothesisRender {
    type Err = RenderError;
    fn from_str(s: &str) -> Result<Self, RenderError> {
        match s {
            "walk" => Ok(HypothesisRender::Walk),
            "splat" => Ok(HypothesisRender::Splat),
            "raster" => Ok(HypothesisRender::Raster),
            _ => Err(RenderError::Input(format!(
                "unknown hypothesis render '{s}': expected walk, splat or raster"
            ))),
        }
    }
}

impl HypothesisRender {
    /// The name the CLI and the bench's JSON use.
    pub fn name(self) -> &'static str {
        match self {
            HypothesisRender::Walk => "walk",
            HypothesisRender::Splat => "splat",
            HypothesisRender::Raster => "raster",
        }
    }
}

struct Chunk {
    targets: GeometryTargets,
    render: wgpu::BindGroup,
    score: wgpu::BindGroup,
    /// The raster path's draw and compose bind groups.
    raster: Option<(wgpu::BindGroup, wgpu::BindGroup)>,
}

struct HypothesisBuffers {
    count: u32,
    /// Most triangles of a mesh any hypothesis moves.
    max_triangles: u32,
    roi: Roi,
    moved: TexelTexture,
    chunks: Vec<Chunk>,
    counts: wgpu::Buffer,
    /// Every hypothesis's counts where it moves nothing, copied into `counts` before
    /// render_and_score (`HypothesisStage::write_background_counts`).
    background_counts: wgpu::Buffer,
    finish: wgpu::BindGroup,
    finish_groups: u32,
    /// render_and_score over all hypotheses at once, where the device has that kernel:
    /// its bind group, its work list (`render/tile_list.rs`) and the step's grid of
    /// workgroups over that list.
    fused: Option<FusedBuffers>,
    scores: wgpu::Buffer,
    staging: wgpu::Buffer,
    raster: Option<RasterBuffers>,
}

/// Pose hypotheses of some instances of one particle scene against one observation.
pub struct HypothesisStage {
    width: u32,
    height: u32,
    camera: Camera,
    tolerance: f32,
    static_layer: GeometryBatch,
    /// Per moved instance: its record in the base scene (pose replaced per hypothesis)
    /// and its mesh's object-space bounds.
    moved: Vec<(crate::scene::Instance, u32, bool)>,
    mesh_bounds: Vec<(Vec3, Vec3)>,
    observed: wgpu::Buffer,
    /// The static layer's depth, read back once, and per image pixel a texel of it and
    /// the observed depth (render_and_score's `background_texels`, so only where the
    /// device has that kernel).
    static_depth: Vec<f32>,
    background: Option<TexelTexture>,
    /// The observed depth as last set (zeros before).
    observed_depth: Vec<f32>,
    /// The library's node and triangle textures and mesh records (wgpu resources are
    /// shared handles).
    library: (TexelTexture, TexelTexture, TexelTexture),
    /// The library's raster vertex and index buffers and each mesh's range in them.
    raster_mesh: (wgpu::Buffer, wgpu::Buffer, Vec<RasterRange>),
    /// Triangles per mesh (the splat kernels' grid).
    tri_counts: Vec<u32>,
    /// How the moved instances are rendered.
    method: HypothesisRender,
    buffers: Option<HypothesisBuffers>,
    culling: Option<BackFaceCulling>,
    /// Per mesh, the vertices whose projection bounds a hypothesis's screen rectangle
    /// (empty: its box's corners), set by [`HypothesisStage::bound_by_vertices`].
    rect_points: Vec<Vec<Vec3>>,
    /// The whole particle scene and the indices of its moved instances, for colour.
    particle: ParticleScene,
    moved_indices: Vec<usize>,
    /// The set hypotheses' poses and meshes, as given to `set_hypotheses`.
    poses: Vec<Affine3A>,
    pose_meshes: Option<Vec<usize>>,
    /// The colour renders' tracer batch, kept while K and the ROI stay.
    colour: Option<TraceBatch>,
}

impl HypothesisStage {
    /// Uploads `particle` without its instances `moved` as the static layer (rendered
    /// here, once) and prepares hypotheses of those instances, seen through the
    /// particle's camera at `width` x `height`. Depths within `tolerance` metres agree.
    pub fn new(
        gpu: &GpuContext,
        kernels: &GeometryKernels,
        (library, mesh_bounds): (&GpuMeshLibrary, &[(Vec3, Vec3)]),
        particle: &ParticleScene,
        moved: &[usize],
        (width, height): (u32, u32),
        tolerance: f32,
    ) -> Result<HypothesisStage, RenderError> {
        check_stage_input(moved, tolerance)?;
        let (fixed, moved_records) = split_moved(particle, moved)?;
        let static_layer = GeometryBatch::new(
            gpu,
            kernels,
            library,
            mesh_bounds,
            std::slice::from_ref(&fixed),
            (width, height),
            Roi::full(width, height),
        )?;
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        static_layer.record(kernels, &mut enc);
        gpu.queue.submit([enc.finish()]);
        let observed = gpu.buffer(
            "observed depth",
            width as u64 * height as u64 * 4,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        );
        let static_depth = static_layer.targets[0].read(gpu)?.swap_remove(0).depth;
        let background = match kernels.hypothesis_scores {
            Some(_) => Some(background_texture(gpu, &static_depth)?),
            None => None,
        };
        Ok(HypothesisStage {
            width,
            height,
            camera: particle.camera.clone(),
            tolerance,
            static_layer,
            moved: moved_records,
            mesh_bounds: mesh_bounds.to_vec(),
            observed,
            observed_depth: vec![0.0; static_depth.len()],
            static_depth,
            background,
            library: (
                library.nodes.clone(),
                library.triangles.clone(),
                library.meshes.clone(),
            ),
            raster_mesh: (
                library.raster_vertices.clone(),
                library.raster_indices.clone(),
                library.raster_ranges.clone(),
            ),
            tri_counts: library.records.iter().map(|m| m.tri_count).collect(),
            method: if kernels.raster.is_some() {
                HypothesisRender::Raster
            } else {
                HypothesisRender::Walk
            },
            buffers: None,
            culling: None,
            rect_points: Vec::new(),
            particle: particle.clone(),
            moved_indices: moved.to_vec(),
            poses: Vec::new(),
            pose_meshes: None,
            colour: None,
        })
    }

    /// How hypotheses are rendered (default: rasterised). Measured on lavapipe (kitchen
    /// mug, K = 1024, 160x120, 2026-12-18 20:47): raster 683, splat 714, walk 563
    /// hypotheses/s full frame; 3100, 3330 and 3964 with the ROI.
    pub fn set_render(&mut self, method: HypothesisRender) {
        if method != self.method {
            self.method = method;
            self.buffers = None;
        }
    }

    /// How hypotheses are rendered.
    pub fn render_method(&self) -> HypothesisRender {
        self.method
    }

    /// Instances each hypothesis moves.
    pub fn moved_count(&self) -> usize {
        self.moved.len()
    }

    /// The static layer (the scene without the moved instances), full frame.
    pub fn static_layer(&self) -> &GeometryTargets {
        &self.static_layer.targets[0]
    }

    /// The moved instances' records of K hypotheses (`set_hypotheses`' poses and meshes),
    /// each with its hypothesis's screen rectangle in its pad, and those rectangles.
    fn moved_records(
        &self,
        world_from_object: &[Affine3A],
        meshes: Option<&[usize]>,
        roi: Roi,
    ) -> Result<(Vec<GpuInstance>, Vec<[u32; 2]>), RenderError> {
        let m = self.moved.len();
        let mut records = Vec::with_capacity(world_from_object.len());
        for (n, pose) in world_from_object.iter().enumerate() {
            let (base, material, dielectric) = &self.moved[n % m];
            let mut inst = base.clone();
            inst.world_from_object = *pose;
            if let Some(ms) = meshes {
                inst.mesh = ms[n];
            }
            records.push(gpu_instance(
                &inst,
                &self.mesh_bounds,
                *material,
                *dielectric,
            )?);
        }
        let mut rects = Vec::with_capacity(records.len() / m);
        for (h, hypothesis) in records.chunks_mut(m).enumerate() {
            let poses = &world_from_object[h * m..(h + 1) * m];
            let boxes = poses
                .iter()
                .zip(hypothesis.iter())
                .map(|(p, r)| (*p, r.mesh as usize));
            let rect = self.screen_rect(boxes, roi);
            for r in hypothesis {
                r.pad = rect;
            }
            rects.push(rect);
        }
        Ok((records, rects))
    }

    /// Sets K hypotheses: `world_from_object` holds K x M poses of the moved instances
    /// (hypothesis-major), `meshes` optionally a mesh per pose (a class alternative),
    /// rendered over `roi`. Buffers are reused, and only the poses uploaded, while K and
    /// the ROI stay the same.
    pub fn set_hypotheses(
        &mut self,
        gpu: &GpuContext,
        kernels: &GeometryKernels,
        world_from_object: &[Affine3A],
        meshes: Option<&[usize]>,
        roi: Roi,
    ) -> Result<(), RenderError> {
        let m = self.moved.len();
        if world_from_object.is_empty() || !world_from_object.len().is_multiple_of(m) {
            return Err(RenderError::Input(format!(
                "{} poses given; a hypothesis needs one for each of its {m} moved instances",
                world_from_object.len()
            )));
        }
        if meshes.is_some_and(|ms| ms.len() != world_from_object.len()) {
            return Err(RenderError::Input("give one mesh per pose, or none".into()));
        }
        let count = (world_from_object.len() / m) as u32;
        self.poses = world_from_object.to_vec();
        self.pose_meshes = meshes.map(<[usize]>::to_vec);
        self.cull_for_step(gpu, world_from_object, meshes.is_some());
        let (records, rects) = self.moved_records(world_from_object, meshes, roi)?;
        let same = self
            .buffers
            .as_ref()
            .is_some_and(|b| b.count == count && b.roi == roi);
        if !same {
            let b = self.allocate(gpu, kernels, count, roi)?;
            self.write_background_counts(gpu, &b);
            self.buffers = Some(b);
        }
        let max_triangles = records
            .iter()
            .map(|r| self.tri_counts.get(r.mesh as usize).copied().unwrap_or(0))
            .max()
            .unwrap_or(0);
        let b = self.buffers.as_mut().expect("allocated above");
        b.max_triangles = max_triangles;
        b.moved
            .write(gpu, bytemuck::cast_slice::<GpuInstance, u32>(&records));
        if let Some(f) = &mut b.fused {
            f.write_work_list(gpu, &rects)?;
        }
        if let Some(r) = &mut b.raster {
            r.runs.clear();
            for slot in 0..m {
                for h in 0..count {
                    let mesh = records[h as usize * m + slot].mesh as usize;
                    match r.runs.last_mut() {
                        Some(run) if run.0 == slot as u32 && run.1 == mesh && run.3 == h => {
                            run.3 = h + 1
                        }
                        _ => r.runs.push((slot as u32, mesh, h, h + 1)),
                    }
                }
            }
            let poses = raster_poses(
                self.camera.world_from_camera,
                self.camera.projection.intrinsics(self.width, self.height),
                roi,
                &r.layout,
                world_from_object,
                m,
            );
            r.poses.write(gpu, bytemuck::cast_slice(&poses));
        }
        Ok(())
    }

    /// About how many bytes of device memory one hypothesis of `roi` with `moved`
    /// instances takes: its three targets (4 bytes a pixel each), the rasteriser's atlas
    /// of as many, its instance records, counts and score; callers refuse a K that cannot
    /// fit before allocating.
    pub fn device_bytes_per_hypothesis(roi: &Roi, moved: usize) -> u64 {
        roi.target_pixels() * 24
            + moved as u64 * size_of::<GpuInstance>() as u64
            + 2 * COUNTS * 4
            + size_of::<GpuHypothesisScore>() as u64 * 2
    }

    /// The dispatch record of `count` hypotheses of `roi` from hypothesis `first`.
    fn frame(&self, roi: Roi, first: u32, count: u32) -> GpuTargetFrame {
        target_frame(
            self.width,
            self.height,
            roi,
            first,
            count,
            self.moved.len() as u32,
            self.tolerance,
        )
    }

    fn allocate(
        &self,
        gpu: &GpuContext,
        kernels: &GeometryKernels,
        count: u32,
        roi: Roi,
    ) -> Result<HypothesisBuffers, RenderError> {
        use wgpu::BufferUsages as U;
        let m = self.moved.len() as u64;
        let n = count as u64;
        let moved = TexelTexture::writable(
            gpu,
            "moved instances",
            n * m * (size_of::<GpuInstance>() / 16) as u64,
        )?;
        let counts = gpu.buffer("score counts", n * COUNTS * 4, U::STORAGE | U::COPY_DST);
        let background_counts = gpu.buffer(
            "background counts",
            n * COUNTS * 4,
            U::COPY_SRC | U::COPY_DST,
        );
        let score_bytes = n * size_of::<GpuHypothesisScore>() as u64;
        let scores = gpu.buffer("scores", score_bytes, U::STORAGE | U::COPY_SRC);
        let staging = gpu.buffer("scores readback", score_bytes, U::MAP_READ | U::COPY_DST);
        let mut per = images_per_dispatch(gpu, roi)?;
        let raster = self.raster_buffers(gpu, kernels, count, roi, per)?;
        if let Some(r) = &raster {
            per = r.layout.per_chunk;
        }
        let shared = ChunkInputs {
            moved: &moved,
            counts: &counts,
            scores: &scores,
            raster: raster.as_ref(),
        };
        let chunks: Vec<Chunk> = (0..count)
            .step_by(per.max(1) as usize)
            .map(|first| {
                let frame = self.frame(roi, first, per.min(count - first));
                self.chunk(gpu, kernels, frame, &shared)
            })
            .collect();
        let all_frame = gpu.uniform("hypothesis frame", &self.frame(roi, 0, count));
        let finish = self.score_group(
            gpu,
            kernels,
            "finish_scores",
            &all_frame,
            &chunks[0].targets.depth,
            &shared,
        );
        // Only the walk reads the work list (set_render drops these buffers).
        let fused = (self.method == HypothesisRender::Walk)
            .then(|| self.fused_buffers(gpu, kernels, count, roi, &all_frame, &shared))
            .flatten();
        Ok(HypothesisBuffers {
            count,
            max_triangles: 0,
            roi,
            moved,
            chunks,
            counts,
            background_counts,
            finish,
            finish_groups: count.div_ceil(64),
            fused,
            scores,
            staging,
            raster,
        })
    }

    /// The hypotheses' targets, one per chunk, in hypothesis order.
    pub fn targets(&self) -> Vec<&GeometryTargets> {
        self.buffers
            .as_ref()
            .map(|b| b.chunks.iter().map(|c| &c.targets).collect())
            .unwrap_or_default()
    }

    /// The ROI of the hypotheses set last.
    pub fn roi(&self) -> Option<Roi> {
        self.buffers.as_ref().map(|b| b.roi)
    }

    /// The set hypotheses as whole particle scenes: the stage's particle with each
    /// moved instance's pose (and mesh, where given) replaced.
    pub fn hypothesis_scenes(&self) -> Vec<ParticleScene> {
        let m = self.moved_indices.len();
        (0..self.poses.len() / m)
            .map(|h| {
                let mut scene = self.particle.clone();
                for (slot, &i) in self.moved_indices.iter().enumerate() {
                    scene.instances[i].world_from_object = self.poses[h * m + slot];
                    if let Some(ms) = &self.pose_meshes {
                        scene.instances[i].mesh = ms[h * m + slot];
                    }
                }
                scene
            })
            .collect()
    }
}

/// Refuses a stage with nothing to move or a depth tolerance that is no distance.
fn check_stage_input(moved: &[usize], tolerance: f32) -> Result<(), RenderError> {
    if moved.is_empty() {
        return Err(RenderError::Input(
            "a hypothesis stage needs at least one moved instance".into(),
        ));
    }
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(RenderError::Input(format!(
            "the depth tolerance is {tolerance} m; give a finite distance of at least 0"
        )));
    }
    Ok(())
}

/// A moved instance's record, its material index and whether that material is a
/// dielectric.
type MovedRecord = (crate::scene::Instance, u32, bool);

/// `particle` without its instances `moved` (the static layer's scene), and each moved
/// instance's [`MovedRecord`].
fn split_moved(
    particle: &ParticleScene,
    moved: &[usize],
) -> Result<(ParticleScene, Vec<MovedRecord>), RenderError> {
    let mut fixed = particle.clone();
    let mut records = Vec::new();
    for &i in moved {
        let inst = particle
            .instances
            .get(i)
            .ok_or_else(|| RenderError::Input(format!("moved instance {i} is not in the scene")))?;
        fixed.visible[i] = false;
        let material = particle.materials.get(inst.material).ok_or_else(|| {
            RenderError::Input(format!(
                "instance '{}': material {} does not exist",
                inst.name, inst.material
            ))
        })?;
        records.push((
            inst.clone(),
            inst.material as u32,
            !matches!(material, Material::Opaque { .. }),
        ));
    }
    Ok((fixed, records))
}
