//! # Evidence: a frame whose motion no scene edge constrains is lost (issue 14, item 4)
//!
//! The pose solve (Eq. 13) weighs every GE-KLT match and depth residual, and
//! [`super::observability::pose_sigma`] says how well *those residuals* determine the pose. On
//! a view of a single plane with one edge along the motion (a shaded facade at air
//! temperature, seen while walking along it) that σ is about a millimetre, yet the estimate
//! holds still while the camera walks metres: two kinds of edge constrain the motion along the
//! wall formally but not truly —
//!
//! - **the sensor's static defects** (dead and hot pixels, ringed by Canny): they sit at the
//!   same pixel whatever the camera does, so their matches say "no motion";
//! - **temporal noise** found as edges (the sparse-view rule of [`crate::frontend::ge_klt`]
//!   lowers Canny to the noise floor there): fresh in every frame, their matches are random.
//!
//! **The check.** After the solve, the evidence information keeps the information that the
//! depth image's geometry supports ([`super::observability::depth_information`]: block
//! normals, so that depth noise does not fake constraints along a wall) and only those edge
//! residuals, one per observed edge pixel, whose observed edge pixel is (a) more than
//! `defect_radius_px` from a [`PersistentDefects`] pixel (mapped through the undistortion) and
//! (b) *found again*: some edge point of the previous frame, moved by the estimated relative
//! motion, lands within `repeat_tolerance_px` of it ([`super::observability::repeats`];
//! noise edges repeat only by chance). Its inverse, the pose covariance, is turned into image
//! motion: the largest standard deviation of the projected motion of a point at the median
//! depth, at the image centre or near a corner ([`EvidenceSigma::sigma_px`]). A frame above
//! `max_sigma_px` is lost ("lost, reported", not a drift that looks tracked): the trajectory
//! omits it and it becomes no keyframe.
//!
//! **Invariants.** The check reads the solve's result and never changes a pose; with
//! `max_sigma_px = 0`, or on a frame it does not mark, the run is the same bit for bit.

use crate::frontend::defective_pixels::PersistentDefects;
use crate::frontend::ge_klt::NearestEdge;
use crate::raster::camera::Intrinsics;
use nalgebra::{Matrix2x3, Matrix2x6, Matrix6, Vector3, Vector6};

/// The evidence check's parameters (`[evidence]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvidenceParams {
    /// A tracked frame whose evidence leaves more than this many pixels of image motion at one
    /// σ is lost (0: the check is off). 1: the evidence must pin the weakest direction to a
    /// pixel at the edges' nominal 1 px noise. Measured on the generalisation suite's tune half
    /// (BENCHMARKS.md, issue 14, eighth pass; seeds 11–13): every frame of the 30 trials that
    /// track stays at or below 0.59 px (the blank room; the others at most 0.40), the shaded
    /// facade's frames lie at 0.62–45 px (medians 3.3–5.8).
    pub max_sigma_px: f64,
    /// Once lost this way, frames stay lost until their evidence is below this, px
    /// (hysteresis: a drifted estimate whose evidence hovers at the limit is not taken back
    /// for a frame and dropped again). 0.5: no shaded-facade frame gets there, 99–100 % of the
    /// blank room's are there.
    pub resume_sigma_px: f64,
    /// An edge repeats when a previous edge point lands within this of it, px.
    pub repeat_tolerance_px: f64,
    /// Edges within this of a persistent defect are no evidence, px (Chebyshev, sensor grid).
    pub defect_radius_px: usize,
    /// The depth image constrains a direction when at least this fraction of λ_max of its
    /// normals' mean n nᵀ points along it ([`super::observability::depth_information`]).
    pub depth_min_fraction: f64,
}

impl Default for EvidenceParams {
    fn default() -> Self {
        Self { max_sigma_px: 1.0, resume_sigma_px: 0.5, repeat_tolerance_px: 1.0, defect_radius_px: 3, depth_min_fraction: 0.01 }
    }
}

/// One edge residual's row of the pose's Fisher information (point to line, at 1 px).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeRow {
    /// The observed edge pixel it matched, px.
    pub observed_px: [f32; 2],
    /// ∂e/∂δ for the left perturbation δ = (ρ, φ) of camera_from_world.
    pub jacobian: Vector6<f64>,
    /// Its weight in the information (the Huber weight over σ²).
    pub info_weight: f64,
}

/// The last solve's edge residuals as rows of Fisher information, for the evidence check.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackEvidence {
    /// The edge residuals, one row each.
    pub edge_rows: Vec<EdgeRow>,
}

/// What the evidence determines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvidenceSigma {
    /// Image motion of one σ along the weakest direction, px.
    pub sigma_px: f64,
    /// Edge residuals counted as evidence.
    pub edges: usize,
}

/// The pinhole pixels within `radius_px` (on the sensor grid) of a persistent defect.
pub fn defect_mask(
    defects: &PersistentDefects,
    sensor_width: usize,
    sensor_height: usize,
    source: &[[f32; 2]],
    radius_px: usize,
) -> Vec<bool> {
    let mut near = vec![false; sensor_width * sensor_height];
    for i in defects.pixels() {
        let (x, y) = (i % sensor_width, i / sensor_width);
        for yy in y.saturating_sub(radius_px)..(y + radius_px + 1).min(sensor_height) {
            for xx in x.saturating_sub(radius_px)..(x + radius_px + 1).min(sensor_width) {
                near[yy * sensor_width + xx] = true;
            }
        }
    }
    source
        .iter()
        .map(|&[x, y]| {
            let (x, y) = (x.round(), y.round());
            x >= 0.0
                && y >= 0.0
                && (x as usize) < sensor_width
                && (y as usize) < sensor_height
                && near[y as usize * sensor_width + x as usize]
        })
        .collect()
}

/// What one frame's evidence is made of.
pub struct FrameEvidence<'a> {
    /// The solve's edge residuals.
    pub track: &'a TrackEvidence,
    /// The depth geometry's information ([`super::observability::depth_information`]).
    pub depth_info: Matrix6<f64>,
    /// The observed edges and their nearest-edge map.
    pub edges: &'a [[usize; 2]],
    /// … ([`NearestEdge`] of `edges`).
    pub nearest: &'a NearestEdge,
    /// Per edge: found again from the previous frame.
    pub repeated: &'a [bool],
    /// Per pinhole pixel: near a persistent defect.
    pub near_defect: &'a [bool],
    /// The frame's median depth, m.
    pub median_depth_m: f64,
}

/// The evidence σ of a tracked frame (module doc).
pub fn evidence_sigma(k: &Intrinsics, frame: &FrameEvidence) -> EvidenceSigma {
    // Several rendered points can match one observed edge pixel; it is one piece of evidence
    // (its strongest row), not several.
    let mut best: Vec<Option<&EdgeRow>> = vec![None; frame.edges.len()];
    for row in &frame.track.edge_rows {
        let (x, y) = (row.observed_px[0].round(), row.observed_px[1].round());
        if x < 0.0 || y < 0.0 || x as usize >= k.width || y as usize >= k.height {
            continue;
        }
        let (x, y) = (x as usize, y as usize);
        let Some(i) = frame.nearest.at(x, y) else { continue };
        let evidence = frame.edges[i] == [x, y] && frame.repeated[i] && !frame.near_defect[y * k.width + x];
        if evidence && best[i].is_none_or(|b| b.info_weight < row.info_weight) {
            best[i] = Some(row);
        }
    }
    let mut info = frame.depth_info;
    let mut edges = 0;
    for row in best.into_iter().flatten() {
        info += row.info_weight * row.jacobian * row.jacobian.transpose();
        edges += 1;
    }
    EvidenceSigma { sigma_px: sigma_px(k, &info, frame.median_depth_m), edges }
}

/// The image motion of one σ of the pose with Fisher information `info`, px: the largest
/// standard deviation of the projected motion of a point at the median depth seen at the
/// image centre or at one of four points near its corners (10 % in from the border; a roll
/// about the optical axis moves the corners, not the centre).
fn sigma_px(k: &Intrinsics, info: &Matrix6<f64>, median_depth_m: f64) -> f64 {
    let Some(covariance) = super::observability::covariance(info) else { return f64::INFINITY };
    let (w, h) = (k.width as f64, k.height as f64);
    let z = median_depth_m.max(1e-3);
    [(0.5, 0.5), (0.1, 0.1), (0.9, 0.1), (0.1, 0.9), (0.9, 0.9)]
        .iter()
        .map(|&(fu, fv)| {
            let p = Vector3::new((fu * w - k.cx) / k.fx * z, (fv * h - k.cy) / k.fy * z, z);
            // ∂π/∂P · [I | −[P]×] for the left perturbation of camera_from_world.
            let dpi = Matrix2x3::new(k.fx / z, 0.0, -k.fx * p.x / (z * z), 0.0, k.fy / z, -k.fy * p.y / (z * z));
            let mut j = Matrix2x6::zeros();
            j.fixed_view_mut::<2, 3>(0, 0).copy_from(&dpi);
            j.fixed_view_mut::<2, 3>(0, 3).copy_from(&(-dpi * p.cross_matrix()));
            let motion = j * covariance * j.transpose();
            motion.symmetric_eigenvalues().max().max(0.0).sqrt()
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intrinsics() -> Intrinsics {
        Intrinsics { fx: 200.0, fy: 200.0, cx: 40.0, cy: 30.0, width: 80, height: 60 }
    }

    /// The point-to-line rows of edge points at `points` (camera frame) with normals `normals`.
    fn rows(k: &Intrinsics, points: &[(Vector3<f64>, [f64; 2])]) -> Vec<EdgeRow> {
        points
            .iter()
            .map(|(p, n)| {
                let (iz, iz2) = (1.0 / p.z, 1.0 / (p.z * p.z));
                let dx = Vector3::new(-k.fx * iz, 0.0, k.fx * p.x * iz2);
                let dy = Vector3::new(0.0, -k.fy * iz, k.fy * p.y * iz2);
                let d = dx * n[0] + dy * n[1];
                let rot = p.cross(&d);
                let u = [(k.fx * p.x * iz + k.cx - 0.5) as f32, (k.fy * p.y * iz + k.cy - 0.5) as f32];
                EdgeRow { observed_px: u, jacobian: Vector6::new(d.x, d.y, d.z, rot.x, rot.y, rot.z), info_weight: 1.0 }
            })
            .collect()
    }

    /// A fronto-parallel plane at 5 m: depth information for z, tilt (and nothing in-plane).
    fn plane_info() -> Matrix6<f64> {
        let mut info = Matrix6::zeros();
        for (x, y) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (0.0, 0.0)] {
            let q = Vector3::new(x, y, 5.0);
            let n = Vector3::new(0.0, 0.0, -1.0);
            let rot = q.cross(&n);
            let j = Vector6::new(n.x, n.y, n.z, rot.x, rot.y, rot.z);
            info += 1e4 * 100.0 * j * j.transpose();
        }
        info
    }

    struct Case {
        rows: Vec<EdgeRow>,
        edges: Vec<[usize; 2]>,
    }

    fn case(k: &Intrinsics, points: &[(Vector3<f64>, [f64; 2])]) -> Case {
        let rows = rows(k, points);
        let edges = rows.iter().map(|r| [r.observed_px[0].round() as usize, r.observed_px[1].round() as usize]).collect();
        Case { rows, edges }
    }

    fn sigma(k: &Intrinsics, c: &Case, repeated: &[bool], near_defect: &[bool]) -> EvidenceSigma {
        let track = TrackEvidence { edge_rows: c.rows.clone() };
        let nearest = NearestEdge::new(k.width, k.height, &c.edges);
        let depth_info = plane_info();
        let frame =
            FrameEvidence { track: &track, depth_info, edges: &c.edges, nearest: &nearest, repeated, near_defect, median_depth_m: 5.0 };
        evidence_sigma(k, &frame)
    }

    #[test]
    fn a_line_along_the_motion_leaves_it_free_and_a_crossing_line_fixes_it() {
        let k = intrinsics();
        // A horizontal line (normal along y) on the plane: x motion is free.
        let line: Vec<_> = (-8..=8).map(|i| (Vector3::new(f64::from(i) * 0.1, 0.5, 5.0), [0.0, 1.0])).collect();
        let c = case(&k, &line);
        let all = vec![true; c.edges.len()];
        let clear = vec![false; k.width * k.height];
        let free = sigma(&k, &c, &all, &clear);
        assert_eq!(free.edges, line.len());
        assert!(free.sigma_px > 100.0, "{free:?}");
        // A vertical line besides (normal along x): every direction seen, σ under the default
        // limit of a pixel (the roll's motion at the corners is the largest).
        let mut cross = line.clone();
        cross.extend((-6..=4).map(|i| (Vector3::new(-0.3, f64::from(i) * 0.1, 5.0), [1.0, 0.0])));
        let c = case(&k, &cross);
        let fixed = sigma(&k, &c, &vec![true; c.edges.len()], &clear);
        assert!(fixed.sigma_px < 0.75, "{fixed:?}");
        // The same crossing line, but its edges do not repeat, or lie on defects: free again.
        let not_repeated: Vec<bool> = (0..c.edges.len()).map(|i| i < line.len()).collect();
        let unrepeated = sigma(&k, &c, &not_repeated, &clear);
        assert_eq!(unrepeated.edges, line.len());
        assert!(unrepeated.sigma_px > 100.0, "{unrepeated:?}");
        let mut near = clear.clone();
        for &[x, y] in &c.edges[line.len()..] {
            near[y * k.width + x] = true;
        }
        assert!(sigma(&k, &c, &vec![true; c.edges.len()], &near).sigma_px > 100.0);
    }

    #[test]
    fn the_defect_mask_covers_the_radius_around_persistent_defects() {
        let mut defects = PersistentDefects::default();
        let (w, h) = (20, 10);
        let mut raw = crate::frontend::imgproc::Image { width: w, height: h, data: vec![100.0f32; w * h] };
        raw.data[4 * w + 6] = 5000.0;
        defects.observe(&raw, &crate::frontend::defective_pixels::DefectParams::default());
        // An identity undistortion of the sensor grid.
        let source: Vec<[f32; 2]> = (0..w * h).map(|i| [(i % w) as f32, (i / w) as f32]).collect();
        let mask = defect_mask(&defects, w, h, &source, 2);
        let masked: Vec<usize> = (0..w * h).filter(|&i| mask[i]).collect();
        assert_eq!(masked.len(), 25);
        assert!(masked.iter().all(|&i| (i % w).abs_diff(6) <= 2 && (i / w).abs_diff(4) <= 2));
    }
}
