//! Optimisation through the rasterizer: a perturbed map is fitted back to renders of its
//! target with Adam, and a perturbed camera pose is recovered from a fixed map.

mod common;

use common::{scene, Rng};
use isotherm_sequence::Pose;
use isotherm_slam::mapping::optim::{LearningRates, MapAdam, PoseAdam};
use isotherm_slam::raster::{CpuRasterizer, PixelGrads, Rasterizer};
use isotherm_slam::trajectory::se3;
use isotherm_slam::{GaussianMap, Intrinsics, View};
use nalgebra::{Translation3, UnitQuaternion};

fn views(width: usize, height: usize) -> Vec<View> {
    [(-0.15, 0.0), (0.0, 0.05), (0.15, -0.05)]
        .iter()
        .map(|&(x, yaw)| View {
            intrinsics: Intrinsics::from_hfov(width, height, 60.0),
            camera_from_world: Pose::from_parts(Translation3::new(x, 0.0, 0.0), UnitQuaternion::from_euler_angles(0.0, yaw, 0.0)),
        })
        .collect()
}

fn l1(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(x, y)| f64::from((x - y).abs())).sum::<f64>() / a.len() as f64
}

#[test]
fn adam_fits_a_perturbed_map_to_target_renders() {
    let mut rng = Rng(21);
    let target: GaussianMap<f32> = scene(&mut rng, 60, (-2.6, -1.6), (0.4, 0.9)).cast();
    let vs = views(48, 36);
    let targets: Vec<Vec<f32>> = vs.iter().map(|v| CpuRasterizer.render(&target, v).intensity).collect();
    let mut map = target.clone();
    for i in 0..map.len() {
        for k in 0..3 {
            map.means[i][k] += rng.uniform(-0.03, 0.03) as f32;
            map.log_scales[i][k] += rng.uniform(-0.3, 0.3) as f32;
        }
        map.intensities[i] = rng.uniform(0.1, 1.0) as f32;
        map.opacity_logits[i] += rng.uniform(-1.0, 1.0) as f32;
    }
    let loss = |map: &GaussianMap<f32>| -> f64 {
        vs.iter().zip(&targets).map(|(v, t)| l1(&CpuRasterizer.render(map, v).intensity, t)).sum::<f64>()
    };
    let initial = loss(&map);
    let rates = LearningRates { means: 1e-3, log_scales: 1e-2, rotations: 5e-3, opacity_logits: 2e-2, intensities: 1e-2 };
    let mut adam = MapAdam::new(rates);
    for _ in 0..400 {
        let mut total: Option<GaussianMap<f32>> = None;
        for (v, t) in vs.iter().zip(&targets) {
            let r = CpuRasterizer.render(&map, v);
            let n = r.intensity.len() as f32;
            let g: Vec<f32> = r.intensity.iter().zip(t).map(|(a, b)| (a - b).signum() / n).collect();
            let grads = CpuRasterizer.backward(&map, v, &r, &PixelGrads { intensity: &g, ..Default::default() }).unwrap().map;
            total = Some(match total {
                None => grads,
                Some(mut acc) => {
                    add(&mut acc, &grads);
                    acc
                }
            });
        }
        if let Some(g) = total {
            adam.step(&mut map, &g);
        }
    }
    let last = loss(&map);
    eprintln!("map fit: L1 {initial:.5} -> {last:.5}");
    assert!(last < 0.1 * initial, "L1 went from {initial:.5} to {last:.5} (needs a 90 % reduction)");
}

fn add(acc: &mut GaussianMap<f32>, g: &GaussianMap<f32>) {
    for i in 0..acc.len() {
        for k in 0..3 {
            acc.means[i][k] += g.means[i][k];
            acc.log_scales[i][k] += g.log_scales[i][k];
        }
        for k in 0..4 {
            acc.rotations[i][k] += g.rotations[i][k];
        }
        acc.opacity_logits[i] += g.opacity_logits[i];
        acc.intensities[i] += g.intensities[i];
    }
}

#[test]
fn pose_only_optimisation_recovers_a_5cm_3deg_perturbation() {
    let mut rng = Rng(5);
    let map: GaussianMap<f32> = scene(&mut rng, 400, (-3.2, -2.2), (0.5, 0.95)).cast();
    let truth = views(64, 48)[1];
    let target = CpuRasterizer.render(&map, &truth);
    let offset = se3::exp(&[0.03, -0.03, 0.0283, 0.0302, -0.0302, 0.0302]);
    let (dt, dr) = (offset.translation.vector.norm(), offset.rotation.angle().to_degrees());
    assert!((dt - 0.05).abs() < 1e-3 && (dr - 3.0).abs() < 0.05, "perturbation {dt} m, {dr}°");
    let mut view = View { camera_from_world: offset * truth.camera_from_world, ..truth };
    let mut adam = PoseAdam::new(2e-3, 2e-3);
    let n = target.intensity.len() as f32;
    for it in 0..400 {
        let r = CpuRasterizer.render(&map, &view);
        // Smooth (L2) photometric + depth loss; the step size decays so Adam settles.
        let gi: Vec<f32> = r.intensity.iter().zip(&target.intensity).map(|(a, b)| 2.0 * (a - b) / n).collect();
        let gd: Vec<f32> = r.depth.iter().zip(&target.depth).map(|(a, b)| 2.0 * (a - b) / n).collect();
        let g = CpuRasterizer.backward(&map, &view, &r, &PixelGrads { intensity: &gi, depth: &gd, ..Default::default() }).unwrap();
        let decay = 0.99_f64.powi(it);
        adam.rates = [4e-3 * decay, 4e-3 * decay];
        let delta = adam.step(&g.pose);
        view.camera_from_world = se3::perturb_left(&view.camera_from_world, &delta);
    }
    let error = view.camera_from_world * truth.camera_from_world.inverse();
    let (et, er) = (error.translation.vector.norm(), error.rotation.angle().to_degrees());
    eprintln!("pose: {:.4} mm, {er:.5} deg", et * 1e3);
    assert!(et < 1e-3 && er < 0.05, "pose error after optimisation: {:.3} mm, {er:.4}°", et * 1e3);
}
