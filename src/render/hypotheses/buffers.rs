//! The hypothesis stage's device buffers and the helpers that fill them: the culled
//! library of a camera, the raster and fused paths' buffers, what every chunk shares,
//! the static layer's background texture and the score's counters.

use crate::render::RenderError;
use crate::render::gpu::GpuContext;
use crate::render::layout::{GpuBvhNode, GpuMesh, GpuTriangle};
use crate::render::mesh_library::TexelTexture;
use crate::render::raster::{AtlasLayout, RasterAtlas};
use crate::render::tile_list::{NO_ENTRY, block_entries, entry_grid};

/// What [`HypothesisStage::cull_back_faces`] keeps: the library's nodes (threaded for the
/// camera), triangles and mesh records as uploaded, each step's textures written from
/// them, and which meshes qualify.
pub(super) struct BackFaceCulling {
    pub(super) original: (Vec<GpuBvhNode>, Vec<GpuTriangle>, Vec<GpuMesh>),
    pub(super) eligible: Vec<bool>,
    /// Triangles the last step left out.
    pub(super) left_out: usize,
}

pub(super) struct RasterBuffers {
    pub(super) layout: AtlasLayout,
    pub(super) atlas: RasterAtlas,
    pub(super) poses: TexelTexture,
    /// Runs of hypotheses whose moved instance m has the same mesh:
    /// (m, mesh, first hypothesis, end), set with the poses.
    pub(super) runs: Vec<(u32, usize, u32, u32)>,
}

pub(super) struct FusedBuffers {
    pub(super) group: wgpu::BindGroup,
    pub(super) tile_list: TexelTexture,
    pub(super) grid: (u32, u32),
}

impl FusedBuffers {
    /// Writes the step's work list for hypotheses with screen rectangles `rects`, padded
    /// to the grid it is dispatched as.
    pub(super) fn write_work_list(
        &mut self,
        gpu: &GpuContext,
        rects: &[[u32; 2]],
    ) -> Result<(), RenderError> {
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
pub(super) struct ChunkInputs<'a> {
    pub(super) moved: &'a TexelTexture,
    pub(super) counts: &'a wgpu::Buffer,
    pub(super) scores: &'a wgpu::Buffer,
    pub(super) raster: Option<&'a RasterBuffers>,
}

/// One compute pass of one dispatch of `pipeline` over `groups` (x, y) workgroups.
pub(super) fn dispatch_once(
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

/// Counters per hypothesis in the score kernel (WGSL `COUNTS`).
pub(super) const COUNTS: u64 = 8;

/// render_and_score's background texels with the static layer's depth and no
/// observation yet.
pub(super) fn background_texture(
    gpu: &GpuContext,
    static_depth: &[f32],
) -> Result<TexelTexture, RenderError> {
    let t = TexelTexture::writable(gpu, "static and observed depths", static_depth.len() as u64)?;
    t.write(gpu, &background_words(static_depth, None));
    Ok(t)
}

/// render_and_score's background texels: per image pixel the static layer's depth and
/// the observed depth (0 where none is given), as f32 bits.
pub(super) fn background_words(static_depth: &[f32], observed: Option<&[f32]>) -> Vec<u32> {
    let mut words = vec![0u32; static_depth.len() * 4];
    for (i, d) in static_depth.iter().enumerate() {
        words[4 * i] = d.to_bits();
        words[4 * i + 1] = observed.map_or(0, |o| o[i].to_bits());
    }
    words
}
