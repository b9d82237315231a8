//! The exact solve of a [`Problem`]: active-set assignments enumerated in
//! order of their distance from the guess, each a square linear system,
//! the first consistent one taken (module doc of [`super`]).

use std::borrow::Cow;

use nalgebra::{DMatrix, DVector};

use super::*;

/// The statuses a contact may take, engaged ones first (among assignments
/// at the same distance from the guess, a contact that stays on the ground
/// is preferred: an impact without collision in a Painlevé case, rather
/// than the zero impulse that is also consistent at v_n = 0).
fn contact_options(c: &ContactRows) -> Vec<ContactStatus> {
    let mu = c.friction.coefficient();
    if c.held {
        return vec![ContactStatus::Stick];
    }
    let mut options = match c.tangential {
        // Unlimited friction cannot slide: the tip sticks (its tangential
        // velocity is the drift the caller corrects).
        _ if mu.is_infinite() => vec![ContactStatus::Stick],
        Tangential::Sliding(s) => vec![ContactStatus::Slide(s.signum())],
        Tangential::Free if mu == 0.0 => vec![ContactStatus::Slide(1.0)],
        Tangential::Free => vec![
            ContactStatus::Stick,
            ContactStatus::Slide(1.0),
            ContactStatus::Slide(-1.0),
        ],
    };
    options.push(ContactStatus::Separated);
    options
}

/// Calls `visit` on every assignment (one option index per position),
/// ordered by the number of positions that differ from `guess`, until it
/// returns true or [`MAX_TRIES`] were visited. Returns how many were.
fn by_distance(
    counts: &[usize],
    guess: &[usize],
    mut visit: impl FnMut(&[usize]) -> bool,
) -> usize {
    /// Every assignment that differs from `current` at exactly `d`
    /// positions at or after `from`.
    fn walk(
        counts: &[usize],
        current: &mut Vec<usize>,
        from: usize,
        d: usize,
        visited: &mut usize,
        visit: &mut dyn FnMut(&[usize]) -> bool,
    ) -> bool {
        if d == 0 {
            *visited += 1;
            return visit(current) || *visited >= MAX_TRIES;
        }
        for pos in from..counts.len() {
            if counts.len() - pos < d {
                break;
            }
            let keep = current[pos];
            for option in (0..counts[pos]).filter(|&o| o != keep) {
                current[pos] = option;
                if walk(counts, current, pos + 1, d - 1, visited, visit) {
                    current[pos] = keep;
                    return true;
                }
            }
            current[pos] = keep;
        }
        false
    }
    let mut current = guess.to_vec();
    let mut visited = 0;
    for d in 0..=counts.len() {
        if walk(counts, &mut current, 0, d, &mut visited, &mut visit) {
            break;
        }
    }
    visited
}

/// M̄⁻¹ applied to each row, computed once per problem.
struct Inverted {
    normal: Vec<DVector<f64>>,
    tangent: Vec<DVector<f64>>,
    limit: Vec<DVector<f64>>,
    bilateral: Vec<DVector<f64>>,
}

/// A closed row of one assignment: the row, its offset, and the force
/// column M̄⁻¹ Fᵀ it brings (borrowed from [`Inverted`] unless a sliding
/// contact's mixes two: an assignment tried allocates only what it adds).
struct Closed<'a> {
    row: &'a DVector<f64>,
    offset: f64,
    force: Cow<'a, DVector<f64>>,
}

/// The outcome of one assignment before the check.
struct Trial {
    solution: Solution,
    /// Largest relative violation and the rows it is on.
    violation: f64,
    rows: Vec<Row>,
}

impl Problem {
    /// Solves the problem, trying assignments in order of distance from
    /// `guess`. Without a consistent assignment under μ = ∞ (`NoSlip`),
    /// solves again with those contacts slipping freely ([`NO_SLIP_FALLBACK`]).
    pub fn solve(&self, guess: &Guess) -> Result<Solution, Inconsistent> {
        self.solve_with(guess, false)
    }

    /// [`Problem::solve`] with the condition `w ≥ 0` of separated contacts
    /// and inactive limits dropped: the assignment nearest the guess that
    /// is consistent but for rows released into their constraint (w < 0,
    /// λ = 0), whose arrival an impact then resolves (ours: the last resort
    /// of a Painlevé case, README). Releasing every row qualifies unless a
    /// contact is held or rows are bilateral (those stay closed), so this
    /// fails only there or on dependent rows. With release allowed, μ = ∞
    /// contacts are not retried at [`NO_SLIP_FALLBACK`]: a release wins.
    pub fn solve_releasing(&self, guess: &Guess) -> Result<Solution, Inconsistent> {
        self.solve_with(guess, true)
    }

    fn solve_with(&self, guess: &Guess, release: bool) -> Result<Solution, Inconsistent> {
        match self.enumerate(guess, release) {
            Err(e) if self.contacts.iter().any(|c| c.friction == Friction::NoSlip) => {
                let mut limit = self.clone();
                for c in &mut limit.contacts {
                    if c.friction == Friction::NoSlip {
                        c.friction = Friction::Coulomb(NO_SLIP_FALLBACK);
                    }
                }
                limit.enumerate(guess, release).map_err(|_| e)
            }
            result => result,
        }
    }

    fn enumerate(&self, guess: &Guess, release: bool) -> Result<Solution, Inconsistent> {
        let chol = self.mass.clone().cholesky().ok_or(Inconsistent {
            tried: 0,
            rows: Vec::new(),
            violation: f64::INFINITY,
            best: None,
        })?;
        let inv = Inverted {
            normal: self
                .contacts
                .iter()
                .map(|c| chol.solve(&c.normal))
                .collect(),
            tangent: self
                .contacts
                .iter()
                .map(|c| chol.solve(&c.tangent))
                .collect(),
            limit: self.limits.iter().map(|l| chol.solve(&l.row)).collect(),
            bilateral: self.bilateral.iter().map(|l| chol.solve(&l.row)).collect(),
        };
        let options: Vec<Vec<ContactStatus>> = self.contacts.iter().map(contact_options).collect();
        let mut counts: Vec<usize> = options.iter().map(Vec::len).collect();
        counts.extend(std::iter::repeat_n(2, self.limits.len()));
        let mut start: Vec<usize> = options
            .iter()
            .zip(&guess.contacts)
            .map(|(o, g)| o.iter().position(|s| s == g).unwrap_or(0))
            .collect();
        start.resize(self.contacts.len(), 0);
        start.extend(
            (0..self.limits.len())
                .map(|k| usize::from(guess.limits.get(k).copied().unwrap_or(true))),
        );
        let scale_w = self.value_scale();
        // The λ that would change a row value by scale_w: the floor of the
        // λ scale (so that λ ≈ 0 is judged against what matters).
        let mobility = inv
            .normal
            .iter()
            .zip(&self.contacts)
            .map(|(m, c)| c.normal.dot(m))
            .chain(
                inv.limit
                    .iter()
                    .zip(&self.limits)
                    .map(|(m, l)| l.row.dot(m)),
            )
            .fold(1e-300, f64::max);
        let scales = (scale_w, scale_w / mobility);
        let mut best: Option<Trial> = None;
        let mut accepted: Option<Solution> = None;
        let tried = by_distance(&counts, &start, |assignment| {
            let statuses: Vec<ContactStatus> =
                options.iter().zip(assignment).map(|(o, &i)| o[i]).collect();
            let active: Vec<bool> = assignment[self.contacts.len()..]
                .iter()
                .map(|&i| i == 1)
                .collect();
            let Some(trial) = self.trial(&inv, &statuses, &active, scales, release) else {
                return false;
            };
            if trial.violation <= TOLERANCE {
                accepted = Some(trial.solution);
                return true;
            }
            if best.as_ref().is_none_or(|b| trial.violation < b.violation) {
                best = Some(trial);
            }
            false
        });
        match accepted {
            Some(mut s) => {
                s.tried = tried;
                Ok(s)
            }
            None => Err(Inconsistent {
                tried,
                rows: best.as_ref().map(|b| b.rows.clone()).unwrap_or_default(),
                violation: best.as_ref().map_or(f64::INFINITY, |b| b.violation),
                best: best.map(|b| Box::new(b.solution)),
            }),
        }
    }

    /// The scale of the row values without constraint forces.
    fn value_scale(&self) -> f64 {
        let mut s: f64 = 1e-12;
        for c in &self.contacts {
            s = s.max((c.normal.dot(&self.free) + c.normal_offset).abs());
            s = s.max((c.tangent.dot(&self.free) + c.tangent_offset).abs());
        }
        for l in &self.limits {
            s = s.max((l.row.dot(&self.free) + l.offset).abs());
        }
        s
    }

    /// Solves one assignment and measures how far it is from consistent;
    /// `None` when its closed rows are dependent.
    fn trial(
        &self,
        inv: &Inverted,
        statuses: &[ContactStatus],
        active: &[bool],
        scales: (f64, f64),
        release: bool,
    ) -> Option<Trial> {
        let mut closed: Vec<Closed> = Vec::new();
        for (i, (c, status)) in self.contacts.iter().zip(statuses).enumerate() {
            let mu = c.friction.coefficient();
            match *status {
                ContactStatus::Separated => {}
                ContactStatus::Stick => {
                    closed.push(Closed {
                        row: &c.normal,
                        offset: c.normal_offset,
                        force: Cow::Borrowed(&inv.normal[i]),
                    });
                    closed.push(Closed {
                        row: &c.tangent,
                        offset: c.tangent_offset,
                        force: Cow::Borrowed(&inv.tangent[i]),
                    });
                }
                ContactStatus::Slide(s) => {
                    let force = if mu == 0.0 {
                        Cow::Borrowed(&inv.normal[i])
                    } else {
                        Cow::Owned(&inv.normal[i] - &inv.tangent[i] * (mu * s))
                    };
                    closed.push(Closed {
                        row: &c.normal,
                        offset: c.normal_offset,
                        force,
                    });
                }
            }
        }
        for (k, l) in self.limits.iter().enumerate() {
            if active[k] {
                closed.push(Closed {
                    row: &l.row,
                    offset: l.offset,
                    force: Cow::Borrowed(&inv.limit[k]),
                });
            }
        }
        for (l, force) in self.bilateral.iter().zip(&inv.bilateral) {
            closed.push(Closed {
                row: &l.row,
                offset: l.offset,
                force: Cow::Borrowed(force),
            });
        }
        let k = closed.len();
        let mut y = self.free.clone();
        let mut lambda = DVector::zeros(k);
        if k > 0 {
            if k > self.free.len() {
                return None;
            }
            let g = DMatrix::from_fn(k, k, |r, c| closed[r].row.dot(&*closed[c].force));
            let rhs = DVector::from_fn(k, |r, _| {
                -(closed[r].row.dot(&self.free) + closed[r].offset)
            });
            let lu = g.clone().full_piv_lu();
            // A pivot far below the matrix's scale is a dependent row.
            let scale = g.amax().max(f64::MIN_POSITIVE);
            let u = lu.u();
            if (0..k).any(|i| u[(i, i)].abs() <= 1e-11 * scale) {
                return None;
            }
            lambda = lu.solve(&rhs)?;
            for (c, l) in closed.iter().zip(lambda.iter()) {
                y.axpy(*l, &*c.force, 1.0);
            }
        }
        Some(self.check(y, &lambda, statuses, active, scales, release))
    }

    /// Every condition of the problem at y with the closed rows' λ.
    fn check(
        &self,
        y: DVector<f64>,
        lambda: &DVector<f64>,
        statuses: &[ContactStatus],
        active: &[bool],
        (scale_w, lambda_floor): (f64, f64),
        release: bool,
    ) -> Trial {
        let scale_l = lambda.amax().max(lambda_floor);
        let mut next = 0;
        let mut take = || {
            let v = lambda[next];
            next += 1;
            v
        };
        let mut contacts = Vec::with_capacity(self.contacts.len());
        let mut limits = Vec::with_capacity(self.limits.len());
        // (relative violation, raw violation, row)
        let mut worst = (0.0_f64, Vec::new());
        let mut residual: f64 = 0.0;
        // (relative violation, relative size for the report, row): the
        // products |λ w| of closed rows vanish by construction and are
        // reported, not checked.
        let mut note = |rel: f64, report: f64, row: Row| {
            residual = residual.max(report);
            if rel > TOLERANCE {
                if rel > worst.0 {
                    worst.0 = rel;
                }
                worst.1.push(row);
            }
        };
        for (i, (c, &status)) in self.contacts.iter().zip(statuses).enumerate() {
            let w_n = c.normal.dot(&y) + c.normal_offset;
            let w_t = c.tangent.dot(&y) + c.tangent_offset;
            let mu = c.friction.coefficient();
            let (l_n, l_t) = match status {
                ContactStatus::Separated => (0.0, 0.0),
                ContactStatus::Stick => {
                    let n = take();
                    (n, take())
                }
                ContactStatus::Slide(s) => {
                    let n = take();
                    (n, if mu == 0.0 { 0.0 } else { -mu * s * n })
                }
            };
            match status {
                ContactStatus::Separated if release => {}
                ContactStatus::Separated => {
                    let v = (-w_n).max(0.0) / scale_w;
                    note(v, v, Row::ContactNormal(i))
                }
                _ if c.held => {}
                _ => {
                    let v = (-l_n).max(0.0) / scale_l;
                    note(v, v, Row::ContactNormal(i));
                    note(
                        0.0,
                        (l_n * w_n).abs() / (scale_l * scale_w),
                        Row::ContactNormal(i),
                    );
                }
            }
            match status {
                _ if c.held => {}
                ContactStatus::Stick if mu.is_finite() => {
                    let excess = (l_t.abs() - mu * l_n).max(0.0);
                    note(excess / scale_l, excess / scale_l, Row::ContactTangent(i));
                }
                // A slide that starts (v_t = 0) must start against its
                // friction; one already sliding may decelerate.
                ContactStatus::Slide(s) if mu > 0.0 && c.tangential == Tangential::Free => {
                    let wrong = (-s * w_t).max(0.0);
                    note(wrong / scale_w, wrong / scale_w, Row::ContactTangent(i));
                }
                _ => {}
            }
            contacts.push(ContactOutcome {
                status,
                normal: l_n,
                tangent: l_t,
                normal_value: w_n,
                tangent_value: w_t,
            });
        }
        for (k, l) in self.limits.iter().enumerate() {
            let w = l.row.dot(&y) + l.offset;
            let force = if active[k] { take() } else { 0.0 };
            if active[k] {
                let v = (-force).max(0.0) / scale_l;
                note(v, v, Row::Limit(k));
                note(0.0, (force * w).abs() / (scale_l * scale_w), Row::Limit(k));
            } else if !release {
                let v = (-w).max(0.0) / scale_w;
                note(v, v, Row::Limit(k));
            }
            limits.push(LimitOutcome {
                active: active[k],
                force,
                value: w,
            });
        }
        let bilateral = (0..self.bilateral.len()).map(|_| take()).collect();
        // A non-finite solution is no solution (`f64::max` passes a NaN
        // violation as none: `land impact` at 1e308 m/s once reported
        // every value as null and exited 0).
        if !y.iter().chain(lambda.iter()).all(|v| v.is_finite()) {
            worst.0 = f64::INFINITY;
        }
        Trial {
            solution: Solution {
                y,
                contacts,
                limits,
                bilateral,
                residual,
                tried: 0,
            },
            violation: worst.0,
            rows: worst.1,
        }
    }
}
