//! The rows both semi-flat solves share (paper Eq. 9, 11): the layout of
//! x = [q̈, λ, λ_stop, τ], the equations of motion, the closed contacts and
//! the goal rows over x.

use nalgebra::{DMatrix, DVector, SMatrix, SVector};

use crate::contact::Compliant;
use crate::control::controller::Command;
use crate::control::goals::{Goal, GoalError, GoalRow, TipContact};
use crate::control::semiflat::record::UpdateRecord;
use crate::model::Model;
use crate::numerics::Axis;

/// Why an update could not be solved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SemiFlatError {
    #[error(transparent)]
    Goal(#[from] GoalError),
    #[error("the state is not finite")]
    NonFinite,
    #[error("observation has {got} coordinates; the model has {expected}")]
    Size { got: usize, expected: usize },
    #[error("tip `{0}` is anchored on deformable ground, but no deformable ground was given")]
    NoGround(String),
    #[error("the control delay must be finite and > 0, got {0}")]
    Delay(f64),
    #[error("constrained solve: {0}")]
    Qp(String),
    /// The constrained solve's hard rows have no solution (the QP's
    /// `NoSolution`).
    #[error("constrained solve: {0}")]
    NoPlan(String),
}

/// The state and contacts of one update.
#[derive(Clone, Copy, Debug)]
pub struct Problem<'a, const N: usize> {
    pub t: f64,
    pub q: &'a SVector<f64, N>,
    pub qd: &'a SVector<f64, N>,
    /// (point index, contact) per contact tip.
    pub contacts: &'a [(usize, TipContact)],
    /// Joints (indices in `ModelInfo::joints`) held with q̈_j = 0.
    pub held: &'a [usize],
    /// Goals in priority order.
    pub goals: &'a [Goal],
    /// Surface height, m.
    pub level: f64,
    pub ground: Option<&'a dyn Compliant>,
}

/// The result of one update.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution<const N: usize> {
    pub qdd: SVector<f64, N>,
    pub command: Command,
    pub record: UpdateRecord,
}

/// (point name, [Fx, Fy]) of a closed rigid contact from x.
fn contact_force<const N: usize>(
    info: &crate::ModelInfo,
    problem: &Problem<N>,
    l: &ContactColumns,
    x: &DVector<f64>,
) -> (String, [f64; 2]) {
    let name = info.points[problem.contacts[l.contact].0].name.to_string();
    let f = if l.rows == 2 {
        [x[l.col], x[l.col + 1]]
    } else {
        [l.tangent * x[l.col], x[l.col]]
    };
    (name, f)
}

/// The record of one solve's solution x = [q̈, λ, …, τ] (its q̈, contact
/// forces and torques, the held joints), every other field empty or zero:
/// each solver fills in its own.
pub(crate) fn solution_record<const N: usize>(
    info: &crate::ModelInfo,
    problem: &Problem<N>,
    layout: &Layout,
    x: &DVector<f64>,
    qdd: &SVector<f64, N>,
    solver: &'static str,
) -> UpdateRecord {
    UpdateRecord {
        qdd: qdd.as_slice().to_vec(),
        lambda: layout
            .lambda
            .iter()
            .map(|l| contact_force(info, problem, l, x))
            .collect(),
        tau: x
            .rows(layout.tau, info.joints.len())
            .iter()
            .copied()
            .collect(),
        ..empty_record(info, problem, solver)
    }
}

/// The record of an update whose plan (prediction or solve) failed with
/// `why` after `solve_time` s (a `hold_posture` phase's:
/// [`UpdateRecord::failure`]): no q̈, λ, τ or goal outcome.
pub(crate) fn unsolved_record<const N: usize>(
    info: &crate::ModelInfo,
    problem: &Problem<N>,
    solver: &'static str,
    why: String,
    solve_time: f64,
) -> UpdateRecord {
    UpdateRecord {
        solve_time,
        failure: Some(why),
        ..empty_record(info, problem, solver)
    }
}

/// An update's record with only its time, held joints and solver.
pub(crate) fn empty_record<const N: usize>(
    info: &crate::ModelInfo,
    problem: &Problem<N>,
    solver: &'static str,
) -> UpdateRecord {
    UpdateRecord {
        t: problem.t,
        phase: String::new(),
        active: Vec::new(),
        redundant: Vec::new(),
        conflicting: Vec::new(),
        dropped: Vec::new(),
        not_applicable: Vec::new(),
        unmet: Vec::new(),
        goals: Vec::new(),
        clamped: Vec::new(),
        held: problem
            .held
            .iter()
            .map(|&j| info.joints[j].name.to_string())
            .collect(),
        solver,
        solve_time: 0.0,
        solves: 0,
        dynamics_residual: 0.0,
        hard_rank_deficiency: 0,
        qdd: Vec::new(),
        lambda: Vec::new(),
        tau: Vec::new(),
        command: Vec::new(),
        feedforward: Vec::new(),
        stopped: false,
        stop_held: false,
        posture_held: false,
        predicted: false,
        qp: None,
        failure: None,
    }
}

/// The λ columns of one closed rigid contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ContactColumns {
    /// Index in the problem's contacts.
    pub contact: usize,
    /// First column in x.
    pub col: usize,
    /// 2 for a pivot ([Fx, Fy]), 1 for a slide (Fy).
    pub rows: usize,
    /// A slide's tangential force per unit normal force (−μ sign v_t in
    /// the constrained solve; 0, frictionless, in the paper solve).
    pub tangent: f64,
}

/// Layout of x = [q̈, λ, λ_stop, τ] (λ_stop empty in the paper solve).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Layout {
    pub lambda: Vec<ContactColumns>,
    /// (joint index, column) of each joint held at a stop.
    pub stops: Vec<(usize, usize)>,
    pub tau: usize,
    pub width: usize,
}

impl Layout {
    /// The paper solve's x = [q̈, λ, τ]: frictionless slides, no stop
    /// torques.
    pub fn of(contacts: &[(usize, TipContact)], n: usize, joints: usize) -> Self {
        Self::with(contacts, n, &[], joints, |_| 0.0)
    }

    /// x = [q̈, λ, λ_stop, τ] with one stop torque per joint in `stops` and
    /// `tangent(contact)` for each slide.
    pub fn with(
        contacts: &[(usize, TipContact)],
        n: usize,
        stops: &[usize],
        joints: usize,
        tangent: impl Fn(usize) -> f64,
    ) -> Self {
        let mut lambda = Vec::new();
        let mut col = n;
        for (i, (_, c)) in contacts.iter().enumerate() {
            let (rows, tangent) = match c {
                TipContact::Pivot => (2, 0.0),
                TipContact::Slide => (1, tangent(i)),
                _ => continue,
            };
            lambda.push(ContactColumns {
                contact: i,
                col,
                rows,
                tangent,
            });
            col += rows;
        }
        let stops: Vec<(usize, usize)> = stops
            .iter()
            .enumerate()
            .map(|(k, &j)| (j, col + k))
            .collect();
        col += stops.len();
        Layout {
            tau: col,
            width: col + joints,
            lambda,
            stops,
        }
    }
}

/// The dynamics, contact and held-joint rows.
pub(crate) fn hard_rows<M: Model<N>, const N: usize>(
    model: &M,
    problem: &Problem<N>,
    layout: &Layout,
) -> Result<(DMatrix<f64>, DVector<f64>), SemiFlatError> {
    let info = model.info();
    let (dyn_a, dyn_b) = dynamics_rows(model, problem, layout)?;
    let (con_a, con_b) = closure_rows(model, problem, layout);
    let rows = N + con_a.nrows() + problem.held.len();
    let mut a = DMatrix::zeros(rows, layout.width);
    let mut b = DVector::zeros(rows);
    a.rows_mut(0, N).copy_from(&dyn_a);
    b.rows_mut(0, N).copy_from(&dyn_b);
    a.rows_mut(N, con_a.nrows()).copy_from(&con_a);
    b.rows_mut(N, con_a.nrows()).copy_from(&con_b);
    let mut k = N + con_a.nrows();
    for &j in problem.held {
        a[(k, info.joints[j].coordinate)] = 1.0;
        k += 1;
    }
    debug_assert_eq!(k, rows);
    Ok((a, b))
}

/// The equations of motion as N rows over x (paper Eq. 9, 11):
/// `M̄ q̈ − T_cᵀ λ − S λ_stop − B τ = d_EOM + Σ J_iᵀ F_i`, the deformable
/// ground's forces F_i known from the state.
pub(crate) fn dynamics_rows<M: Model<N>, const N: usize>(
    model: &M,
    problem: &Problem<N>,
    layout: &Layout,
) -> Result<(DMatrix<f64>, DVector<f64>), SemiFlatError> {
    let info = model.info();
    let (q, qd) = (problem.q, problem.qd);
    let (mass, mut forces) = model.mass_matrix_and_d_eom(q, qd);
    for &(p, contact) in problem.contacts {
        if let TipContact::Anchored {
            anchor,
            loaded: true,
        } = contact
        {
            let ground = problem
                .ground
                .ok_or_else(|| SemiFlatError::NoGround(info.points[p].name.to_string()))?;
            let jac = model.point_jacobian(p, q);
            let f = ground.applied_force(anchor, model.point_position(p, q), jac * qd);
            forces += jac.transpose() * f;
        }
    }
    let mut a = DMatrix::zeros(N, layout.width);
    a.view_mut((0, 0), (N, N)).copy_from(&mass);
    for (j, joint) in info.joints.iter().enumerate() {
        a[(joint.coordinate, layout.tau + j)] = -1.0;
    }
    for &(j, col) in &layout.stops {
        a[(info.joints[j].coordinate, col)] = -1.0;
    }
    for l in &layout.lambda {
        let jac: SMatrix<f64, 2, N> = model.point_jacobian(problem.contacts[l.contact].0, q);
        if l.rows == 2 {
            for c in 0..N {
                a[(c, l.col)] = -jac[(0, c)];
                a[(c, l.col + 1)] = -jac[(1, c)];
            }
        } else {
            // A slide: the normal force, and the friction force along x.
            for c in 0..N {
                a[(c, l.col)] = -(jac[(1, c)] + l.tangent * jac[(0, c)]);
            }
        }
    }
    Ok((a, DVector::from_column_slice(forces.as_slice())))
}

/// Closed rigid contacts, one row per λ: `J_axis q̈ = −(J̇ q̇)_axis` (a
/// slide keeps the normal row only).
pub(crate) fn closure_rows<M: Model<N>, const N: usize>(
    model: &M,
    problem: &Problem<N>,
    layout: &Layout,
) -> (DMatrix<f64>, DVector<f64>) {
    let (q, qd) = (problem.q, problem.qd);
    let rows: usize = layout.lambda.iter().map(|l| l.rows).sum();
    let mut a = DMatrix::zeros(rows, layout.width);
    let mut b = DVector::zeros(rows);
    let mut k = 0;
    for l in &layout.lambda {
        let p = problem.contacts[l.contact].0;
        let jac: SMatrix<f64, 2, N> = model.point_jacobian(p, q);
        let jdot = model.point_jdot_qd(p, q, qd);
        for axis in (2 - l.rows)..2 {
            for c in 0..N {
                a[(k, c)] = jac[(axis, c)];
            }
            b[k] = -jdot[axis];
            k += 1;
        }
    }
    (a, b)
}

/// A goal row as a row over x; `None` when not applicable.
pub(crate) fn as_x_row<const N: usize>(
    row: &GoalRow<N>,
    problem: &Problem<N>,
    layout: &Layout,
) -> Option<(DVector<f64>, f64)> {
    let mut r = DVector::zeros(layout.width);
    match *row {
        GoalRow::Acceleration { jacobian, rhs, .. } => {
            for c in 0..N {
                r[c] = jacobian[c];
            }
            Some((r, rhs))
        }
        GoalRow::Force { point, axis, rhs } => {
            let l = layout
                .lambda
                .iter()
                .find(|l| problem.contacts[l.contact].0 == point)?;
            let (col, count) = (l.col, l.rows);
            let offset = match (count, axis) {
                (2, Axis::X) => 0,
                (2, Axis::Y) => 1,
                (_, Axis::Y) => 0,
                _ => return None,
            };
            r[col + offset] = 1.0;
            Some((r, rhs))
        }
        GoalRow::NotApplicable { .. } => None,
    }
}
