//! # Observability of a tracked frame (issue 14, item 4): logged per frame
//!
//! PI-EAT-SLAM's pose comes from edges and depth (Eq. 13). Two ways a frame can leave a
//! direction of motion unconstrained while still reporting hundreds of GE-KLT inliers:
//!
//! - **Depth degeneracy.** The point-to-plane depth term (Eq. 12) constrains a translation t
//!   only through the surface normals n it sees: its translational information is
//!   Σ n nᵀ. A single plane leaves the two in-plane directions free, a wall above a floor the
//!   direction of their intersection line. [`depth_conditioning`] is λ_min / λ_max of the mean
//!   n nᵀ of the observed depth image's own normals (central differences of its 8 × 8 block
//!   means, independent of the map): 0 for one plane or two, 1 for three orthogonal planes
//!   seen equally.
//! - **Edges that do not repeat.** CLAHE turns the temporal noise of a low-contrast view into
//!   edges; they move with nothing. [`repeats`] warps the previous frame's edge
//!   pixels (with their depth) by the estimated relative motion into this frame and counts the
//!   share that lands within `tolerance_px` of one of this frame's edges: near 1 for scene
//!   edges under a correct estimate, the edge density's chance level (≈ 9 × density for 1 px)
//!   for noise edges whatever the estimate.
//!
//! - **The pose's own uncertainty.** [`pose_sigma`] inverts the Fisher information of the
//!   last Gauss–Newton step's residuals (edges at 1 px, depth at 1 cm, Huber weights as in the
//!   solve) and reports the largest standard deviation of the camera position (the marginal
//!   translation block, so a rotation that mimics a translation counts) and of its rotation.
//!   A direction that no residual constrains comes out metres wide, whatever the inlier count.
//!   Measured (BENCHMARKS.md, issue 14, seventh pass): 0.9–1.7 mm and 0.012–0.025° on every frame
//!   of the sunlit, shaded and oblique facades and the blank room alike — the shaded facade's
//!   noise edges and the sensor's static defects constrain every direction *formally*, so σ
//!   does not flag it: it says what the residuals determine, not whether they are right.
//!
//! A frame that is both depth-degenerate and edge-unrepeatable has a direction that nothing
//! constrains (the shaded courtyard facade of `scenarios/thermal-depth-wide/`); the lost rule
//! of too few inliers does not see it. [`super::evidence`] acts on it, with the pieces here:
//! [`repeats`] and [`depth_information`] (the depth term's information as the depth
//! image's geometry, not its noise, supports it). These numbers are in `frames.csv`.

use crate::frontend::ge_klt::NearestEdge;
use crate::frontend::MIN_VALID_DEPTH_M;
use crate::raster::camera::Intrinsics;
use isotherm_sequence::Pose;
use nalgebra::{Matrix3, Matrix6, Point3, Vector3};

/// The largest standard deviations of a tracked pose (`frames.csv`: `translation_sigma_m`,
/// `rotation_sigma_deg`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseSigma {
    /// Of the camera position, m (largest eigenvalue of the marginal covariance, square-rooted).
    pub translation_m: f64,
    /// Of the rotation, degrees.
    pub rotation_deg: f64,
}

impl PoseSigma {
    /// No residual at all.
    pub const UNDETERMINED: Self = Self { translation_m: f64::INFINITY, rotation_deg: f64::INFINITY };
    /// Not computed (the photometric tracking of the ablation).
    pub const NOT_COMPUTED: Self = Self { translation_m: f64::NAN, rotation_deg: f64::NAN };
}

/// The pose's largest standard deviations from the Fisher information `info` of the left
/// perturbation δ = (ρ, φ) of camera_from_world (ρ: the points' shift in the camera frame, the
/// camera's displacement with the sign flipped; φ: rotation about the camera centre). A
/// singular information gives infinity.
pub fn pose_sigma(info: &Matrix6<f64>) -> PoseSigma {
    let Some(covariance) = covariance(info) else { return PoseSigma::UNDETERMINED };
    let largest = |block: Matrix3<f64>| block.symmetric_eigenvalues().max().max(0.0).sqrt();
    PoseSigma {
        translation_m: largest(covariance.fixed_view::<3, 3>(0, 0).into_owned()),
        rotation_deg: largest(covariance.fixed_view::<3, 3>(3, 3).into_owned()).to_degrees(),
    }
}

/// The covariance of a Fisher information, `None` where it has none (zero trace, singular).
/// A ridge 1e-12 of the trace keeps the inverse finite in floating point without hiding a free
/// direction: on real frames (trace 1e6–1e9) that one comes out 30 m wide or more.
pub fn covariance(info: &Matrix6<f64>) -> Option<Matrix6<f64>> {
    let trace = info.trace();
    if !(trace > 0.0) {
        return None;
    }
    (info + Matrix6::identity() * 1e-12 * trace).try_inverse()
}

/// A frame's edge pixels with valid depth, back-projected into its camera frame.
#[derive(Debug, Clone, Default)]
pub struct EdgeCloud {
    /// The points, m.
    pub points_in_camera: Vec<Vector3<f64>>,
}

fn back_project(k: &Intrinsics, x: usize, y: usize, depth_m: f64) -> Vector3<f64> {
    Vector3::new((x as f64 + 0.5 - k.cx) / k.fx * depth_m, (y as f64 + 0.5 - k.cy) / k.fy * depth_m, depth_m)
}

impl EdgeCloud {
    /// The edges of an image (`edges`, pixel coordinates) that have depth in `depth_m`.
    pub fn new(k: &Intrinsics, edges: &[[usize; 2]], depth_m: &[f32]) -> Self {
        let points_in_camera = edges
            .iter()
            .filter_map(|&[x, y]| {
                let d = depth_m.get(y * k.width + x).copied().unwrap_or(f32::NAN);
                (d > MIN_VALID_DEPTH_M).then(|| back_project(k, x, y, f64::from(d)))
            })
            .collect();
        Self { points_in_camera }
    }
}

/// Which of the current frame's edges a previous frame's edge point lands on once moved by the
/// estimated relative motion ([`repeats`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Repeats {
    /// Previous points that project into the image.
    pub inside: usize,
    /// Of them, those within the tolerance of a current edge.
    pub repeated: usize,
    /// Per current edge: some previous point landed on it.
    pub flags: Vec<bool>,
}

impl Repeats {
    /// The edge repeatability: the share of the previous points that land on an edge; `None`
    /// when none projects into the image.
    pub fn share(&self) -> Option<f64> {
        (self.inside > 0).then(|| self.repeated as f64 / self.inside as f64)
    }
}

/// `previous`'s edge points moved by `current_from_previous` and projected, matched to the
/// current frame's edges (`edges`, `nearest`) within `tolerance_px`.
pub fn repeats(
    k: &Intrinsics,
    previous: &EdgeCloud,
    current_from_previous: &Pose,
    edges: &[[usize; 2]],
    nearest: &NearestEdge,
    tolerance_px: f64,
) -> Repeats {
    let mut found = Repeats { inside: 0, repeated: 0, flags: vec![false; edges.len()] };
    for p in &previous.points_in_camera {
        let q = current_from_previous * Point3::from(*p);
        if q.z <= f64::from(MIN_VALID_DEPTH_M) {
            continue;
        }
        let (u, v) = (k.fx * q.x / q.z + k.cx - 0.5, k.fy * q.y / q.z + k.cy - 0.5);
        let (x, y) = (u.round(), v.round());
        if x < 0.0 || y < 0.0 || x >= k.width as f64 || y >= k.height as f64 {
            continue;
        }
        found.inside += 1;
        if let Some(i) = nearest.at(x as usize, y as usize) {
            let [ex, ey] = edges[i];
            if (ex as f64 - u).hypot(ey as f64 - v) <= tolerance_px {
                found.repeated += 1;
                found.flags[i] = true;
            }
        }
    }
    found
}

/// The depth image is averaged over blocks of this many pixels square before its normals are
/// taken: a depth sensor's noise (σ ≈ 5 cm at 5 m for the simulator's default) would make the
/// normals of nearby pixels noise, and noise normals make any view look well conditioned.
const BLOCK_PX: usize = 8;

/// The block size at this image width: `BLOCK_PX` at 320 px and wider, proportionally smaller
/// below (at least 2), so that a 160- or 80-pixel-wide image still has a grid of normals.
fn block_px(k: &Intrinsics) -> usize {
    (BLOCK_PX * k.width / 320).clamp(2, BLOCK_PX)
}

/// The mean back-projected point of each `BLOCK_PX` block whose pixels all have depth (row
/// major, `None` elsewhere), and the block grid's size.
fn block_points(k: &Intrinsics, depth_m: &[f32]) -> (Vec<Option<Vector3<f64>>>, usize, usize) {
    let block = block_px(k);
    let (bw, bh) = (k.width / block, k.height / block);
    let mut blocks = vec![None; bw * bh];
    for by in 0..bh {
        for bx in 0..bw {
            let mut sum = Vector3::zeros();
            let mut complete = true;
            'pixels: for y in by * block..(by + 1) * block {
                for x in bx * block..(bx + 1) * block {
                    let d = depth_m.get(y * k.width + x).copied().unwrap_or(f32::NAN);
                    if !(d > MIN_VALID_DEPTH_M) {
                        complete = false;
                        break 'pixels;
                    }
                    sum += back_project(k, x, y, f64::from(d));
                }
            }
            if complete {
                blocks[by * bw + bx] = Some(sum / (block * block) as f64);
            }
        }
    }
    (blocks, bw, bh)
}

/// A surface normal of the depth image and the block mean it belongs to (camera frame).
struct BlockNormal {
    point_in_camera: Vector3<f64>,
    normal_in_camera: Vector3<f64>,
}

/// The surface normals of the depth image: the cross products of central differences on the
/// grid of `BLOCK_PX` block means (a difference longer than 20 % of the depth crosses a
/// discontinuity and is skipped).
fn block_normals(k: &Intrinsics, depth_m: &[f32]) -> Vec<BlockNormal> {
    let (blocks, bw, bh) = block_points(k, depth_m);
    let at = |x: usize, y: usize| blocks[y * bw + x];
    let mut normals = Vec::new();
    for y in 1..bh.saturating_sub(1) {
        for x in 1..bw.saturating_sub(1) {
            let (Some(p), Some(left), Some(right), Some(up), Some(down)) =
                (at(x, y), at(x - 1, y), at(x + 1, y), at(x, y - 1), at(x, y + 1))
            else {
                continue;
            };
            let (a, b) = (right - left, down - up);
            if a.norm() > 0.2 * p.z || b.norm() > 0.2 * p.z {
                continue;
            }
            let n = a.cross(&b);
            let norm = n.norm();
            if norm > 0.0 {
                normals.push(BlockNormal { point_in_camera: p, normal_in_camera: n / norm });
            }
        }
    }
    normals
}

/// The mean n nᵀ of block normals.
fn normal_scatter(normals: &[BlockNormal]) -> Matrix3<f64> {
    let sum: Matrix3<f64> = normals.iter().map(|b| b.normal_in_camera * b.normal_in_camera.transpose()).sum();
    sum / normals.len().max(1) as f64
}

/// λ_min / λ_max of the mean n nᵀ of the depth image's surface normals (the cross products of
/// central differences on the grid of `BLOCK_PX` block means; a difference longer than 20 % of
/// the depth crosses a discontinuity and is skipped); 0 when fewer than 3 normals exist.
pub fn depth_conditioning(k: &Intrinsics, depth_m: &[f32]) -> f64 {
    let normals = block_normals(k, depth_m);
    if normals.len() < 3 {
        return 0.0;
    }
    let eigen = normal_scatter(&normals).symmetric_eigenvalues();
    let (min, max) = (eigen.min(), eigen.max());
    if max > 0.0 {
        (min / max).max(0.0)
    } else {
        0.0
    }
}

/// The Fisher information of the point-to-plane depth term that the *geometry* of the depth
/// image supports, for the evidence check ([`super::evidence`]): one residual per block
/// normal (those of [`depth_conditioning`]; weight: the tracker's samples per block, `depth_stride`, at
/// [`DEPTH_SIGMA_M`](super::tracking::DEPTH_SIGMA_M)), each normal projected onto the directions
/// that at least `min_fraction` of λ_max of the normals' mean n nᵀ point along. The tracker's
/// own depth information comes from the map's per-pixel normals, which inherit the depth
/// noise: on a single wall their random tilts formally fix the motion along it to a
/// millimetre. Here a wall leaves that motion free, as it is.
pub fn depth_information(k: &Intrinsics, depth_m: &[f32], depth_stride: usize, min_fraction: f64) -> Matrix6<f64> {
    let normals = block_normals(k, depth_m);
    let mut info = Matrix6::zeros();
    if normals.len() < 3 {
        return info;
    }
    let eigen = normal_scatter(&normals).symmetric_eigen();
    let max = eigen.eigenvalues.max();
    let mut projector = Matrix3::zeros();
    for (i, &value) in eigen.eigenvalues.iter().enumerate() {
        if value >= min_fraction * max && value > 0.0 {
            let v = eigen.eigenvectors.column(i).into_owned();
            projector += v * v.transpose();
        }
    }
    let samples = (block_px(k) as f64 / depth_stride.max(1) as f64).powi(2).max(1.0);
    let weight = samples / (super::tracking::DEPTH_SIGMA_M * super::tracking::DEPTH_SIGMA_M);
    for b in &normals {
        let n = projector * b.normal_in_camera;
        let norm = n.norm();
        if norm < 1e-9 {
            continue;
        }
        let n = n / norm;
        let rot = b.point_in_camera.cross(&n);
        let j = nalgebra::Vector6::new(n.x, n.y, n.z, rot.x, rot.y, rot.z);
        info += weight * j * j.transpose();
    }
    info
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_sigma_is_the_marginal_standard_deviation() {
        // Independent directions: σ = 1/√information.
        let info = Matrix6::from_diagonal(&nalgebra::Vector6::new(1e4, 4e4, 1e6, 1e2, 1e4, 1e4));
        let s = pose_sigma(&info);
        assert!((s.translation_m - 0.01).abs() < 1e-8, "{s:?}");
        assert!((s.rotation_deg - 0.1f64.to_degrees()).abs() < 1e-6, "{s:?}");
        // A rotation that can mimic the x translation: both well determined alone, their
        // difference not; the marginal translation σ grows with the correlation.
        let mut coupled = Matrix6::from_diagonal(&nalgebra::Vector6::new(1e4, 1e4, 1e4, 1e4, 1e4, 1e4));
        coupled[(0, 4)] = 0.99e4;
        coupled[(4, 0)] = 0.99e4;
        let c = pose_sigma(&coupled);
        assert!((c.translation_m - 0.01 / (1.0f64 - 0.99 * 0.99).sqrt()).abs() < 1e-6, "{c:?}");
        // A free direction (no information about z): metres wide, not a number like the others.
        let mut free = info;
        free[(2, 2)] = 0.0;
        assert!(pose_sigma(&free).translation_m > 1e2, "{:?}", pose_sigma(&free));
        assert_eq!(pose_sigma(&Matrix6::zeros()).translation_m, f64::INFINITY);
    }

    fn intrinsics() -> Intrinsics {
        Intrinsics { fx: 100.0, fy: 100.0, cx: 40.0, cy: 30.0, width: 80, height: 60 }
    }

    /// The depth image of planes n·X = d (camera frame): the nearest one in front along each ray.
    fn depth_of(k: &Intrinsics, planes: &[(Vector3<f64>, f64)]) -> Vec<f32> {
        (0..k.width * k.height)
            .map(|i| {
                let ray = back_project(k, i % k.width, i / k.width, 1.0);
                let t = planes
                    .iter()
                    .filter_map(|(n, d)| {
                        let t = d / n.dot(&ray);
                        (t > 0.0).then_some(t)
                    })
                    .fold(f64::INFINITY, f64::min);
                if t.is_finite() {
                    t as f32
                } else {
                    f32::NAN
                }
            })
            .collect()
    }

    #[test]
    fn depth_conditioning_sees_planes_and_corners() {
        let k = intrinsics();
        let wall = depth_of(&k, &[(Vector3::new(0.0, 0.0, 1.0), 3.0)]);
        assert!(depth_conditioning(&k, &wall) < 1e-6);
        // A floor below the wall (y down): still one free direction, along their line (x).
        let floor = (Vector3::new(0.0, 1.0, 0.0), 1.0);
        let wall_and_floor = depth_of(&k, &[(Vector3::new(0.0, 0.0, 1.0), 3.0), floor]);
        assert!(depth_conditioning(&k, &wall_and_floor) < 1e-6);
        // Two walls meeting in a vertical edge ahead and a floor: every direction seen.
        let plane = |x: f64, y: f64, z: f64, d: f64| (Vector3::new(x, y, z).normalize(), d);
        let planes = [plane(1.0, 0.0, 1.0, 2.0), plane(-1.0, 0.0, 1.0, 2.0), plane(0.0, 1.0, 1.0, 1.5)];
        let room = depth_of(&k, &planes);
        let conditioning = depth_conditioning(&k, &room);
        assert!(conditioning > 0.05, "{conditioning}");
        assert_eq!(depth_conditioning(&k, &vec![f32::NAN; 80 * 60]), 0.0);
    }

    /// The weakest translation direction of an information and its σ, m.
    fn weakest(info: &Matrix6<f64>) -> (Vector3<f64>, f64) {
        let cov = (info + Matrix6::identity() * 1e-12 * info.trace()).try_inverse().unwrap();
        let e = cov.fixed_view::<3, 3>(0, 0).into_owned().symmetric_eigen();
        let i = e.eigenvalues.imax();
        (e.eigenvectors.column(i).into_owned(), e.eigenvalues[i].sqrt())
    }

    #[test]
    fn depth_information_leaves_a_walls_in_plane_motion_free_even_when_noisy() {
        let k = Intrinsics { fx: 100.0, fy: 100.0, cx: 80.0, cy: 60.0, width: 160, height: 120 };
        // A wall with a floor below (a third of the view), depth noise of ±2 % (hash dither):
        // x, along both, is free.
        let floor = (Vector3::new(0.0, 0.8, 0.6), 2.5);
        let mut depth = depth_of(&k, &[(Vector3::new(0.0, 0.0, 1.0), 3.0), floor]);
        for (i, d) in depth.iter_mut().enumerate() {
            let h = ((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
            *d *= 1.0 + 0.04 * h;
        }
        let (direction, sigma) = weakest(&depth_information(&k, &depth, 4, 0.01));
        assert!(direction.x.abs() > 0.99 && sigma > 10.0, "{direction:?} {sigma}");
        // Without the projection (every direction kept) the noise normals fix it formally, to
        // centimetres.
        let (_, formal) = weakest(&depth_information(&k, &depth, 4, 0.0));
        assert!(formal < 0.01 * sigma && formal < 0.5, "{formal} vs {sigma}");
        // Two walls and a floor: every direction fixed to a few millimetres.
        let plane = |x: f64, y: f64, z: f64, d: f64| (Vector3::new(x, y, z).normalize(), d);
        let room = depth_of(&k, &[plane(1.0, 0.0, 1.0, 2.0), plane(-1.0, 0.0, 1.0, 2.0), plane(0.0, 1.0, 1.0, 1.5)]);
        let (_, fixed) = weakest(&depth_information(&k, &room, 4, 0.01));
        assert!(fixed < 5e-3, "{fixed}");
    }

    #[test]
    fn repeated_edges_repeat_and_random_ones_do_not() {
        let k = intrinsics();
        let depth = vec![2.0f32; 80 * 60];
        // A square outline, seen again after a 5 cm shift (2.5 px at 2 m and f = 100 px).
        let square: Vec<[usize; 2]> = (10..50).flat_map(|i| [[i, 10], [i, 49], [10, i], [49, i]]).collect();
        let cloud = EdgeCloud::new(&k, &square, &depth);
        assert_eq!(cloud.points_in_camera.len(), square.len());
        let shift = Pose::translation(0.05, 0.0, 0.0);
        let moved: Vec<[usize; 2]> = square.iter().map(|&[x, y]| [((x as f64) + 2.5).round() as usize, y]).collect();
        let nearest = NearestEdge::new(80, 60, &moved);
        let same = repeats(&k, &cloud, &shift, &moved, &nearest, 1.0).share().unwrap();
        assert!(same > 0.95, "{same}");
        // Under a wrong estimate (no motion) the vertical sides still match within 1 px only by chance.
        let wrong = repeats(&k, &cloud, &Pose::identity(), &moved, &nearest, 1.0).share().unwrap();
        assert!(wrong < 0.6, "{wrong}");
        // Edges unrelated to the previous ones: a sparse random set.
        let mut state = 12345u64;
        let random: Vec<[usize; 2]> = (0..100)
            .map(|_| {
                state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                [((state >> 33) % 80) as usize, ((state >> 17) % 60) as usize]
            })
            .collect();
        let nearest = NearestEdge::new(80, 60, &random);
        let chance = repeats(&k, &cloud, &shift, &random, &nearest, 1.0).share().unwrap();
        assert!(chance < 0.2, "{chance}");
        // Nothing projects into the image: no figure.
        let away = Pose::translation(0.0, 0.0, -5.0);
        assert_eq!(repeats(&k, &cloud, &away, &moved, &nearest, 1.0).share(), None);
    }
}
