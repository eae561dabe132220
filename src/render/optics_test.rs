//! Runs the WGSL optics functions on the GPU for tests (`shaders/test_optics.wgsl`).

use super::RenderError;
use super::bind::read_buffer;
use super::gpu::GpuContext;
use wgpu::util::DeviceExt;

/// WGSL source of the optics test kernel.
pub fn optics_test_source() -> String {
    [
        include_str!("../../shaders/optics.wgsl"),
        include_str!("../../shaders/test_optics.wgsl"),
    ]
    .join("\n")
}

/// For each `(cos_i, eta)`: `[fresnel, thin slab reflectance, cos_t, sin_t]` as the shader computes them.
pub fn evaluate_optics(gpu: &GpuContext, cases: &[[f32; 2]]) -> Result<Vec<[f32; 4]>, RenderError> {
    let device = &gpu.device;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("test_optics.wgsl"),
        source: wgpu::ShaderSource::Wgsl(optics_test_source().into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("evaluate_optics"),
        layout: None,
        module: &module,
        entry_point: Some("evaluate_optics"),
        compilation_options: Default::default(),
        cache: None,
    });
    let input = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("optics cases"),
        contents: bytemuck::cast_slice(cases),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let size = (cases.len() * 16) as u64;
    let output = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("optics results"),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("optics readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("optics"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: input.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: output.as_entire_binding(),
            },
        ],
    });
    let mut enc = device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups((cases.len() as u32).div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&output, 0, &staging, 0, size);
    gpu.queue.submit([enc.finish()]);
    read_buffer(gpu, &staging)
}
