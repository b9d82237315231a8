//! Exact candidates: equality-constrained least squares in a shrinking
//! affine set `x_p + span(Z)` (the hard equalities, the rows held at a
//! bound, each level, the regularisation).

use nalgebra::{DMatrix, DVector};

use crate::numerics::full_rank::full_rank_least_squares;

use super::levels::{active_set, excesses, norm};
use super::{Active, ActiveSet, Outcome, Program, Settings, Side};

/// The affine set `x + span(Z)`, Z with orthonormal columns.
#[derive(Clone)]
pub(super) struct Affine {
    x: DVector<f64>,
    z: DMatrix<f64>,
    /// Z is still the identity of [`Affine::new`]: products with it are
    /// skipped (the hard equalities' solve starts there).
    whole: bool,
}

impl Affine {
    fn new(n: usize) -> Self {
        Affine {
            x: DVector::zeros(n),
            z: DMatrix::identity(n, n),
            whole: true,
        }
    }

    /// Z y.
    fn along(&self, y: &DVector<f64>) -> DVector<f64> {
        if self.whole { y.clone() } else { &self.z * y }
    }

    /// Shrinks the set to `x + span(Z N)`.
    fn restrict(&mut self, null: DMatrix<f64>) {
        self.z = if self.whole { null } else { &self.z * null };
        self.whole = false;
    }

    /// Moves x to the least-squares solution of `a_i·x = b_i` within the
    /// set, and shrinks the set to those least-squares solutions.
    fn least_squares(&mut self, rows: &[(&DVector<f64>, f64)], rank: f64) {
        let k = self.z.ncols();
        if rows.is_empty() || k == 0 {
            return;
        }
        if let [(a, b)] = rows {
            let norm = a.norm();
            let w = if self.whole {
                (*a).clone()
            } else {
                self.z.tr_mul(a)
            };
            let wn = w.norm();
            if norm > 0.0 && wn > rank * norm {
                let r = b - a.dot(&self.x);
                self.x += self.along(&(&w * (r / (wn * wn))));
                self.z = crate::numerics::complement::within(&self.z, &w);
                self.whole = false;
            }
            return;
        }
        // The SVD of the tall orientation: nalgebra's SVD of a square matrix
        // padded with zero rows can be wrong (reconstruction error 3.5e-4
        // on a 5 × 5 case met here, test below); the thin one is not.
        let m = rows.len();
        let mut az = DMatrix::zeros(m, k);
        let mut r = DVector::zeros(m);
        let mut largest: f64 = 0.0;
        for (i, (a, b)) in rows.iter().enumerate() {
            if self.whole {
                az.set_row(i, &a.transpose());
            } else {
                az.set_row(i, &(a.transpose() * &self.z));
            }
            r[i] = b - a.dot(&self.x);
            largest = largest.max(a.norm());
        }
        let cut = rank * largest.max(f64::MIN_POSITIVE);
        // Of full rank (certified), a QR gives what the SVD below would.
        if let Some((y, null)) = full_rank_least_squares(&az, &r, |_| cut) {
            self.x += self.along(&y);
            self.restrict(null);
            return;
        }
        // (σ, right vector in R^k, left vector in R^m) of AZ.
        let mut triples: Vec<(f64, DVector<f64>, DVector<f64>)> = Vec::new();
        if m >= k {
            let svd = az.svd(true, true);
            let (u, v_t) = (svd.u.expect("u"), svd.v_t.expect("v"));
            for (i, &sigma) in svd.singular_values.iter().enumerate() {
                triples.push((sigma, v_t.row(i).transpose(), u.column(i).into_owned()));
            }
        } else {
            let svd = az.transpose().svd(true, true);
            let (u, v_t) = (svd.u.expect("u"), svd.v_t.expect("v"));
            for (i, &sigma) in svd.singular_values.iter().enumerate() {
                triples.push((sigma, u.column(i).into_owned(), v_t.row(i).transpose()));
            }
        }
        let mut y = DVector::zeros(k);
        let mut null = DMatrix::identity(k, k);
        for (sigma, right, left) in &triples {
            if *sigma > cut {
                y += right * (left.dot(&r) / sigma);
                let w = null.tr_mul(right);
                if w.norm() > 0.5 && null.ncols() > 0 {
                    null = crate::numerics::complement::within(&null, &w);
                }
            }
        }
        self.x += self.along(&y);
        self.restrict(null);
    }
}

/// The lexicographic least-squares solution of levels `0..upto` on the
/// active set, then the regularisation (module doc). Levels below
/// `fixed.len()` are solved: their violated rows are least-squares rows at
/// the violated bound; the others held on a side are equalities there.
pub(super) fn exact(
    p: &Program,
    fixed: &[Vec<f64>],
    active: &ActiveSet,
    upto: usize,
    s: &Settings,
    eq: &Affine,
) -> DVector<f64> {
    let mut set = hard_set(p, active, s, eq);
    for k in 0..upto {
        apply_level(p, fixed, active, k, &mut set, s);
    }
    regularised(p, set, s)
}

/// The affine set of the hard equalities (least squares, should they be
/// inconsistent).
pub(super) fn equalities(p: &Program, s: &Settings) -> Affine {
    let mut set = Affine::new(p.n);
    let rows: Vec<(&DVector<f64>, f64)> = p
        .hard
        .iter()
        .filter(|r| r.is_equality())
        .map(|r| (&r.a, r.lower))
        .collect();
    set.least_squares(&rows, s.rank);
    set
}

/// `eq` restricted by the hard inequalities held at their bound.
pub(super) fn hard_set(p: &Program, active: &ActiveSet, s: &Settings, eq: &Affine) -> Affine {
    let mut set = eq.clone();
    for (r, side) in p.hard.iter().zip(&active.hard) {
        if let (false, Some(side)) = (r.is_equality(), side) {
            set.least_squares(&[(&r.a, r.bound(*side))], s.rank);
        }
    }
    set
}

/// Level k in the least-squares sense within `set` (see [`exact`]).
pub(super) fn apply_level(
    p: &Program,
    fixed: &[Vec<f64>],
    active: &ActiveSet,
    k: usize,
    set: &mut Affine,
    s: &Settings,
) {
    let mut held = Vec::new();
    let mut squares = Vec::new();
    for (i, r) in p.levels[k].iter().enumerate() {
        let e = fixed.get(k).map_or(0.0, |e| e[i]);
        if r.is_equality() {
            squares.push((&r.a, r.lower));
        } else if e.abs() > s.band {
            let side = if e > 0.0 { Side::Upper } else { Side::Lower };
            squares.push((&r.a, r.bound(side)));
        } else if let Some(side) = active.levels[k][i] {
            held.push((&r.a, r.bound(side)));
        }
    }
    // Rows held at a bound hold together (one at a time, a dependent one
    // skipped); the others in the least-squares sense.
    for row in held {
        set.least_squares(&[row], s.rank);
    }
    set.least_squares(&squares, s.rank);
}

/// The regularisation's minimiser in `set`.
pub(super) fn regularised(p: &Program, mut set: Affine, s: &Settings) -> DVector<f64> {
    if let Some(x) = weighted_minimiser(p, &set, s.rank) {
        return x;
    }
    let unit: Vec<DVector<f64>> = (0..p.n)
        .filter(|&i| p.weights[i] != 0.0)
        .map(|i| {
            let mut e = DVector::zeros(p.n);
            e[i] = p.weights[i];
            e
        })
        .collect();
    let rows: Vec<(&DVector<f64>, f64)> = unit.iter().map(|e| (e, 0.0)).collect();
    set.least_squares(&rows, s.rank);
    set.x
}

/// Most spread of the weights, min |w| / max |w|, for which the normal
/// equations of [`weighted_minimiser`] are used: their condition number is
/// at most the inverse square, 1e6, so they lose at most ~1e-10 relative
/// (the semi-flat solve's weights spread 1e-2).
const NORMAL_EQUATIONS_SPREAD: f64 = 1e-3;

/// `min Σ (w_i x_i)²` over `x + Z y` by its normal equations, `y = −(Zᵀ W²
/// Z)⁻¹ Zᵀ W² x`, when every weight is non-zero, they spread less than
/// [`NORMAL_EQUATIONS_SPREAD`] and more than the rank cut `rank`: Z has
/// orthonormal columns, so every singular value of W Z is at least min
/// |w|, above the cut `rank · max |w|` of the rank-revealing path, the
/// k × k matrix is positive definite and the minimiser unique — the one
/// that path finds, for one small Cholesky factorisation instead of an SVD
/// and k complement updates. `None` otherwise.
fn weighted_minimiser(p: &Program, set: &Affine, rank: f64) -> Option<DVector<f64>> {
    if set.z.ncols() == 0 {
        return Some(set.x.clone());
    }
    let (lo, hi) = p
        .weights
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(lo, hi), w| {
            (lo.min(w.abs()), hi.max(w.abs()))
        });
    let spread = NORMAL_EQUATIONS_SPREAD.max(rank);
    if !(lo > 0.0 && lo > spread * hi && hi.is_finite()) {
        return None;
    }
    let mut wz = set.z.clone();
    for (mut row, w) in wz.row_iter_mut().zip(p.weights.iter()) {
        row *= w * w;
    }
    let gram = set.z.tr_mul(&wz);
    let y = gram.cholesky()?.solve(&wz.tr_mul(&set.x));
    Some(&set.x - &set.z * y)
}

pub(super) fn outcome(
    p: &Program,
    x: DVector<f64>,
    interior_point_solves: usize,
    exact: bool,
    warnings: Vec<String>,
    s: &Settings,
) -> Outcome {
    let excess: Vec<Vec<f64>> = p.levels.iter().map(|l| excesses(l, &x)).collect();
    let fixed: Vec<Vec<f64>> = excess.clone();
    let set = active_set(p, &fixed, &x, s);
    let mut active = Vec::new();
    for (row, side) in set.hard.iter().enumerate() {
        if let Some(side) = side {
            active.push(Active {
                level: None,
                row,
                side: *side,
            });
        }
    }
    for (k, sides) in set.levels.iter().enumerate() {
        for (row, side) in sides.iter().enumerate() {
            if p.levels[k][row].is_equality() {
                continue;
            }
            let e = excess[k][row];
            let side = if e > 0.0 {
                Some(Side::Upper)
            } else if e < 0.0 {
                Some(Side::Lower)
            } else {
                *side
            };
            if let Some(side) = side {
                active.push(Active {
                    level: Some(k),
                    row,
                    side,
                });
            }
        }
    }
    Outcome {
        violation: excess.iter().map(|e| norm(e)).collect(),
        hard_excess: p
            .hard
            .iter()
            .map(|r| r.excess(&x).abs())
            .fold(0.0, f64::max),
        excess,
        active,
        x,
        interior_point_solves,
        exact,
        warnings,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn least_squares_meets_independent_rows() {
        let n = 10;
        let mut set = Affine::new(n);
        let a0: Vec<DVector<f64>> = (0..5)
            .map(|i| {
                DVector::from_fn(n, |j, _| {
                    ((i * 7 + j * 3) % 5) as f64 - 2.0 + (i == j) as u8 as f64
                })
            })
            .collect();
        let rows: Vec<(&DVector<f64>, f64)> = a0.iter().map(|a| (a, 1.0)).collect();
        set.least_squares(&rows, 1e-9);
        let a1: Vec<DVector<f64>> = (0..4)
            .map(|i| DVector::from_fn(n, |j, _| ((i * 5 + j * 2) % 7) as f64 * 0.3 - 1.0))
            .collect();
        let rows1: Vec<(&DVector<f64>, f64)> = a1.iter().map(|a| (a, 2.0)).collect();
        set.least_squares(&rows1, 1e-9);
        for (a, b) in rows.iter().chain(&rows1) {
            let r = a.dot(&set.x) - b;
            assert!(r.abs() < 1e-10, "{r}");
        }
        assert_eq!(set.z.ncols(), 1);
    }

    /// The regularisation by its normal equations is the minimiser the
    /// rank-revealing least-squares path finds, to rounding, in a set left
    /// by a few equality rows, with weights spread 1 : 0.1 : 0.01 as the
    /// semi-flat solve's are; with one weight zero, or a rank cut above
    /// the spread, it is not used.
    #[test]
    fn the_normal_equations_give_the_least_squares_minimiser() {
        let n = 9;
        let mut set = Affine::new(n);
        let a: Vec<DVector<f64>> = (0..4)
            .map(|i| DVector::from_fn(n, |j, _| ((i * 5 + j * 3) % 7) as f64 * 0.4 - 1.1))
            .collect();
        let rows: Vec<(&DVector<f64>, f64)> = a.iter().zip([0.3, -1.2, 0.7, 2.0]).collect();
        set.least_squares(&rows, 1e-10);
        let weights = DVector::from_fn(n, |i, _| [1.0, 0.1, 0.01][i % 3]);
        let p = Program {
            n,
            hard: vec![],
            levels: vec![],
            weights: weights.clone(),
        };
        let fast = weighted_minimiser(&p, &set, 1e-10).expect("every weight non-zero");
        let units: Vec<DVector<f64>> = (0..n)
            .map(|i| {
                let mut e = DVector::zeros(n);
                e[i] = weights[i];
                e
            })
            .collect();
        let unit_rows: Vec<(&DVector<f64>, f64)> = units.iter().map(|e| (e, 0.0)).collect();
        let mut slow = set.clone();
        slow.least_squares(&unit_rows, 1e-10);
        let gap = (&fast - &slow.x).amax();
        assert!(gap < 1e-12 * slow.x.amax().max(1.0), "{gap:e}");
        for (a, b) in &rows {
            assert!((a.dot(&fast) - b).abs() < 1e-12);
        }
        let mut zero = p.clone();
        zero.weights[2] = 0.0;
        assert!(weighted_minimiser(&zero, &set, 1e-10).is_none());
        // A rank cut above the spread: the rank-revealing path's business.
        assert!(weighted_minimiser(&p, &set, 0.05).is_none());
    }

    /// Four rows in a five-dimensional set, the fourth dependent (zero):
    /// the three others are met to rounding (a zero-padded square SVD
    /// missed them by 1e-8 here).
    #[test]
    fn least_squares_with_a_dependent_row() {
        let az = DMatrix::from_column_slice(
            5,
            5,
            &[
                0.5046909074903477,
                0.4693355587424241,
                0.6669299407253246,
                -2.628260946403162e-17,
                0.0,
                -0.3232258556990299,
                0.271586584715272,
                -0.024151081991599623,
                4.913976940201098e-17,
                0.0,
                0.4638274589322725,
                -0.5333071065581774,
                -0.09389007237773458,
                1.6591681370817235e-16,
                0.0,
                -0.4263424052880096,
                -0.5051396604061571,
                0.7354124410996287,
                -1.17391990225868e-16,
                0.0,
                0.33019343500064624,
                -0.4050509325474864,
                -0.030036236491624124,
                -3.211440716219954e-17,
                0.0,
            ],
        );
        let b = [
            0.05589485414918789,
            0.013728716418255975,
            0.015149786772323745,
            0.0,
        ];
        let a: Vec<DVector<f64>> = (0..4).map(|i| az.row(i).transpose()).collect();
        let rows: Vec<(&DVector<f64>, f64)> = a.iter().zip(b).collect();
        let mut set = Affine::new(5);
        set.least_squares(&rows, 1e-9);
        for (a, b) in &rows {
            assert!((a.dot(&set.x) - b).abs() < 1e-14, "{}", a.dot(&set.x) - b);
        }
        assert_eq!(set.z.ncols(), 2);
        assert!((set.z.tr_mul(&set.z) - DMatrix::<f64>::identity(2, 2)).amax() < 1e-14);
    }
}
