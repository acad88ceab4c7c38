//! Random scenes for the rasterizer tests.
#![allow(dead_code)]

use isotherm_sequence::Pose;
use isotherm_slam::{Gaussian, GaussianMap, Intrinsics, View};
use nalgebra::{Translation3, UnitQuaternion};

/// splitmix64: small, deterministic.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// A camera looking down +z from near the origin.
pub fn view(width: usize, height: usize) -> View {
    let pose = Pose::from_parts(Translation3::new(0.02, -0.01, 0.03), UnitQuaternion::from_euler_angles(0.02, -0.03, 0.01));
    View { intrinsics: Intrinsics::from_hfov(width, height, 60.0), camera_from_world: pose }
}

/// `n` Gaussians in front of the camera (plus a few behind it), moderate sizes and opacities.
pub fn scene(rng: &mut Rng, n: usize, scale_range: (f64, f64), opacity_range: (f64, f64)) -> GaussianMap<f64> {
    let mut map = GaussianMap::new();
    for i in 0..n {
        let z = if i % 17 == 5 { rng.uniform(-1.0, 0.005) } else { rng.uniform(0.8, 3.0) };
        let spread = 0.6 * z.abs().max(0.5);
        let q = [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)];
        let ls = [
            rng.uniform(scale_range.0, scale_range.1),
            rng.uniform(scale_range.0, scale_range.1),
            rng.uniform(scale_range.0, scale_range.1),
        ];
        let o = rng.uniform(opacity_range.0, opacity_range.1);
        map.push(Gaussian {
            mean: [rng.uniform(-spread, spread), rng.uniform(-spread, spread), z],
            log_scale: ls,
            rotation: q,
            opacity_logit: (o / (1.0 - o)).ln(),
            intensity: rng.uniform(0.1, 1.0),
        });
    }
    map
}
