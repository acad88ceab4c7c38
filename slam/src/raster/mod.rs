//! # The rasterizer seam
//!
//! Every system renders through [`Rasterizer`]: a differentiable single-channel Gaussian
//! rasterizer (Kerbl et al. 2023, Eq. 3) with the gradient of every Gaussian parameter and of
//! the camera pose. [`Backend`] is the configuration key (`backend = "cpu"`) that picks the
//! implementation at run time; a new backend (the GPU one) is a new variant here and nothing
//! else changes for the systems.
//!
//! - [`camera`], [`gaussians`]: the view and the map (SoA) that a backend reads;
//! - [`projection`]: EWA projection and its backward (pose Jacobian);
//! - [`tiles`]: 16×16 tile binning and the depth sort;
//! - [`blend`]: the per-pixel α-blending rules every kernel shares;
//! - [`cpu`]: the tiled, multi-threaded CPU backend (scalar kernels for f64, 8-lane SIMD
//!   kernels for f32 in `simd`);
//! - [`reference`](mod@reference): the brute-force renderer the tests compare against.

pub mod blend;
pub mod camera;
pub mod cpu;
pub mod gaussians;
pub mod gpu;
pub mod projection;
pub mod reference;
mod simd;
pub mod tiles;

pub use blend::{ALPHA_MAX, ALPHA_MIN, T_MIN};
pub use cpu::CpuRasterizer;
pub use gpu::{GpuError, WgpuRasterizer};

use crate::error::Result;
use crate::real::Real;
use camera::View;
use gaussians::GaussianMap;
use projection::Splat;
use serde::{Deserialize, Serialize};
use std::any::Any;
use std::sync::Arc;
use tiles::{PixelBox, TileLists};

/// What the forward pass keeps for the backward pass.
#[derive(Debug, Clone, Default)]
pub struct ForwardState<R: Real> {
    /// Gaussian index of each visible splat.
    pub visible: Vec<u32>,
    /// The splats.
    pub splats: Vec<Splat<R>>,
    /// Their pixel boxes.
    pub boxes: Vec<PixelBox>,
    /// Depth-sorted tile lists.
    pub tiles: TileLists,
    /// Transmittance after the last blended splat, per pixel.
    pub t_final: Vec<R>,
    /// 1 + position in the tile list of the last blended splat (0: none), per pixel.
    pub n_contrib: Vec<u32>,
    /// A GPU backend's state of the render (its buffers stay on the device; the CPU fields
    /// above other than `visible` are then empty).
    pub gpu: Option<Arc<dyn Any + Send + Sync>>,
}

impl<R: Real> Render<R> {
    /// Map indices of the Gaussians the render reached at some pixel of a tile before that
    /// pixel's transmittance ran out (MonoGS's `n_touched > 0`): occluded Gaussians are not
    /// visible. Sorted.
    pub fn touched(&self) -> Vec<u32> {
        if let Some(g) = self.state.gpu.as_ref().and_then(|g| g.downcast_ref::<gpu::GpuForward>()) {
            return g.touched.clone();
        }
        let st = &self.state;
        let (w, h) = (self.width, self.height);
        let mut out = Vec::new();
        for ty in 0..st.tiles.tiles_y {
            for tx in 0..st.tiles.tiles_x {
                let mut reach = 0u32;
                for y in ty * tiles::TILE..((ty + 1) * tiles::TILE).min(h) {
                    for x in tx * tiles::TILE..((tx + 1) * tiles::TILE).min(w) {
                        reach = reach.max(st.n_contrib[y * w + x]);
                    }
                }
                let list = st.tiles.list(ty * st.tiles.tiles_x + tx);
                out.extend(list[..(reach as usize).min(list.len())].iter().map(|&s| st.visible[s as usize]));
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }
}

impl<R: Real> ForwardState<R> {
    /// Tile entries (splat × tile pairs) of the render.
    pub fn entries(&self) -> usize {
        match self.gpu.as_ref().and_then(|g| g.downcast_ref::<gpu::GpuForward>()) {
            Some(g) => g.entries,
            None => self.tiles.entries.len(),
        }
    }
}

/// Images rendered from a view (row-major, `width × height`).
#[derive(Debug, Clone, Default)]
pub struct Render<R: Real> {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// α-blended intensity.
    pub intensity: Vec<R>,
    /// α-blended camera z, m (not normalised by the opacity).
    pub depth: Vec<R>,
    /// Accumulated opacity.
    pub opacity: Vec<R>,
    /// For the backward pass.
    pub state: ForwardState<R>,
}

/// Per-pixel gradients of the loss; an empty slice means zero.
#[derive(Debug, Clone, Copy, Default)]
pub struct PixelGrads<'a, R: Real> {
    /// ∂L/∂intensity.
    pub intensity: &'a [R],
    /// ∂L/∂depth.
    pub depth: &'a [R],
    /// ∂L/∂opacity.
    pub opacity: &'a [R],
}

impl<R: Real> PixelGrads<'_, R> {
    /// The three planes (`None`: zero), each checked to have one value per pixel of `render`.
    pub fn planes(&self, render: &Render<R>) -> Result<[Option<&[R]>; 3]> {
        let n = render.width * render.height;
        let mut planes = [None, None, None];
        for (k, (name, g)) in [("intensity", self.intensity), ("depth", self.depth), ("opacity", self.opacity)].into_iter().enumerate() {
            if !g.is_empty() && g.len() != n {
                return Err(crate::error::SlamError::Invalid(format!(
                    "{name} gradient has {} values for a {}×{} image",
                    g.len(),
                    render.width,
                    render.height
                )));
            }
            planes[k] = (!g.is_empty()).then_some(g);
        }
        Ok(planes)
    }
}

/// Gradients of every Gaussian parameter (same layout as the map) and of the pose.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Gradients<R: Real> {
    /// ∂L/∂ each map parameter.
    pub map: GaussianMap<R>,
    /// ∂L/∂(ρ, θ) for camera_from_world ← exp(δ)·camera_from_world (translation first).
    pub pose: [f64; 6],
}

/// A differentiable Gaussian rasterizer.
pub trait Rasterizer<R: Real> {
    /// Renders intensity, depth and opacity (an error only where a device can fail).
    fn render(&self, map: &GaussianMap<R>, view: &View) -> Result<Render<R>>;
    /// Renders one map from several views (the rasters of the microbolometer-aware render);
    /// a backend may batch them (the GPU: in two submissions). Default: in parallel.
    fn render_views(&self, map: &GaussianMap<R>, views: &[View]) -> Result<Vec<Render<R>>>
    where
        Self: Sync,
    {
        use rayon::prelude::*;
        views.par_iter().map(|v| self.render(map, v)).collect()
    }
    /// Gradients of a loss given per-pixel gradients on the outputs of `render` (same map and view).
    fn backward(&self, map: &GaussianMap<R>, view: &View, render: &Render<R>, grads: &PixelGrads<R>) -> Result<Gradients<R>>;
}

/// The rasterizer backend, a configuration key (`backend = "cpu"` or `"wgpu"`). It implements
/// [`Rasterizer`] by dispatching to the chosen implementation; `wgpu` uses the process-wide
/// [`WgpuRasterizer::shared`] device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// [`CpuRasterizer`]: tiled, multi-threaded, SIMD for f32.
    #[default]
    Cpu,
    /// [`WgpuRasterizer`]: WGSL compute kernels on a Vulkan device (f32 maps).
    Wgpu,
}

impl Backend {
    /// Checks that the backend can run here (for `wgpu`: finds the adapter), so that a
    /// configuration fails at start-up with a clear error rather than at the first render.
    pub fn check(&self) -> Result<()> {
        match self {
            Backend::Cpu => Ok(()),
            Backend::Wgpu => WgpuRasterizer::shared().map(|_| ()).map_err(Into::into),
        }
    }

    /// What renders: "cpu", or "wgpu (adapter name)".
    pub fn describe(&self) -> String {
        match self {
            Backend::Cpu => "cpu".into(),
            Backend::Wgpu => match WgpuRasterizer::shared() {
                Ok(r) => format!("wgpu ({})", r.adapter()),
                Err(e) => e.to_string(),
            },
        }
    }
}

impl<R: Real> Rasterizer<R> for Backend {
    fn render(&self, map: &GaussianMap<R>, view: &View) -> Result<Render<R>> {
        match self {
            Backend::Cpu => Ok(CpuRasterizer.render(map, view)),
            Backend::Wgpu => WgpuRasterizer::shared()?.render(map, view),
        }
    }

    fn render_views(&self, map: &GaussianMap<R>, views: &[View]) -> Result<Vec<Render<R>>> {
        match self {
            Backend::Cpu => CpuRasterizer.render_views(map, views),
            Backend::Wgpu => WgpuRasterizer::shared()?.render_views(map, views),
        }
    }

    fn backward(&self, map: &GaussianMap<R>, view: &View, render: &Render<R>, grads: &PixelGrads<R>) -> Result<Gradients<R>> {
        match self {
            Backend::Cpu => CpuRasterizer.backward(map, view, render, grads),
            Backend::Wgpu => WgpuRasterizer::shared()?.backward(map, view, render, grads),
        }
    }
}
