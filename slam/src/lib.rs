//! # isotherm-slam
//!
//! Thermal SLAM on 3D Gaussian splatting. It reads sequences through `isotherm-sequence` and
//! never depends on the simulator: it must run on real recordings and never sees ground truth.
//!
//! The core is a differentiable rasterizer of single-channel (thermal) Gaussians with
//! camera-pose gradients ([`rasterizer`]), verified against a brute-force renderer
//! ([`reference`](mod@reference)) and finite differences, plus the optimiser ([`optim`]) and 3DGS PLY maps
//! ([`ply`]).

// Small fixed-size matrix algebra (2×2, 3×3, 2×3) reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

pub mod camera;
pub mod e_smooth;
pub mod error;
pub mod gaussians;
pub mod ge_klt;
pub mod imgproc;
pub mod keyframes;
pub mod mapping;
pub mod microbolometer;
pub mod optim;
pub mod photometric;
pub mod pi_eat;
pub mod ply;
pub mod preprocess;
pub mod projection;
pub mod rasterizer;
pub mod real;
pub mod reference;
pub mod rendering_modules;
pub mod se3;
mod simd;
pub mod tiles;
pub mod tracking;
pub mod undistort;

pub use camera::{Intrinsics, View};
pub use error::{Result, SlamError};
pub use gaussians::{Gaussian, GaussianMap};
pub use rasterizer::{CpuRasterizer, Gradients, PixelGrads, Rasterizer, Render};
