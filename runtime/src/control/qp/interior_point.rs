//! One level as a second-order cone program, solved by clarabel.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DVector;

use super::levels::held_bounds;
use super::{ActiveSet, Program, Settings, Side};

/// Sparse rows of `A z + s = b`, by cone, each possibly tagged with the
/// side of a program row it stands for.
#[derive(Default)]
pub(super) struct Rows {
    rows: Vec<SparseRow>,
}

/// (column, value) entries, b, tag.
pub(super) type SparseRow = (Vec<(usize, f64)>, f64, Option<Tag>);

/// (level or None for a hard row, row, side).
pub(super) type Tag = (Option<usize>, usize, Side);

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

pub(super) fn csc(groups: &[&Rows], columns: usize) -> (CscMatrix<f64>, Vec<f64>) {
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
pub(super) fn interior_point(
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

pub(super) fn interior_point_with(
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
    let mut active = ActiveSet::none(p);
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
