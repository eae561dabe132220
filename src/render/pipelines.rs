//! Compute pipelines from the project's WGSL files: a bind group layout built from the
//! bindings' numbers (the project's texel-texture bindings as textures, every other one a
//! storage buffer; binding 0 the uniform) and one pipeline per entry point.

use super::bind::storage_entry;
use super::gpu::{GpuContext, SCENE_TEXELS};
use super::layout::GpuTargetFrame;
use super::mesh_library::TexelTexture;
use super::shaders::geometry_source;

/// A uniform buffer of `size` bytes at binding 0.
fn uniform_entry(size: usize) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding: 0,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: wgpu::BufferSize::new(size as u64),
        },
        count: None,
    }
}

/// The pipelines of `file`'s `entry_points` over one layout: binding 0 the frame
/// uniform ([`GpuTargetFrame`]), then `entries` as (binding, read-only).
pub(crate) fn kernel(
    gpu: &GpuContext,
    file: &str,
    entries: &[(u32, bool)],
    entry_points: &[&str],
) -> (Vec<wgpu::ComputePipeline>, wgpu::BindGroupLayout) {
    kernel_with_uniform::<GpuTargetFrame>(gpu, file, entries, entry_points)
}

/// [`kernel`] whose uniform at binding 0 is a `U`.
pub(crate) fn kernel_with_uniform<U>(
    gpu: &GpuContext,
    file: &str,
    entries: &[(u32, bool)],
    entry_points: &[&str],
) -> (Vec<wgpu::ComputePipeline>, wgpu::BindGroupLayout) {
    let mut layout_entries = vec![uniform_entry(std::mem::size_of::<U>())];
    layout_entries.extend(entries.iter().map(|&(b, ro)| {
        if SCENE_TEXELS.contains(&b) || [MOVED_TEXELS, BACKGROUND_TEXELS, TILE_TEXELS].contains(&b)
        {
            TexelTexture::layout_entry(b)
        } else {
            storage_entry(b, ro)
        }
    }));
    let layout = gpu
        .device
        .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(file),
            entries: &layout_entries,
        });
    (kernel_with_layout(gpu, file, &layout, entry_points), layout)
}

/// Pipelines of `file`'s entry points over an existing bind group layout, so that one
/// bind group serves kernels of several files.
pub(crate) fn kernel_with_layout(
    gpu: &GpuContext,
    file: &str,
    layout: &wgpu::BindGroupLayout,
    entry_points: &[&str],
) -> Vec<wgpu::ComputePipeline> {
    let device = &gpu.device;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(file),
        source: wgpu::ShaderSource::Wgsl(geometry_source(file).into()),
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(file),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    entry_points
        .iter()
        .map(|e| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(e),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(e),
                compilation_options: Default::default(),
                cache: None,
            })
        })
        .collect()
}

/// A hypothesis stage's moved instances (6 texels each, rewritten every step): a texel
/// texture at this binding of the hypothesis kernels.
pub(crate) const MOVED_TEXELS: u32 = 13;

/// A hypothesis stage's static-layer and observed depths per image pixel: a texel
/// texture at this binding of render_and_score.
pub(crate) const BACKGROUND_TEXELS: u32 = 18;

/// A kernel's work list, two (u32, u32) entries per texel (WGSL `work_entry`): a texel
/// texture at this binding, not a storage buffer, which lavapipe loads lane by lane
/// (8 % of a geometry render). render_geometry's entries are (image, 8 x 8 tile)
/// (`geometry::covered_tiles`), render_and_score's (hypothesis, 4 x 2 block)
/// (`render/tile_list.rs`).
pub(crate) const TILE_TEXELS: u32 = 31;
