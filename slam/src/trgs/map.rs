//! TRGS-SLAM's Gaussian map and its bookkeeping (§3, the official `GaussianManager` and
//! densification strategy): stable ids (for the keyframe IoU), the Adam state, the
//! view-diversity moments, the image-plane gradient statistics of densification, and the
//! three ways Gaussians are born or die:
//!
//! - **initialisation:** N Gaussians on the plane one unit in front of the first camera, at
//!   randomly drawn pixels, with the pixel's intensity, opacity ½ and an isotropic scale of the
//!   pixel footprint times √(pixels / N);
//! - **back-projection at a new keyframe:** where the rendered opacity is below 0.95, new
//!   Gaussians at the keyframe's median rendered depth m — or, with `new_depth_spread` s > 1,
//!   at depths drawn log-uniformly over [m / s, m·s] (at most `max_new_gaussians` × the
//!   fraction of such pixels; none below `skip_new_fraction`); scale as above (the official
//!   code takes the mean distance to 3 neighbours, the same footprint for a uniform draw);
//! - **refinement** every `refine_every` mapping steps: Gaussians whose mean image-plane
//!   gradient exceeds `grow_grad2d` are split in two (scales / 1.6, offset ± one scale along
//!   their largest axis), those below `prune_opacity` removed, and after the warm-up the
//!   view-diversity reset clamps the opacity of narrowly seen Gaussians.
//!
//! Random draws come from counter-based streams keyed by (seed, stream, index): the map does
//! not depend on thread timing.

use super::config::MappingParams;
use super::view_diversity::{ViewDiversity, ViewDiversityParams};
use crate::mapping::map_state::hash;
use crate::mapping::optim::{LearningRates, MapAdam};
use crate::raster::camera::Intrinsics;
use crate::raster::gaussians::{logit, Gaussian, GaussianMap};
use isotherm_sequence::Pose;
use nalgebra::{Point3, UnitQuaternion, Vector3};

/// Stream ids of the random draws.
const STREAM_INIT: u64 = 1;
const STREAM_BACK_PROJECT: u64 = 2;
const STREAM_BACK_PROJECT_DEPTH: u64 = 3;

/// Uniform in [0, 1) from (seed, stream, counter).
pub fn uniform(seed: u64, stream: u64, counter: u64) -> f64 {
    let h = hash(hash(seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15)) ^ counter);
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// The map and its optimiser state.
#[derive(Debug, Clone, PartialEq)]
pub struct TrgsMap {
    /// The Gaussians (world frame).
    pub map: GaussianMap<f32>,
    /// A stable id per Gaussian.
    pub ids: Vec<u64>,
    next_id: u64,
    /// Adam over the Gaussians.
    pub adam: MapAdam,
    /// Viewing-direction second moments.
    pub diversity: ViewDiversity,
    /// Σ image-plane gradient norms since the last refinement.
    grad2d_sum: Vec<f64>,
    /// Renders in which each Gaussian was visible since the last refinement.
    grad2d_count: Vec<u32>,
}

/// What a refinement did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RefineReport {
    /// Gaussians split.
    pub split: usize,
    /// Gaussians pruned.
    pub pruned: usize,
    /// Gaussians whose opacity was reset.
    pub reset: usize,
}

impl TrgsMap {
    /// An empty map with the configured rates.
    pub fn new(params: &MappingParams) -> Self {
        let rates = LearningRates {
            means: params.means_lr,
            log_scales: params.scales_lr,
            rotations: params.rotations_lr,
            opacity_logits: params.opacities_lr,
            intensities: params.intensities_lr,
        };
        Self {
            map: GaussianMap::new(),
            ids: Vec::new(),
            next_id: 0,
            adam: MapAdam::new(rates),
            diversity: ViewDiversity::new(0),
            grad2d_sum: Vec::new(),
            grad2d_count: Vec::new(),
        }
    }

    /// Gaussians in the map.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    /// Whether the map is empty.
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    fn push(&mut self, g: Gaussian<f32>) {
        self.map.push(g);
        self.ids.push(self.next_id);
        self.next_id += 1;
        self.diversity.push(1);
        self.grad2d_sum.push(0.0);
        self.grad2d_count.push(0);
    }

    fn retain(&mut self, keep: &[bool]) {
        self.map.retain(keep);
        self.adam.retain(keep);
        self.diversity.retain(keep);
        let mut flags = keep.iter();
        self.ids.retain(|_| *flags.next().unwrap_or(&false));
        let mut flags = keep.iter();
        self.grad2d_sum.retain(|_| *flags.next().unwrap_or(&false));
        let mut flags = keep.iter();
        self.grad2d_count.retain(|_| *flags.next().unwrap_or(&false));
    }

    /// Adds one Gaussian per pixel of `pixels` (raster coordinates of centres), at `depth`
    /// along the rays of `intrinsics` from `world_from_camera`, with the intensities of
    /// `intensity(pixel)`.
    fn add_on_rays(
        &mut self,
        pixels: &[[f64; 2]],
        depth: impl Fn(usize) -> f64,
        k: &Intrinsics,
        world_from_camera: &Pose,
        intensity: impl Fn([f64; 2]) -> f32,
    ) {
        let spacing_px = ((k.width * k.height) as f64 / pixels.len().max(1) as f64).sqrt();
        for (i, &[u, v]) in pixels.iter().enumerate() {
            let depth = depth(i);
            let log_scale = (depth / k.fx * spacing_px).max(1e-6).ln() as f32;
            let ray = Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
            let mean = world_from_camera * Point3::from(ray * depth);
            self.push(Gaussian {
                mean: [mean.x as f32, mean.y as f32, mean.z as f32],
                log_scale: [log_scale; 3],
                rotation: [1.0, 0.0, 0.0, 0.0],
                opacity_logit: 0.0,
                intensity: intensity([u, v]),
            });
        }
    }

    /// The initial plane one unit in front of the first camera (at the identity).
    pub fn initialise(&mut self, count: usize, k: &Intrinsics, image: &[f32], seed: u64) {
        let pixels: Vec<[f64; 2]> = (0..count as u64)
            .map(|i| [uniform(seed, STREAM_INIT, 2 * i) * k.width as f64, uniform(seed, STREAM_INIT, 2 * i + 1) * k.height as f64])
            .collect();
        self.add_on_rays(&pixels, |_| 1.0, k, &Pose::identity(), |p| sample(image, k, p));
    }

    /// New Gaussians of a keyframe (see the module documentation); returns how many.
    #[allow(clippy::too_many_arguments)]
    pub fn back_project(
        &mut self,
        opacity: &[f32],
        image: &[f32],
        median_depth: f64,
        k: &Intrinsics,
        world_from_camera: &Pose,
        params: &MappingParams,
        seed: u64,
        keyframe: u64,
    ) -> usize {
        let open: Vec<usize> = (0..opacity.len()).filter(|&i| (opacity[i] as f64) < params.back_project_alpha).collect();
        let fraction = open.len() as f64 / opacity.len().max(1) as f64;
        if fraction < params.skip_new_fraction || !(median_depth > 0.0) {
            return 0;
        }
        let count = ((params.max_new_gaussians as f64 * fraction).round() as usize).max(1);
        let pixels: Vec<[f64; 2]> = (0..count as u64)
            .map(|i| {
                let pick = open[(uniform(seed, STREAM_BACK_PROJECT, (keyframe << 32) | (3 * i)) * open.len() as f64) as usize % open.len()];
                let jitter = [
                    uniform(seed, STREAM_BACK_PROJECT, (keyframe << 32) | (3 * i + 1)),
                    uniform(seed, STREAM_BACK_PROJECT, (keyframe << 32) | (3 * i + 2)),
                ];
                [(pick % k.width) as f64 + jitter[0], (pick / k.width) as f64 + jitter[1]]
            })
            .collect();
        // Depth hypotheses log-uniform over [m / s, m·s] around the median m (s = 1: all at m).
        let spread_ln = params.new_depth_spread.max(1.0).ln();
        let depth = |i: usize| {
            let u = uniform(seed, STREAM_BACK_PROJECT_DEPTH, (keyframe << 32) | i as u64);
            median_depth * (spread_ln * (2.0 * u - 1.0)).exp()
        };
        self.add_on_rays(&pixels, depth, k, world_from_camera, |p| sample(image, k, p));
        count
    }

    /// Accumulates the densification statistics of one render: the image-plane norm of each
    /// visible Gaussian's mean gradient (its world gradient times depth / f_x).
    pub fn accumulate_grad2d(&mut self, mean_grads: &[[f32; 3]], visible: &[u32], camera_from_world: &Pose, fx: f64) {
        for &i in visible {
            let i = i as usize;
            let (Some(g), Some(m)) = (mean_grads.get(i), self.map.means.get(i)) else { continue };
            let p = camera_from_world * Point3::new(m[0] as f64, m[1] as f64, m[2] as f64);
            if p.z <= 0.0 {
                continue;
            }
            let norm = Vector3::new(g[0] as f64, g[1] as f64, g[2] as f64).norm() * p.z / fx;
            self.grad2d_sum[i] += norm;
            self.grad2d_count[i] += 1;
        }
    }

    /// Split, prune, and (when `reset` is given) the view-diversity opacity reset.
    pub fn refine(&mut self, params: &MappingParams, reset: Option<&ViewDiversityParams>) -> RefineReport {
        let mut report = RefineReport::default();
        let n = self.len();
        let grow: Vec<usize> =
            (0..n).filter(|&i| self.grad2d_count[i] > 0 && self.grad2d_sum[i] / self.grad2d_count[i] as f64 > params.grow_grad2d).collect();
        let mut keep = vec![true; n];
        for &i in &grow {
            let g = self.map.get(i);
            let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                g.rotation[0] as f64,
                g.rotation[1] as f64,
                g.rotation[2] as f64,
                g.rotation[3] as f64,
            ));
            let axis = (0..3).max_by(|&a, &b| g.log_scale[a].total_cmp(&g.log_scale[b])).unwrap_or(0);
            let mut offset = Vector3::zeros();
            offset[axis] = (g.log_scale[axis] as f64).exp();
            let offset = q * offset;
            for sign in [-1.0, 1.0] {
                let mut child = g;
                child.mean =
                    [g.mean[0] + (sign * offset.x) as f32, g.mean[1] + (sign * offset.y) as f32, g.mean[2] + (sign * offset.z) as f32];
                child.log_scale = g.log_scale.map(|s| s - 1.6f32.ln());
                self.push(child);
            }
            keep[i] = false;
            report.split += 1;
        }
        keep.resize(self.len(), true);
        let floor = logit(params.prune_opacity) as f32;
        for (i, k) in keep.iter_mut().enumerate() {
            if *k && self.map.opacity_logits[i] < floor {
                *k = false;
                report.pruned += 1;
            }
        }
        self.retain(&keep);
        self.grad2d_sum.iter_mut().for_each(|v| *v = 0.0);
        self.grad2d_count.iter_mut().for_each(|v| *v = 0);
        if let Some(reset) = reset {
            let selected = self.diversity.reset(&mut self.map, reset);
            self.adam.zero_moments(&selected);
            report.reset = selected.len();
        }
        report
    }

    /// Applies w' = s·R_a·w to the map (the IMU initialisation's world alignment; the caller
    /// scales the means' learning rate with it once the second stage is done, `imu_stage`).
    pub fn transform(&mut self, rotation: &nalgebra::Rotation3<f64>, scale: f64) {
        let q = UnitQuaternion::from_rotation_matrix(rotation);
        for (m, (s, r)) in self.map.means.iter_mut().zip(self.map.log_scales.iter_mut().zip(self.map.rotations.iter_mut())) {
            let p = rotation * Vector3::new(m[0] as f64, m[1] as f64, m[2] as f64) * scale;
            *m = [p.x as f32, p.y as f32, p.z as f32];
            *s = s.map(|v| v + scale.ln() as f32);
            let old = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r[0] as f64, r[1] as f64, r[2] as f64, r[3] as f64));
            let new = q * old;
            *r = [new.w as f32, new.i as f32, new.j as f32, new.k as f32];
        }
        self.adam.reset();
    }

    /// Sorted ids of the Gaussians at map indices `visible`.
    pub fn ids_of(&self, visible: &[u32]) -> Vec<u64> {
        let mut ids: Vec<u64> = visible.iter().filter_map(|&i| self.ids.get(i as usize).copied()).collect();
        ids.sort_unstable();
        ids
    }
}

/// Bilinear sample of a raster-grid image at pixel-centre coordinates `p` (edge-clamped).
fn sample(image: &[f32], k: &Intrinsics, p: [f64; 2]) -> f32 {
    let (w, h) = (k.width, k.height);
    let x = (p[0] - 0.5).clamp(0.0, (w - 1) as f64);
    let y = (p[1] - 0.5).clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let at = |x: usize, y: usize| image[y * w + x];
    (at(x0, y0) * (1.0 - fx) + at(x1, y0) * fx) * (1.0 - fy) + (at(x0, y1) * (1.0 - fx) + at(x1, y1) * fx) * fy
}

/// |A ∩ B| / |A ∪ B| of two sorted id lists (1 when both are empty).
pub fn iou(a: &[u64], b: &[u64]) -> f64 {
    let (mut i, mut j, mut inter) = (0, 0, 0usize);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                inter += 1;
                i += 1;
                j += 1;
            }
        }
    }
    let union = a.len() + b.len() - inter;
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intrinsics() -> Intrinsics {
        Intrinsics { fx: 50.0, fy: 50.0, cx: 20.0, cy: 16.0, width: 40, height: 32 }
    }

    #[test]
    fn the_initial_plane_lies_one_unit_ahead_with_the_pixels_intensities() {
        let k = intrinsics();
        let image: Vec<f32> = (0..40 * 32).map(|i| (i % 40) as f32 / 40.0).collect();
        let mut m = TrgsMap::new(&MappingParams::default());
        m.initialise(200, &k, &image, 3);
        assert_eq!(m.len(), 200);
        for g in 0..200 {
            let [x, _, z] = m.map.means[g];
            assert!((z - 1.0).abs() < 1e-6);
            // Column u = fx·x + cx; the image is the column / 40 (bilinear, centres at +½).
            let u = 50.0 * x as f64 + 20.0;
            let expected = ((u - 0.5).clamp(0.0, 39.0) / 40.0) as f32;
            assert!((m.map.intensities[g] - expected).abs() < 1e-4, "{g}");
        }
        let again = {
            let mut m2 = TrgsMap::new(&MappingParams::default());
            m2.initialise(200, &k, &image, 3);
            m2
        };
        assert_eq!(m, again);
    }

    #[test]
    fn back_projection_only_where_the_map_is_open_and_at_the_median_depth() {
        let k = intrinsics();
        let mut opacity = vec![1.0f32; 40 * 32];
        for y in 0..32 {
            for x in 0..10 {
                opacity[y * 40 + x] = 0.0;
            }
        }
        let image = vec![0.5f32; 40 * 32];
        let params = MappingParams { max_new_gaussians: 400, new_depth_spread: 1.0, ..Default::default() };
        let mut m = TrgsMap::new(&params);
        let n = m.back_project(&opacity, &image, 2.5, &k, &Pose::identity(), &params, 1, 7);
        assert_eq!(n, 100);
        for g in 0..n {
            let [x, _, z] = m.map.means[g];
            assert!((z - 2.5).abs() < 1e-5);
            let u = 50.0 * x as f64 / 2.5 + 20.0;
            assert!((0.0..10.0).contains(&u), "{u}");
        }
        let closed = vec![1.0f32; 40 * 32];
        assert_eq!(m.back_project(&closed, &image, 2.5, &k, &Pose::identity(), &params, 1, 8), 0);
    }

    #[test]
    fn a_depth_spread_draws_log_uniform_depths_on_the_same_rays_with_the_same_angular_size() {
        let k = intrinsics();
        let opacity = vec![0.0f32; 40 * 32];
        let image = vec![0.5f32; 40 * 32];
        let params = MappingParams { max_new_gaussians: 2000, new_depth_spread: 2.0, ..Default::default() };
        let mut m = TrgsMap::new(&params);
        let n = m.back_project(&opacity, &image, 2.5, &k, &Pose::identity(), &params, 1, 7);
        let logs: Vec<f64> = (0..n).map(|g| (m.map.means[g][2] as f64 / 2.5).ln()).collect();
        let (lo, hi) = logs.iter().fold((f64::MAX, f64::MIN), |(a, b), &l| (a.min(l), b.max(l)));
        // Over [ln ½, ln 2]: uniform, so the extremes come near both ends and the mean near 0.
        assert!(lo >= -(2f64.ln()) - 1e-5 && hi <= 2f64.ln() + 1e-5, "{lo} {hi}");
        assert!(lo < -0.65 && hi > 0.65, "{lo} {hi}");
        let mean = logs.iter().sum::<f64>() / n as f64;
        let var = logs.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.03, "{mean}");
        // A uniform law over [−a, a] has variance a²/3.
        assert!((var / (2f64.ln().powi(2) / 3.0) - 1.0).abs() < 0.1, "{var}");
        for g in 0..n {
            // Scale / depth is the same for every Gaussian (the same angular footprint).
            let ratio = (m.map.log_scales[g][0] as f64).exp() / m.map.means[g][2] as f64;
            let first = (m.map.log_scales[0][0] as f64).exp() / m.map.means[0][2] as f64;
            assert!((ratio / first - 1.0).abs() < 1e-4);
        }
    }

    #[test]
    fn refinement_splits_high_gradient_gaussians_and_prunes_transparent_ones() {
        let k = intrinsics();
        let params = MappingParams { grow_grad2d: 1e-3, prune_opacity: 0.01, ..Default::default() };
        let mut m = TrgsMap::new(&params);
        m.initialise(3, &k, &vec![0.5; 40 * 32], 1);
        m.map.opacity_logits[2] = logit(0.001) as f32;
        let grads = vec![[0.0f32, 0.0, 1.0], [0.0; 3], [0.0; 3]];
        m.accumulate_grad2d(&grads, &[0, 1, 2], &Pose::identity(), 50.0);
        let before = m.map.get(0);
        let ids = m.ids.clone();
        let r = m.refine(&params, None);
        assert_eq!((r.split, r.pruned, r.reset), (1, 1, 0));
        assert_eq!(m.len(), 3);
        assert_eq!(m.ids[0], ids[1]);
        let scale = (before.log_scale[0] as f64).exp();
        for child in [m.map.get(1), m.map.get(2)] {
            assert!((child.log_scale[0] - (before.log_scale[0] - 1.6f32.ln())).abs() < 1e-6);
            let d = Vector3::new(
                (child.mean[0] - before.mean[0]) as f64,
                (child.mean[1] - before.mean[1]) as f64,
                (child.mean[2] - before.mean[2]) as f64,
            );
            assert!((d.norm() - scale).abs() < 1e-6 * scale.max(1.0));
        }
    }

    #[test]
    fn the_world_alignment_moves_the_map_and_leaves_the_rates() {
        let k = intrinsics();
        let params = MappingParams::default();
        let mut m = TrgsMap::new(&params);
        m.initialise(5, &k, &vec![0.5; 40 * 32], 2);
        let before = m.clone();
        let rotation = nalgebra::Rotation3::from_scaled_axis(Vector3::new(0.3, -0.2, 1.1));
        m.transform(&rotation, 4.0);
        for g in 0..5 {
            let [x, y, z] = before.map.means[g];
            let expected = rotation * Vector3::new(x as f64, y as f64, z as f64) * 4.0;
            let [a, b, c] = m.map.means[g];
            assert!((Vector3::new(a as f64, b as f64, c as f64) - expected).norm() < 1e-5);
            assert!((m.map.log_scales[g][1] - before.map.log_scales[g][1] - 4f32.ln()).abs() < 1e-6);
        }
        let (r, r0) = (m.adam.rates, before.adam.rates);
        assert_eq!(r, r0);
    }

    #[test]
    fn iou_of_sorted_ids() {
        assert_eq!(iou(&[1, 2, 3, 4], &[3, 4, 5, 6]), 2.0 / 6.0);
        assert_eq!(iou(&[], &[]), 1.0);
        assert_eq!(iou(&[1], &[]), 0.0);
    }
}
