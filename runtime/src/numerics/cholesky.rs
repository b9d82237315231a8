//! A fixed-size Cholesky factor `A = L Lᵀ` for the per-step solves of paper
//! Eq. (1) ([`crate::dynamics::constrained`]). nalgebra's factor is generic
//! over storage and dimension; this one is plain loops over an array the
//! compiler unrolls for the model's N (about 3× faster at N = 8, `cargo
//! bench --bench simulate -- flow_parts`).

use nalgebra::SMatrix;

/// The lower factor of a symmetric positive definite `N × N` matrix, with
/// its diagonal's reciprocals.
#[derive(Clone, Copy, Debug)]
pub struct Cholesky<const N: usize> {
    /// Row-major lower triangle; above the diagonal unused.
    l: [[f64; N]; N],
    inverse_diagonal: [f64; N],
}

impl<const N: usize> Cholesky<N> {
    /// Factors the lower triangle of `a`; `None` unless every pivot is
    /// positive (a NaN pivot is not).
    pub fn new(a: &SMatrix<f64, N, N>) -> Option<Self> {
        let mut l = [[0.0; N]; N];
        let mut inverse_diagonal = [0.0; N];
        for j in 0..N {
            let d = l[j][..j].iter().fold(a[(j, j)], |d, v| d - v * v);
            if d.is_nan() || d <= 0.0 {
                return None;
            }
            let d = d.sqrt();
            l[j][j] = d;
            let inv = 1.0 / d;
            inverse_diagonal[j] = inv;
            for i in j + 1..N {
                let s = l[i][..j]
                    .iter()
                    .zip(&l[j][..j])
                    .fold(a[(i, j)], |s, (x, y)| s - x * y);
                l[i][j] = s * inv;
            }
        }
        Some(Cholesky {
            l,
            inverse_diagonal,
        })
    }

    /// `L[(i, i)]²`, the i-th pivot.
    pub fn pivot(&self, i: usize) -> f64 {
        self.l[i][i] * self.l[i][i]
    }

    /// `A⁻¹ b` for each of b's C columns.
    pub fn solve<const C: usize>(&self, b: &SMatrix<f64, N, C>) -> SMatrix<f64, N, C> {
        let mut x = *b;
        for c in 0..C {
            for i in 0..N {
                let mut s = x[(i, c)];
                for k in 0..i {
                    s -= self.l[i][k] * x[(k, c)];
                }
                x[(i, c)] = s * self.inverse_diagonal[i];
            }
            for i in (0..N).rev() {
                let mut s = x[(i, c)];
                for k in i + 1..N {
                    s -= self.l[k][i] * x[(k, c)];
                }
                x[(i, c)] = s * self.inverse_diagonal[i];
            }
        }
        x
    }

    /// `A⁻¹`.
    pub fn inverse(&self) -> SMatrix<f64, N, N> {
        self.solve(&SMatrix::identity())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SMatrix;

    fn spd() -> SMatrix<f64, 5, 5> {
        let b = SMatrix::<f64, 5, 5>::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4);
        b * b.transpose() + SMatrix::identity() * 0.1
    }

    #[test]
    fn it_matches_nalgebra_and_inverts() {
        let a = spd();
        let ours = Cholesky::new(&a).unwrap();
        let theirs = a.cholesky().unwrap();
        let b = SMatrix::<f64, 5, 2>::from_fn(|i, j| (i as f64 + 1.0) * (j as f64 - 0.5));
        let (x, y) = (ours.solve(&b), theirs.solve(&b));
        assert!((x - y).norm() < 1e-12 * y.norm(), "{x} {y}");
        assert!((a * ours.inverse() - SMatrix::<f64, 5, 5>::identity()).norm() < 1e-12);
        for i in 0..5 {
            let l = theirs.l()[(i, i)];
            assert!((ours.pivot(i) - l * l).abs() < 1e-12);
        }
    }

    #[test]
    fn it_refuses_indefinite_and_nan_matrices() {
        let mut a = spd();
        a[(2, 2)] = -1.0;
        assert!(Cholesky::new(&a).is_none());
        let mut a = spd();
        a[(3, 1)] = f64::NAN;
        a[(1, 3)] = f64::NAN;
        assert!(Cholesky::new(&a).is_none());
    }
}
