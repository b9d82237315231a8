//! Prioritized (lexicographic) least squares, the two cascades of the
//! paper's solves.
//!
//! - `prioritized`: the semi-flat solve (paper Eq. 9/11, the controller's
//!   `solver: Paper` and its delay prediction): hard rows by one QR when
//!   their rank is certified full ([`super::full_rank`]), otherwise by one
//!   SVD of the rows padded to square, then each prioritized *row* in the
//!   remaining null space, one Householder step ([`complement::within`])
//!   each.
//! - [`priority_solve`]: the pre-landing (paper Eq. 7): hard rows, then
//!   each *level* (a block of rows) as nearly as the levels above allow,
//!   an SVD of only the tall side per level ([`complement::of`]).
//!
//! They stay two functions: merged, one of them would change its numbers
//! (the padded SVD of the first was seen to lose accuracy on the second's
//! systems, see `level_step`); the pre-landing optimum is kept bit for
//! bit (the paper solve's numbers moved by rounding when
//! [`complement::within`] stopped forming its reflection).

use nalgebra::{DMatrix, DVector};

use super::complement;
use super::full_rank::full_rank_least_squares;

/// What became of one prioritized row in [`prioritized`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum RowStatus {
    Independent,
    Redundant,
    Conflicting,
}

/// Rows `a x = b` solved by priority: hard rows first (least squares with
/// the pseudo-inverse), then each prioritized row in the remaining null space.
pub(crate) struct Prioritized {
    pub x: DVector<f64>,
    pub status: Vec<RowStatus>,
    pub hard_deficiency: usize,
}

pub(crate) fn prioritized(
    hard_a: &DMatrix<f64>,
    hard_b: &DVector<f64>,
    rows: &[(DVector<f64>, f64)],
    rank_tolerance: f64,
    consistency_tolerance: f64,
) -> Prioritized {
    // Of full rank (certified), a QR gives what the SVD below would, to
    // rounding (more accurately: the padded SVD's reconstruction error was
    // measured at 5e-12 on a 3 × 7 matrix; the test below compares the
    // two paths).
    let fast = full_rank_least_squares(hard_a, hard_b, |norm| rank_tolerance * norm)
        .filter(|(x, _)| x.iter().all(|v| v.is_finite()));
    let (mut x, mut z, hard_deficiency) = match fast {
        Some((x, null)) => (x, null, 0),
        None => hard_by_svd(hard_a, hard_b, rank_tolerance),
    };
    let mut status = Vec::with_capacity(rows.len());
    for (r, rhs) in rows {
        let norm = r.norm();
        let residual = rhs - r.dot(&x);
        let w = z.tr_mul(r);
        let wn = w.norm();
        if z.ncols() > 0 && norm > 0.0 && wn > rank_tolerance * norm {
            x += &z * (&w * (residual / (wn * wn)));
            z = complement::within(&z, &w);
            status.push(RowStatus::Independent);
        } else {
            let scale = 1.0 + rhs.abs() + norm * x.amax();
            status.push(if residual.abs() <= consistency_tolerance * scale {
                RowStatus::Redundant
            } else {
                RowStatus::Conflicting
            });
        }
    }
    Prioritized {
        x,
        status,
        hard_deficiency,
    }
}

/// The hard rows of [`prioritized`] by the SVD of the rows padded to
/// square: (least-squares solution, null-space basis, rank deficiency).
fn hard_by_svd(
    hard_a: &DMatrix<f64>,
    hard_b: &DVector<f64>,
    rank_tolerance: f64,
) -> (DVector<f64>, DMatrix<f64>, usize) {
    let n = hard_a.ncols();
    let m = hard_a.nrows();
    // Padding to at least n rows makes the SVD's Vᵀ square, so the null
    // space is all of it (zero rows add zero singular values).
    let rows_padded = m.max(n);
    let mut a = DMatrix::zeros(rows_padded, n);
    a.rows_mut(0, m).copy_from(hard_a);
    let mut b = DVector::zeros(rows_padded);
    b.rows_mut(0, m).copy_from(hard_b);
    let svd = a.svd(true, true);
    let largest = svd.singular_values.max();
    let cut = rank_tolerance * largest.max(f64::MIN_POSITIVE);
    let mut x = svd.solve(&b, cut).unwrap_or_else(|_| DVector::zeros(n));
    if !x.iter().all(|v| v.is_finite()) {
        x = DVector::zeros(n);
    }
    let v_t = svd.v_t.as_ref().expect("computed");
    let null: Vec<usize> = (0..n).filter(|&i| svd.singular_values[i] <= cut).collect();
    let hard_deficiency = null.len().saturating_sub(n.saturating_sub(m));
    let mut z = DMatrix::zeros(n, null.len());
    for (k, &i) in null.iter().enumerate() {
        z.set_column(k, &v_t.row(i).transpose());
    }
    (x, z, hard_deficiency)
}

/// space of `a n` inside n: returns (n w, new n). Only tall matrices go
/// to the SVD (nalgebra's SVD of a zero-padded square matrix was seen to
/// lose accuracy).
fn level_step(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    n: &DMatrix<f64>,
    tol: f64,
) -> (DVector<f64>, DMatrix<f64>) {
    let dim = n.nrows();
    let r = n.ncols();
    if r == 0 || a.nrows() == 0 {
        return (DVector::zeros(dim), n.clone());
    }
    let bmat = a * n;
    let m = bmat.nrows();
    let mut w = DVector::zeros(r);
    let basis = if m >= r {
        // B = U Σ Vᵀ, V r × r.
        let svd = bmat.svd(true, true);
        let (u, vt) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
        let mut null = Vec::new();
        for i in 0..r {
            let s = svd.singular_values[i];
            if s > tol {
                w += vt.row(i).transpose() * (u.column(i).dot(b) / s);
            } else {
                null.push(vt.row(i).transpose());
            }
        }
        let mut basis = DMatrix::zeros(r, null.len());
        for (k, v) in null.iter().enumerate() {
            basis.set_column(k, v);
        }
        basis
    } else {
        // Bᵀ = U Σ Vᵀ (U r × m): B = V Σ Uᵀ.
        let svd = bmat.transpose().svd(true, true);
        let (u, vt) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
        let mut range = Vec::new();
        for i in 0..m {
            let s = svd.singular_values[i];
            if s > tol {
                let ui = u.column(i).into_owned();
                w += &ui * (vt.row(i).transpose().dot(b) / s);
                range.push(ui);
            }
        }
        complement::of(&range, r)
    };
    (n * w, n * basis)
}

/// Lexicographic least squares: `hard` rows exactly (in the least-squares
/// sense if inconsistent), then each level in order, each as nearly as the
/// previous ones allow, then the minimum norm. Rank decisions use the
/// relative tolerance `rel_tol` (of each level's Frobenius norm). Finite in,
/// finite out.
pub fn priority_solve(
    dim: usize,
    hard: (&DMatrix<f64>, &DVector<f64>),
    levels: &[(DMatrix<f64>, DVector<f64>)],
    rel_tol: f64,
) -> DVector<f64> {
    let mut z = DVector::zeros(dim);
    let mut n = DMatrix::identity(dim, dim);
    let all = std::iter::once((hard.0, hard.1)).chain(levels.iter().map(|(a, b)| (a, b)));
    for (a, b) in all {
        let tol = rel_tol * a.norm().max(f64::MIN_POSITIVE);
        let residual = b - a * &z;
        let (dz, next) = level_step(a, &residual, &n, tol);
        z += dz;
        n = next;
    }
    z
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(m: usize, n: usize, seed: usize) -> DMatrix<f64> {
        DMatrix::from_fn(m, n, |i, j| {
            (((i * 5 + j * 11 + seed * 3) % 13) as f64 - 6.0) / 4.0 + 2.0 * (i == j) as u8 as f64
        })
    }

    /// The hard rows' QR path (full rank certified against the relative
    /// cut `rank_tolerance · ‖R‖_F`) gives the SVD path's solution and null
    /// space, wide and tall; a deficient set goes to the SVD and reports
    /// its deficiency.
    #[test]
    fn the_qr_path_gives_the_svd_path_hard_rows() {
        for (m, n, seed) in [(6, 10, 1), (8, 8, 2), (10, 7, 3)] {
            let a = rows(m, n, seed);
            let b = DVector::from_fn(m, |i, _| 0.3 * i as f64 - 1.0);
            let (x, null) = full_rank_least_squares(&a, &b, |norm| 1e-9 * norm).expect("full rank");
            let (x_svd, null_svd, deficiency) = hard_by_svd(&a, &b, 1e-9);
            assert_eq!(deficiency, 0);
            assert!((&x - &x_svd).norm() < 1e-10 * (1.0 + x.norm()), "{m}×{n}");
            assert_eq!(null.ncols(), null_svd.ncols(), "{m}×{n}");
            let projector = |z: &DMatrix<f64>| z * z.transpose();
            assert!(
                (projector(&null) - projector(&null_svd)).amax() < 1e-10,
                "{m}×{n}"
            );
        }
        let mut a = rows(6, 10, 4);
        let doubled = a.row(1) * 2.0;
        a.set_row(5, &doubled);
        let b = DVector::from_element(6, 1.0);
        assert!(full_rank_least_squares(&a, &b, |norm| 1e-9 * norm).is_none());
        let solved = prioritized(&a, &b, &[], 1e-9, 1e-9);
        assert_eq!(solved.hard_deficiency, 1);
    }
}
