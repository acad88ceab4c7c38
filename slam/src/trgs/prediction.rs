//! Pose prediction for the spline's extension (TRGS-SLAM §3): the new control points are
//! fitted to predicted poses from the last tracked frame to the end of the new frame's
//! readout window.
//!
//! - Rotation: the gyroscope integrated (ω_c = R_ci·(ω_imu − b_g), R ← R·Exp(ω_c·Δt) per
//!   sample interval) when there are samples and the gyroscope is in use; else the constant
//!   angular velocity of the last two tracked frames.
//! - Position: after the IMU initialisation (metric world, gravity −z), the accelerometer
//!   integrated (a_w = R_wc·R_ci·(a_imu − b_a) + g, lever arm neglected); before it, or with
//!   no samples, constant velocity of the last two tracked frames.

use crate::trajectory::{so3, ImuBiases, ImuExtrinsics, UniformPoseSpline};
use isotherm_sequence::{ImuSample, Pose, StampedPose};
use nalgebra::{Translation3, UnitQuaternion, Vector3};

/// The motion model's inputs.
#[derive(Debug, Clone, Copy)]
pub struct PredictionInput<'a> {
    /// IMU samples (all so far; those in the predicted span are used).
    pub samples: &'a [ImuSample],
    /// Integrate the gyroscope.
    pub use_gyro: bool,
    /// Integrate the accelerometer (after the IMU initialisation), with this gravity (m/s²).
    pub gravity_m_s2: Option<Vector3<f64>>,
    /// Biases.
    pub biases: ImuBiases,
    /// Extrinsics.
    pub extrinsics: &'a ImuExtrinsics,
}

/// Predicted poses every `step_ns` from `from` (a tracked frame's time) to `to_ns`, given the
/// tracked frame before it (`before`, for the constant-velocity model).
pub fn predict(
    spline: &UniformPoseSpline,
    before: &StampedPose,
    from: &StampedPose,
    to_ns: i64,
    step_ns: i64,
    input: &PredictionInput,
) -> Vec<StampedPose> {
    let dt_frames = (from.timestamp_ns - before.timestamp_ns) as f64 * 1e-9;
    let (v_const, w_const) = if dt_frames > 0.0 {
        let v = (from.pose.translation.vector - before.pose.translation.vector) / dt_frames;
        let w = so3::log(&(before.pose.rotation.to_rotation_matrix().transpose() * from.pose.rotation.to_rotation_matrix())) / dt_frames;
        (v, w)
    } else {
        (Vector3::zeros(), Vector3::zeros())
    };
    let shift_ns = isotherm_sequence::seconds_to_ns(input.extrinsics.timeshift_cam_imu_s);
    let r_ci = input.extrinsics.camera_from_imu.rotation.to_rotation_matrix();
    let samples: Vec<&ImuSample> =
        input.samples.iter().filter(|s| s.timestamp_ns - shift_ns >= from.timestamp_ns && s.timestamp_ns - shift_ns <= to_ns).collect();
    let gyro = input.use_gyro && !samples.is_empty();
    let accel = input.gravity_m_s2.filter(|_| samples.len() >= 2);
    let mut rotation = from.pose.rotation.to_rotation_matrix();
    let mut position = from.pose.translation.vector;
    let mut velocity = match (accel, spline.sample(from.timestamp_ns)) {
        (Some(_), Ok(s)) => s.velocity_in_world_m_s,
        _ => v_const,
    };
    let mut out = vec![*from];
    let mut t = from.timestamp_ns;
    let mut next = 0usize;
    while t < to_ns {
        let t_next = (t + step_ns).min(to_ns);
        // The sample in force over [t, t_next): the latest one not after t (else the first).
        while next + 1 < samples.len() && samples[next + 1].timestamp_ns - shift_ns <= t {
            next += 1;
        }
        let dt = (t_next - t) as f64 * 1e-9;
        let omega = match gyro {
            true => r_ci * (samples[next].gyro_rad_s - input.biases.gyro_rad_s),
            false => w_const,
        };
        if let Some(g) = accel {
            let a = rotation * (r_ci * (samples[next].accel_m_s2 - input.biases.accel_m_s2)) + g;
            position += velocity * dt + a * (0.5 * dt * dt);
            velocity += a * dt;
        } else {
            position += v_const * dt;
        }
        rotation = so3::renormalize(&(rotation * so3::exp(&(omega * dt))));
        t = t_next;
        out.push(StampedPose {
            timestamp_ns: t,
            pose: Pose::from_parts(Translation3::from(position), UnitQuaternion::from_rotation_matrix(&rotation)),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(p: [f64; 3], yaw: f64) -> Pose {
        Pose::from_parts(Translation3::new(p[0], p[1], p[2]), UnitQuaternion::from_euler_angles(0.0, 0.0, yaw))
    }

    #[test]
    fn constant_velocity_without_samples_and_gyro_integration_with_them() {
        let spline = UniformPoseSpline::constant(0, 10_000_000, 1_000_000_000, &Pose::identity()).unwrap();
        let before = StampedPose { timestamp_ns: 0, pose: pose([0.0, 0.0, 0.0], 0.0) };
        let from = StampedPose { timestamp_ns: 100_000_000, pose: pose([0.1, 0.0, 0.0], 0.05) };
        let extrinsics = ImuExtrinsics { camera_from_imu: Pose::identity(), timeshift_cam_imu_s: 0.0 };
        let none =
            PredictionInput { samples: &[], use_gyro: true, gravity_m_s2: None, biases: ImuBiases::default(), extrinsics: &extrinsics };
        let p = predict(&spline, &before, &from, 200_000_000, 5_000_000, &none);
        let last = p.last().unwrap();
        assert_eq!(last.timestamp_ns, 200_000_000);
        assert!((last.pose.translation.vector - Vector3::new(0.2, 0.0, 0.0)).norm() < 1e-12);
        assert!((last.pose.rotation.euler_angles().2 - 0.1).abs() < 1e-9);
        // A gyro of 2 rad/s about z (biased by 0.5) over 0.1 s turns 0.15 rad.
        let samples: Vec<ImuSample> = (0..=40)
            .map(|k| ImuSample {
                timestamp_ns: 100_000_000 + k * 2_500_000,
                gyro_rad_s: Vector3::new(0.0, 0.0, 2.0),
                accel_m_s2: Vector3::zeros(),
            })
            .collect();
        let biases = ImuBiases { gyro_rad_s: Vector3::new(0.0, 0.0, 0.5), ..Default::default() };
        let with = PredictionInput { samples: &samples, biases, ..none };
        let p = predict(&spline, &before, &from, 200_000_000, 5_000_000, &with);
        assert!((p.last().unwrap().pose.rotation.euler_angles().2 - (0.05 + 0.15)).abs() < 1e-9);
    }
}
