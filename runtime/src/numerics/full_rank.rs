//! Least squares by Householder QR where the rank is certified full: the
//! fast path of the rank-revealing SVD solves ([`super::priority`], the
//! QP's equality sets). For an m × k matrix A of full rank the minimum-norm
//! least-squares solution and an orthonormal basis of A's null space are
//! those the SVD gives (the same vector and the same subspace, to
//! rounding), for a QR of the tall orientation (A or Aᵀ) instead of an SVD.
//!
//! Full rank is certified, not guessed from R's diagonal: with A's
//! nonzero singular values those of R, `σ_min(A) = 1 / ‖R⁻¹‖₂ ≥ 1 /
//! ‖R⁻¹‖_F`, so `1 / ‖R⁻¹‖_F > cut` proves every singular value above the
//! rank cut the SVD path would apply: whenever this path answers, the SVD
//! would have found full rank too. Anything short of that proof — a rank-deficient or nearly
//! deficient A — returns `None`, and the caller takes the SVD.
//!
//! The QR is ours (`Householder`): nalgebra's offers products with Qᵀ
//! only, so the null space (Q's last columns) was read off the whole Qᵀ;
//! here Q is applied to just the columns wanted, 5 of 17 for the delay
//! prediction's rows.

use nalgebra::{DMatrix, DVector, Dim, Dyn, Matrix, StorageMut};

/// The minimum-norm least-squares solution of `a x = b` and an orthonormal
/// basis of `a`'s null space (k × (k − m) for a wide a, k × 0 for a tall
/// one) when every singular value of `a` provably exceeds `cut` (module
/// doc); `None` otherwise, or for an empty or non-finite `a`.
pub fn full_rank_least_squares(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    cut: impl FnOnce(f64) -> f64,
) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let (m, k) = a.shape();
    if m == 0 || k == 0 {
        return None;
    }
    // The tall orientation: t = Q R, t = a (tall) or aᵀ (wide).
    let wide = m < k;
    let qr = Householder::new(if wide { a.transpose() } else { a.clone() });
    let r_inverse = qr.r_inverse()?;
    let inverse_norm = r_inverse.norm();
    // `cut` of the Frobenius norm of R (≥ σ_max): a cut relative to the
    // largest singular value is then taken conservatively.
    if !(inverse_norm.is_finite() && 1.0 / inverse_norm > cut(qr.r_norm())) {
        return None;
    }
    let (rows, cols) = qr.t.shape();
    if wide {
        // a = Rᵀ Q1ᵀ: x = Q1 R⁻ᵀ b, null(a) = Q's last columns.
        let mut x = DVector::zeros(rows);
        x.rows_mut(0, cols).copy_from(&r_inverse.tr_mul(b));
        qr.q_mul(&mut x);
        let mut null = DMatrix::zeros(rows, rows - cols);
        for c in 0..rows - cols {
            null[(cols + c, c)] = 1.0;
        }
        qr.q_mul(&mut null);
        Some((x, null))
    } else {
        // a = Q1 R: x = R⁻¹ Q1ᵀ b, no null space.
        let mut y = b.clone();
        qr.q_tr_mul(&mut y);
        let x = r_inverse * y.rows(0, cols);
        Some((x, DMatrix::zeros(k, 0)))
    }
}

/// `t = Q R` for a tall t (rows ≥ cols) by Householder reflections kept
/// unformed: column j of `t` holds R above the diagonal and, from the
/// diagonal down, the reflection's vector v_j (`H_j = I − β_j v_j v_jᵀ`,
/// `Q = H_0 … H_{cols−1}`). Applying Q to only the columns wanted (the
/// null space's, a solution's) is what this saves over forming Qᵀ whole.
struct Householder {
    t: DMatrix<f64>,
    beta: Vec<f64>,
    /// R's diagonal.
    diagonal: Vec<f64>,
}

impl Householder {
    fn new(mut t: DMatrix<f64>) -> Self {
        let (rows, cols) = t.shape();
        let mut beta = vec![0.0; cols];
        let mut diagonal = vec![0.0; cols];
        for j in 0..cols {
            let norm = t.view((j, j), (rows - j, 1)).norm();
            if norm == 0.0 || !norm.is_finite() {
                diagonal[j] = if norm.is_finite() { 0.0 } else { f64::NAN };
                continue;
            }
            let alpha = if t[(j, j)] >= 0.0 { -norm } else { norm };
            t[(j, j)] -= alpha;
            let v_norm_squared = t.view((j, j), (rows - j, 1)).norm_squared();
            beta[j] = 2.0 / v_norm_squared;
            diagonal[j] = alpha;
            for c in j + 1..cols {
                let dot: f64 = (j..rows).map(|i| t[(i, j)] * t[(i, c)]).sum();
                let f = beta[j] * dot;
                for i in j..rows {
                    t[(i, c)] -= f * t[(i, j)];
                }
            }
        }
        Householder { t, beta, diagonal }
    }

    /// R's entry (i, c), i ≤ c.
    fn r(&self, i: usize, c: usize) -> f64 {
        if i == c {
            self.diagonal[i]
        } else {
            self.t[(i, c)]
        }
    }

    /// ‖R‖_F.
    fn r_norm(&self) -> f64 {
        let cols = self.t.ncols();
        (0..cols)
            .flat_map(|c| (0..=c).map(move |i| (i, c)))
            .map(|(i, c)| self.r(i, c).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// R⁻¹ by back substitution; `None` for a zero or non-finite pivot.
    fn r_inverse(&self) -> Option<DMatrix<f64>> {
        let cols = self.t.ncols();
        if self.diagonal.iter().any(|d| *d == 0.0 || !d.is_finite()) {
            return None;
        }
        let mut inverse = DMatrix::zeros(cols, cols);
        for c in 0..cols {
            for i in (0..=c).rev() {
                let mut s = if i == c { 1.0 } else { 0.0 };
                for l in i + 1..=c {
                    s -= self.r(i, l) * inverse[(l, c)];
                }
                inverse[(i, c)] = s / self.diagonal[i];
            }
        }
        Some(inverse)
    }

    /// `H_j y` for each column of y.
    fn reflect<C: Dim, S: StorageMut<f64, Dyn, C>>(
        &self,
        j: usize,
        y: &mut Matrix<f64, Dyn, C, S>,
    ) {
        let rows = self.t.nrows();
        if self.beta[j] == 0.0 {
            return;
        }
        for c in 0..y.ncols() {
            let dot: f64 = (j..rows).map(|i| self.t[(i, j)] * y[(i, c)]).sum();
            let f = self.beta[j] * dot;
            for i in j..rows {
                y[(i, c)] -= f * self.t[(i, j)];
            }
        }
    }

    /// `y ← Q y`.
    fn q_mul<C: Dim, S: StorageMut<f64, Dyn, C>>(&self, y: &mut Matrix<f64, Dyn, C, S>) {
        for j in (0..self.t.ncols()).rev() {
            self.reflect(j, y);
        }
    }

    /// `y ← Qᵀ y`.
    fn q_tr_mul<C: Dim, S: StorageMut<f64, Dyn, C>>(&self, y: &mut Matrix<f64, Dyn, C, S>) {
        for j in 0..self.t.ncols() {
            self.reflect(j, y);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matrix(m: usize, k: usize, seed: usize) -> DMatrix<f64> {
        DMatrix::from_fn(m, k, |i, j| {
            (((i * 7 + j * 13 + seed * 5) % 17) as f64 - 8.0) / 5.0 + (i == j) as u8 as f64
        })
    }

    /// The minimum-norm solution and the null-space projector by the normal
    /// equations (the test matrices are well conditioned).
    fn by_normal_equations(a: &DMatrix<f64>, b: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>) {
        let (m, k) = a.shape();
        if m < k {
            let gram = (a * a.transpose()).try_inverse().unwrap();
            let x = a.transpose() * (&gram * b);
            let projector = DMatrix::identity(k, k) - a.transpose() * gram * a;
            (x, projector)
        } else {
            let gram = a.tr_mul(a).try_inverse().unwrap();
            (gram * a.tr_mul(b), DMatrix::zeros(k, k))
        }
    }

    #[test]
    fn it_gives_the_minimum_norm_solution_and_null_space_of_wide_and_tall_matrices() {
        for (m, k, seed) in [(3, 7, 1), (12, 17, 2), (5, 5, 3), (9, 4, 4), (1, 6, 5)] {
            let a = matrix(m, k, seed);
            let b = DVector::from_fn(m, |i, _| (i as f64 * 0.37).sin());
            let (x, null) = full_rank_least_squares(&a, &b, |_| 1e-10).expect("full rank");
            let (x_ref, projector) = by_normal_equations(&a, &b);
            assert!(
                (&x - &x_ref).norm() < 1e-12 * (1.0 + x_ref.norm()),
                "{m}×{k}: x"
            );
            assert_eq!(null.ncols(), k.saturating_sub(m), "{m}×{k}: null dimension");
            let identity = DMatrix::<f64>::identity(null.ncols(), null.ncols());
            assert!(
                (null.tr_mul(&null) - identity).amax() < 1e-13,
                "{m}×{k}: orthonormal"
            );
            assert!((&a * &null).amax() < 1e-13, "{m}×{k}: in the null space");
            assert!(
                (&null * null.transpose() - projector).amax() < 1e-12,
                "{m}×{k}: the same"
            );
        }
    }

    /// A zero row (wide) or column (tall), or a non-finite entry, gives
    /// a zero or non-finite pivot in the reflections: no answer, the SVD's
    /// business.
    #[test]
    fn a_zero_or_non_finite_line_is_left_to_the_svd() {
        let mut wide = matrix(3, 6, 7);
        wide.row_mut(1).fill(0.0);
        assert!(full_rank_least_squares(&wide, &DVector::zeros(3), |_| 0.0).is_none());
        let mut tall = matrix(6, 3, 8);
        tall.column_mut(2).fill(0.0);
        assert!(full_rank_least_squares(&tall, &DVector::zeros(6), |_| 0.0).is_none());
        let mut bad = matrix(3, 6, 9);
        bad[(0, 4)] = f64::NAN;
        assert!(full_rank_least_squares(&bad, &DVector::zeros(3), |_| 0.0).is_none());
    }

    #[test]
    fn a_deficient_or_nearly_deficient_matrix_is_left_to_the_svd() {
        let mut a = matrix(4, 8, 6);
        let row = a.row(0).into_owned();
        a.set_row(3, &(row * 2.0));
        let b = DVector::from_element(4, 1.0);
        assert!(full_rank_least_squares(&a, &b, |_| 1e-10).is_none());
        // Independent, but a singular value below the cut.
        let mut near = a.clone();
        near[(3, 5)] += 1e-9;
        assert!(full_rank_least_squares(&near, &b, |_| 1e-6).is_none());
        assert!(full_rank_least_squares(&near, &b, |_| 1e-14).is_some());
        assert!(
            full_rank_least_squares(&DMatrix::zeros(0, 3), &DVector::zeros(0), |_| 0.0).is_none()
        );
    }
}
