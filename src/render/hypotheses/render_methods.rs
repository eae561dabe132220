//! The three render methods (trace, splat, raster) and the chunks they dispatch,
//! recorded into the caller's encoder.

use super::Chunk;
use super::HypothesisBuffers;
use super::HypothesisRender;
use super::HypothesisStage;
use super::buffers::{ChunkInputs, FusedBuffers, RasterBuffers, dispatch_once};
use crate::render::RenderError;
use crate::render::bind::bind_with_textures;
use crate::render::geometry::GeometryKernels;
use crate::render::geometry::GeometryTargets;
use crate::render::geometry::Roi;
use crate::render::geometry::bind_texels;
use crate::render::geometry::tile_groups;
use crate::render::gpu::GpuContext;
use crate::render::layout::GpuRasterPose;
use crate::render::layout::GpuTargetFrame;
use crate::render::mesh_library::RasterRange;
use crate::render::mesh_library::TexelTexture;
use crate::render::pipelines::BACKGROUND_TEXELS;
use crate::render::pipelines::TILE_TEXELS;
use crate::render::raster::AtlasLayout;
use crate::render::raster::RasterAtlas;
use crate::render::tile_list::BLOCK;
use std::mem::size_of;

pub(super) const NO_RASTER: &str = "this adapter cannot draw into R32Float and R32Uint colour targets, so hypotheses cannot be rasterised here: use the walk method (--method walk)";

impl HypothesisStage {
    /// The raster path's atlas and poses where the method is the rasteriser, sharing
    /// `per` hypotheses per chunk at most; refused where the adapter cannot draw them.
    pub(super) fn raster_buffers(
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
    pub(super) fn fused_buffers(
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
    pub(super) fn chunk(
        &self,
        gpu: &GpuContext,
        kernels: &GeometryKernels,
        frame: GpuTargetFrame,
        shared: &ChunkInputs,
    ) -> Chunk {
        let targets = GeometryTargets::new(gpu, frame, "hypothesis");
        let u = gpu.uniform("hypothesis frame", &frame);
        let fixed = self.static_layer();
        // The frame, the hypotheses' targets and the static layer: what the walk and the
        // raster's compose both bind.
        let layers = [
            (0, &u),
            (7, &targets.depth),
            (8, &targets.instance),
            (9, &targets.normal),
            (10, &fixed.depth),
            (11, &fixed.instance),
            (12, &fixed.normal),
        ];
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
            &layers,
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
                &layers,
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
    pub(super) fn set_buffers(&self) -> Result<&HypothesisBuffers, RenderError> {
        self.buffers
            .as_ref()
            .ok_or(RenderError::Input("no hypotheses set".into()))
    }

    /// One pass dispatching `pipeline` over every chunk's tiles with its bind group.
    pub(super) fn dispatch_chunks(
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
}
