//! # Trajectories
//!
//! Camera motion: [`se3`] (the SE(3) exponential and the left perturbation the rasterizer's
//! pose gradient is taken in).

pub mod se3;
