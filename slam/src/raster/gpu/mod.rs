//! # The GPU backend (wgpu, WGSL kernels in the top-level `shaders/`)
//!
//! The same rasterizer as [`CpuRasterizer`](super::CpuRasterizer) — EWA projection with the
//! same clamps and dilation, 16×16 tiles, front-to-back blending with the same per-pixel rules,
//! the analytic backward with the camera-pose gradient — as compute kernels:
//!
//! 1. `project` (one thread per Gaussian): splat, pixel box, tiles touched; an exclusive scan of
//!    the tile counts gives each Gaussian its offset and the entry count;
//! 2. `emit` + a stable LSD radix sort of (tile, depth) keys, 4 bits per pass: 8 passes over the
//!    depth bits, then the tile bits; equal depths keep the Gaussian order, so each tile's list
//!    is ordered by (depth, index) exactly like the CPU's;
//! 3. `tile_ranges`, `forward` (one workgroup per tile, one thread per pixel);
//! 4. `backward` per tile, back to front, each splat's gradient summed over the tile's pixels by a
//!    fixed tree; `gather` adds a Gaussian's entries over its tiles in tile order and runs the
//!    projection's backward; `pose_reduce` sums the pose shares (partials added in f64 here).
//!
//! No float atomics anywhere, so a render and its gradients are the same bits on every run of
//! a given device. Buffers live in a pool of frames: a [`Render`] holds its frame (the sorted
//! lists, the per-pixel final transmittance) until it is dropped, then the frame is reused —
//! capacities grow to the largest scene seen and never shrink.
//!
//! f32 only (WGSL has no f64); the device is the process-wide one of [`WgpuRasterizer::shared`].

mod context;
mod frame;

use super::camera::View;
use super::gaussians::GaussianMap;
use super::projection::CameraParams;
use super::tiles::TILE;
use super::{ForwardState, Gradients, PixelGrads, Rasterizer, Render};
use crate::error::{Result, SlamError};
use context::Context;
use frame::{CameraUniform, Frame, PARAMS};
use std::sync::{Arc, Mutex, OnceLock};

/// Errors of the GPU backend.
#[derive(Debug, Clone, thiserror::Error)]
pub enum GpuError {
    /// No usable adapter (what was looked for, and how to get one).
    #[error("backend \"wgpu\": {0}")]
    NoAdapter(String),
    /// The device failed (validation, out of memory, lost).
    #[error("backend \"wgpu\": {0}")]
    Device(String),
}

impl From<GpuError> for SlamError {
    fn from(e: GpuError) -> Self {
        SlamError::Invalid(e.to_string())
    }
}

type Pool = Mutex<Vec<Frame>>;

/// The wgpu rasterizer: a device, its pipelines and a pool of frame buffers.
#[derive(Debug, Clone)]
pub struct WgpuRasterizer {
    inner: Arc<Inner>,
}

#[derive(Debug)]
struct Inner {
    ctx: Context,
    pool: Pool,
}

impl std::fmt::Debug for Frame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Frame").field("gaussians", &self.cam.n).field("entries", &self.cam.n_entries).finish()
    }
}

/// The GPU side of one render: its frame, given back to the pool on drop.
pub(crate) struct GpuForward {
    frame: Mutex<Option<Frame>>,
    owner: Arc<Inner>,
    /// Tile entries (splat × tile pairs) of the render.
    pub(crate) entries: usize,
    /// Map indices of the Gaussians some pixel reached ([`Render::touched`]), sorted.
    pub(crate) touched: Vec<u32>,
}

impl Drop for GpuForward {
    fn drop(&mut self) {
        if let Some(f) = self.frame.get_mut().ok().and_then(Option::take) {
            if let Ok(mut pool) = self.owner.pool.lock() {
                pool.push(f);
            }
        }
    }
}

impl WgpuRasterizer {
    /// A rasterizer on its own device.
    pub fn new() -> std::result::Result<Self, GpuError> {
        Ok(Self { inner: Arc::new(Inner { ctx: Context::new()?, pool: Mutex::new(Vec::new()) }) })
    }

    /// The process-wide rasterizer (created on first use; the error is kept and returned to
    /// every later caller).
    pub fn shared() -> std::result::Result<Self, GpuError> {
        static SHARED: OnceLock<std::result::Result<WgpuRasterizer, GpuError>> = OnceLock::new();
        SHARED.get_or_init(Self::new).clone()
    }

    /// The adapter's name and type.
    pub fn adapter(&self) -> &str {
        &self.inner.ctx.adapter_name
    }

    /// The adapter's largest storage-buffer binding, bytes (bounds the map size).
    pub fn max_binding_bytes(&self) -> u64 {
        self.inner.ctx.limits.max_storage_buffer_binding_size
    }

    fn take_frame(&self) -> Frame {
        let pooled = self.inner.pool.lock().ok().and_then(|mut p| p.pop());
        pooled.unwrap_or_else(|| Frame::new(&self.inner.ctx))
    }

    /// Renders an f32 map.
    pub fn render_f32(&self, map: &GaussianMap<f32>, view: &View) -> Result<Render<f32>> {
        let mut out = self.render_views_f32(map, std::slice::from_ref(view))?;
        out.pop().ok_or_else(|| SlamError::Invalid("no render".into()))
    }

    /// Renders an f32 map from several views (the microbolometer-aware multi-raster render)
    /// batched: the map is packed once, every view's projection goes in one submission and,
    /// once the entry counts are back, every view's sort and blend in a second one.
    pub fn render_views_f32(&self, map: &GaussianMap<f32>, views: &[View]) -> Result<Vec<Render<f32>>> {
        let cams = views.iter().map(|v| camera_uniform(map.len(), v)).collect::<Result<Vec<_>>>()?;
        let bytes = 4 * (PARAMS as u64 + 6) * map.len() as u64;
        if bytes > self.max_binding_bytes() {
            return Err(GpuError::Device(format!(
                "{} Gaussians need a {bytes}-byte buffer; {} allows {} bytes",
                map.len(),
                self.adapter(),
                self.max_binding_bytes()
            ))
            .into());
        }
        let params = pack(map);
        let ctx = &self.inner.ctx;
        let mut frames: Vec<Frame> = views.iter().map(|_| self.take_frame()).collect();
        let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = (|| {
            let first: Vec<_> = frames.iter_mut().zip(&cams).map(|(f, c)| f.begin_forward(ctx, *c, &params)).collect();
            frame::read_back(ctx, &mut frames.iter_mut().collect::<Vec<_>>(), first)?;
            let second: Vec<_> = frames.iter_mut().map(|f| f.continue_forward(ctx)).collect();
            frame::read_back(ctx, &mut frames.iter_mut().collect::<Vec<_>>(), second)
        })();
        if let Some(e) = context::block_on(scope.pop()) {
            return Err(GpuError::Device(format!("forward pass: {e}")).into());
        }
        result?;
        let mut renders = Vec::with_capacity(views.len());
        for (mut f, view) in frames.into_iter().zip(views) {
            let out = f.finish_forward();
            let entries = f.cam.n_entries as usize;
            let gpu = GpuForward { frame: Mutex::new(Some(f)), owner: self.inner.clone(), entries, touched: out.touched };
            let state = ForwardState { visible: out.visible, gpu: Some(Arc::new(gpu)), ..Default::default() };
            let k = &view.intrinsics;
            renders.push(Render {
                width: k.width,
                height: k.height,
                intensity: out.intensity,
                depth: out.depth,
                opacity: out.opacity,
                state,
            });
        }
        Ok(renders)
    }

    /// Gradients of an f32 render made by this backend.
    pub fn backward_f32(&self, map: &GaussianMap<f32>, render: &Render<f32>, grads: &PixelGrads<f32>) -> Result<Gradients<f32>> {
        let planes = grads.planes(render)?;
        let gpu = render
            .state
            .gpu
            .as_ref()
            .and_then(|g| g.downcast_ref::<GpuForward>())
            .ok_or_else(|| SlamError::Invalid("backend \"wgpu\": this render was not made by the wgpu backend".into()))?;
        let mut guard = gpu.frame.lock().map_err(|_| GpuError::Device("a backward pass panicked on this render".into()))?;
        let frame = guard.as_mut().ok_or_else(|| GpuError::Device("the render's buffers were released".into()))?;
        if frame.cam.n as usize != map.len() {
            return Err(SlamError::Invalid(format!(
                "backward with {} Gaussians on a render of {} (backward needs the rendered map)",
                map.len(),
                frame.cam.n
            )));
        }
        let ctx = &self.inner.ctx;
        let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = frame.backward(ctx, planes);
        if let Some(e) = context::block_on(scope.pop()) {
            return Err(GpuError::Device(format!("backward pass: {e}")).into());
        }
        let out = out?;
        Ok(Gradients { map: unpack(&out.packed, map.len()), pose: out.pose })
    }
}

fn camera_uniform(n: usize, view: &View) -> Result<CameraUniform> {
    let k = &view.intrinsics;
    if k.width == 0 || k.height == 0 {
        return Err(SlamError::Invalid(format!("cannot render a {}×{} image", k.width, k.height)));
    }
    let n = u32::try_from(n).map_err(|_| SlamError::Invalid(format!("{n} Gaussians exceed the GPU backend's u32 indices")))?;
    let c = CameraParams::<f32>::new(view);
    Ok(CameraUniform {
        w: std::array::from_fn(|r| [c.w[r][0], c.w[r][1], c.w[r][2], 0.0]),
        t: [c.t[0], c.t[1], c.t[2], 0.0],
        f: c.f,
        lim: [c.lim_x[0], c.lim_x[1], c.lim_y[0], c.lim_y[1]],
        width: k.width as u32,
        height: k.height as u32,
        tiles_x: k.width.div_ceil(TILE) as u32,
        tiles_y: k.height.div_ceil(TILE) as u32,
        n,
        n_entries: 0,
        grads_present: 0,
        pad: 0,
    })
}

fn pack(map: &GaussianMap<f32>) -> Vec<f32> {
    let mut params = Vec::with_capacity(PARAMS * map.len());
    for i in 0..map.len() {
        params.extend_from_slice(&map.means[i]);
        params.extend_from_slice(&map.log_scales[i]);
        params.extend_from_slice(&map.rotations[i]);
        params.push(map.opacity_logits[i]);
        params.push(map.intensities[i]);
    }
    params
}

fn unpack(packed: &[f32], n: usize) -> GaussianMap<f32> {
    let mut m = GaussianMap {
        means: Vec::with_capacity(n),
        log_scales: Vec::with_capacity(n),
        rotations: Vec::with_capacity(n),
        opacity_logits: Vec::with_capacity(n),
        intensities: Vec::with_capacity(n),
    };
    for g in packed.chunks_exact(PARAMS) {
        m.means.push([g[0], g[1], g[2]]);
        m.log_scales.push([g[3], g[4], g[5]]);
        m.rotations.push([g[6], g[7], g[8], g[9]]);
        m.opacity_logits.push(g[10]);
        m.intensities.push(g[11]);
    }
    m
}

fn as_f32<T: 'static, U: 'static>(x: &T) -> Option<&U> {
    (x as &dyn std::any::Any).downcast_ref::<U>()
}

impl<R: crate::real::Real> Rasterizer<R> for WgpuRasterizer {
    fn render(&self, map: &GaussianMap<R>, view: &View) -> Result<Render<R>> {
        let map32: &GaussianMap<f32> = as_f32(map).ok_or_else(f64_error)?;
        let out: Box<dyn std::any::Any> = Box::new(self.render_f32(map32, view)?);
        out.downcast::<Render<R>>().map(|b| *b).map_err(|_| f64_error())
    }

    fn render_views(&self, map: &GaussianMap<R>, views: &[View]) -> Result<Vec<Render<R>>> {
        let map32: &GaussianMap<f32> = as_f32(map).ok_or_else(f64_error)?;
        let out: Box<dyn std::any::Any> = Box::new(self.render_views_f32(map32, views)?);
        out.downcast::<Vec<Render<R>>>().map(|b| *b).map_err(|_| f64_error())
    }

    fn backward(&self, map: &GaussianMap<R>, _view: &View, render: &Render<R>, grads: &PixelGrads<R>) -> Result<Gradients<R>> {
        let map32: &GaussianMap<f32> = as_f32(map).ok_or_else(f64_error)?;
        let render32: &Render<f32> = as_f32(render).ok_or_else(f64_error)?;
        // R is f32 here (checked above), so the conversion is exact.
        let to32 = |g: &[R]| g.iter().map(|v| v.f64() as f32).collect::<Vec<f32>>();
        let (c, d, a) = (to32(grads.intensity), to32(grads.depth), to32(grads.opacity));
        let grads32 = PixelGrads { intensity: &c, depth: &d, opacity: &a };
        let out: Box<dyn std::any::Any> = Box::new(self.backward_f32(map32, render32, &grads32)?);
        out.downcast::<Gradients<R>>().map(|b| *b).map_err(|_| f64_error())
    }
}

fn f64_error() -> SlamError {
    SlamError::Invalid("backend \"wgpu\" renders f32 maps only (WGSL has no f64); use backend = \"cpu\" for f64".into())
}
