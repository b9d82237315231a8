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

use nalgebra::{DMatrix, DVector, SMatrix, SVector};

use crate::constrained::{ConstraintRows, SolveError, solve};

/// One constraint taking part in an impact: a contact point (2 rows: x, y)
/// or a joint stop (1 row).
#[derive(Clone, Debug)]
pub struct ImpactConstraint<const N: usize> {
    pub name: String,
    /// Its rows of T_cp, r × N.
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

impl<const N: usize> ImpactConstraint<N> {
    /// A contact point with Jacobian `j` (rows x, y): y is the normal.
    pub fn contact(
        name: &str,
        j: &SMatrix<f64, 2, N>,
        normal_restitution: f64,
        tangential_restitution: f64,
    ) -> Self {
        ImpactConstraint {
            name: name.to_string(),
            jacobian: DMatrix::from_iterator(2, N, j.iter().copied()),
            restitution: vec![tangential_restitution, normal_restitution],
            pushes: Some((1, 1.0)),
            slip_row: Some(0),
        }
    }

    /// A joint at its stop: coordinate `coordinate`, plastic; `upper` tells
    /// which stop (the impulse must push the joint back down from an upper
    /// stop, up from a lower one).
    pub fn joint_stop(name: &str, coordinate: usize, upper: bool) -> Self {
        let mut jacobian = DMatrix::zeros(1, N);
        jacobian[(0, coordinate)] = 1.0;
        ImpactConstraint {
            name: name.to_string(),
            jacobian,
            restitution: vec![0.0],
            pushes: Some((0, if upper { -1.0 } else { 1.0 })),
            slip_row: None,
        }
    }
}

/// The outcome of an impact.
#[derive(Clone, Debug)]
pub struct ImpactResult<const N: usize> {
    pub qd_plus: SVector<f64, N>,
    /// (name, impulse rows) of every constraint still closed after release.
    pub impulses: Vec<(String, DVector<f64>)>,
    /// Constraints released because their impulse would pull.
    pub released: Vec<String>,
    /// Contacts whose tangential row was dropped (their impulse is normal
    /// only; the entry of the dropped row is 0 in `impulses`).
    pub slipped: Vec<String>,
}

impl<const N: usize> ImpactConstraint<N> {
    /// The constraint without its slip row; `None` if it has none.
    fn without_slip_row(&self) -> Option<ImpactConstraint<N>> {
        let r = self.slip_row?;
        let keep: Vec<usize> = (0..self.jacobian.nrows()).filter(|&i| i != r).collect();
        let jacobian = DMatrix::from_fn(keep.len(), N, |i, j| self.jacobian[(keep[i], j)]);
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

/// Solves paper Eq. (3) for the constraints, releasing pulling ones.
pub fn solve_impact<const N: usize>(
    mass_matrix: &SMatrix<f64, N, N>,
    qd_minus: &SVector<f64, N>,
    constraints: &[ImpactConstraint<N>],
) -> Result<ImpactResult<N>, SolveError> {
    // Each active constraint with the rows of the original it still has.
    let mut active: Vec<(ImpactConstraint<N>, Vec<usize>)> = constraints
        .iter()
        .map(|c| (c.clone(), (0..c.jacobian.nrows()).collect()))
        .collect();
    let mut released = Vec::new();
    let mut slipped = Vec::new();
    loop {
        let refs: Vec<&ImpactConstraint<N>> = active.iter().map(|(c, _)| c).collect();
        let (delta, impulses) = solve_active(mass_matrix, qd_minus, &refs)?;
        let pulling = active.iter().zip(&impulses).position(|((c, _), rho)| {
            c.pushes
                .is_some_and(|(row, sign)| sign * rho[row] < -1e-12 * rho.amax().max(1e-300))
        });
        let Some(i) = pulling else {
            let impulses = active
                .iter()
                .zip(impulses)
                .map(|((c, rows), rho)| {
                    let full = constraints
                        .iter()
                        .find(|o| o.name == c.name)
                        .expect("same names");
                    let mut all = DVector::zeros(full.jacobian.nrows());
                    for (k, &r) in rows.iter().enumerate() {
                        all[r] = rho[k];
                    }
                    (c.name.clone(), all)
                })
                .collect();
            return Ok(ImpactResult {
                qd_plus: qd_minus + delta,
                impulses,
                released,
                slipped,
            });
        };
        match active[i].0.without_slip_row() {
            Some(reduced) => {
                let slip = active[i].0.slip_row.expect("has a slip row");
                active[i].1.remove(slip);
                slipped.push(reduced.name.clone());
                active[i].0 = reduced;
            }
            None => {
                let (c, _) = active.remove(i);
                slipped.retain(|n| *n != c.name);
                released.push(c.name);
            }
        }
    }
}

fn solve_active<const N: usize>(
    mass_matrix: &SMatrix<f64, N, N>,
    qd_minus: &SVector<f64, N>,
    active: &[&ImpactConstraint<N>],
) -> Result<(SVector<f64, N>, Vec<DVector<f64>>), SolveError> {
    let rows: usize = active.iter().map(|c| c.jacobian.nrows()).sum();
    let mut jacobian = DMatrix::zeros(rows, N);
    let mut rhs = DVector::zeros(rows);
    let qd = DVector::from_column_slice(qd_minus.as_slice());
    let mut k = 0;
    for c in active {
        let r = c.jacobian.nrows();
        jacobian.rows_mut(k, r).copy_from(&c.jacobian);
        let v = &c.jacobian * &qd;
        for i in 0..r {
            rhs[k + i] = -(1.0 + c.restitution[i]) * v[i];
        }
        k += r;
    }
    let system = ConstraintRows { jacobian, rhs };
    let solution = solve(mass_matrix, &SVector::zeros(), &system)?;
    let mut impulses = Vec::with_capacity(active.len());
    let mut k = 0;
    for c in active {
        let r = c.jacobian.nrows();
        impulses.push(solution.lambda.rows(k, r).into_owned());
        k += r;
    }
    Ok((solution.qdd, impulses))
}

/// An [`ImpactConstraint`] with run-time sizes: `jacobian` is r × dof.
#[derive(Clone, Debug)]
pub struct DynImpactConstraint {
    pub name: String,
    pub jacobian: DMatrix<f64>,
    pub restitution: Vec<f64>,
    pub pushes: Option<(usize, f64)>,
}

impl DynImpactConstraint {
    /// A contact point with Jacobian `j` (2 × dof, rows x, y): y is the normal.
    pub fn contact(
        name: &str,
        j: &DMatrix<f64>,
        normal_restitution: f64,
        tangential_restitution: f64,
    ) -> Self {
        DynImpactConstraint {
            name: name.to_string(),
            jacobian: j.clone(),
            restitution: vec![tangential_restitution, normal_restitution],
            pushes: Some((1, 1.0)),
        }
    }

    /// A joint at its stop (plastic), as [`ImpactConstraint::joint_stop`].
    pub fn joint_stop(name: &str, coordinate: usize, dof: usize, upper: bool) -> Self {
        let mut jacobian = DMatrix::zeros(1, dof);
        jacobian[(0, coordinate)] = 1.0;
        DynImpactConstraint {
            name: name.to_string(),
            jacobian,
            restitution: vec![0.0],
            pushes: Some((0, if upper { -1.0 } else { 1.0 })),
        }
    }
}

impl<const N: usize> From<&ImpactConstraint<N>> for DynImpactConstraint {
    fn from(c: &ImpactConstraint<N>) -> Self {
        DynImpactConstraint {
            name: c.name.clone(),
            jacobian: c.jacobian.clone(),
            restitution: c.restitution.clone(),
            pushes: c.pushes,
        }
    }
}

/// The outcome of [`solve_impact_dyn`].
#[derive(Clone, Debug)]
pub struct DynImpactResult {
    pub qd_plus: DVector<f64>,
    /// (name, impulse rows) of every constraint still closed after release.
    pub impulses: Vec<(String, DVector<f64>)>,
    /// Constraints released because their impulse would pull.
    pub released: Vec<String>,
}

/// [`solve_impact`] with run-time sizes, for size-erased models (tools, the
/// CLI, interpreted models): paper Eq. (3), releasing pulling constraints.
pub fn solve_impact_dyn(
    mass_matrix: &DMatrix<f64>,
    qd_minus: &DVector<f64>,
    constraints: &[DynImpactConstraint],
) -> Result<DynImpactResult, SolveError> {
    let mut active: Vec<&DynImpactConstraint> = constraints.iter().collect();
    let mut released = Vec::new();
    loop {
        let rows: usize = active.iter().map(|c| c.jacobian.nrows()).sum();
        let mut jacobian = DMatrix::zeros(rows, qd_minus.len());
        let mut rhs = DVector::zeros(rows);
        let mut k = 0;
        for c in &active {
            let r = c.jacobian.nrows();
            jacobian.rows_mut(k, r).copy_from(&c.jacobian);
            let v = &c.jacobian * qd_minus;
            for i in 0..r {
                rhs[k + i] = -(1.0 + c.restitution[i]) * v[i];
            }
            k += r;
        }
        let zero = DVector::zeros(qd_minus.len());
        let (delta, lambda) = crate::constrained::solve_dyn(mass_matrix, &zero, &jacobian, &rhs)?;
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
        match pulling {
            Some(i) => released.push(active.remove(i).name.clone()),
            None => {
                return Ok(DynImpactResult {
                    qd_plus: qd_minus + delta,
                    impulses: active
                        .iter()
                        .map(|c| c.name.clone())
                        .zip(impulses)
                        .collect(),
                    released,
                });
            }
        }
    }
}
