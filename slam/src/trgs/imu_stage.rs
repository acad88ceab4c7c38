//! When and how the analytic IMU initialisation ([`super::imu_init`]) enters the running
//! system (TRGS-SLAM §4): `imu.init_time_s` after the first frame, and every
//! `imu.update_period_s` afterwards, the initialisation runs on the trajectory so far (the
//! last two knot intervals left out: they are still being tracked). Its similarity (scale,
//! gravity to −z) is applied to the control points and the map; the loss switches to
//! gyroscope + accelerometer; the biases are taken; then `imu.second_stage_iterations` mapping
//! steps over all keyframes (the official second stage, at the means' former rate). A
//! degenerate motion, an implausible solution or one whose trajectory explains too little of
//! the accelerometer (`imu.min_agreement_r2`) is recorded and the initialisation retried at
//! the next frame.

use super::outputs::ImuEstimate;
use super::{mapping::Target, TrgsSlam};
use crate::trajectory::GravityDirection;
use crate::Result;
use std::time::Instant;

/// Bounds outside which an initialisation is refused as implausible: the visual trajectory,
/// not the IMU, is then at fault (tracking lost). Scale: metres per map unit (the map starts
/// at one unit of depth); biases: far beyond any MEMS turn-on bias.
const SCALE_RANGE: (f64, f64) = (1e-2, 1e2);
/// rad/s.
const MAX_GYRO_BIAS_RAD_S: f64 = 0.1;
/// m/s².
const MAX_ACCEL_BIAS_M_S2: f64 = 1.0;
/// RMS of gyroscope − spline rate after the bias, rad/s: above it, the visual rotation
/// disagrees with the gyroscope.
const MAX_GYRO_RESIDUAL_RAD_S: f64 = 0.05;

fn plausible(init: super::ImuInitialisation, min_agreement_r2: f64) -> std::result::Result<super::ImuInitialisation, String> {
    let b = &init.biases;
    let reason = if !(init.scale >= SCALE_RANGE.0 && init.scale <= SCALE_RANGE.1) {
        Some(format!("implausible scale {:.3e} (outside [{:e}, {:e}] m per map unit)", init.scale, SCALE_RANGE.0, SCALE_RANGE.1))
    } else if !(b.gyro_rad_s.norm() <= MAX_GYRO_BIAS_RAD_S) {
        Some(format!("implausible gyroscope bias {:.3} rad/s", b.gyro_rad_s.norm()))
    } else if !(b.accel_m_s2.norm() <= MAX_ACCEL_BIAS_M_S2) {
        Some(format!("implausible accelerometer bias {:.3} m/s²", b.accel_m_s2.norm()))
    } else if !(init.gyro_rms_residual_rad_s <= MAX_GYRO_RESIDUAL_RAD_S) {
        Some(format!("the visual rotation disagrees with the gyroscope (RMS {:.3} rad/s)", init.gyro_rms_residual_rad_s))
    } else if !(init.agreement_r2 >= min_agreement_r2) {
        Some(format!(
            "the trajectory explains too little of the accelerometer (r² {:.3} < imu.min_agreement_r2 {min_agreement_r2}; scale {:.3} would be biased low)",
            init.agreement_r2, init.scale
        ))
    } else {
        None
    };
    reason.map_or(Ok(init), Err)
}

impl TrgsSlam {
    /// Runs the IMU initialisation or update if it is due at `timestamp_ns`.
    pub(super) fn imu_step(&mut self, timestamp_ns: i64) -> Result<()> {
        let Some(noise) = self.noise else { return Ok(()) };
        let period_ns = isotherm_sequence::seconds_to_ns(if self.imu_initialised {
            self.config.imu.update_period_s
        } else {
            self.config.imu.init_time_s
        });
        let Some(first) = self.frame_times.first().map(|f| f.1) else { return Ok(()) };
        let since = if self.imu_initialised { self.last_imu_update_ns } else { first };
        if timestamp_ns - since < period_ns {
            return Ok(());
        }
        let Some(spline) = self.spline.as_ref() else { return Ok(()) };
        let start = Instant::now();
        let shift = isotherm_sequence::seconds_to_ns(self.extrinsics.timeshift_cam_imu_s);
        let (lo, hi) = (spline.start_ns() + 2 * spline.knot_interval_ns(), timestamp_ns - 2 * spline.knot_interval_ns());
        let samples: Vec<_> = self.imu.iter().filter(|s| s.timestamp_ns - shift >= lo && s.timestamp_ns - shift <= hi).copied().collect();
        let imu = &self.config.imu;
        let mut options = super::ImuInitOptions {
            window_samples: imu.window_samples,
            position_windows: imu.position_windows,
            box_half_samples: imu.box_samples,
            window_stride_samples: imu.window_stride_samples,
            accel_bias_prior_sigma_m_s2: imu.accel_bias_prior_sigma_m_s2,
            gyro_bias_prior_sigma_rad_s: imu.gyro_bias_prior_sigma_rad_s,
            ..Default::default()
        };
        if imu.acceptance == super::config::ImuAcceptance::Plausible {
            options = options.unbounded();
        }
        let result = super::initialise(spline, &samples, &self.extrinsics, &noise, &options)
            .map_err(|e| e.to_string())
            .and_then(|init| plausible(init, imu.min_agreement_r2));
        match result {
            Ok(mut init) => {
                if imu.debias_scale {
                    // The plausibility test has checked r² ≥ imu.min_agreement_r2 (> 0 when set).
                    init.scale /= init.agreement_r2.max(f64::MIN_POSITIVE);
                }
                let alignment = init.world_alignment();
                let aligned = alignment.apply_to_spline(spline).map_err(super::tracking::invalid)?;
                self.spline = Some(aligned);
                self.map.transform(&alignment.rotation, alignment.scale);
                // The gate and the prior of the next frame read the median depth: in metres now.
                self.median_depth *= alignment.scale;
                for t in &mut self.tracked {
                    t.pose = alignment.apply_to_pose(&t.pose);
                }
                self.spline_adam = Default::default();
                self.imu_state = crate::trajectory::ImuState { scale: 1.0, gravity: GravityDirection::down() };
                self.biases = init.biases;
                self.bias_adam = Default::default();
                self.imu_initialised = true;
                self.last_imu_update_ns = timestamp_ns;
                self.estimates.initialised = true;
                self.estimates.total_scale *= init.scale;
                let targets: Vec<Target> =
                    (0..self.keyframes.len()).map(|k| Target { keyframe: k, weight: 1.0, in_window: true }).collect();
                self.map_targets(&targets, self.config.imu.second_stage_iterations)?;
                // After the second stage the means' rate scales with the map, so a step stays
                // the same share of the scene (the official map stays unscaled): the 5 s after
                // the initialisation 25–40 % better on two seeds of the indoor walk. Scaled
                // before the second stage, its 400 steps over every keyframe took the outdoor
                // walk's map (scale 10.7) out of the view (BENCHMARKS.md, TRGS-SLAM, "the
                // map's learning rate").
                self.map.adam.rates.means *= alignment.scale;
                self.estimates.estimates.push(ImuEstimate {
                    timestamp_ns,
                    scale: init.scale,
                    gravity_direction: init.gravity.direction().into(),
                    gyro_bias_rad_s: init.biases.gyro_rad_s.into(),
                    accel_bias_m_s2: init.biases.accel_m_s2.into(),
                    samples: init.samples_used,
                    agreement_r2: init.agreement_r2,
                    duration_ms: start.elapsed().as_secs_f64() * 1e3,
                });
            }
            Err(e) => {
                if self.estimates.refused.len() < 100 {
                    self.estimates.refused.push(format!("{timestamp_ns}: {e}"));
                }
            }
        }
        self.imu_init_ms += start.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::ImuBiases;

    fn solution(agreement_r2: f64) -> super::super::ImuInitialisation {
        let conditioning = super::super::ImuInitConditioning {
            condition_number: 10.0,
            linear_condition_number: 10.0,
            scale_sigma: 0.01,
            gravity_sigma_rad: 0.01,
            accel_bias_sigma_m_s2: 0.01,
            gyro_bias_sigma_rad_s: 1e-4,
        };
        super::super::ImuInitialisation {
            scale: 3.0,
            gravity: GravityDirection::down(),
            biases: ImuBiases::default(),
            linear_scale: 3.0,
            linear_gravity_m_s2: nalgebra::Vector3::new(0.0, 0.0, -9.8),
            conditioning,
            samples_used: 4000,
            iterations: 3,
            gyro_rms_residual_rad_s: 0.01,
            accel_rms_residual_m_s2: 0.1,
            agreement_r2,
        }
    }

    #[test]
    fn a_trajectory_that_explains_too_little_of_the_accelerometer_is_refused() {
        assert!(plausible(solution(0.72), 0.5).is_ok());
        let refused = plausible(solution(0.35), 0.5).unwrap_err();
        assert!(refused.contains("imu.min_agreement_r2") && refused.contains("0.350"), "{refused}");
        assert!(plausible(solution(f64::NAN), 0.5).is_err());
        assert!(plausible(solution(0.35), 0.0).is_ok());
    }
}
