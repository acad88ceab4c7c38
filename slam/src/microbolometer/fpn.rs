//! The sensor offsets of the image model: a pixel-wise FPN spline o_p(t) and a scalar
//! image-wide intensity spline g(t), both uniform B-splines in time (TRGS-SLAM's
//! `UniformRdBSpline`; defaults: order 2, knots every 30 s and 5 s).
//!
//! A uniform B-spline of order k (degree k − 1) with control points c_0 … c_{n−1}, start t_s
//! and knot interval Δ is, for u = (t − t_s)/Δ, i = ⌊u⌋, f = u − i:
//! s(t) = Σ_{j<k} B_j(f)·c_{i+j}, B_j(f) = N_k(f + k − 1 − j), with N_k the cardinal B-spline
//! of order k on [0, k] (Cox–de Boor). Order 2 is linear interpolation between control points
//! placed at the knots. The domain is [t_s, t_s + (n − k + 1)·Δ]; like the official code a new
//! spline has k control points (one segment, all zero) and [`UniformSpline::extend_to`] appends
//! copies of the last control point. Gradients are the basis weights: ∂s/∂c_{i+j} = B_j(f).

use super::{MicrobolometerError, Result};
use crate::real::Real;

/// Cardinal B-spline N_k(x) of order k (support [0, k]).
fn cardinal(k: usize, x: f64) -> f64 {
    if k == 1 {
        return if (0.0..1.0).contains(&x) { 1.0 } else { 0.0 };
    }
    (x * cardinal(k - 1, x) + (k as f64 - x) * cardinal(k - 1, x - 1.0)) / (k - 1) as f64
}

/// The control points that act at one time and their weights.
#[derive(Debug, Clone, PartialEq)]
pub struct SplineBasis {
    /// Index of the first control point.
    pub first: usize,
    /// Weights B_0 … B_{k−1} (sum 1).
    pub weights: Vec<f64>,
}

/// A uniform B-spline of `channels` values (control-point-major storage).
#[derive(Debug, Clone, PartialEq)]
pub struct UniformSpline<T: Real> {
    /// Time of the first knot, ns.
    pub start_ns: i64,
    /// Knot interval, s.
    pub knot_interval_s: f64,
    /// Order k (2: linear).
    pub order: usize,
    /// Values per control point (pixels for the FPN, 1 for the intensity offset).
    pub channels: usize,
    /// Control point c of channel ch at `control_points[c·channels + ch]`.
    pub control_points: Vec<T>,
}

impl<T: Real> UniformSpline<T> {
    /// A zero spline with `order` control points (one segment) starting at `start_ns`.
    pub fn new(start_ns: i64, knot_interval_s: f64, order: usize, channels: usize) -> Result<Self> {
        if !(knot_interval_s > 0.0 && knot_interval_s.is_finite()) {
            return Err(MicrobolometerError::NotPositive { name: "knot_interval_s", value: knot_interval_s });
        }
        if order == 0 || channels == 0 {
            return Err(MicrobolometerError::NotPositive { name: if order == 0 { "order" } else { "channels" }, value: 0.0 });
        }
        Ok(Self { start_ns, knot_interval_s, order, channels, control_points: vec![T::zero(); order * channels] })
    }

    /// Number of control points.
    pub fn num_control_points(&self) -> usize {
        self.control_points.len() / self.channels.max(1)
    }

    /// Checks the invariants (the fields are public): order, channels and knot interval
    /// positive, whole control points, at least `order` of them.
    pub fn validate(&self) -> Result<()> {
        if !(self.knot_interval_s > 0.0 && self.knot_interval_s.is_finite()) {
            return Err(MicrobolometerError::NotPositive { name: "knot_interval_s", value: self.knot_interval_s });
        }
        if self.order == 0 || self.channels == 0 {
            return Err(MicrobolometerError::NotPositive { name: if self.order == 0 { "order" } else { "channels" }, value: 0.0 });
        }
        if !self.control_points.len().is_multiple_of(self.channels) || self.num_control_points() < self.order {
            return Err(MicrobolometerError::SizeMismatch {
                what: "spline control values (at least order × channels, whole control points)",
                expected: self.order * self.channels,
                found: self.control_points.len(),
            });
        }
        Ok(())
    }

    /// End of the domain, ns.
    pub fn end_ns(&self) -> i64 {
        let segments = (self.num_control_points() + 1).saturating_sub(self.order);
        self.start_ns + (segments as f64 * self.knot_interval_s * 1e9).round() as i64
    }

    /// Appends copies of the last control point until `timestamp_ns` is in the domain.
    pub fn extend_to(&mut self, timestamp_ns: i64) {
        if self.validate().is_err() {
            return; // nothing to copy; evaluation reports the error
        }
        while timestamp_ns > self.end_ns() {
            let last = self.control_points[self.control_points.len() - self.channels..].to_vec();
            self.control_points.extend_from_slice(&last);
        }
    }

    /// The basis at `timestamp_ns`; an error outside the domain.
    pub fn basis(&self, timestamp_ns: i64) -> Result<SplineBasis> {
        self.validate()?;
        if timestamp_ns < self.start_ns || timestamp_ns > self.end_ns() {
            return Err(MicrobolometerError::OutsideSpline { timestamp_ns, start_ns: self.start_ns, end_ns: self.end_ns() });
        }
        let k = self.order;
        let u = (timestamp_ns - self.start_ns) as f64 * 1e-9 / self.knot_interval_s;
        let segments = self.num_control_points() + 1 - k;
        let i = (u.floor() as usize).min(segments - 1); // the end of the domain belongs to the last segment
        let f = u - i as f64;
        let weights = (0..k).map(|j| cardinal(k, f + (k - 1 - j) as f64)).collect();
        Ok(SplineBasis { first: i, weights })
    }

    /// All channels at `timestamp_ns`.
    pub fn eval(&self, timestamp_ns: i64) -> Result<Vec<T>> {
        let b = self.basis(timestamp_ns)?;
        let mut out = vec![T::zero(); self.channels];
        for (j, &w) in b.weights.iter().enumerate() {
            let c = &self.control_points[(b.first + j) * self.channels..(b.first + j + 1) * self.channels];
            let w = T::of(w);
            for (o, &v) in out.iter_mut().zip(c) {
                *o += w * v;
            }
        }
        Ok(out)
    }

    /// Adds ∂L/∂(control points) to `grad` (same layout) given ∂L/∂(channel values) at `timestamp_ns`.
    pub fn accumulate_gradient(&self, timestamp_ns: i64, grad_values: &[T], grad: &mut [T]) -> Result<()> {
        if grad_values.len() != self.channels || grad.len() != self.control_points.len() {
            return Err(MicrobolometerError::SizeMismatch {
                what: "spline gradient",
                expected: self.channels,
                found: if grad_values.len() != self.channels { grad_values.len() } else { grad.len() / self.channels },
            });
        }
        let b = self.basis(timestamp_ns)?;
        for (j, &w) in b.weights.iter().enumerate() {
            let w = T::of(w);
            let c = &mut grad[(b.first + j) * self.channels..(b.first + j + 1) * self.channels];
            for (o, &g) in c.iter_mut().zip(grad_values) {
                *o += w * g;
            }
        }
        Ok(())
    }
}

/// Settings of the two offset splines (TRGS-SLAM `FPNConfig` defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetParams {
    /// Knot interval of the pixel-wise FPN spline, s.
    pub pixelwise_knot_interval_s: f64,
    /// Knot interval of the scalar intensity spline, s.
    pub scalar_knot_interval_s: f64,
    /// Order of the pixel-wise spline.
    pub pixelwise_order: usize,
    /// Order of the scalar spline.
    pub scalar_order: usize,
}

impl Default for OffsetParams {
    fn default() -> Self {
        Self { pixelwise_knot_interval_s: 30.0, scalar_knot_interval_s: 5.0, pixelwise_order: 2, scalar_order: 2 }
    }
}

/// o_p(t) + g(t): the FPN and the image-wide intensity offset of a raw image.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorOffsets<T: Real> {
    /// Pixel-wise FPN spline, one channel per raw pixel (row-major).
    pub fpn: UniformSpline<T>,
    /// Scalar intensity-offset spline.
    pub intensity: UniformSpline<T>,
}

/// ∂L/∂ of both splines' control points (their layouts).
#[derive(Debug, Clone, PartialEq)]
pub struct OffsetGradients<T: Real> {
    /// ∂L/∂ FPN control points.
    pub fpn: Vec<T>,
    /// ∂L/∂ intensity control points.
    pub intensity: Vec<T>,
}

impl<T: Real> SensorOffsets<T> {
    /// Zero offsets for `pixels` raw pixels starting at `start_ns`.
    pub fn new(params: &OffsetParams, pixels: usize, start_ns: i64) -> Result<Self> {
        Ok(Self {
            fpn: UniformSpline::new(start_ns, params.pixelwise_knot_interval_s, params.pixelwise_order, pixels)?,
            intensity: UniformSpline::new(start_ns, params.scalar_knot_interval_s, params.scalar_order, 1)?,
        })
    }

    /// Extends both splines to cover `timestamp_ns`.
    pub fn extend_to(&mut self, timestamp_ns: i64) {
        self.fpn.extend_to(timestamp_ns);
        self.intensity.extend_to(timestamp_ns);
    }

    /// o_p(t) + g(t) per raw pixel.
    pub fn eval(&self, timestamp_ns: i64) -> Result<Vec<T>> {
        let mut o = self.fpn.eval(timestamp_ns)?;
        let g = self.intensity.eval(timestamp_ns)?[0];
        o.iter_mut().for_each(|v| *v += g);
        Ok(o)
    }

    /// Zero gradients in both layouts.
    pub fn zero_gradients(&self) -> OffsetGradients<T> {
        OffsetGradients {
            fpn: vec![T::zero(); self.fpn.control_points.len()],
            intensity: vec![T::zero(); self.intensity.control_points.len()],
        }
    }

    /// Adds the gradients of both splines given ∂L/∂n̂_p at `timestamp_ns`.
    pub fn accumulate_gradient(&self, timestamp_ns: i64, grad_image: &[T], out: &mut OffsetGradients<T>) -> Result<()> {
        self.fpn.accumulate_gradient(timestamp_ns, grad_image, &mut out.fpn)?;
        let total = grad_image.iter().map(|g| g.f64()).sum::<f64>();
        self.intensity.accumulate_gradient(timestamp_ns, &[T::of(total)], &mut out.intensity)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_two_interpolates_linearly_and_order_four_weights_sum_to_one() {
        let mut s = UniformSpline::<f64>::new(1_000, 2.0, 2, 1).unwrap();
        s.control_points = vec![1.0, 3.0];
        s.extend_to(1_000 + 3_000_000_000);
        s.control_points[2] = -1.0;
        let v = s.eval(1_000 + 500_000_000).unwrap()[0];
        assert!((v - 1.5).abs() < 1e-12, "{v}");
        let v = s.eval(1_000 + 3_000_000_000).unwrap()[0];
        assert!((v - 1.0).abs() < 1e-12, "{v}");
        assert!(s.eval(999).is_err());
        let c = UniformSpline::<f64>::new(0, 1.0, 4, 1).unwrap();
        let b = c.basis(300_000_000).unwrap();
        let sum: f64 = b.weights.iter().sum();
        eprintln!("order-4 basis at f = 0.3: {:?}", b.weights);
        assert!((sum - 1.0).abs() < 1e-12);
        // Cubic uniform B-spline at f = 0: (1/6, 4/6, 1/6, 0).
        let b0 = c.basis(0).unwrap().weights;
        assert!((b0[0] - 1.0 / 6.0).abs() < 1e-12 && (b0[1] - 4.0 / 6.0).abs() < 1e-12 && b0[3].abs() < 1e-12, "{b0:?}");
        assert!(UniformSpline::<f32>::new(0, 0.0, 2, 1).is_err());
        let mut broken = UniformSpline::<f32>::new(0, 1.0, 2, 3).unwrap();
        broken.control_points.pop();
        assert!(broken.eval(0).is_err());
        broken.channels = 0;
        broken.extend_to(10_000_000_000);
        assert!(broken.eval(0).is_err());
    }
}
