//! The fit's score on the GPU (`shaders/fit_score.wgsl`): the hypotheses a
//! [`HypothesisStage`] rendered are scored and summed in the same submission, and only
//! (log-likelihood ratio, visible pixels) per hypothesis is read back. What does not
//! depend on the hypothesis is prepared once per image and explained world
//! ([`GpuFitPixel`], built by the fit's `PoseScorer`).

use super::PerceptionError;
use crate::render::GpuContext;
use crate::render::bind::read_buffer;
use crate::render::geometry::{GeometryKernels, bind};
use crate::render::hypotheses::HypothesisStage;
use crate::render::layout::{GpuFitConstants, GpuFitPixel, GpuTargetFrame};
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
    kernels: &GeometryKernels,
    stage: &HypothesisStage,
    inputs: &FitScoreInputs,
) -> Result<Vec<[f32; 2]>, PerceptionError> {
    let chunks = stage.targets();
    let first = chunks
        .first()
        .ok_or(PerceptionError::Input("no hypotheses set".into()))?
        .frame;
    let count: u32 = chunks.iter().map(|t| t.frame.image_count).sum();
    let sums_bytes = count as u64 * first.roi_height as u64 * 8;
    let limit = gpu.device.limits().max_storage_buffer_binding_size;
    if sums_bytes > limit {
        return Err(PerceptionError::Input(format!(
            "{count} hypotheses over a {} x {} region need {} MiB of row sums; the device binds at most {} MiB: score fewer at once",
            first.roi_width,
            first.roi_height,
            sums_bytes >> 20,
            limit >> 20
        )));
    }
    use wgpu::BufferUsages as U;
    // At least 16 bytes each: a zero-sized binding is invalid, and an empty batch still
    // binds its buffers.
    let row_sums = gpu.buffer("fit row sums", sums_bytes.max(16), U::STORAGE);
    let scores = gpu.buffer(
        "fit scores",
        (count as u64 * 8).max(16),
        U::STORAGE | U::COPY_SRC,
    );
    let staging = gpu.buffer(
        "fit scores readback",
        (count as u64 * 8).max(16),
        U::MAP_READ | U::COPY_DST,
    );
    let layout = &kernels.fit.2;
    let group = |frame: &wgpu::Buffer, depth: &wgpu::Buffer, instance: &wgpu::Buffer| {
        bind(
            gpu,
            layout,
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
    let per_chunk: Vec<_> = chunks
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
    let mut encoder = gpu.device.create_command_encoder(&Default::default());
    stage.record_render(kernels, &mut encoder)?;
    {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("score_fit"),
            timestamp_writes: None,
        });
        pass.set_pipeline(&kernels.fit.0);
        for (g, groups) in &per_chunk {
            pass.set_bind_group(0, g, &[]);
            pass.dispatch_workgroups(*groups, 1, 1);
        }
        pass.set_pipeline(&kernels.fit.1);
        pass.set_bind_group(0, &finish, &[]);
        pass.dispatch_workgroups(count.div_ceil(64), 1, 1);
    }
    encoder.copy_buffer_to_buffer(&scores, 0, &staging, 0, count as u64 * 8);
    gpu.queue.submit([encoder.finish()]);
    let mut out: Vec<[f32; 2]> = read_buffer(gpu, &staging)?;
    out.truncate(count as usize);
    Ok(out)
}
