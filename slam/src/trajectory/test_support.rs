//! Test helpers of the trajectory module: a deterministic generator, random splines with large
//! rotations, and a relative comparison of vectors and matrices.

use super::bspline::{ControlPoint, UniformPoseSpline};
use super::so3;
use nalgebra::{Matrix3, Rotation3, Vector3};

/// A 64-bit linear congruential generator (Knuth's MMIX constants), uniform in [0, 1).
pub struct Lcg(u64);

impl Lcg {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(1))
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [−1, 1)³.
    pub fn vector(&mut self) -> Vector3<f64> {
        Vector3::new(2.0 * self.uniform() - 1.0, 2.0 * self.uniform() - 1.0, 2.0 * self.uniform() - 1.0)
    }
}

/// `count` control points from 1 s on: consecutive rotations differ by an angle drawn in
/// [0.3, max_angle_rad] about a random axis, positions within ±1 m of a drifting centre.
pub fn random_spline(rng: &mut Lcg, count: usize, knot_interval_ns: i64, max_angle_rad: f64) -> UniformPoseSpline {
    let mut rotation = so3::exp(&(rng.vector() * 2.0));
    let mut points = Vec::with_capacity(count);
    for k in 0..count {
        if k > 0 {
            let axis = rng.vector().normalize();
            let angle = 0.3 + (max_angle_rad - 0.3).max(0.0) * rng.uniform();
            rotation = so3::renormalize(&(rotation * so3::exp(&(axis * angle))));
        }
        points
            .push(ControlPoint { rotation: Rotation3::from(rotation), position_m: rng.vector() + Vector3::new(0.2, 0.0, 0.1) * k as f64 });
    }
    UniformPoseSpline::new(1_000_000_000, knot_interval_ns, points).unwrap_or_else(|e| panic!("{e}"))
}

/// Vectors and matrices compared entry by entry.
pub trait Entries {
    /// The entries, column-major.
    fn entries(&self) -> &[f64];
}

impl Entries for Vector3<f64> {
    fn entries(&self) -> &[f64] {
        self.as_slice()
    }
}

impl Entries for Matrix3<f64> {
    fn entries(&self) -> &[f64] {
        self.as_slice()
    }
}

/// Asserts |computed − expected| ≤ tolerance·max(|expected|, |computed|, 1e-3) (Frobenius norms;
/// the floor keeps entries that are zero analytically from demanding an exact zero).
pub fn assert_relative<T: Entries + std::fmt::Debug>(computed: &T, expected: &T, tolerance: f64, what: &str) {
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let difference: Vec<f64> = computed.entries().iter().zip(expected.entries()).map(|(a, b)| a - b).collect();
    let error = norm(&difference);
    let scale = norm(expected.entries()).max(norm(computed.entries())).max(1e-3);
    assert!(error <= tolerance * scale, "{what}: relative error {:.3e}\n computed {computed:?}\n expected {expected:?}", error / scale);
}

/// A distortion-free camera with the given intrinsics and resolution (FLIR-ADK-like timing).
pub fn calibration_with_intrinsics(intrinsics: [f64; 4], resolution: [usize; 2]) -> isotherm_sequence::CameraCalibration {
    isotherm_sequence::CameraCalibration {
        camera_model: "pinhole".into(),
        intrinsics,
        distortion_model: "radtan".into(),
        distortion_coeffs: [0.0; 4],
        resolution,
        t_cam_imu: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]],
        timeshift_cam_imu: 0.0,
        rostopic: "/cam0/image_raw".into(),
        thermal: isotherm_sequence::ThermalCalibration {
            tau_s: 0.008,
            line_time_s: 27.8e-6,
            pixel_time_s: 0.0,
            frame_rate_hz: 30.0,
            adc_bits: 14,
            counts_per_radiance: 1.0,
            counts_offset: 0.0,
            radiometry: isotherm_sequence::Radiometry { r: 1.0, b: 1.0, f: 1.0, o: 0.0 },
            netd_k: 0.05,
            band_um: [8.0, 14.0],
        },
    }
}
