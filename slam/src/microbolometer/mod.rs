//! Microbolometer-aware differentiable rendering (TRGS-SLAM §2, after TRNeRF).
//!
//! # The model
//! A raw (distorted) pixel p of a frame whose first pixel is read at t₀ reads
//!
//! n̂_p = Σ_{l=0}^{L−1} w_{p,l}·R(T(t_l))_p + o_p(t) + g(t),
//!
//! the discretised form of the paper's ñ' = m̃' + õ' with the blurred signal
//! m̃'_p(t_p) = (1/τ)∫_{−∞}^{t_p} exp((s − t_p)/τ)·p̃'_p(s) ds read at the pixel's own
//! rolling-shutter time t_p = t₀ + y·line_time + x·pixel_time. R(T(t_l)) is a sharp pinhole
//! raster of the Gaussian map at the camera pose T(t_l) (any [`crate::raster::Rasterizer`]);
//! the t_l are L evenly spaced times over the integration window Δ ending at the latest pixel
//! readout; the weights w_{p,l} ([`weights`]) integrate the exponential response exactly
//! against the linear interpolation of the rasters in time, truncated to the window and
//! normalised, and carry the bilinear undistortion taps (each raw pixel reads 4 raster pixels
//! of each of the L rasters); o_p is the pixel-wise FPN spline and g the scalar intensity
//! spline ([`fpn`]). The loss ([`loss`]) is the L1 image loss plus the FPN zero-mean
//! regulariser.
//!
//! # Invariants
//! - Σ_l w_{p,l} = 1 and w ≥ 0 for every pixel; the bilinear taps sum to 1. A uniform map
//!   therefore renders its intensity everywhere whatever the motion.
//! - L = 1 is the sharp mode ("no blur/RS modelling" ablation): one raster at mid-readout.
//! - Poses are inputs, one camera_from_world per raster time ([`weights::RasterSchedule`]), and
//!   gradients come back per raster pose in the rasterizer's left-perturbation convention;
//!   [`spline_poses`] takes the poses from the B-spline trajectory and chains the gradients
//!   back to its control points.
//! - Forward and backward are deterministic at any thread count.
//!
//! # Deviations from the official code (umautobots/trgs_slam)
//! - The official renderer undistorts the recorded image and times each *undistorted* pixel by
//!   remapping the readout-time table; here the render is in the raw grid (where the readout
//!   schedule and the FPN physically live) and the undistortion is folded into the weights.
//!   Raw pixels whose undistorted position falls outside the raster take the nearest edge.
//! - The official weights are the same closed-form integrals written per segment; they use a
//!   column delay of row_time / W (continuous readout); here `pixel_time_ns` is a parameter
//!   (the simulator's default is 0).
//! - The official mapping renders add a random background behind transparent regions; that is
//!   the caller's choice (a background Gaussian or map term) and is not part of this module.
//! - A window shorter than the readout is rejected instead of producing negative weights.

#[cfg(test)]
mod convergence_tests;
pub mod fpn;
pub mod loss;
pub mod render;
pub mod spline_poses;
#[cfg(test)]
mod tests;
pub mod weights;

pub use fpn::{OffsetGradients, OffsetParams, SensorOffsets, UniformSpline};
pub use loss::{fpn_mean_regulariser, l1_loss, FpnRegulariser, ImageLoss, FPN_MEAN_WEIGHT};
pub use render::{backward, render, FrameInput, MicrobolometerGradients, MicrobolometerRender};
pub use spline_poses::{raster_poses, ControlPointGradients, RasterPoses};
pub use weights::{MicrobolometerParams, PixelWeights, RasterSchedule, UndistortionMap};

/// Errors of the microbolometer renderer (bad parameters and mismatched sizes).
#[derive(Debug, thiserror::Error)]
pub enum MicrobolometerError {
    /// L = 0.
    #[error("num_rasters must be at least 1")]
    NoRasters,
    /// A parameter that must be positive and finite.
    #[error("{name} must be positive and finite, found {value}")]
    NotPositive {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A parameter that must be non-negative and finite.
    #[error("{name} must be >= 0 and finite, found {value}")]
    Negative {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A NaN or infinite input.
    #[error("{what} is not finite")]
    NotFinite {
        /// What.
        what: &'static str,
    },
    /// A zero-sized image.
    #[error("empty image {width}×{height}")]
    EmptyImage {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
    },
    /// Inconsistent buffer or list sizes.
    #[error("{what}: expected {expected}, found {found}")]
    SizeMismatch {
        /// What.
        what: &'static str,
        /// Expected count.
        expected: usize,
        /// Found count.
        found: usize,
    },
    /// The window does not cover the readout of the whole frame.
    #[error("integration window {window_s} s is shorter than the readout ({readout_s} s)")]
    WindowShorterThanReadout {
        /// Δ, s.
        window_s: f64,
        /// First to last pixel, s.
        readout_s: f64,
    },
    /// A spline evaluated outside its domain.
    #[error("time {timestamp_ns} ns is outside the spline's domain [{start_ns}, {end_ns}] ns")]
    OutsideSpline {
        /// The time.
        timestamp_ns: i64,
        /// Domain start.
        start_ns: i64,
        /// Domain end.
        end_ns: i64,
    },
    /// The rasterizer's backward pass failed.
    #[error(transparent)]
    Rasterizer(#[from] crate::error::SlamError),
    /// The trajectory could not give a raster's pose (a time outside the spline).
    #[error(transparent)]
    Trajectory(#[from] crate::trajectory::TrajectoryError),
}

/// Result alias of this module.
pub type Result<T> = std::result::Result<T, MicrobolometerError>;
