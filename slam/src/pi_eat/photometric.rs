//! Photometric tracking, the ablation baseline of GE-KLT ("w/o GE-KLT"): MonoGS's tracking
//! loss, λ_pho·mean |R − I| over high-gradient pixels of the observed image (Sobel magnitude
//! above a threshold) plus λ_geo·mean |D − D̃| over pixels with observed depth > 0.01 m and
//! rendered opacity > 0.95, minimised with Adam on the left-perturbation tangent of
//! camera_from_world through the rasterizer's pose gradients.

use crate::error::Result;
use crate::frontend::MIN_VALID_DEPTH_M;
use crate::mapping::e_smooth::sobel_magnitude;
use crate::mapping::optim::PoseAdam;
use crate::mapping::rendering_modules::MapRenderer;
use crate::raster::camera::View;
use crate::raster::gaussians::GaussianMap;
use crate::raster::PixelGrads;
use crate::trajectory::se3;
use isotherm_sequence::Pose;

/// Photometric tracking parameters: MonoGS's rates, its RGB-D `tracking_itr_num` (100) and
/// the `converged_threshold` of its `update_pose` (1e-4 on the norm of the step).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhotometricParams {
    /// Adam iterations at most.
    pub iterations: usize,
    /// Learning rate of the translation, m.
    pub translation_rate: f64,
    /// Learning rate of the rotation, rad.
    pub rotation_rate: f64,
    /// λ_pho.
    pub lambda_pho: f64,
    /// λ_geo (per m).
    pub lambda_geo: f64,
    /// Sobel magnitude (image in [0, 1]) a pixel needs to count.
    pub gradient_threshold: f64,
    /// Stop when the step is below this (m and rad).
    pub convergence: f64,
    /// Fewer high-gradient pixels than this marks the frame lost.
    pub min_pixels: usize,
    /// Rendered opacity a pixel needs for the depth term (as `tracking.min_opacity`).
    pub min_opacity: f64,
}

impl Default for PhotometricParams {
    fn default() -> Self {
        Self {
            iterations: 100,
            translation_rate: 1e-3,
            rotation_rate: 3e-3,
            lambda_pho: 0.9,
            lambda_geo: 0.1,
            gradient_threshold: 0.1,
            convergence: 1e-4,
            min_pixels: 200,
            min_opacity: 0.95,
        }
    }
}

/// The outcome.
#[derive(Debug, Clone, Copy)]
pub struct PhotometricResult {
    /// The estimate.
    pub camera_from_world: Pose,
    /// High-gradient pixels used.
    pub pixels: usize,
    /// Too few of them.
    pub lost: bool,
}

/// Tracks a frame (`target` in [0, 1], `depth_m` NaN where missing) from `initial`.
pub fn track_photometric(
    map: &GaussianMap<f32>,
    renderer: &MapRenderer,
    view: &View,
    target: &[f32],
    depth_m: &[f32],
    initial: &Pose,
    params: &PhotometricParams,
) -> Result<PhotometricResult> {
    let (w, h) = (view.intrinsics.width, view.intrinsics.height);
    let mask: Vec<bool> = sobel_magnitude(target, w, h).iter().map(|&g| f64::from(g) > params.gradient_threshold).collect();
    let pixels = mask.iter().filter(|m| **m).count();
    let mut pose = *initial;
    let mut adam = PoseAdam::new(params.translation_rate, params.rotation_rate);
    for _ in 0..params.iterations {
        let v = View { camera_from_world: pose, ..*view };
        let out = renderer.params.render(&renderer.backend, map, &v, &renderer.modules)?;
        let render = &out.render;
        let n_pho = pixels.max(1) as f32;
        let g_int: Vec<f32> = (0..w * h)
            .map(|i| if mask[i] { params.lambda_pho as f32 * (render.intensity[i] - target[i]).signum() / n_pho } else { 0.0 })
            .collect();
        let valid: Vec<bool> =
            (0..w * h).map(|i| depth_m[i] > MIN_VALID_DEPTH_M && render.opacity[i] > params.min_opacity as f32).collect();
        let n_geo = valid.iter().filter(|v| **v).count().max(1) as f32;
        let g_depth: Vec<f32> = (0..w * h)
            .map(|i| if valid[i] { params.lambda_geo as f32 * (render.depth[i] - depth_m[i]).signum() / n_geo } else { 0.0 })
            .collect();
        let pixel = PixelGrads { intensity: &g_int, depth: &g_depth, opacity: &[] };
        let Ok((grads, _)) = renderer.params.backward(&renderer.backend, map, &v, &out, &pixel, &renderer.modules) else {
            break;
        };
        let delta = adam.step(&grads.pose);
        pose = se3::perturb_left(&pose, &delta);
        if delta.iter().map(|d| d * d).sum::<f64>().sqrt() < params.convergence {
            break;
        }
    }
    Ok(PhotometricResult { camera_from_world: pose, pixels, lost: pixels < params.min_pixels })
}
