//! The fit's score on the GPU (`shaders/fit_score.wgsl`): the hypotheses a
//! [`HypothesisStage`] rendered are scored and summed in the same submission, and only
//! (log-likelihood ratio, visible pixels) per hypothesis is read back. What does not
//! depend on the hypothesis is prepared once per image and explained world
//! ([`GpuFitPixel`], built by the fit's `PoseScorer`).

use crate::perception::PerceptionError;
use crate::perception::kernels::PerceptionKernels;
use crate::perception::layout::{GpuFitConstants, GpuFitPixel};
use crate::render::GpuContext;
use crate::render::bind::read_buffer;
use crate::render::geometry::bind;
use crate::render::hypotheses::HypothesisStage;
use crate::render::layout::GpuTargetFrame;
use wgpu::util::DeviceExt;

/// The per-pixel evidence and constants of one scorer, uploaded once.
pub struct FitScoreInputs {
    pixels: wgpu::Buffer,
    constants: wgpu::Buffer,
}

impl FitScoreInputs {
    /// Uploads `pixels` (full frame, row-major) and `constants`.
    pub fn new(gpu: &GpuContext, pixels: &[GpuFitPixel], constants: &GpuFitConstants) -> Self {
        let init = |label: &str, contents: &[u8]| {
            gpu.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents,
                    usage: wgpu::BufferUsages::STORAGE,
                })
        };
        FitScoreInputs {
            pixels: init("fit pixels", bytemuck::cast_slice(pixels)),
            constants: init("fit constants", bytemuck::bytes_of(constants)),
        }
    }
}

/// Renders the hypotheses set on `stage`, scores them with `inputs` and sums each on
/// the GPU, in one submission; returns (log-likelihood ratio, visible target pixels)
/// per hypothesis, in order.
pub fn render_and_score(
    gpu: &GpuContext,
    kernels: &PerceptionKernels,
    stage: &HypothesisStage,
    inputs: &FitScoreInputs,
) -> Result<Vec<[f32; 2]>, PerceptionError> {
    let pass = FitScorePass::new(gpu, kernels, stage, inputs)?;
    let mut encoder = gpu.device.create_command_encoder(&Default::default());
    stage.record_render(kernels, &mut encoder)?;
    pass.record(kernels, &mut encoder);
    gpu.queue.submit([encoder.finish()]);
    pass.read(gpu)
}

/// The fit score of a stage's rendered hypotheses as work to record into a caller's
/// encoder after the stage's render: one bind group per target chunk, the finish over
/// all hypotheses, and the buffers the scores come back through.
pub struct FitScorePass {
    per_chunk: Vec<(wgpu::BindGroup, u32)>,
    finish: wgpu::BindGroup,
    count: u32,
    scores: wgpu::Buffer,
    staging: wgpu::Buffer,
}

impl FitScorePass {
    /// Buffers and bind groups for scoring every hypothesis `stage` holds against
    /// `inputs`; refuses a batch whose row sums the device cannot bind.
    pub fn new(
        gpu: &GpuContext,
        kernels: &PerceptionKernels,
        stage: &HypothesisStage,
        inputs: &FitScoreInputs,
    ) -> Result<FitScorePass, PerceptionError> {
        let chunks = stage.targets();
        let first = chunks
            .first()
            .ok_or(PerceptionError::Input("no hypotheses set".into()))?
            .frame;
        let count: u32 = chunks.iter().map(|t| t.frame.image_count).sum();
        let sums_bytes = row_sums_bytes(gpu, count, &first)?;
        use wgpu::BufferUsages as U;
        // At least 16 bytes each: a zero-sized binding is invalid, and an empty batch
        // still binds its buffers.
        let row_sums = gpu.buffer("fit row sums", sums_bytes.max(16), U::STORAGE);
        let score_bytes = (count as u64 * 8).max(16);
        let scores = gpu.buffer("fit scores", score_bytes, U::STORAGE | U::COPY_SRC);
        let staging = gpu.buffer(
            "fit scores readback",
            score_bytes,
            U::MAP_READ | U::COPY_DST,
        );
        let group = |frame: &wgpu::Buffer, depth: &wgpu::Buffer, instance: &wgpu::Buffer| {
            bind(
                gpu,
                &kernels.fit.2,
                "score_fit",
                &[
                    (0, frame),
                    (7, depth),
                    (8, instance),
                    (21, &inputs.pixels),
                    (22, &inputs.constants),
                    (23, &row_sums),
                    (24, &scores),
                ],
            )
        };
        let per_chunk = chunks
            .iter()
            .map(|t| {
                let u = gpu.uniform("fit frame", &t.frame);
                let rows = t.frame.image_count * t.frame.roi_height;
                (group(&u, &t.depth, &t.instance), rows.div_ceil(64))
            })
            .collect();
        let all = GpuTargetFrame {
            first_image: 0,
            image_count: count,
            ..first
        };
        let finish = group(
            &gpu.uniform("fit frame", &all),
            &chunks[0].depth,
            &chunks[0].instance,
        );
        Ok(FitScorePass {
            per_chunk,
            finish,
            count,
            scores,
            staging,
        })
    }

    /// Records the score's passes and the copy of the scores for reading back.
    pub fn record(&self, kernels: &PerceptionKernels, encoder: &mut wgpu::CommandEncoder) {
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("score_fit"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&kernels.fit.0);
            for (g, groups) in &self.per_chunk {
                pass.set_bind_group(0, g, &[]);
                pass.dispatch_workgroups(*groups, 1, 1);
            }
            pass.set_pipeline(&kernels.fit.1);
            pass.set_bind_group(0, &self.finish, &[]);
            pass.dispatch_workgroups(self.count.div_ceil(64), 1, 1);
        }
        encoder.copy_buffer_to_buffer(&self.scores, 0, &self.staging, 0, self.count as u64 * 8);
    }

    /// Per hypothesis, its (log-likelihood ratio, visible pixels), once the recorded
    /// work was submitted.
    pub fn read(&self, gpu: &GpuContext) -> Result<Vec<[f32; 2]>, PerceptionError> {
        let mut out: Vec<[f32; 2]> = read_buffer(gpu, &self.staging)?;
        out.truncate(self.count as usize);
        Ok(out)
    }
}

/// Bytes of the row sums `count` hypotheses over `frame`'s region need; refuses more
/// than the device binds.
fn row_sums_bytes(
    gpu: &GpuContext,
    count: u32,
    frame: &GpuTargetFrame,
) -> Result<u64, PerceptionError> {
    let sums_bytes = count as u64 * frame.roi_height as u64 * 8;
    let limit = gpu.device.limits().max_storage_buffer_binding_size;
    if sums_bytes > limit {
        return Err(PerceptionError::Input(format!(
            "{count} hypotheses over a {} x {} region need {} MiB of row sums; the device binds at most {} MiB: score fewer at once",
            frame.roi_width,
            frame.roi_height,
            sums_bytes >> 20,
            limit >> 20
        )));
    }
    Ok(sums_bytes)
}
