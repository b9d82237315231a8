//! Constrained dynamics, paper Eq. (1):
//!
//! ```text
//! [ M̄   T_cnᵀ ] [  q̈ ]   [ d_EOM + Q_nc ]
//! [ T_cn  0   ] [ −λ ] = [     d_λ      ]      d_λ = −J̇ q̇ (− Baumgarte terms)
//! ```
//!
//! Solved by the range-space (Schur complement) method: M̄ is symmetric
//! positive definite, so with its Cholesky factor
//! `(T M̄⁻¹ Tᵀ) λ = d_λ − T M̄⁻¹ (d_EOM + Q)` and `q̈ = M̄⁻¹ (d_EOM + Q + Tᵀ λ)`.
//! λ is the generalized constraint force acting on the robot: for a closed
//! contact, the ground reaction [Fx, Fy] at the point.

use nalgebra::{DMatrix, DVector, SMatrix, SVector};

/// Active constraint rows: `T q̈ = rhs` with T k × N.
#[derive(Clone, Debug)]
pub struct ConstraintRows<const N: usize> {
    /// T_cn, one row per scalar constraint.
    pub jacobian: DMatrix<f64>,
    /// d_λ, one entry per row.
    pub rhs: DVector<f64>,
}

impl<const N: usize> ConstraintRows<N> {
    pub fn empty() -> Self {
        ConstraintRows {
            jacobian: DMatrix::zeros(0, N),
            rhs: DVector::zeros(0),
        }
    }

    pub fn len(&self) -> usize {
        self.rhs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rhs.is_empty()
    }

    /// Appends the rows `j q̈ = rhs` (j is r × N).
    pub fn push<const R: usize>(&mut self, j: &SMatrix<f64, R, N>, rhs: &SVector<f64, R>) {
        let k = self.len();
        let mut jacobian = DMatrix::zeros(k + R, N);
        jacobian.rows_mut(0, k).copy_from(&self.jacobian);
        jacobian.rows_mut(k, R).copy_from(j);
        let mut all = DVector::zeros(k + R);
        all.rows_mut(0, k).copy_from(&self.rhs);
        all.rows_mut(k, R).copy_from(rhs);
        self.jacobian = jacobian;
        self.rhs = all;
    }
}

/// Why a constrained solve failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SolveError {
    #[error("the mass matrix is not positive definite (non-finite state?)")]
    MassMatrix,
    #[error("the {0} active constraint rows are dependent (singular T M̄⁻¹ Tᵀ)")]
    DependentConstraints(usize),
}

/// q̈ and λ of paper Eq. (1).
#[derive(Clone, Debug, PartialEq)]
pub struct ConstrainedAcceleration<const N: usize> {
    pub qdd: SVector<f64, N>,
    /// One multiplier per constraint row, in row order.
    pub lambda: DVector<f64>,
}

/// Solves paper Eq. (1) for q̈ and λ. `forces` is d_EOM + Q_nc.
///
/// Allocation-free apart from λ: the k ≤ N rows are padded to an N × N
/// block (padding rows get an identity in the Schur complement and a zero
/// multiplier), so both Cholesky factorisations are fixed-size. More than N
/// rows are always dependent.
pub fn solve<const N: usize>(
    mass_matrix: &SMatrix<f64, N, N>,
    forces: &SVector<f64, N>,
    constraints: &ConstraintRows<N>,
) -> Result<ConstrainedAcceleration<N>, SolveError> {
    let chol = mass_matrix.cholesky().ok_or(SolveError::MassMatrix)?;
    let free = chol.solve(forces);
    let k = constraints.len();
    if k == 0 {
        return Ok(ConstrainedAcceleration {
            qdd: free,
            lambda: DVector::zeros(0),
        });
    }
    if k > N {
        return Err(SolveError::DependentConstraints(k));
    }
    let mut t = SMatrix::<f64, N, N>::zeros();
    let mut rhs = SVector::<f64, N>::zeros();
    for i in 0..k {
        for j in 0..N {
            t[(i, j)] = constraints.jacobian[(i, j)];
        }
        rhs[i] = constraints.rhs[i];
    }
    // M̄⁻¹ Tᵀ and the Schur complement T M̄⁻¹ Tᵀ, identity on the padding.
    let m_inv_tt = chol.solve(&t.transpose());
    let mut schur = t * m_inv_tt;
    for i in k..N {
        schur[(i, i)] = 1.0;
    }
    let rhs = rhs - t * free;
    let lambda = schur
        .cholesky()
        .filter(|c| {
            // A pivot far below the matrix's scale is a dependent row.
            let l = c.l_dirty();
            let scale = (0..k).map(|i| schur[(i, i)]).fold(0.0, f64::max);
            (0..k).all(|i| l[(i, i)] * l[(i, i)] > 1e-12 * scale)
        })
        .map(|c| c.solve(&rhs))
        .ok_or(SolveError::DependentConstraints(k))?;
    let qdd = free + m_inv_tt * lambda;
    Ok(ConstrainedAcceleration {
        qdd,
        lambda: DVector::from_iterator(k, lambda.iter().take(k).copied()),
    })
}

/// [`solve`] with run-time sizes, for size-erased models (tools, the CLI):
/// `jacobian` is k × dof, `rhs` has k entries. Returns (q̈, λ).
pub fn solve_dyn(
    mass_matrix: &DMatrix<f64>,
    forces: &DVector<f64>,
    jacobian: &DMatrix<f64>,
    rhs: &DVector<f64>,
) -> Result<(DVector<f64>, DVector<f64>), SolveError> {
    let chol = mass_matrix
        .clone()
        .cholesky()
        .ok_or(SolveError::MassMatrix)?;
    let free = chol.solve(forces);
    if jacobian.nrows() == 0 {
        return Ok((free, DVector::zeros(0)));
    }
    let m_inv_tt = chol.solve(&jacobian.transpose());
    let schur = jacobian * &m_inv_tt;
    let lambda = schur
        .cholesky()
        .map(|c| c.solve(&(rhs - jacobian * &free)))
        .ok_or(SolveError::DependentConstraints(jacobian.nrows()))?;
    Ok((free + m_inv_tt * &lambda, lambda))
}
