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

use nalgebra::{DMatrix, DVector};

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
    let t = if wide { a.transpose() } else { a.clone() };
    let (rows, r_dim) = t.shape();
    let qr = t.qr();
    let r = qr.r();
    let r_inverse = r.solve_upper_triangular(&DMatrix::identity(r_dim, r_dim))?;
    let inverse_norm = r_inverse.norm();
    // `cut` of the Frobenius norm of R (≥ σ_max): a cut relative to the
    // largest singular value is then taken conservatively.
    if !(inverse_norm.is_finite() && 1.0 / inverse_norm > cut(r.norm())) {
        return None;
    }
    // Qᵀ whole (rows × rows): its first r_dim rows are Q's thin columns,
    // the others span the complement of t's range.
    let mut q_t = DMatrix::identity(rows, rows);
    qr.q_tr_mul(&mut q_t);
    let q1_t = q_t.rows(0, r_dim);
    if wide {
        // a = Rᵀ Q1ᵀ: x = Q1 R⁻ᵀ b, null(a) = the complement.
        let x = q1_t.tr_mul(&(r_inverse.tr_mul(b)));
        let null = q_t.rows(r_dim, rows - r_dim).transpose();
        Some((x, null))
    } else {
        // a = Q1 R: x = R⁻¹ Q1ᵀ b, no null space.
        let x = r_inverse * (q1_t * b);
        Some((x, DMatrix::zeros(k, 0)))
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
