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

use crate::numerics::cholesky::Cholesky;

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

/// [`solve`] without rows: `M̄ q̈ = forces` (no [`ConstraintRows`] to
/// build, clear or read).
pub fn solve_free<const N: usize>(
    mass_matrix: &SMatrix<f64, N, N>,
    forces: &SVector<f64, N>,
) -> Result<ConstrainedAcceleration<N>, SolveError> {
    let mut chol = Cholesky::zeroed();
    if !chol.refactor(mass_matrix) {
        return Err(SolveError::MassMatrix);
    }
    Ok(free_solution(&chol, forces))
}

fn free_solution<const N: usize>(
    chol: &Cholesky<N>,
    forces: &SVector<f64, N>,
) -> ConstrainedAcceleration<N> {
    ConstrainedAcceleration {
        qdd: chol.solve(forces),
        lambda: SVector::zeros(),
        rows: 0,
    }
}

/// Solves paper Eq. (1) for q̈ and λ: `M̄ q̈ = forces + Fᵀ λ`, `T q̈ = rhs`.
/// `forces` is d_EOM + Q_nc.
///
/// Allocation-free: 1–8 rows run at their own size (K × N blocks); more
/// (models with N > 8) are padded to an N × N block (padding rows get an
/// identity in the Schur complement and a zero multiplier).
/// With F = T the Schur complement T M̄⁻¹ Tᵀ is factored by Cholesky,
/// otherwise by LU with partial pivoting. More than N rows are always dependent.
pub fn solve<const N: usize>(
    mass_matrix: &SMatrix<f64, N, N>,
    forces: &SVector<f64, N>,
    constraints: &ConstraintRows<N>,
) -> Result<ConstrainedAcceleration<N>, SolveError> {
    let mut chol = Cholesky::zeroed();
    if !chol.refactor(mass_matrix) {
        return Err(SolveError::MassMatrix);
    }
    let k = constraints.len();
    if k == 0 {
        return Ok(free_solution(&chol, forces));
    }
    if k > N {
        return Err(SolveError::DependentConstraints(k));
    }
    // The common row counts at their own size: the padded path below
    // costs an N-column solve and an N × N Schur complement whatever k is.
    macro_rules! at_size {
        ($($k:literal)*) => {
            match k {
                $($k if $k <= N => return solve_rows::<N, $k>(&chol, forces, constraints),)*
                _ => {}
            }
        };
    }
    at_size!(1 2 3 4 5 6 7 8);
    let free = chol.solve(forces);
    let t = &constraints.jacobian;
    // M̄⁻¹ Fᵀ and the Schur complement T M̄⁻¹ Fᵀ, identity on the padding.
    let m_inv_ft = chol.solve(&constraints.forces.transpose());
    let rhs = constraints.rhs - t * free;
    let lambda = schur_solve(t * m_inv_ft, rhs, constraints)?;
    Ok(ConstrainedAcceleration {
        qdd: free + m_inv_ft * lambda,
        lambda,
        rows: k,
    })
}

/// [`solve`] with exactly `K` rows (`K = constraints.len() ≤ N`): the same
/// range-space method on K × N blocks, through the factor's halves
/// (M̄ = U D Uᵀ, [`Cholesky`]): with `V = U⁻¹ Tᵀ`, `W = D⁻¹ U⁻¹ Fᵀ`
/// and `y = D⁻¹ U⁻¹ f`, the Schur complement T M̄⁻¹ Fᵀ is `Vᵀ W`, its
/// right-hand side `rhs − Vᵀ y`, and `q̈ = U⁻ᵀ (y + W λ)`: one forward
/// substitution per column (two for a row whose force is not itself) and
/// a single back substitution.
fn solve_rows<const N: usize, const K: usize>(
    chol: &Cholesky<N>,
    forces: &SVector<f64, N>,
    constraints: &ConstraintRows<N>,
) -> Result<ConstrainedAcceleration<N>, SolveError> {
    let t: SMatrix<f64, N, K> = constraints.jacobian.fixed_rows::<K>(0).transpose();
    let y = chol.forward(forces);
    let v: SMatrix<f64, N, K> = chol.unit_forward(&t);
    let w: SMatrix<f64, N, K> = if constraints.symmetric {
        chol.divide_by_pivots(&v)
    } else {
        chol.forward(&constraints.forces.fixed_rows::<K>(0).transpose())
    };
    let schur: SMatrix<f64, K, K> = v.transpose() * w;
    let rhs: SVector<f64, K> = constraints.rhs.fixed_rows::<K>(0) - v.transpose() * y;
    let lambda_k = factor_solve(schur, rhs, K, constraints.symmetric)
        .ok_or(SolveError::DependentConstraints(K))?;
    let mut lambda = SVector::<f64, N>::zeros();
    lambda.fixed_rows_mut::<K>(0).copy_from(&lambda_k);
    Ok(ConstrainedAcceleration {
        qdd: chol.backward(&(y + w * lambda_k)),
        lambda,
        rows: K,
    })
}

/// Solves `(T M̄⁻¹ Fᵀ) λ = rhs` for the 1 ≤ k ≤ N rows of `constraints`
/// (`schur` is T M̄⁻¹ Fᵀ, its padding zero): identity on the padding, whose
/// λ rows are zero; Cholesky when F = T, otherwise LU with partial pivoting.
/// A pivot below 1e-12 of the diagonal's scale is a dependent row.
fn schur_solve<const N: usize, const C: usize>(
    mut schur: SMatrix<f64, N, N>,
    rhs: SMatrix<f64, N, C>,
    constraints: &ConstraintRows<N>,
) -> Result<SMatrix<f64, N, C>, SolveError> {
    let k = constraints.len();
    for i in k..N {
        schur[(i, i)] = 1.0;
    }
    let mut lambda = factor_solve(schur, rhs, k, constraints.symmetric)
        .ok_or(SolveError::DependentConstraints(k))?;
    for i in k..N {
        lambda.row_mut(i).fill(0.0);
    }
    Ok(lambda)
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
        let chol = Cholesky::new(mass_matrix).ok_or(SolveError::MassMatrix)?;
        let m_inv = chol.inverse();
        let k = constraints.len();
        if k == 0 {
            return Ok(ConstrainedFactor { inverse: m_inv });
        }
        if k > N {
            return Err(SolveError::DependentConstraints(k));
        }
        // As in `solve`: the common row counts at their own size.
        macro_rules! at_size {
            ($($k:literal)*) => {
                match k {
                    $($k if $k <= N => return Self::with_rows::<$k>(m_inv, constraints),)*
                    _ => {}
                }
            };
        }
        at_size!(1 2 3 4 5 6 7 8);
        let t = &constraints.jacobian;
        let m_inv_ft = m_inv * constraints.forces.transpose();
        let t_m_inv = t * m_inv;
        let y = schur_solve(t * m_inv_ft, t_m_inv, constraints)?;
        Ok(ConstrainedFactor {
            inverse: m_inv - m_inv_ft * y,
        })
    }

    /// [`ConstrainedFactor::new`] with exactly `K` rows, on K × N blocks.
    fn with_rows<const K: usize>(
        m_inv: SMatrix<f64, N, N>,
        constraints: &ConstraintRows<N>,
    ) -> Result<Self, SolveError> {
        let t: SMatrix<f64, K, N> = constraints.jacobian.fixed_rows::<K>(0).into_owned();
        let f: SMatrix<f64, K, N> = constraints.forces.fixed_rows::<K>(0).into_owned();
        let m_inv_ft: SMatrix<f64, N, K> = m_inv * f.transpose();
        let t_m_inv: SMatrix<f64, K, N> = t * m_inv;
        let y = factor_solve(t * m_inv_ft, t_m_inv, K, constraints.symmetric)
            .ok_or(SolveError::DependentConstraints(K))?;
        Ok(ConstrainedFactor {
            inverse: m_inv - m_inv_ft * y,
        })
    }

    /// `G force`: the response with the rows held (`T x = 0`).
    // By reference: G is not copied for each product (by value the step's
    // stages each copied its 512 bytes; clippy's op_ref would have the
    // copy back).
    #[allow(clippy::op_ref)]
    pub fn response(&self, force: &SVector<f64, N>) -> SVector<f64, N> {
        &self.inverse * force
    }
}

/// `schur⁻¹ rhs` by Cholesky (`symmetric`) or LU with partial pivoting;
/// `None` when one of the first `rows` pivots is below 1e-12 of their
/// diagonal's scale (a dependent row).
fn factor_solve<const K: usize, const C: usize>(
    schur: SMatrix<f64, K, K>,
    rhs: SMatrix<f64, K, C>,
    rows: usize,
    symmetric: bool,
) -> Option<SMatrix<f64, K, C>> {
    let scale = (0..rows).map(|i| schur[(i, i)].abs()).fold(0.0, f64::max);
    if symmetric {
        Cholesky::new(&schur)
            .filter(|c| (0..rows).all(|i| c.pivot(i) > 1e-12 * scale))
            .map(|c| c.solve(&rhs))
    } else {
        lu_solve(schur, rhs, 1e-12 * scale)
    }
}

/// Solves `a x = b` (C right-hand sides) by Gaussian elimination with
/// partial pivoting (fixed size, in place); `None` when a pivot is not
/// above `tolerance`.
fn lu_solve<const N: usize, const C: usize>(
    mut a: SMatrix<f64, N, N>,
    mut b: SMatrix<f64, N, C>,
    tolerance: f64,
) -> Option<SMatrix<f64, N, C>> {
    for col in 0..N {
        let pivot = (col..N).max_by(|&i, &j| a[(i, col)].abs().total_cmp(&a[(j, col)].abs()))?;
        if a[(pivot, col)].abs() <= tolerance {
            return None;
        }
        a.swap_rows(col, pivot);
        b.swap_rows(col, pivot);
        for row in col + 1..N {
            let f = a[(row, col)] / a[(col, col)];
            if f != 0.0 {
                for c in col..N {
                    a[(row, c)] -= f * a[(col, c)];
                }
                for c in 0..C {
                    b[(row, c)] -= f * b[(col, c)];
                }
            }
        }
    }
    for c in 0..C {
        for row in (0..N).rev() {
            let mut v = b[(row, c)];
            for i in row + 1..N {
                v -= a[(row, i)] * b[(i, c)];
            }
            b[(row, c)] = v / a[(row, row)];
        }
    }
    Some(b)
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
