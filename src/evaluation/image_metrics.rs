//! Image metrics of rendered views, with the 3D Gaussian Splatting conventions (Kerbl et al.
//! 2023, `utils/loss_utils.py`): images in [0, 1]; PSNR = 20·log10(1/√MSE); SSIM (Wang et al.
//! 2004) with an 11×11 Gaussian window of σ = 1.5, zero padding of 5 pixels ("same" output),
//! C1 = 0.01², C2 = 0.03², averaged over the whole map.
//!
//! A SLAM's renders live in its own intensity space (8-bit preprocessed, normalised radiance,
//! …), so a render is compared with the ground-truth radiance after normalising the radiance
//! to [0, 1] by its min and max and fitting the render to it with a least-squares gain and
//! offset: the metric then measures structure, not the SLAM's choice of units.

use crate::error::{HarnessError, Result};
use isotherm_sequence::{layout, GrayImageF32, Sequence};
use serde::{Deserialize, Serialize};
use std::path::Path;

const WINDOW: usize = 11;
const SIGMA: f64 = 1.5;
const C1: f64 = 0.01 * 0.01;
const C2: f64 = 0.03 * 0.03;

/// Largest PSNR reported, dB: identical images would give +∞, which JSON cannot hold.
pub const MAX_PSNR_DB: f64 = 100.0;

/// PSNR of two [0, 1] images, dB (capped at [`MAX_PSNR_DB`]).
pub fn psnr(a: &[f64], b: &[f64]) -> f64 {
    let mse = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len().max(1) as f64;
    (-10.0 * mse.log10()).min(MAX_PSNR_DB)
}

fn gaussian_window() -> [f64; WINDOW] {
    let centre = (WINDOW / 2) as f64;
    let mut w: [f64; WINDOW] = std::array::from_fn(|i| (-(i as f64 - centre).powi(2) / (2.0 * SIGMA * SIGMA)).exp());
    let sum: f64 = w.iter().sum();
    w.iter_mut().for_each(|v| *v /= sum);
    w
}

/// One "same", zero-padded pass of the window along lines of `len` samples `step` apart;
/// `lines` lines start `line_step` apart.
fn blur_pass(src: &[f64], dst: &mut [f64], len: usize, step: usize, lines: usize, line_step: usize, w: &[f64; WINDOW]) {
    let r = WINDOW / 2;
    for line in 0..lines {
        let base = line * line_step;
        for i in 0..len {
            let (lo, hi) = (i.saturating_sub(r), (i + r).min(len - 1));
            dst[base + i * step] = (lo..=hi).map(|j| w[j + r - i] * src[base + j * step]).sum();
        }
    }
}

/// Separable "same" convolution with zero padding: rows, then columns.
fn blur(image: &[f64], width: usize, height: usize, w: &[f64; WINDOW]) -> Vec<f64> {
    let mut rows = vec![0.0; image.len()];
    blur_pass(image, &mut rows, width, 1, height, width, w);
    let mut out = vec![0.0; image.len()];
    blur_pass(&rows, &mut out, height, width, width, 1, w);
    out
}

/// Mean SSIM of two [0, 1] images of `width` × `height`.
pub fn ssim(a: &[f64], b: &[f64], width: usize, height: usize) -> f64 {
    let w = gaussian_window();
    let product = |f: &dyn Fn(f64, f64) -> f64| -> Vec<f64> { a.iter().zip(b).map(|(&x, &y)| f(x, y)).collect() };
    let mu_a = blur(a, width, height, &w);
    let mu_b = blur(b, width, height, &w);
    let aa = blur(&product(&|x, _| x * x), width, height, &w);
    let bb = blur(&product(&|_, y| y * y), width, height, &w);
    let ab = blur(&product(&|x, y| x * y), width, height, &w);
    let mut sum = 0.0;
    for i in 0..a.len() {
        let (ma, mb) = (mu_a[i], mu_b[i]);
        let (va, vb, cov) = (aa[i] - ma * ma, bb[i] - mb * mb, ab[i] - ma * mb);
        sum += ((2.0 * ma * mb + C1) * (2.0 * cov + C2)) / ((ma * ma + mb * mb + C1) * (va + vb + C2));
    }
    sum / a.len().max(1) as f64
}

/// Metrics of one render.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RenderScore {
    /// Frame index.
    pub frame: usize,
    /// PSNR, dB.
    pub psnr_db: f64,
    /// SSIM.
    pub ssim: f64,
}

/// Metrics over all renders.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageScores {
    /// Mean PSNR, dB.
    pub psnr_db: f64,
    /// Mean SSIM.
    pub ssim: f64,
    /// Per render.
    pub renders: Vec<RenderScore>,
}

/// Ground-truth radiance as PI-EAT-SLAM sees a frame: counts = offset + gain·L (the
/// calibration's linear response, no noise or FPN), undistorted, then its default
/// preprocessing; in [0, 1].
pub fn pi_eat_preprocessed(sequence: &Sequence, radiance: &GrayImageF32) -> GrayImageF32 {
    let thermal = &sequence.calibration.cam0.thermal;
    let counts = isotherm_slam::frontend::preprocess::Counts {
        width: radiance.width,
        height: radiance.height,
        data: radiance.data.iter().map(|&l| (thermal.counts_offset + thermal.counts_per_radiance * f64::from(l)) as f32).collect(),
    };
    let undistorted = isotherm_slam::frontend::undistort::Undistorter::new(&sequence.calibration.cam0).bilinear(&counts);
    let image = isotherm_slam::frontend::preprocess::preprocess(&undistorted, &thermal.radiometry, &Default::default());
    GrayImageF32 { width: image.width, height: image.height, data: image.data.iter().map(|&v| f32::from(v) / 255.0).collect() }
}

/// Normalises the reference to [0, 1] and fits `render` to it with a gain and an offset.
pub fn normalise_pair(render: &GrayImageF32, reference: &GrayImageF32) -> (Vec<f64>, Vec<f64>) {
    let r: Vec<f64> = reference.data.iter().map(|&v| f64::from(v)).collect();
    let (lo, hi) = r.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let span = if hi > lo { hi - lo } else { 1.0 };
    let y: Vec<f64> = r.iter().map(|v| (v - lo) / span).collect();
    let x: Vec<f64> = render.data.iter().map(|&v| f64::from(v)).collect();
    let n = x.len().max(1) as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let sxy: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let gain = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let fitted = x.iter().map(|v| (my + gain * (v - mx)).clamp(0.0, 1.0)).collect();
    (fitted, y)
}

/// Scores every `renders/NNNNNN.{png,exr}` (frame index in the name) against the ground-truth radiance.
pub fn score_renders(
    sequence: &Sequence,
    renders_dir: &Path,
    reference_kind: crate::evaluation::RenderReference,
) -> Result<Option<ImageScores>> {
    let Ok(entries) = std::fs::read_dir(renders_dir) else { return Ok(None) };
    let mut files: Vec<_> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    files.sort();
    let mut renders = Vec::new();
    for path in files {
        let (Some(stem), Some(ext)) = (path.file_stem().and_then(|s| s.to_str()), path.extension().and_then(|s| s.to_str())) else {
            continue;
        };
        let Ok(frame) = stem.parse::<usize>() else { continue };
        let render = match ext {
            "exr" => isotherm_sequence::image_io::read_exr(&path)?,
            "png" => {
                let png = isotherm_sequence::image_io::read_png16(&path)?;
                GrayImageF32 { width: png.width, height: png.height, data: png.data.iter().map(|&v| f32::from(v)).collect() }
            }
            _ => continue,
        };
        let mut reference = sequence.groundtruth_image(layout::GT_RADIANCE_DIR, frame)?;
        if reference_kind == crate::evaluation::RenderReference::PiEatPreprocessed {
            reference = pi_eat_preprocessed(sequence, &reference);
        }
        if (render.width, render.height) != (reference.width, reference.height) {
            return Err(HarnessError::Other(format!(
                "{}: render is {}×{}, the frame is {}×{}",
                path.display(),
                render.width,
                render.height,
                reference.width,
                reference.height
            )));
        }
        let (a, b) = normalise_pair(&render, &reference);
        renders.push(RenderScore { frame, psnr_db: psnr(&a, &b), ssim: ssim(&a, &b, render.width, render.height) });
    }
    if renders.is_empty() {
        return Ok(None);
    }
    let n = renders.len() as f64;
    Ok(Some(ImageScores {
        psnr_db: renders.iter().map(|r| r.psnr_db).sum::<f64>() / n,
        ssim: renders.iter().map(|r| r.ssim).sum::<f64>() / n,
        renders,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_golden_values_from_an_independent_implementation() {
        let text = include_str!("../../tests/golden/image_metrics.json");
        let golden: serde_json::Value = serde_json::from_str(text).unwrap();
        let read = |k: &str| -> Vec<f64> { golden[k].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect() };
        let (a, b) = (read("a"), read("b"));
        let (w, h) = (golden["width"].as_u64().unwrap() as usize, golden["height"].as_u64().unwrap() as usize);
        let expected_psnr = golden["psnr_db"].as_f64().unwrap();
        let expected_ssim = golden["ssim"].as_f64().unwrap();
        assert!((psnr(&a, &b) - expected_psnr).abs() < 1e-9, "{} vs {expected_psnr}", psnr(&a, &b));
        assert!((ssim(&a, &b, w, h) - expected_ssim).abs() < 1e-9, "{} vs {expected_ssim}", ssim(&a, &b, w, h));
        assert!((ssim(&a, &a, w, h) - 1.0).abs() < 1e-12);
        assert_eq!(psnr(&a, &a), MAX_PSNR_DB);
    }

    #[test]
    fn an_affine_copy_of_the_reference_scores_perfectly() {
        let reference = GrayImageF32 { width: 16, height: 12, data: (0..192).map(|i| 300.0 + (i as f32 * 0.37).sin()).collect() };
        let render = GrayImageF32 { width: 16, height: 12, data: reference.data.iter().map(|v| 40.0 * v - 7.0).collect() };
        let (x, y) = normalise_pair(&render, &reference);
        assert!(psnr(&x, &y) > 60.0);
        assert!((ssim(&x, &y, 16, 12) - 1.0).abs() < 1e-6);
    }
}
