//! The wgpu rasterizer against the CPU one (f32) on the random scenes of the rasterizer tests,
//! degenerate Gaussians included: images, every parameter gradient and the pose gradient.
//!
//! These need a Vulkan adapter; `tests/run.sh` installs the software one (lavapipe), so CI runs
//! them for real. Without an adapter they fail, unless `ISOTHERM_SKIP_GPU_TESTS=1` says to skip
//! (printed, never silent).

mod common;

use common::{scene, view, Rng};
use isotherm_slam::raster::{CpuRasterizer, PixelGrads, Rasterizer, WgpuRasterizer};
use isotherm_slam::{Gaussian, GaussianMap, View};

fn gpu() -> Option<WgpuRasterizer> {
    match WgpuRasterizer::shared() {
        Ok(r) => {
            eprintln!("GPU tests on {}", r.adapter());
            Some(r)
        }
        Err(e) if std::env::var("ISOTHERM_SKIP_GPU_TESTS").as_deref() == Ok("1") => {
            eprintln!("SKIPPED (ISOTHERM_SKIP_GPU_TESTS=1): {e}");
            None
        }
        Err(e) => panic!("{e} (set ISOTHERM_SKIP_GPU_TESTS=1 to skip the GPU tests deliberately)"),
    }
}

/// The degenerate cases of the CPU tests: a splat across tile corners, a needle (one axis
/// 1e-7 m), one behind the camera, one exactly at the near plane, a zero quaternion.
fn with_degenerates(mut map: GaussianMap<f64>) -> GaussianMap<f64> {
    let g = |mean: [f64; 3], log_scale: [f64; 3], rotation: [f64; 4], opacity_logit: f64, intensity: f64| Gaussian {
        mean,
        log_scale,
        rotation,
        opacity_logit,
        intensity,
    };
    map.push(g([0.0, 0.0, 1.0], [-1.0, -1.2, -1.1], [1.0, 0.0, 0.0, 0.0], 1.0, 0.7));
    map.push(g([0.1, 0.05, 1.5], [-16.0, -2.0, -2.5], [0.9, 0.1, 0.3, 0.0], 2.0, 0.4));
    map.push(g([0.0, 0.0, -0.5], [0.0; 3], [1.0, 0.0, 0.0, 0.0], 3.0, 1.0));
    map.push(g([0.0, 0.0, 0.0], [-3.0; 3], [0.0, 0.0, 0.0, 0.0], 0.5, 0.5));
    map.push(g([2.5, -1.8, 1.2], [-1.5, -1.0, -2.0], [0.3, -0.5, 0.2, 0.8], 1.5, 0.9));
    map
}

/// Largest |a − b| relative to the largest |b| (the scale of the quantity).
fn relative_error(a: &[f32], b: &[f32]) -> f64 {
    let scale = b.iter().fold(0.0_f64, |m, &x| m.max(f64::from(x).abs())).max(1e-30);
    a.iter().zip(b).map(|(&x, &y)| (f64::from(x) - f64::from(y)).abs()).fold(0.0, f64::max) / scale
}

fn flatten(m: &GaussianMap<f32>) -> [Vec<f32>; 5] {
    [
        m.means.iter().flatten().copied().collect(),
        m.log_scales.iter().flatten().copied().collect(),
        m.rotations.iter().flatten().copied().collect(),
        m.opacity_logits.clone(),
        m.intensities.clone(),
    ]
}

struct Case {
    map: GaussianMap<f32>,
    view: View,
    weights: [Vec<f32>; 3],
}

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    for (seed, (w, h), n, scales, opacities) in [
        (1u64, (64, 48), 60, (-3.5, -1.0), (0.05, 0.99)),
        (2, (50, 37), 120, (-3.5, -1.0), (0.05, 0.99)),
        (3, (33, 70), 40, (-3.5, -1.0), (0.05, 0.99)),
        (31, (70, 45), 80, (-3.0, -1.3), (0.2, 0.9)),
        (32, (33, 17), 30, (-3.0, -1.3), (0.2, 0.9)),
        (40, (160, 128), 2000, (-4.5, -2.0), (0.1, 0.99)),
    ] {
        let mut rng = Rng(seed);
        let map = with_degenerates(scene(&mut rng, n, scales, opacities)).cast::<f32>();
        let mut weights = || (0..w * h).map(|_| rng.uniform(-1.0, 1.0) as f32).collect::<Vec<f32>>();
        let weights = [weights(), weights(), weights()];
        out.push(Case { map, view: view(w, h), weights });
    }
    out
}

const TOLERANCE: f64 = 1e-4;

#[test]
fn gpu_forward_equals_cpu() {
    let Some(gpu) = gpu() else { return };
    for (k, c) in cases().iter().enumerate() {
        let cpu = CpuRasterizer.render(&c.map, &c.view);
        let g = gpu.render_f32(&c.map, &c.view).unwrap();
        for (name, a, b) in
            [("intensity", &g.intensity, &cpu.intensity), ("depth", &g.depth, &cpu.depth), ("opacity", &g.opacity, &cpu.opacity)]
        {
            let e = relative_error(a, b);
            eprintln!("case {k} {name}: relative error {e:.2e}");
            assert!(e <= TOLERANCE, "case {k} {name}: GPU differs from CPU by {e:.2e} relative");
        }
        assert_eq!(g.state.visible, cpu.state.visible, "case {k}: visible Gaussians");
        assert_eq!(g.state.entries(), cpu.state.entries(), "case {k}: tile entries");
        assert_eq!(g.touched(), cpu.touched(), "case {k}: touched Gaussians");
        assert!(!cpu.touched().is_empty());
    }
}

#[test]
fn batched_views_equal_single_renders() {
    let Some(gpu) = gpu() else { return };
    let c = &cases()[3];
    let mut views = vec![c.view; 3];
    for (k, v) in views.iter_mut().enumerate() {
        let shift = nalgebra::Translation3::new(0.01 * k as f64, -0.005 * k as f64, 0.0);
        v.camera_from_world = nalgebra::Isometry3::from_parts(shift, Default::default()) * v.camera_from_world;
    }
    let batch = gpu.render_views_f32(&c.map, &views).unwrap();
    for (v, b) in views.iter().zip(&batch) {
        let single = gpu.render_f32(&c.map, v).unwrap();
        assert_eq!(single.intensity, b.intensity);
        assert_eq!(single.depth, b.depth);
        let grads = PixelGrads { intensity: &c.weights[0], depth: &[], opacity: &[] };
        assert_eq!(gpu.backward(&c.map, v, &single, &grads).unwrap(), gpu.backward(&c.map, v, b, &grads).unwrap());
    }
    assert_ne!(batch[0].intensity, batch[2].intensity, "the views differ");
}

#[test]
fn gpu_gradients_equal_cpu() {
    let Some(gpu) = gpu() else { return };
    for (k, c) in cases().iter().enumerate() {
        let grads = PixelGrads { intensity: &c.weights[0], depth: &c.weights[1], opacity: &c.weights[2] };
        let cpu_r = CpuRasterizer.render(&c.map, &c.view);
        let cpu = CpuRasterizer.backward(&c.map, &c.view, &cpu_r, &grads).unwrap();
        let gpu_r = gpu.render_f32(&c.map, &c.view).unwrap();
        let g = gpu.backward(&c.map, &c.view, &gpu_r, &grads).unwrap();
        for (name, a, b) in ["mean", "log_scale", "rotation", "opacity_logit", "intensity"]
            .iter()
            .zip(flatten(&g.map))
            .zip(flatten(&cpu.map))
            .map(|((n, a), b)| (n, a, b))
        {
            let e = relative_error(&a, &b);
            eprintln!("case {k} ∂{name}: relative error {e:.2e}");
            assert!(e <= TOLERANCE, "case {k} ∂{name}: GPU differs from CPU by {e:.2e} relative");
        }
        let scale = cpu.pose.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let e = g.pose.iter().zip(&cpu.pose).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / scale;
        eprintln!("case {k} ∂pose: relative error {e:.2e} ({:?} vs {:?})", g.pose, cpu.pose);
        assert!(e <= TOLERANCE, "case {k} ∂pose: GPU differs from CPU by {e:.2e} relative");
    }
}

#[test]
fn gpu_renders_are_deterministic_and_buffers_are_reused() {
    let Some(gpu) = gpu() else { return };
    let c = &cases()[5];
    let grads = PixelGrads { intensity: &c.weights[0], depth: &[], opacity: &[] };
    let first = gpu.render_f32(&c.map, &c.view).unwrap();
    let g1 = gpu.backward(&c.map, &c.view, &first, &grads).unwrap();
    drop(first);
    // A small map after a large one reuses the grown buffers; then the large one again.
    let small = cases()[4].map.clone();
    let _ = gpu.render_f32(&small, &cases()[4].view).unwrap();
    let again = gpu.render_f32(&c.map, &c.view).unwrap();
    let g2 = gpu.backward(&c.map, &c.view, &again, &grads).unwrap();
    assert_eq!(g1, g2, "same map and view, same gradient bits");
}

#[test]
fn an_empty_map_and_f64_are_handled() {
    let Some(gpu) = gpu() else { return };
    let v = view(40, 30);
    let r = gpu.render_f32(&GaussianMap::new(), &v).unwrap();
    assert!(r.intensity.iter().all(|&x| x == 0.0) && r.opacity.iter().all(|&x| x == 0.0));
    let g = gpu.backward(&GaussianMap::new(), &v, &r, &PixelGrads::default()).unwrap();
    assert_eq!(g.pose, [0.0; 6]);
    let err = Rasterizer::<f64>::render(&gpu, &GaussianMap::new(), &v).unwrap_err().to_string();
    assert!(err.contains("f32"), "{err}");
}
