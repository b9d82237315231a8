//! Orthonormal bases of orthogonal complements, the two forms the
//! prioritized solves need ([`super::priority`]): [`within`] shrinks a
//! null-space basis by one direction (one Householder reflection, applied
//! without forming it: the paper solve's row-by-row cascade and the QP's
//! equality sets), [`of`] completes a set of orthonormal columns to all of
//! R^dim (Gram–Schmidt, the pre-landing's level cascade). They are
//! different algorithms on purpose: `of` keeps the pre-landing's numbers
//! bit for bit.

use nalgebra::{DMatrix, DVector};

/// Orthonormal basis of the part of span(Z) orthogonal to Z w (Z has
/// orthonormal columns): Z · H[:, 1..] with H the Householder reflection
/// mapping w/‖w‖ to ∓e1.
pub fn within(z: &DMatrix<f64>, w: &DVector<f64>) -> DMatrix<f64> {
    let k = w.len();
    let u = w / w.norm();
    let mut v = u;
    v[0] += if v[0] >= 0.0 { 1.0 } else { -1.0 };
    let scale = 2.0 / v.norm_squared();
    // Z H[:, 1..] = Z[:, 1..] − (Z v) (2/vᵀv) v[1..]ᵀ, without forming H.
    let zv = z * &v;
    let mut out = z.columns(1, k - 1).into_owned();
    out.ger(-scale, &zv, &v.rows(1, k - 1), 1.0);
    out
}

/// An orthonormal basis of the orthogonal complement of the orthonormal
/// columns `range` in R^dim: pivoted modified Gram–Schmidt (twice) on the
/// columns of the projector I − range rangeᵀ.
pub fn of(range: &[DVector<f64>], dim: usize) -> DMatrix<f64> {
    let want = dim.saturating_sub(range.len());
    let mut basis: Vec<DVector<f64>> = range.to_vec();
    let mut out = Vec::with_capacity(want);
    let mut candidates: Vec<DVector<f64>> = (0..dim)
        .map(|i| {
            let mut e = DVector::zeros(dim);
            e[i] = 1.0;
            e
        })
        .collect();
    for _ in 0..want {
        for c in candidates.iter_mut() {
            for _ in 0..2 {
                for v in &basis {
                    let d = v.dot(c);
                    // c − d v in place (the same rounding as `*c -= v * d`,
                    // without a temporary vector per term).
                    c.axpy(-d, v, 1.0);
                }
            }
        }
        let Some((k, _)) = candidates
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.norm().total_cmp(&y.1.norm()))
        else {
            break;
        };
        let c = candidates.swap_remove(k);
        let norm = c.norm();
        if norm < 1e-8 {
            break;
        }
        let v = c / norm;
        basis.push(v.clone());
        out.push(v);
    }
    let mut m = DMatrix::zeros(dim, out.len());
    for (k, v) in out.iter().enumerate() {
        m.set_column(k, v);
    }
    m
}
