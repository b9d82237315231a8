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

/// Active constraint rows `T q̈ = rhs`, at most N of them, fixed-size (no
/// allocation). Each row may bring its constraint force along a direction
/// other than the row itself (a sliding contact's force is n − μ s t while
/// its row is n: [`ConstraintRows::push_with_force`]).
#[derive(Clone, Copy, Debug)]
pub struct ConstraintRows<const N: usize> {
    /// T_cn in its first `len` rows.
    pub jacobian: SMatrix<f64, N, N>,
    /// The force direction of each row (F; equal to T unless a row was
    /// pushed with its own force).
    pub forces: SMatrix<f64, N, N>,
    /// d_λ in its first `len` entries.
    pub rhs: SVector<f64, N>,
    len: usize,
    symmetric: bool,
}

impl<const N: usize> ConstraintRows<N> {
    pub fn empty() -> Self {
        ConstraintRows {
            jacobian: SMatrix::zeros(),
            forces: SMatrix::zeros(),
            rhs: SVector::zeros(),
            len: 0,
            symmetric: true,
        }
    }

    /// Rows pushed (more than N are counted, not stored: always dependent).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends the rows `j q̈ = rhs` (j is r × N), each acting along itself.
    pub fn push<const R: usize>(&mut self, j: &SMatrix<f64, R, N>, rhs: &SVector<f64, R>) {
        for r in 0..R {
            self.push_row(&j.row(r).into_owned(), rhs[r]);
        }
    }

    /// Appends one row `j q̈ = rhs` whose force acts along `j`.
    pub fn push_row(&mut self, j: &SMatrix<f64, 1, N>, rhs: f64) {
        self.push_with_force(j, j, rhs);
    }

    /// Appends one row `j q̈ = rhs` whose multiplier acts along `force`.
    pub fn push_with_force(
        &mut self,
        j: &SMatrix<f64, 1, N>,
        force: &SMatrix<f64, 1, N>,
        rhs: f64,
    ) {
        if self.len < N {
            self.jacobian.set_row(self.len, j);
            self.forces.set_row(self.len, force);
            self.rhs[self.len] = rhs;
        }
        self.symmetric &= j == force;
        self.len += 1;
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
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstrainedAcceleration<const N: usize> {
    pub qdd: SVector<f64, N>,
    /// One multiplier per constraint row in its first `rows` entries.
    pub lambda: SVector<f64, N>,
    pub rows: usize,
}

/// Solves paper Eq. (1) for q̈ and λ: `M̄ q̈ = forces + Fᵀ λ`, `T q̈ = rhs`.
/// `forces` is d_EOM + Q_nc.
///
/// Allocation-free: the k ≤ N rows sit in fixed N × N storage, and only
/// their k columns of M̄⁻¹ Fᵀ and the k × k Schur complement are formed
/// (the padding's multipliers are zero). With F = T the Schur complement
/// T M̄⁻¹ Tᵀ is factored by Cholesky, otherwise by LU with partial
/// pivoting. More than N rows are always dependent.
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
            lambda: SVector::zeros(),
            rows: 0,
        });
    }
    if k > N {
        return Err(SolveError::DependentConstraints(k));
    }
    let t = &constraints.jacobian;
    // M̄⁻¹ Fᵀ in its first k columns.
    let mut m_inv_ft = SMatrix::<f64, N, N>::zeros();
    for r in 0..k {
        let mut column = constraints.forces.row(r).transpose();
        chol.solve_mut(&mut column);
        m_inv_ft.set_column(r, &column);
    }
    let mut rhs = SVector::<f64, N>::zeros();
    for i in 0..k {
        rhs[i] = constraints.rhs[i] - (0..N).map(|c| t[(i, c)] * free[c]).sum::<f64>();
    }
    let lambda = schur_solve(&schur(t, &m_inv_ft, k), rhs, constraints)?;
    let mut qdd = free;
    for r in 0..k {
        qdd += m_inv_ft.column(r) * lambda[r];
    }
    Ok(ConstrainedAcceleration {
        qdd,
        lambda,
        rows: k,
    })
}

/// The k × k Schur complement `T (M̄⁻¹ Fᵀ)` in the top left of N × N.
fn schur<const N: usize>(
    t: &SMatrix<f64, N, N>,
    m_inv_ft: &SMatrix<f64, N, N>,
    k: usize,
) -> SMatrix<f64, N, N> {
    let mut schur = SMatrix::<f64, N, N>::zeros();
    for j in 0..k {
        for i in 0..k {
            schur[(i, j)] = (0..N).map(|c| t[(i, c)] * m_inv_ft[(c, j)]).sum();
        }
    }
    schur
}

/// Solves `S λ = rhs` (C right-hand sides) on the top-left k × k block of
/// the Schur complement `S = T M̄⁻¹ Fᵀ` of the 1 ≤ k ≤ N rows of
/// `constraints`; the λ rows of the padding are zero. Cholesky when F = T,
/// otherwise LU with partial pivoting; a pivot below 1e-12 of the
/// diagonal's scale is a dependent row.
fn schur_solve<const N: usize, const C: usize>(
    schur: &SMatrix<f64, N, N>,
    mut rhs: SMatrix<f64, N, C>,
    constraints: &ConstraintRows<N>,
) -> Result<SMatrix<f64, N, C>, SolveError> {
    let k = constraints.len();
    let scale = (0..k).map(|i| schur[(i, i)].abs()).fold(0.0, f64::max);
    let solved = if constraints.symmetric {
        cholesky_solve(*schur, &mut rhs, k, 1e-12 * scale)
    } else {
        lu_solve(*schur, &mut rhs, k, 1e-12 * scale)
    };
    if !solved {
        return Err(SolveError::DependentConstraints(k));
    }
    for i in k..N {
        rhs.row_mut(i).fill(0.0);
    }
    Ok(rhs)
}

/// Solves `a x = b` on the top-left k × k block of the symmetric `a` by
/// Cholesky (in place, `b` becomes x); `false` when a pivot `l_ii²` is not
/// above `tolerance` (not positive definite, or a dependent row).
fn cholesky_solve<const N: usize, const C: usize>(
    mut a: SMatrix<f64, N, N>,
    b: &mut SMatrix<f64, N, C>,
    k: usize,
    tolerance: f64,
) -> bool {
    // L in the lower triangle of `a`.
    for j in 0..k {
        let d = a[(j, j)] - (0..j).map(|p| a[(j, p)] * a[(j, p)]).sum::<f64>();
        if !(d > tolerance) {
            return false;
        }
        let l = d.sqrt();
        a[(j, j)] = l;
        for i in j + 1..k {
            let v = a[(i, j)] - (0..j).map(|p| a[(i, p)] * a[(j, p)]).sum::<f64>();
            a[(i, j)] = v / l;
        }
    }
    for c in 0..C {
        for i in 0..k {
            let v = b[(i, c)] - (0..i).map(|p| a[(i, p)] * b[(p, c)]).sum::<f64>();
            b[(i, c)] = v / a[(i, i)];
        }
        for i in (0..k).rev() {
            let v = b[(i, c)] - (i + 1..k).map(|p| a[(p, i)] * b[(p, c)]).sum::<f64>();
            b[(i, c)] = v / a[(i, i)];
        }
    }
    true
}

/// The constrained inverse of paper Eq. (1)'s matrix, formed once for
/// many right-hand sides (the implicit stages of one additive Runge–Kutta
/// step, [`crate::sim::integrator`]): `x = G f` solves
///
/// ```text
/// [ M̄  Fᵀ ] [  x ]   [ f ]
/// [ T   0  ] [ −λ ] = [ 0 ]          G = M̄⁻¹ − M̄⁻¹ Fᵀ (T M̄⁻¹ Fᵀ)⁻¹ T M̄⁻¹
/// ```
///
/// by [`solve`]'s range-space method with the rows' right-hand sides zero
/// (`M̄` here is any symmetric positive definite matrix, e.g. M̄ plus the
/// implicit servo terms). G is kept as one N × N matrix: a response is a
/// matrix–vector product. Fixed-size, no allocation.
#[derive(Clone, Copy, Debug)]
pub struct ConstrainedFactor<const N: usize> {
    inverse: SMatrix<f64, N, N>,
}

impl<const N: usize> ConstrainedFactor<N> {
    /// Factors `mass_matrix` with the rows of `constraints` (their `rhs`
    /// is ignored); the same failures as [`solve`].
    pub fn new(
        mass_matrix: &SMatrix<f64, N, N>,
        constraints: &ConstraintRows<N>,
    ) -> Result<Self, SolveError> {
        let chol = mass_matrix.cholesky().ok_or(SolveError::MassMatrix)?;
        let m_inv = chol.inverse();
        let k = constraints.len();
        if k == 0 {
            return Ok(ConstrainedFactor { inverse: m_inv });
        }
        if k > N {
            return Err(SolveError::DependentConstraints(k));
        }
        let t = &constraints.jacobian;
        // The padding rows of T and F are zero, so are M̄⁻¹ Fᵀ's columns.
        let m_inv_ft = m_inv * constraints.forces.transpose();
        let y = schur_solve(&schur(t, &m_inv_ft, k), t * m_inv, constraints)?;
        Ok(ConstrainedFactor {
            inverse: m_inv - m_inv_ft * y,
        })
    }

    /// `G force`: the response with the rows held (`T x = 0`).
    pub fn response(&self, force: &SVector<f64, N>) -> SVector<f64, N> {
        self.inverse * force
    }
}

/// Solves `a x = b` on the top-left k × k block of `a` by Gaussian
/// elimination with partial pivoting (in place, `b` becomes x); `false`
/// when a pivot is not above `tolerance`.
fn lu_solve<const N: usize, const C: usize>(
    mut a: SMatrix<f64, N, N>,
    b: &mut SMatrix<f64, N, C>,
    k: usize,
    tolerance: f64,
) -> bool {
    for col in 0..k {
        let Some(pivot) = (col..k).max_by(|&i, &j| a[(i, col)].abs().total_cmp(&a[(j, col)].abs()))
        else {
            return false;
        };
        if !(a[(pivot, col)].abs() > tolerance) {
            return false;
        }
        a.swap_rows(col, pivot);
        b.swap_rows(col, pivot);
        for row in col + 1..k {
            let f = a[(row, col)] / a[(col, col)];
            if f != 0.0 {
                for c in col..k {
                    a[(row, c)] -= f * a[(col, c)];
                }
                for c in 0..C {
                    b[(row, c)] -= f * b[(col, c)];
                }
            }
        }
    }
    for c in 0..C {
        for row in (0..k).rev() {
            let mut v = b[(row, c)];
            for i in row + 1..k {
                v -= a[(row, i)] * b[(i, c)];
            }
            b[(row, c)] = v / a[(row, row)];
        }
    }
    true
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
