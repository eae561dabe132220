//! The tracer as a stage: a batch of particle scenes whose GPU records (frames,
//! materials, instances, top-level BVHs, views, pixels) live across calls, rewritten in
//! place when the scenes change and still fit, and recorded into the caller's encoder.
//! `Tracer::render` makes one and submits it; the hypothesis stage keeps one for its
//! colour renders.

use super::RenderError;
use super::batch::{PackedScenes, ParticleScene, RenderSettings, Shading, pack_scenes};
use super::gpu::GpuContext;
use super::layout::{GpuFrame, GpuPixel};
use super::mesh_library::{GpuMeshLibrary, TexelTexture};
use super::roi::Roi;
use super::tracer::{RenderChunk, RenderOutput, Tracer, WORKGROUP};
use glam::Vec3;

/// One chunk's records and bind group.
struct TraceChunk {
    first_scene: usize,
    scene_count: usize,
    groups: (u32, u32),
    materials: wgpu::Buffer,
    instances: TexelTexture,
    tlas: TexelTexture,
    views: TexelTexture,
    pixels: wgpu::Buffer,
    bind: wgpu::BindGroup,
}

/// Particle scenes rendered by the tracer over one library, at fixed settings and
/// region of interest, with buffers kept between renders.
pub struct TraceBatch {
    settings: RenderSettings,
    roi: Roi,
    spp_side: u32,
    /// [`frame_stride`] of the device.
    stride: u64,
    scene_count: usize,
    chunks: Vec<TraceChunk>,
    counts: wgpu::Buffer,
    counted: bool,
}

/// The frame record of a chunk of `scene_count` scenes traced over `roi` (sample
/// index 0): width and height count the region's target pixels.
fn frame_of(
    settings: &RenderSettings,
    spp_side: u32,
    scene_count: u32,
    groups_x: u32,
    roi: Roi,
) -> GpuFrame {
    let (width, height) = roi.target_size();
    GpuFrame {
        width,
        height,
        spp_side,
        max_bounces: settings.max_bounces,
        shading: match settings.shading {
            Shading::Unlit => 0,
            Shading::Lambert => 1,
        },
        scene_count,
        pixels_per_scene: width * height,
        groups_x,
        sample_index: 0,
        roi_x: roi.x,
        roi_y: roi.y,
        roi_step: roi.step,
        background: settings.background.extend(0.0).into(),
        light_dir: settings
            .light_dir
            .normalize_or_zero()
            .extend(settings.light_irradiance)
            .into(),
        ambient: settings.ambient.extend(0.0).into(),
    }
}

/// Bytes between two frame records of one uniform buffer: the device's uniform offset
/// alignment.
fn frame_stride(gpu: &GpuContext) -> u64 {
    (std::mem::size_of::<GpuFrame>() as u64)
        .next_multiple_of(gpu.limits.min_uniform_buffer_offset_alignment as u64)
}

/// One frame record per sample pass, [`frame_stride`] apart.
fn sample_frames(gpu: &GpuContext, mut frame: GpuFrame, passes: u32) -> Vec<u8> {
    let stride = frame_stride(gpu);
    let mut frames = vec![0u8; (stride * passes as u64) as usize];
    for p in 0..passes {
        frame.sample_index = p;
        let at = (p as u64 * stride) as usize;
        frames[at..at + std::mem::size_of::<GpuFrame>()]
            .copy_from_slice(bytemuck::bytes_of(&frame));
    }
    frames
}

/// Refuses an image whose pixel records would not fit one storage binding, saying how
/// much it would need.
fn check_pixel_buffer(gpu: &GpuContext, width: u32, height: u32) -> Result<(), RenderError> {
    let per_scene = width as u64 * height as u64 * std::mem::size_of::<GpuPixel>() as u64;
    if per_scene > gpu.max_storage_binding() {
        return Err(RenderError::Input(format!(
            "a {width} x {height} image needs {} MiB of pixel buffer; this device ({}) allows {} MiB per binding: render a smaller image",
            per_scene.div_ceil(1 << 20),
            gpu.info.name,
            gpu.max_storage_binding() >> 20
        )));
    }
    Ok(())
}

impl TraceBatch {
    /// Packs and uploads `scenes` over `library` (`mesh_bounds[m]`: mesh m's object box)
    /// for images of `settings`' size, of which only `roi` is traced.
    pub fn new(
        gpu: &GpuContext,
        tracer: &Tracer,
        library: &GpuMeshLibrary,
        mesh_bounds: &[(Vec3, Vec3)],
        scenes: &[ParticleScene],
        settings: &RenderSettings,
        roi: Roi,
    ) -> Result<TraceBatch, RenderError> {
        let spp_side = settings.spp_side()?;
        if settings.width == 0 || settings.height == 0 {
            return Err(RenderError::Input(
                "the image size must be at least 1 x 1".into(),
            ));
        }
        roi.check_within(settings.width, settings.height)?;
        let (tw, th) = roi.target_size();
        check_pixel_buffer(gpu, tw, th)?;
        let per_chunk = Tracer::scenes_per_chunk(gpu, tw, th);
        let counts = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ray counts"),
            size: 8,
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut batch = TraceBatch {
            settings: settings.clone(),
            roi,
            spp_side,
            stride: frame_stride(gpu),
            scene_count: scenes.len(),
            chunks: Vec::new(),
            counts,
            counted: tracer.counts_rays(),
        };
        for (c, chunk) in scenes.chunks(per_chunk).enumerate() {
            let packed = batch.pack(chunk, mesh_bounds)?;
            let made = batch.chunk(gpu, tracer, library, c * per_chunk, chunk.len(), packed)?;
            batch.chunks.push(made);
        }
        Ok(batch)
    }

    fn pack(
        &self,
        scenes: &[ParticleScene],
        mesh_bounds: &[(Vec3, Vec3)],
    ) -> Result<PackedScenes, RenderError> {
        let mut packed = pack_scenes(
            scenes,
            mesh_bounds,
            self.settings.width,
            self.settings.height,
        )?;
        if packed.materials.is_empty() {
            packed.materials.push(Default::default());
        }
        Ok(packed)
    }

    /// The frame records of a chunk of `scene_count` scenes, one per sample pass.
    fn frames(&self, gpu: &GpuContext, scene_count: usize) -> (Vec<u8>, (u32, u32)) {
        let (tw, th) = self.roi.target_size();
        let groups = (scene_count as u64 * tw as u64 * th as u64).div_ceil(WORKGROUP as u64) as u32;
        let groups_x = groups.min(gpu.limits.max_compute_workgroups_per_dimension);
        let groups_y = groups.div_ceil(groups_x);
        let frame = frame_of(
            &self.settings,
            self.spp_side,
            scene_count as u32,
            groups_x,
            self.roi,
        );
        let passes = self.spp_side * self.spp_side;
        (sample_frames(gpu, frame, passes), (groups_x, groups_y))
    }

    fn chunk(
        &self,
        gpu: &GpuContext,
        tracer: &Tracer,
        library: &GpuMeshLibrary,
        first_scene: usize,
        scene_count: usize,
        packed: PackedScenes,
    ) -> Result<TraceChunk, RenderError> {
        use wgpu::util::DeviceExt;
        let (frames, groups) = self.frames(gpu, scene_count);
        let init = |label: &str, bytes: &[u8], usage| {
            gpu.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents: bytes,
                    usage: usage | wgpu::BufferUsages::COPY_DST,
                })
        };
        let frames = init("frames", &frames, wgpu::BufferUsages::UNIFORM);
        let materials = init(
            "materials",
            bytemuck::cast_slice(&packed.materials),
            wgpu::BufferUsages::STORAGE,
        );
        let (views, instances, tlas) = packed.upload_records(gpu)?;
        let pixels = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pixels"),
            size: (scene_count as u64
                * self.roi.target_pixels()
                * std::mem::size_of::<GpuPixel>() as u64)
                .max(4),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let bind = tracer.bind_group(
            gpu,
            [
                &library.nodes,
                &library.triangles,
                &library.meshes,
                &instances,
                &tlas,
                &views,
            ],
            &[&frames, &library.texels, &materials, &pixels, &self.counts],
        );
        Ok(TraceChunk {
            first_scene,
            scene_count,
            groups,
            materials,
            instances,
            tlas,
            views,
            pixels,
            bind,
        })
    }

    /// Replaces the scenes (as many as before) and writes their records into the
    /// chunks' buffers where they fit, remaking only a chunk that outgrew them; the
    /// pixel buffers stay. Returns whether every chunk was rewritten in place.
    pub fn set_scenes(
        &mut self,
        gpu: &GpuContext,
        tracer: &Tracer,
        library: &GpuMeshLibrary,
        mesh_bounds: &[(Vec3, Vec3)],
        scenes: &[ParticleScene],
    ) -> Result<bool, RenderError> {
        if scenes.len() != self.scene_count {
            return Err(RenderError::Input(format!(
                "{} scenes given to a batch of {}: make a new batch for another count",
                scenes.len(),
                self.scene_count
            )));
        }
        let mut in_place = true;
        for c in 0..self.chunks.len() {
            let (first, count) = (self.chunks[c].first_scene, self.chunks[c].scene_count);
            let packed = self.pack(&scenes[first..first + count], mesh_bounds)?;
            let ch = &self.chunks[c];
            let materials: &[u8] = bytemuck::cast_slice(&packed.materials);
            let fits = materials.len() as u64 <= ch.materials.size()
                && ch.instances.holds(bytemuck::cast_slice(&packed.instances))
                && ch.tlas.holds(bytemuck::cast_slice(&packed.tlas))
                && ch.views.holds(bytemuck::cast_slice(&packed.views));
            if fits {
                gpu.queue.write_buffer(&ch.materials, 0, materials);
                ch.instances
                    .write(gpu, bytemuck::cast_slice(&packed.instances));
                ch.tlas.write(gpu, bytemuck::cast_slice(&packed.tlas));
                ch.views.write(gpu, bytemuck::cast_slice(&packed.views));
            } else {
                in_place = false;
                self.chunks[c] = self.chunk(gpu, tracer, library, first, count, packed)?;
            }
        }
        Ok(in_place)
    }

    /// Records every chunk's sample passes into `encoder` (the ray counters cleared
    /// first); the pixels stay on the GPU.
    pub fn record(&self, tracer: &Tracer, encoder: &mut wgpu::CommandEncoder) {
        encoder.clear_buffer(&self.counts, 0, None);
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("render_batch"),
            timestamp_writes: None,
        });
        pass.set_pipeline(tracer.pipeline());
        for ch in &self.chunks {
            for p in 0..self.spp_side * self.spp_side {
                pass.set_bind_group(0, &ch.bind, &[(p as u64 * self.stride) as u32]);
                pass.dispatch_workgroups(ch.groups.0, ch.groups.1, 1);
            }
        }
    }

    /// What the last recorded render wrote, for reading back: the chunks' pixel
    /// buffers (shared handles) and a copy of the ray counters recorded into `encoder`.
    pub fn output(&self, gpu: &GpuContext, encoder: &mut wgpu::CommandEncoder) -> RenderOutput {
        let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ray counts readback"),
            size: 8,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        encoder.copy_buffer_to_buffer(&self.counts, 0, &staging, 0, 8);
        let (width, height) = self.roi.target_size();
        RenderOutput::new(
            width,
            height,
            self.roi,
            self.chunks
                .iter()
                .map(|ch| RenderChunk {
                    first_scene: ch.first_scene,
                    scene_count: ch.scene_count,
                    pixels: ch.pixels.clone(),
                })
                .collect(),
            staging,
            self.counted,
        )
    }

    /// The region every scene is traced over.
    pub fn roi(&self) -> Roi {
        self.roi
    }

    /// The settings it renders with.
    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    /// How many scenes it holds.
    pub fn scene_count(&self) -> usize {
        self.scene_count
    }
}

impl Tracer {
    /// Renders every particle scene of `scenes` over `library` in one submission (a
    /// full-frame [`TraceBatch`]); results stay on the GPU.
    pub fn render(
        &self,
        gpu: &GpuContext,
        library: &GpuMeshLibrary,
        mesh_bounds: &[(glam::Vec3, glam::Vec3)],
        scenes: &[ParticleScene],
        settings: &RenderSettings,
    ) -> Result<RenderOutput, RenderError> {
        let batch = TraceBatch::new(
            gpu,
            self,
            library,
            mesh_bounds,
            scenes,
            settings,
            Roi::full(settings.width, settings.height),
        )?;
        let mut encoder = gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("render batch"),
            });
        batch.record(self, &mut encoder);
        let output = batch.output(gpu, &mut encoder);
        gpu.queue.submit([encoder.finish()]);
        // No wait here: later kernels can read the pixels in place on the same queue.
        Ok(output)
    }
}
