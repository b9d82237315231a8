//! Contacts, held joints and impacts for the CLI: the constrained
//! accelerations `land dynamics --contacts/--hold/--tau` adds to its report
//! (paper Eq. 1) and the JSON object of `land impact` (paper Eq. 3, with the
//! in-joint impulses of Eq. 4/8).

use std::collections::BTreeMap;

use catland_runtime::DynModel;
use catland_runtime::dynamic::in_joint_impulses_dyn;
use catland_runtime::dynamics::complementarity::{Friction, Inconsistent};
use catland_runtime::dynamics::constrained::solve_dyn;
use catland_runtime::dynamics::impact::{ConstraintId, ImpactConstraint, solve_impact_dyn};
use catland_runtime::dynamics::in_joint::AxisComponents;
use catland_runtime::model::{ModelInfo, PointRole};
use nalgebra::{DMatrix, DVector, Vector2};
use serde::{Deserialize, Serialize};

use crate::cli::state::State;

/// A user error in a state, or in contact, joint, torque or restitution
/// arguments; or a singular system.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ContactError {
    #[error("{0}")]
    State(#[from] crate::cli::state::StateError),
    #[error("unknown point `{0}`; the tips of this model are: {1}")]
    UnknownPoint(String, String),
    #[error("point `{0}` is not a tip (role {1}); only tips may touch the ground: {2}")]
    NotATip(String, String, String),
    #[error("unknown joint `{0}`; the revolute joints of this model are: {1}")]
    UnknownJoint(String, String),
    #[error("`{0}` is given twice")]
    Duplicate(String),
    #[error("`--tau` has {got} values; expected {expected}, one per revolute joint ({names})")]
    TauLength {
        got: usize,
        expected: usize,
        names: String,
    },
    #[error("`--tau[{0}]` is {1}; expected a finite number")]
    TauNonFinite(usize, f64),
    #[error("`--restitution` expects E or e_t,e_n, each a finite number in [0, 1]; got {0}")]
    Restitution(String),
    #[error("{0}")]
    Solve(#[from] catland_runtime::dynamics::constrained::SolveError),
    #[error("{0}")]
    InJoint(#[from] catland_runtime::dynamics::in_joint::InJointError),
    #[error("{0}")]
    Complementarity(#[from] Box<Inconsistent>),
    #[error("`--friction` expects a coefficient μ ≥ 0 or `noslip`; got `{0}`")]
    Friction(String),
}

/// Friction from `--friction`: a coefficient μ ≥ 0, or `noslip` (μ = ∞).
pub fn friction(text: &str) -> Result<Friction, ContactError> {
    let t = text.trim();
    if t.eq_ignore_ascii_case("noslip") {
        return Ok(Friction::NoSlip);
    }
    match t.parse::<f64>() {
        Ok(mu) if mu.is_finite() && mu >= 0.0 => Ok(Friction::Coulomb(mu)),
        _ => Err(ContactError::Friction(text.to_string())),
    }
}

fn tips(info: &ModelInfo) -> String {
    info.points
        .iter()
        .filter(|p| p.role == PointRole::Tip)
        .map(|p| p.name)
        .collect::<Vec<_>>()
        .join(", ")
}

fn joint_names(info: &ModelInfo) -> String {
    info.joints
        .iter()
        .map(|j| j.name)
        .collect::<Vec<_>>()
        .join(", ")
}

fn no_duplicates(names: &[String]) -> Result<(), ContactError> {
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(ContactError::Duplicate(n.clone()));
        }
    }
    Ok(())
}

/// Point indices of tip names.
pub fn tip_indices(info: &ModelInfo, names: &[String]) -> Result<Vec<usize>, ContactError> {
    no_duplicates(names)?;
    names
        .iter()
        .map(|n| {
            let i = info
                .point_index(n)
                .ok_or_else(|| ContactError::UnknownPoint(n.clone(), tips(info)))?;
            match info.points[i].role {
                PointRole::Tip => Ok(i),
                role => Err(ContactError::NotATip(
                    n.clone(),
                    format!("{role:?}"),
                    tips(info),
                )),
            }
        })
        .collect()
}

/// Joint indices (in [`ModelInfo::joints`]) of joint names.
pub fn joint_indices(info: &ModelInfo, names: &[String]) -> Result<Vec<usize>, ContactError> {
    no_duplicates(names)?;
    names
        .iter()
        .map(|n| {
            info.joint_index(n)
                .ok_or_else(|| ContactError::UnknownJoint(n.clone(), joint_names(info)))
        })
        .collect()
}

/// What `land dynamics` constrains: closed contacts (pivots), held joints
/// (q̈_j = 0) and the joint torques added as Q_nc.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Constraints {
    pub contacts: Vec<usize>,
    pub holds: Vec<usize>,
    /// One per revolute joint, in joint order.
    pub tau: Vec<f64>,
    /// `Some(friction)`: the contacts are unilateral (they may lift off or
    /// slide), solved as one complementarity problem; `None`: pivots.
    pub unilateral: Option<Friction>,
}

impl Constraints {
    /// Resolves names against the model; `tau` defaults to zeros.
    pub fn resolve(
        info: &ModelInfo,
        contacts: &[String],
        holds: &[String],
        tau: Option<&[f64]>,
    ) -> Result<Constraints, ContactError> {
        let k = info.joints.len();
        let tau = match tau {
            None => vec![0.0; k],
            Some(t) if t.len() != k => {
                return Err(ContactError::TauLength {
                    got: t.len(),
                    expected: k,
                    names: joint_names(info),
                });
            }
            Some(t) => {
                if let Some(i) = t.iter().position(|x| !x.is_finite()) {
                    return Err(ContactError::TauNonFinite(i, t[i]));
                }
                t.to_vec()
            }
        };
        Ok(Constraints {
            contacts: tip_indices(info, contacts)?,
            holds: joint_indices(info, holds)?,
            tau,
            unilateral: None,
        })
    }
}

/// A constraint's multipliers: [x, y] for a contact (the ground's force on
/// the robot, N), one number for a held joint (the torque holding it, N·m).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Multiplier {
    Contact([f64; 2]),
    Joint(f64),
}

/// What a unilateral contact does at the acceleration level.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ContactOutcomeName {
    /// Stays closed without sliding.
    Stick,
    /// Stays on the ground, sliding (friction on the cone's edge).
    Slide,
    /// Lifts off (a_n > 0, no force).
    LiftOff,
}

/// The acceleration-level solution of unilateral contacts.
pub struct Unilateral {
    pub qdd: Vec<f64>,
    pub lambda: BTreeMap<String, Multiplier>,
    pub status: BTreeMap<String, ContactOutcomeName>,
    pub residual: f64,
}

/// The applied forces d_EOM + τ at a checked state.
fn applied_forces(model: &dyn DynModel, state: &State, c: &Constraints) -> DVector<f64> {
    let info = model.info();
    let mut forces = model.d_eom(&state.q, &state.qd);
    for (j, t) in info.joints.iter().zip(&c.tau) {
        forces[j.coordinate] += t;
    }
    forces
}

/// Paper Eq. (1) with unilateral contacts as one complementarity problem
/// (SPEC.md §5): `λ_n ≥ 0 ⟂ a_n ≥ 0`, Coulomb friction (a tip already
/// sliding has λ_t = −μ λ_n sign(v_t)), held joints bilateral.
pub fn unilateral_acceleration(
    model: &dyn DynModel,
    state: &State,
    c: &Constraints,
    friction: Friction,
) -> Result<Unilateral, ContactError> {
    use catland_runtime::dynamics::complementarity::{
        ContactRows, ContactStatus, Guess, LimitRow, Problem, Tangential,
    };
    let info = model.info();
    let (q, qd) = (&state.q[..], &state.qd[..]);
    let n = q.len();
    let mass = model.mass_matrix(q);
    let chol = mass
        .clone()
        .cholesky()
        .ok_or(catland_runtime::dynamics::constrained::SolveError::MassMatrix)?;
    let free = chol.solve(&applied_forces(model, state, c));
    let qd_v = DVector::from_column_slice(qd);
    let contacts = c
        .contacts
        .iter()
        .map(|&p| {
            let jac = model.point_jacobian(p, q);
            let jdot = model.point_jdot_qd(p, q, qd);
            let vt = (jac.row(0) * &qd_v)[0];
            ContactRows {
                normal: jac.row(1).transpose(),
                tangent: jac.row(0).transpose(),
                normal_offset: jdot.y,
                tangent_offset: jdot.x,
                friction,
                tangential: if vt.abs() > 1e-9 {
                    Tangential::Sliding(vt.signum())
                } else {
                    Tangential::Free
                },
                held: false,
            }
        })
        .collect();
    let bilateral = c
        .holds
        .iter()
        .map(|&j| {
            let mut row = DVector::zeros(n);
            row[info.joints[j].coordinate] = 1.0;
            LimitRow { row, offset: 0.0 }
        })
        .collect();
    let problem = Problem {
        mass,
        free,
        contacts,
        limits: Vec::new(),
        bilateral,
    };
    let solution = problem
        .solve(&Guess::all_engaged(&problem))
        .map_err(Box::new)?;
    let mut lambda = BTreeMap::new();
    let mut status = BTreeMap::new();
    for (&p, o) in c.contacts.iter().zip(&solution.contacts) {
        let name = info.points[p].name.to_string();
        lambda.insert(name.clone(), Multiplier::Contact([o.tangent, o.normal]));
        status.insert(
            name,
            match o.status {
                ContactStatus::Separated => ContactOutcomeName::LiftOff,
                ContactStatus::Stick => ContactOutcomeName::Stick,
                ContactStatus::Slide(_) => ContactOutcomeName::Slide,
            },
        );
    }
    for (&j, l) in c.holds.iter().zip(&solution.bilateral) {
        lambda.insert(info.joints[j].name.to_string(), Multiplier::Joint(*l));
    }
    Ok(Unilateral {
        qdd: solution.y.iter().copied().collect(),
        lambda,
        status,
        residual: solution.residual,
    })
}

/// q̈ and the multipliers of paper Eq. (1) at a checked state:
/// `M̄ q̈ = d_EOM + Q_nc + Tᵀ λ`, `T q̈ = −J̇ q̇` (no drift correction).
pub fn constrained_acceleration(
    model: &dyn DynModel,
    state: &State,
    c: &Constraints,
) -> Result<(Vec<f64>, BTreeMap<String, Multiplier>), ContactError> {
    let info = model.info();
    let (q, qd) = (&state.q[..], &state.qd[..]);
    let n = q.len();
    let forces = applied_forces(model, state, c);
    let rows = 2 * c.contacts.len() + c.holds.len();
    let mut t = DMatrix::zeros(rows, n);
    let mut rhs = DVector::zeros(rows);
    for (k, &p) in c.contacts.iter().enumerate() {
        t.rows_mut(2 * k, 2).copy_from(&model.point_jacobian(p, q));
        let drift = model.point_jdot_qd(p, q, qd);
        rhs[2 * k] = -drift.x;
        rhs[2 * k + 1] = -drift.y;
    }
    for (k, &j) in c.holds.iter().enumerate() {
        t[(2 * c.contacts.len() + k, info.joints[j].coordinate)] = 1.0;
    }
    let (qdd, lambda) = solve_dyn(&model.mass_matrix(q), &forces, &t, &rhs)?;
    let mut out = BTreeMap::new();
    for (k, &p) in c.contacts.iter().enumerate() {
        out.insert(
            info.points[p].name.to_string(),
            Multiplier::Contact([lambda[2 * k], lambda[2 * k + 1]]),
        );
    }
    for (k, &j) in c.holds.iter().enumerate() {
        out.insert(
            info.joints[j].name.to_string(),
            Multiplier::Joint(lambda[2 * c.contacts.len() + k]),
        );
    }
    Ok((qdd.iter().copied().collect(), out))
}

/// Restitution coefficients (tangential, normal) from `E` or `e_t,e_n`.
pub fn restitution(values: &[f64]) -> Result<(f64, f64), ContactError> {
    let ok = |e: f64| e.is_finite() && (0.0..=1.0).contains(&e);
    match values {
        [e] if ok(*e) => Ok((*e, *e)),
        [et, en] if ok(*et) && ok(*en) => Ok((*et, *en)),
        _ => Err(ContactError::Restitution(
            values
                .iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(","),
        )),
    }
}

/// One link's view of a joint impulse.
#[derive(Debug, Serialize, Deserialize, PartialEq)]
pub struct LinkComponents {
    /// The link whose axis the components refer to (`world` for a fixed
    /// root's attachment: its x axis).
    pub link: String,
    /// Along the link axis, N·s.
    pub parallel: f64,
    /// Perpendicular to it (ẑ × axis), N·s: the "harmful" one.
    pub perpendicular: f64,
}

/// The impulse a joint transmits (parent on child, world frame).
#[derive(Debug, Serialize, Deserialize, PartialEq)]
pub struct JointImpulseReport {
    pub x: f64,
    pub y: f64,
    /// Moment impulse of the parent on the child, N·m·s.
    pub moment: f64,
    pub child: LinkComponents,
    pub parent: LinkComponents,
    /// `moment` minus the joint-stop impulse, for a revolute joint (ideally 0).
    pub rotational_residual: f64,
}

/// What `land impact` prints.
#[derive(Debug, Serialize, Deserialize, PartialEq)]
pub struct ImpactReport {
    pub coordinates: Vec<String>,
    pub qd_plus: Vec<f64>,
    /// Contact name → impulse [x, y] on the robot, N·s.
    pub contact_impulses: BTreeMap<String, [f64; 2]>,
    /// Joint name → generalized stop impulse, N·m·s.
    pub stop_impulses: BTreeMap<String, f64>,
    /// Contact name → normal impulse P_n ≥ 0, N·s.
    pub normal_impulses: BTreeMap<String, f64>,
    /// Contact name → tangential impulse P_t (|P_t| ≤ μ P_n), N·s.
    pub tangential_impulses: BTreeMap<String, f64>,
    /// Contacts and stops that took no impulse (separating contacts, idle
    /// stops).
    pub released: Vec<String>,
    /// Contacts on the friction cone's edge (sliding after the impact).
    pub sliding: Vec<String>,
    /// Largest violation of a complementarity condition, or |P·w|.
    pub complementarity_residual: f64,
    pub joint_impulses: BTreeMap<String, JointImpulseReport>,
    /// max |rotational residual| (revolute joints, and a floating root's
    /// angular balance), N·m·s.
    pub rotational_residual: f64,
    /// Floating base: [x, y, moment] the world would have to add to the
    /// root (ideally 0); `null` on a fixed base.
    pub root_residual: Option<[f64; 3]>,
    pub kinetic_energy_before: f64,
    pub kinetic_energy_after: f64,
}

/// Paper Eq. (3) at `state` (q, q̇⁻) with the named tips closing and the
/// named joints hitting their nearest stop, as one complementarity problem
/// with `friction`, then paper Eq. (4).
pub fn impact_report(
    model: &dyn DynModel,
    state: &State,
    contacts: &[usize],
    stops: &[usize],
    (e_t, e_n): (f64, f64),
    friction: Friction,
) -> Result<ImpactReport, ContactError> {
    let info = model.info();
    let (q, qd) = (&state.q[..], &state.qd[..]);
    let mut constraints: Vec<ImpactConstraint> = contacts
        .iter()
        .map(|&p| {
            ImpactConstraint::contact_dyn(
                info.points[p].name,
                &model.point_jacobian(p, q),
                e_n,
                e_t,
            )
            .with_friction(friction)
            .at_point(p)
        })
        .collect();
    for &j in stops {
        let joint = &info.joints[j];
        let x = q[joint.coordinate];
        let upper = (x - joint.upper).abs() <= (x - joint.lower).abs();
        constraints.push(ImpactConstraint::joint_stop(
            joint.name,
            joint.coordinate,
            upper,
        ));
    }
    let qd_minus = DVector::from_column_slice(qd);
    let r = solve_impact_dyn(&model.mass_matrix(q), &qd_minus, &constraints)?;
    let mut contact_impulses = BTreeMap::new();
    let mut stop_impulses = BTreeMap::new();
    let mut on_points = Vec::new();
    let mut on_stops = Vec::new();
    let mut normal_impulses = BTreeMap::new();
    let mut tangential_impulses = BTreeMap::new();
    // By id, not by name: a point and a joint may share a name (a tip
    // called `qbs` beside the joint `qbs` once read a stop's one impulse
    // as a contact's two).
    for c in &r.impulses {
        let (name, rho) = (&c.name, &c.impulse);
        match c.id {
            Some(ConstraintId::Point(p)) => {
                contact_impulses.insert(name.clone(), [rho[0], rho[1]]);
                normal_impulses.insert(name.clone(), rho[1]);
                tangential_impulses.insert(name.clone(), rho[0]);
                on_points.push((p, Vector2::new(rho[0], rho[1])));
            }
            Some(ConstraintId::Stop(coordinate)) => {
                stop_impulses.insert(name.clone(), rho[0]);
                on_stops.push((coordinate, rho[0]));
            }
            None => unreachable!("every constraint of this impact has an id"),
        }
    }
    let delta: Vec<f64> = (&r.qd_plus - &qd_minus).iter().copied().collect();
    let joints = in_joint_impulses_dyn(model, q, &delta, &on_points, &on_stops)?;
    let link = |b: Option<usize>, a: AxisComponents| LinkComponents {
        link: b.map_or("world", |b| info.bodies[b].name).to_string(),
        parallel: a.parallel,
        perpendicular: a.perpendicular,
    };
    let joint_impulses = joints
        .joints
        .iter()
        .map(|j| {
            let report = JointImpulseReport {
                x: j.force.x,
                y: j.force.y,
                moment: j.moment,
                child: link(Some(j.child), j.child_axis),
                parent: link(j.parent, j.parent_axis),
                rotational_residual: j.rotational_residual,
            };
            (j.name.clone(), report)
        })
        .collect();
    let qd_plus: Vec<f64> = r.qd_plus.iter().copied().collect();
    Ok(ImpactReport {
        coordinates: model.coordinates(),
        kinetic_energy_before: model.kinetic_energy(q, qd),
        kinetic_energy_after: model.kinetic_energy(q, &qd_plus),
        qd_plus,
        contact_impulses,
        stop_impulses,
        normal_impulses,
        tangential_impulses,
        sliding: r.sliding(),
        released: r.released,
        complementarity_residual: r.residual,
        joint_impulses,
        rotational_residual: joints.rotational_residual,
        root_residual: joints.root_residual.map(|v| [v.x, v.y, v.z]),
    })
}
