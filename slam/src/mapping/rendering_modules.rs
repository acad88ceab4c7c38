//! The rendering modules of PI-EAT-SLAM §IV.D, learned with the map instead of pre-trained:
//!
//! - **Atmospheric transmission field (ATF), Eq. 14.** Each Gaussian's intensity is attenuated
//!   over its propagation distance d (camera centre to mean): c' = c·exp(−μ·d), one learnable
//!   extinction μ = μ_abs + μ_sca per map (per metre). Eq. 14 writes the exponent with a plus
//!   sign, the correction that undoes the attenuation; both are the same model with μ of the
//!   other sign, and μ is learned from zero, so it may take either.
//! - **Thermal conduction module (TCM), Eq. 15.** The rendered image u evolves under
//!   ∂u/∂t = α·∇²u for `tcm_steps` explicit Euler steps of unit time, u ← u + α·Δu, with the
//!   5-point Laplacian and zero-flux (replicated) borders, which conserve Σu. One learnable rate
//!   α per map, kept in [`RenderingParams::min_conduction`, `RenderingParams::max_conduction`]:
//!   α > 0 diffuses, α < 0 runs conduction backwards and sharpens blurred boundaries (the
//!   paper's use); explicit steps are stable for |α| ≤ 1/4.
//!
//! Both act on intensity only; depth and opacity are the plain render's. Gradients are exact:
//! Δ is symmetric, so the TCM's adjoint is the same step with the same α, and
//! ∂L/∂α = Σ_k ⟨g_{k+1}, Δu_k⟩; the ATF gives ∂L/∂c = e^{−μd}·∂L/∂c',
//! ∂L/∂μ = −Σ d·c'·∂L/∂c' and ∂L/∂mean = −μ·c'·∂L/∂c'·(mean − centre)/d.
//! Pose gradients (photometric tracking) omit the ATF's dependence on the camera centre.

use crate::raster::camera::View;
use crate::raster::gaussians::GaussianMap;
use crate::raster::{Backend, Gradients, PixelGrads, Rasterizer, Render};
use crate::real::Real;
use crate::Result;
use nalgebra::Point3;
use serde::{Deserialize, Serialize};

/// Settings of the rendering modules.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RenderingParams {
    /// Use the atmospheric transmission field.
    pub atf: bool,
    /// Use the thermal conduction module.
    pub tcm: bool,
    /// Explicit conduction steps per render.
    pub tcm_steps: usize,
    /// Adam rate of μ, per m per step.
    pub extinction_rate: f64,
    /// Adam rate of α per step.
    pub conduction_rate: f64,
    /// Lower bound of α.
    pub min_conduction: f64,
    /// Upper bound of α (≤ 0.25 for stability).
    pub max_conduction: f64,
}

impl Default for RenderingParams {
    fn default() -> Self {
        Self {
            atf: true,
            tcm: true,
            tcm_steps: 2,
            extinction_rate: 1e-3,
            conduction_rate: 1e-3,
            min_conduction: -0.1,
            max_conduction: 0.24,
        }
    }
}

/// The learned values.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RenderingModules {
    /// μ of Eq. 14, per m.
    pub extinction_per_m: f64,
    /// α of Eq. 15.
    pub conduction: f64,
}

/// The modules' settings with their learned values: how a map is rendered for tracking and
/// output.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MapRenderer {
    /// The rasterizer.
    pub backend: Backend,
    /// Settings.
    pub params: RenderingParams,
    /// Learned values.
    pub modules: RenderingModules,
}

impl MapRenderer {
    /// Renders `map` from `view`.
    pub fn render(&self, map: &GaussianMap<f32>, view: &View) -> Result<Render<f32>> {
        Ok(self.params.render(&self.backend, map, view, &self.modules)?.render)
    }
}

/// A render through the modules, with what the backward pass needs.
pub struct ModuleRender<R: Real> {
    /// Intensity after the modules; depth and opacity of the plain render.
    pub render: Render<R>,
    /// The map with ATF-attenuated intensities (None without the ATF).
    attenuated: Option<GaussianMap<R>>,
    /// Distances of the Gaussians from the camera centre, m (ATF only).
    distances_m: Vec<R>,
    /// u₀ … u_{K−1}: the image before each conduction step.
    steps: Vec<Vec<R>>,
}

/// ∂L/∂μ and ∂L/∂α.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ModuleGradients {
    /// ∂L/∂μ.
    pub extinction: f64,
    /// ∂L/∂α.
    pub conduction: f64,
}

/// Δu with zero-flux borders (out-of-image neighbours equal the pixel).
pub fn laplacian<R: Real>(u: &[R], width: usize, height: usize) -> Vec<R> {
    let mut out = vec![R::zero(); u.len()];
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            let c = u[i];
            let mut s = R::zero();
            for (inside, j) in
                [(x > 0, i.wrapping_sub(1)), (x + 1 < width, i + 1), (y > 0, i.wrapping_sub(width)), (y + 1 < height, i + width)]
            {
                if inside {
                    s += u[j] - c;
                }
            }
            out[i] = s;
        }
    }
    out
}

fn distances<R: Real>(map: &GaussianMap<R>, view: &View) -> Vec<R> {
    let centre = view.camera_from_world.inverse() * Point3::origin();
    map.means.iter().map(|m| R::of((Point3::new(m[0].f64(), m[1].f64(), m[2].f64()) - centre).norm())).collect()
}

impl RenderingParams {
    /// Whether any module is on.
    pub fn any(&self) -> bool {
        self.atf || self.tcm
    }

    /// Renders `map` from `view` through the modules.
    pub fn render<R: Real>(
        &self,
        rasterizer: &impl Rasterizer<R>,
        map: &GaussianMap<R>,
        view: &View,
        modules: &RenderingModules,
    ) -> Result<ModuleRender<R>> {
        let (attenuated, distances_m) = if self.atf {
            let d = distances(map, view);
            let mut a = map.clone();
            for (c, &d) in a.intensities.iter_mut().zip(&d) {
                *c *= R::of((-modules.extinction_per_m * d.f64()).exp());
            }
            (Some(a), d)
        } else {
            (None, Vec::new())
        };
        let mut render = rasterizer.render(attenuated.as_ref().unwrap_or(map), view)?;
        let mut steps = Vec::new();
        if self.tcm {
            let alpha = R::of(modules.conduction);
            for _ in 0..self.tcm_steps {
                let lap = laplacian(&render.intensity, render.width, render.height);
                let next: Vec<R> = render.intensity.iter().zip(&lap).map(|(&u, &l)| u + alpha * l).collect();
                steps.push(std::mem::replace(&mut render.intensity, next));
            }
        }
        Ok(ModuleRender { render, attenuated, distances_m, steps })
    }

    /// Gradients of a loss given its per-pixel gradients on `out` (from [`Self::render`] of
    /// the same map, view and modules).
    pub fn backward<R: Real>(
        &self,
        rasterizer: &impl Rasterizer<R>,
        map: &GaussianMap<R>,
        view: &View,
        out: &ModuleRender<R>,
        grads: &PixelGrads<R>,
        modules: &RenderingModules,
    ) -> Result<(Gradients<R>, ModuleGradients)> {
        let mut module_grads = ModuleGradients::default();
        let (w, h) = (out.render.width, out.render.height);
        let mut g: Vec<R> = grads.intensity.to_vec();
        if !g.is_empty() {
            let alpha = R::of(modules.conduction);
            for u in out.steps.iter().rev() {
                let lap_u = laplacian(u, w, h);
                module_grads.conduction += g.iter().zip(&lap_u).map(|(a, b)| (*a * *b).f64()).sum::<f64>();
                let lap_g = laplacian(&g, w, h);
                for (gi, l) in g.iter_mut().zip(&lap_g) {
                    *gi += alpha * *l;
                }
            }
        }
        let pixel = PixelGrads { intensity: &g, depth: grads.depth, opacity: grads.opacity };
        let source = out.attenuated.as_ref().unwrap_or(map);
        let mut result = rasterizer.backward(source, view, &out.render, &pixel)?;
        if let Some(attenuated) = &out.attenuated {
            let mu = modules.extinction_per_m;
            let centre = view.camera_from_world.inverse() * Point3::origin();
            for i in 0..map.len() {
                let (gc, c_att, d) = (result.map.intensities[i].f64(), attenuated.intensities[i].f64(), out.distances_m[i].f64());
                module_grads.extinction -= d * c_att * gc;
                result.map.intensities[i] = R::of(gc * (-mu * d).exp());
                if d > 0.0 {
                    let m = map.means[i];
                    for k in 0..3 {
                        let dir = (m[k].f64() - centre[k]) / d;
                        result.map.means[i][k] += R::of(-mu * c_att * gc * dir);
                    }
                }
            }
        }
        Ok((result, module_grads))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::camera::Intrinsics;
    use crate::raster::gaussians::Gaussian;
    use crate::raster::CpuRasterizer;
    use isotherm_sequence::Pose;

    #[test]
    fn one_conduction_step_spreads_a_hot_pixel_by_alpha_and_conserves_heat() {
        let (w, h) = (5, 4);
        let mut u = vec![0.0f64; w * h];
        u[2 * w + 2] = 1.0;
        u[0] = 0.5; // a corner pixel has two neighbours
        let lap = laplacian(&u, w, h);
        assert_eq!(lap[2 * w + 2], -4.0);
        assert_eq!(lap[2 * w + 1], 1.0);
        assert_eq!(lap[0], -1.0);
        assert_eq!(lap[1], 0.5);
        assert!(lap.iter().sum::<f64>().abs() < 1e-15);
    }

    fn scene() -> (GaussianMap<f64>, View) {
        let mut map = GaussianMap::new();
        for (i, (x, z, c)) in [(-0.15, 1.0, 0.8), (0.1, 1.3, 0.3), (0.02, 0.9, 0.55)].iter().enumerate() {
            map.push(Gaussian {
                mean: [*x, 0.03 * i as f64, *z],
                log_scale: [-2.6, -2.9, -3.0],
                rotation: [1.0, 0.1 * i as f64, 0.0, 0.05],
                opacity_logit: 0.5,
                intensity: *c,
            });
        }
        (map, View { intrinsics: Intrinsics::from_hfov(24, 20, 60.0), camera_from_world: Pose::identity() })
    }

    #[test]
    fn gradients_through_both_modules_match_finite_differences() {
        let (map, view) = scene();
        let params = RenderingParams::default();
        let modules = RenderingModules { extinction_per_m: 0.4, conduction: -0.07 };
        let weights: Vec<f64> = (0..24 * 20).map(|i| ((i * 37 % 11) as f64 - 5.0) * 0.1).collect();
        let loss = |map: &GaussianMap<f64>, m: &RenderingModules| {
            params.render(&CpuRasterizer, map, &view, m).unwrap().render.intensity.iter().zip(&weights).map(|(a, b)| a * b).sum::<f64>()
        };
        let out = params.render(&CpuRasterizer, &map, &view, &modules).unwrap();
        let (g, gm) = params
            .backward(&CpuRasterizer, &map, &view, &out, &PixelGrads { intensity: &weights, ..Default::default() }, &modules)
            .unwrap();
        let h = 1e-6;
        let check = |fd: f64, analytic: f64, what: &str| {
            assert!((fd - analytic).abs() < 1e-5 * fd.abs().max(1e-2), "{what}: fd {fd} vs {analytic}");
        };
        let fd_mu = (loss(&map, &RenderingModules { extinction_per_m: 0.4 + h, ..modules })
            - loss(&map, &RenderingModules { extinction_per_m: 0.4 - h, ..modules }))
            / (2.0 * h);
        check(fd_mu, gm.extinction, "μ");
        let fd_alpha = (loss(&map, &RenderingModules { conduction: -0.07 + h, ..modules })
            - loss(&map, &RenderingModules { conduction: -0.07 - h, ..modules }))
            / (2.0 * h);
        check(fd_alpha, gm.conduction, "α");
        for i in 0..map.len() {
            let (mut plus, mut minus) = (map.clone(), map.clone());
            plus.intensities[i] += h;
            minus.intensities[i] -= h;
            check((loss(&plus, &modules) - loss(&minus, &modules)) / (2.0 * h), g.map.intensities[i], &format!("c{i}"));
            for k in 0..3 {
                let (mut plus, mut minus) = (map.clone(), map.clone());
                plus.means[i][k] += h;
                minus.means[i][k] -= h;
                check((loss(&plus, &modules) - loss(&minus, &modules)) / (2.0 * h), g.map.means[i][k], &format!("mean{i}.{k}"));
            }
        }
        // Zero μ and α are the plain render.
        let plain = params.render(&CpuRasterizer, &map, &view, &RenderingModules::default()).unwrap().render.intensity;
        assert_eq!(plain, CpuRasterizer.render(&map, &view).intensity);
    }
}
