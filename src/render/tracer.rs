//! The batch tracer: pipeline built once, then per chunk of particle scenes one
//! dispatch per sample pass (stratum). Chunks follow the device's limits: the pixel
//! buffer of a chunk fits one storage binding, workgroups form a 2-D grid. The records
//! of a batch live in a [`TraceBatch`](super::trace_batch::TraceBatch); [`Tracer::render`] makes one for the full frame
//! and submits it.

use super::RenderError;
use super::bind::{read_buffer, storage_entry};
use super::gpu::{GpuContext, SCENE_TEXELS};
use super::layout::{GpuFrame, GpuPixel};
use super::mesh_library::TexelTexture;
use super::roi::Roi;

/// WGSL source of the tracer: the shared math files, then the kernel.
pub fn tracer_source() -> String {
    [
        include_str!("../../shaders/geometry.wgsl"),
        include_str!("../../shaders/scene.wgsl"),
        include_str!("../../shaders/optics.wgsl"),
        include_str!("../../shaders/trace.wgsl"),
    ]
    .join("\n")
}

pub(super) const WORKGROUP: u32 = 64;

/// One chunk's results, left on the GPU for later kernels.
pub struct RenderChunk {
    /// First scene of the batch in this chunk.
    pub first_scene: usize,
    /// Number of scenes.
    pub scene_count: usize,
    /// `scene_count * width * height` [`GpuPixel`]s, scene-major then row-major.
    pub pixels: wgpu::Buffer,
}

/// The rendered batch.
pub struct RenderOutput {
    /// Target width (the image's, unless a region of interest was traced).
    pub width: u32,
    /// Target height.
    pub height: u32,
    /// The region of the image traced; `width` x `height` are its target size.
    pub roi: Roi,
    /// Chunks in scene order.
    pub chunks: Vec<RenderChunk>,
    /// (primary, secondary) ray counters, copied out in the same submission.
    ray_counts: wgpu::Buffer,
    /// Whether the tracer counted rays.
    counted: bool,
}

/// Pipeline and layout of the batch tracer, built once per device.
pub struct Tracer {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    counts_rays: bool,
}

impl Tracer {
    /// The tracer's bind group: `texels` at [`SCENE_TEXELS`], `buffers` at the other
    /// bindings in order; binding 0 (the frames) is bound one frame wide, at a dynamic
    /// offset per sample pass.
    pub(super) fn bind_group(
        &self,
        gpu: &GpuContext,
        texels: [&TexelTexture; 6],
        buffers: &[&wgpu::Buffer],
    ) -> wgpu::BindGroup {
        let numbers = (0u32..).filter(|b| !SCENE_TEXELS.contains(b));
        let mut entries: Vec<_> = buffers
            .iter()
            .zip(numbers)
            .map(|(b, i)| wgpu::BindGroupEntry {
                binding: i,
                resource: if i == 0 {
                    wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: b,
                        offset: 0,
                        size: wgpu::BufferSize::new(std::mem::size_of::<GpuFrame>() as u64),
                    })
                } else {
                    b.as_entire_binding()
                },
            })
            .collect();
        for (binding, t) in SCENE_TEXELS.into_iter().zip(texels) {
            entries.push(wgpu::BindGroupEntry {
                binding,
                resource: wgpu::BindingResource::TextureView(&t.view),
            });
        }
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("tracer"),
            layout: &self.layout,
            entries: &entries,
        })
    }

    /// Compiles the tracer for `gpu`, without ray counters.
    pub fn new(gpu: &GpuContext) -> Tracer {
        Self::build(gpu, false)
    }

    /// Compiles the tracer with its ray counters on (two global atomics per pixel), for
    /// benchmarks and tests that report rays.
    pub fn with_ray_counters(gpu: &GpuContext) -> Tracer {
        Self::build(gpu, true)
    }

    fn build(gpu: &GpuContext, counts_rays: bool) -> Tracer {
        let device = &gpu.device;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("trace.wgsl"),
            source: wgpu::ShaderSource::Wgsl(tracer_source().into()),
        });
        let mut entries = vec![wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: true,
                min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<GpuFrame>() as u64),
            },
            count: None,
        }];
        entries.extend((1..=8).map(|b| {
            if SCENE_TEXELS.contains(&b) {
                TexelTexture::layout_entry(b)
            } else {
                storage_entry(b, true)
            }
        }));
        entries.push(storage_entry(9, false));
        entries.push(storage_entry(10, false));
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("tracer bindings"),
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("tracer"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("render_batch"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("render_batch"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &[("COUNT_RAYS", if counts_rays { 1.0 } else { 0.0 })],
                ..Default::default()
            },
            cache: None,
        });
        Tracer {
            pipeline,
            layout,
            counts_rays,
        }
    }

    /// The most scenes one chunk may hold at `width` x `height` on this device.
    pub fn scenes_per_chunk(gpu: &GpuContext, width: u32, height: u32) -> usize {
        let per_scene = width as u64 * height as u64 * std::mem::size_of::<GpuPixel>() as u64;
        let by_binding = (gpu.max_storage_binding() / per_scene).max(1);
        let max_groups = gpu.limits.max_compute_workgroups_per_dimension as u64;
        let by_groups =
            (max_groups * max_groups * WORKGROUP as u64) / (width as u64 * height as u64);
        by_binding.min(by_groups).max(1) as usize
    }

    /// The compiled `render_batch` pipeline.
    pub(super) fn pipeline(&self) -> &wgpu::ComputePipeline {
        &self.pipeline
    }

    /// Whether this tracer counts rays.
    pub fn counts_rays(&self) -> bool {
        self.counts_rays
    }
}

impl RenderOutput {
    pub(super) fn new(
        width: u32,
        height: u32,
        roi: Roi,
        chunks: Vec<RenderChunk>,
        ray_counts: wgpu::Buffer,
        counted: bool,
    ) -> RenderOutput {
        RenderOutput {
            width,
            height,
            roi,
            chunks,
            ray_counts,
            counted,
        }
    }
}

/// One scene's images read back from the GPU.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneImages {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Linear RGB, row-major from the top-left pixel.
    pub rgb: Vec<[f32; 3]>,
    /// Camera z in metres, 0 where nothing was hit.
    pub depth: Vec<f32>,
    /// glTF node + 1 of the first hit, 0 for background.
    pub instance: Vec<u32>,
    /// World normal of the first hit.
    pub normal: Vec<[f32; 3]>,
}

impl RenderOutput {
    /// (primary, secondary) rays traced: primary counts the pixel-centre rays, secondary the
    /// specular branches and shadow rays. Waits for the batch to finish.
    pub fn ray_counts(&self, gpu: &GpuContext) -> Result<(u64, u64), RenderError> {
        let c: Vec<u32> = read_buffer(gpu, &self.ray_counts)?;
        if !self.counted {
            return Err(RenderError::Input(
                "this tracer does not count rays: build it with Tracer::with_ray_counters".into(),
            ));
        }
        Ok((c[0] as u64, c[1] as u64))
    }

    /// Waits until the batch has been rendered.
    pub fn wait(&self, gpu: &GpuContext) -> Result<(), RenderError> {
        read_buffer::<u32>(gpu, &self.ray_counts).map(|_| ())
    }

    /// Reads every scene back (only for what goes to files or tests).
    pub fn read_all(&self, gpu: &GpuContext) -> Result<Vec<SceneImages>, RenderError> {
        let pps = (self.width * self.height) as usize;
        let mut out = Vec::new();
        for chunk in &self.chunks {
            let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("pixels readback"),
                size: chunk.pixels.size(),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let mut enc = gpu.device.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(&chunk.pixels, 0, &staging, 0, chunk.pixels.size());
            gpu.queue.submit([enc.finish()]);
            let px: Vec<GpuPixel> = read_buffer(gpu, &staging)?;
            for s in px.chunks_exact(pps) {
                out.push(SceneImages {
                    width: self.width,
                    height: self.height,
                    rgb: s
                        .iter()
                        .map(|p| [p.rgb_depth[0], p.rgb_depth[1], p.rgb_depth[2]])
                        .collect(),
                    depth: s.iter().map(|p| p.rgb_depth[3]).collect(),
                    instance: s.iter().map(|p| p.normal_id[3].to_bits()).collect(),
                    normal: s
                        .iter()
                        .map(|p| [p.normal_id[0], p.normal_id[1], p.normal_id[2]])
                        .collect(),
                });
            }
        }
        Ok(out)
    }
}
