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
use super::batch::{ParticleScene, RenderSettings, gpu_instance};
use super::geometry::{
    BACKGROUND_TEXELS, GeometryBatch, GeometryKernels, GeometryTargets, Roi, TILE_TEXELS, bind,
    bind_texels, images_per_dispatch, target_frame, target_rect, tile_groups,
};
use super::gpu::GpuContext;

use super::back_faces::{closed_and_outward, front_faces};
use super::bind::{bind_with_textures, read_buffer};
use super::layout::{
    GpuBvhNode, GpuHypothesisScore, GpuInstance, GpuMesh, GpuRasterPose, GpuTargetFrame,
    GpuTriangle,
};
use super::mesh_library::{GpuMeshLibrary, MeshLibrary, RasterRange, TexelTexture, binary_nodes};
use super::raster::{AtlasLayout, RasterAtlas, raster_poses};
use super::threaded::thread_bvh_for_eye;
use super::tile_list::{BLOCK, NO_ENTRY, block_entries, entry_grid};
use super::trace_batch::TraceBatch;
use super::tracer::{RenderOutput, Tracer};
use crate::scene::{Camera, Material, Mesh};
use glam::{Affine3A, Vec2, Vec3};
use std::mem::size_of;

/// Counters per hypothesis in the score kernel (WGSL `COUNTS`).
const COUNTS: u64 = 8;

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

struct RasterBuffers {
    layout: AtlasLayout,
    atlas: RasterAtlas,
    poses: TexelTexture,
    /// Runs of hypotheses whose moved instance m has the same mesh:
    /// (m, mesh, first hypothesis, end), set with the poses.
    runs: Vec<(u32, usize, u32, u32)>,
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

struct FusedBuffers {
    group: wgpu::BindGroup,
    tile_list: TexelTexture,
    grid: (u32, u32),
}

impl FusedBuffers {
    /// Writes the step's work list for hypotheses with screen rectangles `rects`, padded
    /// to the grid it is dispatched as.
    fn write_work_list(&mut self, gpu: &GpuContext, rects: &[[u32; 2]]) -> Result<(), RenderError> {
        let mut entries = block_entries(rects);
        let max = gpu.limits.max_compute_workgroups_per_dimension;
        let grid = entry_grid(entries.len() as u32, max).ok_or_else(|| {
            RenderError::Input(format!(
                "{} blocks of hypothesis pixels are more workgroups than this device dispatches ({max} x {max}): give fewer hypotheses or a smaller region",
                entries.len()
            ))
        })?;
        entries.resize(
            ((grid.0 * grid.1) as usize).next_multiple_of(2),
            [NO_ENTRY; 2],
        );
        self.tile_list.write(gpu, bytemuck::cast_slice(&entries));
        self.grid = grid;
        Ok(())
    }
}

/// The buffers every chunk of one allocation binds.
struct ChunkInputs<'a> {
    moved: &'a TexelTexture,
    counts: &'a wgpu::Buffer,
    scores: &'a wgpu::Buffer,
    raster: Option<&'a RasterBuffers>,
}

const NO_RASTER: &str = "this adapter cannot draw into R32Float and R32Uint colour targets, so hypotheses cannot be rasterised here: use the walk method (--method walk)";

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

/// What [`HypothesisStage::cull_back_faces`] keeps: the library's nodes (threaded for the
/// camera), triangles and mesh records as uploaded, each step's textures written from
/// them, and which meshes qualify.
struct BackFaceCulling {
    original: (Vec<GpuBvhNode>, Vec<GpuTriangle>, Vec<GpuMesh>),
    eligible: Vec<bool>,
    /// Triangles the last step left out.
    left_out: usize,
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

impl HypothesisStage {
    /// Uploads `particle` without its instances `moved` as the static layer (rendered
    /// here, once) and prepares hypotheses of those instances, seen through the
    /// particle's camera at `width` x `height`. Depths within `tolerance` metres agree.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        gpu: &GpuContext,
        kernels: &GeometryKernels,
        library: &GpuMeshLibrary,
        mesh_bounds: &[(Vec3, Vec3)],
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

    /// Rewalks the moved instances' mesh BVHs near child first for the stage's camera
    /// (its position in each mesh's frame at the base pose; hypotheses move little), in a
    /// node texture of the stage's own. `library` is the host side of the uploaded one.
    pub fn order_for_camera(
        &mut self,
        gpu: &GpuContext,
        library: &MeshLibrary,
    ) -> Result<(), RenderError> {
        let nodes = self.camera_ordered_nodes(library);
        self.library.0 = TexelTexture::new(
            gpu,
            "bvh nodes ordered for the stage's camera",
            bytemuck::cast_slice(&nodes),
        )?;
        self.buffers = None;
        Ok(())
    }

    /// The library's nodes with the moved meshes' BVHs threaded near child first for
    /// the stage's camera at their base poses.
    fn camera_ordered_nodes(&self, library: &MeshLibrary) -> Vec<GpuBvhNode> {
        let mut nodes = library.nodes.clone();
        for (inst, _, _) in &self.moved {
            let mesh = library.meshes[inst.mesh];
            let binary = binary_nodes(&library.bvhs[inst.mesh]);
            if binary.is_empty() {
                continue;
            }
            let ordered = thread_bvh_for_eye(&binary, self.base_eye(inst));
            let at = mesh.node_offset as usize;
            nodes[at..at + ordered.len()].copy_from_slice(&ordered);
        }
        nodes
    }

    /// The camera's position in `inst`'s object frame at its base pose.
    fn base_eye(&self, inst: &crate::scene::Instance) -> Vec3 {
        inst.world_from_object
            .inverse()
            .transform_point3(self.camera.world_from_camera.translation.into())
    }

    /// From now on, each step's walk leaves out the moved meshes' back faces for every
    /// hypothesis of the step (`render/back_faces.rs`): in the stage's own node,
    /// triangle and mesh-record textures, rewritten per step, with the BVHs threaded
    /// for the camera as [`HypothesisStage::order_for_camera`] does. Only meshes that are
    /// closed and wound outward (`meshes`, the library's source) qualify, only the walk
    /// uses it, and a step keeps every triangle of a mesh where an eye is inside its
    /// box or hypotheses change meshes. `library` is the host side of the uploaded one.
    pub fn cull_back_faces(
        &mut self,
        gpu: &GpuContext,
        library: &MeshLibrary,
        meshes: &[Mesh],
    ) -> Result<(), RenderError> {
        let nodes = self.camera_ordered_nodes(library);
        let words = |label, w: &[u32]| TexelTexture::new(gpu, label, w);
        self.library = (
            words("culled bvh nodes", bytemuck::cast_slice(&nodes))?,
            words("culled triangles", bytemuck::cast_slice(&library.triangles))?,
            words("culled mesh records", bytemuck::cast_slice(&library.meshes))?,
        );
        self.culling = Some(BackFaceCulling {
            original: (nodes, library.triangles.clone(), library.meshes.clone()),
            eligible: meshes.iter().map(closed_and_outward).collect(),
            left_out: 0,
        });
        self.buffers = None;
        Ok(())
    }

    /// Triangles the last step's walk left out (0 without back-face culling).
    pub fn culled_triangles(&self) -> usize {
        self.culling.as_ref().map_or(0, |c| c.left_out)
    }

    /// Rewrites the culling textures for `world_from_object` (K x M poses).
    fn cull_for_step(
        &mut self,
        gpu: &GpuContext,
        world_from_object: &[Affine3A],
        alternatives: bool,
    ) {
        let Some(c) = &self.culling else {
            return;
        };
        if (self.method != HypothesisRender::Walk || alternatives) && c.left_out == 0 {
            // Nothing to cull, and the textures already hold the whole meshes.
            return;
        }
        let (mut nodes, mut tris, mut records) = c.original.clone();
        let mut left_out = 0;
        let m = self.moved.len();
        let mut done = Vec::new();
        let eye_world: Vec3 = self.camera.world_from_camera.translation.into();
        for (inst, _, _) in &self.moved {
            let mesh = inst.mesh;
            if self.method != HypothesisRender::Walk
                || alternatives
                || done.contains(&mesh)
                || !c.eligible.get(mesh).copied().unwrap_or(false)
            {
                continue;
            }
            done.push(mesh);
            let eyes: Vec<Vec3> = world_from_object
                .iter()
                .enumerate()
                .filter(|(n, _)| self.moved[n % m].0.mesh == mesh)
                .map(|(_, p)| p.inverse().transform_point3(eye_world))
                .collect();
            let (lo, hi) = self.mesh_bounds[mesh];
            let pad = 1e-4 * (hi - lo).length() + 1e-6;
            if eyes
                .iter()
                .any(|e| e.cmpge(lo - pad).all() && e.cmple(hi + pad).all())
            {
                continue;
            }
            let r = records[mesh];
            let (t0, t1) = (r.tri_offset as usize, (r.tri_offset + r.tri_count) as usize);
            let Some((kept_nodes, kept)) = front_faces(&tris[t0..t1], &eyes, self.base_eye(inst))
            else {
                continue;
            };
            if kept_nodes.len() > r.node_count as usize {
                continue;
            }
            let n0 = r.node_offset as usize;
            nodes[n0..n0 + kept_nodes.len()].copy_from_slice(&kept_nodes);
            tris[t0..t0 + kept.len()].copy_from_slice(&kept);
            left_out += r.tri_count as usize - kept.len();
            records[mesh].node_count = kept_nodes.len() as u32;
            records[mesh].tri_count = kept.len() as u32;
        }
        if left_out > 0 || c.left_out > 0 {
            self.library.0.write(gpu, bytemuck::cast_slice(&nodes));
            self.library.1.write(gpu, bytemuck::cast_slice(&tris));
            self.library.2.write(gpu, bytemuck::cast_slice(&records));
        }
        if let Some(c) = &mut self.culling {
            c.left_out = left_out;
        }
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

    /// Uploads the observed depth image (camera z in metres, 0 for no return),
    /// `width * height` values row-major from the top-left pixel.
    pub fn set_observation(&mut self, gpu: &GpuContext, depth: &[f32]) -> Result<(), RenderError> {
        if depth.len() as u64 != self.width as u64 * self.height as u64 {
            return Err(RenderError::Input(format!(
                "the observed depth image has {} pixels; the stage renders {} x {} = {}",
                depth.len(),
                self.width,
                self.height,
                self.width as u64 * self.height as u64
            )));
        }
        gpu.queue
            .write_buffer(&self.observed, 0, bytemuck::cast_slice(depth));
        if let Some(t) = &self.background {
            t.write(gpu, &background_words(&self.static_depth, Some(depth)));
        }
        self.observed_depth.copy_from_slice(depth);
        if let Some(b) = &self.buffers {
            self.write_background_counts(gpu, b);
        }
        Ok(())
    }

    /// What every pixel of `b`'s ROI counts where no hypothesis puts its moved
    /// instances (its depth is the static layer's), in every hypothesis's counters:
    /// render_and_score then adds only the changes inside each hypothesis's screen
    /// rectangle. The same test as WGSL `score_fields`, on the same f32 values.
    fn write_background_counts(&self, gpu: &GpuContext, b: &HypothesisBuffers) {
        let mut c = [0u32; COUNTS as usize];
        let (tw, th) = b.roi.target_size();
        let tol = self.tolerance;
        for j in 0..th {
            for i in 0..tw {
                let (x, y) = b.roi.image_pixel(i, j, self.width, self.height);
                let s = (y * self.width + x) as usize;
                let fixed = self.static_depth[s];
                let fields = score_fields(fixed, self.observed_depth[s], fixed, tol);
                for (n, f) in c.iter_mut().zip(fields) {
                    *n += f as u32;
                }
            }
        }
        let all: Vec<u32> = (0..b.count).flat_map(|_| c).collect();
        gpu.queue
            .write_buffer(&b.background_counts, 0, bytemuck::cast_slice(&all));
    }

    /// The smallest ROI (grown by `margin` pixels) that holds the projected bounds of
    /// every moved instance in every hypothesis; the full frame when one reaches behind
    /// the camera. `world_from_object` holds K x M poses, hypothesis-major.
    pub fn fitted_roi(&self, world_from_object: &[Affine3A], margin: u32, step: u32) -> Roi {
        let m = self.moved.len();
        let boxes = world_from_object
            .iter()
            .enumerate()
            .map(|(n, p)| (*p, self.moved[n % m].0.mesh));
        let Some((lo, hi)) = self.projected_bounds(boxes, false) else {
            return Roi {
                step: step.max(1),
                ..Roi::full(self.width, self.height)
            };
        };
        Roi::around(lo, hi, margin, step, self.width, self.height).unwrap_or(Roi {
            x: 0,
            y: 0,
            width: 1,
            height: 1,
            step: 1,
        })
    }

    /// Image-pixel bounds of meshes placed at poses (world from object, mesh): of their
    /// boxes' corners, or with `vertices` of the points
    /// [`HypothesisStage::bound_by_vertices`] kept for a mesh (its corners where none were
    /// kept); None when one is not in front of the camera.
    fn projected_bounds(
        &self,
        boxes: impl Iterator<Item = (Affine3A, usize)>,
        vertices: bool,
    ) -> Option<(Vec2, Vec2)> {
        let k = self.camera.projection.intrinsics(self.width, self.height);
        let camera_from_world = self.camera.world_from_camera.inverse();
        let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
        for (pose, mesh) in boxes {
            let camera_from_object = camera_from_world * pose;
            let mut project = |p: Vec3| {
                let q = camera_from_object.transform_point3(p);
                if q.z <= 1e-3 {
                    return false;
                }
                let px = k.pixel(q);
                lo = lo.min(px);
                hi = hi.max(px);
                true
            };
            let points = self
                .rect_points
                .get(mesh)
                .filter(|p| vertices && !p.is_empty());
            let all_in_front = match points {
                Some(points) => points.iter().all(|&p| project(p)),
                None => {
                    let (blo, bhi) = self.mesh_bounds[mesh];
                    crate::scene::box_corners(blo, bhi).into_iter().all(project)
                }
            };
            if !all_in_front {
                return None;
            }
        }
        Some((lo, hi))
    }

    /// From now on, a hypothesis's screen rectangle (the pixels render_and_score
    /// traces) bounds the projections of its moved meshes' convex hulls' vertices,
    /// `meshes` being the library's source, instead of their boxes' corners: a triangle
    /// in front of the camera covers only pixels within its corners' projections, and
    /// a box's corners stand out of most shapes. Costs a projection per hull vertex and
    /// hypothesis on the host (parry's hull; all vertices where it fails). Only the moved
    /// instances' own meshes get a hull (a large static mesh would cost its hull for
    /// nothing); a mesh given per pose keeps its box's corners. The ROI (`fitted_roi`)
    /// stays the boxes'.
    pub fn bound_by_vertices(&mut self, meshes: &[Mesh]) {
        let moved: Vec<usize> = self.moved.iter().map(|(inst, ..)| inst.mesh).collect();
        self.rect_points = meshes
            .iter()
            .enumerate()
            .map(|(i, m)| match moved.contains(&i) {
                true => hull_vertices(m),
                false => Vec::new(),
            })
            .collect();
    }

    /// The target pixels of `roi` whose rays can meet one hypothesis's moved instances
    /// (their poses and meshes), packed as render_and_score reads them: (x0 | y0 << 16,
    /// x1 | y1 << 16), x1 and y1 exclusive; the whole ROI when a box reaches behind the
    /// camera. Two image pixels of margin keep it conservative.
    fn screen_rect(&self, boxes: impl Iterator<Item = (Affine3A, usize)>, roi: Roi) -> [u32; 2] {
        let (tw, th) = roi.target_size();
        let Some((lo, hi)) = self.projected_bounds(boxes, true) else {
            return [0, tw | (th << 16)];
        };
        target_rect(lo, hi, roi)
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

    /// The raster path's atlas and poses where the method is the rasteriser, sharing
    /// `per` hypotheses per chunk at most; refused where the adapter cannot draw them.
    fn raster_buffers(
        &self,
        gpu: &GpuContext,
        kernels: &GeometryKernels,
        count: u32,
        roi: Roi,
        per: u32,
    ) -> Result<Option<RasterBuffers>, RenderError> {
        if self.method != HypothesisRender::Raster {
            return Ok(None);
        }
        if kernels.raster.is_none() {
            return Err(RenderError::Input(format!(
                "{NO_RASTER} ({})",
                gpu.describe()
            )));
        }
        let layout = AtlasLayout::new(gpu, roi, count, per)?;
        let poses =
            count as u64 * self.moved.len() as u64 * (size_of::<GpuRasterPose>() / 16) as u64;
        Ok(Some(RasterBuffers {
            layout,
            atlas: RasterAtlas::new(gpu, &layout),
            poses: TexelTexture::writable(gpu, "raster poses", poses)?,
            runs: Vec::new(),
        }))
    }

    /// render_and_score's work list and bind group over all `count` hypotheses (`frame`
    /// their uniform), where the device has that kernel. The list holds every block of
    /// every hypothesis at most, and the grid's padding; where that does not fit the
    /// largest texel texture there are none, and the separate kernels run.
    fn fused_buffers(
        &self,
        gpu: &GpuContext,
        kernels: &GeometryKernels,
        count: u32,
        roi: Roi,
        frame: &wgpu::Buffer,
        shared: &ChunkInputs,
    ) -> Option<FusedBuffers> {
        let (tw, th) = roi.target_size();
        let entries = count as u64 * (tw.div_ceil(BLOCK.0) * th.div_ceil(BLOCK.1)) as u64;
        let padding = entries.div_ceil(gpu.limits.max_compute_workgroups_per_dimension as u64);
        let ((_, layout), background) = kernels
            .hypothesis_scores
            .as_ref()
            .zip(self.background.as_ref())?;
        let texels = (entries + padding).max(1).div_ceil(2);
        let tile_list = TexelTexture::writable(gpu, "render_and_score tile list", texels).ok()?;
        let group = bind_texels(
            gpu,
            layout,
            "render_and_score",
            &[
                (1, &self.library.0),
                (2, &self.library.1),
                (3, &self.library.2),
                (6, &self.static_layer.views),
                (13, shared.moved),
                (BACKGROUND_TEXELS, background),
                (TILE_TEXELS, &tile_list),
            ],
            &[(0, frame), (15, shared.counts)],
        );
        Some(FusedBuffers {
            group,
            tile_list,
            grid: (0, 0),
        })
    }

    /// The targets and bind groups of the hypotheses `frame` covers.
    fn chunk(
        &self,
        gpu: &GpuContext,
        kernels: &GeometryKernels,
        frame: GpuTargetFrame,
        shared: &ChunkInputs,
    ) -> Chunk {
        let targets = GeometryTargets::new(gpu, frame, "hypothesis");
        let u = gpu.uniform("hypothesis frame", &frame);
        let fixed = self.static_layer();
        let render = bind_texels(
            gpu,
            &kernels.hypotheses.1,
            "render_hypotheses",
            &[
                (1, &self.library.0),
                (2, &self.library.1),
                (3, &self.library.2),
                (4, &self.static_layer.instances),
                (5, &self.static_layer.tlas),
                (6, &self.static_layer.views),
                (13, shared.moved),
            ],
            &[
                (0, &u),
                (7, &targets.depth),
                (8, &targets.instance),
                (9, &targets.normal),
                (10, &fixed.depth),
                (11, &fixed.instance),
                (12, &fixed.normal),
            ],
        );
        let score = self.score_group(gpu, kernels, "score_hypotheses", &u, &targets.depth, shared);
        let raster = shared.raster.zip(kernels.raster.as_ref()).map(|(r, k)| {
            let draw = bind_with_textures(
                gpu,
                &k.draw.get_bind_group_layout(0),
                "raster_hypotheses",
                &[(0, &u)],
                &[(13, &shared.moved.view), (17, &r.poses.view)],
            );
            let compose = bind_with_textures(
                gpu,
                &k.compose.get_bind_group_layout(0),
                "compose_raster",
                &[
                    (0, &u),
                    (7, &targets.depth),
                    (8, &targets.instance),
                    (9, &targets.normal),
                    (10, &fixed.depth),
                    (11, &fixed.instance),
                    (12, &fixed.normal),
                ],
                &[
                    (13, &shared.moved.view),
                    (17, &r.poses.view),
                    (18, &r.atlas.depth),
                    (19, &r.atlas.moved),
                    (20, &r.atlas.normal),
                ],
            );
            (draw, compose)
        });
        Chunk {
            targets,
            render,
            score,
            raster,
        }
    }

    /// A bind group of the score kernels (`score_hypotheses` and `finish_scores` share
    /// one layout) over hypothesis depths `depth`.
    fn score_group(
        &self,
        gpu: &GpuContext,
        kernels: &GeometryKernels,
        label: &str,
        frame: &wgpu::Buffer,
        depth: &wgpu::Buffer,
        shared: &ChunkInputs,
    ) -> wgpu::BindGroup {
        bind(
            gpu,
            &kernels.score.1,
            label,
            &[
                (0, frame),
                (7, depth),
                (10, &self.static_layer().depth),
                (14, &self.observed),
                (15, shared.counts),
                (16, shared.scores),
            ],
        )
    }

    /// Records the render, score and reduction of every hypothesis, and the copy of
    /// the K scores for [`HypothesisStage::read_scores`], into `encoder`.
    pub fn record(
        &self,
        kernels: &GeometryKernels,
        encoder: &mut wgpu::CommandEncoder,
    ) -> Result<(), RenderError> {
        self.record_render(kernels, encoder)?;
        self.record_score(kernels, encoder)
    }

    /// Records only the render of every hypothesis into its targets.
    pub fn record_render(
        &self,
        kernels: &GeometryKernels,
        encoder: &mut wgpu::CommandEncoder,
    ) -> Result<(), RenderError> {
        let b = self.set_buffers()?;
        if let Some(r) = &b.raster {
            let kr = kernels
                .raster
                .as_ref()
                .ok_or(RenderError::Input(NO_RASTER.into()))?;
            for c in &b.chunks {
                let (draw, compose) = c
                    .raster
                    .as_ref()
                    .ok_or(RenderError::Input("raster bind groups missing".into()))?;
                let frame = &c.targets.frame;
                let (first, n) = (frame.first_image, frame.image_count);
                let draws: Vec<(RasterRange, std::ops::Range<u32>)> = r
                    .runs
                    .iter()
                    .filter_map(|&(m, mesh, h0, h1)| {
                        let (a, z) = (h0.max(first), h1.min(first + n));
                        let range = *self.raster_mesh.2.get(mesh)?;
                        (a < z).then(|| (range, m * n + a - first..m * n + z - first))
                    })
                    .collect();
                r.atlas.record_draws(
                    &kr.draw,
                    draw,
                    (&self.raster_mesh.0, &self.raster_mesh.1),
                    &draws,
                    encoder,
                );
                let groups = tile_groups(frame);
                dispatch_once(encoder, "compose_raster", &kr.compose, compose, groups);
            }
            return Ok(());
        }
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("render_hypotheses"),
            timestamp_writes: None,
        });
        for c in &b.chunks {
            let (x, y) = tile_groups(&c.targets.frame);
            pass.set_bind_group(0, &c.render, &[]);
            if self.method == HypothesisRender::Splat {
                let [clear, depth, id, compose] = &kernels.splat[..] else {
                    return Err(RenderError::Input("the splat kernels are missing".into()));
                };
                let tri_groups = b.max_triangles.div_ceil(64).max(1);
                pass.set_pipeline(clear);
                pass.dispatch_workgroups(x, y, 1);
                pass.set_pipeline(depth);
                pass.dispatch_workgroups(tri_groups, y, 1);
                pass.set_pipeline(id);
                pass.dispatch_workgroups(tri_groups, y, 1);
                pass.set_pipeline(compose);
                pass.dispatch_workgroups(x, y, 1);
            } else {
                pass.set_pipeline(&kernels.hypotheses.0);
                pass.dispatch_workgroups(x, y, 1);
            }
        }
        Ok(())
    }

    /// The buffers of the hypotheses set last.
    fn set_buffers(&self) -> Result<&HypothesisBuffers, RenderError> {
        self.buffers
            .as_ref()
            .ok_or(RenderError::Input("no hypotheses set".into()))
    }

    /// One pass dispatching `pipeline` over every chunk's tiles with its bind group.
    fn dispatch_chunks(
        encoder: &mut wgpu::CommandEncoder,
        label: &str,
        pipeline: &wgpu::ComputePipeline,
        chunks: &[Chunk],
        group: impl Fn(&Chunk) -> Result<&wgpu::BindGroup, RenderError>,
    ) -> Result<(), RenderError> {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(label),
            timestamp_writes: None,
        });
        pass.set_pipeline(pipeline);
        for c in chunks {
            let (x, y) = tile_groups(&c.targets.frame);
            pass.set_bind_group(0, group(c)?, &[]);
            pass.dispatch_workgroups(x, y, 1);
        }
        Ok(())
    }

    /// Records the score and reduction of the rendered targets and the scores' copy.
    pub fn record_score(
        &self,
        kernels: &GeometryKernels,
        encoder: &mut wgpu::CommandEncoder,
    ) -> Result<(), RenderError> {
        let b = self.set_buffers()?;
        encoder.clear_buffer(&b.counts, 0, None);
        Self::dispatch_chunks(
            encoder,
            "score_hypotheses",
            &kernels.score.0,
            &b.chunks,
            |c| Ok(&c.score),
        )?;
        Self::record_finish(b, kernels, encoder);
        Ok(())
    }

    /// Whether [`HypothesisStage::record_scores`] renders and scores in one kernel
    /// here: the walk method on a device with subgroup operations, where the set
    /// hypotheses' work list fits the largest texel texture.
    pub fn fuses_render_and_score(&self, kernels: &GeometryKernels) -> bool {
        self.method == HypothesisRender::Walk
            && kernels.hypothesis_scores.is_some()
            && self.buffers.as_ref().is_none_or(|b| b.fused.is_some())
    }

    /// Records what [`HypothesisStage::record`] does but writes only the K scores, not
    /// the targets: one kernel renders and scores where
    /// [`HypothesisStage::fuses_render_and_score`], else render then score. The scores
    /// are the same either way (integer counts).
    pub fn record_scores(
        &self,
        kernels: &GeometryKernels,
        encoder: &mut wgpu::CommandEncoder,
    ) -> Result<(), RenderError> {
        if !self.fuses_render_and_score(kernels) {
            return self.record(kernels, encoder);
        }
        self.record_fused_counts(kernels, encoder)?;
        let b = self.set_buffers()?;
        Self::record_finish(b, kernels, encoder);
        Ok(())
    }

    /// The fused path's render-and-count pass alone (counts preset to the background
    /// counts first); the bench times it apart from the finish.
    pub fn record_fused_counts(
        &self,
        kernels: &GeometryKernels,
        encoder: &mut wgpu::CommandEncoder,
    ) -> Result<(), RenderError> {
        let b = self.set_buffers()?;
        let (pipeline, _) = kernels
            .hypothesis_scores
            .as_ref()
            .filter(|_| self.fuses_render_and_score(kernels))
            .ok_or(RenderError::Input(
                "render and score fuse only for the walk method on a device with subgroup operations, where the work list fits the largest texel texture".into(),
            ))?;
        let f = b.fused.as_ref().ok_or(RenderError::Input(
            "render_and_score's bind group is missing: the stage was set up with kernels that lack it".into(),
        ))?;
        encoder.copy_buffer_to_buffer(&b.background_counts, 0, &b.counts, 0, b.counts.size());
        if f.grid.0 > 0 {
            dispatch_once(encoder, "render_and_score", pipeline, &f.group, f.grid);
        }
        Ok(())
    }

    /// The counts turned into scores, and the scores' copy for reading back.
    fn record_finish(
        b: &HypothesisBuffers,
        kernels: &GeometryKernels,
        encoder: &mut wgpu::CommandEncoder,
    ) {
        let groups = (b.finish_groups, 1);
        dispatch_once(encoder, "finish_scores", &kernels.finish, &b.finish, groups);
        encoder.copy_buffer_to_buffer(&b.scores, 0, &b.staging, 0, b.scores.size());
    }

    /// The finish and copy of [`HypothesisStage::record_scores`] alone (for timing).
    pub fn record_score_finish(
        &self,
        kernels: &GeometryKernels,
        encoder: &mut wgpu::CommandEncoder,
    ) -> Result<(), RenderError> {
        let b = self.set_buffers()?;
        Self::record_finish(b, kernels, encoder);
        Ok(())
    }

    /// Waits for the recorded work and reads the K scores, hypothesis order.
    pub fn read_scores(&self, gpu: &GpuContext) -> Result<Vec<GpuHypothesisScore>, RenderError> {
        let b = self.set_buffers()?;
        read_buffer(gpu, &b.staging)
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

    /// Records the colour render of the set hypotheses over their ROI into `encoder`:
    /// the tracer's radiance (refraction through glass included) of each hypothesis's
    /// whole scene, only inside the ROI, for transparent objects, which depth cannot
    /// score. `settings` give the shading and samples; their size must be the stage's.
    /// The batch is kept and rewritten in place while K and the ROI stay. The pixels
    /// are ready once `encoder` is submitted.
    pub fn record_colour(
        &mut self,
        gpu: &GpuContext,
        tracer: &Tracer,
        library: &GpuMeshLibrary,
        settings: &RenderSettings,
        encoder: &mut wgpu::CommandEncoder,
    ) -> Result<RenderOutput, RenderError> {
        let roi = self.roi().ok_or(RenderError::Input(
            "set hypotheses before rendering their colour".into(),
        ))?;
        if (settings.width, settings.height) != (self.width, self.height) {
            return Err(RenderError::Input(format!(
                "colour settings of {} x {} for a stage of {} x {}: give the stage's size",
                settings.width, settings.height, self.width, self.height
            )));
        }
        let scenes = self.hypothesis_scenes();
        match &mut self.colour {
            Some(c)
                if c.roi() == roi
                    && c.settings() == settings
                    && c.scene_count() == scenes.len() =>
            {
                c.set_scenes(gpu, tracer, library, &self.mesh_bounds, &scenes)?;
            }
            _ => {
                self.colour = Some(TraceBatch::new(
                    gpu,
                    tracer,
                    library,
                    &self.mesh_bounds,
                    &scenes,
                    settings,
                    roi,
                )?);
            }
        }
        let c = self.colour.as_ref().expect("set above");
        c.record(tracer, encoder);
        Ok(c.output(gpu, encoder))
    }
}

/// K poses around `base` (M poses of rigidly moving instances): hypothesis 0 is `base`
/// itself, every other one the same rigid motion of all M about `centre` (world), a
/// rotation of at most `max_rotation` radians about a uniform random axis and a
/// translation uniform in the ball of radius `max_translation` metres. Seeded: the same
/// seed gives the same poses. Returns K x M poses, hypothesis-major, and the motions.
pub fn perturbed_poses(
    base: &[Affine3A],
    centre: Vec3,
    k: usize,
    max_translation: f32,
    max_rotation: f32,
    seed: u64,
) -> (Vec<Affine3A>, Vec<Affine3A>) {
    use rand_chacha::ChaCha8Rng;
    use rand_core::SeedableRng;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut unit = move || crate::random::unit_f32_of_u32(&mut rng);
    let in_ball = |unit: &mut dyn FnMut() -> f32| loop {
        let v = Vec3::new(unit(), unit(), unit()) * 2.0 - 1.0;
        if v.length_squared() <= 1.0 {
            return v;
        }
    };
    let mut poses = Vec::with_capacity(k * base.len());
    let mut motions = Vec::with_capacity(k);
    for h in 0..k {
        let motion = if h == 0 {
            Affine3A::IDENTITY
        } else {
            let axis = loop {
                let v = in_ball(&mut unit);
                if v.length_squared() > 1e-4 {
                    break v.normalize();
                }
            };
            let angle = unit() * max_rotation;
            let t = in_ball(&mut unit) * max_translation;
            Affine3A::from_translation(centre + t)
                * Affine3A::from_axis_angle(axis, angle)
                * Affine3A::from_translation(-centre)
        };
        poses.extend(base.iter().map(|b| motion * *b));
        motions.push(motion);
    }
    (poses, motions)
}

/// (rotation error in degrees, translation error of `centre` in metres) of the rigid
/// motion `motion` (a pose hypothesis relative to the true pose).
pub fn motion_error(motion: Affine3A, centre: Vec3) -> (f32, f32) {
    let q = glam::Quat::from_mat3a(&motion.matrix3);
    let angle = 2.0 * q.w.abs().min(1.0).acos();
    let moved = motion.transform_point3(centre);
    (angle.to_degrees(), (moved - centre).length())
}

/// One compute pass of one dispatch of `pipeline` over `groups` (x, y) workgroups.
fn dispatch_once(
    encoder: &mut wgpu::CommandEncoder,
    label: &str,
    pipeline: &wgpu::ComputePipeline,
    group: &wgpu::BindGroup,
    (x, y): (u32, u32),
) {
    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: Some(label),
        timestamp_writes: None,
    });
    pass.set_pipeline(pipeline);
    pass.set_bind_group(0, group, &[]);
    pass.dispatch_workgroups(x, y, 1);
}

/// `particle` without its instances `moved` (the static layer's scene), and per moved
/// instance its record, material index and whether that material is a dielectric.
#[allow(clippy::type_complexity)]
fn split_moved(
    particle: &ParticleScene,
    moved: &[usize],
) -> Result<(ParticleScene, Vec<(crate::scene::Instance, u32, bool)>), RenderError> {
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

/// The vertices of `mesh`'s convex hull (a flat mesh's outline), or all its vertices
/// where parry cannot build one (fewer than three points).
fn hull_vertices(mesh: &Mesh) -> Vec<Vec3> {
    use rapier3d::parry::math::Vector3 as P;
    let points: Vec<P> = mesh
        .positions
        .iter()
        .map(|p| P::new(p.x, p.y, p.z))
        .collect();
    match rapier3d::parry::transformation::try_convex_hull(&points) {
        Ok((hull, _)) if !hull.is_empty() => {
            hull.iter().map(|p| Vec3::new(p.x, p.y, p.z)).collect()
        }
        _ => mesh.positions.clone(),
    }
}

/// render_and_score's background texels with the static layer's depth and no
/// observation yet.
fn background_texture(gpu: &GpuContext, static_depth: &[f32]) -> Result<TexelTexture, RenderError> {
    let t = TexelTexture::writable(gpu, "static and observed depths", static_depth.len() as u64)?;
    t.write(gpu, &background_words(static_depth, None));
    Ok(t)
}

/// The host twin of WGSL `score_fields` (`shaders/targets.wgsl`), unpacked: whether a
/// pixel of hypothesis depth `d`, observed depth `o` and static-layer depth `fixed`
/// counts as agree, free space, hypothesis mask, observed mask and both masks.
fn score_fields(d: f32, o: f32, fixed: f32, tol: f32) -> [bool; 5] {
    let hyp = d > 0.0 && (fixed == 0.0 || d < fixed - tol);
    let obs = o > 0.0 && (fixed == 0.0 || o < fixed - tol);
    [
        d > 0.0 && o > 0.0 && (d - o).abs() <= tol,
        d > 0.0 && o > 0.0 && d < o - tol,
        hyp,
        obs,
        hyp && obs,
    ]
}

/// render_and_score's background texels: per image pixel the static layer's depth and
/// the observed depth (0 where none is given), as f32 bits.
fn background_words(static_depth: &[f32], observed: Option<&[f32]>) -> Vec<u32> {
    let mut words = vec![0u32; static_depth.len() * 4];
    for (i, d) in static_depth.iter().enumerate() {
        words[4 * i] = d.to_bits();
        words[4 * i + 1] = observed.map_or(0, |o| o[i].to_bits());
    }
    words
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hull_keeps_the_corners_a_flat_mesh_its_outline_and_two_points_both() {
        let mut corners: Vec<Vec3> = (0..8)
            .map(|c| Vec3::new((c & 1) as f32, ((c >> 1) & 1) as f32, ((c >> 2) & 1) as f32))
            .collect();
        corners.push(Vec3::splat(0.5));
        let cube = Mesh {
            positions: corners.clone(),
            uvs: Vec::new(),
            triangles: Vec::new(),
        };
        let hull = hull_vertices(&cube);
        assert_eq!(hull.len(), 8, "{hull:?}");
        assert!(corners[..8].iter().all(|c| hull.contains(c)));
        // A flat mesh's hull is its outline; two points have none, so both are kept.
        let flat = Mesh {
            positions: corners.iter().map(|p| Vec3::new(p.x, p.y, 0.0)).collect(),
            ..cube
        };
        let outline = hull_vertices(&flat);
        assert_eq!(outline.len(), 4, "{outline:?}");
        assert!(
            outline
                .iter()
                .all(|p| p.z == 0.0 && p.x.fract() == 0.0 && p.y.fract() == 0.0)
        );
        let two = Mesh {
            positions: corners[..2].to_vec(),
            ..flat
        };
        assert_eq!(hull_vertices(&two), two.positions);
    }
}
