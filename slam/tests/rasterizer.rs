//! The rasterizer against its oracles: the brute-force renderer (forward) and central finite
//! differences in f64 (every parameter gradient and the six pose components).

mod common;

use common::{scene, view, Rng};
use isotherm_slam::raster::reference;
use isotherm_slam::raster::{CpuRasterizer, PixelGrads, Rasterizer};
use isotherm_slam::trajectory::se3;
use isotherm_slam::{Gaussian, GaussianMap, View};

/// Every backend runs the same tests; a GPU backend is added here.
fn backends() -> Vec<(&'static str, Box<dyn Rasterizer<f64>>)> {
    vec![("cpu", Box::new(CpuRasterizer))]
}

fn assert_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{what}[{i}]: tiled {x} vs reference {y}");
    }
}

#[test]
fn tiled_forward_equals_brute_force() {
    for (seed, (w, h), n) in [(1u64, (64, 48), 60), (2, (50, 37), 120), (3, (33, 70), 40)] {
        let mut rng = Rng(seed);
        let mut map = scene(&mut rng, n, (-3.5, -1.0), (0.05, 0.99));
        // Straddling tiles: large splats across tile corners; nearly degenerate: one axis ~1e-7 m.
        map.push(Gaussian {
            mean: [0.0, 0.0, 1.0],
            log_scale: [-1.0, -1.2, -1.1],
            rotation: [1.0, 0.0, 0.0, 0.0],
            opacity_logit: 1.0,
            intensity: 0.7,
        });
        map.push(Gaussian {
            mean: [0.1, 0.05, 1.5],
            log_scale: [-16.0, -2.0, -2.5],
            rotation: [0.9, 0.1, 0.3, 0.0],
            opacity_logit: 2.0,
            intensity: 0.4,
        });
        map.push(Gaussian {
            mean: [0.0, 0.0, -0.5],
            log_scale: [0.0; 3],
            rotation: [1.0, 0.0, 0.0, 0.0],
            opacity_logit: 3.0,
            intensity: 1.0,
        });
        let v = view(w, h);
        let brute = reference::render(&map, &v);
        for (name, backend) in backends() {
            let tiled = backend.render(&map, &v).unwrap();
            assert_close(&tiled.intensity, &brute.intensity, 1e-5, &format!("{name} intensity"));
            assert_close(&tiled.depth, &brute.depth, 1e-5, &format!("{name} depth"));
            assert_close(&tiled.opacity, &brute.opacity, 1e-5, &format!("{name} opacity"));
        }
        let covered = brute.blended.iter().filter(|b| !b.is_empty()).count();
        assert!(covered > w * h / 3, "the scene should cover the image ({covered} of {} pixels)", w * h);
        // f32 tiles against the f64 reference.
        let tiled32 = CpuRasterizer.render(&map.cast::<f32>(), &v);
        let widen = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<_>>();
        assert_close(&widen(&tiled32.intensity), &brute.intensity, 2e-3, "f32 intensity");
    }
}

/// L = Σ_p wC·C + wD·D + wA·A with fixed random weights.
struct Loss {
    wc: Vec<f64>,
    wd: Vec<f64>,
    wa: Vec<f64>,
}

impl Loss {
    fn new(rng: &mut Rng, n: usize) -> Self {
        let mut draw = || (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect::<Vec<_>>();
        Self { wc: draw(), wd: draw(), wa: draw() }
    }
    fn eval(&self, map: &GaussianMap<f64>, v: &View) -> (f64, Vec<Vec<u32>>) {
        let r = reference::render(map, v);
        let l = (0..self.wc.len()).map(|p| self.wc[p] * r.intensity[p] + self.wd[p] * r.depth[p] + self.wa[p] * r.opacity[p]).sum();
        (l, r.blended)
    }
}

/// Central difference; `None` when either step changes which pairs are blended (a discontinuity).
fn central(loss: &Loss, base: &[Vec<u32>], f: &dyn Fn(f64) -> (GaussianMap<f64>, View)) -> Option<f64> {
    let h = 1e-6;
    let (mp, vp) = f(h);
    let (mm, vm) = f(-h);
    let (lp, bp) = loss.eval(&mp, &vp);
    let (lm, bm) = loss.eval(&mm, &vm);
    (bp == base && bm == base).then_some((lp - lm) / (2.0 * h))
}

struct Check {
    checked: usize,
    skipped: usize,
}

fn compare(check: &mut Check, what: String, analytic: f64, fd: Option<f64>, floor: f64) {
    let Some(fd) = fd else {
        check.skipped += 1;
        return;
    };
    check.checked += 1;
    let denom = fd.abs().max(analytic.abs()).max(floor);
    assert!((analytic - fd).abs() <= 1e-3 * denom, "{what}: analytic {analytic}, finite difference {fd}");
}

#[test]
fn every_gradient_matches_central_differences() {
    for (name, backend) in backends() {
        eprintln!("backend {name}");
        gradients_match(backend.as_ref());
    }
}

fn gradients_match(backend: &dyn Rasterizer<f64>) {
    let mut total = Check { checked: 0, skipped: 0 };
    for (seed, (w, h), n) in [(11u64, (40, 30), 14), (12, (24, 36), 10), (13, (64, 16), 12)] {
        let mut rng = Rng(seed);
        let map = scene(&mut rng, n, (-3.0, -1.3), (0.2, 0.9));
        let v = view(w, h);
        let loss = Loss::new(&mut rng, w * h);
        let render = backend.render(&map, &v).unwrap();
        let grads = PixelGrads { intensity: &loss.wc, depth: &loss.wd, opacity: &loss.wa };
        let g = backend.backward(&map, &v, &render, &grads).unwrap();
        let (_, base) = loss.eval(&map, &v);
        // The scale below which a gradient is "zero" for this scene: 1e-4 of the largest one.
        let largest = g.map.means.iter().flatten().chain(g.map.log_scales.iter().flatten()).fold(0.0_f64, |a, &b| a.max(b.abs()));
        let floor = 1e-4 * largest;
        let mut check = Check { checked: 0, skipped: 0 };
        for i in 0..map.len() {
            for k in 0..3 {
                let fd = central(&loss, &base, &|e| {
                    let mut m = map.clone();
                    m.means[i][k] += e;
                    (m, v)
                });
                compare(&mut check, format!("mean[{i}][{k}]"), g.map.means[i][k], fd, floor);
                let fd = central(&loss, &base, &|e| {
                    let mut m = map.clone();
                    m.log_scales[i][k] += e;
                    (m, v)
                });
                compare(&mut check, format!("log_scale[{i}][{k}]"), g.map.log_scales[i][k], fd, floor);
            }
            for k in 0..4 {
                let fd = central(&loss, &base, &|e| {
                    let mut m = map.clone();
                    m.rotations[i][k] += e;
                    (m, v)
                });
                compare(&mut check, format!("rotation[{i}][{k}]"), g.map.rotations[i][k], fd, floor);
            }
            let fd = central(&loss, &base, &|e| {
                let mut m = map.clone();
                m.opacity_logits[i] += e;
                (m, v)
            });
            compare(&mut check, format!("opacity_logit[{i}]"), g.map.opacity_logits[i], fd, floor);
            let fd = central(&loss, &base, &|e| {
                let mut m = map.clone();
                m.intensities[i] += e;
                (m, v)
            });
            compare(&mut check, format!("intensity[{i}]"), g.map.intensities[i], fd, floor);
        }
        // Pose: every Gaussian moves, so some pixel almost always crosses a discontinuity; those
        // pixels are left out of both the finite difference and the analytic gradient.
        for k in 0..6 {
            let step = 1e-6;
            let views: Vec<View> = [step, -step]
                .iter()
                .map(|&e| {
                    let mut delta = [0.0; 6];
                    delta[k] = e;
                    View { camera_from_world: se3::perturb_left(&v.camera_from_world, &delta), ..v }
                })
                .collect();
            let renders: Vec<_> = views.iter().map(|vv| reference::render(&map, vv)).collect();
            let stable: Vec<bool> =
                (0..v.intrinsics.width * v.intrinsics.height).map(|p| renders.iter().all(|r| r.blended[p] == base[p])).collect();
            let unstable = stable.iter().filter(|s| !**s).count();
            assert!(unstable * 20 <= stable.len(), "pose[{k}]: {unstable} of {} pixels cross a discontinuity", stable.len());
            let mask = |wts: &[f64]| wts.iter().zip(&stable).map(|(&x, &s)| if s { x } else { 0.0 }).collect::<Vec<_>>();
            let masked = Loss { wc: mask(&loss.wc), wd: mask(&loss.wd), wa: mask(&loss.wa) };
            let value = |r: &reference::ReferenceRender<f64>| -> f64 {
                (0..masked.wc.len()).map(|p| masked.wc[p] * r.intensity[p] + masked.wd[p] * r.depth[p] + masked.wa[p] * r.opacity[p]).sum()
            };
            let fd = (value(&renders[0]) - value(&renders[1])) / (2.0 * step);
            let mg = PixelGrads { intensity: &masked.wc, depth: &masked.wd, opacity: &masked.wa };
            let analytic = backend.backward(&map, &v, &render, &mg).unwrap().pose[k];
            let pose_floor = 1e-4 * g.pose.iter().fold(0.0_f64, |a, &b| a.max(b.abs()));
            compare(&mut check, format!("pose[{k}] ({w}×{h})"), analytic, Some(fd), pose_floor);
        }
        assert!(check.checked > 0);
        total.checked += check.checked;
        total.skipped += check.skipped;
    }
    eprintln!("finite differences: {} compared, {} skipped at discontinuities", total.checked, total.skipped);
    assert!(
        total.skipped * 20 <= total.checked,
        "too many discontinuities: {} skipped of {}",
        total.skipped,
        total.checked + total.skipped
    );
}

#[test]
fn f32_kernels_agree_with_the_checked_f64_gradients() {
    for (seed, (w, h), n) in [(31u64, (70, 45), 80), (32, (33, 17), 30)] {
        let mut rng = Rng(seed);
        let map = scene(&mut rng, n, (-3.0, -1.3), (0.2, 0.9));
        let v = view(w, h);
        let loss = Loss::new(&mut rng, w * h);
        let r64 = CpuRasterizer.render(&map, &v);
        let g64 = CpuRasterizer.backward(&map, &v, &r64, &PixelGrads { intensity: &loss.wc, depth: &loss.wd, opacity: &loss.wa }).unwrap();
        let map32 = map.cast::<f32>();
        let to32 = |x: &[f64]| x.iter().map(|&v| v as f32).collect::<Vec<f32>>();
        let (wc, wd, wa) = (to32(&loss.wc), to32(&loss.wd), to32(&loss.wa));
        let r32 = CpuRasterizer.render(&map32, &v);
        let g32 = CpuRasterizer.backward(&map32, &v, &r32, &PixelGrads { intensity: &wc, depth: &wd, opacity: &wa }).unwrap();
        let widen = |m: &GaussianMap<f32>| -> Vec<f64> {
            let mut out: Vec<f64> = m
                .means
                .iter()
                .flatten()
                .chain(m.log_scales.iter().flatten())
                .chain(m.rotations.iter().flatten())
                .map(|&x| f64::from(x))
                .collect();
            out.extend(m.opacity_logits.iter().chain(&m.intensities).map(|&x| f64::from(x)));
            out
        };
        let a = widen(&g32.map);
        let b = widen(&g64.map.cast::<f32>());
        let largest = b.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let mut bad = 0;
        for (x, y) in a.iter().zip(&b) {
            if (x - y).abs() > 1e-3 * y.abs().max(1e-3 * largest) {
                bad += 1;
            }
        }
        // A handful of pixels may flip the α ≥ 1/255 decision between f32 and f64.
        eprintln!("f32 vs f64: {bad} of {} differ", a.len());
        assert!(bad * 100 <= a.len(), "{bad} of {} f32 gradients differ from f64 by more than 1e-3", a.len());
        for k in 0..6 {
            assert!(
                (g32.pose[k] - g64.pose[k]).abs()
                    <= 1e-2 * g64.pose[k].abs().max(1e-3 * g64.pose.iter().fold(0.0, |m: f64, x| m.max(x.abs()))),
                "pose[{k}]: {} vs {}",
                g32.pose[k],
                g64.pose[k]
            );
        }
    }
}
