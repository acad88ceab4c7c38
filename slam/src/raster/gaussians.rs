//! The Gaussian map, structure-of-arrays (one contiguous buffer per parameter, ready for GPU
//! upload). Each Gaussian has a mean (m, world), a log-scale per axis, a rotation quaternion
//! (w, x, y, z; normalised wherever it is used, so the optimiser may move it freely), an
//! opacity logit (o = sigmoid(logit)) and a scalar thermal intensity.
//!
//! Invariant: every buffer has `len()` entries.

use crate::real::Real;

/// A set of 3D Gaussians.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GaussianMap<R: Real> {
    /// Means in the world frame, m.
    pub means: Vec<[R; 3]>,
    /// Natural log of the per-axis standard deviations, log m.
    pub log_scales: Vec<[R; 3]>,
    /// Rotations world_from_gaussian as (w, x, y, z), not necessarily unit.
    pub rotations: Vec<[R; 4]>,
    /// Opacity logits.
    pub opacity_logits: Vec<R>,
    /// Thermal intensity (the single colour channel).
    pub intensities: Vec<R>,
}

/// One Gaussian, for adding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian<R: Real> {
    /// Mean, m.
    pub mean: [R; 3],
    /// Log-scales.
    pub log_scale: [R; 3],
    /// Rotation (w, x, y, z).
    pub rotation: [R; 4],
    /// Opacity logit.
    pub opacity_logit: R,
    /// Intensity.
    pub intensity: R,
}

/// The logistic function.
pub fn sigmoid<R: Real>(x: R) -> R {
    R::one() / (R::one() + (-x).exp())
}

/// Inverse of [`sigmoid`] (clamped to (1e-6, 1 − 1e-6)).
pub fn logit(p: f64) -> f64 {
    let p = p.clamp(1e-6, 1.0 - 1e-6);
    (p / (1.0 - p)).ln()
}

impl<R: Real> GaussianMap<R> {
    /// An empty map.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of Gaussians.
    pub fn len(&self) -> usize {
        self.means.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.means.is_empty()
    }

    /// Appends a Gaussian.
    pub fn push(&mut self, g: Gaussian<R>) {
        self.means.push(g.mean);
        self.log_scales.push(g.log_scale);
        self.rotations.push(g.rotation);
        self.opacity_logits.push(g.opacity_logit);
        self.intensities.push(g.intensity);
    }

    /// Appends every Gaussian of `other` (densification).
    pub fn extend(&mut self, other: &Self) {
        self.means.extend_from_slice(&other.means);
        self.log_scales.extend_from_slice(&other.log_scales);
        self.rotations.extend_from_slice(&other.rotations);
        self.opacity_logits.extend_from_slice(&other.opacity_logits);
        self.intensities.extend_from_slice(&other.intensities);
    }

    /// Gaussian `i`.
    pub fn get(&self, i: usize) -> Gaussian<R> {
        Gaussian {
            mean: self.means[i],
            log_scale: self.log_scales[i],
            rotation: self.rotations[i],
            opacity_logit: self.opacity_logits[i],
            intensity: self.intensities[i],
        }
    }

    /// Keeps the Gaussians where `keep[i]` is true (pruning), in order.
    pub fn retain(&mut self, keep: &[bool]) {
        fn filter<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&false));
        }
        filter(&mut self.means, keep);
        filter(&mut self.log_scales, keep);
        filter(&mut self.rotations, keep);
        filter(&mut self.opacity_logits, keep);
        filter(&mut self.intensities, keep);
    }

    /// The Gaussians at `indices`, in that order.
    pub fn select(&self, indices: &[usize]) -> Self {
        let mut out = Self::new();
        for &i in indices {
            out.push(self.get(i));
        }
        out
    }

    /// Opacity of Gaussian `i`.
    pub fn opacity(&self, i: usize) -> R {
        sigmoid(self.opacity_logits[i])
    }

    /// The same map in another precision.
    pub fn cast<S: Real>(&self) -> GaussianMap<S> {
        let c = |v: R| S::of(v.f64());
        GaussianMap {
            means: self.means.iter().map(|m| m.map(c)).collect(),
            log_scales: self.log_scales.iter().map(|m| m.map(c)).collect(),
            rotations: self.rotations.iter().map(|m| m.map(c)).collect(),
            opacity_logits: self.opacity_logits.iter().map(|&v| c(v)).collect(),
            intensities: self.intensities.iter().map(|&v| c(v)).collect(),
        }
    }
}
