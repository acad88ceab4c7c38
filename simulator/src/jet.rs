//! Second-order forward-mode automatic differentiation in one variable (time).
//!
//! A [`Jet`] carries f(t), f'(t) and f''(t). Every trajectory is written once as a function of a
//! jet time, which gives exact (analytic, not finite-difference) velocity, acceleration, angular
//! velocity and angular acceleration for every trajectory kind, including look-at and spline ones.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A value with its first and second time derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Jet {
    /// f(t).
    pub v: f64,
    /// f'(t).
    pub d: f64,
    /// f''(t).
    pub dd: f64,
}

impl Jet {
    /// A constant.
    pub const fn constant(v: f64) -> Self {
        Self { v, d: 0.0, dd: 0.0 }
    }

    /// The independent variable at `t` (dt/dt = 1).
    pub const fn variable(t: f64) -> Self {
        Self { v: t, d: 1.0, dd: 0.0 }
    }

    fn chain(self, f: f64, df: f64, ddf: f64) -> Self {
        Self { v: f, d: df * self.d, dd: ddf * self.d * self.d + df * self.dd }
    }

    /// sin.
    pub fn sin(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.chain(s, c, -s)
    }

    /// cos.
    pub fn cos(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.chain(c, -s, -c)
    }

    /// exp.
    pub fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e, e)
    }

    /// sqrt (for positive values).
    pub fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, 0.5 / s, -0.25 / (s * self.v))
    }

    /// Scales by a constant.
    pub fn scale(self, k: f64) -> Self {
        Self { v: self.v * k, d: self.d * k, dd: self.dd * k }
    }
}

impl Add for Jet {
    type Output = Jet;
    fn add(self, o: Jet) -> Jet {
        Jet { v: self.v + o.v, d: self.d + o.d, dd: self.dd + o.dd }
    }
}
impl Sub for Jet {
    type Output = Jet;
    fn sub(self, o: Jet) -> Jet {
        Jet { v: self.v - o.v, d: self.d - o.d, dd: self.dd - o.dd }
    }
}
impl Mul for Jet {
    type Output = Jet;
    fn mul(self, o: Jet) -> Jet {
        Jet { v: self.v * o.v, d: self.d * o.v + self.v * o.d, dd: self.dd * o.v + 2.0 * self.d * o.d + self.v * o.dd }
    }
}
impl Div for Jet {
    type Output = Jet;
    fn div(self, o: Jet) -> Jet {
        let inv_v = 1.0 / o.v;
        let inv = o.chain(inv_v, -inv_v * inv_v, 2.0 * inv_v * inv_v * inv_v);
        self * inv
    }
}
impl Neg for Jet {
    type Output = Jet;
    fn neg(self) -> Jet {
        self.scale(-1.0)
    }
}
impl Add<f64> for Jet {
    type Output = Jet;
    fn add(self, o: f64) -> Jet {
        Jet { v: self.v + o, ..self }
    }
}
impl Sub<f64> for Jet {
    type Output = Jet;
    fn sub(self, o: f64) -> Jet {
        Jet { v: self.v - o, ..self }
    }
}
impl Mul<f64> for Jet {
    type Output = Jet;
    fn mul(self, k: f64) -> Jet {
        self.scale(k)
    }
}

/// A 3-vector of jets.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JetVec3(pub [Jet; 3]);

impl JetVec3 {
    /// A constant vector.
    pub fn constant(v: [f64; 3]) -> Self {
        Self(v.map(Jet::constant))
    }
    /// Componentwise sum.
    pub fn plus(self, o: Self) -> Self {
        Self([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }
    /// Componentwise difference.
    pub fn minus(self, o: Self) -> Self {
        Self([self.0[0] - o.0[0], self.0[1] - o.0[1], self.0[2] - o.0[2]])
    }
    /// Scales by a jet.
    pub fn scale(self, k: Jet) -> Self {
        Self(self.0.map(|c| c * k))
    }
    /// Dot product.
    pub fn dot(self, o: Self) -> Jet {
        self.0[0] * o.0[0] + self.0[1] * o.0[1] + self.0[2] * o.0[2]
    }
    /// Cross product.
    pub fn cross(self, o: Self) -> Self {
        let (a, b) = (self.0, o.0);
        Self([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
    }
    /// Unit vector.
    pub fn normalize(self) -> Self {
        let inv = Jet::constant(1.0) / self.dot(self).sqrt();
        self.scale(inv)
    }
    /// Values, first and second derivatives.
    pub fn parts(self) -> [[f64; 3]; 3] {
        [self.0.map(|c| c.v), self.0.map(|c| c.d), self.0.map(|c| c.dd)]
    }
}

/// A 3×3 matrix of jets (row-major), used for rotations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JetMat3(pub [[Jet; 3]; 3]);

impl JetMat3 {
    /// The identity.
    pub fn identity() -> Self {
        let o = Jet::constant(0.0);
        let l = Jet::constant(1.0);
        Self([[l, o, o], [o, l, o], [o, o, l]])
    }
    /// The matrix whose columns are `a`, `b`, `c`.
    pub fn from_columns(a: JetVec3, b: JetVec3, c: JetVec3) -> Self {
        Self(std::array::from_fn(|r| [a.0[r], b.0[r], c.0[r]]))
    }
    /// A constant matrix.
    pub fn constant(m: [[f64; 3]; 3]) -> Self {
        Self(m.map(|row| row.map(Jet::constant)))
    }
    /// Matrix product.
    pub fn mul(&self, o: &Self) -> Self {
        Self(std::array::from_fn(|r| {
            std::array::from_fn(|c| self.0[r][0] * o.0[0][c] + self.0[r][1] * o.0[1][c] + self.0[r][2] * o.0[2][c])
        }))
    }
    /// Matrix–vector product.
    pub fn apply(&self, v: JetVec3) -> JetVec3 {
        JetVec3(std::array::from_fn(|r| self.0[r][0] * v.0[0] + self.0[r][1] * v.0[1] + self.0[r][2] * v.0[2]))
    }
    /// The exponential map of a rotation vector (Rodrigues, series near zero).
    pub fn exp_so3(phi: JetVec3) -> Self {
        let theta2 = phi.dot(phi);
        let one = Jet::constant(1.0);
        let (a, b) = if theta2.v < 1e-8 {
            let t4 = theta2 * theta2;
            (one - theta2.scale(1.0 / 6.0) + t4.scale(1.0 / 120.0), Jet::constant(0.5) - theta2.scale(1.0 / 24.0) + t4.scale(1.0 / 720.0))
        } else {
            let theta = theta2.sqrt();
            (theta.sin() / theta, (one - theta.cos()) / theta2)
        };
        let [x, y, z] = phi.0;
        let o = Jet::constant(0.0);
        let k = Self([[o, -z, y], [z, o, -x], [-y, x, o]]);
        let k2 = k.mul(&k);
        let id = Self::identity();
        Self(std::array::from_fn(|r| std::array::from_fn(|c| id.0[r][c] + a * k.0[r][c] + b * k2.0[r][c])))
    }
    /// The rotation of a (not necessarily unit) quaternion w, x, y, z, normalised.
    pub fn from_quaternion(q: [Jet; 4]) -> Self {
        let n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
        let s = Jet::constant(2.0) / n2;
        let [w, x, y, z] = q;
        let one = Jet::constant(1.0);
        Self([
            [one - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
            [s * (x * y + w * z), one - s * (x * x + z * z), s * (y * z - w * x)],
            [s * (x * z - w * y), s * (y * z + w * x), one - s * (x * x + y * y)],
        ])
    }
    /// Values, first and second derivatives as plain matrices.
    pub fn parts(&self) -> [[[f64; 3]; 3]; 3] {
        [self.0.map(|r| r.map(|c| c.v)), self.0.map(|r| r.map(|c| c.d)), self.0.map(|r| r.map(|c| c.dd))]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        let f = |t: Jet| (t.sin() * t.exp() / (t * t + 1.0)).sqrt() + t.cos();
        let t0 = 0.7;
        let j = f(Jet::variable(t0));
        let h = 1e-4;
        let g = |t: f64| f(Jet::constant(t)).v;
        let d = (g(t0 + h) - g(t0 - h)) / (2.0 * h);
        let dd = (g(t0 + h) - 2.0 * g(t0) + g(t0 - h)) / (h * h);
        assert!((j.d - d).abs() < 1e-7, "{} {}", j.d, d);
        assert!((j.dd - dd).abs() < 1e-5, "{} {}", j.dd, dd);
    }
}
