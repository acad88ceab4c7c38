//! No NaN or Inf for any valid input, and exact PLY round trips.

mod common;

use common::{scene, view, Rng};
use isotherm_slam::mapping::ply;
use isotherm_slam::raster::{CpuRasterizer, PixelGrads, Rasterizer};
use isotherm_slam::{Gaussian, GaussianMap};

#[test]
fn outputs_and_gradients_stay_finite_on_extreme_scenes() {
    for seed in 0..60u64 {
        let mut rng = Rng(1000 + seed);
        let mut map: GaussianMap<f32> = scene(&mut rng, 40, (-12.0, 3.0), (1e-6, 1.0 - 1e-6)).cast();
        for i in 0..map.len() {
            match (seed as usize + i) % 7 {
                0 => map.opacity_logits[i] = 40.0,                     // saturated opacity
                1 => map.opacity_logits[i] = -40.0,                    // invisible
                2 => map.log_scales[i] = [-25.0, -25.0, -25.0],        // a point
                3 => map.log_scales[i] = [8.0, -20.0, 8.0],            // a huge disc seen edge-on
                4 => map.means[i] = [0.0, 0.0, 0.010_000_1],           // at the near plane
                5 => map.rotations[i] = [0.0, 0.0, 0.0, 0.0],          // zero quaternion
                _ => map.means[i][0] = 1e4 * map.means[i][2].signum(), // far off-screen
            }
        }
        map.push(Gaussian {
            mean: [0.0, 0.0, 1e6],
            log_scale: [0.0; 3],
            rotation: [1.0, 0.0, 0.0, 0.0],
            opacity_logit: 5.0,
            intensity: 1.0,
        });
        let v = view(37, 29);
        let r = CpuRasterizer.render(&map, &v);
        assert!(r.intensity.iter().chain(&r.depth).chain(&r.opacity).all(|x| x.is_finite()), "seed {seed}: non-finite image");
        assert!(r.opacity.iter().all(|&a| (0.0..=1.0).contains(&a)));
        let ones = vec![1.0_f32; 37 * 29];
        let g = CpuRasterizer.backward(&map, &v, &r, &PixelGrads { intensity: &ones, depth: &ones, opacity: &ones }).unwrap();
        let all = g.map.means.iter().flatten().chain(g.map.log_scales.iter().flatten()).chain(g.map.rotations.iter().flatten());
        assert!(all.chain(&g.map.opacity_logits).chain(&g.map.intensities).all(|x| x.is_finite()), "seed {seed}: non-finite gradient");
        assert!(g.pose.iter().all(|x| x.is_finite()), "seed {seed}: non-finite pose gradient {:?}", g.pose);
    }
}

#[test]
fn empty_maps_and_bad_gradient_sizes() {
    let v = view(20, 10);
    let map = GaussianMap::<f32>::new();
    let r = CpuRasterizer.render(&map, &v);
    assert!(r.intensity.iter().all(|&x| x == 0.0) && r.opacity.iter().all(|&x| x == 0.0));
    let short = vec![1.0_f32; 5];
    assert!(CpuRasterizer.backward(&map, &v, &r, &PixelGrads { intensity: &short, ..Default::default() }).is_err());
}

#[test]
fn ply_round_trip_is_exact() {
    let mut rng = Rng(77);
    let map: GaussianMap<f32> = scene(&mut rng, 500, (-4.0, -1.0), (0.01, 0.99)).cast();
    let dir = std::env::temp_dir().join(format!("isotherm-ply-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("map.ply");
    ply::write(&path, &map).unwrap();
    let back: GaussianMap<f32> = ply::read(&path).unwrap();
    assert_eq!(back, map, "every f32 value must survive bit for bit");
    let text = std::fs::read(&path).unwrap();
    assert!(text.starts_with(b"ply\nformat binary_little_endian 1.0\n"));
    // A file from another tool: no intensity property, grey from f_dc.
    let foreign = String::from_utf8_lossy(&text).replace("property float intensity\n", "");
    assert!(foreign.contains("property float f_dc_0"));
    let mut truncated = text.clone();
    truncated.truncate(text.len() - 10);
    let err = ply::decode::<f32>(&path, &truncated).unwrap_err().to_string();
    assert!(err.contains("truncated") && err.contains("map.ply"), "{err}");
    assert!(ply::decode::<f32>(&path, b"not a ply").is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}
