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
pub fn solve<const N: usize>(
    mass_matrix: &SMatrix<f64, N, N>,
    forces: &SVector<f64, N>,
    constraints: &ConstraintRows<N>,
) -> Result<ConstrainedAcceleration<N>, SolveError> {
    let chol = mass_matrix.cholesky().ok_or(SolveError::MassMatrix)?;
    let free = chol.solve(forces);
    if constraints.is_empty() {
        return Ok(ConstrainedAcceleration {
            qdd: free,
            lambda: DVector::zeros(0),
        });
    }
    let t = &constraints.jacobian;
    // M̄⁻¹ Tᵀ, column by column.
    let mut m_inv_tt = DMatrix::zeros(N, t.nrows());
    for (i, row) in t.row_iter().enumerate() {
        let col = SVector::<f64, N>::from_iterator(row.iter().copied());
        m_inv_tt.set_column(i, &chol.solve(&col));
    }
    let schur = t * &m_inv_tt;
    let rhs = &constraints.rhs - t * DVector::from_column_slice(free.as_slice());
    let lambda = schur
        .cholesky()
        .map(|c| c.solve(&rhs))
        .ok_or(SolveError::DependentConstraints(t.nrows()))?;
    let correction = &m_inv_tt * &lambda;
    let qdd = free + SVector::<f64, N>::from_column_slice(correction.as_slice());
    Ok(ConstrainedAcceleration { qdd, lambda })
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
