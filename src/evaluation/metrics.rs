//! Absolute trajectory error (ATE) and relative pose error (RPE), with evo's definitions.
//!
//! ATE: after aligning the estimate (see [`crate::evaluation::alignment`]), eᵢ = ‖tᵢ − S(t̂ᵢ)‖
//! and the rotation error is the angle of Rᵢᵀ·R_S·R̂ᵢ.
//! RPE (Sturm et al. 2012, TUM RGB-D, Eq. 1): Eᵢⱼ = (Qᵢ⁻¹Qⱼ)⁻¹(Pᵢ⁻¹Pⱼ) over index pairs chosen
//! by a delta in frames, metres (travelled path) or seconds; consecutive non-overlapping
//! pairs (evo's default) or all pairs. Translation error ‖trans(Eᵢⱼ)‖, also as a percentage of
//! the reference path length between i and j; rotation error angle(Eᵢⱼ), also per metre.

use super::alignment::Similarity;
use super::stats::ErrorStats;
use isotherm_sequence::Pose;
use serde::{Deserialize, Serialize};

/// Unit of an RPE delta.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeltaUnit {
    /// Pose count.
    Frames,
    /// Travelled path length, m.
    Metres,
    /// Elapsed time, s.
    Seconds,
}

/// One RPE delta.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RpeDelta {
    /// The delta.
    pub delta: f64,
    /// Its unit.
    pub unit: DeltaUnit,
}

/// Parses `1f`, `0.5m` or `2s` (a bare number means frames).
pub fn parse_delta(text: &str) -> Result<RpeDelta, String> {
    let t = text.trim();
    let (number, unit) = match t.char_indices().last() {
        Some((i, 'f')) => (&t[..i], DeltaUnit::Frames),
        Some((i, 'm')) => (&t[..i], DeltaUnit::Metres),
        Some((i, 's')) => (&t[..i], DeltaUnit::Seconds),
        _ => (t, DeltaUnit::Frames),
    };
    let delta: f64 = number.parse().map_err(|_| format!("bad RPE delta {text:?} (expected e.g. 1f, 0.5m or 2s)"))?;
    Ok(RpeDelta { delta, unit })
}

/// How RPE pairs are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PairMode {
    /// Consecutive, non-overlapping pairs (evo's default).
    #[default]
    Consecutive,
    /// Every start index (evo's `--all_pairs`).
    All,
}

/// Which trajectory's path chooses pairs for metre deltas.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PairsFrom {
    /// The ground truth (evo's `--pairs_from_reference`).
    #[default]
    Reference,
    /// The aligned estimate (evo's default).
    Estimate,
}

/// Absolute trajectory error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ate {
    /// Translation error, m.
    pub translation_m: ErrorStats,
    /// Rotation error, degrees.
    pub rotation_deg: ErrorStats,
}

/// Relative pose error for one delta.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rpe {
    /// The delta.
    pub delta: RpeDelta,
    /// Translation error, m.
    pub translation_m: ErrorStats,
    /// Rotation error, degrees.
    pub rotation_deg: ErrorStats,
    /// Mean of 100·‖trans(E)‖ / reference path length, %.
    pub translation_pct: f64,
    /// Mean of angle(E) / reference path length, degrees per metre.
    pub rotation_deg_per_m: f64,
    /// The pairs (start, end) as estimate indices.
    #[serde(skip, default)]
    pub pairs: Vec<(usize, usize)>,
    /// Translation error of each pair, m.
    #[serde(skip, default)]
    pub pair_translation_m: Vec<f64>,
}

/// Applies an alignment to estimated poses: world_from_camera ↦ S ∘ world_from_camera (scaled translation).
pub fn apply_alignment(estimate: &[Pose], s: &Similarity) -> Vec<Pose> {
    estimate.iter().map(|p| Pose::from_parts(s.apply(&p.translation.vector).into(), s.rotation * p.rotation)).collect()
}

/// Per-pose ATE translation (m) and rotation (deg) errors of aligned poses.
pub fn ate_errors(reference: &[Pose], aligned: &[Pose]) -> (Vec<f64>, Vec<f64>) {
    reference
        .iter()
        .zip(aligned)
        .map(|(r, e)| ((r.translation.vector - e.translation.vector).norm(), r.rotation.angle_to(&e.rotation).to_degrees()))
        .unzip()
}

/// ATE from per-pose errors.
pub fn ate(translation_m: &[f64], rotation_deg: &[f64]) -> Ate {
    Ate { translation_m: ErrorStats::of(translation_m), rotation_deg: ErrorStats::of(rotation_deg) }
}

fn accumulated_distances(poses: &[Pose]) -> Vec<f64> {
    let mut d = Vec::with_capacity(poses.len());
    let mut total = 0.0;
    for (i, p) in poses.iter().enumerate() {
        if i > 0 {
            total += (p.translation.vector - poses[i - 1].translation.vector).norm();
        }
        d.push(total);
    }
    d
}

/// Index pairs for a delta, with evo's rules (and its 10 % tolerance for all-pairs metre deltas).
pub fn pairs(path_poses: &[Pose], timestamps_ns: &[i64], delta: RpeDelta, mode: PairMode) -> Vec<(usize, usize)> {
    let n = path_poses.len();
    let mut out = Vec::new();
    match (delta.unit, mode) {
        (DeltaUnit::Frames, _) => {
            let step = (delta.delta.round() as usize).max(1);
            match mode {
                PairMode::All => out.extend((0..n.saturating_sub(step)).map(|i| (i, i + step))),
                PairMode::Consecutive => out.extend((0..n).step_by(step).zip((step..n).step_by(step))),
            }
        }
        (DeltaUnit::Metres, PairMode::Consecutive) => {
            let mut ids = vec![0];
            let mut path = 0.0;
            for i in 1..n {
                path += (path_poses[i].translation.vector - path_poses[i - 1].translation.vector).norm();
                if path >= delta.delta {
                    ids.push(i);
                    path = 0.0;
                }
            }
            out.extend(ids.windows(2).map(|w| (w[0], w[1])));
        }
        (DeltaUnit::Metres, PairMode::All) => {
            let d = accumulated_distances(path_poses);
            let tol = 0.1 * delta.delta;
            for i in 0..n.saturating_sub(1) {
                let target = d[i] + delta.delta;
                // d is non-decreasing: the closest value to `target` is at the partition point or just before it.
                let k = d[i + 1..].partition_point(|&v| v < target) + i + 1;
                let candidates = [k.saturating_sub(1).max(i + 1), k.min(n - 1)];
                let best = candidates.into_iter().min_by(|&a, &b| (d[a] - target).abs().total_cmp(&(d[b] - target).abs()).then(a.cmp(&b)));
                if let Some(j) = best {
                    if (d[j] - target).abs() <= tol {
                        out.push((i, j));
                    }
                }
            }
        }
        (DeltaUnit::Seconds, _) => {
            let delta_ns = isotherm_sequence::seconds_to_ns(delta.delta);
            let slack_ns = 1_000;
            let mut i = 0;
            while i < n {
                let target = timestamps_ns[i] + delta_ns - slack_ns;
                let j = timestamps_ns.partition_point(|&t| t < target).max(i + 1);
                if j >= n {
                    if mode == PairMode::All {
                        i += 1;
                        continue;
                    }
                    break;
                }
                out.push((i, j));
                i = if mode == PairMode::All { i + 1 } else { j };
            }
        }
    }
    out
}

/// RPE of aligned estimate poses against reference poses.
pub fn rpe(reference: &[Pose], aligned: &[Pose], timestamps_ns: &[i64], delta: RpeDelta, mode: PairMode, from: PairsFrom) -> Rpe {
    let path_poses = if from == PairsFrom::Reference { reference } else { aligned };
    let pairs = pairs(path_poses, timestamps_ns, delta, mode);
    let d = accumulated_distances(reference);
    let (mut trans, mut rot, mut pct, mut per_m) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &(i, j) in &pairs {
        let q_rel = reference[i].inverse() * reference[j];
        let p_rel = aligned[i].inverse() * aligned[j];
        let e = q_rel.inverse() * p_rel;
        let (t, r) = (e.translation.vector.norm(), e.rotation.angle().to_degrees());
        trans.push(t);
        rot.push(r);
        let length = d[j] - d[i];
        if length > 1e-9 {
            pct.push(100.0 * t / length);
            per_m.push(r / length);
        }
    }
    Rpe {
        delta,
        translation_m: ErrorStats::of(&trans),
        rotation_deg: ErrorStats::of(&rot),
        translation_pct: ErrorStats::of(&pct).mean,
        rotation_deg_per_m: ErrorStats::of(&per_m).mean,
        pairs,
        pair_translation_m: trans,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn line(n: usize, step_m: f64) -> Vec<Pose> {
        (0..n).map(|i| Pose::from_parts(Translation3::new(step_m * i as f64, 0.0, 0.0), UnitQuaternion::identity())).collect()
    }

    #[test]
    fn pairs_follow_evo_rules() {
        let poses = line(10, 0.25);
        let stamps: Vec<i64> = (0..10).map(|i| i * 100_000_000).collect();
        let f = |delta, unit, mode| pairs(&poses, &stamps, RpeDelta { delta, unit }, mode);
        assert_eq!(f(3.0, DeltaUnit::Frames, PairMode::Consecutive), vec![(0, 3), (3, 6), (6, 9)]);
        assert_eq!(f(8.0, DeltaUnit::Frames, PairMode::All), vec![(0, 8), (1, 9)]);
        assert_eq!(f(0.5, DeltaUnit::Metres, PairMode::Consecutive), vec![(0, 2), (2, 4), (4, 6), (6, 8)]);
        assert_eq!(f(2.0, DeltaUnit::Metres, PairMode::All), vec![(0, 8), (1, 9)]);
        assert_eq!(f(0.3, DeltaUnit::Seconds, PairMode::Consecutive), vec![(0, 3), (3, 6), (6, 9)]);
    }

    #[test]
    fn rpe_of_a_scaled_line_is_the_scale_error() {
        let reference = line(11, 0.1);
        let estimate = line(11, 0.11);
        let stamps: Vec<i64> = (0..11).collect();
        let r = rpe(
            &reference,
            &estimate,
            &stamps,
            RpeDelta { delta: 1.0, unit: DeltaUnit::Frames },
            PairMode::Consecutive,
            PairsFrom::Reference,
        );
        assert_eq!(r.translation_m.count, 10);
        assert!((r.translation_m.rmse - 0.01).abs() < 1e-12);
        assert!((r.translation_pct - 10.0).abs() < 1e-9);
        assert_eq!(r.rotation_deg.max, 0.0);
    }
}
