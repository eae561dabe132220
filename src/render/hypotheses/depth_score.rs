//! The bench's depth score: hypotheses scored against an observed depth image on the
//! device, fused with the render where the device has subgroups.

use super::HypothesisBuffers;
use super::HypothesisRender;
use super::HypothesisStage;
use super::buffers::{COUNTS, ChunkInputs, background_words, dispatch_once};
use crate::render::RenderError;
use crate::render::bind::read_buffer;
use crate::render::geometry::GeometryKernels;
use crate::render::geometry::bind;
use crate::render::gpu::GpuContext;
use crate::render::layout::GpuHypothesisScore;

/// The host twin of WGSL `score_fields` (`shaders/targets.wgsl`), unpacked: whether a
/// pixel of hypothesis depth `d`, observed depth `o` and static-layer depth `fixed`
/// counts as agree, free space, hypothesis mask, observed mask and both masks.
pub(super) fn score_fields(d: f32, o: f32, fixed: f32, tol: f32) -> [bool; 5] {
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

impl HypothesisStage {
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
    pub(super) fn write_background_counts(&self, gpu: &GpuContext, b: &HypothesisBuffers) {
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

    /// A bind group of the score kernels (`score_hypotheses` and `finish_scores` share
    /// one layout) over hypothesis depths `depth`.
    pub(super) fn score_group(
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
    pub(super) fn record_finish(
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
}
