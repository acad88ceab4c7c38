//! # FPN edges: how many of PI-EAT-SLAM's edge features sit on fixed-pattern noise
//!
//! A measurement on a simulated sequence (it needs the ground-truth FPN offsets of
//! `groundtruth/cam0/fpn`, so it lives here and not in the SLAM crate, which never sees
//! ground truth). For every delivered, non-frozen frame:
//!
//! - the **observed image** is the frame through PI-EAT-SLAM's front end with the given
//!   preprocessing ([`sensor_to_pinhole`]: FPN suppression as configured, undistortion; then
//!   [`preprocess`]: S-B rescaling, CLAHE, bilateral), and its **edges** are the Canny edge
//!   pixels GE-KLT matches against ([`EdgeImage`], thresholds raised above the image's noise
//!   by `ge_klt.noise_factor`; every reference below gets its edges the same way);
//! - the **scene reference** is the same frame with the ground-truth FPN offsets subtracted
//!   from its raw counts (raw − fpn: the counterfactual frame without FPN, with the very same
//!   scene, blur, temporal noise, gain non-uniformity and defects — the simulator's
//!   ground-truth FPN is the offset pattern, so its static per-pixel gain non-uniformity counts
//!   as scene here), through the same front end
//!   (the FPN suppression included, so that what the suppression does to the scene itself is in
//!   both images); its Canny edges are the reference edges;
//! - an **FPN edge** is an observed edge pixel farther than `tolerance_px` (Euclidean) from
//!   every reference edge: an edge that is there only because of the FPN;
//! - the **scene edges** are the Canny edges of the scene reference through the front end
//!   *without* FPN suppression (the unmodified pipeline on the FPN-free frame); a **false edge**
//!   is an observed edge farther than `tolerance_px` from every scene edge — an FPN edge, or an
//!   edge the suppression made (without suppression the two counts are equal); a **found scene
//!   edge** is a scene edge within `tolerance_px` of an observed edge, and the **scene recall**
//!   (found / scene edges) guards against a suppression that removes edges wholesale;
//! - the **GE-KLT matches** are those of [`match_edges`] from the previous measured frame's
//!   observed image (standing in for the render) to this one's, with the configured GE-KLT
//!   parameters; an **FPN match** is one whose observed edge point is an FPN edge. FPN does not
//!   move with the scene, so such matches pull the pose towards zero image motion.
//!
//! Besides, each frame reports how strong its FPN is (the RMS of the offsets' column means and
//! of the rest) and the RMS of the column-to-column steps of the stripes before and after the
//! suppression, on the sensor grid.
//!
//! The **FPN-edge fraction** is FPN edges / edges over all measured frames. The counts are
//! deterministic (the front end is). Weak edges near Canny's thresholds flip under any small
//! perturbation, so even a tiny FPN gives a floor of a few FPN edges per frame.

use crate::error::{HarnessError, Result};
use isotherm_sequence::layout::GT_FPN_DIR;
use isotherm_sequence::Sequence;
use isotherm_slam::frontend::fpn_suppression::{suppress, FpnSuppressionParams};
use isotherm_slam::frontend::ge_klt::{adapted_canny, match_edges, median_gradient_l1, EdgeImage, GeKltParams, NearestEdge};
use isotherm_slam::frontend::imgproc::canny::{canny_from_sobel, edge_points, sobel};
use isotherm_slam::frontend::preprocess::{preprocess, sensor_to_pinhole, Counts, PreprocessParams};
use isotherm_slam::frontend::undistort::Undistorter;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// What is measured.
#[derive(Debug, Clone, PartialEq)]
pub struct FpnEdgeOptions {
    /// An observed edge within this distance of a scene edge is a scene edge, px.
    pub tolerance_px: f32,
    /// Measure only the first n delivered, non-frozen frames (0: all).
    pub max_frames: usize,
    /// Write an overlay `NNNNNN.png` per frame here (left: the observed image, FPN edges red,
    /// the other edges green; right: the scene reference, found scene edges green, missed ones
    /// blue).
    pub images: Option<PathBuf>,
}

impl Default for FpnEdgeOptions {
    fn default() -> Self {
        Self { tolerance_px: 2.0, max_frames: 0, images: None }
    }
}

/// The counts of one frame, or their sums over frames.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct FpnEdgeCounts {
    /// Frames measured.
    pub frames: usize,
    /// Canny edge pixels of the observed image.
    pub edges: usize,
    /// Of them, farther than the tolerance from every edge of the FPN-free reference.
    pub fpn_edges: usize,
    /// Of them, farther than the tolerance from every scene edge.
    pub false_edges: usize,
    /// Canny edge pixels of the FPN-free frame through the front end without FPN suppression.
    pub scene_edges: usize,
    /// Of them, within the tolerance of an observed edge.
    pub scene_edges_found: usize,
    /// Frame-to-frame GE-KLT matches (none for the first frame).
    pub matches: usize,
    /// Of them, whose observed point is an FPN edge.
    pub fpn_matches: usize,
}

impl FpnEdgeCounts {
    /// FPN edges / edges (0 without edges).
    pub fn fpn_edge_fraction(&self) -> f64 {
        ratio(self.fpn_edges, self.edges)
    }
    /// Found scene edges / scene edges (1 without scene edges).
    pub fn scene_recall(&self) -> f64 {
        if self.scene_edges == 0 {
            1.0
        } else {
            ratio(self.scene_edges_found, self.scene_edges)
        }
    }
    /// False edges / edges (0 without edges).
    pub fn false_edge_fraction(&self) -> f64 {
        ratio(self.false_edges, self.edges)
    }
    /// FPN matches / matches (0 without matches).
    pub fn fpn_match_fraction(&self) -> f64 {
        ratio(self.fpn_matches, self.matches)
    }
    fn add(&mut self, other: &Self) {
        self.frames += other.frames;
        self.edges += other.edges;
        self.fpn_edges += other.fpn_edges;
        self.false_edges += other.false_edges;
        self.scene_edges += other.scene_edges;
        self.scene_edges_found += other.scene_edges_found;
        self.matches += other.matches;
        self.fpn_matches += other.fpn_matches;
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// One measured frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrameFpnEdges {
    /// Frame index.
    pub frame_index: usize,
    /// Its counts (`frames` = 1).
    pub counts: FpnEdgeCounts,
    /// How strong the ground-truth FPN is: RMS over the columns of the column means (less
    /// their mean), counts …
    pub fpn_column_rms_counts: f64,
    /// … and RMS of the rest (the offsets less their column's mean: pixel FPN and shading).
    pub fpn_pixel_rms_counts: f64,
    /// RMS of the column-to-column steps of the FPN's column means (the stripes' edges), counts …
    pub stripe_step_rms_counts: f64,
    /// … and of what is left after the front end's FPN suppression: the column means of
    /// (suppressed raw − (raw − fpn)), on the sensor grid (equal to the above without it).
    pub residual_step_rms_counts: f64,
}

/// RMS of the column-to-column steps of the column means of `image`.
fn column_step_rms(image: &[f32], width: usize) -> f64 {
    let height = image.len() / width.max(1);
    if height == 0 || width < 2 {
        return 0.0;
    }
    let means: Vec<f64> = (0..width).map(|x| (0..height).map(|y| f64::from(image[y * width + x])).sum::<f64>() / height as f64).collect();
    (means.windows(2).map(|p| (p[1] - p[0]).powi(2)).sum::<f64>() / (width - 1) as f64).sqrt()
}

/// (column RMS, rest RMS) of an FPN offset image (see [`FrameFpnEdges`]).
fn fpn_strength(fpn: &[f32], width: usize) -> (f64, f64) {
    let height = fpn.len() / width.max(1);
    if height == 0 {
        return (0.0, 0.0);
    }
    let column_means: Vec<f64> =
        (0..width).map(|x| (0..height).map(|y| f64::from(fpn[y * width + x])).sum::<f64>() / height as f64).collect();
    let mean = column_means.iter().sum::<f64>() / width as f64;
    let column_rms = (column_means.iter().map(|c| (c - mean).powi(2)).sum::<f64>() / width as f64).sqrt();
    let rest = fpn.iter().enumerate().map(|(i, &v)| (f64::from(v) - column_means[i % width]).powi(2)).sum::<f64>();
    (column_rms, (rest / fpn.len() as f64).sqrt())
}

/// The measurement of a sequence under one preprocessing.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FpnEdgeReport {
    /// Per measured frame.
    pub frames: Vec<FrameFpnEdges>,
    /// Sums over the frames.
    pub total: FpnEdgeCounts,
}

impl FpnEdgeReport {
    /// Mean over the frames of (stripe step RMS, residual step RMS), counts.
    pub fn mean_step_rms(&self) -> (f64, f64) {
        let n = self.frames.len().max(1) as f64;
        let sum = |f: fn(&FrameFpnEdges) -> f64| self.frames.iter().map(f).sum::<f64>() / n;
        (sum(|f| f.stripe_step_rms_counts), sum(|f| f.residual_step_rms_counts))
    }
}

/// Distance from every pixel to the nearest of `edges` is at most `tolerance_px`.
fn near_mask(width: usize, height: usize, edges: &[[usize; 2]], tolerance_px: f32) -> Vec<bool> {
    let nearest = NearestEdge::new(width, height, edges);
    let t2 = f64::from(tolerance_px).powi(2);
    (0..width * height)
        .map(|i| {
            let (x, y) = (i % width, i / width);
            nearest.at(x, y).is_some_and(|k| {
                let [ex, ey] = edges[k];
                (ex as f64 - x as f64).powi(2) + (ey as f64 - y as f64).powi(2) <= t2
            })
        })
        .collect()
}

/// Counts the FPN edges of `sequence` under `preprocess` and `ge_klt` (see the module
/// documentation). Errors when the sequence has no ground-truth FPN images.
pub fn measure(
    sequence: &Sequence,
    preprocess_params: &PreprocessParams,
    ge_klt: &GeKltParams,
    options: &FpnEdgeOptions,
) -> Result<FpnEdgeReport> {
    if !sequence.dir.join(GT_FPN_DIR).is_dir() {
        return Err(HarnessError::GroundTruth {
            dir: sequence.dir.clone(),
            message: format!("no {GT_FPN_DIR} images (generated with --no-ground-truth-images, or not simulated?)"),
        });
    }
    if !(options.tolerance_px >= 0.0 && options.tolerance_px.is_finite()) {
        return Err(HarnessError::Other(format!("tolerance must be a non-negative distance in px, found {}", options.tolerance_px)));
    }
    let cam = &sequence.calibration.cam0;
    let undistorter = Undistorter::new(cam);
    let radiometry = cam.thermal.radiometry;
    let scene_params = PreprocessParams { fpn: FpnSuppressionParams { enabled: false, ..preprocess_params.fpn }, ..*preprocess_params };
    let front_end =
        |raw: &Counts, params: &PreprocessParams| preprocess(&sensor_to_pinhole(raw, &undistorter, params), &radiometry, params);
    let [w, h] = cam.resolution;
    let limit = if options.max_frames == 0 { usize::MAX } else { options.max_frames };
    if let Some(dir) = &options.images {
        std::fs::create_dir_all(dir).map_err(|e| HarnessError::io(dir, e))?;
    }
    let mut report = FpnEdgeReport { frames: Vec::new(), total: FpnEdgeCounts::default() };
    let mut previous: Option<EdgeImage> = None;
    for record in sequence.frames.iter().filter(|f| !f.nuc).take(limit) {
        let raw = sequence.raw_frame(record)?;
        let fpn = sequence.groundtruth_image(GT_FPN_DIR, record.index)?;
        if (raw.width, raw.height) != (w, h) || (fpn.width, fpn.height) != (w, h) {
            return Err(HarnessError::Other(format!(
                "{}: frame {}: raw {}×{} and FPN {}×{} images, calibration says {w}×{h}",
                sequence.dir.display(),
                record.index,
                raw.width,
                raw.height,
                fpn.width,
                fpn.height
            )));
        }
        let raw_counts = Counts { width: w, height: h, data: raw.data.iter().map(|&v| f32::from(v)).collect() };
        let clean = Counts { width: w, height: h, data: raw.data.iter().zip(&fpn.data).map(|(&v, &o)| f32::from(v) - o).collect() };
        let observed = EdgeImage::new(front_end(&raw_counts, preprocess_params), ge_klt);
        // The references' edges as the front end finds them: thresholds adapted to each image's
        // own noise (`ge_klt.noise_factor`), as the observed image's are, and lowered by the
        // same factor as the observed image's on a sparse view (`ge_klt.min_edge_fraction`).
        let canny = |image: &isotherm_slam::frontend::imgproc::Gray8| {
            let s = sobel(image);
            edge_points(&canny_from_sobel(&s, &adapted_canny(ge_klt, median_gradient_l1(&s)).scaled(observed.lowering)))
        };
        let reference = front_end(&clean, preprocess_params);
        let unsuppressed = if preprocess_params.fpn.enabled { front_end(&clean, &scene_params) } else { reference.clone() };
        let (reference_edges, scene_edges) = (canny(&reference), canny(&unsuppressed));
        let (ow, oh) = (observed.image.width, observed.image.height);
        let near_reference = near_mask(ow, oh, &reference_edges, options.tolerance_px);
        let near_scene = near_mask(ow, oh, &scene_edges, options.tolerance_px);
        let near_observed = near_mask(ow, oh, &observed.edges, options.tolerance_px);
        let mut fpn_edge = vec![false; ow * oh];
        for &[x, y] in &observed.edges {
            fpn_edge[y * ow + x] = !near_reference[y * ow + x];
        }
        let mut counts = FpnEdgeCounts {
            frames: 1,
            edges: observed.edges.len(),
            fpn_edges: fpn_edge.iter().filter(|&&f| f).count(),
            false_edges: observed.edges.iter().filter(|&&[x, y]| !near_scene[y * ow + x]).count(),
            scene_edges: scene_edges.len(),
            scene_edges_found: scene_edges.iter().filter(|&&[x, y]| near_observed[y * ow + x]).count(),
            ..Default::default()
        };
        if let Some(prev) = &previous {
            let nearest = NearestEdge::new(ow, oh, &observed.edges);
            let (matches, _) = match_edges(prev, &observed, &nearest, ge_klt);
            counts.matches = matches.len();
            counts.fpn_matches = matches.iter().filter(|m| fpn_edge[m.observed[1] as usize * ow + m.observed[0] as usize]).count();
        }
        if let Some(dir) = &options.images {
            let found: Vec<bool> = scene_edges.iter().map(|&[x, y]| near_observed[y * ow + x]).collect();
            let path = dir.join(isotherm_sequence::layout::frame_file_name(record.index, "png"));
            write_overlay(&path, &observed, &fpn_edge, &unsuppressed, &scene_edges, &found)?;
        }
        report.total.add(&counts);
        let (fpn_column_rms_counts, fpn_pixel_rms_counts) = fpn_strength(&fpn.data, w);
        let suppressed = suppress(&raw_counts, &preprocess_params.fpn);
        let left: Vec<f32> = suppressed.data.iter().zip(&clean.data).map(|(a, b)| a - b).collect();
        report.frames.push(FrameFpnEdges {
            frame_index: record.index,
            counts,
            fpn_column_rms_counts,
            fpn_pixel_rms_counts,
            stripe_step_rms_counts: column_step_rms(&fpn.data, w),
            residual_step_rms_counts: column_step_rms(&left, w),
        });
        previous = Some(observed);
    }
    Ok(report)
}

/// The overlay of [`FpnEdgeOptions::images`] as an RGB PNG.
fn write_overlay(
    path: &Path,
    observed: &EdgeImage,
    fpn_edge: &[bool],
    reference: &isotherm_slam::frontend::imgproc::Gray8,
    scene_edges: &[[usize; 2]],
    found: &[bool],
) -> Result<()> {
    let (w, h) = (observed.image.width, observed.image.height);
    let mut rgb = vec![0u8; 2 * w * h * 3];
    let mut put = |x: usize, y: usize, c: [u8; 3]| rgb[(y * 2 * w + x) * 3..(y * 2 * w + x) * 3 + 3].copy_from_slice(&c);
    for y in 0..h {
        for x in 0..w {
            let (a, b) = (observed.image.at(x, y) / 2 + 32, reference.at(x, y) / 2 + 32);
            put(x, y, [a, a, a]);
            put(w + x, y, [b, b, b]);
        }
    }
    for &[x, y] in &observed.edges {
        put(x, y, if fpn_edge[y * w + x] { [255, 0, 0] } else { [0, 200, 0] });
    }
    for (&[x, y], &f) in scene_edges.iter().zip(found) {
        put(w + x, y, if f { [0, 200, 0] } else { [60, 120, 255] });
    }
    let mut bytes = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut bytes, (2 * w) as u32, h as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(|e| HarnessError::Other(format!("{}: {e}", path.display())))?;
        writer.write_image_data(&rgb).map_err(|e| HarnessError::Other(format!("{}: {e}", path.display())))?;
    }
    Ok(isotherm_sequence::atomic::write_file(path, &bytes)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masks_and_strengths_by_hand() {
        // Edges at (1, 1) and (6, 1) on 8×3: within 2 px of one of them or not.
        let mask = near_mask(8, 3, &[[1, 1], [6, 1]], 2.0);
        let near: Vec<usize> = (0..8).filter(|&x| mask[8 + x]).collect();
        assert_eq!(near, vec![0, 1, 2, 3, 4, 5, 6, 7]);
        assert!(!near_mask(8, 3, &[[0, 0]], 2.0)[2 * 8 + 2], "(2, 2) is 2.83 px from (0, 0)");
        assert!(near_mask(8, 3, &[], 2.0).iter().all(|&m| !m));
        // Columns 0, 10, 0, 10 plus ±1 alternating by row: column RMS 5, rest 1, steps 10.
        let fpn: Vec<f32> = (0..8).map(|i| if i % 2 == 1 { 10.0 } else { 0.0 } + if i / 4 == 0 { 1.0 } else { -1.0 }).collect();
        let (column, rest) = fpn_strength(&fpn, 4);
        assert!((column - 5.0).abs() < 1e-9 && (rest - 1.0).abs() < 1e-9, "{column} {rest}");
        assert!((column_step_rms(&fpn, 4) - 10.0).abs() < 1e-9);
    }
}
