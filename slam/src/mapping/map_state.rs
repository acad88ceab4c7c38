//! Gaussian mapping over the keyframe window (PI-EAT-SLAM §IV.E, Eq. 18, plus the depth L1
//! term of its RGB-D base MonoGS):
//!
//! L = Σ_{k ∈ W ∪ R} (λ_pho·|R_k − I_k|₁ + λ_e-smooth·L_e-smooth(R_k) + λ_depth·|D_k − D̃_k|₁)
//!     + λ_iso·L_iso,
//!
//! over the window W plus `random_past` random earlier keyframes R, with Adam. I_k is the
//! preprocessed keyframe image in [0, 1]; means are per pixel (depth over valid pixels).
//! New Gaussians come from each new keyframe's depth where the map's accumulated opacity is
//! below `new_opacity_threshold` (one per s² pixels, s = `init_stride` scaled by the width over
//! `density_reference_width_px` so the density per field of view is resolution-independent;
//! isotropic, σ = 0.6·s·z/f);
//! Gaussians whose opacity falls below `prune_min_opacity`, or that `prune_after_keyframes`
//! keyframes after their birth have been seen by fewer than `prune_min_views` keyframes, are
//! removed. Random choices come from a counter-based hash of (seed, keyframe, iteration).

use crate::error::Result;
use crate::frontend::MIN_VALID_DEPTH_M;
use crate::mapping::e_smooth::{edge_aware_smoothness, edge_weights, EdgeWeightParams};
use crate::mapping::optim::{isotropic_loss, LearningRates, MapAdam, ScalarAdam};
use crate::mapping::rendering_modules::{MapRenderer, RenderingModules, RenderingParams};
use crate::raster::camera::{Intrinsics, View};
use crate::raster::gaussians::{logit, Gaussian, GaussianMap};
use crate::raster::{Backend, PixelGrads, Render};
use isotherm_sequence::Pose;
use nalgebra::Point3;
use std::sync::Arc;
use std::time::Instant;

/// Mapping parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MappingParams {
    /// Iterations after each new keyframe.
    pub iterations: usize,
    /// Iterations after the first keyframe.
    pub first_iterations: usize,
    /// λ_pho.
    pub lambda_pho: f64,
    /// λ_e-smooth (0 disables Eqs. 16–17).
    pub lambda_smooth: f64,
    /// α and β of Eq. 17.
    pub edge_weight: EdgeWeightParams,
    /// λ_depth (per m).
    pub lambda_depth: f64,
    /// λ_iso.
    pub lambda_iso: f64,
    /// Random past keyframes per iteration.
    pub random_past: usize,
    /// Adam learning rates.
    pub rates: LearningRates,
    /// Pixel stride of new Gaussians (at `density_reference_width_px`).
    pub init_stride: usize,
    /// Image width the stride is meant at: wider images space new Gaussians by
    /// `init_stride × width / density_reference_width_px` pixels, so the map's density per
    /// unit of field of view, and with it the cost of mapping, does not grow with the
    /// resolution (0: the stride in pixels at every resolution). Measured at 640×512 with the
    /// stride in pixels: 300k Gaussians and 0.59 FPS.
    pub density_reference_width_px: usize,
    /// Opacity of new Gaussians.
    pub init_opacity: f64,
    /// New Gaussians where the rendered opacity is below this.
    pub new_opacity_threshold: f64,
    /// Prune below this opacity.
    pub prune_min_opacity: f64,
    /// Prune Gaussians seen by fewer keyframes than this …
    pub prune_min_views: u32,
    /// … this many keyframes after their birth.
    pub prune_after_keyframes: usize,
    /// The rendering modules (§IV.D), learned with the map.
    pub rendering: RenderingParams,
}

impl Default for MappingParams {
    fn default() -> Self {
        Self {
            iterations: 6,
            first_iterations: 40,
            lambda_pho: 0.9,
            lambda_smooth: 0.1,
            edge_weight: EdgeWeightParams::default(),
            lambda_depth: 0.1,
            lambda_iso: 10.0,
            random_past: 2,
            rates: LearningRates { means: 1e-4, log_scales: 2e-3, rotations: 1e-3, opacity_logits: 2.5e-2, intensities: 5e-3 },
            init_stride: 2,
            density_reference_width_px: 320,
            init_opacity: 0.9,
            new_opacity_threshold: 0.95,
            prune_min_opacity: 0.05,
            prune_min_views: 3,
            prune_after_keyframes: 3,
            rendering: RenderingParams::default(),
        }
    }
}

/// Pixel spacing of new Gaussians in an image `width_px` wide (see
/// [`MappingParams::density_reference_width_px`]).
pub fn new_gaussian_spacing_px(params: &MappingParams, width_px: usize) -> f64 {
    let stride = params.init_stride.max(1) as f64;
    match params.density_reference_width_px {
        0 => stride,
        reference => stride * (width_px as f64 / reference as f64).max(1.0),
    }
}

/// A keyframe: its estimated pose and its observations.
#[derive(Debug, Clone)]
pub struct Keyframe {
    /// Keyframe number (0, 1, …).
    pub id: usize,
    /// Frame index in the sequence.
    pub frame_index: usize,
    /// Timestamp, ns.
    pub timestamp_ns: i64,
    /// Estimated pose.
    pub camera_from_world: Pose,
    /// Preprocessed image in [0, 1].
    pub target: Vec<f32>,
    /// Undistorted depth, m (NaN: none).
    pub depth_m: Vec<f32>,
    /// Ids of the Gaussians visible from it, sorted.
    pub visible: Vec<u64>,
    /// Median valid depth, m.
    pub median_depth_m: f64,
}

/// Milliseconds spent by the mapper.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MappingTiming {
    /// Total optimisation time.
    pub mapping_ms: f64,
    /// Of which in the edge-aware smoothness loss.
    pub smoothing_ms: f64,
    /// Iterations run.
    pub iterations: usize,
}

/// The map with its optimiser state and per-Gaussian bookkeeping.
#[derive(Debug, Clone, Default)]
pub struct MapState {
    /// The Gaussians.
    pub map: GaussianMap<f32>,
    /// Adam moments.
    pub adam: MapAdam,
    /// Stable ids.
    pub ids: Vec<u64>,
    /// Keyframe count at birth.
    pub birth: Vec<usize>,
    /// Keyframes that have seen each Gaussian.
    pub seen: Vec<u32>,
    /// The learned μ and α of the rendering modules.
    pub modules: RenderingModules,
    /// The rasterizer every render of the map goes through.
    pub backend: Backend,
    module_adam: ScalarAdam,
    next_id: u64,
}

/// Stable ids (sorted) of the Gaussians a render touched, given the map's id list.
pub fn ids_of(ids: &[u64], render: &Render<f32>) -> Vec<u64> {
    let mut out: Vec<u64> = render.touched().iter().map(|&i| ids[i as usize]).collect();
    out.sort_unstable();
    out
}

/// splitmix64: the counter-based stream of mapping's random choices.
pub fn hash(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476C_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Median of the finite, positive values.
pub fn median_depth_m(depth: &[f32]) -> f64 {
    let mut v: Vec<f32> = depth.iter().copied().filter(|d| *d > MIN_VALID_DEPTH_M).collect();
    if v.is_empty() {
        return 1.0;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f32::total_cmp);
    f64::from(*m)
}

/// Median of the valid depths in the 5 × 5 window around (x, y) (NaN when the centre is
/// invalid): new Gaussians sit on the denoised surface, not on one noisy sample.
fn median_depth_at(depth: &[f32], w: usize, h: usize, x: usize, y: usize) -> f64 {
    if !(depth[y * w + x] > MIN_VALID_DEPTH_M) {
        return f64::NAN;
    }
    let mut v: Vec<f32> = Vec::with_capacity(25);
    for yy in y.saturating_sub(2)..(y + 3).min(h) {
        for xx in x.saturating_sub(2)..(x + 3).min(w) {
            let d = depth[yy * w + xx];
            if d > MIN_VALID_DEPTH_M && (d - depth[y * w + x]).abs() < 0.05 * depth[y * w + x] {
                v.push(d);
            }
        }
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f32::total_cmp);
    f64::from(*m)
}

fn add_into(acc: &mut GaussianMap<f32>, g: &GaussianMap<f32>) {
    fn add<const N: usize>(a: &mut [[f32; N]], b: &[[f32; N]]) {
        for (x, y) in a.iter_mut().zip(b) {
            for k in 0..N {
                x[k] += y[k];
            }
        }
    }
    add(&mut acc.means, &g.means);
    add(&mut acc.log_scales, &g.log_scales);
    add(&mut acc.rotations, &g.rotations);
    for (x, y) in acc.opacity_logits.iter_mut().zip(&g.opacity_logits) {
        *x += y;
    }
    for (x, y) in acc.intensities.iter_mut().zip(&g.intensities) {
        *x += y;
    }
}

fn zeros(n: usize) -> GaussianMap<f32> {
    GaussianMap {
        means: vec![[0.0; 3]; n],
        log_scales: vec![[0.0; 3]; n],
        rotations: vec![[0.0; 4]; n],
        opacity_logits: vec![0.0; n],
        intensities: vec![0.0; n],
    }
}

impl MapState {
    /// An empty map rendered through `backend`.
    pub fn new(backend: Backend) -> Self {
        Self { backend, ..Self::default() }
    }

    /// Ids of the Gaussians a render touched, sorted.
    pub fn visible_ids(&self, render: &Render<f32>) -> Vec<u64> {
        ids_of(&self.ids, render)
    }

    /// Adds Gaussians from a keyframe's depth where `opacity` (the map's render there, if any)
    /// is below the threshold. Returns how many were added.
    pub fn densify(
        &mut self,
        kf: &Keyframe,
        intrinsics: &Intrinsics,
        opacity: Option<&[f32]>,
        params: &MappingParams,
        keyframe_count: usize,
    ) -> usize {
        let (w, h) = (intrinsics.width, intrinsics.height);
        let spacing = new_gaussian_spacing_px(params, w);
        let world_from_camera = kf.camera_from_world.inverse();
        let before = self.map.len();
        let (rows, columns) = ((h as f64 / spacing) as usize, (w as f64 / spacing) as usize);
        for y in (0..rows).map(|k| ((k as f64 + 0.5) * spacing) as usize) {
            for x in (0..columns).map(|k| ((k as f64 + 0.5) * spacing) as usize) {
                let i = y * w + x;
                let d = median_depth_at(&kf.depth_m, w, h, x, y);
                if !(d > f64::from(MIN_VALID_DEPTH_M)) || opacity.is_some_and(|o| f64::from(o[i]) >= params.new_opacity_threshold) {
                    continue;
                }
                let p = world_from_camera
                    * Point3::new(
                        (x as f64 + 0.5 - intrinsics.cx) / intrinsics.fx * d,
                        (y as f64 + 0.5 - intrinsics.cy) / intrinsics.fy * d,
                        d,
                    );
                let sigma = 0.6 * spacing * d / intrinsics.fx;
                self.map.push(Gaussian {
                    mean: [p.x as f32, p.y as f32, p.z as f32],
                    log_scale: [sigma.ln() as f32; 3],
                    rotation: [1.0, 0.0, 0.0, 0.0],
                    opacity_logit: logit(params.init_opacity) as f32,
                    intensity: kf.target[i],
                });
                self.ids.push(self.next_id);
                self.next_id += 1;
                self.birth.push(keyframe_count);
                self.seen.push(0);
            }
        }
        self.map.len() - before
    }

    /// Counts a keyframe's view of its visible Gaussians.
    pub fn mark_seen(&mut self, visible_sorted: &[u64]) {
        for (id, seen) in self.ids.iter().zip(self.seen.iter_mut()) {
            if visible_sorted.binary_search(id).is_ok() {
                *seen += 1;
            }
        }
    }

    /// Removes transparent and rarely seen Gaussians; returns how many.
    pub fn prune(&mut self, params: &MappingParams, keyframe_count: usize) -> usize {
        let keep: Vec<bool> = (0..self.map.len())
            .map(|i| {
                let transparent = f64::from(self.map.opacity(i)) < params.prune_min_opacity;
                let unseen = keyframe_count >= self.birth[i] + params.prune_after_keyframes && self.seen[i] < params.prune_min_views;
                !(transparent || unseen)
            })
            .collect();
        let removed = keep.iter().filter(|k| !**k).count();
        if removed > 0 {
            self.map.retain(&keep);
            self.adam.retain(&keep);
            let mut k = keep.iter();
            self.ids.retain(|_| *k.next().unwrap_or(&false));
            let mut k = keep.iter();
            self.birth.retain(|_| *k.next().unwrap_or(&false));
            let mut k = keep.iter();
            self.seen.retain(|_| *k.next().unwrap_or(&false));
        }
        removed
    }

    /// Gradient of one view's mapping loss, accumulated into `acc`; returns the loss.
    fn view_gradient(
        &self,
        kf: &Keyframe,
        intrinsics: &Intrinsics,
        params: &MappingParams,
        acc: &mut GaussianMap<f32>,
        module_grads: &mut [f64; 2],
        timing: &mut MappingTiming,
    ) -> Result<f64> {
        let view = View { intrinsics: *intrinsics, camera_from_world: kf.camera_from_world };
        let rendering = &params.rendering;
        let out = rendering.render(&self.backend, &self.map, &view, &self.modules)?;
        let render = &out.render;
        let (w, h) = (render.width, render.height);
        let m = (w * h) as f32;
        let mut g_int: Vec<f32> =
            render.intensity.iter().zip(&kf.target).map(|(r, t)| params.lambda_pho as f32 * (r - t).signum() / m).collect();
        let mut loss: f64 =
            render.intensity.iter().zip(&kf.target).map(|(r, t)| f64::from((r - t).abs())).sum::<f64>() / f64::from(m) * params.lambda_pho;
        if params.lambda_smooth > 0.0 {
            let start = Instant::now();
            let weights = edge_weights(&render.intensity, w, h, &params.edge_weight);
            loss +=
                params.lambda_smooth * edge_aware_smoothness(&render.intensity, w, h, &weights, params.lambda_smooth as f32, &mut g_int);
            timing.smoothing_ms += start.elapsed().as_secs_f64() * 1e3;
        }
        let valid = kf.depth_m.iter().filter(|d| **d > MIN_VALID_DEPTH_M).count().max(1) as f32;
        let g_depth: Vec<f32> = render
            .depth
            .iter()
            .zip(&kf.depth_m)
            .map(|(r, d)| if *d > MIN_VALID_DEPTH_M { params.lambda_depth as f32 * (r - d).signum() / valid } else { 0.0 })
            .collect();
        loss += render
            .depth
            .iter()
            .zip(&kf.depth_m)
            .filter(|(_, d)| **d > MIN_VALID_DEPTH_M)
            .map(|(r, d)| f64::from((r - d).abs()))
            .sum::<f64>()
            / f64::from(valid)
            * params.lambda_depth;
        let grads = PixelGrads { intensity: &g_int, depth: &g_depth, opacity: &[] };
        let (g, gm) = rendering.backward(&self.backend, &self.map, &view, &out, &grads, &self.modules)?;
        add_into(acc, &g.map);
        module_grads[0] += gm.extinction;
        module_grads[1] += gm.conduction;
        Ok(loss)
    }

    fn step_modules(&mut self, rendering: &RenderingParams, grads: &[f64; 2]) {
        if !rendering.any() {
            return;
        }
        let mut values = [self.modules.extinction_per_m, self.modules.conduction];
        let grads = [if rendering.atf { grads[0] } else { 0.0 }, if rendering.tcm { grads[1] } else { 0.0 }];
        self.module_adam.step(&mut values, &grads, &[rendering.extinction_rate, rendering.conduction_rate]);
        self.modules.extinction_per_m = values[0];
        self.modules.conduction = values[1].clamp(rendering.min_conduction, rendering.max_conduction);
    }

    /// The map's renderer: its rendering modules and their learned values.
    pub fn renderer(&self, rendering: &RenderingParams) -> MapRenderer {
        MapRenderer { backend: self.backend, params: *rendering, modules: self.modules }
    }

    /// Runs `iterations` of Adam over `window` plus random keyframes of `all`.
    pub fn optimise(
        &mut self,
        window: &[Arc<Keyframe>],
        all: &[Arc<Keyframe>],
        intrinsics: &Intrinsics,
        iterations: usize,
        params: &MappingParams,
        seed: u64,
    ) -> Result<MappingTiming> {
        let start = Instant::now();
        let mut timing = MappingTiming::default();
        self.adam.rates = params.rates;
        let newest = window.last().map_or(0, |k| k.id) as u64;
        let in_window: Vec<usize> = window.iter().map(|k| k.id).collect();
        let past: Vec<&Arc<Keyframe>> = all.iter().filter(|k| !in_window.contains(&k.id)).collect();
        for iteration in 0..iterations {
            if self.map.is_empty() {
                break;
            }
            let mut views: Vec<&Keyframe> = window.iter().map(|k| k.as_ref()).collect();
            for r in 0..params.random_past.min(past.len()) {
                let pick = hash(seed ^ hash(newest << 20 | (iteration as u64) << 4 | r as u64)) as usize % past.len();
                views.push(past[pick]);
            }
            let mut acc = zeros(self.map.len());
            let mut module_grads = [0.0; 2];
            for kf in views {
                self.view_gradient(kf, intrinsics, params, &mut acc, &mut module_grads, &mut timing)?;
            }
            isotropic_loss(&self.map, params.lambda_iso, &mut acc.log_scales);
            self.adam.step(&mut self.map, &acc);
            self.step_modules(&params.rendering, &module_grads);
            timing.iterations += 1;
        }
        timing.mapping_ms = start.elapsed().as_secs_f64() * 1e3;
        Ok(timing)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::CpuRasterizer;

    #[test]
    fn a_keyframe_of_a_plane_is_densified_and_its_map_renders_the_target() {
        let intr = Intrinsics::from_hfov(40, 32, 60.0);
        let n = 40 * 32;
        let target: Vec<f32> = (0..n).map(|i| if i % 40 < 20 { 0.2 } else { 0.8 }).collect();
        let kf = Arc::new(Keyframe {
            id: 0,
            frame_index: 0,
            timestamp_ns: 0,
            camera_from_world: Pose::identity(),
            target: target.clone(),
            depth_m: vec![2.0; n],
            visible: Vec::new(),
            median_depth_m: 2.0,
        });
        let mut state = MapState::default();
        let params = MappingParams::default();
        assert_eq!(state.densify(&kf, &intr, None, &params, 0), 20 * 16);
        let render = |s: &MapState| CpuRasterizer.render(&s.map, &View { intrinsics: intr, camera_from_world: Pose::identity() });
        let l1 = |r: &Render<f32>| r.intensity.iter().zip(&target).map(|(a, b)| f64::from((a - b).abs())).sum::<f64>() / n as f64;
        let before = l1(&render(&state));
        state.optimise(std::slice::from_ref(&kf), std::slice::from_ref(&kf), &intr, 60, &params, 1).unwrap();
        let after = render(&state);
        assert!(l1(&after) < 0.5 * before, "{before} -> {}", l1(&after));
        // A second densify where the map is already opaque adds nothing there.
        let opaque = vec![1.0f32; n];
        assert_eq!(state.densify(&kf, &intr, Some(&opaque), &params, 1), 0);
        assert!((median_depth_m(&kf.depth_m) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn new_gaussians_per_field_of_view_do_not_grow_with_the_resolution() {
        let densified = |w: usize, h: usize, params: &MappingParams| {
            let intr = Intrinsics::from_hfov(w, h, 50.0);
            let kf = Keyframe {
                id: 0,
                frame_index: 0,
                timestamp_ns: 0,
                camera_from_world: Pose::identity(),
                target: vec![0.5; w * h],
                depth_m: vec![3.0; w * h],
                visible: Vec::new(),
                median_depth_m: 3.0,
            };
            let mut state = MapState::default();
            let count = state.densify(&kf, &intr, None, params, 0);
            (count, state.map.log_scales[0][0].exp() / 3.0 * intr.fx as f32)
        };
        let params = MappingParams::default();
        let (low, sigma_low_px) = densified(320, 256, &params);
        assert_eq!(low, 160 * 128, "at the reference width the stride is init_stride pixels");
        for (w, h) in [(640, 512), (480, 384)] {
            let (count, sigma_px) = densified(w, h, &params);
            assert!((count as f64 / low as f64 - 1.0).abs() < 0.02, "{w}×{h}: {count} vs {low}");
            // The same angular size: σ in pixels scales with the width.
            assert!((sigma_px / sigma_low_px - w as f32 / 320.0).abs() < 1e-3, "{sigma_px} vs {sigma_low_px}");
        }
        // Switched off, the count grows with the pixel count.
        let fixed = MappingParams { density_reference_width_px: 0, ..params };
        assert_eq!(densified(640, 512, &fixed).0, 4 * low);
        assert_eq!(densified(160, 128, &params).0, densified(160, 128, &fixed).0, "narrower images keep the stride");
    }
}
