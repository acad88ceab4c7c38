//! Camera tracking against the Gaussian map (PI-EAT-SLAM §IV.B, Eq. 13):
//! L_tracking = λ_GE-KLT·L_GE-KLT + λ_geo·L_geo, minimised over camera_from_world from the
//! previous frame's pose (as MonoGS; [`MotionModel`] says why not a constant-velocity prediction).
//!
//! **How the edge residual is made differentiable in the pose.** The GE-KLT matches
//! ([`crate::frontend::ge_klt`]) pair a rendered edge pixel p_rend with an observed edge pixel p_gt, both
//! fixed numbers. The render at the current estimate T₀ also gives the depth at p_rend, so
//! p_rend is back-projected to a world point X (a point of the map's surface). Under a pose T
//! that point re-projects to π(T·X); the residual e = p_gt − π(T·X) is then a smooth function
//! of T, equal to p_gt − p_rend at T = T₀, with the analytic Jacobian
//! ∂e/∂δ = −∂π/∂P·\[I | −\[P\]×\] for T ← exp(δ)·T. This keeps the matches fixed during a
//! Gauss–Newton solve (no re-rendering per step, where the rasterizer would be differentiated
//! through the Canny/KLT matching, which is not differentiable); an outer loop re-renders
//! and re-matches at the new estimate.
//!
//! **Which residual.** Eq. 10's angular factor θ is a constant per match; with
//! [`EdgeResidual::DistanceTimesAngle`] it multiplies the residual exactly as Eq. 10 reads,
//! which gives zero weight to matches whose normals agree — at convergence almost all of
//! them. [`EdgeResidual::Distance`] drops the factor (point to point). Both were measured to
//! under-estimate motion along straight edges: there KLT's along-edge component is
//! unconstrained (the aperture problem) and mostly stays put, pulling the pose back towards
//! the prediction. The default, [`EdgeResidual::PointToLine`], keeps only the component along
//! the observed edge normal, n_gt·(p_gt − π(T·X)), as edge-based odometry does. Eqs. 6–9 still
//! select the matches, and the reported L_GE-KLT is Eq. 11 with Eq. 10.
//!
//! **The depth term** (Eq. 12, L1 on pixels with observed depth above 0.01 m and rendered
//! opacity above 0.95) is linearised the same way: an observed depth point q (camera frame) is
//! associated projectively with the rendered surface point S and normal n at T₀ (normals from
//! neighbours 2 px away, none across depth discontinuities), and its residual is the
//! point-to-plane distance n·(S − q) (the depth difference along the surface normal), with
//! Jacobian [nᵀ, (q × n)ᵀ]; L1 is minimised by iteratively reweighted least squares.
//! Huber weights on the edges and a 10 cm gate on the depth keep outliers out; steps are
//! limited to 5 cm and 3° (a trust region).
//!
//! **Where edges come from.** Rendered edges are kept only where the render is opaque within
//! 2 px (the border of the mapped region is no scene edge), and a rendered edge point takes
//! the nearest opaque depth within 2 px (an occluding contour belongs to the nearer surface).

use super::evidence::{EdgeRow, TrackEvidence};
use super::observability::{pose_sigma, PoseSigma};
use crate::error::Result;
use crate::frontend::ge_klt::{ge_klt_loss, match_edges, EdgeImage, EdgeMatch, GeKltParams, MatchStats, NearestEdge};
use crate::frontend::imgproc::klt::KltParams;
use crate::frontend::imgproc::{saturate_u8, Gray8};
use crate::frontend::MIN_VALID_DEPTH_M;
use crate::mapping::rendering_modules::MapRenderer;
use crate::raster::camera::{View, NEAR_M};
use crate::raster::gaussians::GaussianMap;
use crate::raster::Render;
use crate::trajectory::se3;
use isotherm_sequence::Pose;
use nalgebra::{Matrix6, Point3, Vector3, Vector6};
use std::time::Instant;

/// How the edge residual enters the pose solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EdgeResidual {
    /// e = n_gt·(p_gt − π(T·X)): the distance to the observed edge's tangent line.
    PointToLine,
    /// e = p_gt − π(T·X) (Eq. 10 without its angular factor).
    Distance,
    /// θ·(p_gt − π(T·X)), Eq. 10 as written.
    DistanceTimesAngle,
}

/// Where each frame's pose solve starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionModel {
    /// The previous frame's pose (MonoGS). An error the solve leaves is carried over once.
    PreviousPose,
    /// The previous pose moved by the last frame-to-frame motion. An error the solve leaves
    /// enters the next prediction twice, so a few under-corrected frames double it each frame
    /// (measured: 8 → 25 → 42 → 77 mm on desk-xyz-slow).
    ConstantVelocity,
}

/// Tracking parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackingParams {
    /// λ_GE-KLT (per px²).
    pub lambda_ge_klt: f64,
    /// λ_geo (per m).
    pub lambda_geo: f64,
    /// Where the solve starts.
    pub motion_model: MotionModel,
    /// Render-and-match rounds.
    pub outer_iterations: usize,
    /// Gauss–Newton steps per round.
    pub gauss_newton_iterations: usize,
    /// Stop a round when the step is below this (m and rad).
    pub convergence: f64,
    /// Skip the remaining render-and-match rounds once a round moved the pose less than this, m …
    pub round_convergence_m: f64,
    /// … and rotated it less than this, degrees.
    pub round_convergence_deg: f64,
    /// KLT pyramid levels above the image in the rounds after the first, which start close to
    /// the answer (the first uses `ge_klt.klt.max_level`).
    pub refine_max_level: usize,
    /// Every n-th pixel (in x and y) contributes a depth residual.
    pub depth_stride: usize,
    /// Huber threshold of the edge residual, px.
    pub huber_px: f64,
    /// Depth residuals larger than this are outliers, m.
    pub depth_gate_m: f64,
    /// Fewer GE-KLT inliers than this marks the frame lost.
    pub min_inliers: usize,
    /// The edge residual.
    pub edge_residual: EdgeResidual,
    /// Rendered opacity a depth pixel needs (Eq. 12: 0.95).
    pub min_opacity: f64,
    /// A solve that moves the pose further than this from its start has diverged, m.
    pub max_jump_m: f64,
    /// … or rotates it further than this, degrees.
    pub max_jump_deg: f64,
    /// Gauss–Newton steps longer than this are shortened (a trust region), m …
    pub max_step_m: f64,
    /// … or turning more than this, degrees.
    pub max_step_deg: f64,
}

impl Default for TrackingParams {
    fn default() -> Self {
        Self {
            lambda_ge_klt: 1.0,
            lambda_geo: 1000.0,
            motion_model: MotionModel::PreviousPose,
            outer_iterations: 3,
            gauss_newton_iterations: 8,
            convergence: 1e-6,
            round_convergence_m: 5e-4,
            round_convergence_deg: 0.02,
            refine_max_level: 1,
            depth_stride: 4,
            huber_px: 2.0,
            depth_gate_m: 0.1,
            min_inliers: 30,
            edge_residual: EdgeResidual::PointToLine,
            min_opacity: 0.95,
            max_jump_m: 0.03,
            max_jump_deg: 5.0,
            max_step_m: 0.05,
            max_step_deg: 3.0,
        }
    }
}

/// An observed frame, ready for tracking.
#[derive(Debug, Clone)]
pub struct TrackingFrame {
    /// Preprocessed image and its edges.
    pub edges: EdgeImage,
    /// Nearest-edge map of the observed edges.
    pub nearest: NearestEdge,
    /// Undistorted depth, m (NaN: none).
    pub depth_m: Vec<f32>,
    /// Every `tracking.depth_stride`-th depth pixel (depth > 0.01 m) back-projected into the
    /// camera frame: the depth term's samples, the same for every attempt at this frame.
    depth_points_in_camera: Vec<Vector3<f64>>,
}

impl TrackingFrame {
    /// Features of a preprocessed image and its depth (`intrinsics` of the undistorted
    /// images, `depth_stride` as in [`TrackingParams::depth_stride`]).
    pub fn new(
        image: Gray8,
        depth_m: Vec<f32>,
        intrinsics: &crate::raster::camera::Intrinsics,
        depth_stride: usize,
        params: &GeKltParams,
    ) -> Self {
        let edges = EdgeImage::new(image, params);
        let nearest = NearestEdge::new(edges.image.width, edges.image.height, &edges.edges);
        let depth_points_in_camera = observed_points(intrinsics, &depth_m, depth_stride);
        Self { edges, nearest, depth_m, depth_points_in_camera }
    }
}

/// Where tracking's time went, ms.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct TrackTiming {
    /// Rendering the map.
    pub render_ms: f64,
    /// Canny, Sobel normals and the KLT pyramid of the renders.
    pub features_ms: f64,
    /// KLT and the checks of Eqs. 6–9.
    pub matching_ms: f64,
    /// Back-projection, surface normals and the Gauss–Newton steps.
    pub solve_ms: f64,
}

impl std::ops::AddAssign for TrackTiming {
    fn add_assign(&mut self, other: Self) {
        self.render_ms += other.render_ms;
        self.features_ms += other.features_ms;
        self.matching_ms += other.matching_ms;
        self.solve_ms += other.solve_ms;
    }
}

/// What tracking found.
#[derive(Debug, Clone)]
pub struct TrackResult {
    /// The estimate.
    pub camera_from_world: Pose,
    /// GE-KLT inliers of the last round.
    pub inliers: usize,
    /// Rejection counts of the last round.
    pub stats: MatchStats,
    /// Eq. 11 of the last round.
    pub ge_klt_loss: f64,
    /// Depth residuals used in the last solve.
    pub depth_residuals: usize,
    /// Too few inliers.
    pub lost: bool,
    /// How well the last solve's residuals determine the pose.
    pub sigma: PoseSigma,
    /// The last solve's residuals as Fisher information, for the evidence check of
    /// [`super::evidence`].
    pub evidence: TrackEvidence,
    /// Time per stage.
    pub timing: TrackTiming,
}

/// The 8-bit image of a render whose intensities are in [0, 1].
pub fn render_to_u8(render: &Render<f32>) -> Gray8 {
    Gray8 { width: render.width, height: render.height, data: render.intensity.iter().map(|&v| saturate_u8(v * 255.0)).collect() }
}

/// A rendered surface point and its unit normal (facing the camera), in the camera frame at T₀.
#[derive(Debug, Clone, Copy)]
struct SurfacePoint {
    point_in_camera: Vector3<f64>,
    normal_in_camera: Vector3<f64>,
}

/// Rendered surface points and normals in the camera frame at T₀ (opacity > `min_opacity`),
/// computed on first use: the depth term looks up a few thousand of the image's pixels.
struct Surface<'a> {
    render: &'a Render<f32>,
    intrinsics: crate::raster::camera::Intrinsics,
    min_opacity: f64,
    /// Per pixel: not computed yet (`None`), or the point and normal where there is one.
    cache: Vec<Option<Option<SurfacePoint>>>,
}

impl<'a> Surface<'a> {
    fn new(view: &View, render: &'a Render<f32>, min_opacity: f64) -> Self {
        Self { render, intrinsics: view.intrinsics, min_opacity, cache: vec![None; render.width * render.height] }
    }

    fn point(&self, x: usize, y: usize) -> Option<Vector3<f64>> {
        let (k, w) = (&self.intrinsics, self.render.width);
        let i = y * w + x;
        let o = f64::from(self.render.opacity[i]);
        (o > self.min_opacity).then(|| {
            let z = f64::from(self.render.depth[i]) / o;
            Vector3::new((x as f64 + 0.5 - k.cx) / k.fx * z, (y as f64 + 0.5 - k.cy) / k.fy * z, z)
        })
    }

    /// The point and normal at pixel (x, y), if it has both.
    fn at(&mut self, x: usize, y: usize) -> Option<SurfacePoint> {
        let i = y * self.render.width + x;
        if let Some(known) = self.cache[i] {
            return known;
        }
        let value = self.compute(x, y);
        self.cache[i] = Some(value);
        value
    }

    fn compute(&self, x: usize, y: usize) -> Option<SurfacePoint> {
        // Normals from neighbours 2 px away: the map inherits the depth sensor's noise, and
        // adjacent-pixel differences would turn it into random normals.
        const B: usize = 2;
        let (w, h) = (self.render.width, self.render.height);
        if x < B || y < B || x + B >= w || y + B >= h {
            return None;
        }
        let (p, l, r, u, d) =
            (self.point(x, y)?, self.point(x - B, y)?, self.point(x + B, y)?, self.point(x, y - B)?, self.point(x, y + B)?);
        // No normal across a depth discontinuity (neighbours more than 5 % away).
        if [l, r, u, d].iter().any(|q| (q.z - p.z).abs() > 0.05 * p.z) {
            return None;
        }
        let n = (r - l).cross(&(d - u));
        let norm = n.norm();
        (norm > 0.0).then(|| {
            let n = n / norm;
            SurfacePoint { point_in_camera: p, normal_in_camera: if n.dot(&p) > 0.0 { -n } else { n } }
        })
    }
}

/// True when every pixel within 2 px of (x, y) has rendered opacity above `min`.
fn opaque_around(render: &Render<f32>, x: usize, y: usize, min: f64) -> bool {
    let (w, h) = (render.width, render.height);
    (y.saturating_sub(2)..(y + 3).min(h))
        .all(|yy| (x.saturating_sub(2)..(x + 3).min(w)).all(|xx| f64::from(render.opacity[yy * w + xx]) > min))
}

/// Back-projects matched rendered edge points to world points (None without a depth). An
/// edge pixel at an occluding contour blends the foreground and background depths, a point
/// that exists on neither surface; the nearest opaque depth within 2 px is taken instead,
/// since an occluding contour belongs to the occluding (nearer) surface.
fn edge_points_in_world(view: &View, render: &Render<f32>, matches: &[EdgeMatch], min_opacity: f64) -> Vec<Option<Point3<f64>>> {
    let k = &view.intrinsics;
    let (w, h) = (render.width, render.height);
    let world_from_camera = view.camera_from_world.inverse();
    matches
        .iter()
        .map(|m| {
            let (x, y) = (m.rendered[0] as usize, m.rendered[1] as usize);
            let mut z = f64::INFINITY;
            for yy in y.saturating_sub(2)..(y + 3).min(h) {
                for xx in x.saturating_sub(2)..(x + 3).min(w) {
                    let i = yy * w + xx;
                    let o = f64::from(render.opacity[i]);
                    if o > min_opacity {
                        z = z.min(f64::from(render.depth[i]) / o);
                    }
                }
            }
            z.is_finite()
                .then(|| world_from_camera * Point3::new((x as f64 + 0.5 - k.cx) / k.fx * z, (y as f64 + 0.5 - k.cy) / k.fy * z, z))
        })
        .collect()
}

/// Normal equations of one Gauss–Newton step.
#[derive(Default)]
struct Normal {
    h: Matrix6<f64>,
    g: Vector6<f64>,
    count: usize,
    /// Σ w_info·J Jᵀ: the Fisher information of the residuals at their nominal noise
    /// ([`EDGE_SIGMA_PX`], [`DEPTH_SIGMA_M`]; Huber weights on the edges), unscaled by λ and
    /// the counts, for [`observability::pose_sigma`](super::observability::pose_sigma).
    info: Matrix6<f64>,
    /// The edge residuals' rows of `info`, one per residual (edges only).
    rows: Vec<EdgeRow>,
}

/// The nominal noise of an edge residual in the pose's Fisher information, px.
pub const EDGE_SIGMA_PX: f64 = 1.0;
/// The nominal noise of a point-to-plane depth residual in the pose's Fisher information, m.
pub const DEPTH_SIGMA_M: f64 = 0.01;

impl Normal {
    fn add(&mut self, j: &Vector6<f64>, r: f64, weight: f64, info_weight: f64) {
        let jjt = j * j.transpose();
        self.h += weight * jjt;
        self.g += weight * r * j;
        self.count += 1;
        self.info += info_weight * jjt;
    }
}

fn edge_normal(view: &View, points: &[Option<Point3<f64>>], matches: &[EdgeMatch], params: &TrackingParams) -> Normal {
    let k = &view.intrinsics;
    let mut n = Normal::default();
    let scale = params.lambda_ge_klt / matches.len().max(1) as f64;
    for (m, x) in matches.iter().zip(points) {
        let Some(x) = x else { continue };
        let p = view.camera_from_world * x;
        if p.z < 0.05 {
            continue;
        }
        let (iz, iz2) = (1.0 / p.z, 1.0 / (p.z * p.z));
        let u = [k.fx * p.x * iz + k.cx - 0.5, k.fy * p.y * iz + k.cy - 0.5];
        let factor = match params.edge_residual {
            EdgeResidual::PointToLine | EdgeResidual::Distance => 1.0,
            EdgeResidual::DistanceTimesAngle => f64::from(m.theta_rad),
        };
        let e = [(f64::from(m.observed[0]) - u[0]) * factor, (f64::from(m.observed[1]) - u[1]) * factor];
        // de/dP = −factor·dπ/dP; dP/dδ = [I | −[P]×], so a row d of de/dP gives (d, P × d).
        let dpi = [[k.fx * iz, 0.0, -k.fx * p.x * iz2], [0.0, k.fy * iz, -k.fy * p.y * iz2]];
        let row = |r: usize| Vector3::new(dpi[r][0], dpi[r][1], dpi[r][2]) * -factor;
        let rows = if params.edge_residual == EdgeResidual::PointToLine {
            let nrm = [f64::from(m.observed_normal[0]), f64::from(m.observed_normal[1])];
            vec![(row(0) * nrm[0] + row(1) * nrm[1], e[0] * nrm[0] + e[1] * nrm[1])]
        } else {
            vec![(row(0), e[0]), (row(1), e[1])]
        };
        let norm = rows.iter().map(|(_, r)| r * r).sum::<f64>().sqrt();
        let huber = if norm <= params.huber_px { 1.0 } else { params.huber_px / norm };
        for (d, res) in rows {
            let rot = p.coords.cross(&d);
            let jacobian = Vector6::new(d.x, d.y, d.z, rot.x, rot.y, rot.z);
            let info_weight = huber / (EDGE_SIGMA_PX * EDGE_SIGMA_PX);
            n.add(&jacobian, res, huber * scale, info_weight);
            n.rows.push(EdgeRow { observed_px: m.observed, jacobian, info_weight });
        }
    }
    n
}

/// The observed depth pixels (every `stride`-th, depth > 0.01 m) back-projected into the
/// camera frame.
fn observed_points(k: &crate::raster::camera::Intrinsics, depth_m: &[f32], stride: usize) -> Vec<Vector3<f64>> {
    let (w, h) = (k.width, k.height);
    let mut points = Vec::new();
    for y in (0..h).step_by(stride.max(1)) {
        for x in (0..w).step_by(stride.max(1)) {
            let d = f64::from(depth_m[y * w + x]);
            if d > f64::from(MIN_VALID_DEPTH_M) {
                points.push(Vector3::new((x as f64 + 0.5 - k.cx) / k.fx * d, (y as f64 + 0.5 - k.cy) / k.fy * d, d));
            }
        }
    }
    points
}

fn depth_normal(
    view0: &View,
    camera_from_world: &Pose,
    surface: &mut Surface,
    observed: &[Vector3<f64>],
    params: &TrackingParams,
) -> Normal {
    let k = &view0.intrinsics;
    let (w, h) = (k.width, k.height);
    // Current camera → camera at T₀.
    let c0_from_c = view0.camera_from_world * camera_from_world.inverse();
    let c_from_c0 = c0_from_c.inverse();
    let mut samples = Vec::new();
    for q in observed {
        let q0 = c0_from_c * Point3::from(*q);
        if q0.z < NEAR_M {
            continue;
        }
        let u = (k.fx * q0.x / q0.z + k.cx).floor();
        let v = (k.fy * q0.y / q0.z + k.cy).floor();
        if u < 0.0 || v < 0.0 || u >= w as f64 || v >= h as f64 {
            continue;
        }
        let Some(SurfacePoint { point_in_camera: s0, normal_in_camera: n0 }) = surface.at(u as usize, v as usize) else { continue };
        let s = (c_from_c0 * Point3::from(s0)).coords;
        let nc = c_from_c0.rotation * n0;
        let r = nc.dot(&(s - q));
        if r.abs() > params.depth_gate_m {
            continue;
        }
        let rot = q.cross(&nc);
        samples.push((Vector6::new(nc.x, nc.y, nc.z, rot.x, rot.y, rot.z), r));
    }
    let mut n = Normal::default();
    let scale = params.lambda_geo / samples.len().max(1) as f64;
    for (j, r) in samples {
        // IRLS for L1: weight 1/|r| (floored at 1 mm).
        n.add(&j, r, scale / r.abs().max(1e-3), 1.0 / (DEPTH_SIGMA_M * DEPTH_SIGMA_M));
    }
    n
}

/// GE-KLT + depth tracking of `frame` against `map`, from `initial`.
pub fn track(
    map: &GaussianMap<f32>,
    renderer: &MapRenderer,
    view: &View,
    frame: &TrackingFrame,
    initial: &Pose,
    params: &TrackingParams,
    ge: &GeKltParams,
) -> Result<TrackResult> {
    let mut pose = *initial;
    let mut result = TrackResult {
        camera_from_world: pose,
        inliers: 0,
        stats: MatchStats::default(),
        ge_klt_loss: 0.0,
        depth_residuals: 0,
        lost: true,
        sigma: PoseSigma::UNDETERMINED,
        evidence: TrackEvidence::default(),
        timing: TrackTiming::default(),
    };
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    let refine = GeKltParams { klt: KltParams { max_level: params.refine_max_level.min(ge.klt.max_level), ..ge.klt }, ..*ge };
    for round in 0..params.outer_iterations.max(1) {
        let ge = if round == 0 { ge } else { &refine };
        let round_start = pose;
        let view0 = View { camera_from_world: pose, ..*view };
        let t = Instant::now();
        let render = renderer.render(map, &view0)?;
        result.timing.render_ms += ms(t);
        let t = Instant::now();
        let mut rendered = EdgeImage::with_lowering(render_to_u8(&render), ge, frame.edges.lowering);
        // Edges where the map ends (rendered content against empty space) are not scene edges.
        rendered.edges.retain(|&[x, y]| opaque_around(&render, x, y, params.min_opacity));
        result.timing.features_ms += ms(t);
        let t = Instant::now();
        let (matches, stats) = match_edges(&rendered, &frame.edges, &frame.nearest, ge);
        result.timing.matching_ms += ms(t);
        let t = Instant::now();
        let points = edge_points_in_world(&view0, &render, &matches, params.min_opacity);
        let mut surf = Surface::new(&view0, &render, params.min_opacity);
        result.inliers = matches.len();
        result.stats = stats;
        result.ge_klt_loss = ge_klt_loss(&matches);
        // Gauss–Newton with a trust region: longer steps than `max_step_m` / `max_step_deg` are shortened.
        let (mut count, mut info) = (0, Matrix6::zeros());
        for _ in 0..params.gauss_newton_iterations {
            let current = View { camera_from_world: pose, ..*view };
            let edges = edge_normal(&current, &points, &matches, params);
            let depth = depth_normal(&view0, &pose, &mut surf, &frame.depth_points_in_camera, params);
            count = depth.count;
            info = edges.info + depth.info;
            result.evidence = TrackEvidence { edge_rows: edges.rows };
            let h = edges.h + depth.h + Matrix6::identity() * 1e-9;
            let g = edges.g + depth.g;
            let Some(mut delta) = h.cholesky().map(|c| -c.solve(&g)) else { break };
            let (t, r) = (delta.fixed_rows::<3>(0).norm(), delta.fixed_rows::<3>(3).norm());
            let shrink = (params.max_step_m / t.max(1e-12)).min(params.max_step_deg.to_radians() / r.max(1e-12)).min(1.0);
            delta *= shrink;
            let d: [f64; 6] = std::array::from_fn(|i| delta[i]);
            pose = se3::perturb_left(&pose, &d);
            if delta.norm() < params.convergence {
                break;
            }
        }
        result.depth_residuals = count;
        // The σ of the last step's residuals, computed once per round rather than per step.
        result.sigma = pose_sigma(&info);
        result.timing.solve_ms += ms(t);
        let moved = pose * round_start.inverse();
        if moved.translation.vector.norm() < params.round_convergence_m
            && moved.rotation.angle().to_degrees() < params.round_convergence_deg
        {
            break;
        }
    }
    result.camera_from_world = pose;
    result.lost = result.inliers < params.min_inliers;
    Ok(result)
}
