//! View-diversity opacity reset (TRGS-SLAM §4): a Gaussian seen from a narrow cone of
//! directions is poorly constrained, so its opacity is reset and the optimisation must earn it
//! back from views that agree.
//!
//! For each Gaussian g, V_g = Σ d dᵀ over every render in which g is visible, d the unit
//! direction from the camera centre to g's mean. Its condition number κ(V_g) = λ_max/λ_min (V_g
//! is symmetric positive semi-definite, so this is the 2-norm condition number) is ∞ for a
//! rank-deficient V_g — seen from one direction only, or never seen (TRGS treats the NaN of a
//! zero matrix as ∞ too). At a refinement, every Gaussian with ln κ(V_g) above the threshold
//! (TRGS: 8) has its opacity clamped to at most `reset_opacity` (TRGS: half the pruning
//! opacity, 0.005) and its optimiser moments cleared by the caller; then every V_g is zeroed.
//! TRGS applies it only after a warm-up of 40 keyframes.
//!
//! # The parallax criterion (an option, not the paper's)
//! A camera walking along a line sees every Gaussian from a planar fan of directions: V_g has
//! rank 2 and κ = ∞ however wide the fan, so the paper's criterion resets nearly the whole map
//! on a straight walk (measured: 17k → 1.3–7k Gaussians, tracking lost; BENCHMARKS.md). Yet
//! rays in one plane triangulate a point fully (each ray fixes the two coordinates across
//! it). What a point's position needs is parallax, the spread of directions in any one plane:
//! λ_max/λ_mid of V_g (≈ 1/σ² for an angular spread σ in the widest plane). With
//! `criterion = "parallax"` the threshold applies to ln(λ_max/λ_mid) instead; a narrow cone
//! (or a single direction) is still reset.
//!
//! Invariants: one matrix per Gaussian, kept in step with the map (`push`, `retain`); the
//! selection depends only on the accumulated directions, never on thread timing.

use crate::raster::gaussians::{logit, GaussianMap};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// Which spread of the viewing directions decides the reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DiversityCriterion {
    /// ln(λ_max/λ_min), the paper's condition number.
    #[default]
    Condition,
    /// ln(λ_max/λ_mid): the parallax in the widest plane of directions (see the module doc).
    Parallax,
}

/// The reset's settings (TRGS defaults; `[view_diversity]` in the TRGS configuration).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViewDiversityParams {
    /// ln κ above which a Gaussian is reset (`condition_num_thresh`).
    pub log_condition_threshold: f64,
    /// The opacity a reset Gaussian is clamped to at most (TRGS: half of the pruning opacity
    /// 0.01; it does not follow a changed `mapping.prune_opacity`).
    pub reset_opacity: f64,
    /// The eigenvalue ratio the threshold applies to.
    pub criterion: DiversityCriterion,
}

impl Default for ViewDiversityParams {
    fn default() -> Self {
        Self { log_condition_threshold: 8.0, reset_opacity: 0.005, criterion: DiversityCriterion::Condition }
    }
}

/// The accumulated second moments of the viewing directions, one per Gaussian.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ViewDiversity {
    second_moments: Vec<Matrix3<f64>>,
}

impl ViewDiversity {
    /// Zero matrices for `n` Gaussians.
    pub fn new(n: usize) -> Self {
        Self { second_moments: vec![Matrix3::zeros(); n] }
    }

    /// Gaussians tracked.
    pub fn len(&self) -> usize {
        self.second_moments.len()
    }

    /// Whether no Gaussian is tracked.
    pub fn is_empty(&self) -> bool {
        self.second_moments.is_empty()
    }

    /// Adds `n` new Gaussians (never seen).
    pub fn push(&mut self, n: usize) {
        self.second_moments.extend(std::iter::repeat_n(Matrix3::zeros(), n));
    }

    /// Keeps the Gaussians where `keep` is true (as `GaussianMap::retain`).
    pub fn retain(&mut self, keep: &[bool]) {
        let mut flags = keep.iter();
        self.second_moments.retain(|_| flags.next().copied().unwrap_or(false));
    }

    /// The second moment of Gaussian `i`.
    pub fn second_moment(&self, i: usize) -> Option<&Matrix3<f64>> {
        self.second_moments.get(i)
    }

    /// Adds the viewing direction from `camera_centre_in_world` to each `visible` Gaussian of
    /// `map` (indices into the map; ones out of range, or at the camera centre, are skipped).
    pub fn accumulate(&mut self, map: &GaussianMap<f32>, camera_centre_in_world: &Vector3<f64>, visible: &[u32]) {
        for &i in visible {
            let (Some(mean), Some(v)) = (map.means.get(i as usize), self.second_moments.get_mut(i as usize)) else { continue };
            let d = Vector3::new(f64::from(mean[0]), f64::from(mean[1]), f64::from(mean[2])) - camera_centre_in_world;
            let norm = d.norm();
            if norm > 0.0 && norm.is_finite() {
                let u = d / norm;
                *v += u * u.transpose();
            }
        }
    }

    /// ln κ(V_i): +∞ where V_i is rank-deficient (one direction, or none).
    pub fn log_condition(&self, i: usize) -> f64 {
        self.second_moments.get(i).map_or(f64::INFINITY, |v| log_ratio(v, 0))
    }

    /// ln(λ_max/λ_mid) of V_i: +∞ where V_i has rank 1 or 0.
    pub fn log_parallax(&self, i: usize) -> f64 {
        self.second_moments.get(i).map_or(f64::INFINITY, |v| log_ratio(v, 1))
    }

    /// The Gaussians whose ln ratio (of `params.criterion`) exceeds the threshold, in index order.
    pub fn select(&self, params: &ViewDiversityParams) -> Vec<usize> {
        let ratio = |i| match params.criterion {
            DiversityCriterion::Condition => self.log_condition(i),
            DiversityCriterion::Parallax => self.log_parallax(i),
        };
        (0..self.len()).filter(|&i| ratio(i) > params.log_condition_threshold).collect()
    }

    /// Resets the selected Gaussians' opacity (clamped to at most `reset_opacity`), zeroes
    /// every matrix, and returns the selection (whose optimiser moments the caller clears).
    pub fn reset(&mut self, map: &mut GaussianMap<f32>, params: &ViewDiversityParams) -> Vec<usize> {
        let selected = self.select(params);
        let ceiling = logit(params.reset_opacity) as f32;
        for &i in &selected {
            if let Some(o) = map.opacity_logits.get_mut(i) {
                *o = o.min(ceiling);
            }
        }
        self.second_moments.iter_mut().for_each(|v| *v = Matrix3::zeros());
        selected
    }
}

/// ln(λ_max/λ_k) of a symmetric positive semi-definite matrix, λ_k its k-th smallest
/// eigenvalue (0: λ_min, the condition number; 1: λ_mid); +∞ when λ_k is not positive (to
/// within rounding of λ_max).
fn log_ratio(v: &Matrix3<f64>, k: usize) -> f64 {
    let mut eigen: [f64; 3] = SymmetricEigen::new(*v).eigenvalues.into();
    eigen.sort_unstable_by(f64::total_cmp);
    let (lo, hi) = (eigen[k], eigen[2]);
    if !(hi > 0.0) || !(lo > hi * f64::EPSILON * 8.0) {
        return f64::INFINITY;
    }
    (hi / lo).ln()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::gaussians::{sigmoid, Gaussian};

    fn map(means: &[[f32; 3]]) -> GaussianMap<f32> {
        let mut map = GaussianMap::new();
        for &mean in means {
            map.push(Gaussian {
                mean,
                log_scale: [-3.0; 3],
                rotation: [1.0, 0.0, 0.0, 0.0],
                opacity_logit: logit(0.8) as f32,
                intensity: 0.5,
            });
        }
        map
    }

    #[test]
    fn the_condition_number_follows_the_spread_of_viewing_directions() {
        // A Gaussian at the origin seen from cameras spread over ±a around +z at distance 1.
        let cond_for = |half_angle: f64| {
            let m = map(&[[0.0, 0.0, 0.0]]);
            let mut v = ViewDiversity::new(1);
            for (x, y) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
                let c = Vector3::new(x * half_angle.sin(), y * half_angle.sin(), -half_angle.cos());
                v.accumulate(&m, &c, &[0]);
            }
            v.log_condition(0)
        };
        // V = diag(sin²a/2·2, sin²a/2·2, 4cos²a) over the four views: κ = 2cos²a / sin²a.
        for a in [0.01_f64, 0.1, 0.5] {
            let expected = (2.0 * a.cos().powi(2) / a.sin().powi(2)).ln();
            assert!((cond_for(a) - expected).abs() < 1e-9, "a = {a}: {} vs {expected}", cond_for(a));
        }
        let one_view = {
            let mut v = ViewDiversity::new(1);
            v.accumulate(&map(&[[0.0, 0.0, 0.0]]), &Vector3::new(0.0, 0.0, -2.0), &[0]);
            v.log_condition(0)
        };
        assert_eq!(one_view, f64::INFINITY, "one direction is rank 1");
        assert_eq!(ViewDiversity::new(1).log_condition(0), f64::INFINITY, "never seen");
    }

    #[test]
    fn the_reset_selects_exactly_the_gaussians_above_the_threshold_and_clears_the_matrices() {
        // Five Gaussians on a line, seen from cameras at increasing spreads: ln κ known for each.
        let means: Vec<[f32; 3]> = (0..5).map(|i| [i as f32 * 10.0, 0.0, 0.0]).collect();
        let mut m = map(&means);
        let mut v = ViewDiversity::new(5);
        let spreads = [0.001_f64, 0.01, 0.03, 0.2, 0.6];
        for (i, a) in spreads.iter().enumerate() {
            let target = Vector3::new(f64::from(means[i][0]), 0.0, 0.0);
            for (x, y) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
                v.accumulate(&m, &(target + Vector3::new(x * a.sin(), y * a.sin(), -a.cos())), &[i as u32]);
            }
        }
        let logs: Vec<f64> = (0..5).map(|i| v.log_condition(i)).collect();
        let params = ViewDiversityParams::default();
        let expected: Vec<usize> = (0..5).filter(|&i| logs[i] > params.log_condition_threshold).collect();
        eprintln!("ln κ per Gaussian: {logs:.3?}; above {}: {expected:?}", params.log_condition_threshold);
        assert_eq!(expected, vec![0, 1], "the two narrowest cones (ln κ 14.5 and 9.9) are above 8, 0.03 rad (7.7) is not");
        let before = m.opacity_logits.clone();
        let selected = v.reset(&mut m, &params);
        assert_eq!(selected, expected);
        for i in 0..5 {
            if selected.contains(&i) {
                assert!((f64::from(sigmoid(m.opacity_logits[i])) - params.reset_opacity).abs() < 1e-6);
            } else {
                assert_eq!(m.opacity_logits[i], before[i], "Gaussian {i} untouched");
            }
        }
        assert!((0..5).all(|i| v.second_moment(i) == Some(&Matrix3::zeros())), "every matrix is zeroed after a reset");
        // A Gaussian already below the ceiling keeps its opacity.
        let mut low = map(&[[0.0, 0.0, 0.0]]);
        low.opacity_logits[0] = logit(0.001) as f32;
        let kept = low.opacity_logits[0];
        ViewDiversity::new(1).reset(&mut low, &params);
        assert_eq!(low.opacity_logits[0], kept);
    }

    /// Camera centres on a line (a straight walk) give a planar fan: the paper's criterion
    /// resets the Gaussian however wide the fan, the parallax criterion only when the fan is
    /// narrow; a single direction is reset by both.
    #[test]
    fn the_parallax_criterion_keeps_a_planar_fan_and_resets_a_narrow_one() {
        let m = map(&[[0.0, 0.0, 4.0]]);
        let fan = |baseline_m: f64| {
            let mut v = ViewDiversity::new(1);
            for k in 0..11 {
                v.accumulate(&m, &Vector3::new(baseline_m * (k as f64 / 10.0 - 0.5), 0.0, 0.0), &[0]);
            }
            v
        };
        let parallax = ViewDiversityParams { criterion: DiversityCriterion::Parallax, ..Default::default() };
        let wide = fan(1.0);
        // Directions spread over ±0.125 rad in the x–z plane: λ_mid/λ_max ≈ mean of tan², ≈ 0.0055.
        assert_eq!(wide.log_condition(0), f64::INFINITY, "a planar fan is rank 2");
        assert!((wide.log_parallax(0) - 5.2).abs() < 0.2, "ln(λ_max/λ_mid) = {}", wide.log_parallax(0));
        assert_eq!(wide.select(&ViewDiversityParams::default()), vec![0], "the paper's criterion resets it");
        assert!(wide.select(&parallax).is_empty(), "the parallax criterion keeps it");
        let narrow = fan(0.02);
        assert!(narrow.log_parallax(0) > 12.0, "2 cm of baseline at 4 m: {}", narrow.log_parallax(0));
        assert_eq!(narrow.select(&parallax), vec![0]);
        let mut single = ViewDiversity::new(1);
        single.accumulate(&m, &Vector3::zeros(), &[0]);
        assert_eq!(single.log_parallax(0), f64::INFINITY);
        assert_eq!(single.select(&parallax), vec![0]);
    }

    #[test]
    fn matrices_follow_the_map_through_push_and_retain() {
        let mut v = ViewDiversity::new(3);
        let m = map(&[[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [2.0, 0.0, 1.0]]);
        v.accumulate(&m, &Vector3::zeros(), &[0, 1, 2, 7]);
        v.retain(&[true, false, true]);
        assert_eq!(v.len(), 2);
        let expected = |x: f64| {
            let u = Vector3::new(x, 0.0, 1.0).normalize();
            u * u.transpose()
        };
        assert!((v.second_moment(1).copied().unwrap_or_default() - expected(2.0)).norm() < 1e-12, "the third became the second");
        v.push(2);
        assert_eq!(v.len(), 4);
        assert_eq!(v.second_moment(3), Some(&Matrix3::zeros()));
    }
}
