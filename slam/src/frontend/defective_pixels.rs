//! Replacement of defective (dead and hot) pixels on the sensor grid (issue 14, item 4).
//!
//! Every uncooled focal plane has a few pixels stuck at the ADC floor (dead) or far above their
//! neighbours (hot); cameras replace them on board from a factory map, raw radiometric streams
//! often do not. Left in, each is a one-pixel spot that does not move with the scene: CLAHE and
//! the bilateral filter keep it, Canny rings it with edges, and GE-KLT matches those at zero
//! image motion. Where the scene has little texture of its own (a facade at air temperature,
//! whose only edge is the wall–ground line along the walk) the handful of spots of a 320×256
//! frame are the only features that constrain motion along the wall, and they hold the
//! estimate still while the camera walks 2.6 m (BENCHMARKS.md, issue 14, sixth pass).
//!
//! **Algorithm** (per frame, on the raw counts before stripe suppression and undistortion,
//! where a defect is still one pixel):
//!
//! 1. For each pixel p the neighbours N(p) are its 8-neighbourhood; m(p) is their median and
//!    r(p) = S(p) − m(p). The outermost ring of pixels is left alone: its neighbours lie on one
//!    side only, so on any gradient it would be an "extreme" (its defects stay; undistortion
//!    crops most of that ring anyway).
//! 2. The noise gauge σ is 1.4826 × the median absolute value of r over the frame (edges and
//!    texture are a minority of the pixels, so σ is the per-pixel noise on a smooth view and
//!    grows with the texture on a busy one).
//! 3. p is defective when it is an *isolated* extreme: above the largest of its neighbours by
//!    more than `threshold_sigmas`·σ, or below the smallest by as much. An edge pixel, a
//!    corner of a hot rectangle or a blurred spot has at least one neighbour on its own side
//!    and is never taken; a scene feature one pixel wide is (a wire seen end-on), and is
//!    replaced like a defect.
//! 4. A defective pixel gets m(p), computed from the input (so two adjacent defects, which are
//!    not isolated extremes, stay; at the default fractions they are rare).
//!
//! **Invariants.** Stateless (the output depends on this frame alone), sequential (the same
//! bits whatever the thread count), the input's size; only the pixels flagged in step 3
//! change; a frame without isolated extremes is returned unchanged; with `enabled = false`
//! the input is returned unchanged.

use crate::frontend::imgproc::Image;

/// Defective-pixel replacement parameters (`[preprocess.defects]`,
/// `preprocess.defects.enabled=true` to switch it on). Off by default, as measured
/// (BENCHMARKS.md, issue 14, sixth pass): it finds exactly the simulator's dead and hot pixels
/// (9 of 9 on the fast half-sphere, in every frame) and takes the shaded facade's rotation error
/// from 19° to 3°, but it passes no scenario that failed, and the fast half-sphere, whose last
/// 18 frames sit at the edge of tracking (inliers 300 → 30 at frame 102 either way), goes from
/// 1.65 to 7.81 cm with it (2.74 cm at 20σ).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DefectParams {
    /// Replace defective pixels.
    pub enabled: bool,
    /// An isolated extreme further than this many noise σ from all its neighbours is a defect.
    /// 12: a Gaussian noise sample that far out has probability 4e-33, and a hot pixel of the
    /// simulator's default 1500 counts is ≈ 200σ out at 40 mK NETD.
    pub threshold_sigmas: f64,
}

impl Default for DefectParams {
    fn default() -> Self {
        Self { enabled: false, threshold_sigmas: 12.0 }
    }
}

/// The pixels replaced and the noise gauge of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct DefectReport {
    /// Indices (row-major) of the pixels replaced.
    pub replaced: Vec<usize>,
    /// The noise gauge σ of step 2, counts.
    pub noise_sigma: f64,
}

/// Neighbour statistics of one pixel: the median, the smallest and the largest neighbour.
#[derive(Debug, Clone, Copy)]
struct Neighbours {
    median: f32,
    min: f32,
    max: f32,
}

/// The 8 neighbours' statistics of the interior pixel (x, y).
fn neighbours(image: &Image<f32>, x: usize, y: usize) -> Neighbours {
    let w = image.width;
    let at = |dx: usize, dy: usize| image.data[(y + dy - 1) * w + x + dx - 1];
    let mut values = [at(0, 0), at(1, 0), at(2, 0), at(0, 1), at(2, 1), at(0, 2), at(1, 2), at(2, 2)];
    values.sort_unstable_by(f32::total_cmp);
    Neighbours { median: 0.5 * (values[3] + values[4]), min: values[0], max: values[7] }
}

/// Finds the defective pixels of `raw` (steps 1–3) without changing it.
pub fn detect(raw: &Image<f32>, params: &DefectParams) -> DefectReport {
    let (width, height) = (raw.width, raw.height);
    if width < 3 || height < 3 {
        return DefectReport { replaced: Vec::new(), noise_sigma: 0.0 };
    }
    let interior: Vec<usize> = (1..height - 1).flat_map(|y| (1..width - 1).map(move |x| y * width + x)).collect();
    let stats: Vec<Neighbours> = interior.iter().map(|&i| neighbours(raw, i % width, i / width)).collect();
    let mut abs_residuals: Vec<f32> =
        interior.iter().zip(&stats).map(|(&i, n)| (raw.data[i] - n.median).abs()).filter(|r| r.is_finite()).collect();
    let noise_sigma = if abs_residuals.is_empty() {
        0.0
    } else {
        let k = abs_residuals.len() / 2;
        let (_, median, _) = abs_residuals.select_nth_unstable_by(k, f32::total_cmp);
        1.4826 * f64::from(*median)
    };
    // A perfectly flat frame (σ = 0) still has its defects found: they are any isolated step.
    let threshold = (params.threshold_sigmas * noise_sigma).max(0.5) as f32;
    let replaced = interior
        .iter()
        .zip(&stats)
        .filter(|&(&i, n)| raw.data[i] - n.max > threshold || n.min - raw.data[i] > threshold)
        .map(|(&i, _)| i)
        .collect();
    DefectReport { replaced, noise_sigma }
}

/// `raw` with its defective pixels replaced by their neighbours' median (steps 1–4).
pub fn replace(raw: &Image<f32>, params: &DefectParams) -> Image<f32> {
    if !params.enabled {
        return raw.clone();
    }
    let report = detect(raw, params);
    let mut out = raw.clone();
    for &i in &report.replaced {
        out.data[i] = neighbours(raw, i % raw.width, i / raw.width).median;
    }
    out
}

/// The sensor's static defects, found as the pixels [`detect`] flags in most frames (a
/// focal-plane defect is flagged in every frame at the same pixel; a one-pixel scene feature
/// moves with the scene and is flagged at one pixel for a frame or two). Used to tell the
/// edges of defects from scene edges ([`crate::pi_eat::evidence`]); it changes no pixel.
#[derive(Debug, Clone, Default)]
pub struct PersistentDefects {
    /// Frames in which each pixel was flagged.
    hits: Vec<u32>,
    /// Frames seen.
    frames: u32,
}

impl PersistentDefects {
    /// Counts the defects [`detect`] finds in this frame of raw counts (`params.enabled` is
    /// not consulted: detection never changes the image).
    pub fn observe(&mut self, raw: &Image<f32>, params: &DefectParams) {
        if self.hits.len() != raw.data.len() {
            *self = Self { hits: vec![0; raw.data.len()], frames: 0 };
        }
        self.frames += 1;
        for i in detect(raw, params).replaced {
            self.hits[i] += 1;
        }
    }

    /// The pixels (row-major indices) flagged in at least half of the frames seen and at least
    /// min(3, frames seen) times (so a pixel flagged in the first frame counts from the start,
    /// one flagged once in ten frames does not).
    pub fn pixels(&self) -> Vec<usize> {
        let needed = self.frames.min(3);
        self.hits.iter().enumerate().filter(|&(_, &h)| h >= needed && 2 * h >= self.frames).map(|(i, _)| i).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth ramp with deterministic ±`noise` dither (a hash, not a random generator).
    fn textured(width: usize, height: usize, noise: f32) -> Image<f32> {
        let data = (0..width * height)
            .map(|i| {
                let (x, y) = ((i % width) as f32, (i / width) as f32);
                let mut z = (i as u64).wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                let h = ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
                6500.0 + 3.0 * x + 2.0 * y + 40.0 * (x / 9.0).sin() + 2.0 * noise * h
            })
            .collect();
        Image { width, height, data }
    }

    #[test]
    fn dead_and_hot_pixels_are_replaced_and_nothing_else_changes() {
        let clean = textured(64, 48, 5.0);
        let mut raw = clean.clone();
        let (dead, hot, near_corner, border) = (20 * 64 + 30, 5 * 64 + 7, 64 + 1, 10);
        raw.data[dead] = 0.0;
        raw.data[hot] += 1500.0;
        raw.data[near_corner] += 1500.0;
        raw.data[border] += 1500.0;
        let params = DefectParams { enabled: true, ..Default::default() };
        let report = detect(&raw, &params);
        // The outermost ring is left alone (its defect stays).
        assert_eq!(report.replaced, vec![near_corner, hot, dead]);
        // σ of a uniform dither of ±5 on a smooth image: of the order of the dither.
        assert!(report.noise_sigma > 1.0 && report.noise_sigma < 10.0, "{}", report.noise_sigma);
        let out = replace(&raw, &params);
        for i in 0..raw.data.len() {
            if report.replaced.contains(&i) {
                assert_ne!(i, border);
                // The replacement is within a few noise σ and a gradient step of the clean value.
                assert!((out.data[i] - clean.data[i]).abs() < 20.0, "pixel {i}: {} vs {}", out.data[i], clean.data[i]);
            } else {
                assert_eq!(out.data[i].to_bits(), raw.data[i].to_bits(), "pixel {i} changed");
            }
        }
    }

    #[test]
    fn edges_corners_and_blurred_spots_are_not_defects() {
        // A hot rectangle (its corners have three hot neighbours) and a 2×2 hot spot on a
        // noisy background: no isolated extreme anywhere.
        let mut raw = textured(40, 30, 3.0);
        for y in 10..20 {
            for x in 5..15 {
                raw.data[y * 40 + x] += 800.0;
            }
        }
        for (x, y) in [(30, 5), (31, 5), (30, 6), (31, 6)] {
            raw.data[y * 40 + x] += 900.0;
        }
        let on = DefectParams { enabled: true, ..Default::default() };
        assert!(detect(&raw, &on).replaced.is_empty());
        assert_eq!(replace(&raw, &on), raw);
    }

    #[test]
    fn disabled_by_default_returns_the_input() {
        let mut raw = textured(16, 16, 2.0);
        raw.data[100] = 0.0;
        assert_eq!(replace(&raw, &DefectParams::default()), raw);
        assert_eq!(detect(&raw, &DefectParams::default()).replaced, vec![100]);
    }

    #[test]
    fn persistent_defects_are_those_flagged_in_most_frames() {
        let params = DefectParams::default();
        let mut defects = PersistentDefects::default();
        assert!(defects.pixels().is_empty());
        for frame in 0..10 {
            let mut raw = textured(32, 24, 2.0);
            raw.data[5 * 32 + 7] += 1500.0; // a hot pixel in every frame
            if frame == 4 {
                raw.data[10 * 32 + 20] = 0.0; // a one-frame spot (a scene feature passing)
            }
            if frame < 4 {
                raw.data[12 * 32 + 3] += 1500.0; // flagged in the first four frames only
            }
            defects.observe(&raw, &params);
            let pixels = defects.pixels();
            assert!(pixels.contains(&(5 * 32 + 7)), "frame {frame}: {pixels:?}");
            assert!(!pixels.contains(&(10 * 32 + 20)), "frame {frame}: {pixels:?}");
            // Four of the frames so far: a defect up to frame 7, not after.
            assert_eq!(pixels.contains(&(12 * 32 + 3)), frame < 8, "frame {frame}: {pixels:?}");
        }
    }
}
