//! The level loop of [`solve`]: an exact candidate first, an interior-point
//! solve where it fails, the active set, the repairs and the polish.

use nalgebra::DVector;

use super::exact::{Affine, apply_level, equalities, exact, hard_set, outcome, regularised};
use super::interior_point::interior_point;
use super::{ActiveSet, Outcome, Program, QpError, Row, Settings, Side};

/// Solves the program (module doc).
pub fn solve(p: &Program, s: &Settings) -> Result<Outcome, QpError> {
    check(p)?;
    // The hard equalities' affine set, computed once.
    let eq = equalities(p, s);
    if let Some(x) = at_once(p, s, &eq) {
        return Ok(outcome(p, x, 0, true, Vec::new(), s));
    }
    by_levels(p, s, &eq)
}

/// The exact candidate of every level on the empty active set, built in
/// one pass, when it breaks no inequality (hard or soft) and meets the hard
/// equalities: it is then the program's solution (up to the rank cut of
/// the least squares, as every exact candidate). Each level's equality
/// rows are met in the least-squares sense over the least-squares solution
/// set of the hard equalities and the levels above (a set holding every
/// admissible point) and its inequality rows are met, so every level is at
/// its optimum; the regularisation is minimised over a set holding the
/// optimal face, and its minimiser is unique (weights non-zero). Where
/// the level loop takes its first branch at every level it returns this
/// point; where a level's own candidate breaks a bound that this one
/// keeps, the loop repairs or solves by interior point and returns this
/// point to the interior-point tolerance, or (a repair holding a bound the
/// optimum does not need) a worse one. What this saves is the loop's
/// candidate and admissibility test per level, and those repairs and
/// solves; when refused, its pass is the cost. Refused because it breaks
/// one hard inequality, it is rebuilt with that one held
/// ([`at_once_held`]).
fn at_once(p: &Program, s: &Settings, eq: &Affine) -> Option<DVector<f64>> {
    let active = ActiveSet::none(p);
    let x = exact(p, &[], &active, p.levels.len(), s, eq);
    meets_every_row(p, s, &x)
        .then_some(x.clone())
        .or_else(|| at_once_held(p, s, eq, &x))
}

/// The one-pass candidate `x0` of [`at_once`] breaks one hard inequality
/// c: the candidate rebuilt with c held at the bound it passed, when that
/// one meets every row and is provably the program's solution. `x0` is the
/// lexicographic optimum with every inequality dropped (R); R with c kept
/// as an inequality (R+c) has a larger feasible set and smaller level
/// values than the program P, so P's level values are lexicographically
/// at least R+c's. The held candidate x1 attains R+c's values when it
/// attains R's on every level (and the regularisation), or when at the
/// first level k where it does not, c is constant on R's optimum set of
/// the levels up to k (c's row lies in the span of the hard equalities
/// and those levels' equality rows, for the regularisation also the
/// weighted coordinates): a minimiser of R+c with c slack would be a
/// local, so global, minimiser of level k over R's set of the levels
/// above, where c keeps its value at x0, past the bound — so every
/// minimiser of R+c holds c at that bound, where x1 is the lexicographic
/// optimum of the rest. x1 meets every row, so its values in P are R+c's:
/// it is P's solution. In exact arithmetic the span test always holds
/// where x1 is worse (the held set then misses that level's relaxed
/// optimum set, on which c is therefore constant); it guards the rank and
/// band tolerances. (A knee resting on its stop, whose `held` goal pushes
/// into it by ~1e-8 g: without this each such update took three
/// interior-point solves; README.)
fn at_once_held(p: &Program, s: &Settings, eq: &Affine, x0: &DVector<f64>) -> Option<DVector<f64>> {
    if !x0.iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut broken = p
        .hard
        .iter()
        .enumerate()
        .filter(|(_, r)| !r.is_equality() && r.excess(x0).abs() > s.feasibility);
    let (c, row) = broken.next()?;
    if broken.next().is_some() {
        return None;
    }
    let mut active = ActiveSet::none(p);
    active.hard[c] = Some(if row.excess(x0) > 0.0 {
        Side::Upper
    } else {
        Side::Lower
    });
    let x1 = exact(p, &[], &active, p.levels.len(), s, eq);
    if !meets_every_row(p, s, &x1) {
        return None;
    }
    let equality_norm = |rows: &[Row], x: &DVector<f64>| {
        norm(
            &rows
                .iter()
                .filter(|r| r.is_equality())
                .map(|r| r.excess(x))
                .collect::<Vec<_>>(),
        )
    };
    let worse = (0..p.levels.len())
        .find(|&k| equality_norm(&p.levels[k], &x1) > equality_norm(&p.levels[k], x0) + s.band);
    let regularisation = |x: &DVector<f64>| x.component_mul(&p.weights).norm();
    let (upto, weighted) = match worse {
        Some(k) => (k + 1, Vec::new()),
        None if regularisation(&x1) <= regularisation(x0) + s.band => return Some(x1),
        // The regularisation is the level where x1 is worse: its optimum
        // set moves only along the unweighted coordinates.
        None => (
            p.levels.len(),
            (0..p.n)
                .filter(|&i| p.weights[i] != 0.0)
                .map(|i| DVector::from_fn(p.n, |j, _| if i == j { 1.0 } else { 0.0 }))
                .collect(),
        ),
    };
    let rows: Vec<&DVector<f64>> = p
        .hard
        .iter()
        .chain(p.levels[..upto].iter().flatten())
        .filter(|r| r.is_equality())
        .map(|r| &r.a)
        .chain(&weighted)
        .collect();
    in_row_span(&row.a, &rows, s.rank).then_some(x1)
}

/// Whether `a` lies in the span of `rows` (each normalised; singular
/// values below `rank` × the largest count as zero): its part outside
/// it within `rank` of its norm.
fn in_row_span(a: &DVector<f64>, rows: &[&DVector<f64>], rank: f64) -> bool {
    let n = a.len();
    let scale = a.norm();
    if scale == 0.0 {
        return true;
    }
    let kept: Vec<DVector<f64>> = rows
        .iter()
        .filter(|r| r.norm() > 0.0)
        .map(|r| r.normalize())
        .collect();
    if kept.is_empty() {
        return false;
    }
    let b = nalgebra::DMatrix::from_fn(kept.len(), n, |i, j| kept[i][j]);
    let svd = b.svd(false, true);
    let Some(v_t) = svd.v_t else {
        return false;
    };
    let largest = svd.singular_values.max();
    // a's component in the span: its projection on the right singular
    // vectors of the non-zero singular values.
    let mut inside = DVector::zeros(n);
    for (i, &sigma) in svd.singular_values.iter().enumerate() {
        if sigma > rank * largest {
            let v = v_t.row(i).transpose();
            inside += &v * v.dot(a);
        }
    }
    (a - inside).norm() <= rank * scale
}

/// The one-pass candidate's test: finite, every hard row and every level's
/// inequality rows met.
fn meets_every_row(p: &Program, s: &Settings, x: &DVector<f64>) -> bool {
    let hard_met = p.hard.iter().all(|r| r.excess(x).abs() <= s.feasibility);
    let inequalities_met = p
        .levels
        .iter()
        .flatten()
        .all(|r| r.is_equality() || r.excess(x).abs() <= s.feasibility);
    x.iter().all(|v| v.is_finite()) && hard_met && inequalities_met
}

/// The level loop: a candidate per level, repairs, interior-point solves
/// where a level cannot be met exactly (module doc).
fn by_levels(p: &Program, s: &Settings, eq: &Affine) -> Result<Outcome, QpError> {
    let mut fixed: Vec<Vec<f64>> = Vec::with_capacity(p.levels.len());
    let mut active = ActiveSet::none(p);
    let mut current: Option<DVector<f64>> = None;
    let mut solves = 0;
    let mut warnings = Vec::new();
    // The affine set of the levels met so far on `active`, while no
    // interior-point solve or repair has changed either: the next
    // candidate goes on from it.
    let mut base: Option<Affine> = Some(hard_set(p, &active, s, eq));
    for k in 0..p.levels.len() {
        let met = |x: &DVector<f64>, fixed: &[Vec<f64>]| {
            admissible(p, fixed, x, s) && norm(&excesses(&p.levels[k], x)) <= s.feasibility
        };
        if let Some(mut set) = base.take() {
            apply_level(p, &fixed, &active, k, &mut set, s);
            let x = regularised(p, set.clone(), s);
            if met(&x, &fixed) || least_squares_optimal(p, &fixed, k, &x, s) {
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

/// Whether the exact candidate `x` of level `k`, built while nothing is
/// held (no interior-point solve yet), is that level's optimum although it
/// does not meet it: it satisfies every hard row and keeps the levels
/// above, and none of level k's inequality rows is violated. `x` minimises
/// the level's equality rows in the least-squares sense over the hard
/// equalities and the optima of the levels above, a set that contains
/// every admissible point (up to the levels' `band`), and the inequality
/// rows add nothing at `x`, so no admissible point does better. (At rest,
/// the joint-rate goals below the body goals are one row more than the
/// freedom left and consistent only to rounding: without this each update
/// took one interior-point solve per level.)
fn least_squares_optimal(
    p: &Program,
    fixed: &[Vec<f64>],
    k: usize,
    x: &DVector<f64>,
    s: &Settings,
) -> bool {
    admissible(p, fixed, x, s)
        && p.levels[k]
            .iter()
            .filter(|r| !r.is_equality())
            .all(|r| r.excess(x).abs() <= s.feasibility)
}

/// How many times an exact candidate that breaks an inequality is rebuilt
/// with that inequality held at its bound.
pub(super) const REPAIRS: usize = 4;

/// The exact solution of levels `0..upto` on `active`, accepted by
/// `accept`; an inequality it breaks is added to the active set at the
/// bound it passed and the solution rebuilt, up to [`REPAIRS`] times.
/// Returns it with the active set it was built on.
pub(super) fn repaired(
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
pub(super) fn hold_broken(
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

pub(super) fn check(p: &Program) -> Result<(), QpError> {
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

pub(super) fn excesses(rows: &[Row], x: &DVector<f64>) -> Vec<f64> {
    rows.iter().map(|r| r.excess(x)).collect()
}

pub(super) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|e| e * e).sum::<f64>().sqrt()
}

/// The bounds a row of a solved level keeps: its optimal excess widened by
/// `band`.
pub(super) fn held_bounds(row: &Row, excess: f64, band: f64) -> (f64, f64) {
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
pub(super) fn admissible(p: &Program, fixed: &[Vec<f64>], x: &DVector<f64>, s: &Settings) -> bool {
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
pub(super) fn polished(p: &Program, fixed: &[Vec<f64>], x: &DVector<f64>, s: &Settings) -> bool {
    x.iter().all(|v| v.is_finite())
        && p.hard.iter().all(|r| r.excess(x).abs() <= s.feasibility)
        && fixed
            .iter()
            .zip(&p.levels)
            .all(|(e, rows)| norm(&excesses(rows, x)) <= norm(e) * (1.0 + s.verify) + s.band)
}

/// The sides held at x: hard inequalities and rows of solved levels within
/// `active` of their (held) bound.
pub(super) fn active_set(
    p: &Program,
    fixed: &[Vec<f64>],
    x: &DVector<f64>,
    s: &Settings,
) -> ActiveSet {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> Settings {
        Settings {
            tolerance: 1e-8,
            band: 1e-8,
            active: 1e-6,
            rank: 1e-10,
            feasibility: 1e-8,
            verify: 1e-4,
            polish: true,
            max_iterations: 100,
            level_regularization: 1e-8,
        }
    }

    /// `p` has no one-pass solution with its breaking rows held, and the
    /// level loop solves it to `x` (to 1e-6).
    fn refused_at_once_then_solved_to(p: &Program, s: &Settings, x: &[f64]) {
        assert!(at_once(p, s, &equalities(p, s)).is_none());
        let o = solve(p, s).unwrap();
        let near = o.x.iter().zip(x).all(|(a, b)| (a - b).abs() < 1e-6);
        assert!(near && o.x.len() == x.len(), "{} against {x:?}", o.x);
    }

    fn unit(n: usize, terms: &[(usize, f64)]) -> DVector<f64> {
        let mut a = DVector::zeros(n);
        for &(i, v) in terms {
            a[i] = v;
        }
        a
    }

    /// x0 + x1 + x2 = 1 (hard), x2 ≤ 10 (hard, slack); level 0: x0 = 0.2;
    /// level 1: `second` rows on x1; level 2: x2 = x0 (no freedom left).
    fn program(second: Vec<Row>) -> Program {
        let n = 3;
        Program {
            n,
            hard: vec![
                Row::equal("sum", unit(n, &[(0, 1.0), (1, 1.0), (2, 1.0)]), 1.0),
                Row::between("x2 below 10", unit(n, &[(2, 1.0)]), f64::NEG_INFINITY, 10.0),
            ],
            levels: vec![
                vec![Row::equal("x0", unit(n, &[(0, 1.0)]), 0.2)],
                second,
                vec![Row::equal("x2 = x0", unit(n, &[(2, 1.0), (0, -1.0)]), 0.0)],
            ],
            weights: DVector::from_element(n, 1e-3),
        }
    }

    /// Two equality rows of one level that disagree by 1e-6 (as the rate
    /// goals at rest do, to rounding): their least-squares solution is the
    /// level's optimum, found without an interior-point solve.
    #[test]
    fn an_unmet_level_of_equalities_is_solved_exactly() {
        let n = 3;
        let p = program(vec![
            Row::equal("x1", unit(n, &[(1, 1.0)]), 0.5),
            Row::equal("x1 again", unit(n, &[(1, 1.0)]), 0.5 + 1e-6),
        ]);
        let o = solve(&p, &settings()).unwrap();
        assert_eq!(o.interior_point_solves, 0);
        assert!(o.exact);
        let x1 = 0.5 + 0.5e-6;
        assert!((o.x[0] - 0.2).abs() < 1e-14 && (o.x[1] - x1).abs() < 1e-14);
        assert!((o.x[2] - (1.0 - 0.2 - x1)).abs() < 1e-14);
        assert!((o.violation[1] - 1e-6 / 2f64.sqrt()).abs() < 1e-14);
    }

    /// Programs whose inequalities bind nowhere (eight unknowns, hard
    /// equalities, wide hard and soft inequalities, levels of one to three
    /// equality rows; by case, the last level leaves one direction to the
    /// regularisation, takes the last one, or has none left): the one-pass
    /// candidate is what the level loop returns, to rounding, and it is
    /// taken.
    #[test]
    fn the_one_pass_candidate_is_the_level_loops_solution() {
        let n = 8;
        let row = |seed: usize| {
            DVector::from_fn(n, |j, _| (((seed * 7 + j * 5) % 11) as f64 - 5.0) / 4.0)
        };
        for case in 0..6 {
            let wide =
                |name: &str, seed: usize| Row::between(name.to_string(), row(seed), -1e3, 1e3);
            let p = Program {
                n,
                hard: vec![
                    Row::equal("e0", row(case + 1), 0.3),
                    Row::equal("e1", row(case + 2), -0.2),
                    wide("h0", case + 3),
                ],
                levels: vec![
                    vec![Row::equal("l0", row(case + 4), 1.0), wide("w0", case + 5)],
                    vec![
                        Row::equal("l1a", row(case + 6), 0.5),
                        Row::equal("l1b", row(case + 7), -0.5),
                    ],
                    // One to three rows: the regularisation decides one
                    // direction, or none.
                    (0..1 + case % 3)
                        .map(|i| Row::equal(format!("l2{i}"), row(case + 8 + i), 0.1 * i as f64))
                        .collect(),
                    vec![Row::equal("over", row(case + 11), 2.0)],
                ],
                weights: DVector::from_fn(n, |i, _| [1.0, 0.1, 0.01][i % 3]),
            };
            let s = settings();
            let eq = equalities(&p, &s);
            let once = at_once(&p, &s, &eq).expect("nothing binds");
            let looped = by_levels(&p, &s, &eq).unwrap();
            assert!(looped.exact && looped.interior_point_solves == 0);
            let gap = (&once - &looped.x).amax();
            assert!(
                gap < 1e-12 * looped.x.amax().max(1.0),
                "case {case}: {gap:e}"
            );
            assert_eq!(solve(&p, &s).unwrap().x, once);
        }
    }

    /// A bound the first level's own candidate breaks and the final one
    /// keeps (hard x0 ≤ 1; level 0 two inconsistent rows x0 + x1 = 4 and
    /// 4.001, whose candidate (2.00025, 2.00025) breaks it; level 1 x1 =
    /// 3.5): the one-pass candidate (0.5005, 3.5) is the solution, without
    /// the interior-point solve the level loop takes to the same point.
    #[test]
    fn the_one_pass_candidate_saves_the_loops_interior_point_solve() {
        let n = 2;
        let p = Program {
            n,
            hard: vec![Row::between(
                "x0 at most 1",
                unit(n, &[(0, 1.0)]),
                f64::NEG_INFINITY,
                1.0,
            )],
            levels: vec![
                vec![
                    Row::equal("sum", unit(n, &[(0, 1.0), (1, 1.0)]), 4.0),
                    Row::equal("sum again", unit(n, &[(0, 1.0), (1, 1.0)]), 4.001),
                ],
                vec![Row::equal("x1", unit(n, &[(1, 1.0)]), 3.5)],
            ],
            weights: DVector::from_element(n, 1.0),
        };
        let s = settings();
        let o = solve(&p, &s).unwrap();
        assert_eq!(o.interior_point_solves, 0);
        assert!(
            (o.x[0] - 0.5005).abs() < 1e-14 && (o.x[1] - 3.5).abs() < 1e-14,
            "{}",
            o.x
        );
        let looped = by_levels(&p, &s, &equalities(&p, &s)).unwrap();
        assert!(looped.interior_point_solves > 0);
        assert!((&looped.x - &o.x).amax() < 1e-6, "{}", looped.x);
    }

    /// A bound the unconstrained candidate breaks (x1 ≤ 0.4 in the hard
    /// rows, against x1 = 0.5 wanted): the one-pass candidate is rebuilt
    /// with the bound held, and that one is the solution (level 1 is the
    /// first it leaves worse, and the bound's row lies in the span of the
    /// rows up to it): the level loop's point, without its interior-point
    /// solves.
    #[test]
    fn a_broken_inequality_is_held_in_the_one_pass_candidate() {
        let n = 3;
        let mut p = program(vec![Row::equal("x1", unit(n, &[(1, 1.0)]), 0.5)]);
        p.hard.push(Row::between(
            "x1 at most 0.4",
            unit(n, &[(1, 1.0)]),
            f64::NEG_INFINITY,
            0.4,
        ));
        let s = settings();
        let eq = equalities(&p, &s);
        let unheld = exact(&p, &[], &ActiveSet::none(&p), p.levels.len(), &s, &eq);
        assert!(!meets_every_row(&p, &s, &unheld), "{unheld}");
        let held = at_once(&p, &s, &eq).expect("the bound held");
        assert!(
            (held[1] - 0.4).abs() < 1e-14 && (held[0] - 0.2).abs() < 1e-14,
            "{held}"
        );
        let o = solve(&p, &s).unwrap();
        assert!(o.exact && o.interior_point_solves == 0);
        assert_eq!(o.x, held);
        let looped = by_levels(&p, &s, &eq).unwrap();
        assert!(looped.interior_point_solves > 0);
        assert!((&looped.x - &o.x).amax() < 1e-6, "{}", looped.x);
    }

    /// The regularisation alone breaks the bound (hard x1 ≥ 1; level 0
    /// x0 + x1 = 0 leaves a line, whose least-norm point is the origin):
    /// held, (−1, 1) is the solution (the regularisation's optimum is one
    /// point, on which the bound is constant). Two broken bounds are not
    /// held at once: the level loop decides.
    #[test]
    fn a_bound_only_the_regularisation_breaks_is_held_and_two_are_not() {
        let n = 2;
        let mut p = Program {
            n,
            hard: vec![Row::between(
                "x1 at least 1",
                unit(n, &[(1, 1.0)]),
                1.0,
                f64::INFINITY,
            )],
            levels: vec![vec![Row::equal("sum", unit(n, &[(0, 1.0), (1, 1.0)]), 0.0)]],
            weights: DVector::from_element(n, 1.0),
        };
        let s = settings();
        let held = at_once(&p, &s, &equalities(&p, &s)).expect("the bound held");
        assert!(
            (held[0] + 1.0).abs() < 1e-14 && (held[1] - 1.0).abs() < 1e-14,
            "{held}"
        );
        p.hard.push(Row::between(
            "x0 at least 0.5",
            unit(n, &[(0, 1.0)]),
            0.5,
            f64::INFINITY,
        ));
        refused_at_once_then_solved_to(&p, &s, &[0.5, 1.0]);
    }

    /// The held candidate must meet every row: level 0 wants a = b = 0,
    /// hard a + b ≥ 1 is the one row that breaks; held, a = b = 0.5 breaks
    /// hard a ≤ 0.2, so it is refused and the level loop finds (0.2, 0.8).
    #[test]
    fn a_held_candidate_that_breaks_another_row_is_refused() {
        let n = 2;
        let p = Program {
            n,
            hard: vec![
                Row::between(
                    "a + b at least 1",
                    unit(n, &[(0, 1.0), (1, 1.0)]),
                    1.0,
                    f64::INFINITY,
                ),
                Row::between(
                    "a at most 0.2",
                    unit(n, &[(0, 1.0)]),
                    f64::NEG_INFINITY,
                    0.2,
                ),
            ],
            levels: vec![vec![
                Row::equal("a", unit(n, &[(0, 1.0)]), 0.0),
                Row::equal("b", unit(n, &[(1, 1.0)]), 0.0),
            ]],
            weights: DVector::from_element(n, 1.0),
        };
        let s = settings();
        refused_at_once_then_solved_to(&p, &s, &[0.2, 0.8]);
    }

    /// The span test: a row in the span of others, and one outside it.
    #[test]
    fn a_row_is_in_the_span_of_rows_that_make_it() {
        let n = 3;
        let (a, b) = (unit(n, &[(0, 1.0), (1, 1.0)]), unit(n, &[(1, 2.0)]));
        assert!(in_row_span(&unit(n, &[(0, 3.0)]), &[&a, &b], 1e-10));
        assert!(!in_row_span(&unit(n, &[(2, 1.0)]), &[&a, &b], 1e-10));
        assert!(!in_row_span(&unit(n, &[(0, 1.0)]), &[], 1e-10));
    }

    /// The same level with an inequality the least-squares point breaks
    /// (x1 ≤ 0.4 against x1 = 0.5): not accepted exactly; the optimum
    /// splits the difference, x1 = 0.45.
    #[test]
    fn a_level_whose_inequality_binds_is_not_taken_from_least_squares() {
        let n = 3;
        let p = program(vec![
            Row::equal("x1", unit(n, &[(1, 1.0)]), 0.5),
            Row::between(
                "x1 at most 0.4",
                unit(n, &[(1, 1.0)]),
                f64::NEG_INFINITY,
                0.4,
            ),
        ]);
        let o = solve(&p, &settings()).unwrap();
        assert!((o.x[1] - 0.45).abs() < 1e-6, "{}", o.x[1]);
        assert!((o.x[0] - 0.2).abs() < 1e-6);
    }
}
