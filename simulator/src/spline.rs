//! Natural cubic interpolating splines evaluated on jets.
//!
//! A natural cubic spline through (tᵢ, yᵢ) is C² everywhere; its second derivative vanishes at
//! both ends, so continuing it linearly outside [t₀, tₙ] keeps it C² on the whole real line.

use crate::jet::Jet;

/// A scalar natural cubic spline.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline {
    times_s: Vec<f64>,
    values: Vec<f64>,
    second_derivatives: Vec<f64>,
}

impl CubicSpline {
    /// Fits the spline; `times_s` must be strictly increasing with at least two entries.
    pub fn natural(times_s: &[f64], values: &[f64]) -> Self {
        let n = times_s.len();
        assert!(n >= 2 && values.len() == n, "spline needs ≥ 2 matching points");
        let mut m = vec![0.0; n];
        if n > 2 {
            // Tridiagonal system for interior second derivatives (Thomas algorithm).
            let k = n - 2;
            let mut diag = vec![0.0; k];
            let mut upper = vec![0.0; k];
            let mut rhs = vec![0.0; k];
            for i in 0..k {
                let h0 = times_s[i + 1] - times_s[i];
                let h1 = times_s[i + 2] - times_s[i + 1];
                diag[i] = 2.0 * (h0 + h1);
                upper[i] = h1;
                rhs[i] = 6.0 * ((values[i + 2] - values[i + 1]) / h1 - (values[i + 1] - values[i]) / h0);
            }
            for i in 1..k {
                let lower = times_s[i + 1] - times_s[i];
                let w = lower / diag[i - 1];
                diag[i] -= w * upper[i - 1];
                rhs[i] -= w * rhs[i - 1];
            }
            let mut x = vec![0.0; k];
            x[k - 1] = rhs[k - 1] / diag[k - 1];
            for i in (0..k - 1).rev() {
                x[i] = (rhs[i] - upper[i] * x[i + 1]) / diag[i];
            }
            m[1..n - 1].copy_from_slice(&x);
        }
        Self { times_s: times_s.to_vec(), values: values.to_vec(), second_derivatives: m }
    }

    fn segment(&self, t: f64) -> usize {
        let n = self.times_s.len();
        match self.times_s.partition_point(|&ti| ti <= t) {
            0 => 0,
            i if i >= n => n - 2,
            i => i - 1,
        }
    }

    fn slope_at(&self, i: usize, at_right: bool) -> f64 {
        let (t0, t1) = (self.times_s[i], self.times_s[i + 1]);
        let h = t1 - t0;
        let (y0, y1, m0, m1) = (self.values[i], self.values[i + 1], self.second_derivatives[i], self.second_derivatives[i + 1]);
        let base = (y1 - y0) / h;
        if at_right {
            base + h * (m0 + 2.0 * m1) / 6.0
        } else {
            base - h * (2.0 * m0 + m1) / 6.0
        }
    }

    /// Evaluates the spline at a jet time.
    pub fn eval(&self, t: Jet) -> Jet {
        let n = self.times_s.len();
        if t.v < self.times_s[0] {
            let slope = self.slope_at(0, false);
            return (t - self.times_s[0]) * slope + self.values[0];
        }
        if t.v > self.times_s[n - 1] {
            let slope = self.slope_at(n - 2, true);
            return (t - self.times_s[n - 1]) * slope + self.values[n - 1];
        }
        let i = self.segment(t.v);
        let (t0, t1) = (self.times_s[i], self.times_s[i + 1]);
        let h = t1 - t0;
        let (y0, y1, m0, m1) = (self.values[i], self.values[i + 1], self.second_derivatives[i], self.second_derivatives[i + 1]);
        let a = Jet::constant(t1) - t;
        let b = t - t0;
        a * a * a * (m0 / (6.0 * h)) + b * b * b * (m1 / (6.0 * h)) + a * (y0 / h - m0 * h / 6.0) + b * (y1 / h - m1 * h / 6.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_and_is_c2_at_knots_and_ends() {
        let t = [0.0, 0.5, 1.3, 2.0, 3.1];
        let y = [0.0, 1.0, -0.5, 0.7, 0.2];
        let s = CubicSpline::natural(&t, &y);
        for (ti, yi) in t.iter().zip(y) {
            assert!((s.eval(Jet::variable(*ti)).v - yi).abs() < 1e-12);
        }
        for &knot in &t {
            let l = s.eval(Jet::variable(knot - 1e-9));
            let r = s.eval(Jet::variable(knot + 1e-9));
            assert!((l.d - r.d).abs() < 1e-6 && (l.dd - r.dd).abs() < 1e-5, "knot {knot}: {l:?} {r:?}");
        }
    }
}
