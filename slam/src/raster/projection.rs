//! EWA splatting of 3D Gaussians (Zwicker et al. 2002; Kerbl et al. 2023, Eqs. 5–6), as gsplat
//! does it, with the analytic backward pass including the camera pose.
//!
//! Forward, per Gaussian with mean p, rotation R_g (normalised quaternion), scales s = exp(log_s):
//!   Σ₃ = M Mᵀ, M = R_g diag(s);  p_c = W p + t  (W, t: camera_from_world);
//!   culled when z < 0.01 m (near plane);
//!   J = [[fx/z, 0, −fx·t_x/z²], [0, fy/z, −fy·t_y/z²]] with t_x = z·clamp(x/z) to 1.3× the
//!   field of view (gsplat's guard against huge Jacobians off-screen);
//!   Σ₂ = J W Σ₃ Wᵀ Jᵀ + 0.3·I (the 0.3 px² dilation), conic Q = Σ₂⁻¹;
//!   μ = (fx·x/z + cx, fy·y/z + cy).
//!   Opacity-aware extent: α = o·exp(−½dᵀQd) ≥ 1/255 only where dᵀQd ≤ 2 ln(255·o), an ellipse
//!   whose bounding box has half-widths √(2 ln(255 o)·Σ₂ₓₓ), √(2 ln(255 o)·Σ₂ᵧᵧ). Tiles outside
//!   it can never see the Gaussian, so the tiled renderer equals the brute-force one exactly.
//!
//! Backward: the chain rule through each step above; the pose gradient is with respect to a
//! left perturbation camera_from_world ← exp(δ)·camera_from_world, δ = (ρ, θ) (MonoGS):
//!   ∂p_c/∂ρ = I, ∂p_c/∂θ = −\[p_c\]×, and W ← exp(\[θ\]×) W in the Jacobian term.

use crate::raster::camera::{View, NEAR_M};
use crate::raster::gaussians::{sigmoid, GaussianMap};
use crate::real::Real;

/// A projected Gaussian (what the rasterizer needs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Splat<R: Real> {
    /// Centre in pixels.
    pub mean2d: [R; 2],
    /// Conic (a, b, c): dᵀQd = a·dx² + 2b·dx·dy + c·dy².
    pub conic: [R; 3],
    /// Camera-frame z of the mean, m.
    pub depth: R,
    /// Opacity o = sigmoid(logit).
    pub opacity: R,
    /// Intensity.
    pub intensity: R,
    /// Half-widths of the opacity-aware bounding box, px.
    pub extent: [R; 2],
    /// −ln(255·o): below this exponent α < 1/255, so the pixel is skipped without an exp.
    pub power_min: R,
}

/// Camera quantities in the rasterizer's precision.
#[derive(Debug, Clone, Copy)]
pub struct CameraParams<R: Real> {
    /// Rotation camera_from_world, row-major.
    pub w: [[R; 3]; 3],
    /// Translation camera_from_world.
    pub t: [R; 3],
    /// fx, fy, cx, cy.
    pub f: [R; 4],
    /// Clamp limits of x/z: (negative, positive); of y/z likewise.
    pub lim_x: [R; 2],
    /// See `lim_x`.
    pub lim_y: [R; 2],
    /// Image size.
    pub size: [usize; 2],
}

impl<R: Real> CameraParams<R> {
    /// From a view.
    pub fn new(view: &View) -> Self {
        let k = &view.intrinsics;
        let r = view.camera_from_world.rotation.to_rotation_matrix();
        let m = r.matrix();
        let tv = view.camera_from_world.translation.vector;
        let tan_x = 0.5 * k.width as f64 / k.fx;
        let tan_y = 0.5 * k.height as f64 / k.fy;
        Self {
            w: std::array::from_fn(|i| std::array::from_fn(|j| R::of(m[(i, j)]))),
            t: [R::of(tv.x), R::of(tv.y), R::of(tv.z)],
            f: [R::of(k.fx), R::of(k.fy), R::of(k.cx), R::of(k.cy)],
            lim_x: [R::of(k.cx / k.fx + 0.3 * tan_x), R::of((k.width as f64 - k.cx) / k.fx + 0.3 * tan_x)],
            lim_y: [R::of(k.cy / k.fy + 0.3 * tan_y), R::of((k.height as f64 - k.cy) / k.fy + 0.3 * tan_y)],
            size: [k.width, k.height],
        }
    }
}

type M3<R> = [[R; 3]; 3];

fn rotation<R: Real>(q: [R; 4]) -> (M3<R>, [R; 4], R) {
    let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let n = if norm > R::zero() { norm } else { R::one() };
    let [w, x, y, z] = if norm > R::zero() { q.map(|v| v / n) } else { [R::one(), R::zero(), R::zero(), R::zero()] };
    let two = R::of(2.0);
    let r = [
        [R::one() - two * (y * y + z * z), two * (x * y - w * z), two * (x * z + w * y)],
        [two * (x * y + w * z), R::one() - two * (x * x + z * z), two * (y * z - w * x)],
        [two * (x * z - w * y), two * (y * z + w * x), R::one() - two * (x * x + y * y)],
    ];
    (r, [w, x, y, z], n)
}

/// Intermediate values of one projection, shared by forward and backward.
struct Geometry<R: Real> {
    p_c: [R; 3],
    rg: M3<R>,
    q_unit: [R; 4],
    q_norm: R,
    s: [R; 3],
    sigma3: M3<R>,
    t2: [[R; 3]; 2],
    tx: R,
    ty: R,
    clamped: [i8; 2],
    sigma2: [R; 3],
}

fn geometry<R: Real>(map: &GaussianMap<R>, i: usize, cam: &CameraParams<R>) -> Option<Geometry<R>> {
    let p = map.means[i];
    let w = &cam.w;
    let p_c: [R; 3] = std::array::from_fn(|r| w[r][0] * p[0] + w[r][1] * p[1] + w[r][2] * p[2] + cam.t[r]);
    let z = p_c[2];
    if !(z >= R::of(NEAR_M)) {
        return None;
    }
    let (rg, q_unit, q_norm) = rotation(map.rotations[i]);
    let s = map.log_scales[i].map(|v| v.exp());
    let m: M3<R> = std::array::from_fn(|r| std::array::from_fn(|c| rg[r][c] * s[c]));
    let sigma3: M3<R> = std::array::from_fn(|r| std::array::from_fn(|c| m[r][0] * m[c][0] + m[r][1] * m[c][1] + m[r][2] * m[c][2]));
    let [fx, fy, _, _] = cam.f;
    let clamp = |v: R, lim: [R; 2]| -> (R, i8) {
        if v < -lim[0] {
            (-lim[0], -1)
        } else if v > lim[1] {
            (lim[1], 1)
        } else {
            (v, 0)
        }
    };
    let (ux, cx_flag) = clamp(p_c[0] / z, cam.lim_x);
    let (uy, cy_flag) = clamp(p_c[1] / z, cam.lim_y);
    let (tx, ty) = (ux * z, uy * z);
    let j = [[fx / z, R::zero(), -fx * tx / (z * z)], [R::zero(), fy / z, -fy * ty / (z * z)]];
    let t2: [[R; 3]; 2] = std::array::from_fn(|r| std::array::from_fn(|c| j[r][0] * w[0][c] + j[r][1] * w[1][c] + j[r][2] * w[2][c]));
    let ts = |r: usize, c: usize| -> R {
        let mut acc = R::zero();
        for a in 0..3 {
            for b in 0..3 {
                acc += t2[r][a] * sigma3[a][b] * t2[c][b];
            }
        }
        acc
    };
    let dilation = R::of(0.3);
    let sigma2 = [ts(0, 0) + dilation, ts(0, 1), ts(1, 1) + dilation];
    Some(Geometry { p_c, rg, q_unit, q_norm, s, sigma3, t2, tx, ty, clamped: [cx_flag, cy_flag], sigma2 })
}

/// Projects Gaussian `i`; `None` when culled (behind the near plane, invisible opacity,
/// degenerate or non-finite covariance, or entirely outside the image).
pub fn project<R: Real>(map: &GaussianMap<R>, i: usize, cam: &CameraParams<R>) -> Option<Splat<R>> {
    let g = geometry(map, i, cam)?;
    let opacity = sigmoid(map.opacity_logits[i]);
    let k = R::of(2.0) * (R::of(255.0) * opacity).ln();
    if !(k > R::zero()) {
        return None;
    }
    let [a, b, c] = g.sigma2;
    let det = a * c - b * b;
    if !(det > R::zero()) || !det.is_finite() {
        return None;
    }
    let conic = [c / det, -b / det, a / det];
    let [fx, fy, cx, cy] = cam.f;
    let z = g.p_c[2];
    let mean2d = [fx * g.p_c[0] / z + cx, fy * g.p_c[1] / z + cy];
    // Inflated a little so that rounding never puts a visible pixel outside the box.
    let margin = R::of(1.0 + 1e-4);
    let extent = [(k * a).sqrt() * margin + R::of(1e-3), (k * c).sqrt() * margin + R::of(1e-3)];
    let (w, h) = (R::of(cam.size[0] as f64), R::of(cam.size[1] as f64));
    let finite = mean2d.iter().chain(&conic).chain(&extent).all(|v| v.is_finite());
    if !finite
        || mean2d[0] + extent[0] < R::zero()
        || mean2d[0] - extent[0] > w
        || mean2d[1] + extent[1] < R::zero()
        || mean2d[1] - extent[1] > h
    {
        return None;
    }
    Some(Splat { mean2d, conic, depth: z, opacity, intensity: map.intensities[i], extent, power_min: -(R::of(0.5) * k) })
}

/// Gradients of the loss with respect to one splat's outputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SplatGrad<R: Real> {
    /// ∂L/∂μ.
    pub mean2d: [R; 2],
    /// ∂L/∂(a, b, c) of the conic.
    pub conic: [R; 3],
    /// ∂L/∂z (from the depth image).
    pub depth: R,
    /// ∂L/∂o.
    pub opacity: R,
    /// ∂L/∂intensity.
    pub intensity: R,
}

/// Gradients of one Gaussian's parameters plus its share of the pose gradient.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GaussianGrad<R: Real> {
    /// ∂L/∂mean.
    pub mean: [R; 3],
    /// ∂L/∂log_scale.
    pub log_scale: [R; 3],
    /// ∂L/∂rotation (raw quaternion, w x y z).
    pub rotation: [R; 4],
    /// ∂L/∂opacity_logit.
    pub opacity_logit: R,
    /// ∂L/∂intensity.
    pub intensity: R,
    /// ∂L/∂ρ, ∂L/∂θ of the left pose perturbation (this Gaussian's share).
    pub pose: [R; 6],
}

/// Backward of [`project`] for Gaussian `i`.
pub fn project_backward<R: Real>(map: &GaussianMap<R>, i: usize, cam: &CameraParams<R>, grad: &SplatGrad<R>) -> GaussianGrad<R> {
    let Some(g) = geometry(map, i, cam) else { return GaussianGrad::default() };
    let zero = R::zero();
    let two = R::of(2.0);
    let [fx, fy, _, _] = cam.f;
    let [x, y, z] = g.p_c;
    // Conic → Σ₂: G_Σ = −Q G_Q Q with G_Q = [[ga, gb/2], [gb/2, gc]].
    let [a, b, c] = g.sigma2;
    let det = a * c - b * b;
    let q = [[c / det, -b / det], [-b / det, a / det]];
    let half = R::of(0.5);
    let gq = [[grad.conic[0], grad.conic[1] * half], [grad.conic[1] * half, grad.conic[2]]];
    let mut qg = [[zero; 2]; 2];
    let mut gs = [[zero; 2]; 2];
    for r in 0..2 {
        for col in 0..2 {
            qg[r][col] = q[r][0] * gq[0][col] + q[r][1] * gq[1][col];
        }
    }
    for r in 0..2 {
        for col in 0..2 {
            gs[r][col] = -(qg[r][0] * q[0][col] + qg[r][1] * q[1][col]);
        }
    }
    // Σ₂ = T Σ₃ Tᵀ: G_Σ₃ = Tᵀ G_Σ T, G_T = 2 G_Σ T Σ₃.
    let t2 = &g.t2;
    let mut g_sigma3 = [[zero; 3]; 3];
    for r in 0..3 {
        for col in 0..3 {
            let mut acc = zero;
            for u in 0..2 {
                for v in 0..2 {
                    acc += t2[u][r] * gs[u][v] * t2[v][col];
                }
            }
            g_sigma3[r][col] = acc;
        }
    }
    let mut ts3 = [[zero; 3]; 2];
    for r in 0..2 {
        for col in 0..3 {
            ts3[r][col] = t2[r][0] * g.sigma3[0][col] + t2[r][1] * g.sigma3[1][col] + t2[r][2] * g.sigma3[2][col];
        }
    }
    let mut g_t = [[zero; 3]; 2];
    for r in 0..2 {
        for col in 0..3 {
            g_t[r][col] = two * (gs[r][0] * ts3[0][col] + gs[r][1] * ts3[1][col]);
        }
    }
    // T = J W: G_J = G_T Wᵀ, G_W = Jᵀ G_T.
    let w = &cam.w;
    let g_j: [[R; 3]; 2] =
        std::array::from_fn(|r| std::array::from_fn(|col| g_t[r][0] * w[col][0] + g_t[r][1] * w[col][1] + g_t[r][2] * w[col][2]));
    let j = [[fx / z, zero, -fx * g.tx / (z * z)], [zero, fy / z, -fy * g.ty / (z * z)]];
    let g_w: M3<R> = std::array::from_fn(|r| std::array::from_fn(|col| j[0][r] * g_t[0][col] + j[1][r] * g_t[1][col]));
    // J and μ and depth → p_c.
    let z2 = z * z;
    let z3 = z2 * z;
    let mut g_pc = [zero, zero, grad.depth];
    g_pc[2] += g_j[0][0] * (-fx / z2) + g_j[0][2] * (two * fx * g.tx / z3) + g_j[1][1] * (-fy / z2) + g_j[1][2] * (two * fy * g.ty / z3);
    let g_tx = g_j[0][2] * (-fx / z2);
    let g_ty = g_j[1][2] * (-fy / z2);
    match g.clamped[0] {
        0 => g_pc[0] += g_tx,
        -1 => g_pc[2] += g_tx * (-cam.lim_x[0]),
        _ => g_pc[2] += g_tx * cam.lim_x[1],
    }
    match g.clamped[1] {
        0 => g_pc[1] += g_ty,
        -1 => g_pc[2] += g_ty * (-cam.lim_y[0]),
        _ => g_pc[2] += g_ty * cam.lim_y[1],
    }
    g_pc[0] += grad.mean2d[0] * fx / z;
    g_pc[2] += grad.mean2d[0] * (-fx * x / z2);
    g_pc[1] += grad.mean2d[1] * fy / z;
    g_pc[2] += grad.mean2d[1] * (-fy * y / z2);
    let mean: [R; 3] = std::array::from_fn(|col| w[0][col] * g_pc[0] + w[1][col] * g_pc[1] + w[2][col] * g_pc[2]);
    // Pose: ρ: g_pc; θ: p_c × g_pc + the W term, P = W G_Wᵀ, (P₁₂ − P₂₁, P₂₀ − P₀₂, P₀₁ − P₁₀).
    let p: M3<R> =
        std::array::from_fn(|r| std::array::from_fn(|col| w[r][0] * g_w[col][0] + w[r][1] * g_w[col][1] + w[r][2] * g_w[col][2]));
    let pose = [
        g_pc[0],
        g_pc[1],
        g_pc[2],
        y * g_pc[2] - z * g_pc[1] + p[1][2] - p[2][1],
        z * g_pc[0] - x * g_pc[2] + p[2][0] - p[0][2],
        x * g_pc[1] - y * g_pc[0] + p[0][1] - p[1][0],
    ];
    // Σ₃ = M Mᵀ, M = R_g S: G_M = 2 G_Σ₃ M.
    let m: M3<R> = std::array::from_fn(|r| std::array::from_fn(|col| g.rg[r][col] * g.s[col]));
    let g_m: M3<R> = std::array::from_fn(|r| {
        std::array::from_fn(|col| two * (g_sigma3[r][0] * m[0][col] + g_sigma3[r][1] * m[1][col] + g_sigma3[r][2] * m[2][col]))
    });
    let log_scale: [R; 3] =
        std::array::from_fn(|col| (g.rg[0][col] * g_m[0][col] + g.rg[1][col] * g_m[1][col] + g.rg[2][col] * g_m[2][col]) * g.s[col]);
    let g_rg: M3<R> = std::array::from_fn(|r| std::array::from_fn(|col| g_m[r][col] * g.s[col]));
    let rotation = quaternion_backward(&g_rg, g.q_unit, g.q_norm);
    let o = sigmoid(map.opacity_logits[i]);
    GaussianGrad { mean, log_scale, rotation, opacity_logit: grad.opacity * o * (R::one() - o), intensity: grad.intensity, pose }
}

/// ∂L/∂q_raw from ∂L/∂R for R(q/|q|).
fn quaternion_backward<R: Real>(g: &M3<R>, q: [R; 4], norm: R) -> [R; 4] {
    let [w, x, y, z] = q;
    let two = R::of(2.0);
    let four = R::of(4.0);
    let zero = R::zero();
    let dw = [[zero, -two * z, two * y], [two * z, zero, -two * x], [-two * y, two * x, zero]];
    let dx = [[zero, two * y, two * z], [two * y, -four * x, -two * w], [two * z, two * w, -four * x]];
    let dy = [[-four * y, two * x, two * w], [two * x, zero, two * z], [-two * w, two * z, -four * y]];
    let dz = [[-four * z, -two * w, two * x], [two * w, -four * z, two * y], [two * x, two * y, zero]];
    let dot = |d: &M3<R>| -> R {
        let mut acc = zero;
        for r in 0..3 {
            for c in 0..3 {
                acc += g[r][c] * d[r][c];
            }
        }
        acc
    };
    let gu = [dot(&dw), dot(&dx), dot(&dy), dot(&dz)];
    let proj = gu[0] * w + gu[1] * x + gu[2] * y + gu[3] * z;
    [(gu[0] - proj * w) / norm, (gu[1] - proj * x) / norm, (gu[2] - proj * y) / norm, (gu[3] - proj * z) / norm]
}
