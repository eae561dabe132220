//! The GPU toolkit the kernels share: storage entries of bind group layouts, bind
//! groups over buffers and texel textures, and buffers read back.

use super::RenderError;
use super::gpu::GpuContext;

/// A compute-stage storage binding of a bind group layout.
pub fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// A bind group over `layout` of buffers and texture views.
pub fn bind_with_textures(
    gpu: &GpuContext,
    layout: &wgpu::BindGroupLayout,
    label: &str,
    buffers: &[(u32, &wgpu::Buffer)],
    views: &[(u32, &wgpu::TextureView)],
) -> wgpu::BindGroup {
    let mut entries: Vec<_> = buffers
        .iter()
        .map(|&(binding, b)| wgpu::BindGroupEntry {
            binding,
            resource: b.as_entire_binding(),
        })
        .collect();
    entries.extend(views.iter().map(|&(binding, v)| wgpu::BindGroupEntry {
        binding,
        resource: wgpu::BindingResource::TextureView(v),
    }));
    gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

/// Maps a MAP_READ buffer and copies it out.
pub fn read_buffer<T: bytemuck::Pod>(
    gpu: &GpuContext,
    buffer: &wgpu::Buffer,
) -> Result<Vec<T>, RenderError> {
    let slice = buffer.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    gpu.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| RenderError::Device(format!("GPU poll failed: {e}")))?;
    rx.recv()
        .map_err(|e| RenderError::Device(format!("the GPU buffer map was dropped: {e}")))?
        .map_err(|e| RenderError::Device(format!("cannot map GPU buffer: {e}")))?;
    let data = slice
        .get_mapped_range()
        .map_err(|e| RenderError::Device(format!("cannot read GPU buffer: {e:?}")))?;
    let out = bytemuck::cast_slice(&data).to_vec();
    drop(data);
    buffer.unmap();
    Ok(out)
}
