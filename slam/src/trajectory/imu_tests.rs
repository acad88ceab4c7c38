//! Finite-difference checks of the IMU residual Jacobians and the loss's two stages.

use super::*;
use crate::trajectory::test_support::{assert_relative, random_spline, Lcg};
use nalgebra::{Translation3, UnitQuaternion};

/// Control-point, bias, scale and gravity perturbation of the central differences: truncation
/// ~h² ≈ 1e-12 relative, rounding ~1e-16·|r|/h with |r| ≲ 1e4 (normalised residuals of a random
/// spline) ≈ 1e-6 absolute against Jacobians ≳ 1e3: ~1e-9 relative.
const STEP: f64 = 1e-6;
/// Relative agreement demanded (two orders above the expected finite-difference error).
const RELATIVE_TOLERANCE: f64 = 1e-6;

struct Setup {
    spline: UniformPoseSpline,
    sample: ImuSample,
    biases: ImuBiases,
    state: ImuState,
    extrinsics: ImuExtrinsics,
    noise: ImuNoise,
}

fn setup(rng: &mut Lcg) -> Setup {
    let spline = random_spline(rng, 8, 50_000_000, 1.0);
    let camera_from_imu = Pose::from_parts(Translation3::from(rng.vector() * 0.1), UnitQuaternion::from_scaled_axis(rng.vector() * 2.0));
    let extrinsics = ImuExtrinsics { camera_from_imu, timeshift_cam_imu_s: 3.3e-3 };
    let t = spline.start_ns() + 60_000_000 + (rng.uniform() * 150_000_000.0) as i64;
    let sample = ImuSample { timestamp_ns: t, gyro_rad_s: rng.vector() * 3.0, accel_m_s2: rng.vector() * 10.0 };
    let biases = ImuBiases { gyro_rad_s: rng.vector() * 0.01, accel_m_s2: rng.vector() * 0.1 };
    let gravity = GravityDirection::from_direction(&(Vector3::new(0.0, 0.0, -1.0) + rng.vector() * 0.3)).unwrap();
    let state = ImuState { scale: 1.3, gravity };
    let noise = ImuNoise { gyro_sigma_rad_s: 0.02, accel_sigma_m_s2: 0.3, gyro_random_walk: 1e-4, accel_random_walk: 1e-3 };
    Setup { spline, sample, biases, state, extrinsics, noise }
}

impl Setup {
    fn residual(&self) -> ImuResidual {
        imu_residual(&self.spline, &self.sample, &self.biases, &self.state, &self.extrinsics, &self.noise).unwrap()
    }

    /// Central difference of (gyro, accel) residuals under a symmetric perturbation.
    fn difference(&self, perturb: impl Fn(&mut Setup, f64)) -> (Vector3<f64>, Vector3<f64>) {
        let mut plus = self.clone_setup();
        perturb(&mut plus, STEP);
        let mut minus = self.clone_setup();
        perturb(&mut minus, -STEP);
        let (p, m) = (plus.residual(), minus.residual());
        ((p.gyro - m.gyro) / (2.0 * STEP), (p.accel - m.accel) / (2.0 * STEP))
    }

    fn clone_setup(&self) -> Setup {
        Setup { spline: self.spline.clone(), ..*self }
    }
}

fn perturb_control(setup: &mut Setup, index: usize, rotation: Vector3<f64>, position: Vector3<f64>) {
    let c = setup.spline.control_points()[index].perturbed(&rotation, &position);
    setup.spline.control_points_mut()[index] = c;
}

#[test]
fn control_point_jacobians_match_central_differences() {
    let mut rng = Lcg::new(31);
    for trial in 0..6 {
        let s = setup(&mut rng);
        let r = s.residual();
        for k in 0..ORDER {
            let index = r.first_control_point + k;
            let (mut gyro_rot, mut accel_rot, mut accel_pos, mut gyro_pos) =
                (Matrix3::zeros(), Matrix3::zeros(), Matrix3::zeros(), Matrix3::zeros());
            for axis in 0..3 {
                let e = Vector3::ith(axis, 1.0);
                let (g, a) = s.difference(|x, h| perturb_control(x, index, e * h, Vector3::zeros()));
                gyro_rot.set_column(axis, &g);
                accel_rot.set_column(axis, &a);
                let (g, a) = s.difference(|x, h| perturb_control(x, index, Vector3::zeros(), e * h));
                gyro_pos.set_column(axis, &g);
                accel_pos.set_column(axis, &a);
            }
            let what = format!("trial {trial} control {k}");
            assert_relative(&gyro_rot, &r.gyro_wrt_rotation[k], RELATIVE_TOLERANCE, &format!("∂r_g/∂δ {what}"));
            assert_relative(&accel_rot, &r.accel_wrt_rotation[k], RELATIVE_TOLERANCE, &format!("∂r_a/∂δ {what}"));
            assert_relative(&accel_pos, &r.accel_wrt_position[k], RELATIVE_TOLERANCE, &format!("∂r_a/∂p {what}"));
            assert_eq!(gyro_pos, Matrix3::zeros(), "the gyroscope ignores positions");
        }
    }
}

#[test]
fn state_jacobians_match_central_differences() {
    let mut rng = Lcg::new(32);
    for trial in 0..6 {
        let s = setup(&mut rng);
        let r = s.residual();
        let (mut gyro_bias, mut accel_bias, mut gravity) = (Matrix3::zeros(), Matrix3::zeros(), Matrix3::<f64>::zeros());
        for axis in 0..3 {
            let e = Vector3::ith(axis, 1.0);
            gyro_bias.set_column(axis, &s.difference(|x, h| x.biases.gyro_rad_s += e * h).0);
            accel_bias.set_column(axis, &s.difference(|x, h| x.biases.accel_m_s2 += e * h).1);
            if axis < 2 {
                let (g, a) = s.difference(|x, h| {
                    let mut delta = [0.0; 2];
                    delta[axis] = h;
                    x.state.gravity = x.state.gravity.perturbed(&delta);
                });
                assert_eq!(g, Vector3::zeros());
                gravity.set_column(axis, &a);
            }
        }
        let what = format!("trial {trial}");
        assert_relative(&gyro_bias, &r.gyro_wrt_gyro_bias, RELATIVE_TOLERANCE, &format!("∂r_g/∂b_g {what}"));
        assert_relative(&accel_bias, &r.accel_wrt_accel_bias, RELATIVE_TOLERANCE, &format!("∂r_a/∂b_a {what}"));
        let mut analytic_gravity = Matrix3::zeros();
        analytic_gravity.fixed_columns_mut::<2>(0).copy_from(&r.accel_wrt_gravity);
        assert_relative(&gravity, &analytic_gravity, RELATIVE_TOLERANCE, &format!("∂r_a/∂g {what}"));
        let (g, a) = s.difference(|x, h| x.state.scale += h);
        assert_eq!(g, Vector3::zeros());
        assert_relative(&a, &r.accel_wrt_scale, RELATIVE_TOLERANCE, &format!("∂r_a/∂s {what}"));
    }
}

#[test]
fn residuals_vanish_for_consistent_measurements_and_follow_the_time_shift() {
    let mut rng = Lcg::new(33);
    let mut s = setup(&mut rng);
    s.state = ImuState::default();
    // Predict the measurement by hand at camera time t_imu − shift, with the lever arm.
    let camera = s.spline.sample_at(s.sample.timestamp_ns, -s.extrinsics.timeshift_cam_imu_s).unwrap();
    let world_from_imu = camera.world_from_camera * s.extrinsics.camera_from_imu;
    let r_wc = camera.world_from_camera.rotation;
    let lever_w = r_wc * s.extrinsics.camera_from_imu.translation.vector;
    let (omega_w, alpha_w) = (r_wc * camera.angular_velocity_in_camera_rad_s, r_wc * camera.angular_acceleration_in_camera_rad_s2);
    let accel_w = camera.acceleration_in_world_m_s2 + alpha_w.cross(&lever_w) + omega_w.cross(&omega_w.cross(&lever_w));
    s.sample.accel_m_s2 = world_from_imu.rotation.inverse() * (accel_w - Vector3::new(0.0, 0.0, -GRAVITY_M_S2)) + s.biases.accel_m_s2;
    s.sample.gyro_rad_s = s.extrinsics.camera_from_imu.rotation.inverse() * camera.angular_velocity_in_camera_rad_s + s.biases.gyro_rad_s;
    let r = s.residual();
    assert!(r.gyro.norm() < 1e-12 && r.accel.norm() < 1e-11, "{:?} {:?}", r.gyro, r.accel);
    let mut shifted = s.clone_setup();
    shifted.extrinsics.timeshift_cam_imu_s = -s.extrinsics.timeshift_cam_imu_s;
    assert!(shifted.residual().gyro.norm() > 1e-3, "the time shift must matter");
    assert!((GravityDirection::down().gravity_m_s2() - Vector3::new(0.0, 0.0, -GRAVITY_M_S2)).norm() < 1e-15);
    let up = GravityDirection::from_direction(&Vector3::new(0.0, 0.0, 2.0)).unwrap();
    assert!((up.direction() - Vector3::z()).norm() < 1e-15);
    assert!(GravityDirection::from_direction(&Vector3::zeros()).is_err());
}

#[test]
fn loss_switches_stage_and_weights_its_parts() {
    let mut rng = Lcg::new(34);
    let s = setup(&mut rng);
    let samples: Vec<ImuSample> =
        (0..20).map(|k| ImuSample { timestamp_ns: s.spline.start_ns() + 10_000_000 + k * 5_000_000, ..s.sample }).collect();
    let states = [
        BiasState { timestamp_ns: samples[0].timestamp_ns, biases: s.biases },
        BiasState { timestamp_ns: samples[10].timestamp_ns, biases: ImuBiases { gyro_rad_s: s.biases.gyro_rad_s * 2.0, ..s.biases } },
    ];
    let gyro_only = ImuLoss { weights: ImuLossWeights::default(), stage: ImuStage::GyroOnly };
    let both = ImuLoss { stage: ImuStage::GyroAndAccel, ..gyro_only };
    let a = gyro_only.evaluate(&s.spline, &samples, &states, &s.state, &s.extrinsics, &s.noise).unwrap();
    let b = both.evaluate(&s.spline, &samples, &states, &s.state, &s.extrinsics, &s.noise).unwrap();
    assert_eq!(a.accel_mean_square, 0.0);
    assert!(b.accel_mean_square > 0.0 && a.gyro_mean_square > 0.0);
    assert_eq!(a.gyro_mean_square, b.gyro_mean_square);
    let walk = bias_random_walk_residual(&states[0], &states[1], &s.noise).unwrap();
    let expected_walk = walk.gyro.norm_squared() + walk.accel.norm_squared();
    assert!((a.bias_random_walk - expected_walk).abs() <= 1e-12 * expected_walk);
    assert!((a.total - (1e-2 * a.gyro_mean_square + expected_walk)).abs() <= 1e-12 * a.total);
    assert!((b.total - a.total - 1e-4 * b.accel_mean_square).abs() <= 1e-12 * b.total);
    // The second state applies from sample 10 on: the gyro mean changes with its bias.
    let mut manual = 0.0;
    for (k, sample) in samples.iter().enumerate() {
        let biases = if k < 10 { &states[0].biases } else { &states[1].biases };
        manual += imu_residual(&s.spline, sample, biases, &s.state, &s.extrinsics, &s.noise).unwrap().gyro.norm_squared();
    }
    assert!((manual / 20.0 - a.gyro_mean_square).abs() <= 1e-12 * manual);
    let dt_s = 50e-3_f64;
    assert!((walk.gyro_sigma_rad_s - 1e-4 * dt_s.sqrt()).abs() < 1e-18);
    assert!(bias_random_walk_residual(&states[1], &states[0], &s.noise).is_err());
    assert!(gyro_only.evaluate(&s.spline, &[], &states, &s.state, &s.extrinsics, &s.noise).is_err());
}

#[test]
fn noise_from_calibration_is_discrete_and_scaled() {
    let calibration = ImuCalibration {
        accelerometer_noise_density: 2e-3,
        accelerometer_random_walk: 3e-3,
        gyroscope_noise_density: 1.7e-4,
        gyroscope_random_walk: 1.94e-5,
        update_rate: 400.0,
        rostopic: "/imu0".into(),
    };
    let noise = ImuNoise::from_calibration(&calibration, TRGS_IMU_NOISE_FACTOR).unwrap();
    assert!((noise.gyro_sigma_rad_s - 1.7e-4 * 10.0 * 20.0).abs() < 1e-15);
    assert!((noise.accel_sigma_m_s2 - 2e-3 * 10.0 * 20.0).abs() < 1e-15);
    assert!((noise.accel_random_walk - 3e-2).abs() < 1e-15);
    assert!(ImuNoise::from_calibration(&ImuCalibration { update_rate: 0.0, ..calibration }, 1.0).is_err());
}
