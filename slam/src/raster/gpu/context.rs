//! The GPU device and the compute pipelines of the WGSL kernels in the top-level `shaders/`
//! folder. Each kernel module is the concatenation of `common.wgsl` (and `geometry.wgsl` where
//! the EWA projection is needed) with the kernel file, compiled once per process.

use super::GpuError;
use std::collections::HashMap;

const COMMON: &str = include_str!("../../../../shaders/common.wgsl");
const GEOMETRY: &str = include_str!("../../../../shaders/geometry.wgsl");
const PROJECT: &str = include_str!("../../../../shaders/project.wgsl");
const SCAN: &str = include_str!("../../../../shaders/scan.wgsl");
const SORT: &str = include_str!("../../../../shaders/sort.wgsl");
const FORWARD: &str = include_str!("../../../../shaders/forward.wgsl");
const BACKWARD: &str = include_str!("../../../../shaders/backward.wgsl");
const GATHER: &str = include_str!("../../../../shaders/gather.wgsl");
const POSE_REDUCE: &str = include_str!("../../../../shaders/pose_reduce.wgsl");

/// The kernels, by entry point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum Kernel {
    Project,
    Emit,
    ScanBlock,
    ScanAdd,
    SortCount,
    SortScatter,
    TileRanges,
    Forward,
    Touched,
    Backward,
    Gather,
    PoseReduce,
}

impl Kernel {
    const ALL: [Kernel; 12] = [
        Kernel::Project,
        Kernel::Emit,
        Kernel::ScanBlock,
        Kernel::ScanAdd,
        Kernel::SortCount,
        Kernel::SortScatter,
        Kernel::TileRanges,
        Kernel::Forward,
        Kernel::Touched,
        Kernel::Backward,
        Kernel::Gather,
        Kernel::PoseReduce,
    ];

    fn entry(self) -> &'static str {
        match self {
            Kernel::Project => "project",
            Kernel::Emit => "emit",
            Kernel::ScanBlock => "scan_block",
            Kernel::ScanAdd => "scan_add",
            Kernel::SortCount => "sort_count",
            Kernel::SortScatter => "sort_scatter",
            Kernel::TileRanges => "tile_ranges",
            Kernel::Forward => "forward",
            Kernel::Touched => "touched",
            Kernel::Backward => "backward",
            Kernel::Gather => "gather",
            Kernel::PoseReduce => "pose_reduce",
        }
    }

    fn module(self) -> &'static str {
        match self {
            Kernel::Project | Kernel::Emit => "project",
            Kernel::ScanBlock | Kernel::ScanAdd => "scan",
            Kernel::SortCount | Kernel::SortScatter => "sort",
            Kernel::TileRanges | Kernel::Forward | Kernel::Touched => "forward",
            Kernel::Backward => "backward",
            Kernel::Gather => "gather",
            Kernel::PoseReduce => "pose_reduce",
        }
    }
}

fn module_source(name: &str) -> String {
    match name {
        "project" => format!("{COMMON}\n{GEOMETRY}\n{PROJECT}"),
        "scan" => format!("{COMMON}\n{SCAN}"),
        "sort" => format!("{COMMON}\n{SORT}"),
        "forward" => format!("{COMMON}\n{FORWARD}"),
        "backward" => format!("{COMMON}\n{BACKWARD}"),
        "gather" => format!("{COMMON}\n{GEOMETRY}\n{GATHER}"),
        _ => format!("{COMMON}\n{POSE_REDUCE}"),
    }
}

/// A device, its queue and the pipelines.
pub(crate) struct Context {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    pub(crate) adapter_name: String,
    pub(crate) limits: wgpu::Limits,
    pipelines: HashMap<Kernel, wgpu::ComputePipeline>,
}

impl std::fmt::Debug for Context {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Context").field("adapter", &self.adapter_name).finish()
    }
}

/// Blocks on a future (wgpu's adapter, device and error-scope calls are async).
pub(crate) fn block_on<F: std::future::Future>(f: F) -> F::Output {
    pollster::block_on(f)
}

impl Context {
    /// The first adapter wgpu finds (Vulkan), preferring a discrete GPU; `WGPU_ADAPTER_NAME`
    /// picks one by name.
    pub(crate) fn new() -> Result<Self, GpuError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle().with_env();
        desc.backends = wgpu::Backends::VULKAN;
        let instance = wgpu::Instance::new(desc);
        let options = wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        };
        let adapter = match std::env::var("WGPU_ADAPTER_NAME") {
            Ok(name) => {
                let all = block_on(instance.enumerate_adapters(wgpu::Backends::VULKAN));
                let wanted = name.to_lowercase();
                all.into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&wanted))
                    .ok_or_else(|| GpuError::NoAdapter(format!("no Vulkan adapter whose name contains {name:?} (WGPU_ADAPTER_NAME)")))?
            }
            Err(_) => block_on(instance.request_adapter(&options)).map_err(|e| {
                GpuError::NoAdapter(format!(
                    "no Vulkan adapter ({e}); install a Vulkan driver (on Debian: apt-get install mesa-vulkan-drivers \
                     libvulkan1 for the software device lavapipe) or use backend = \"cpu\""
                ))
            })?,
        };
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("isotherm rasterizer"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::NoAdapter(format!("adapter {:?} refused a device: {e}", info.name)))?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut modules = HashMap::new();
        for name in ["project", "scan", "sort", "forward", "backward", "gather", "pose_reduce"] {
            let source = module_source(name);
            let module = device
                .create_shader_module(wgpu::ShaderModuleDescriptor { label: Some(name), source: wgpu::ShaderSource::Wgsl(source.into()) });
            modules.insert(name, module);
        }
        let mut pipelines = HashMap::new();
        for kernel in Kernel::ALL {
            let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(kernel.entry()),
                layout: None,
                module: &modules[kernel.module()],
                entry_point: Some(kernel.entry()),
                compilation_options: Default::default(),
                cache: None,
            });
            pipelines.insert(kernel, pipeline);
        }
        if let Some(e) = block_on(scope.pop()) {
            return Err(GpuError::Device(format!("the rasterizer's shaders do not compile on {:?}: {e}", info.name)));
        }
        Ok(Self { device, queue, adapter_name: format!("{} ({:?})", info.name, info.device_type), limits, pipelines })
    }

    pub(crate) fn pipeline(&self, k: Kernel) -> &wgpu::ComputePipeline {
        &self.pipelines[&k]
    }

    /// A bind group for kernel `k`: (binding, buffer) pairs, whole buffers.
    pub(crate) fn bind(&self, k: Kernel, buffers: &[(u32, &wgpu::Buffer)]) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry<'_>> =
            buffers.iter().map(|(i, b)| wgpu::BindGroupEntry { binding: *i, resource: b.as_entire_binding() }).collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(k.entry()),
            layout: &self.pipelines[&k].get_bind_group_layout(0),
            entries: &entries,
        })
    }
}
