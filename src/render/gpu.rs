//! Device set-up in one place: adapter choice, device limits, and the clear error when
//! no adapter exists. Work functions take `&GpuContext` so tests can share one device.

/// No usable GPU adapter, or the device could not be created.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter matched.
    #[error(
        "no GPU adapter found{0}. On Debian/Ubuntu install Mesa's CPU Vulkan driver lavapipe: \
         `sudo apt-get install -y mesa-vulkan-drivers` (or set WGPU_ADAPTER_NAME / WGPU_BACKEND to pick another adapter)"
    )]
    NoAdapter(String),
    /// The adapter refused the device.
    #[error("the adapter '{0}' could not create a device: {1}")]
    Device(String, String),
    /// The device ran out of memory, or refused a buffer or dispatch as too large, while
    /// doing what the first field names.
    #[error(
        "the GPU could not {0}: {1}; ask for less (fewer hypotheses or particles, smaller images)"
    )]
    OutOfMemory(String, String),
}

/// The format of the records every kernel that traces reads (`TexelTexture`).
pub const TEXEL_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Uint;

/// Most read-only storage textures one shader stage binds: the six of the scene
/// (`SCENE_TEXELS`) and one more (a hypothesis stage's moved instances, or
/// render_geometry's work list); render_and_score binds four of the scene's, the moved
/// instances, the background and its work list.
pub const TEXEL_TEXTURES_PER_STAGE: u32 = SCENE_TEXELS.len() as u32 + 1;

/// The library's nodes, triangles and mesh records (1, 2, 3), the views' instances,
/// top-level BVHs and views (4, 5, 6): texel textures at these bindings of every kernel
/// that traces (`shaders/scene.wgsl`).
pub(crate) const SCENE_TEXELS: [u32; 6] = [1, 2, 3, 4, 5, 6];

/// Whether a device with `limits` and these format features of [`TEXEL_FORMAT`] can run
/// the kernels that trace; the error says what is missing.
pub fn texel_support(
    limits: &wgpu::Limits,
    flags: wgpu::TextureFormatFeatureFlags,
) -> Result<(), String> {
    if !flags.contains(wgpu::TextureFormatFeatureFlags::STORAGE_READ_ONLY) {
        return Err(format!(
            "the ray tracing kernels read scene records from read-only {TEXEL_FORMAT:?} storage textures, which this device does not support"
        ));
    }
    let have = limits.max_storage_textures_per_shader_stage;
    if have < TEXEL_TEXTURES_PER_STAGE {
        return Err(format!(
            "the ray tracing kernels bind {TEXEL_TEXTURES_PER_STAGE} storage textures per shader stage; this device allows {have}"
        ));
    }
    Ok(())
}

/// The adapter, device, queue and limits every GPU kernel runs on.
pub struct GpuContext {
    /// The chosen adapter.
    pub adapter: wgpu::Adapter,
    /// The logical device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The limits the device was created with (the adapter's own).
    pub limits: wgpu::Limits,
    /// Adapter name, driver and type.
    pub info: wgpu::AdapterInfo,
}

impl GpuContext {
    /// Picks an adapter (honouring `WGPU_ADAPTER_NAME` and `WGPU_BACKEND`) and creates a
    /// device with the adapter's full limits; refused where [`texel_support`] fails.
    pub fn new() -> Result<GpuContext, GpuError> {
        pollster::block_on(Self::new_async())
    }

    async fn new_async() -> Result<GpuContext, GpuError> {
        let mut descriptor = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        // OpenGL only where asked for: its GLSL back end rejects the kernels (seen on a
        // machine without a Vulkan driver, where wgpu fell back to llvmpipe's GL and the
        // first pipeline failed), so the missing driver's error below is the clearer one.
        if std::env::var_os("WGPU_BACKEND").is_none() {
            descriptor.backends = wgpu::Backends::PRIMARY;
        }
        let instance = wgpu::Instance::new(descriptor);
        let adapter = wgpu::util::initialize_adapter_from_env_or_default(&instance, None)
            .await
            .map_err(|e| {
                let hint = std::env::var("WGPU_ADAPTER_NAME")
                    .map(|n| format!(" matching WGPU_ADAPTER_NAME='{n}'"))
                    .unwrap_or_default();
                GpuError::NoAdapter(format!("{hint} ({e})"))
            })?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let texel_format = adapter.get_texture_format_features(TEXEL_FORMAT);
        texel_support(&limits, texel_format.flags)
            .map_err(|e| GpuError::Device(info.name.clone(), e))?;
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("naivphys"),
                // Subgroup operations where the adapter has them: the fused hypothesis
                // kernel sums its counts with them (`GeometryKernels::hypothesis_scores`).
                required_features: adapter.features() & wgpu::Features::SUBGROUP,
                required_limits: limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| GpuError::Device(info.name.clone(), e.to_string()))?;
        Ok(GpuContext {
            adapter,
            device,
            queue,
            limits,
            info,
        })
    }

    /// The largest buffer a single storage binding may cover, in bytes.
    pub fn max_storage_binding(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
    }

    /// Runs `work` with wgpu's out-of-memory and validation errors caught (error scopes)
    /// instead of wgpu's default of panicking: an allocation too large for the device
    /// becomes [`GpuError::OutOfMemory`] naming `what`, and wins over the error `work`
    /// itself returned because of it.
    pub fn catching_errors<T, E: From<GpuError>>(
        &self,
        what: &str,
        work: impl FnOnce() -> Result<T, E>,
    ) -> Result<T, E> {
        let memory = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = work();
        let invalid = pollster::block_on(validation.pop());
        let oom = pollster::block_on(memory.pop());
        match oom.or(invalid) {
            Some(e) => Err(GpuError::OutOfMemory(what.to_string(), e.to_string()).into()),
            None => result,
        }
    }

    /// The device memory a command may plan to use, bytes: for a CPU adapter (lavapipe)
    /// half the host memory available now; for others the 8 GiB that every current
    /// discrete GPU has (wgpu does not tell a device's memory).
    pub fn memory_budget(&self) -> u64 {
        const GIB: u64 = 1 << 30;
        if self.info.device_type != wgpu::DeviceType::Cpu {
            return 8 * GIB;
        }
        std::fs::read_to_string("/proc/meminfo")
            .ok()
            .and_then(|m| {
                m.lines()
                    .find(|l| l.starts_with("MemAvailable:"))
                    .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
            })
            .map_or(4 * GIB, |kib| kib * 1024 / 2)
    }

    /// One line describing the adapter, for logs and benchmark tables.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?}, {})",
            self.info.name, self.info.device_type, self.info.backend, self.info.driver_info
        )
    }

    /// An uninitialised buffer of `size` bytes.
    pub fn buffer(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        })
    }

    /// A uniform buffer holding `value`.
    pub fn uniform<T: bytemuck::Pod>(&self, label: &str, value: &T) -> wgpu::Buffer {
        use wgpu::util::DeviceExt;
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::bytes_of(value),
                usage: wgpu::BufferUsages::UNIFORM,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wgpu::TextureFormatFeatureFlags as F;

    #[test]
    fn a_device_without_enough_storage_textures_is_refused_with_the_numbers() {
        let mut limits = wgpu::Limits::defaults();
        limits.max_storage_textures_per_shader_stage = 4;
        let e = texel_support(&limits, F::STORAGE_READ_ONLY).unwrap_err();
        assert!(e.contains("bind 7") && e.contains("allows 4"), "{e}");
        limits.max_storage_textures_per_shader_stage = 7;
        assert_eq!(texel_support(&limits, F::STORAGE_READ_ONLY), Ok(()));
        let e = texel_support(&limits, F::FILTERABLE).unwrap_err();
        assert!(e.contains("read-only Rgba32Uint storage textures"), "{e}");
    }
}
