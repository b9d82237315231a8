//! Newtonian impact, paper Eq. (3):
//!
//! ```text
//! [ M̄    T_cpᵀ ] [ q̇⁺ ]   [   M̄ q̇⁻     ]
//! [ T_cp   0   ] [ −ρ ] = [ −E T_cp q̇⁻ ]
//! ```
//!
//! The configuration does not change; ρ is the impulse acting on the robot
//! (so that M̄ (q̇⁺ − q̇⁻) = T_cpᵀ ρ) and E the diagonal of restitution
//! coefficients. With Δq̇ = q̇⁺ − q̇⁻ this is paper Eq. (1) with zero forces
//! and right-hand side −(I + E) T_cp q̇⁻, so the same solver serves. A
//! unilateral constraint whose impulse would pull (a contact's normal
//! impulse < 0, a joint stop's impulse pointing out of the stop) is released
//! and the impact solved again. A contact is first allowed to slip: when
//! its two-row impulse would pull, its tangential row is dropped (a
//! frictionless impact on that contact) and only if the normal row alone
//! still pulls is the contact released. A fast-sliding tip otherwise asks
//! Newton's tangential law for a pulling impulse and would never land.
//!
//! One release loop serves both the fixed-size solver ([`solve_impact`],
//! the simulator) and the size-erased one ([`solve_impact_dyn`], the CLI).

use nalgebra::{DMatrix, DVector, SMatrix, SVector};

use crate::dynamics::constrained::{ConstraintRows, SolveError, solve, solve_dyn};

/// One constraint taking part in an impact: a contact point (2 rows: x, y)
/// or a joint stop (1 row).
#[derive(Clone, Debug)]
pub struct ImpactConstraint {
    pub name: String,
    /// Its rows of T_cp, r × dof.
    pub jacobian: DMatrix<f64>,
    /// Restitution coefficient of each row (0: plastic).
    pub restitution: Vec<f64>,
    /// The row whose impulse must have this sign for the constraint to
    /// push (a contact's normal row with +1; a stop's row with the sign that
    /// pushes the joint back inside); `None` for a bilateral constraint.
    pub pushes: Option<(usize, f64)>,
    /// A row that may be dropped before the whole constraint is released
    /// (a contact's tangential row).
    pub slip_row: Option<usize>,
}

impl ImpactConstraint {
    /// A contact point with Jacobian `j` (rows x, y): y is the normal.
    pub fn contact<const N: usize>(
        name: &str,
        j: &SMatrix<f64, 2, N>,
        normal_restitution: f64,
        tangential_restitution: f64,
    ) -> Self {
        let j = DMatrix::from_column_slice(2, N, j.as_slice());
        Self::contact_dyn(name, &j, normal_restitution, tangential_restitution)
    }

    /// [`ImpactConstraint::contact`] with a 2 × dof Jacobian of run-time size.
    pub fn contact_dyn(
        name: &str,
        j: &DMatrix<f64>,
        normal_restitution: f64,
        tangential_restitution: f64,
    ) -> Self {
        ImpactConstraint {
            name: name.to_string(),
            jacobian: j.clone(),
            restitution: vec![tangential_restitution, normal_restitution],
            pushes: Some((1, 1.0)),
            slip_row: Some(0),
        }
    }

    /// A joint at its stop: coordinate `coordinate` of `dof`, plastic;
    /// `upper` tells which stop (the impulse must push the joint back down
    /// from an upper stop, up from a lower one).
    pub fn joint_stop(name: &str, coordinate: usize, dof: usize, upper: bool) -> Self {
        let mut jacobian = DMatrix::zeros(1, dof);
        jacobian[(0, coordinate)] = 1.0;
        ImpactConstraint {
            name: name.to_string(),
            jacobian,
            restitution: vec![0.0],
            pushes: Some((0, if upper { -1.0 } else { 1.0 })),
            slip_row: None,
        }
    }

    /// The constraint without its slip row; `None` if it has none.
    fn without_slip_row(&self) -> Option<ImpactConstraint> {
        let r = self.slip_row?;
        let keep: Vec<usize> = (0..self.jacobian.nrows()).filter(|&i| i != r).collect();
        let jacobian = DMatrix::from_fn(keep.len(), self.jacobian.ncols(), |i, j| {
            self.jacobian[(keep[i], j)]
        });
        Some(ImpactConstraint {
            name: self.name.clone(),
            jacobian,
            restitution: keep.iter().map(|&i| self.restitution[i]).collect(),
            pushes: self
                .pushes
                .map(|(row, sign)| (keep.iter().position(|&i| i == row).expect("kept"), sign)),
            slip_row: None,
        })
    }
}

/// Which constraints an impact kept, released and let slip, and their impulses.
#[derive(Clone, Debug, Default)]
pub struct ImpactOutcome {
    /// (name, impulse rows) of every constraint still closed after release;
    /// a slipped contact has 0 in its tangential row.
    pub impulses: Vec<(String, DVector<f64>)>,
    /// Constraints released because their impulse would pull.
    pub released: Vec<String>,
    /// Contacts whose tangential row was dropped (normal impulse only).
    pub slipped: Vec<String>,
}

/// The outcome of an impact on a fixed-size model.
#[derive(Clone, Debug)]
pub struct ImpactResult<const N: usize> {
    pub qd_plus: SVector<f64, N>,
    pub impulses: Vec<(String, DVector<f64>)>,
    pub released: Vec<String>,
    pub slipped: Vec<String>,
}

/// The outcome of [`solve_impact_dyn`].
#[derive(Clone, Debug)]
pub struct DynImpactResult {
    pub qd_plus: DVector<f64>,
    pub impulses: Vec<(String, DVector<f64>)>,
    pub released: Vec<String>,
    pub slipped: Vec<String>,
}

/// Rows T_cp and right-hand side −(I + E) T_cp q̇⁻ of the active constraints.
fn stacked(active: &[ImpactConstraint], qd_minus: &DVector<f64>) -> (DMatrix<f64>, DVector<f64>) {
    let rows: usize = active.iter().map(|c| c.jacobian.nrows()).sum();
    let mut jacobian = DMatrix::zeros(rows, qd_minus.len());
    let mut rhs = DVector::zeros(rows);
    let mut k = 0;
    for c in active {
        let r = c.jacobian.nrows();
        jacobian.rows_mut(k, r).copy_from(&c.jacobian);
        let v = &c.jacobian * qd_minus;
        for i in 0..r {
            rhs[k + i] = -(1.0 + c.restitution[i]) * v[i];
        }
        k += r;
    }
    (jacobian, rhs)
}

/// The release loop of paper Eq. (3). `solve_rows(T, rhs)` returns
/// (Δq̇, ρ) of the stacked system for the active constraints.
fn release_loop(
    qd_minus: &DVector<f64>,
    constraints: &[ImpactConstraint],
    mut solve_rows: impl FnMut(
        &DMatrix<f64>,
        &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), SolveError>,
) -> Result<(DVector<f64>, ImpactOutcome), SolveError> {
    // Each active constraint with the rows of the original it still has.
    let mut active: Vec<ImpactConstraint> = constraints.to_vec();
    let mut rows: Vec<Vec<usize>> = constraints
        .iter()
        .map(|c| (0..c.jacobian.nrows()).collect())
        .collect();
    let mut outcome = ImpactOutcome::default();
    loop {
        let (jacobian, rhs) = stacked(&active, qd_minus);
        let (delta, lambda) = solve_rows(&jacobian, &rhs)?;
        let mut impulses = Vec::with_capacity(active.len());
        let mut k = 0;
        for c in &active {
            let r = c.jacobian.nrows();
            impulses.push(lambda.rows(k, r).into_owned());
            k += r;
        }
        let pulling = active.iter().zip(&impulses).position(|(c, rho)| {
            c.pushes
                .is_some_and(|(row, sign)| sign * rho[row] < -1e-12 * rho.amax().max(1e-300))
        });
        let Some(i) = pulling else {
            outcome.impulses = active
                .iter()
                .zip(&rows)
                .zip(impulses)
                .map(|((c, kept), rho)| {
                    let full = constraints
                        .iter()
                        .find(|o| o.name == c.name)
                        .expect("same names");
                    let mut all = DVector::zeros(full.jacobian.nrows());
                    for (k, &r) in kept.iter().enumerate() {
                        all[r] = rho[k];
                    }
                    (c.name.clone(), all)
                })
                .collect();
            return Ok((delta, outcome));
        };
        match active[i].without_slip_row() {
            Some(reduced) => {
                let slip = active[i].slip_row.expect("has a slip row");
                rows[i].remove(slip);
                outcome.slipped.push(reduced.name.clone());
                active[i] = reduced;
            }
            None => {
                let c = active.remove(i);
                rows.remove(i);
                outcome.slipped.retain(|n| *n != c.name);
                outcome.released.push(c.name);
            }
        }
    }
}

/// Solves paper Eq. (3) for the constraints, releasing pulling ones.
pub fn solve_impact<const N: usize>(
    mass_matrix: &SMatrix<f64, N, N>,
    qd_minus: &SVector<f64, N>,
    constraints: &[ImpactConstraint],
) -> Result<ImpactResult<N>, SolveError> {
    let qd = DVector::from_column_slice(qd_minus.as_slice());
    let (delta, outcome) = release_loop(&qd, constraints, |jacobian, rhs| {
        let system = ConstraintRows::<N> {
            jacobian: jacobian.clone(),
            rhs: rhs.clone(),
        };
        let solution = solve(mass_matrix, &SVector::zeros(), &system)?;
        Ok((
            DVector::from_column_slice(solution.qdd.as_slice()),
            solution.lambda,
        ))
    })?;
    Ok(ImpactResult {
        qd_plus: qd_minus + SVector::<f64, N>::from_column_slice(delta.as_slice()),
        impulses: outcome.impulses,
        released: outcome.released,
        slipped: outcome.slipped,
    })
}

/// [`solve_impact`] with run-time sizes, for size-erased models (tools, the
/// CLI, interpreted models).
pub fn solve_impact_dyn(
    mass_matrix: &DMatrix<f64>,
    qd_minus: &DVector<f64>,
    constraints: &[ImpactConstraint],
) -> Result<DynImpactResult, SolveError> {
    let zero = DVector::zeros(qd_minus.len());
    let (delta, outcome) = release_loop(qd_minus, constraints, |jacobian, rhs| {
        solve_dyn(mass_matrix, &zero, jacobian, rhs)
    })?;
    Ok(DynImpactResult {
        qd_plus: qd_minus + delta,
        impulses: outcome.impulses,
        released: outcome.released,
        slipped: outcome.slipped,
    })
}
