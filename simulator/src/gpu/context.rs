//! The wgpu device and the four compute pipelines of the simulator's kernels
//! (`shaders/sim_scene.wgsl` + `shaders/sim_camera.wgsl`), sharing one explicit bind-group
//! layout: binding 0 the parameters (uniform), 1–7 read-only storage, 8–10 read-write.
//!
//! The adapter choice follows the GPU rasterizer's (`isotherm-slam`'s `raster::gpu`): Vulkan,
//! a discrete GPU preferred, `WGPU_ADAPTER_NAME` to pick one by name. The simulator cannot
//! depend on the SLAM crate, hence its own twenty lines.

use crate::error::{Result, SimError};

const SCENE: &str = include_str!("../../../shaders/sim_scene.wgsl");
const CAMERA: &str = include_str!("../../../shaders/sim_camera.wgsl");

/// Read-only storage bindings (1..=7) and read-write ones (8..=10).
const READ_ONLY: std::ops::RangeInclusive<u32> = 1..=7;
const BINDINGS: u32 = 11;

/// The kernels, by entry point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kernel {
    Steady,
    Advance,
    Depth,
    Sharp,
}

impl Kernel {
    const ALL: [Kernel; 4] = [Kernel::Steady, Kernel::Advance, Kernel::Depth, Kernel::Sharp];

    pub(crate) fn entry(self) -> &'static str {
        match self {
            Kernel::Steady => "steady",
            Kernel::Advance => "advance",
            Kernel::Depth => "depth",
            Kernel::Sharp => "sharp",
        }
    }
}

/// A device, its queue, the bind-group layout and the pipelines.
pub(crate) struct Context {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    pub(crate) adapter_name: String,
    pub(crate) layout: wgpu::BindGroupLayout,
    /// Whether the device writes timestamps at compute-pass boundaries (the kernels' own time
    /// in `isotherm bench`; diagnostics only).
    pub(crate) timestamps: bool,
    pipelines: Vec<wgpu::ComputePipeline>,
}

fn gpu_error(message: impl Into<String>) -> SimError {
    SimError::Gpu(message.into())
}

fn adapter(instance: &wgpu::Instance) -> Result<wgpu::Adapter> {
    if let Ok(name) = std::env::var("WGPU_ADAPTER_NAME") {
        let wanted = name.to_lowercase();
        return pollster::block_on(instance.enumerate_adapters(wgpu::Backends::VULKAN))
            .into_iter()
            .find(|a| a.get_info().name.to_lowercase().contains(&wanted))
            .ok_or_else(|| gpu_error(format!("no Vulkan adapter whose name contains {name:?} (WGPU_ADAPTER_NAME)")));
    }
    let options = wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: None,
        apply_limit_buckets: false,
    };
    pollster::block_on(instance.request_adapter(&options)).map_err(|e| {
        gpu_error(format!(
            "no Vulkan adapter ({e}); install a Vulkan driver (on Debian: apt-get install mesa-vulkan-drivers libvulkan1 \
             for the software device lavapipe) or set camera.render.backend = \"cpu\""
        ))
    })
}

fn layout_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    let ty = if binding == 0 {
        wgpu::BufferBindingType::Uniform
    } else {
        wgpu::BufferBindingType::Storage { read_only: READ_ONLY.contains(&binding) }
    };
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size: None },
        count: None,
    }
}

impl Context {
    /// Opens the device and compiles the kernels.
    pub(crate) fn new() -> Result<Self> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle().with_env();
        desc.backends = wgpu::Backends::VULKAN;
        let instance = wgpu::Instance::new(desc);
        let adapter = adapter(&instance)?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        if limits.max_storage_buffers_per_shader_stage < BINDINGS - 1 {
            return Err(gpu_error(format!(
                "adapter {:?} binds {} storage buffers per stage; the simulator's kernels need {}",
                info.name,
                limits.max_storage_buffers_per_shader_stage,
                BINDINGS - 1
            )));
        }
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let required_features = if timestamps { wgpu::Features::TIMESTAMP_QUERY } else { wgpu::Features::empty() };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("isotherm simulator"),
            required_features,
            required_limits: limits,
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| gpu_error(format!("adapter {:?} refused a device: {e}", info.name)))?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let entries: Vec<_> = (0..BINDINGS).map(layout_entry).collect();
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some("simulator"), entries: &entries });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("simulator"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let source = format!("{SCENE}\n{CAMERA}");
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("simulator"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let pipelines = Kernel::ALL
            .iter()
            .map(|k| {
                device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(k.entry()),
                    layout: Some(&pipeline_layout),
                    module: &module,
                    entry_point: Some(k.entry()),
                    compilation_options: Default::default(),
                    cache: None,
                })
            })
            .collect();
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(gpu_error(format!("the simulator's shaders do not compile on {:?}: {e}", info.name)));
        }
        Ok(Self { device, queue, adapter_name: format!("{} ({:?})", info.name, info.device_type), layout, timestamps, pipelines })
    }

    /// The pipeline of kernel `k`.
    pub(crate) fn pipeline(&self, k: Kernel) -> &wgpu::ComputePipeline {
        &self.pipelines[k as usize]
    }
}
