//! # isotherm-slam
//!
//! Thermal SLAM on 3D Gaussian splatting. It reads sequences through `isotherm-sequence` and
//! never depends on the simulator: it must run on real recordings and never sees ground truth.
//!
//! Folders by concept, so a stage is found by its name:
//! - [`raster`]: the differentiable single-channel Gaussian rasterizer behind the
//!   [`Rasterizer`] seam (the CPU backend, its brute-force reference, the [`Backend`] key);
//! - [`frontend`]: undistortion, preprocessing, OpenCV-conformant image operations, GE-KLT;
//! - [`mapping`]: the map state, densification and pruning, losses, optimisers, PLY maps;
//! - [`trajectory`]: SE(3), the continuous-time B-spline trajectory, IMU residuals;
//! - [`microbolometer`]: the microbolometer-aware render of TRGS-SLAM (τ blur, rolling
//!   shutter, FPN and intensity splines) over any [`Rasterizer`];
//! - [`system`]: the life cycle every system follows (`observe` each frame, then `finish`)
//!   and the driver that feeds it a sequence;
//! - one folder per system: [`pi_eat`] (PI-EAT-SLAM, thermal + depth) and [`trgs`]
//!   (TRGS-SLAM, thermal + IMU; being built: its analytic IMU initialisation so far).

// Small fixed-size matrix algebra (2×2, 3×3, 2×3) reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

pub mod cpu_features;
pub mod error;
pub mod frontend;
pub mod mapping;
pub mod microbolometer;
pub mod pi_eat;
pub mod raster;
pub mod real;
pub mod system;
pub mod trajectory;
pub mod trgs;

pub use error::{Result, SlamError};
pub use raster::camera::{Intrinsics, View};
pub use raster::gaussians::{Gaussian, GaussianMap};
pub use raster::{Backend, CpuRasterizer, Gradients, PixelGrads, Rasterizer, Render};
