//! # isotherm-sim
//!
//! A physically based simulator of an uncooled LWIR microbolometer camera, a registered depth
//! sensor and an IMU, all driven by one continuous-time trajectory, with exact ground truth.
//!
//! Data flow: [`trajectory`] → [`render`] (radiance over a [`scene`], band-integrated by
//! [`radiometry`]) → [`microbolometer`] (τ blur, read at [`rolling_shutter`] times) → [`fpn`],
//! [`nuc`], [`noise`] → [`adc`] (14-bit counts); [`depth`] and [`imu`] from the same
//! trajectory; [`dropouts`] removes what a real driver loses (frames, IMU samples); [`generate`]
//! writes it all through `isotherm-sequence`.

pub mod adc;
pub mod camera;
pub mod config;
pub mod depth;
pub mod dropouts;
pub mod error;
pub mod fpn;
pub mod generate;
pub mod gpu;
pub mod imu;
mod interval_source;
pub mod jet;
pub mod microbolometer;
pub mod noise;
pub mod nuc;
pub mod radiometry;
pub mod render;
pub mod rng;
pub mod rolling_shutter;
pub mod scenario;
pub mod scene;
pub mod sensor_chain;
pub mod spline;
pub mod temporal_sampling;
pub mod thermal_camera;
#[cfg(test)]
mod thermal_camera_tests;
pub mod trajectory;

pub use error::{Result, SimError};
