//! A fixed-size Cholesky factor `A = L Lᵀ` for the per-step solves of paper
//! Eq. (1) ([`crate::dynamics::constrained`]). nalgebra's factor is generic
//! over storage and dimension; this one is plain loops over an array the
//! compiler unrolls for the model's N (about 3× faster at N = 8, `cargo
//! bench --bench simulate -- flow_parts`).

use nalgebra::SMatrix;

/// The factor `A = L Lᵀ` of a symmetric positive definite `N × N` matrix,
/// kept in its square-root-free form `A = U D Uᵀ` (U unit lower, `L = U
/// D^½`): no square root, and the substitutions multiply by no diagonal
/// (U's is one).
#[derive(Clone, Copy, Debug)]
pub struct Cholesky<const N: usize> {
    /// Row-major strict lower triangle of U; the diagonal unused, the strict
    /// upper triangle scratch of [`Cholesky::refactor`] (read by nothing else).
    u: [[f64; N]; N],
    /// D, the pivots.
    pivots: [f64; N],
    /// `D⁻¹`.
    inverse_pivots: [f64; N],
}

impl<const N: usize> Cholesky<N> {
    /// Factors the lower triangle of `a`; `None` unless every pivot is
    /// positive (a NaN pivot is not).
    pub fn new(a: &SMatrix<f64, N, N>) -> Option<Self> {
        let mut f = Self::zeroed();
        f.refactor(a).then_some(f)
    }

    /// A factor of nothing yet, to [`Cholesky::refactor`] in place.
    pub fn zeroed() -> Self {
        Cholesky {
            u: [[0.0; N]; N],
            pivots: [0.0; N],
            inverse_pivots: [0.0; N],
        }
    }

    /// [`Cholesky::new`] in place (a step factors several times; each copy
    /// of a returned factor showed in its profile): whether every pivot is
    /// positive; the factor is meaningless when not.
    // The loops index both triangles of the one array (clippy would have
    // each loop iterate over one of them).
    #[allow(clippy::needless_range_loop)]
    pub fn refactor(&mut self, a: &SMatrix<f64, N, N>) -> bool {
        // U in the strict lower triangle, and c[i][k] = U[i][k] d_k, the
        // unscaled entries (column k done), transposed into the strict
        // upper one, where the factor keeps nothing: no scratch array.
        let u = &mut self.u;
        for j in 0..N {
            let mut d = a[(j, j)];
            for k in 0..j {
                d -= u[k][j] * u[j][k];
            }
            if d.is_nan() || d <= 0.0 {
                return false;
            }
            self.pivots[j] = d;
            let inv = 1.0 / d;
            self.inverse_pivots[j] = inv;
            for i in j + 1..N {
                let mut s = a[(i, j)];
                for k in 0..j {
                    s -= u[k][i] * u[j][k];
                }
                u[j][i] = s;
                u[i][j] = s * inv;
            }
        }
        true
    }

    /// d_i, the i-th pivot (`L[(i, i)]²` of the square-root form).
    pub fn pivot(&self, i: usize) -> f64 {
        self.pivots[i]
    }

    /// `A⁻¹ b` for each of b's C columns.
    pub fn solve<const C: usize>(&self, b: &SMatrix<f64, N, C>) -> SMatrix<f64, N, C> {
        self.backward(&self.forward(b))
    }

    /// `D⁻¹ U⁻¹ b` for each of b's C columns (forward substitution and the
    /// pivots): with `A⁻¹ = U⁻ᵀ D⁻¹ U⁻¹`, `bᵀ A⁻¹ c = (U⁻¹ b)ᵀ D⁻¹ (U⁻¹ c)`
    /// costs one triangular solve per column; see [`Cholesky::unit_forward`].
    pub fn forward<const C: usize>(&self, b: &SMatrix<f64, N, C>) -> SMatrix<f64, N, C> {
        self.divide_by_pivots(&self.unit_forward(b))
    }

    /// `D⁻¹ z`.
    pub fn divide_by_pivots<const C: usize>(&self, z: &SMatrix<f64, N, C>) -> SMatrix<f64, N, C> {
        let mut x = *z;
        for c in 0..C {
            for i in 0..N {
                x[(i, c)] *= self.inverse_pivots[i];
            }
        }
        x
    }

    /// `U⁻¹ b` for each of b's C columns (forward substitution, unit
    /// diagonal).
    pub fn unit_forward<const C: usize>(&self, b: &SMatrix<f64, N, C>) -> SMatrix<f64, N, C> {
        let mut x = *b;
        for c in 0..C {
            for i in 0..N {
                let mut s = x[(i, c)];
                for k in 0..i {
                    s -= self.u[i][k] * x[(k, c)];
                }
                x[(i, c)] = s;
            }
        }
        x
    }

    /// `U⁻ᵀ y` for each of y's C columns (back substitution, unit diagonal):
    /// `A⁻¹ b = backward(forward(b))`.
    pub fn backward<const C: usize>(&self, y: &SMatrix<f64, N, C>) -> SMatrix<f64, N, C> {
        let mut x = *y;
        for c in 0..C {
            for i in (0..N).rev() {
                let mut s = x[(i, c)];
                for k in i + 1..N {
                    s -= self.u[k][i] * x[(k, c)];
                }
                x[(i, c)] = s;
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
        // The halves: bᵀ A⁻¹ c = (U⁻¹ b)ᵀ D⁻¹ U⁻¹ c, A⁻¹ b = U⁻ᵀ D⁻¹ U⁻¹ b.
        let c = b.map(|v| v * v - 0.3);
        let (ub, wc) = (ours.unit_forward(&b), ours.forward(&c));
        let direct = b.transpose() * theirs.solve(&c);
        assert!((ub.transpose() * wc - direct).norm() < 1e-12 * direct.norm());
        assert!((ours.backward(&ours.forward(&b)) - y).norm() < 1e-12 * y.norm());
        for i in 0..5 {
            let l = theirs.l()[(i, i)];
            assert!((ours.pivot(i) - l * l).abs() < 1e-12);
        }
    }

    #[test]
    fn a_factor_refactored_in_place_is_a_fresh_one_to_the_bit() {
        // `refactor` keeps its scratch in the upper triangle: what a
        // factor of another matrix left there must not leak into the next.
        let a = spd();
        let b = a.map(|v| v * 0.7) + SMatrix::<f64, 5, 5>::identity() * 2.0;
        let mut reused = Cholesky::new(&a).unwrap();
        assert!(reused.refactor(&b));
        let fresh = Cholesky::new(&b).unwrap();
        let rhs = SMatrix::<f64, 5, 2>::from_fn(|i, j| (i as f64 - 1.5) * (j as f64 + 0.5));
        assert_eq!(reused.solve(&rhs), fresh.solve(&rhs));
        for i in 0..5 {
            assert_eq!(reused.pivot(i).to_bits(), fresh.pivot(i).to_bits());
        }
        // And it reports an indefinite matrix as `new` does.
        let mut c = b;
        c[(4, 4)] = -3.0;
        assert!(!reused.refactor(&c));
        assert!(Cholesky::new(&c).is_none());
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
