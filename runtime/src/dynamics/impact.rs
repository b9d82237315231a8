//! Newtonian impact, paper Eq. (3), as one complementarity problem
//! (SPEC.md §5):
//!
//! ```text
//! [ M̄    T_cpᵀ ] [ q̇⁺ ]   [   M̄ q̇⁻     ]
//! [ T_cp   0   ] [ −ρ ] = [ −E T_cp q̇⁻ ]
//! ```
//!
//! The configuration does not change; ρ is the impulse acting on the robot
//! (M̄ (q̇⁺ − q̇⁻) = T_cpᵀ ρ). Every candidate row enters one problem
//! ([`crate::dynamics::complementarity`]): per contact, the normal row with
//! Newton's restitution `P_n ≥ 0 ⟂ v_n⁺ + e_n v_n⁻ ≥ 0` and the tangential
//! row with Coulomb friction `|P_t| ≤ μ P_n`, sticking (`v_t⁺ = −e_t v_t⁻`)
//! inside the cone or sliding on its edge against the slip; per joint at a
//! stop, `P_s ≥ 0 ⟂ q̇⁺ ≥ 0` in the stop's direction (plastic). With every
//! contact pushing, every stop holding and μ = ∞ this is exactly Eq. (3).
//! When μ = ∞ (`NoSlip`) has no consistent solution (sticking would need a
//! pulling normal impulse) those contacts slip freely
//! ([`crate::dynamics::complementarity::NO_SLIP_FALLBACK`]).
//!
//! One solver serves the fixed-size models ([`solve_impact`], the
//! simulator) and size-erased ones ([`solve_impact_dyn`], the CLI).

use nalgebra::{DMatrix, DVector, SMatrix, SVector};

use crate::dynamics::complementarity::{
    ContactRows, ContactStatus, Friction, Guess, Inconsistent, LimitRow, Problem, Tangential,
};

/// Which row of the model a constraint is, for finding its impulse
/// without matching names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConstraintId {
    /// The contact of model point `i` ([`ImpactConstraint::at_point`]).
    Point(usize),
    /// The stop of coordinate `c` (every [`ImpactConstraint::joint_stop`]).
    Stop(usize),
}

/// One constraint taking part in an impact.
#[derive(Clone, Debug, PartialEq)]
pub struct ImpactConstraint {
    /// Shown in records and errors.
    pub name: String,
    /// `None` for a contact not tied to a model point.
    pub id: Option<ConstraintId>,
    pub kind: ImpactKind,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ImpactKind {
    /// A contact point: Jacobian rows x (tangential) and y (normal).
    Contact {
        jacobian: DMatrix<f64>,
        /// (e_t, e_n).
        restitution: (f64, f64),
        friction: Friction,
        /// Stays closed whatever the sign of its normal impulse
        /// ([`ContactRows::held`]).
        held: bool,
    },
    /// A joint at a stop: coordinate, and whether it is the upper stop;
    /// `held`: the joint stays at its stop whatever the sign of its impulse.
    Stop {
        coordinate: usize,
        upper: bool,
        held: bool,
    },
}

impl ImpactConstraint {
    /// A contact point with Jacobian `j` (rows x, y: y is the normal),
    /// unlimited friction (the paper's pivot; see [`Self::with_friction`]).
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
            id: None,
            kind: ImpactKind::Contact {
                jacobian: j.clone(),
                restitution: (tangential_restitution, normal_restitution),
                friction: Friction::NoSlip,
                held: false,
            },
        }
    }

    /// The same contact, tied to model point `point` (its impulse is then
    /// [`ImpactOutcome::impulse_of`] `ConstraintId::Point(point)`).
    pub fn at_point(mut self, point: usize) -> Self {
        self.id = Some(ConstraintId::Point(point));
        self
    }

    /// The same contact with Coulomb friction `friction`.
    pub fn with_friction(mut self, friction: Friction) -> Self {
        if let ImpactKind::Contact { friction: f, .. } = &mut self.kind {
            *f = friction;
        }
        self
    }

    /// The same contact (or stop) held closed whatever the sign of its
    /// impulse (ends a Zeno sequence; [`ContactRows::held`]).
    pub fn held(mut self) -> Self {
        match &mut self.kind {
            ImpactKind::Contact { held, .. } | ImpactKind::Stop { held, .. } => *held = true,
        }
        self
    }

    /// A joint at its stop: coordinate `coordinate`, plastic;
    /// `upper` tells which stop (the impulse pushes the joint back down
    /// from an upper stop, up from a lower one).
    pub fn joint_stop(name: &str, coordinate: usize, upper: bool) -> Self {
        ImpactConstraint {
            name: name.to_string(),
            id: Some(ConstraintId::Stop(coordinate)),
            kind: ImpactKind::Stop {
                coordinate,
                upper,
                held: false,
            },
        }
    }
}

/// The impulse of one constraint after the impact.
#[derive(Clone, Debug, PartialEq)]
pub struct ConstraintImpulse {
    pub name: String,
    pub id: Option<ConstraintId>,
    /// A contact: [ρx, ρy] on the robot, N·s; a stop: [generalized impulse].
    pub impulse: DVector<f64>,
    /// A contact on the friction cone's edge (sliding after the impact).
    pub sliding: bool,
}

/// The outcome of an impact.
#[derive(Clone, Debug, PartialEq)]
pub struct ImpactOutcome<V> {
    pub qd_plus: V,
    /// Every constraint that took an impulse (contacts not separated,
    /// stops active), in input order.
    pub impulses: Vec<ConstraintImpulse>,
    /// Candidates that took no impulse (separated contacts, idle stops).
    pub released: Vec<String>,
    /// The largest violation of a complementarity condition (≈ 1e-15).
    pub residual: f64,
    /// Active sets tried.
    pub tried: usize,
}

impl<V> ImpactOutcome<V> {
    /// The impulse of constraint `id`, if it took one.
    pub fn impulse_of(&self, id: ConstraintId) -> Option<&DVector<f64>> {
        self.impulses
            .iter()
            .find(|c| c.id == Some(id))
            .map(|c| &c.impulse)
    }

    /// Names of the contacts that slide after the impact.
    pub fn sliding(&self) -> Vec<String> {
        self.impulses
            .iter()
            .filter(|c| c.sliding)
            .map(|c| c.name.clone())
            .collect()
    }
}

pub type ImpactResult<const N: usize> = ImpactOutcome<SVector<f64, N>>;
pub type DynImpactResult = ImpactOutcome<DVector<f64>>;

/// What [`solve_rows`] finds: Δq̇ and the outcome's parts.
struct Solved {
    delta: DVector<f64>,
    impulses: Vec<ConstraintImpulse>,
    released: Vec<String>,
    residual: f64,
    tried: usize,
}

/// Builds and solves the complementarity problem with y = Δq̇.
fn solve_rows(
    mass_matrix: DMatrix<f64>,
    qd_minus: &DVector<f64>,
    constraints: &[ImpactConstraint],
) -> Result<Solved, Box<Inconsistent>> {
    let n = qd_minus.len();
    let mut contacts = Vec::new();
    let mut limits = Vec::new();
    let mut bilateral = Vec::new();
    for c in constraints {
        match &c.kind {
            ImpactKind::Contact {
                jacobian,
                restitution: (e_t, e_n),
                friction,
                held,
            } => {
                let v = jacobian * qd_minus;
                contacts.push(ContactRows {
                    normal: jacobian.row(1).transpose(),
                    tangent: jacobian.row(0).transpose(),
                    normal_offset: (1.0 + e_n) * v[1],
                    tangent_offset: (1.0 + e_t) * v[0],
                    friction: *friction,
                    tangential: Tangential::Free,
                    held: *held,
                });
            }
            ImpactKind::Stop {
                coordinate,
                upper,
                held,
            } => {
                let outward = if *upper { 1.0 } else { -1.0 };
                let mut row = DVector::zeros(n);
                row[*coordinate] = -outward;
                let row = LimitRow {
                    row,
                    offset: -outward * qd_minus[*coordinate],
                };
                if *held {
                    bilateral.push(row);
                } else {
                    limits.push(row);
                }
            }
        }
    }
    let problem = Problem {
        mass: mass_matrix,
        free: DVector::zeros(n),
        contacts,
        limits,
        bilateral,
    };
    let solution = problem
        .solve(&Guess::all_engaged(&problem))
        .map_err(Box::new)?;
    let (mut ci, mut li, mut bi) = (0, 0, 0);
    let mut impulses = Vec::new();
    let mut released = Vec::new();
    for c in constraints {
        match &c.kind {
            ImpactKind::Contact { .. } => {
                let o = solution.contacts[ci];
                ci += 1;
                if o.status == ContactStatus::Separated {
                    released.push(c.name.clone());
                } else {
                    impulses.push(ConstraintImpulse {
                        name: c.name.clone(),
                        id: c.id,
                        impulse: DVector::from_vec(vec![o.tangent, o.normal]),
                        sliding: matches!(o.status, ContactStatus::Slide(_)),
                    });
                }
            }
            ImpactKind::Stop { upper, held, .. } => {
                let (active, force) = if *held {
                    bi += 1;
                    (true, solution.bilateral[bi - 1])
                } else {
                    li += 1;
                    let o = solution.limits[li - 1];
                    (o.active, o.force)
                };
                if active {
                    let outward = if *upper { 1.0 } else { -1.0 };
                    impulses.push(ConstraintImpulse {
                        name: c.name.clone(),
                        id: c.id,
                        impulse: DVector::from_vec(vec![-outward * force]),
                        sliding: false,
                    });
                } else {
                    released.push(c.name.clone());
                }
            }
        }
    }
    Ok(Solved {
        delta: solution.y,
        impulses,
        released,
        residual: solution.residual,
        tried: solution.tried,
    })
}

/// Solves paper Eq. (3) as a complementarity problem on a fixed-size model.
pub fn solve_impact<const N: usize>(
    mass_matrix: &SMatrix<f64, N, N>,
    qd_minus: &SVector<f64, N>,
    constraints: &[ImpactConstraint],
) -> Result<ImpactResult<N>, Box<Inconsistent>> {
    let qd = DVector::from_column_slice(qd_minus.as_slice());
    let mass = DMatrix::from_column_slice(N, N, mass_matrix.as_slice());
    let s = solve_rows(mass, &qd, constraints)?;
    Ok(ImpactOutcome {
        qd_plus: qd_minus + SVector::<f64, N>::from_column_slice(s.delta.as_slice()),
        impulses: s.impulses,
        released: s.released,
        residual: s.residual,
        tried: s.tried,
    })
}

/// [`solve_impact`] with run-time sizes, for size-erased models (tools, the
/// CLI, interpreted models).
pub fn solve_impact_dyn(
    mass_matrix: &DMatrix<f64>,
    qd_minus: &DVector<f64>,
    constraints: &[ImpactConstraint],
) -> Result<DynImpactResult, Box<Inconsistent>> {
    let s = solve_rows(mass_matrix.clone(), qd_minus, constraints)?;
    Ok(ImpactOutcome {
        qd_plus: qd_minus + s.delta,
        impulses: s.impulses,
        released: s.released,
        residual: s.residual,
        tried: s.tried,
    })
}
