//! # The image front end
//!
//! What turns a raw thermal frame into what tracking and mapping consume:
//! [`defective_pixels`] (dead and hot pixels replaced), [`fpn_suppression`] (column/row stripe removal on the sensor grid), [`undistort`]
//! (radtan → pinhole), [`preprocess`] (PI-EAT-SLAM's Stefan–Boltzmann
//! rescaling, CLAHE, bilateral filter, Eqs. 4–5), the OpenCV-conformant image operations of
//! [`imgproc`] (CLAHE, bilateral, Canny/Sobel, pyramidal KLT) and the GE-KLT edge matching of
//! [`ge_klt`] (Eqs. 6–11).

pub mod defective_pixels;
pub mod fpn_suppression;
pub mod ge_klt;
pub mod imgproc;
pub mod preprocess;
pub mod undistort;

/// Depth readings at or below this (m) are no reading (a registered depth image stores 0
/// where the sensor saw nothing).
pub const MIN_VALID_DEPTH_M: f32 = 0.01;
