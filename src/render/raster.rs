//! Hypotheses by rasterisation (`shaders/raster.wgsl`): the moved instances of every
//! hypothesis of a chunk drawn by one instanced draw into an atlas with a tile per
//! hypothesis, then merged with the static layer into the stage's typed targets. The
//! projection puts a fragment's sample point at the ray tracer's pixel centre, so the
//! targets are the walk's up to triangle edges and depth rounding.

use super::RenderError;
use super::gpu::GpuContext;
use super::layout::GpuRasterPose;
use super::mesh_library::RasterRange;
use super::roi::Roi;
use crate::scene::Intrinsics;
use glam::{Affine3A, Mat4, Vec3, Vec4};

/// Nearest camera depth drawn, metres (the depth buffer stores 1 - near / z).
pub const NEAR: f32 = 1e-3;

/// Atlas pixels one chunk may use: four 4-byte attachments per pixel, 256 MiB in all.
const MAX_ATLAS_PIXELS: u64 = 16 << 20;

/// Clip space of an atlas of `atlas` pixels from the camera (OpenCV frame), for the
/// tile at `tile` (atlas pixels) that shows `roi` of an image with intrinsics `k`.
/// Target pixel (i, j) of the tile samples image point roi_x + i step + step / 2 + 0.5
/// (the ray tracer's pixel centre), which lands on the fragment centre tile + i + 0.5.
/// clip.w is the camera depth; depth is 1 - NEAR / z.
pub fn clip_from_camera(k: Intrinsics, roi: Roi, tile: (u32, u32), atlas: (u32, u32)) -> Mat4 {
    let s = roi.step.max(1) as f32;
    let (w, h) = (atlas.0 as f32, atlas.1 as f32);
    let ox = roi.x as f32 + (roi.step / 2) as f32 + 0.5;
    let oy = roi.y as f32 + (roi.step / 2) as f32 + 0.5;
    // Atlas pixel x = tile.0 + 0.5 + (u - ox) / s with u = fx x / z + cx; likewise y.
    let ax = (k.cx - ox) / s + tile.0 as f32 + 0.5;
    let ay = (k.cy - oy) / s + tile.1 as f32 + 0.5;
    Mat4::from_cols(
        Vec4::new(2.0 * k.fx / (s * w), 0.0, 0.0, 0.0),
        Vec4::new(0.0, -2.0 * k.fy / (s * h), 0.0, 0.0),
        Vec4::new(2.0 * ax / w - 1.0, 1.0 - 2.0 * ay / h, 1.0, 1.0),
        Vec4::new(0.0, 0.0, -NEAR, 0.0),
    )
}

/// How hypotheses of one ROI are laid out in atlases: `cols` tiles per row, at most
/// `per_chunk` hypotheses (and `rows` rows) per atlas.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AtlasLayout {
    /// Tiles per atlas row.
    pub cols: u32,
    /// Tile rows of the atlas.
    pub rows: u32,
    /// Hypotheses per atlas (and per chunk of the stage).
    pub per_chunk: u32,
    /// Tile size in atlas pixels (the ROI's target size).
    pub tile: (u32, u32),
}

impl AtlasLayout {
    /// The layout for `count` hypotheses of `roi`, at most `limit` per chunk, within the
    /// device's largest 2D texture and `MAX_ATLAS_PIXELS`.
    pub fn new(
        gpu: &GpuContext,
        roi: Roi,
        count: u32,
        limit: u32,
    ) -> Result<AtlasLayout, RenderError> {
        let (tw, th) = roi.target_size();
        let max = gpu.limits.max_texture_dimension_2d;
        if tw > max || th > max {
            return Err(RenderError::Input(format!(
                "a {tw} x {th} ROI does not fit the device's largest texture ({max} pixels a side)"
            )));
        }
        let by_memory = (MAX_ATLAS_PIXELS / (tw as u64 * th as u64)).max(1) as u32;
        let per_chunk = count.min(limit).min(by_memory).max(1);
        let cols = per_chunk.min(max / tw).max(1);
        let rows = per_chunk.div_ceil(cols).min(max / th);
        Ok(AtlasLayout {
            cols,
            rows,
            per_chunk: per_chunk.min(cols * rows),
            tile: (tw, th),
        })
    }

    /// Atlas size in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.cols * self.tile.0, self.rows * self.tile.1)
    }

    /// Top-left atlas pixel of hypothesis `h`'s tile.
    pub fn tile_origin(&self, h: u32) -> (u32, u32) {
        let n = h % self.per_chunk;
        ((n % self.cols) * self.tile.0, (n / self.cols) * self.tile.1)
    }
}

/// The raster records of K x M poses (hypothesis-major) seen through a camera at
/// `world_from_camera` with intrinsics `k`.
pub fn raster_poses(
    world_from_camera: Affine3A,
    k: Intrinsics,
    roi: Roi,
    layout: &AtlasLayout,
    world_from_object: &[Affine3A],
    moved_count: usize,
) -> Vec<GpuRasterPose> {
    let atlas = layout.size();
    let camera_from_world = world_from_camera.inverse();
    let eye = Vec3::from(world_from_camera.translation)
        .extend(1.0)
        .to_array();
    world_from_object
        .iter()
        .enumerate()
        .map(|(n, pose)| {
            let (x, y) = layout.tile_origin((n / moved_count) as u32);
            let clip =
                clip_from_camera(k, roi, (x, y), atlas) * Mat4::from(camera_from_world * *pose);
            GpuRasterPose {
                clip_from_object: clip.to_cols_array_2d(),
                world_from_object: super::layout::affine_rows(*pose),
                eye,
                tile: [
                    x as f32,
                    y as f32,
                    (x + layout.tile.0) as f32,
                    (y + layout.tile.1) as f32,
                ],
            }
        })
        .collect()
}

/// The atlas a chunk draws into: camera depth, moved instance, normal, depth buffer.
pub struct RasterAtlas {
    /// Camera depth (R32Float, 0 where nothing was drawn).
    pub depth: wgpu::TextureView,
    /// Which of the hypothesis's moved instances was drawn (R32Uint).
    pub moved: wgpu::TextureView,
    /// World normal, packed as the targets' (R32Uint).
    pub normal: wgpu::TextureView,
    /// The rasteriser's depth buffer.
    pub zbuffer: wgpu::TextureView,
}

impl RasterAtlas {
    /// Allocates an atlas for `layout`.
    pub fn new(gpu: &GpuContext, layout: &AtlasLayout) -> RasterAtlas {
        let (width, height) = layout.size();
        let texture = |label: &str, format: wgpu::TextureFormat, sampled: bool| {
            let mut usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
            if sampled {
                usage |= wgpu::TextureUsages::TEXTURE_BINDING;
            }
            gpu.device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: wgpu::Extent3d {
                        width,
                        height,
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
                .create_view(&Default::default())
        };
        RasterAtlas {
            depth: texture("atlas depth", wgpu::TextureFormat::R32Float, true),
            moved: texture("atlas moved instance", wgpu::TextureFormat::R32Uint, true),
            normal: texture("atlas normal", wgpu::TextureFormat::R32Uint, true),
            zbuffer: texture("atlas z-buffer", wgpu::TextureFormat::Depth32Float, false),
        }
    }

    /// Records one render pass: per draw (mesh range, instance range) an instanced,
    /// indexed draw from the library's raster buffers, with `bind_group` over the draw
    /// pipeline's layout.
    pub fn record_draws(
        &self,
        pipeline: &wgpu::RenderPipeline,
        bind_group: &wgpu::BindGroup,
        (vertices, indices): (&wgpu::Buffer, &wgpu::Buffer),
        draws: &[(RasterRange, std::ops::Range<u32>)],
        encoder: &mut wgpu::CommandEncoder,
    ) {
        let clear = |view| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("raster_hypotheses"),
            color_attachments: &[clear(&self.depth), clear(&self.moved), clear(&self.normal)],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.zbuffer,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, bind_group, &[]);
        pass.set_vertex_buffer(0, vertices.slice(..));
        pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
        for (range, instances) in draws {
            if range.index_count > 0 && !instances.is_empty() {
                let first = range.first_index;
                pass.draw_indexed(
                    first..first + range.index_count,
                    range.base_vertex,
                    instances.clone(),
                );
            }
        }
    }
}

/// The draw pipeline (`raster_vertex`, `raster_fragment`) and `compose_raster`, each
/// with the bind group layout the shader implies.
pub struct RasterKernels {
    pub(crate) draw: wgpu::RenderPipeline,
    pub(crate) compose: wgpu::ComputePipeline,
}

impl RasterKernels {
    /// Whether `gpu` can draw into the atlas's R32Float and R32Uint colour targets (an
    /// OpenGL adapter, for one, may not).
    pub fn supported(gpu: &GpuContext) -> bool {
        [wgpu::TextureFormat::R32Float, wgpu::TextureFormat::R32Uint]
            .iter()
            .all(|&f| {
                gpu.adapter
                    .get_texture_format_features(f)
                    .allowed_usages
                    .contains(wgpu::TextureUsages::RENDER_ATTACHMENT)
            })
    }

    /// Compiles the raster kernels for `gpu`, or `None` where it cannot draw into the
    /// atlas ([`RasterKernels::supported`]).
    pub fn new(gpu: &GpuContext) -> Option<RasterKernels> {
        if !Self::supported(gpu) {
            return None;
        }
        let device = &gpu.device;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("raster"),
            source: wgpu::ShaderSource::Wgsl(super::shaders::geometry_source("raster").into()),
        });
        let target = |format| {
            Some(wgpu::ColorTargetState {
                format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })
        };
        let draw = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("raster_hypotheses"),
            layout: None,
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("raster_vertex"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: 12,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &[wgpu::VertexAttribute {
                        format: wgpu::VertexFormat::Float32x3,
                        offset: 0,
                        shader_location: 0,
                    }],
                })],
            },
            primitive: wgpu::PrimitiveState {
                // The ray tracer hits both sides of a triangle.
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: wgpu::TextureFormat::Depth32Float,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("raster_fragment"),
                compilation_options: Default::default(),
                targets: &[
                    target(wgpu::TextureFormat::R32Float),
                    target(wgpu::TextureFormat::R32Uint),
                    target(wgpu::TextureFormat::R32Uint),
                ],
            }),
            multiview_mask: None,
            cache: None,
        });
        let compose = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("compose_raster"),
            layout: None,
            module: &module,
            entry_point: Some("compose_raster"),
            compilation_options: Default::default(),
            cache: None,
        });
        Some(RasterKernels { draw, compose })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn project(m: Mat4, p: Vec3) -> (f32, f32, f32) {
        let c = m * p.extend(1.0);
        (c.x / c.w, c.y / c.w, c.w)
    }

    #[test]
    fn a_target_pixel_centre_lands_on_its_fragment_centre() {
        let k = Intrinsics {
            fx: 100.0,
            fy: 110.0,
            cx: 80.0,
            cy: 60.0,
        };
        let roi = Roi {
            x: 20,
            y: 10,
            width: 64,
            height: 48,
            step: 2,
        };
        let (tw, th) = roi.target_size();
        let atlas = (5 * tw, 3 * th);
        let tile = (2 * tw, th);
        let m = clip_from_camera(k, roi, tile, atlas);
        // Target pixel (3, 4) samples image point (20 + 6 + 1 + 0.5, 10 + 8 + 1 + 0.5).
        let (u, v) = (27.5, 19.5);
        let z = 0.8;
        let p = Vec3::new((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
        let (nx, ny, w) = project(m, p);
        let fx = (nx + 1.0) * 0.5 * atlas.0 as f32;
        let fy = (1.0 - ny) * 0.5 * atlas.1 as f32;
        assert!((fx - (tile.0 as f32 + 3.5)).abs() < 1e-3, "{fx}");
        assert!((fy - (tile.1 as f32 + 4.5)).abs() < 1e-3, "{fy}");
        assert!((w - z).abs() < 1e-6);
        let depth = (m * p.extend(1.0)).z / w;
        assert!((depth - (1.0 - NEAR / z)).abs() < 1e-6);
    }
}
