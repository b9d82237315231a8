//! What the constrained solve reports ([`QpRecord`], the goals' statuses)
//! and the command it sends, through the final clamp.

use nalgebra::{DMatrix, DVector, SVector};

use crate::control::controller::Command;
use crate::control::qp::{self, Program, Side};
use crate::control::semiflat::constrained::ConstrainedConfig;
use crate::control::semiflat::constrained::rows::GoalRows;
use crate::control::semiflat::{
    Clamp, GoalStatus, Layout, Problem, QpRecord, SemiFlatConfig, Solution, Solver, UpdateRecord,
    goal_outcome, solution_record,
};
use crate::model::ModelInfo;

/// Command changes of the final clamp below this are not recorded, rad/s.
const CLAMP_NOISE: f64 = 1e-6;

/// The program's active inequalities and violated softened rows by name.
pub(super) fn qp_record(
    info: &ModelInfo,
    program: &Program,
    solved: &qp::Outcome,
    softened: usize,
    layout: &Layout,
    x: &DVector<f64>,
    options: &ConstrainedConfig,
) -> QpRecord {
    let name_of = |level: Option<usize>, row: usize, side: Side| {
        let r = match level {
            None => &program.hard[row],
            Some(k) => &program.levels[k][row],
        };
        if r.lower.is_finite() && r.upper.is_finite() {
            let side = match side {
                Side::Lower => "lower",
                Side::Upper => "upper",
            };
            format!("{}_{side}", r.name)
        } else {
            r.name.to_string()
        }
    };
    QpRecord {
        active: solved
            .active
            .iter()
            .filter(|a| a.level.is_none_or(|k| k < softened))
            .map(|a| name_of(a.level, a.row, a.side))
            .collect(),
        slack: program.levels[..softened]
            .iter()
            .flatten()
            .zip(solved.excess[..softened].iter().flatten())
            .filter(|(_, e)| e.abs() > options.band)
            .map(|(r, e)| (r.name.to_string(), *e))
            .collect(),
        stop_torque: layout
            .stops
            .iter()
            .map(|&(j, col)| (info.joints[j].name.to_string(), x[col]))
            .collect(),
        exact: solved.exact,
        hard_excess: solved.hard_excess,
        warnings: solved.warnings.clone(),
    }
}

/// The update's record before the command: the solution x, and each
/// goal's status (met to `goal_tolerance` on its level, or unmet).
#[allow(clippy::too_many_arguments)]
pub(super) fn update_record<const N: usize>(
    info: &ModelInfo,
    problem: &Problem<N>,
    layout: &Layout,
    (dyn_a, dyn_b): (&DMatrix<f64>, &DVector<f64>),
    x: &DVector<f64>,
    qdd: &SVector<f64, N>,
    solved: &qp::Outcome,
    qp_record: QpRecord,
    (rows, level_of): (&GoalRows<N>, &[Option<usize>]),
    options: &ConstrainedConfig,
) -> UpdateRecord {
    let mut record = UpdateRecord {
        solves: solved.interior_point_solves,
        dynamics_residual: (dyn_a * x - dyn_b).amax(),
        qp: Some(qp_record),
        ..solution_record(
            info,
            problem,
            layout,
            x,
            qdd,
            Solver::Constrained(*options).name(),
        )
    };
    for (goal, ((row, x_row), level)) in problem.goals.iter().zip(rows.iter().zip(level_of)) {
        let (status, residual) = match (x_row, level) {
            (Some((a, rhs)), Some(k)) => {
                let met = solved.excess[*k][0].abs() <= options.goal_tolerance;
                (
                    if met {
                        GoalStatus::Active
                    } else {
                        GoalStatus::Unmet
                    },
                    a.dot(x) - rhs,
                )
            }
            _ => (GoalStatus::NotApplicable, 0.0),
        };
        record.push_goal(goal_outcome(goal, Some(row), status, residual));
    }
    record
}

/// `q̇_d = q̇ + q̈ h` through the final clamp, `τ_ff`, the reference; the
/// clamps go into the record.
pub(super) fn command<const N: usize>(
    info: &ModelInfo,
    problem: &Problem<N>,
    qdd: SVector<f64, N>,
    h: f64,
    config: &SemiFlatConfig,
    mut record: UpdateRecord,
) -> Solution<N> {
    let (q, qd) = (problem.q, problem.qd);
    let mut velocity = Vec::with_capacity(info.joints.len());
    for joint in info.joints {
        let c = joint.coordinate;
        let unclamped = qd[c] + qdd[c] * h;
        let mut command = unclamped;
        let mut reason = "";
        if config.joint_stops {
            // q + ½ (q̇ + q̇_d) h inside the stops.
            let upper = 2.0 * (joint.upper - q[c]) / h - qd[c];
            let lower = 2.0 * (joint.lower - q[c]) / h - qd[c];
            if command > upper || command < lower {
                command = command.clamp(lower, upper);
                reason = "stop";
            }
        }
        if config.speed_limits && command.abs() > joint.max_speed {
            command = command.clamp(-joint.max_speed, joint.max_speed);
            reason = if reason.is_empty() {
                "speed"
            } else {
                "stop+speed"
            };
        }
        // A change below CLAMP_NOISE is rounding at a bound the solve met
        // (within its band), not a clamp.
        if !reason.is_empty() && (command - unclamped).abs() > CLAMP_NOISE {
            record.clamped.push(Clamp {
                joint: joint.name.to_string(),
                unclamped,
                command,
                reason,
                met: false,
            });
        }
        velocity.push(command);
    }
    let feedforward = if config.feedforward {
        record.tau.clone()
    } else {
        vec![0.0; info.joints.len()]
    };
    record.command = velocity.clone();
    record.feedforward = feedforward.clone();
    Solution {
        qdd,
        command: Command {
            velocity,
            feedforward,
            reference: config
                .anchor_reference
                .then(|| info.joints.iter().map(|j| q[j.coordinate]).collect()),
        },
        record,
    }
}
