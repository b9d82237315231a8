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
//! **Exact candidates first.** Once the active inequalities are known, the
//! lexicographic problem is a sequence of equality-constrained
//! least-squares solves in a shrinking affine set `x_p + span(Z)` (SVD of
//! the tall orientation, rank-revealing as the paper solver's null-space
//! projection): the hard equalities, the hard inequalities held at a bound,
//! then per level its rows held at a bound (one at a time: they are
//! consistent) and its violated and equality rows in the least-squares
//! sense, then the regularisation. Before a level's interior-point solve
//! such a candidate is built on the active set known so far, going on from
//! the levels met before it; if it satisfies every row and meets the level
//! exactly it is that level's optimum and the solve is skipped — a
//! feasible goal set takes no interior-point solve at all. A candidate that
//! breaks an inequality is rebuilt with the one it breaks most held, a few
//! times ([`REPAIRS`]).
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

use std::fmt;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

/// `lower ≤ a·x ≤ upper`.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub name: String,
    pub a: DVector<f64>,
    pub lower: f64,
    pub upper: f64,
}

impl Row {
    pub fn equal(name: impl Into<String>, a: DVector<f64>, value: f64) -> Self {
        Row {
            name: name.into(),
            a,
            lower: value,
            upper: value,
        }
    }

    pub fn between(name: impl Into<String>, a: DVector<f64>, lower: f64, upper: f64) -> Self {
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
    /// polished solution may be, as a fraction of it ([`polished`]).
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
type Sides = Vec<Vec<Option<Side>>>;

#[derive(Clone, Debug, Default)]
struct ActiveSet {
    hard: Vec<Option<Side>>,
    levels: Sides,
}

impl ActiveSet {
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

/// Solves the program (module doc).
pub fn solve(p: &Program, s: &Settings) -> Result<Outcome, QpError> {
    check(p)?;
    let mut fixed: Vec<Vec<f64>> = Vec::with_capacity(p.levels.len());
    let mut active = ActiveSet {
        hard: vec![None; p.hard.len()],
        levels: p.levels.iter().map(|l| vec![None; l.len()]).collect(),
    };
    let mut current: Option<DVector<f64>> = None;
    let mut solves = 0;
    let mut warnings = Vec::new();
    // The affine set of the levels met so far on `active`, while no
    // interior-point solve or repair has changed either: the next
    // candidate goes on from it.
    // The hard equalities' affine set, computed once.
    let eq = equalities(p, s);
    let eq = &eq;
    let mut base: Option<Affine> = Some(hard_set(p, &active, s, eq));
    for k in 0..p.levels.len() {
        let met = |x: &DVector<f64>, fixed: &[Vec<f64>]| {
            admissible(p, fixed, x, s) && norm(&excesses(&p.levels[k], x)) <= s.feasibility
        };
        if let Some(mut set) = base.take() {
            apply_level(p, &fixed, &active, k, &mut set, s);
            let x = regularised(p, set.clone(), s);
            if met(&x, &fixed) {
                fixed.push(excesses(&p.levels[k], &x));
                current = Some(x);
                base = Some(set);
                continue;
            }
        }
        // The repairs stay local: a constraint the tie-break of one
        // candidate broke need not bind the levels below.
        if let Some((x, _)) = repaired(p, &fixed, &active, k + 1, s, eq, met) {
            fixed.push(excesses(&p.levels[k], &x));
            current = Some(x);
            continue;
        }
        solves += 1;
        let x = match interior_point(p, &fixed, Some(k), s, &mut warnings) {
            Ok((x, held)) => {
                active.merge(&held);
                x
            }
            Err(status) => match &current {
                // Keep what the levels above gave: this level gets no say.
                Some(x) => {
                    warnings.push(format!("level {k}: {status}; kept the level above"));
                    x.clone()
                }
                None => return Err(QpError::NoSolution(status)),
            },
        };
        fixed.push(excesses(&p.levels[k], &x));
        // Re-centre the levels solved so far on the exact solution of this
        // active set when it is as good: the bands of the next solves then
        // hold around a point that meets the hard rows to rounding, so they
        // always contain one.
        let accept = |x: &DVector<f64>, fixed: &[Vec<f64>]| polished(p, fixed, x, s);
        if s.polish
            && let Some((exact, _)) = repaired(p, &fixed, &active, k + 1, s, eq, accept)
        {
            for (j, e) in fixed.iter_mut().enumerate() {
                *e = excesses(&p.levels[j], &exact);
            }
            current = Some(exact);
        } else {
            current = Some(x);
        }
    }
    // Every level met on one active set: the last candidate is the exact
    // solution, regularisation included.
    if let (Some(_), Some(x)) = (&base, &current) {
        return Ok(outcome(p, x.clone(), solves, true, warnings, s));
    }
    // The regularisation: exact on the active set if that is admissible,
    // else one more interior-point solve and its polished form.
    let all = p.levels.len();
    let accept = |x: &DVector<f64>, fixed: &[Vec<f64>]| admissible(p, fixed, x, s);
    if let Some((x, _)) = repaired(p, &fixed, &active, all, s, eq, accept) {
        return Ok(outcome(p, x, solves, true, warnings, s));
    }
    solves += 1;
    let x = match interior_point(p, &fixed, None, s, &mut warnings) {
        Ok((x, held)) => {
            active.merge(&held);
            x
        }
        Err(status) => match current {
            Some(x) => {
                warnings.push(format!("regularisation: {status}; kept the last level"));
                x
            }
            None => return Err(QpError::NoSolution(status)),
        },
    };
    if s.polish {
        // The sides the multipliers held over the levels, then those the
        // last iterate sits on.
        let accept = |x: &DVector<f64>, fixed: &[Vec<f64>]| polished(p, fixed, x, s);
        for held in [active.clone(), active_set(p, &fixed, &x, s)] {
            if let Some((x, _)) = repaired(p, &fixed, &held, all, s, eq, accept) {
                return Ok(outcome(p, x, solves, true, warnings, s));
            }
        }
    }
    Ok(outcome(p, x, solves, false, warnings, s))
}

/// How many times an exact candidate that breaks an inequality is rebuilt
/// with that inequality held at its bound.
const REPAIRS: usize = 4;

/// The exact solution of levels `0..upto` on `active`, accepted by
/// `accept`; an inequality it breaks is added to the active set at the
/// bound it passed and the solution rebuilt, up to [`REPAIRS`] times.
/// Returns it with the active set it was built on.
fn repaired(
    p: &Program,
    fixed: &[Vec<f64>],
    active: &ActiveSet,
    upto: usize,
    s: &Settings,
    eq: &Affine,
    accept: impl Fn(&DVector<f64>, &[Vec<f64>]) -> bool,
) -> Option<(DVector<f64>, ActiveSet)> {
    let mut active = active.clone();
    for _ in 0..=REPAIRS {
        let x = exact(p, fixed, &active, upto, s, eq);
        if accept(&x, fixed) {
            return Some((x, active));
        }
        if !x.iter().all(|v| v.is_finite()) || !hold_broken(p, fixed, &x, upto, s, &mut active) {
            return None;
        }
    }
    None
}

/// Adds to `active` the inequality x breaks most (hard rows, rows of the
/// solved levels met at their optimum, rows of the level being solved),
/// held at the bound it passed; false if x breaks none.
fn hold_broken(
    p: &Program,
    fixed: &[Vec<f64>],
    x: &DVector<f64>,
    upto: usize,
    s: &Settings,
    active: &mut ActiveSet,
) -> bool {
    let side = |e: f64| if e > 0.0 { Side::Upper } else { Side::Lower };
    // (excess, level, row)
    let mut worst: Option<(f64, Option<usize>, usize)> = None;
    let mut consider = |e: f64, level: Option<usize>, row: usize| {
        if worst.is_none_or(|w| e.abs() > w.0.abs()) {
            worst = Some((e, level, row));
        }
    };
    for (i, (r, held)) in p.hard.iter().zip(&active.hard).enumerate() {
        let e = r.excess(x);
        if !r.is_equality() && held.is_none() && e.abs() > s.feasibility {
            consider(e, None, i);
        }
    }
    for k in 0..upto {
        for (i, r) in p.levels[k].iter().enumerate() {
            let optimum = fixed.get(k).map_or(0.0, |e| e[i]);
            let e = r.excess(x);
            if !r.is_equality()
                && active.levels[k][i].is_none()
                && optimum.abs() <= s.band
                && e.abs() > s.band
            {
                consider(e, Some(k), i);
            }
        }
    }
    match worst {
        Some((e, None, i)) => active.hard[i] = Some(side(e)),
        Some((e, Some(k), i)) => active.levels[k][i] = Some(side(e)),
        None => return false,
    }
    true
}

fn check(p: &Program) -> Result<(), QpError> {
    let rows = p.hard.iter().chain(p.levels.iter().flatten());
    for r in rows {
        if r.a.len() != p.n {
            return Err(QpError::Size(format!(
                "row `{}` has {} coefficients; x has {}",
                r.name,
                r.a.len(),
                p.n
            )));
        }
        if !(r.a.iter().all(|v| v.is_finite()) && r.lower <= r.upper)
            || r.lower.is_nan()
            || r.upper.is_nan()
            || r.lower == f64::INFINITY
            || r.upper == f64::NEG_INFINITY
        {
            return Err(QpError::Size(format!(
                "row `{}` is not finite or has lower > upper ({} > {})",
                r.name, r.lower, r.upper
            )));
        }
    }
    if p.weights.len() != p.n {
        return Err(QpError::Size(format!(
            "{} regularisation weights; x has {}",
            p.weights.len(),
            p.n
        )));
    }
    Ok(())
}

fn excesses(rows: &[Row], x: &DVector<f64>) -> Vec<f64> {
    rows.iter().map(|r| r.excess(x)).collect()
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|e| e * e).sum::<f64>().sqrt()
}

/// The bounds a row of a solved level keeps: its optimal excess widened by
/// `band`.
fn held_bounds(row: &Row, excess: f64, band: f64) -> (f64, f64) {
    if row.is_equality() {
        let v = row.lower + excess;
        (v - band, v + band)
    } else {
        (
            row.lower - (-excess).max(0.0) - band,
            row.upper + excess.max(0.0) + band,
        )
    }
}

/// Satisfies the hard rows and keeps every solved level at its optimum.
fn admissible(p: &Program, fixed: &[Vec<f64>], x: &DVector<f64>, s: &Settings) -> bool {
    if !x.iter().all(|v| v.is_finite()) {
        return false;
    }
    if p.hard.iter().any(|r| r.excess(x).abs() > s.feasibility) {
        return false;
    }
    fixed.iter().zip(&p.levels).all(|(e, rows)| {
        rows.iter().zip(e).all(|(r, &e)| {
            let (lo, hi) = held_bounds(r, e, s.band);
            let v = r.a.dot(x);
            v >= lo && v <= hi
        })
    })
}

/// Satisfies the hard rows, and no level is worse than its interior-point
/// optimum by more than the fraction `verify` of it plus `band`: the
/// interior-point optimum of a level uses the bands of the levels above,
/// and where the limits make the problem stiff that buys it slightly more
/// than the exact optimum gets; a level the interior-point solve met stays
/// met to `band`.
fn polished(p: &Program, fixed: &[Vec<f64>], x: &DVector<f64>, s: &Settings) -> bool {
    x.iter().all(|v| v.is_finite())
        && p.hard.iter().all(|r| r.excess(x).abs() <= s.feasibility)
        && fixed
            .iter()
            .zip(&p.levels)
            .all(|(e, rows)| norm(&excesses(rows, x)) <= norm(e) * (1.0 + s.verify) + s.band)
}

/// The sides held at x: hard inequalities and rows of solved levels within
/// `active` of their (held) bound.
fn active_set(p: &Program, fixed: &[Vec<f64>], x: &DVector<f64>, s: &Settings) -> ActiveSet {
    let side = |r: &Row, lo: f64, hi: f64| {
        if r.is_equality() {
            return None;
        }
        let v = r.a.dot(x);
        if hi.is_finite() && hi - v <= s.active {
            Some(Side::Upper)
        } else if lo.is_finite() && v - lo <= s.active {
            Some(Side::Lower)
        } else {
            None
        }
    };
    ActiveSet {
        hard: p.hard.iter().map(|r| side(r, r.lower, r.upper)).collect(),
        levels: p
            .levels
            .iter()
            .enumerate()
            .map(|(k, rows)| {
                rows.iter()
                    .enumerate()
                    .map(|(i, r)| match fixed.get(k) {
                        Some(e) => {
                            let e = e[i];
                            side(r, r.lower - (-e).max(0.0), r.upper + e.max(0.0))
                        }
                        None => side(r, r.lower, r.upper),
                    })
                    .collect()
            })
            .collect(),
    }
}

/// The affine set `x + span(Z)`, Z with orthonormal columns.
#[derive(Clone)]
struct Affine {
    x: DVector<f64>,
    z: DMatrix<f64>,
}

impl Affine {
    fn new(n: usize) -> Self {
        Affine {
            x: DVector::zeros(n),
            z: DMatrix::identity(n, n),
        }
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
            let w = self.z.tr_mul(a);
            let wn = w.norm();
            if norm > 0.0 && wn > rank * norm {
                let r = b - a.dot(&self.x);
                self.x += &self.z * (&w * (r / (wn * wn)));
                self.z = crate::control::semiflat::complement(&self.z, &w);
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
            az.set_row(i, &(a.transpose() * &self.z));
            r[i] = b - a.dot(&self.x);
            largest = largest.max(a.norm());
        }
        let cut = rank * largest.max(f64::MIN_POSITIVE);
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
                    null = crate::control::semiflat::complement(&null, &w);
                }
            }
        }
        self.x += &self.z * y;
        self.z = &self.z * null;
    }
}

/// The lexicographic least-squares solution of levels `0..upto` on the
/// active set, then the regularisation (module doc). Levels below
/// `fixed.len()` are solved: their violated rows are least-squares rows at
/// the violated bound; the others held on a side are equalities there.
fn exact(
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
fn equalities(p: &Program, s: &Settings) -> Affine {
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
fn hard_set(p: &Program, active: &ActiveSet, s: &Settings, eq: &Affine) -> Affine {
    let mut set = eq.clone();
    for (r, side) in p.hard.iter().zip(&active.hard) {
        if let (false, Some(side)) = (r.is_equality(), side) {
            set.least_squares(&[(&r.a, r.bound(*side))], s.rank);
        }
    }
    set
}

/// Level k in the least-squares sense within `set` (see [`exact`]).
fn apply_level(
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
fn regularised(p: &Program, mut set: Affine, s: &Settings) -> DVector<f64> {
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

fn outcome(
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

/// Sparse rows of `A z + s = b`, by cone, each possibly tagged with the
/// side of a program row it stands for.
#[derive(Default)]
struct Rows {
    rows: Vec<SparseRow>,
}

/// (column, value) entries, b, tag.
type SparseRow = (Vec<(usize, f64)>, f64, Option<Tag>);

/// (level or None for a hard row, row, side).
type Tag = (Option<usize>, usize, Side);

impl Rows {
    fn push(
        &mut self,
        a: &DVector<f64>,
        sign: f64,
        extra: &[(usize, f64)],
        b: f64,
        tag: Option<Tag>,
    ) {
        let mut entries: Vec<(usize, f64)> = a
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != 0.0)
            .map(|(j, v)| (j, sign * v))
            .collect();
        entries.extend_from_slice(extra);
        self.rows.push((entries, b, tag));
    }

    /// `lo ≤ a·x (+ extra) ≤ hi` as up to two nonnegative rows.
    fn between(
        &mut self,
        a: &DVector<f64>,
        lo: f64,
        hi: f64,
        extra: &[(usize, f64)],
        tag: impl Fn(Side) -> Option<Tag>,
    ) {
        if hi.is_finite() {
            self.push(a, 1.0, extra, hi, tag(Side::Upper));
        }
        if lo.is_finite() {
            self.push(a, -1.0, extra, -lo, tag(Side::Lower));
        }
    }
}

fn csc(groups: &[&Rows], columns: usize) -> (CscMatrix<f64>, Vec<f64>) {
    let mut by_column: Vec<Vec<(usize, f64)>> = vec![Vec::new(); columns];
    let mut b = Vec::new();
    let mut i = 0;
    for group in groups {
        for (entries, rhs, _) in &group.rows {
            for &(j, v) in entries {
                by_column[j].push((i, v));
            }
            b.push(*rhs);
            i += 1;
        }
    }
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for column in &mut by_column {
        column.sort_by_key(|e| e.0);
        for &(r, v) in column.iter() {
            rowval.push(r);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    (CscMatrix::new(i, columns, colptr, rowval, nzval), b)
}

/// One interior-point solve: level `level` (`None`: the regularisation)
/// with the hard rows and the solved levels held (module doc). Returns x
/// and the sides it holds: an inequality whose multiplier exceeds its slack
/// (and whose slack is below `active`), the interior-point reading of
/// strict complementarity. Or why not.
fn interior_point(
    p: &Program,
    fixed: &[Vec<f64>],
    level: Option<usize>,
    s: &Settings,
    warnings: &mut Vec<String>,
) -> Result<(DVector<f64>, ActiveSet), String> {
    // The levels above are held within `band` of interior-point optima
    // (and of exact ones, which differ by about that much): where that
    // leaves no point, widen the band.
    let mut band = s.band;
    let mut last = String::new();
    for _ in 0..3 {
        match interior_point_with(p, fixed, level, s, band) {
            Ok(solved) => {
                if band > s.band {
                    warnings.push(format!(
                        "{}: band widened to {band:e}",
                        match level {
                            Some(k) => format!("level {k}"),
                            None => "regularisation".into(),
                        }
                    ));
                }
                return Ok(solved);
            }
            Err(e) => last = e,
        }
        band *= 100.0;
    }
    Err(last)
}

fn interior_point_with(
    p: &Program,
    fixed: &[Vec<f64>],
    level: Option<usize>,
    s: &Settings,
    band: f64,
) -> Result<(DVector<f64>, ActiveSet), String> {
    let n = p.n;
    let mut zero = Rows::default();
    let mut nonneg = Rows::default();
    let mut soc = Rows::default();
    for (i, r) in p.hard.iter().enumerate() {
        if r.is_equality() {
            zero.push(&r.a, 1.0, &[], r.lower, None);
        } else {
            nonneg.between(&r.a, r.lower, r.upper, &[], |side| Some((None, i, side)));
        }
    }
    for (k, (rows, e)) in p.levels.iter().zip(fixed).enumerate() {
        for (i, (r, &e)) in rows.iter().zip(e).enumerate() {
            let (lo, hi) = held_bounds(r, e, band);
            let tag = |side| (!r.is_equality()).then_some((Some(k), i, side));
            nonneg.between(&r.a, lo, hi, &[], tag);
        }
    }
    let mut columns = n;
    let mut objective = vec![0.0; n];
    let mut p_scale = 1.0;
    if let Some(k) = level {
        let rows = &p.levels[k];
        let slack: Vec<usize> = rows
            .iter()
            .map(|r| {
                if r.is_equality() {
                    usize::MAX
                } else {
                    columns += 1;
                    columns - 1
                }
            })
            .collect();
        let t = columns;
        columns += 1;
        objective.resize(columns, 0.0);
        objective[t] = 1.0;
        soc.rows.push((vec![(t, -1.0)], 0.0, None));
        for (i, (r, &v)) in rows.iter().zip(&slack).enumerate() {
            if r.is_equality() {
                soc.push(&r.a, -1.0, &[], -r.lower, None);
            } else {
                nonneg.between(&r.a, r.lower, r.upper, &[(v, -1.0)], |side| {
                    Some((Some(k), i, side))
                });
                nonneg.rows.push((vec![(v, -1.0)], 0.0, None));
                soc.rows.push((vec![(v, -1.0)], 0.0, None));
            }
        }
        p_scale = s.level_regularization;
    }
    let (a, b) = csc(&[&zero, &nonneg, &soc], columns);
    let mut cones = Vec::new();
    if !zero.rows.is_empty() {
        cones.push(SupportedConeT::ZeroConeT(zero.rows.len()));
    }
    if !nonneg.rows.is_empty() {
        cones.push(SupportedConeT::NonnegativeConeT(nonneg.rows.len()));
    }
    if !soc.rows.is_empty() {
        cones.push(SupportedConeT::SecondOrderConeT(soc.rows.len()));
    }
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..columns {
        if j < n && p.weights[j] != 0.0 {
            rowval.push(j);
            nzval.push(p_scale * p.weights[j] * p.weights[j]);
        }
        colptr.push(rowval.len());
    }
    let pm = CscMatrix::new(columns, columns, colptr, rowval, nzval);
    let settings = DefaultSettings {
        verbose: false,
        max_iter: s.max_iterations,
        tol_gap_abs: s.tolerance,
        tol_gap_rel: s.tolerance,
        tol_feas: s.tolerance,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&pm, &objective, &a, &b, &cones, settings)
        .map_err(|e| format!("clarabel setup: {e}"))?;
    solver.solve();
    let solution = &solver.solution;
    let x = DVector::from_column_slice(&solution.x[..n]);
    match solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved if x.iter().all(|v| v.is_finite()) => {}
        other => return Err(format!("clarabel ended {other:?}")),
    }
    let mut active = ActiveSet {
        hard: vec![None; p.hard.len()],
        levels: p.levels.iter().map(|l| vec![None; l.len()]).collect(),
    };
    let offset = zero.rows.len();
    for (i, (_, _, tag)) in nonneg.rows.iter().enumerate() {
        let (slack, dual) = (solution.s[offset + i], solution.z[offset + i]);
        if let Some((level, row, side)) = *tag
            && slack <= s.active
            && dual > slack
        {
            match level {
                None => active.hard[row] = Some(side),
                Some(k) => active.levels[k][row] = Some(side),
            }
        }
    }
    Ok((x, active))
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
