//! # isotherm-sim
//!
//! A physically based simulator of an uncooled LWIR microbolometer camera, a registered depth
//! sensor and an IMU, all driven by one continuous-time trajectory, with exact ground truth.

pub mod config;
pub mod error;
pub mod jet;
pub mod radiometry;
pub mod rng;
pub mod camera;
pub mod scene;
pub mod spline;
pub mod trajectory;

pub use error::{Result, SimError};
