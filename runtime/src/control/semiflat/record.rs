//! What one semi-flat update records: per goal, per clamp, per solve.

use std::sync::{Arc, Mutex};

use serde::Serialize;

use crate::control::goals::{Goal, GoalRow, LawUsed, Resolved};

/// What became of one goal at one update.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum GoalStatus {
    /// Met exactly; took one degree of freedom.
    Active,
    /// Dependent on the rows above it and already met.
    Redundant,
    /// Dependent on the rows above it and not met: skipped.
    Conflicting,
    /// Dropped because a command was clamped (paper Eq. 12).
    Dropped,
    /// Not met within the tolerance: met as closely as the constraints and
    /// the goals above it allow (constrained solve).
    Unmet,
    /// No row in this contact state.
    NotApplicable,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GoalOutcome {
    pub name: String,
    pub status: GoalStatus,
    /// Row · x − rhs of the final solve (0 for `NotApplicable`), in `unit`.
    pub residual: f64,
    /// The residual's unit: `m/s²`, `rad/s²`, `N` (a rigid contact force)
    /// or `N/s` (a force rate on the deformable ground).
    pub unit: &'static str,
    /// The law's formula used (None for `NotApplicable`).
    pub law: Option<LawUsed>,
    /// A force goal turned into "reach the surface".
    pub reaching_surface: bool,
}

/// A clamped command (paper Eq. 12).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Clamp {
    pub joint: String,
    /// q̇ + q̈ h before clamping, rad/s.
    pub unclamped: f64,
    /// The command sent, rad/s.
    pub command: f64,
    /// `"stop"`, `"speed"`, or `"stop+speed"` (the stop clamp, then the
    /// speed clamp on its result).
    pub reason: &'static str,
    /// The final solve met the fixed acceleration (q̇_d,clamped − q̇)/h; false
    /// when it conflicts with the rows above it (more clamped joints than
    /// degrees of freedom). The clamped command is sent either way. Always
    /// false for the constrained solve, whose final clamp acts after it.
    pub met: bool,
}

/// A goal's outcome: its law, unit and residual from its row.
pub(crate) fn goal_outcome<const N: usize>(
    goal: &Goal,
    row: Option<&GoalRow<N>>,
    status: GoalStatus,
    residual: f64,
) -> GoalOutcome {
    let (law, reaching_surface, unit) = match row {
        Some(GoalRow::Acceleration {
            law,
            reaching_surface,
            ..
        }) => {
            let unit = match (law, reaching_surface, goal.quantity) {
                (LawUsed::ForceRate, _, _) => "N/s",
                (_, true, _) => "m/s²",
                (_, _, Resolved::BodyAngle { .. } | Resolved::Joint { .. }) => "rad/s²",
                _ => "m/s²",
            };
            (Some(*law), *reaching_surface, unit)
        }
        Some(GoalRow::Force { .. }) => (Some(LawUsed::ForceDirect), false, "N"),
        _ => (None, false, ""),
    };
    GoalOutcome {
        name: goal.name.clone(),
        status,
        residual,
        unit,
        law,
        reaching_surface,
    }
}

impl UpdateRecord {
    /// Appends a goal's outcome and its name to the list of its status.
    pub(crate) fn push_goal(&mut self, outcome: GoalOutcome) {
        let name = outcome.name.clone();
        match outcome.status {
            GoalStatus::Active => self.active.push(name),
            GoalStatus::Redundant => self.redundant.push(name),
            GoalStatus::Conflicting => self.conflicting.push(name),
            GoalStatus::Dropped => self.dropped.push(name),
            GoalStatus::NotApplicable => self.not_applicable.push(name),
            GoalStatus::Unmet => self.unmet.push(name),
        }
        self.goals.push(outcome);
    }
}

/// Shared handle on a controller's per-update records.
pub type Records = Arc<Mutex<Vec<UpdateRecord>>>;

/// Everything about one control update.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UpdateRecord {
    pub t: f64,
    pub phase: String,
    /// Goal names by status (priority order).
    pub active: Vec<String>,
    pub redundant: Vec<String>,
    pub conflicting: Vec<String>,
    pub dropped: Vec<String>,
    pub not_applicable: Vec<String>,
    /// Constrained solve: goals met only as closely as the constraints allow.
    pub unmet: Vec<String>,
    /// Every goal, in priority order.
    pub goals: Vec<GoalOutcome>,
    /// Paper solve: the clamps of Eq. (12). Constrained solve: the final
    /// clamp of the command, which acts only where a softened limit was
    /// violated.
    pub clamped: Vec<Clamp>,
    /// Joints held (q̈_j = 0) this update.
    pub held: Vec<String>,
    /// `"paper"` or `"constrained"`.
    pub solver: &'static str,
    /// Wall time of the solve (goal rows included, prediction excluded), s.
    pub solve_time: f64,
    /// Paper: solves done (1 + clamping rounds). Constrained: interior-point
    /// solves (0 when every level was met on the first exact candidate).
    pub solves: usize,
    /// max |row · x − rhs| over the dynamics and constraint rows (the
    /// constrained solve: the equations of motion; its closed-contact and
    /// held-joint rows are softened, their slack is in `qp`).
    pub dynamics_residual: f64,
    /// Singular values of the hard rows counted as zero.
    pub hard_rank_deficiency: usize,
    pub qdd: Vec<f64>,
    /// Per closed rigid contact: (point name, [Fx, Fy]).
    pub lambda: Vec<(String, [f64; 2])>,
    /// Per joint, N·m.
    pub tau: Vec<f64>,
    /// Per joint q̇_d, rad/s.
    pub command: Vec<f64>,
    /// Per joint τ_ff sent, N·m.
    pub feedforward: Vec<f64>,
    /// The stop signal commanded zero speed.
    pub stopped: bool,
    /// The stop signal's command of an earlier update of this phase sent
    /// again without a solve: the COM still slower than the limit, the
    /// same contacts, q within [`SemiFlatConfig::stop_hold`] of where it
    /// was solved (the joint speeds are not checked: the COM's is). The
    /// rest of the record is that solve's (its goals, q̈, λ, τ and clamps,
    /// at the state it was solved at), with no solve time and no solves.
    ///
    /// [`SemiFlatConfig::stop_hold`]: crate::control::semiflat::spec::SemiFlatConfig::stop_hold
    pub stop_held: bool,
    /// The phase holds the posture it started in with the servos alone
    /// (`hold_posture`): the command sent was zero speed and no
    /// feed-forward at those angles; q̈, τ and the goals are the solve's,
    /// not sent.
    pub posture_held: bool,
    /// Planned from the state predicted at t + h
    /// ([`SemiFlatConfig::predict_delay`]); q̈ and the goal residuals are
    /// those of that state.
    ///
    /// [`SemiFlatConfig::predict_delay`]: crate::control::semiflat::spec::SemiFlatConfig::predict_delay
    pub predicted: bool,
    /// The constrained solve's own record.
    pub qp: Option<QpRecord>,
    /// Why the solve failed, in a `hold_posture` phase, whose command does
    /// not depend on it: the held posture was sent, q̈, τ and λ are empty.
    pub failure: Option<String>,
}

/// What the constrained solve did at one update.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QpRecord {
    /// Inequalities at or beyond a bound (`tau_qw_upper`, `speed_qft_upper`,
    /// `barrier_nose`, `friction_rear_tip_forward`, `ground_front_tip`, …).
    pub active: Vec<String>,
    /// Softened rows that are violated: (name, excess), in g (accelerations
    /// divided by the model's gravity).
    pub slack: Vec<(String, f64)>,
    /// Per joint held at a stop: (joint, stop torque), N·m.
    pub stop_torque: Vec<(String, f64)>,
    /// The solution is exact on its active set (polished or met on an exact
    /// candidate), not an interior-point iterate.
    pub exact: bool,
    /// Largest excess of a hard row (normalised units).
    pub hard_excess: f64,
    /// Interior-point solves that did not end `Solved`.
    pub warnings: Vec<String>,
}
