//! Keyframe selection and the covisibility window, MonoGS's rules (Matsuki et al. 2024,
//! `slam_frontend.py`), which PI-EAT-SLAM follows (§IV.C):
//!
//! - a frame becomes a keyframe when at least `interval` frames have passed since the last one
//!   and either its translation from the last keyframe exceeds `translation·median depth`, or
//!   the covisibility IoU |V ∩ V_kf| / |V ∪ V_kf| of the Gaussians visible in both is below
//!   `overlap` and the translation exceeds `min_translation·median depth`; while the window
//!   is not full, the IoU test alone (after the interval) suffices;
//! - the window keeps the newest keyframe and drops keyframes whose overlap coefficient
//!   |V ∩ V_kf| / min(|V|, |V_kf|) with it is at most `cutoff`, then the oldest beyond `size`.
//!
//! - not in MonoGS: after the interval, a frame whose view is more than
//!   `max_unmapped_fraction` unmapped is a keyframe too (see [`KeyframeParams`]).
//!
//! Visible sets hold stable Gaussian ids, sorted, so pruning does not invalidate them.

use crate::frontend::MIN_VALID_DEPTH_M;
use isotherm_sequence::Pose;

/// MonoGS's RGB-D defaults.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KeyframeParams {
    /// kf_translation (× median depth).
    pub translation: f64,
    /// kf_min_translation (× median depth).
    pub min_translation: f64,
    /// kf_overlap (IoU).
    pub overlap: f64,
    /// kf_cutoff (overlap coefficient).
    pub cutoff: f64,
    /// window_size.
    pub window: usize,
    /// kf_interval (frames).
    pub interval: usize,
    /// Not MonoGS: also a keyframe (after the interval) when more than this fraction of
    /// the view with valid depth renders with opacity below `mapping.new_opacity_threshold`
    /// (where densification would add Gaussians), i.e. is not mapped yet.
    /// Covisibility counts only mapped Gaussians, so on its own it never sees new ground;
    /// 1 disables the rule.
    pub max_unmapped_fraction: f64,
}

impl Default for KeyframeParams {
    fn default() -> Self {
        Self { translation: 0.08, min_translation: 0.05, overlap: 0.9, cutoff: 0.3, window: 8, interval: 5, max_unmapped_fraction: 0.1 }
    }
}

/// |a ∩ b| of two sorted id lists.
pub fn intersection(a: &[u64], b: &[u64]) -> usize {
    let (mut i, mut j, mut n) = (0, 0, 0);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                n += 1;
                i += 1;
                j += 1;
            }
        }
    }
    n
}

/// Covisibility IoU.
pub fn iou(a: &[u64], b: &[u64]) -> f64 {
    let inter = intersection(a, b);
    let union = a.len() + b.len() - inter;
    if union == 0 {
        0.0
    } else {
        inter as f64 / union as f64
    }
}

/// Overlap coefficient |a ∩ b| / min(|a|, |b|).
pub fn overlap_coefficient(a: &[u64], b: &[u64]) -> f64 {
    let denom = a.len().min(b.len());
    if denom == 0 {
        0.0
    } else {
        intersection(a, b) as f64 / denom as f64
    }
}

/// Translation between two camera_from_world poses, m.
pub fn relative_translation_m(a: &Pose, b: &Pose) -> f64 {
    (a * b.inverse()).translation.vector.norm()
}

/// What the selector needs of the last keyframe.
#[derive(Debug, Clone, Copy)]
pub struct LastKeyframe<'a> {
    /// Its frame index.
    pub frame_index: usize,
    /// Its pose.
    pub camera_from_world: &'a Pose,
    /// Its visible ids.
    pub visible: &'a [u64],
    /// Its median depth, m.
    pub median_depth_m: f64,
}

/// A tracked frame the keyframe rule decides on.
#[derive(Debug, Clone, Copy)]
pub struct Candidate<'a> {
    /// Its frame index.
    pub frame_index: usize,
    /// Its tracked pose.
    pub camera_from_world: &'a Pose,
    /// Ids of the Gaussians its render touches, sorted.
    pub visible: &'a [u64],
    /// Keyframes in the covisibility window.
    pub window_len: usize,
}

impl Candidate<'_> {
    /// Whether `interval` frames have passed since the last keyframe.
    fn interval_passed(&self, params: &KeyframeParams, last: &LastKeyframe) -> bool {
        self.frame_index >= last.frame_index + params.interval
    }
}

/// MonoGS's keyframe decision for a tracked frame.
pub fn is_keyframe(params: &KeyframeParams, frame: &Candidate, last: &LastKeyframe) -> bool {
    if !frame.interval_passed(params, last) {
        return false;
    }
    let ratio = iou(frame.visible, last.visible);
    if frame.window_len < params.window {
        return ratio < params.overlap;
    }
    let dist = relative_translation_m(frame.camera_from_world, last.camera_from_world);
    dist > params.translation * last.median_depth_m || (ratio < params.overlap && dist > params.min_translation * last.median_depth_m)
}

/// The fraction of the pixels with valid depth that render with opacity below
/// `mapped_opacity`, i.e. that the map does not cover yet.
pub fn unmapped_fraction(depth_m: &[f32], opacity: &[f32], mapped_opacity: f64) -> f64 {
    let threshold = mapped_opacity as f32;
    let with_depth = depth_m.iter().filter(|&&d| d > MIN_VALID_DEPTH_M).count();
    let unmapped = depth_m.iter().zip(opacity).filter(|&(&d, &o)| d > MIN_VALID_DEPTH_M && o < threshold).count();
    unmapped as f64 / with_depth.max(1) as f64
}

/// The whole rule: MonoGS's decision ([`is_keyframe`]) or, once `interval` frames have
/// passed, a view whose `unmapped_fraction` exceeds `max_unmapped_fraction`.
pub fn should_insert(params: &KeyframeParams, frame: &Candidate, last: &LastKeyframe, unmapped_fraction: f64) -> bool {
    is_keyframe(params, frame, last) || (frame.interval_passed(params, last) && unmapped_fraction > params.max_unmapped_fraction)
}

/// The window after inserting a keyframe with `new_visible`: indices (into `visible`) kept.
/// `visible[i]` belongs to window entry i, oldest first; the new keyframe is not in it.
pub fn update_window(params: &KeyframeParams, new_visible: &[u64], visible: &[&[u64]]) -> Vec<usize> {
    let mut keep: Vec<usize> = (0..visible.len()).filter(|&i| overlap_coefficient(new_visible, visible[i]) > params.cutoff).collect();
    while keep.len() + 1 > params.window.max(1) {
        keep.remove(0);
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn monogs_rules_by_hand() {
        let a: Vec<u64> = (0..100).collect();
        let b: Vec<u64> = (50..150).collect();
        assert_eq!(intersection(&a, &b), 50);
        assert!((iou(&a, &b) - 50.0 / 150.0).abs() < 1e-12);
        assert!((overlap_coefficient(&a, &b[..60]) - 50.0 / 60.0).abs() < 1e-12);
        let p = KeyframeParams::default();
        let origin = Pose::identity();
        let last = LastKeyframe { frame_index: 10, camera_from_world: &origin, visible: &a, median_depth_m: 2.0 };
        let moved = |x: f64| Pose::from_parts(Translation3::new(x, 0.0, 0.0), UnitQuaternion::identity());
        // Too soon, whatever happens.
        assert!(!is_keyframe(&p, &Candidate { frame_index: 12, camera_from_world: &moved(1.0), visible: &b, window_len: 8 }, &last));
        // 0.08·2 m = 0.16 m: 0.17 m with full overlap is a keyframe, 0.15 m is not.
        assert!(is_keyframe(&p, &Candidate { frame_index: 15, camera_from_world: &moved(0.17), visible: &a, window_len: 8 }, &last));
        assert!(!is_keyframe(&p, &Candidate { frame_index: 15, camera_from_world: &moved(0.15), visible: &a, window_len: 8 }, &last));
        // Low overlap needs 0.05·2 = 0.1 m.
        assert!(is_keyframe(&p, &Candidate { frame_index: 15, camera_from_world: &moved(0.11), visible: &b, window_len: 8 }, &last));
        assert!(!is_keyframe(&p, &Candidate { frame_index: 15, camera_from_world: &moved(0.09), visible: &b, window_len: 8 }, &last));
        // Window not full: overlap alone.
        assert!(is_keyframe(&p, &Candidate { frame_index: 15, camera_from_world: &moved(0.0), visible: &b, window_len: 3 }, &last));
        // Window: the disjoint keyframe goes, then the oldest beyond 8 − 1.
        let far: Vec<u64> = (500..600).collect();
        let lists: Vec<&[u64]> = vec![&far, &a, &a, &a, &a, &a, &a, &a, &a];
        assert_eq!(update_window(&p, &b, &lists), vec![2, 3, 4, 5, 6, 7, 8]);
    }
}
