//! `isotherm bench-rasterizer`: forward and forward + backward times of a rasterizer backend
//! (CPU or wgpu) on a map written by `isotherm slam` and view (`--map`), or on two synthetic maps — a SLAM-like room ([`surface_map`]) and a dense volume of large,
//! overlapping splats ([`volume_map`], the stress case) — median of several runs, each at 1 thread (the baseline) and at
//! all cores in the same run; the microbolometer-aware render (`--microbolometer`, L rasters
//! combined by per-pixel weights, [`microbolometer()`]); and `isotherm map-info`.

use crate::bench::median;
use isotherm_sequence::Pose;
use isotherm_slam::microbolometer::{self, FrameInput, MicrobolometerParams, PixelWeights, UndistortionMap};
use isotherm_slam::raster::{Backend, PixelGrads, Rasterizer};
use isotherm_slam::{Gaussian, GaussianMap, Intrinsics, View};
use nalgebra::{UnitQuaternion, Vector3};
use std::fmt::Write as _;
use std::time::Instant;

fn hash_stream(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A SLAM-like map of a 6 × 3 × 6 m room seen from its middle (camera at the origin looking
/// down +z): 80 % of the Gaussians are back-projected from random pixels onto the visible
/// walls, floor and ceiling — as depth-based initialisation does — as flat discs whose
/// in-plane σ is the point spacing (√(pixels / n) px at their depth) and whose thickness is a
/// tenth of it; 20 % lie on the surfaces behind the camera. Opacities 0.5–0.99.
pub fn surface_map(n: usize, intrinsics: &Intrinsics) -> GaussianMap<f32> {
    let mut u = hash_stream(0x0BAD_5EED);
    let spacing_px = ((intrinsics.width * intrinsics.height) as f64 / n as f64).sqrt();
    let mut map = GaussianMap::new();
    for i in 0..n {
        let behind = i % 5 == 4;
        let (px, py) = (u() * intrinsics.width as f64, u() * intrinsics.height as f64);
        let mut d = [(px - intrinsics.cx) / intrinsics.fx, (py - intrinsics.cy) / intrinsics.fy, 1.0];
        if behind {
            d = [d[0] * 2.0, d[1] * 2.0, -1.0];
        }
        let bounds = [3.0, 1.5, 3.0];
        let (mut t, mut axis) = (f64::INFINITY, 0);
        for k in 0..3 {
            if d[k] != 0.0 {
                let tk = bounds[k] / d[k].abs();
                if tk < t {
                    (t, axis) = (tk, k);
                }
            }
        }
        let p = [d[0] * t, d[1] * t, d[2] * t];
        let sigma = spacing_px * p[2].abs().max(0.3) / intrinsics.fx;
        // Rotate the disc's thin z axis onto the surface normal (a world axis).
        let rotation = match axis {
            0 => [std::f64::consts::FRAC_1_SQRT_2, 0.0, std::f64::consts::FRAC_1_SQRT_2, 0.0],
            1 => [std::f64::consts::FRAC_1_SQRT_2, std::f64::consts::FRAC_1_SQRT_2, 0.0, 0.0],
            _ => [1.0, 0.0, 0.0, 0.0],
        };
        let o = 0.5 + 0.49 * u();
        map.push(Gaussian {
            mean: p.map(|v| v as f32),
            log_scale: [sigma.ln() as f32, sigma.ln() as f32, (0.1 * sigma).ln() as f32],
            rotation: rotation.map(|v| v as f32),
            opacity_logit: (o / (1.0 - o)).ln() as f32,
            intensity: u() as f32,
        });
    }
    map
}

/// A synthetic map of `n` Gaussians filling a 60° frustum between 1 and 5 m: scales
/// log-uniform in 1–5 cm (anisotropic), opacities 0.3–0.95 (a deterministic hash sequence).
pub fn volume_map(n: usize) -> GaussianMap<f32> {
    let mut u = hash_stream(0x1234_5678_9ABC_DEF0);
    let mut map = GaussianMap::new();
    for _ in 0..n {
        let z = 1.0 + 4.0 * u();
        let half = 0.6 * z;
        let log_scale = [(0.01f64 * 5f64.powf(u())).ln(), (0.01f64 * 5f64.powf(u())).ln(), (0.01f64 * 5f64.powf(u())).ln()];
        let o = 0.3 + 0.65 * u();
        map.push(Gaussian {
            mean: [((2.0 * u() - 1.0) * half) as f32, ((2.0 * u() - 1.0) * half * 0.8) as f32, z as f32],
            log_scale: log_scale.map(|v| v as f32),
            rotation: [u() as f32 + 0.1, u() as f32 - 0.5, u() as f32 - 0.5, u() as f32 - 0.5],
            opacity_logit: (o / (1.0 - o)).ln() as f32,
            intensity: u() as f32,
        });
    }
    map
}

/// Median times of one map and view on one backend.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CaseTiming {
    /// The backend and, for the GPU, its adapter.
    pub backend: String,
    /// Forward, ms (median).
    pub forward_ms: f64,
    /// Forward + backward with the pose gradient, ms (median).
    pub forward_backward_ms: f64,
    /// Gaussians projected into the image.
    pub visible: usize,
    /// (splat, tile) pairs.
    pub entries: usize,
    /// Runs timed (after one warm-up).
    pub runs: usize,
}

/// Times `runs` forward and forward + backward passes (intensity and depth gradients, as
/// tracking uses them) after one warm-up run.
pub fn time_case(backend: Backend, map: &GaussianMap<f32>, view: &View, runs: usize) -> isotherm_slam::Result<CaseTiming> {
    let n = view.intrinsics.width * view.intrinsics.height;
    let grad: Vec<f32> = (0..n).map(|i| ((i % 7) as f32 - 3.0) / n as f32).collect();
    let (mut fwd, mut both) = (Vec::new(), Vec::new());
    let (mut visible, mut entries) = (0, 0);
    for _ in 0..runs + 1 {
        let start = Instant::now();
        let r = backend.render(map, view)?;
        let t_fwd = start.elapsed().as_secs_f64();
        backend.backward(map, view, &r, &PixelGrads { intensity: &grad, depth: &grad, opacity: &[] })?;
        let t_both = start.elapsed().as_secs_f64();
        fwd.push(t_fwd);
        both.push(t_both);
        visible = r.state.visible.len();
        entries = r.state.entries();
    }
    // The first run warms caches, allocators and (GPU) the buffer pool; it is not counted.
    Ok(CaseTiming {
        backend: backend.describe(),
        forward_ms: median(fwd[1..].to_vec()) * 1e3,
        forward_backward_ms: median(both[1..].to_vec()) * 1e3,
        visible,
        entries,
        runs,
    })
}

/// The benchmark table (Markdown) on the synthetic scenes: the CPU at 1 thread (the
/// baseline) and all cores, or the GPU once.
pub fn rasterizer(scenes: &[String], counts: &[usize], runs: usize, backend: Backend) -> isotherm_slam::Result<String> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut out = String::from(
        "| backend | scene | resolution | Gaussians | visible | tile entries | threads | forward ms | forward + backward ms | speed-up vs 1 thread |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let threads: &[usize] = if backend == Backend::Cpu { &[1, cores] } else { &[cores] };
    for scene in scenes.iter().map(String::as_str) {
        for (w, h) in [(320usize, 256usize), (640, 512)] {
            let view = View { intrinsics: Intrinsics::from_hfov(w, h, 60.0), camera_from_world: Pose::identity() };
            for &n in counts {
                let map = synthetic_map(scene, n, &view.intrinsics);
                let mut base = None;
                for &t in threads {
                    let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(t).build() else { continue };
                    let c = pool.install(|| time_case(backend, &map, &view, runs))?;
                    let (f, b) = (c.forward_ms, c.forward_backward_ms);
                    let speedup = base.map_or(1.0, |b0: f64| b0 / b);
                    base.get_or_insert(b);
                    let _ = writeln!(
                        out,
                        "| {} | {scene} | {w}×{h} | {n} | {} | {} | {t} | {f:.2} | {b:.2} | {speedup:.2} |",
                        c.backend, c.visible, c.entries
                    );
                }
            }
        }
    }
    Ok(out)
}

/// [`surface_map`] or [`volume_map`] by name.
pub fn synthetic_map(scene: &str, n: usize, intrinsics: &Intrinsics) -> GaussianMap<f32> {
    if scene == "surface" {
        surface_map(n, intrinsics)
    } else {
        volume_map(n)
    }
}

/// A view for `bench-rasterizer --map` and the gsplat comparison (`benches/gsplat_same_map.py`):
/// pinhole intrinsics and camera_from_world (4×4, row-major; it maps world points into the
/// camera, as gsplat's `viewmats`).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ViewFile {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Focal length x, px.
    pub fx: f64,
    /// Focal length y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
    /// camera_from_world, row-major.
    pub camera_from_world: [[f64; 4]; 4],
}

impl ViewFile {
    /// From a view.
    pub fn from_view(v: &View) -> Self {
        let m = v.camera_from_world.to_homogeneous();
        let k = &v.intrinsics;
        Self {
            width: k.width,
            height: k.height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            camera_from_world: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
        }
    }

    /// The view (the rotation re-orthonormalised).
    pub fn to_view(&self) -> View {
        let m = &self.camera_from_world;
        let r = nalgebra::Matrix3::from_fn(|i, j| m[i][j]);
        let rotation = UnitQuaternion::from_matrix(&r);
        let translation = nalgebra::Translation3::new(m[0][3], m[1][3], m[2][3]);
        View {
            intrinsics: Intrinsics { fx: self.fx, fy: self.fy, cx: self.cx, cy: self.cy, width: self.width, height: self.height },
            camera_from_world: Pose::from_parts(translation, rotation),
        }
    }
}

fn time_microbolometer(
    backend: Backend,
    map: &GaussianMap<f32>,
    weights: &PixelWeights,
    intrinsics: Intrinsics,
    poses: &[Pose],
    runs: usize,
) -> (f64, f64) {
    let n = weights.raw_width * weights.raw_height;
    let grad: Vec<f32> = (0..n).map(|i| ((i % 7) as f32 - 3.0) / n as f32).collect();
    let frame = FrameInput::<f32> { intrinsics, poses, timestamp_ns: 0, offsets: None };
    let (mut fwd, mut both) = (Vec::new(), Vec::new());
    for _ in 0..runs + 1 {
        let start = Instant::now();
        let Ok(r) = microbolometer::render(&backend, map, weights, &frame) else { return (f64::NAN, f64::NAN) };
        let t_fwd = start.elapsed().as_secs_f64();
        let _ = microbolometer::backward(&backend, map, weights, &frame, &r, &grad);
        fwd.push(t_fwd);
        both.push(start.elapsed().as_secs_f64());
    }
    // The first run warms caches and allocators; it is not counted.
    (median(fwd[1..].to_vec()) * 1e3, median(both[1..].to_vec()) * 1e3)
}

/// The microbolometer-aware render (Markdown table): L = 5 rasters over the 36 ms window of a
/// camera yawing at 2 rad/s in the [`surface_map`] room, τ 8 ms, 27.8 µs per row, `n`
/// Gaussians, at 160×128 and 320×256, 1 thread and all cores; the sharp single raster (L = 1)
/// for comparison.
pub fn microbolometer(n: usize, runs: usize, backend: Backend) -> String {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut out = String::from(
        "| resolution | Gaussians | rasters L | threads | forward ms | forward + backward ms | speed-up vs 1 thread |\n|---|---|---|---|---|---|---|\n",
    );
    for (w, h) in [(160usize, 128usize), (320, 256)] {
        let intrinsics = Intrinsics::from_hfov(w, h, 60.0);
        let map = surface_map(n, &intrinsics);
        for l in [5, 1] {
            let params = MicrobolometerParams { num_rasters: l, ..MicrobolometerParams::default() };
            let Ok(weights) = PixelWeights::new(&params, &UndistortionMap::identity(w, h)) else { continue };
            let poses: Vec<Pose> = weights
                .schedule
                .offsets_s
                .iter()
                .map(|&t| Pose::from_parts(Default::default(), UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -2.0 * t)))
                .collect();
            let mut base = None;
            for threads in [1, cores] {
                let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else { continue };
                let (f, b) = pool.install(|| time_microbolometer(backend, &map, &weights, intrinsics, &poses, runs));
                let speedup = base.map_or(1.0, |b0: f64| b0 / b);
                base.get_or_insert(b);
                let _ = writeln!(out, "| {w}×{h} | {n} | {l} | {threads} | {f:.2} | {b:.2} | {speedup:.2} |");
            }
        }
    }
    out
}

/// A one-paragraph summary of a map.
pub fn map_summary(map: &GaussianMap<f32>) -> String {
    let n = map.len();
    if n == 0 {
        return "0 Gaussians".into();
    }
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for m in &map.means {
        for k in 0..3 {
            lo[k] = lo[k].min(m[k]);
            hi[k] = hi[k].max(m[k]);
        }
    }
    let mean_opacity = (0..n).map(|i| f64::from(map.opacity(i))).sum::<f64>() / n as f64;
    let mean_scale = map.log_scales.iter().flatten().map(|&v| f64::from(v).exp()).sum::<f64>() / (3 * n) as f64;
    let (imin, imax) = map.intensities.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    format!(
        "{n} Gaussians; bounds [{:.3}, {:.3}, {:.3}] – [{:.3}, {:.3}, {:.3}] m; mean opacity {mean_opacity:.3}; mean scale {:.4} m; intensity {imin:.4} – {imax:.4}",
        lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], mean_scale
    )
}
