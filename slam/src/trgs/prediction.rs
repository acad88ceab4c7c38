//! Pose prediction for the spline's extension (TRGS-SLAM §3): the new control points are
//! placed at predicted poses from the last tracked frame to the end of the new frame's
//! readout window (`TrgsSlam::extend`), and the prediction at the frame's time is the mean
//! of the optional tracking prior (`TrgsSlam::motion_prior`, [`super::motion_prior`]).
//!
//! - Rotation: the gyroscope integrated (ω_c = R_ci·(ω_imu − b_g), R ← R·Exp(ω_c·Δt) per
//!   sample interval) when there are samples and the gyroscope is in use; else the constant
//!   angular velocity of the last two tracked frames.
//! - Position: after the IMU initialisation (metric world, gravity −z), the accelerometer
//!   integrated (a_w = R_wc·R_ci·(a_imu − b_a) + g, lever arm neglected); before it, or with
//!   no samples, constant velocity of the last two tracked frames. The accelerometer's start
//!   velocity is the spline's derivative at the last tracked frame, or with
//!   `tracking.imu_velocity_baseline_s` = T > 0 the visual-inertial velocity over the last T
//!   ([`visual_inertial_velocity`]): v(t) = (p(t) − p(t − T) + ∫ (σ − t + T)·a_w(σ) dσ)/T, exact
//!   for any motion (p(t) − p(t−T) = v(t)·T − ∫∫ a), which takes the velocity from tracked
//!   positions T apart instead of from the end of the spline, where the control points are the
//!   last prediction's own.

use super::motion_prior::MotionPrior;
use super::tracking::invalid;
use crate::trajectory::{so3, ImuBiases, ImuExtrinsics, UniformPoseSpline};
use crate::{Result, SlamError};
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
    /// With the accelerometer: the start velocity over this baseline (s) by
    /// [`visual_inertial_velocity`]; 0: the spline's derivative.
    pub velocity_baseline_s: f64,
}

/// The world velocity at `t_ns` from the spline's positions at `t_ns − baseline_s` and
/// `t_ns` and the accelerometer between them (module documentation; the rotation R_wc of each
/// sample from the spline, the rectangle rule per sample interval, lever arm neglected). None
/// when the baseline starts before the spline or holds fewer than two samples.
pub fn visual_inertial_velocity(
    spline: &UniformPoseSpline,
    t_ns: i64,
    baseline_s: f64,
    input: &PredictionInput,
    gravity_m_s2: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let t0_ns = t_ns - isotherm_sequence::seconds_to_ns(baseline_s);
    let shift_ns = isotherm_sequence::seconds_to_ns(input.extrinsics.timeshift_cam_imu_s);
    let (p0, p1) = (spline.pose(t0_ns).ok()?.translation.vector, spline.pose(t_ns).ok()?.translation.vector);
    let times: Vec<(i64, &ImuSample)> =
        input.samples.iter().map(|s| (s.timestamp_ns - shift_ns, s)).filter(|(t, _)| *t >= t0_ns && *t <= t_ns).collect();
    if times.len() < 2 {
        return None;
    }
    let r_ci = input.extrinsics.camera_from_imu.rotation.to_rotation_matrix();
    let mut moment = Vector3::zeros();
    // Each sample holds over [its time, the next one's) (the first from t0, the last to t).
    for (k, (t, sample)) in times.iter().enumerate() {
        let start = if k == 0 { t0_ns } else { *t };
        let end = times.get(k + 1).map_or(t_ns, |n| n.0);
        let (dt, mid) = ((end - start) as f64 * 1e-9, ((start + end) / 2 - t0_ns) as f64 * 1e-9);
        let r_wc = spline.pose(*t).ok()?.rotation.to_rotation_matrix();
        let a_w = r_wc * (r_ci * (sample.accel_m_s2 - input.biases.accel_m_s2)) + gravity_m_s2;
        moment += a_w * (mid * dt);
    }
    Some((p1 - p0 + moment) / baseline_s)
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
        (Some(g), _) if input.velocity_baseline_s > 0.0 => {
            visual_inertial_velocity(spline, from.timestamp_ns, input.velocity_baseline_s, input, &g).unwrap_or(v_const)
        }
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

/// The spline's extension and the prior of the frame being tracked.
impl super::TrgsSlam {
    /// Extends the spline to cover the frame's rasters.
    pub(super) fn extend(&mut self, first_row_ns: i64, timestamp_ns: i64) -> Result<()> {
        let end = first_row_ns + isotherm_sequence::seconds_to_ns(self.weights().schedule.readout_duration_s) + self.knot_ns();
        let predicting = self.keyframes.len() >= self.config.warmup.predict_poses && self.tracked.len() >= 2;
        let step_ns = (self.knot_ns() / 4).max(1);
        self.predicted_pose = None;
        let spline = self.spline.as_mut().ok_or_else(|| SlamError::Invalid("no trajectory yet".into()))?;
        if !predicting {
            spline.extend_to(end).map_err(invalid)?;
            return Ok(());
        }
        let (mut before, mut from) = (self.tracked[self.tracked.len() - 2], self.tracked[self.tracked.len() - 1]);
        // Predict from the spline as it is now, not from the poses as they were tracked: mapping
        // has moved the control points since. Measured: predicting from the stale tracked poses
        // put a kink between the mapped and the new control points inside the next frame's
        // exposure, and with blur and rolling shutter modelled tracking was lost within 0.6 s.
        if let (Ok(b), Ok(f)) = (spline.pose(before.timestamp_ns), spline.pose(from.timestamp_ns)) {
            (before.pose, from.pose) = (b, f);
        }
        // With the jump gate on, the velocity also needs the frame before the last tracked:
        // measured, a frame tracked right after a lost one had its velocity taken against the
        // held pose, the gate fired on the next, and frames alternated lost / tracked.
        let recent = if self.config.tracking.max_jump_depth > 0.0 { 2 } else { 1 };
        let after_lost = self.logs.iter().rev().take(recent).any(|l| l.lost);
        if after_lost {
            // After a lost frame the velocity of the last two poses is not trusted: hold the
            // position (the rotation still follows the gyroscope). Measured on the dropped-frames
            // walk: extrapolating lost poses at constant velocity ran off to 1e25 m.
            before = from;
        }
        let use_gyro = self.noise.is_some() && (self.imu_initialised || self.config.ablation.gyro_before_init);
        let input = PredictionInput {
            samples: &self.imu,
            use_gyro,
            // After a loss the position is held after the initialisation too: measured on the
            // 30 s indoor walk, the accelerometer integrated from the extended spline's own
            // velocity grew the lost frames' speed from 2.4 m/s to 2·10⁹ m/s in 5 s.
            gravity_m_s2: (self.imu_initialised && !after_lost).then(|| self.imu_state.gravity.gravity_m_s2()),
            biases: self.biases,
            extrinsics: &self.extrinsics,
            velocity_baseline_s: self.config.tracking.imu_velocity_baseline_s,
        };
        // Predict two knots past the needed end, so that every new control point is pinned by
        // predictions (the last one of a spline ending at `end` would carry only B = 1/6).
        let horizon = end.max(timestamp_ns) + 2 * spline.knot_interval_ns();
        let predictions = predict(spline, &before, &from, horizon, step_ns, &input);
        // The motion model's own pose at the frame's time (the prior's mean and the gate's
        // reference; computed only when one of them is on): not the extended spline's, which
        // inherits the control points the last tracking placed past its frame.
        let t = &self.config.tracking;
        if (t.prior_weight > 0.0 || t.max_jump_depth > 0.0) && !after_lost {
            self.predicted_pose = predict(spline, &before, &from, timestamp_ns, step_ns, &input).last().map(|p| p.pose);
        }
        // Control point k sits at the prediction of its time t₀ + (k − 1)·knot (as the initial
        // guess of `trajectory::fit_spline`), for every point that no tracked frame shapes: the
        // new ones and the earlier predictions past the last tracked frame's segment. A
        // least-squares fit of only these points to predictions that the fixed points already
        // shape was measured to diverge (it pulls the last point, weighted 1/6, far off to
        // absorb the mismatch), so the points are placed.
        let old = spline.control_points().len();
        let unshaped = spline.evaluate_with_jacobians(from.timestamp_ns, 0.0).map_or(old, |e| e.jacobians.first_control_point + 4);
        spline.extend_to(horizon - spline.knot_interval_ns()).map_err(invalid)?;
        let (start, knot) = (spline.start_ns(), spline.knot_interval_ns());
        for (k, cp) in spline.control_points_mut().iter_mut().enumerate().skip(unshaped.min(old)) {
            let t = start + (k as i64 - 1) * knot;
            let nearest = predictions.partition_point(|p| p.timestamp_ns < t).min(predictions.len() - 1);
            *cp = crate::trajectory::ControlPoint::from_pose(&predictions[nearest].pose);
        }
        Ok(())
    }

    /// Whether tracking moved the frame's position further from the motion model's prediction
    /// than `tracking.max_jump_depth` × the median depth (false without a prediction, without
    /// a depth, or with the gate off). Measured on the walks: each loss began with a frame that
    /// slid 6–30 % of the median depth from its prediction at a low residual, and the next
    /// prediction extrapolated that slide off the map.
    pub(super) fn implausible_jump(&self, tracked: &UniformPoseSpline, timestamp_ns: i64) -> bool {
        let max = self.config.tracking.max_jump_depth;
        let (Some(predicted), Ok(pose)) = (self.predicted_pose, tracked.pose(timestamp_ns)) else { return false };
        max > 0.0 && self.median_depth > 0.0 && (pose.translation.vector - predicted.translation.vector).norm() > max * self.median_depth
    }

    /// The motion prior on the frame's pose at `timestamp_ns` around the motion model's
    /// prediction: off before predictions start, after a lost frame (its position is held, not
    /// predicted) and while relocalising (the pose must be free to jump back).
    pub(super) fn motion_prior(&self, timestamp_ns: i64) -> Option<MotionPrior> {
        let t = &self.config.tracking;
        if !(t.prior_weight > 0.0 && self.median_depth > 0.0) || self.relocalising {
            return None;
        }
        Some(MotionPrior {
            timestamp_ns,
            predicted_world_from_camera: self.predicted_pose?,
            rotation_sigma_rad: t.prior_rotation_rad,
            position_sigma: t.prior_position_depth * self.median_depth,
            weight: t.prior_weight,
        })
    }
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
        let none = PredictionInput {
            samples: &[],
            use_gyro: true,
            gravity_m_s2: None,
            biases: ImuBiases::default(),
            extrinsics: &extrinsics,
            velocity_baseline_s: 0.0,
        };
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

    #[test]
    fn visual_inertial_velocity_recovers_the_spline_velocity_from_positions_and_the_accelerometer() {
        use crate::trajectory::ControlPoint;
        use nalgebra::Rotation3;
        // A curving, accelerating, turning camera; the IMU (identity extrinsic) measures it exactly.
        let points: Vec<ControlPoint> = (0..40)
            .map(|k| {
                let t = k as f64 * 0.05;
                ControlPoint {
                    rotation: Rotation3::from_euler_angles(0.1 * t, -0.2 * t, 0.6 * t),
                    position_m: Vector3::new(0.8 * t + 0.3 * t * t, (3.0 * t).sin() * 0.4, 0.1 * t * t * t),
                }
            })
            .collect();
        let spline = UniformPoseSpline::new(0, 50_000_000, points).unwrap();
        let g = Vector3::new(0.0, 0.0, -9.80665);
        let samples: Vec<ImuSample> = (0..=700)
            .map(|k| {
                let t = k * 2_500_000;
                let s = spline.sample(t).unwrap();
                let r_wc = s.world_from_camera.rotation.to_rotation_matrix();
                ImuSample {
                    timestamp_ns: t,
                    gyro_rad_s: Vector3::zeros(),
                    accel_m_s2: r_wc.transpose() * (s.acceleration_in_world_m_s2 - g),
                }
            })
            .collect();
        let extrinsics = ImuExtrinsics { camera_from_imu: Pose::identity(), timeshift_cam_imu_s: 0.0 };
        let input = PredictionInput {
            samples: &samples,
            use_gyro: true,
            gravity_m_s2: Some(g),
            biases: ImuBiases::default(),
            extrinsics: &extrinsics,
            velocity_baseline_s: 0.2,
        };
        let t_ns = 1_500_000_000;
        let truth = spline.sample(t_ns).unwrap().velocity_in_world_m_s;
        let estimate = visual_inertial_velocity(&spline, t_ns, 0.2, &input, &g).unwrap();
        // The chord alone, (p(t) − p(t − T))/T, misses by the acceleration's moment.
        let chord = (spline.pose(t_ns).unwrap().translation.vector - spline.pose(t_ns - 200_000_000).unwrap().translation.vector) / 0.2;
        eprintln!("velocity error {:.2e} m/s (chord {:.2e}) at |v| {:.3}", (estimate - truth).norm(), (chord - truth).norm(), truth.norm());
        assert!((estimate - truth).norm() < 2e-3 * truth.norm(), "{estimate} against {truth}");
        assert!((chord - truth).norm() > 20.0 * (estimate - truth).norm());
        assert!(visual_inertial_velocity(&spline, 100_000_000, 0.2, &input, &g).is_none(), "the baseline starts before the spline");
    }
}
