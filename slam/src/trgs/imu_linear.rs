//! The linear stage of the analytic IMU initialisation (step 2 of [`super`]'s documentation):
//! (s, g, b_a) with the gravity magnitude free, from the rows [a, −I, R_wi]·(s, g, b_a) = y of
//! every sample or window, through the normal equations equilibrated to a unit diagonal and
//! solved by the pseudo-inverse (singular values below [`PSEUDO_INVERSE_RELATIVE_CUTOFF`] of
//! the largest dropped), with an optional ridge on the b_a block (the bias prior of step 9).
//! Also the equilibration and condition number the refinement's conditioning shares.

use super::{priors, ImuInitError, SampleTerms};
use nalgebra::{DMatrix, Matrix3, SMatrix, SVector, Vector3};

/// Singular values of the equilibrated linear normal equations below this fraction of the
/// largest are dropped by the pseudo-inverse (√ of f64 precision on a condition of squares).
pub const PSEUDO_INVERSE_RELATIVE_CUTOFF: f64 = 1e-8;

/// Sweeps after which the linear stage's SVD gives up (a 7×7 converges in tens).
const SVD_MAX_ITERATIONS: usize = 10_000;
/// Unknowns of the linear stage: s, g (3), b_a (3).
pub(super) const LINEAR_UNKNOWNS: usize = 7;

/// The solution of the linear stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearSolution {
    /// s.
    pub scale: f64,
    /// g, m/s² (norm free).
    pub gravity_m_s2: Vector3<f64>,
    /// b_a, m/s².
    pub accel_bias_m_s2: Vector3<f64>,
    /// Condition number of the equilibrated normal equations' square root (∞ when singular).
    pub condition_number: f64,
}

/// Equilibrates a symmetric positive semi-definite matrix: D·H·D with D = diag(H)^(−½) (zero
/// diagonals kept at 0), returning it and D.
pub(super) fn equilibrate<const N: usize>(h: &SMatrix<f64, N, N>) -> (SMatrix<f64, N, N>, SVector<f64, N>) {
    let d = SVector::<f64, N>::from_fn(|i, _| if h[(i, i)] > 0.0 { 1.0 / h[(i, i)].sqrt() } else { 0.0 });
    (SMatrix::<f64, N, N>::from_fn(|i, j| h[(i, j)] * d[i] * d[j]), d)
}

/// √(λ_max/λ_min) of an equilibrated normal matrix (∞ for a zero diagonal or λ_min ≤ 0).
pub(super) fn condition_number<const N: usize>(equilibrated: &SMatrix<f64, N, N>, d: &SVector<f64, N>) -> f64 {
    // Also guards the eigen-decomposition, which does not terminate on non-finite input.
    if d.iter().any(|x| *x == 0.0) || !equilibrated.iter().all(|x| x.is_finite()) {
        return f64::INFINITY;
    }
    let eigen = DMatrix::from_column_slice(N, N, equilibrated.as_slice()).symmetric_eigenvalues();
    let (min, max) = (eigen.min(), eigen.max());
    if min > 0.0 {
        (max / min).sqrt()
    } else {
        f64::INFINITY
    }
}

/// The linear stage (module documentation, step 2) over precomputed sample terms, with `ridge`
/// added to the b_a block of its normal matrix (the bias prior of step 9; 0: none).
pub(super) fn solve_linear(terms: &[SampleTerms], ridge: f64) -> Result<LinearSolution, ImuInitError> {
    solve_linear_normal(&linear_normal(terms)?, ridge)
}

/// The linear stage's normal equations H·x = b.
pub(super) struct LinearNormal {
    h: SMatrix<f64, LINEAR_UNKNOWNS, LINEAR_UNKNOWNS>,
    b: SVector<f64, LINEAR_UNKNOWNS>,
}

/// Accumulates the linear stage's normal equations, refusing non-finite ones.
pub(super) fn linear_normal(terms: &[SampleTerms]) -> Result<LinearNormal, ImuInitError> {
    let mut h = SMatrix::<f64, LINEAR_UNKNOWNS, LINEAR_UNKNOWNS>::zeros();
    let mut b = SVector::<f64, LINEAR_UNKNOWNS>::zeros();
    for t in terms {
        let mut a = SMatrix::<f64, 3, LINEAR_UNKNOWNS>::zeros();
        a.set_column(0, &t.acceleration);
        a.fixed_view_mut::<3, 3>(0, 1).copy_from(&(-Matrix3::identity() * t.count));
        a.fixed_view_mut::<3, 3>(0, 4).copy_from(&t.world_from_imu);
        h += a.transpose() * a;
        b += a.transpose() * t.rotated_specific_force_m_s2;
    }
    if !(h.iter().chain(b.iter()).all(|v| v.is_finite())) {
        // nalgebra's decompositions do not terminate on non-finite input.
        let bad = terms.iter().position(|t| {
            !(t.acceleration.iter().chain(t.rotated_specific_force_m_s2.iter()).chain(t.world_from_imu.iter()).all(|v| v.is_finite()))
        });
        return Err(ImuInitError::Invalid(format!("linear stage: non-finite equations (first at window {bad:?} of {})", terms.len())));
    }
    Ok(LinearNormal { h, b })
}

/// Solves the linear stage's normal equations with `ridge` on the b_a block.
pub(super) fn solve_linear_normal(normal: &LinearNormal, ridge: f64) -> Result<LinearSolution, ImuInitError> {
    let mut h = normal.h;
    priors::add_linear_ridge(&mut h, ridge);
    let b = normal.b;
    let (equilibrated, d) = equilibrate(&h);
    let condition_number = condition_number(&equilibrated, &d);
    let svd = equilibrated
        .try_svd(true, true, f64::EPSILON, SVD_MAX_ITERATIONS)
        .ok_or_else(|| ImuInitError::Invalid("linear stage: the SVD did not converge".into()))?;
    let cutoff = svd.singular_values.max() * PSEUDO_INVERSE_RELATIVE_CUTOFF;
    let scaled_b = b.component_mul(&d);
    let y = svd.solve(&scaled_b, cutoff).map_err(|e| ImuInitError::Invalid(format!("linear stage: {e}")))?;
    let x = y.component_mul(&d);
    if !x.iter().all(|v| v.is_finite()) {
        return Err(ImuInitError::Invalid("linear stage: non-finite solution (non-finite samples?)".into()));
    }
    Ok(LinearSolution {
        scale: x[0],
        gravity_m_s2: Vector3::new(x[1], x[2], x[3]),
        accel_bias_m_s2: Vector3::new(x[4], x[5], x[6]),
        condition_number,
    })
}
