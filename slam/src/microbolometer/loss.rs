//! The TRGS-SLAM image loss and FPN regulariser, with gradients.
//!
//! - Image loss (official code: `l1_loss(rendered_images, images)` for tracking and mapping):
//!   ℓ = (1/N)·Σ_p |n̂_p − y_p| on the raw normalised image; ∂ℓ/∂n̂_p = sign(n̂_p − y_p)/N (0 at
//!   equality, the subgradient PyTorch uses). SSIM appears in the official code only as the
//!   relocalisation test, not in the optimised loss.
//! - FPN zero-mean regulariser (official `FPN.get_loss` × `pixelwise_weight` = 1e-3):
//!   r = λ·|mean_{t, p} o_p(t)| over the frame times t of the batch; ∂r/∂c = λ·sign(mean)·B(t)/(N·T)
//!   per control point (the intensity spline is not regularised).

use super::fpn::UniformSpline;
use super::{MicrobolometerError, Result};
use crate::real::Real;

/// Weight λ of the FPN zero-mean regulariser (TRGS-SLAM `pixelwise_weight`).
pub const FPN_MEAN_WEIGHT: f64 = 1e-3;

/// A loss value and its gradient w.r.t. the rendered image.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageLoss<T: Real> {
    /// ℓ.
    pub value: f64,
    /// ∂ℓ/∂n̂ per raw pixel.
    pub grad: Vec<T>,
}

/// Mean absolute difference between `rendered` and `observed`.
pub fn l1_loss<T: Real>(rendered: &[T], observed: &[T]) -> Result<ImageLoss<T>> {
    if rendered.len() != observed.len() || rendered.is_empty() {
        return Err(MicrobolometerError::SizeMismatch { what: "observed image", expected: rendered.len(), found: observed.len() });
    }
    let n = rendered.len() as f64;
    let mut value = 0.0;
    let inv = T::of(1.0 / n);
    let grad = rendered
        .iter()
        .zip(observed)
        .map(|(&r, &y)| {
            let d = r - y;
            value += d.f64().abs();
            if d > T::zero() {
                inv
            } else if d < T::zero() {
                -inv
            } else {
                T::zero()
            }
        })
        .collect();
    Ok(ImageLoss { value: value / n, grad })
}

/// The regulariser's value and its gradient w.r.t. the FPN control points.
#[derive(Debug, Clone, PartialEq)]
pub struct FpnRegulariser<T: Real> {
    /// r.
    pub value: f64,
    /// ∂r/∂ control points (the spline's layout).
    pub grad: Vec<T>,
}

/// λ·|mean over `timestamps_ns` and pixels of o_p(t)|.
pub fn fpn_mean_regulariser<T: Real>(fpn: &UniformSpline<T>, timestamps_ns: &[i64], weight: f64) -> Result<FpnRegulariser<T>> {
    if timestamps_ns.is_empty() {
        return Err(MicrobolometerError::SizeMismatch { what: "regulariser timestamps", expected: 1, found: 0 });
    }
    let count = (fpn.channels * timestamps_ns.len()) as f64;
    let mut sum = 0.0;
    for &t in timestamps_ns {
        sum += fpn.eval(t)?.iter().map(|v| v.f64()).sum::<f64>();
    }
    let mean = sum / count;
    let sign = if mean > 0.0 {
        1.0
    } else if mean < 0.0 {
        -1.0
    } else {
        0.0
    };
    let mut grad = vec![T::zero(); fpn.control_points.len()];
    let per_value = vec![T::of(weight * sign / count); fpn.channels];
    for &t in timestamps_ns {
        fpn.accumulate_gradient(t, &per_value, &mut grad)?;
    }
    Ok(FpnRegulariser { value: weight * mean.abs(), grad })
}
