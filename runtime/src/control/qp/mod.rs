//! A strict-priority (lexicographic) least-violation program over dense
//! rows: the solver behind the constrained semi-flat update (SPEC.md §7,
//! "ours, the default"; the rows themselves are built in
//! [`crate::control::constrained`]).
//!
//! Every row reads `lower ≤ a·x ≤ upper` (an equality when the two are
//! equal, ±∞ for a missing side). The program has
//!
//! - **hard rows**, which every solution satisfies;
//! - **levels** of soft rows in priority order: level k minimises the
//!   Euclidean norm of its rows' excess (how far each `a·x` lies outside its
//!   bounds) over the solutions that keep every level above at its optimum;
//! - a final **regularisation** `min Σ (w_i x_i)²` that picks one solution
//!   among those left.
//!
//! **Why this form.** Strict priorities are what the paper's goal lists
//! mean (a goal yields only to those above it); weights several orders
//! apart would need more orders than a double, or an interior-point
//! tolerance, resolves once the softened limits and five goals are stacked.
//!
//! **One pass first.** The exact candidate of every level on the empty
//! active set (below), built in one pass, is the solution when it breaks
//! no inequality, hard or soft (`levels`, `at_once`); when it breaks one
//! hard inequality, the candidate rebuilt with that one held at its bound
//! is, if it meets every row and passes the optimality test of
//! `at_once_held`. The level loop below runs only when neither is.
//!
//! **Exact candidates first.** Once the active inequalities are known, the
//! lexicographic problem is a sequence of equality-constrained
//! least-squares solves in a shrinking affine set `x_p + span(Z)` (SVD of
//! the tall orientation, rank-revealing as the paper solver's null-space
//! projection): the hard equalities, the hard inequalities held at a bound,
//! then per level its rows held at a bound (one at a time: they are
//! consistent) and its violated and equality rows in the least-squares
//! sense, then the regularisation (by its normal equations, one Cholesky,
//! when every weight is non-zero and they spread less than 1e3:
//! `exact::weighted_minimiser`). Before a level's interior-point solve
//! such a candidate is built on the active set known so far, going on from
//! the levels met before it; if it satisfies every row and meets the level
//! exactly it is that level's optimum and the solve is skipped — a
//! feasible goal set takes no interior-point solve at all. So it is, before
//! any interior-point solve, when it satisfies every hard row and the
//! level's inequalities but not its equality rows: it is their
//! least-squares optimum over a set holding every admissible point (rows
//! consistent only to rounding, as rate goals at rest are). A candidate that
//! breaks an inequality is rebuilt with the one it breaks most held, a few
//! times (`REPAIRS`).
//!
//! **Interior-point solves (clarabel) where a level cannot be met.** Level
//! k is the second-order cone program `min t` subject to the hard rows, the
//! levels above held at their optimal excess e*_j (each row within `band`
//! of it: a small band keeps an interior for the interior-point method;
//! where it leaves none, the band is widened), and `‖v‖ ≤ t` with `v_i =
//! a_i·x − b_i` for an equality row and `v_i ≥ 0`, `lower − v_i ≤ a_i·x ≤
//! upper + v_i` for an inequality row. The optimal excess vector of a level
//! is unique (the minimum-norm point of a convex set), so holding each row
//! at e*_j is exactly "keeping the optimum of the levels above". The
//! inequalities whose multiplier exceeds their slack join the active set
//! (the union over the levels: what a level's solution in the relative
//! interior of its optimal face holds stays held below), and the levels
//! solved so far are re-centred on the exact candidate of that active set
//! when it is as good.
//!
//! **Polishing.** After the last level the exact candidate on the active
//! set replaces the interior-point solution when it satisfies every hard
//! row and no level is worse than its interior-point optimum by more than
//! the fraction `verify` (plus `band`): rows met at the optimum are then met
//! to rounding error rather than to the interior-point tolerance.
//! [`Outcome::exact`] says which one was returned.

//!
//! Files, by stage: `levels` (the level loop, repairs, the active set),
//! `exact` (exact candidates on an active set), `interior_point` (the
//! clarabel solve of one level).

mod exact;
mod interior_point;
mod levels;

use std::fmt;

use nalgebra::DVector;

pub use levels::solve;

/// A row's name, written out only where a record or an error shows it
/// (the rows are rebuilt at every update, and most names are never read).
#[derive(Clone, Debug, PartialEq)]
pub enum RowName {
    /// `kind_of` (`tau_qw`), or `kind_of_detail` (`friction_rear_tip_forward`).
    Parts {
        kind: &'static str,
        of: &'static str,
        detail: Option<&'static str>,
    },
    Text(String),
}

impl RowName {
    /// `kind_of`.
    pub fn of(kind: &'static str, of: &'static str) -> Self {
        RowName::Parts {
            kind,
            of,
            detail: None,
        }
    }

    /// `kind_of_detail`.
    pub fn detailed(kind: &'static str, of: &'static str, detail: &'static str) -> Self {
        RowName::Parts {
            kind,
            of,
            detail: Some(detail),
        }
    }
}

impl fmt::Display for RowName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RowName::Parts { kind, of, detail } => {
                write!(f, "{kind}_{of}")?;
                match detail {
                    Some(d) => write!(f, "_{d}"),
                    None => Ok(()),
                }
            }
            RowName::Text(s) => f.write_str(s),
        }
    }
}

impl From<&str> for RowName {
    fn from(s: &str) -> Self {
        RowName::Text(s.to_string())
    }
}

impl From<String> for RowName {
    fn from(s: String) -> Self {
        RowName::Text(s)
    }
}

/// `lower ≤ a·x ≤ upper`.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub name: RowName,
    pub a: DVector<f64>,
    pub lower: f64,
    pub upper: f64,
}

impl Row {
    pub fn equal(name: impl Into<RowName>, a: DVector<f64>, value: f64) -> Self {
        Row {
            name: name.into(),
            a,
            lower: value,
            upper: value,
        }
    }

    pub fn between(name: impl Into<RowName>, a: DVector<f64>, lower: f64, upper: f64) -> Self {
        Row {
            name: name.into(),
            a,
            lower,
            upper,
        }
    }

    pub fn is_equality(&self) -> bool {
        self.lower == self.upper
    }

    /// How far `a·x` lies outside [lower, upper]: positive above, negative
    /// below, zero inside.
    pub fn excess(&self, x: &DVector<f64>) -> f64 {
        let v = self.a.dot(x);
        if v > self.upper {
            v - self.upper
        } else if v < self.lower {
            v - self.lower
        } else {
            0.0
        }
    }

    /// The bound on `side`.
    fn bound(&self, side: Side) -> f64 {
        match side {
            Side::Lower => self.lower,
            Side::Upper => self.upper,
        }
    }
}

/// Which bound of a row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Side {
    Lower,
    Upper,
}

/// The program: hard rows, soft levels in priority order, regularisation.
#[derive(Clone, Debug, PartialEq)]
pub struct Program {
    pub n: usize,
    pub hard: Vec<Row>,
    pub levels: Vec<Vec<Row>>,
    /// w: the last objective is `min Σ (w_i x_i)²`.
    pub weights: DVector<f64>,
}

/// Numerical choices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Interior-point gap and feasibility tolerances (clarabel).
    pub tolerance: f64,
    /// How far a later level may move a row of an earlier one from its
    /// optimal excess, and how far the polished solution may; also the
    /// excess below which a row counts as met.
    pub band: f64,
    /// Distance to a bound below which an inequality counts as active.
    pub active: f64,
    /// Relative singular-value cut of the least-squares solves.
    pub rank: f64,
    /// Excess a hard row may have in an accepted exact solution, and the
    /// level violation below which a level counts as met exactly.
    pub feasibility: f64,
    /// How much worse than the interior-point optimum a level of the
    /// polished solution may be, as a fraction of it (`polished`).
    pub verify: f64,
    pub polish: bool,
    pub max_iterations: u32,
    /// Weight of the regularisation inside every level's interior-point
    /// solve (keeps its optimal face bounded).
    pub level_regularization: f64,
}

/// A row at or beyond one of its bounds at the solution.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Active {
    /// `None`: a hard row; `Some(k)`: a row of level k.
    pub level: Option<usize>,
    pub row: usize,
    pub side: Side,
}

/// How the solution was reached.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub x: DVector<f64>,
    /// Per level, per row: [`Row::excess`] at x.
    pub excess: Vec<Vec<f64>>,
    /// Per level: ‖excess‖₂ at x.
    pub violation: Vec<f64>,
    /// Largest excess of a hard row at x.
    pub hard_excess: f64,
    /// Inequalities at (within `active`) or beyond a bound at x.
    pub active: Vec<Active>,
    pub interior_point_solves: usize,
    /// x is the exact (least-squares) solution on an active set, not an
    /// interior-point iterate.
    pub exact: bool,
    /// Interior-point solves that failed or needed a wider band, with what
    /// was done.
    pub warnings: Vec<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum QpError {
    /// The interior-point method failed on the first level: no point
    /// satisfying the hard rows was found.
    NoSolution(String),
    Size(String),
}

impl fmt::Display for QpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            QpError::NoSolution(s) => write!(f, "no solution of the hard rows: {s}"),
            QpError::Size(s) => write!(f, "bad program: {s}"),
        }
    }
}

impl std::error::Error for QpError {}

/// Per level row: which side is held at its bound (None: neither).
pub(super) type Sides = Vec<Vec<Option<Side>>>;

#[derive(Clone, Debug, Default)]
pub(super) struct ActiveSet {
    hard: Vec<Option<Side>>,
    levels: Sides,
}

impl ActiveSet {
    /// Nothing held: the shape of `p`'s rows.
    fn none(p: &Program) -> Self {
        ActiveSet {
            hard: vec![None; p.hard.len()],
            levels: p.levels.iter().map(|l| vec![None; l.len()]).collect(),
        }
    }

    /// Adds the sides held in `other`. A level's interior-point solution
    /// lies in the relative interior of its optimal face, so what is active
    /// there stays active below; the union over the levels keeps each
    /// constraint that became active where it bound, even where a later
    /// solve leaves it by the `band` of a level above.
    fn merge(&mut self, other: &ActiveSet) {
        let join = |a: &mut Option<Side>, b: &Option<Side>| {
            if b.is_some() {
                *a = *b;
            }
        };
        for (a, b) in self.hard.iter_mut().zip(&other.hard) {
            join(a, b);
        }
        for (la, lb) in self.levels.iter_mut().zip(&other.levels) {
            for (a, b) in la.iter_mut().zip(lb) {
                join(a, b);
            }
        }
    }
}
