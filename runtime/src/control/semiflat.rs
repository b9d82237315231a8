//! Semi-flat input generation (paper §2.3–3.2, Eqs. 5, 9, 11, 12; SPEC.md §7).
//!
//! The controller ([`SemiFlatController`]: phases, held joints, the stop
//! signal, delay prediction) runs one solve per update, chosen by
//! [`SemiFlatConfig::solver`]: the constrained program of
//! [`crate::control::constrained`] (the default, ours) or the paper's
//! literal solve below (`solver: Paper`, [`solve_update`]). Both share the
//! rows built here (the equations of motion, closed contacts, goal rows).
//!
//! At one control update, one linear system in `x = [q̈ (N), λ, τ]` — λ two
//! per closed rigid contact (one for a sliding tip), τ one per revolute
//! joint — is solved (paper Eq. 9; Eq. 11 on the deformable ground):
//!
//! ```text
//! M̄ q̈ − T_cᵀ λ − B τ = d_EOM + Σ J_iᵀ F_i     (deformable contact forces known)
//! T_c q̈              = −J̇ q̇                   (closed rigid contacts)
//! q̈_j                = 0                       (held joints)
//! T_d q̈              = a_d − J̇_d q̇            (one row per goal, paper Eq. 6)
//! λ_i                = F_d                     (a rigid contact force goal)
//! ```
//!
//! **Solve (ours): lexicographic priorities by sequential null-space
//! projection.** The dynamics and constraint rows (the "hard" rows) are
//! solved first by SVD (rank-revealing: dependent rows, as in the paper's
//! double contact on the rigid surface, are handled by the pseudo-inverse);
//! their null space Z is kept. Then each row in priority order — the
//! accelerations fixed by clamping, then the goals as listed — is applied
//! inside the current null space: if its projection `r Z` is independent
//! (‖r Z‖ > `rank_tolerance`·‖r‖) the minimum-norm step in span(Z) satisfies
//! it exactly and Z shrinks by one dimension; otherwise the goal is
//! *redundant* (already satisfied to `consistency_tolerance`) or
//! *conflicting* (skipped: it cannot be met without violating a
//! higher-priority row). So the dynamics and constraints hold exactly, each
//! goal is met exactly unless it conflicts with goals above it, and freedom
//! left after the last goal is resolved by the minimum-norm x.
//!
//! **Commands, paper Eq. (12).** `q̇_d = q̇ + q̈ h`; if `q + q̇_d h` would pass
//! a joint stop, `q̇_d = (q_lim − q)/h`; then `|q̇_d| ≤ u_lim`. For each
//! joint whose command was clamped, the lowest-priority goal still applied
//! (one that took a degree of freedom) is dropped and that joint's
//! acceleration is fixed to `(q̇_d,clamped − q̇)/h`; the system is solved
//! again until no new joint clamps (at most one round per joint).
//!
//! **Delay compensation (ours, [`SemiFlatConfig::predict_delay`]).** The
//! controller solves at the state predicted for t + h, when its command
//! takes effect ([`predict_state`]), and restarts the servo's reference
//! there ([`SemiFlatConfig::anchor_reference`]). Nothing
//! here divides by a pivot that can vanish, so singular systems give finite
//! numbers and the record says which goals were dropped or skipped.

use std::sync::{Arc, Mutex};

use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};

use crate::contact::deformable::DeformableGround;
use crate::control::constrained::ConstrainedConfig;
use crate::control::controller::{Command, ContactState, Controller, Observation};
use crate::control::goals::{
    Axis, Goal, GoalContext, GoalError, GoalRow, GoalSpec, LawUsed, Resolved, TipContact,
};
use crate::model::Model;

/// Numerical choices of the semi-flat solve (all ours).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SemiFlatConfig {
    /// Control delay h of Eq. (12), s; `None` = the model's.
    #[serde(default)]
    pub control_delay: Option<f64>,
    /// Return the solved τ as the servo's feed-forward τ_ff (SPEC.md §6).
    #[serde(default = "yes")]
    pub feedforward: bool,
    /// Singular values below this × the largest count as zero; a goal row
    /// whose part in the remaining null space is below this × its norm is
    /// dependent.
    #[serde(default = "default_rank_tolerance")]
    pub rank_tolerance: f64,
    /// A dependent goal counts as met (redundant) when its residual is below
    /// this × (1 + |rhs| + ‖row‖·‖x‖).
    #[serde(default = "default_consistency_tolerance")]
    pub consistency_tolerance: f64,
    /// Apply the joint-stop clamp of Eq. (12) (the constrained solve: the
    /// position bounds over h and the final stop clamp).
    #[serde(default = "yes")]
    pub joint_stops: bool,
    /// Apply the speed clamp of Eq. (12) (the constrained solve: the speed
    /// bounds over h and the final speed clamp).
    #[serde(default = "yes")]
    pub speed_limits: bool,
    /// Plan from the state predicted for the instant the command takes
    /// effect, t + h, instead of the sampled state **(ours)**. The
    /// prediction holds each joint's acceleration at (q̇_d,prev − q̇)/h,
    /// q̇_d,prev the command last sent (in effect until then), the base
    /// following from the dynamics and closed contacts, for h. With the
    /// literal Eq. (12) (`false`) and a timed goal with ts = h, a joint
    /// error obeys e_{k+1} = −e_{k−1}: an undamped oscillation of period
    /// 4h that the clamps turn into bang-bang commands (README).
    #[serde(default = "yes")]
    pub predict_delay: bool,
    /// Send the joint angles of the state the plan starts from as the
    /// servo's position reference at the instant the command takes effect
    /// **(ours)**; `false`: q_d is the running integral of the commands,
    /// which drifts from q after impacts and clamps (SPEC.md §6).
    #[serde(default = "yes")]
    pub anchor_reference: bool,
    /// Which solve each update runs **(ours)**: the constrained quadratic
    /// program (default) or the paper's Eq. 9 with clamp-and-drop.
    #[serde(default)]
    pub solver: Solver,
}

/// The solve of one semi-flat update.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
pub enum Solver {
    /// One lexicographic quadratic program per update with the robot's and
    /// the ground's limits as constraints ([`crate::control::constrained`]).
    Constrained(ConstrainedConfig),
    /// Paper Eq. (9) with the clamp-and-drop rule of Eq. (12)
    /// ([`solve_update`]).
    Paper,
}

impl Default for Solver {
    fn default() -> Self {
        Solver::Constrained(ConstrainedConfig::default())
    }
}

impl SemiFlatConfig {
    /// Checks the numbers: `Err((field path, expectation))`, the path from
    /// this config (`["solver", "friction"]`).
    pub fn check(&self) -> Result<(), (Vec<&'static str>, String)> {
        if let Some(h) = self.control_delay
            && !(h.is_finite() && h > 0.0)
        {
            return Err((
                vec!["control_delay"],
                format!("expected a positive number of seconds, found {h}"),
            ));
        }
        for (name, v) in [
            ("rank_tolerance", self.rank_tolerance),
            ("consistency_tolerance", self.consistency_tolerance),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err((
                    vec![name],
                    format!("expected a number in (0, 1), found {v}"),
                ));
            }
        }
        if let Solver::Constrained(c) = &self.solver {
            c.check().map_err(|(field, message)| {
                let mut path = vec!["solver"];
                path.push(field);
                (path, message)
            })?;
        }
        Ok(())
    }
}

fn yes() -> bool {
    true
}
fn default_rank_tolerance() -> f64 {
    1e-9
}
fn default_consistency_tolerance() -> f64 {
    1e-9
}

impl Default for SemiFlatConfig {
    fn default() -> Self {
        SemiFlatConfig {
            control_delay: None,
            feedforward: true,
            rank_tolerance: default_rank_tolerance(),
            consistency_tolerance: default_consistency_tolerance(),
            joint_stops: true,
            speed_limits: true,
            predict_delay: true,
            anchor_reference: true,
            solver: Solver::default(),
        }
    }
}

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
    /// Planned from the state predicted at t + h
    /// ([`SemiFlatConfig::predict_delay`]); q̈ and the goal residuals are
    /// those of that state.
    pub predicted: bool,
    /// The constrained solve's own record.
    pub qp: Option<QpRecord>,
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
    pub ground: Option<&'a DeformableGround>,
}

/// The result of one update.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution<const N: usize> {
    pub qdd: SVector<f64, N>,
    pub command: Command,
    pub record: UpdateRecord,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RowStatus {
    Independent,
    Redundant,
    Conflicting,
}

/// Rows `a x = b` solved by priority: hard rows first (least squares with
/// the pseudo-inverse), then each prioritized row in the remaining null space.
struct Prioritized {
    x: DVector<f64>,
    status: Vec<RowStatus>,
    hard_deficiency: usize,
}

fn prioritized(
    hard_a: &DMatrix<f64>,
    hard_b: &DVector<f64>,
    rows: &[(DVector<f64>, f64)],
    rank_tolerance: f64,
    consistency_tolerance: f64,
) -> Prioritized {
    let n = hard_a.ncols();
    let m = hard_a.nrows();
    // Padding to at least n rows makes the SVD's Vᵀ square, so the null
    // space is all of it (zero rows add zero singular values).
    let rows_padded = m.max(n);
    let mut a = DMatrix::zeros(rows_padded, n);
    a.rows_mut(0, m).copy_from(hard_a);
    let mut b = DVector::zeros(rows_padded);
    b.rows_mut(0, m).copy_from(hard_b);
    let svd = a.svd(true, true);
    let largest = svd.singular_values.max();
    let cut = rank_tolerance * largest.max(f64::MIN_POSITIVE);
    let mut x = svd.solve(&b, cut).unwrap_or_else(|_| DVector::zeros(n));
    if !x.iter().all(|v| v.is_finite()) {
        x = DVector::zeros(n);
    }
    let v_t = svd.v_t.as_ref().expect("computed");
    let null: Vec<usize> = (0..n).filter(|&i| svd.singular_values[i] <= cut).collect();
    let hard_deficiency = null.len().saturating_sub(n.saturating_sub(m));
    let mut z = DMatrix::zeros(n, null.len());
    for (k, &i) in null.iter().enumerate() {
        z.set_column(k, &v_t.row(i).transpose());
    }
    let mut status = Vec::with_capacity(rows.len());
    for (r, rhs) in rows {
        let norm = r.norm();
        let residual = rhs - r.dot(&x);
        let w = z.tr_mul(r);
        let wn = w.norm();
        if z.ncols() > 0 && norm > 0.0 && wn > rank_tolerance * norm {
            x += &z * (&w * (residual / (wn * wn)));
            z = complement(&z, &w);
            status.push(RowStatus::Independent);
        } else {
            let scale = 1.0 + rhs.abs() + norm * x.amax();
            status.push(if residual.abs() <= consistency_tolerance * scale {
                RowStatus::Redundant
            } else {
                RowStatus::Conflicting
            });
        }
    }
    Prioritized {
        x,
        status,
        hard_deficiency,
    }
}

/// (point name, [Fx, Fy]) of a closed rigid contact from x.
pub(crate) fn contact_force<const N: usize>(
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

/// Orthonormal basis of the part of span(Z) orthogonal to Z w (Z has
/// orthonormal columns): Z · H[:, 1..] with H the Householder reflection
/// mapping w/‖w‖ to ∓e1.
pub(crate) fn complement(z: &DMatrix<f64>, w: &DVector<f64>) -> DMatrix<f64> {
    let k = w.len();
    let u = w / w.norm();
    let mut v = u.clone();
    v[0] += if u[0] >= 0.0 { 1.0 } else { -1.0 };
    let vv = v.norm_squared();
    let h = DMatrix::<f64>::identity(k, k) - (&v * v.transpose()) * (2.0 / vv);
    z * h.columns(1, k - 1)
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

/// The state at t + h if each joint accelerates uniformly to `previous`
/// (the command in effect until the new one takes effect; zero for a joint
/// that would pass its stop, which also bounds q̂) and the base
/// follows from the dynamics and the closed contacts of `problem`: the
/// hard rows with every joint acceleration fixed, `q̂ = q + q̇ h + q̈ h²/2`,
/// `q̂̇ = q̇ + q̈ h` ([`SemiFlatConfig::predict_delay`]). Contact modes are
/// taken as they are at the sample.
pub fn predict_state<M: Model<N>, const N: usize>(
    model: &M,
    problem: &Problem<N>,
    previous: &[f64],
    h: f64,
    config: &SemiFlatConfig,
) -> Result<(SVector<f64, N>, SVector<f64, N>), SemiFlatError> {
    let info = model.info();
    let (q, qd) = (problem.q, problem.qd);
    let layout = Layout::of(problem.contacts, N, info.joints.len());
    let (hard_a, hard_b) = hard_rows(model, problem, &layout)?;
    let rows: Vec<(DVector<f64>, f64)> = info
        .joints
        .iter()
        .zip(previous)
        .map(|(joint, &command)| {
            let c = joint.coordinate;
            // A joint that would pass its stop within h stops there.
            let reach = q[c] + 0.5 * h * (qd[c] + command);
            let speed = if reach > joint.upper || reach < joint.lower {
                0.0
            } else {
                command
            };
            let mut r = DVector::zeros(layout.width);
            r[c] = 1.0;
            (r, (speed - qd[c]) / h)
        })
        .collect();
    let solved = prioritized(
        &hard_a,
        &hard_b,
        &rows,
        config.rank_tolerance,
        config.consistency_tolerance,
    );
    let qdd = SVector::<f64, N>::from_iterator(solved.x.rows(0, N).iter().copied());
    let mut q_next = q + qd * h + qdd * (0.5 * h * h);
    let qd_next = qd + qdd * h;
    for joint in info.joints {
        let c = joint.coordinate;
        q_next[c] = q_next[c].clamp(joint.lower, joint.upper);
    }
    if !q_next.iter().chain(qd_next.iter()).all(|v| v.is_finite()) {
        return Err(SemiFlatError::NonFinite);
    }
    Ok((q_next, qd_next))
}

/// One semi-flat update with the paper's solve (Eq. 9/11 with the
/// clamp-and-drop rule of Eq. 12), whatever `config.solver` says (the
/// controller dispatches on it). Never returns non-finite numbers for a
/// finite state.
pub fn solve_update<M: Model<N>, const N: usize>(
    model: &M,
    problem: &Problem<N>,
    config: &SemiFlatConfig,
) -> Result<Solution<N>, SemiFlatError> {
    let start = std::time::Instant::now();
    let mut solution = paper_update(model, problem, config)?;
    solution.record.solve_time = start.elapsed().as_secs_f64();
    Ok(solution)
}

fn paper_update<M: Model<N>, const N: usize>(
    model: &M,
    problem: &Problem<N>,
    config: &SemiFlatConfig,
) -> Result<Solution<N>, SemiFlatError> {
    let info = model.info();
    let (q, qd) = (problem.q, problem.qd);
    if !q.iter().chain(qd.iter()).all(|v| v.is_finite()) {
        return Err(SemiFlatError::NonFinite);
    }
    let h = config.control_delay.unwrap_or(info.control_delay);
    if !(h.is_finite() && h > 0.0) {
        return Err(SemiFlatError::Delay(h));
    }
    let joints = info.joints;
    let layout = Layout::of(problem.contacts, N, joints.len());
    let (hard_a, hard_b) = hard_rows(model, problem, &layout)?;
    // Goal rows (state-dependent only: computed once).
    let ctx = GoalContext {
        h,
        level: problem.level,
        ground: problem.ground,
        contacts: problem.contacts,
    };
    let mut goal_rows = Vec::with_capacity(problem.goals.len());
    for goal in problem.goals {
        let row = goal.row(model, q, qd, &ctx)?;
        goal_rows.push(as_x_row(&row, problem, &layout));
    }
    let mut dropped = vec![false; problem.goals.len()];
    let mut fixed: Vec<(usize, f64)> = Vec::new(); // (joint, command)
    let mut clamps = Vec::new();
    let mut solves = 0;
    loop {
        solves += 1;
        let mut rows = Vec::new();
        for &(j, command) in &fixed {
            let mut r = DVector::zeros(layout.width);
            r[joints[j].coordinate] = 1.0;
            rows.push((r, (command - qd[joints[j].coordinate]) / h));
        }
        let mut goal_index = Vec::new();
        for (g, row) in goal_rows.iter().enumerate() {
            if let (Some(row), false) = (row, dropped[g]) {
                rows.push(row.clone());
                goal_index.push(g);
            }
        }
        let solved = prioritized(
            &hard_a,
            &hard_b,
            &rows,
            config.rank_tolerance,
            config.consistency_tolerance,
        );
        let x = &solved.x;
        // Paper Eq. (12) on the joints not yet fixed.
        let mut new_clamps = Vec::new();
        for (j, joint) in joints.iter().enumerate() {
            if fixed.iter().any(|(f, _)| *f == j) {
                continue;
            }
            let c = joint.coordinate;
            let unclamped = qd[c] + x[c] * h;
            let mut command = unclamped;
            let mut reason = "";
            if config.joint_stops {
                if q[c] + command * h > joint.upper {
                    command = (joint.upper - q[c]) / h;
                    reason = "stop";
                } else if q[c] + command * h < joint.lower {
                    command = (joint.lower - q[c]) / h;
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
            if !reason.is_empty() {
                new_clamps.push((j, unclamped, command, reason));
            }
        }
        if new_clamps.is_empty() {
            let applied: Vec<(usize, RowStatus)> = goal_index
                .iter()
                .zip(&solved.status[fixed.len()..])
                .map(|(g, s)| (*g, *s))
                .collect();
            return Ok(finish(
                model,
                problem,
                &layout,
                &hard_a,
                &hard_b,
                &goal_rows,
                &goal_goals_status(&applied, &dropped, &goal_rows),
                solved,
                &fixed,
                clamps,
                solves,
                h,
                config,
            ));
        }
        // One joint per round, the one furthest beyond its limit: drop the
        // lowest-priority goal that took a degree of freedom, fix the
        // joint's acceleration to its clamped command, solve again.
        let (j, unclamped, command, reason) = new_clamps
            .into_iter()
            .max_by(|a, b| (a.1 - a.2).abs().total_cmp(&(b.1 - b.2).abs()))
            .expect("not empty");
        let lowest = goal_index
            .iter()
            .zip(&solved.status[fixed.len()..])
            .rev()
            .find(|(g, s)| **s == RowStatus::Independent && !dropped[**g])
            .map(|(g, _)| *g);
        if let Some(g) = lowest {
            dropped[g] = true;
        }
        fixed.push((j, command));
        clamps.push(Clamp {
            joint: joints[j].name.to_string(),
            unclamped,
            command,
            reason,
            met: false,
        });
    }
}

/// Per goal: its status from the last solve (or Dropped / NotApplicable).
fn goal_goals_status(
    applied: &[(usize, RowStatus)],
    dropped: &[bool],
    rows: &[Option<(DVector<f64>, f64)>],
) -> Vec<GoalStatus> {
    (0..rows.len())
        .map(|g| {
            if rows[g].is_none() {
                GoalStatus::NotApplicable
            } else if dropped[g] {
                GoalStatus::Dropped
            } else {
                match applied.iter().find(|(i, _)| *i == g).map(|(_, s)| *s) {
                    Some(RowStatus::Independent) => GoalStatus::Active,
                    Some(RowStatus::Redundant) => GoalStatus::Redundant,
                    _ => GoalStatus::Conflicting,
                }
            }
        })
        .collect()
}

/// The dynamics, contact and held-joint rows.
fn hard_rows<M: Model<N>, const N: usize>(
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

#[allow(clippy::too_many_arguments)]
fn finish<M: Model<N>, const N: usize>(
    model: &M,
    problem: &Problem<N>,
    layout: &Layout,
    hard_a: &DMatrix<f64>,
    hard_b: &DVector<f64>,
    goal_rows: &[Option<(DVector<f64>, f64)>],
    status: &[GoalStatus],
    solved: Prioritized,
    fixed: &[(usize, f64)],
    clamps: Vec<Clamp>,
    solves: usize,
    h: f64,
    config: &SemiFlatConfig,
) -> Solution<N> {
    let info = model.info();
    let x = &solved.x;
    let qdd = SVector::<f64, N>::from_iterator(x.rows(0, N).iter().copied());
    let dynamics_residual = (hard_a * x - hard_b).amax();
    let ctx = GoalContext {
        h,
        level: problem.level,
        ground: problem.ground,
        contacts: problem.contacts,
    };
    let mut record = UpdateRecord {
        t: problem.t,
        phase: String::new(),
        active: Vec::new(),
        redundant: Vec::new(),
        conflicting: Vec::new(),
        dropped: Vec::new(),
        not_applicable: Vec::new(),
        unmet: Vec::new(),
        goals: Vec::new(),
        clamped: clamps
            .into_iter()
            .zip(&solved.status)
            .map(|(c, s)| Clamp {
                met: *s != RowStatus::Conflicting,
                ..c
            })
            .collect(),
        held: problem
            .held
            .iter()
            .map(|&j| info.joints[j].name.to_string())
            .collect(),
        solver: "paper",
        solve_time: 0.0,
        solves,
        dynamics_residual,
        hard_rank_deficiency: solved.hard_deficiency,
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
        command: Vec::new(),
        feedforward: Vec::new(),
        stopped: false,
        predicted: false,
        qp: None,
    };
    for (g, goal) in problem.goals.iter().enumerate() {
        let row = goal.row(model, problem.q, problem.qd, &ctx);
        let residual = goal_rows[g].as_ref().map_or(0.0, |(r, rhs)| r.dot(x) - rhs);
        record.push_goal(goal_outcome(goal, row.ok().as_ref(), status[g], residual));
    }
    let qd = problem.qd;
    let mut velocity = Vec::with_capacity(info.joints.len());
    for (j, joint) in info.joints.iter().enumerate() {
        let c = joint.coordinate;
        let v = fixed
            .iter()
            .find(|(f, _)| *f == j)
            .map_or(qd[c] + qdd[c] * h, |(_, v)| *v);
        velocity.push(v);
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
            reference: config.anchor_reference.then(|| {
                info.joints
                    .iter()
                    .map(|j| problem.q[j.coordinate])
                    .collect()
            }),
        },
        record,
    }
}

/// When a goal phase begins (phases advance in order and never go back).
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
pub enum PhaseStart {
    /// At the first update (or as soon as the phase before it is left).
    #[default]
    Immediately,
    /// At the first update at or after this time, s.
    AfterTime(f64),
    /// Once every listed tip has been in contact at least once (the paper's
    /// double-contact phase starts when the second leg pair reaches the
    /// ground, even if a tip is in the air again).
    Touched(Vec<String>),
    /// Ours: once the COM has been slower than `speed` (m/s) for `time`
    /// (s) — after the bounces on the deformable ground.
    Calm { speed: f64, time: f64 },
}

/// A joint held with q̈_j = 0 (paper §3.2, double contact: "the rear shank
/// joint considered constrained") while every tip in `while_closed` is a
/// closed rigid contact (always if empty).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoldSpec {
    pub joint: String,
    #[serde(default)]
    pub while_closed: Vec<String>,
}

/// One goal phase as written in a scenario file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSpec {
    pub name: String,
    #[serde(default)]
    pub start: PhaseStart,
    /// Priority order.
    pub goals: Vec<GoalSpec>,
    #[serde(default)]
    pub hold: Vec<HoldSpec>,
    /// The stop signal (SPEC.md §7): zero joint speed commands once the COM
    /// speed falls below this, m/s.
    #[serde(default)]
    pub stop_below_com_speed: Option<f64>,
    /// Ours: while this phase lasts, every command holds the joint angles
    /// the phase started with (zero speed, no feed-forward), so the
    /// servos' own PD carries the robot — compliant and without the
    /// control delay. The goals are still solved and recorded. On the
    /// deformable ground this carries the bounces: the solve's stiff
    /// commands, one delay late, excite the foot-on-spring mode.
    #[serde(default)]
    pub hold_posture: bool,
}

#[derive(Clone, Debug, PartialEq)]
enum Start {
    Immediately,
    AfterTime(f64),
    Touched(Vec<usize>),
    Calm { speed: f64, time: f64 },
}

#[derive(Clone, Debug, PartialEq)]
struct Phase {
    name: String,
    start: Start,
    goals: Vec<Goal>,
    /// (joint, tips that must be closed)
    hold: Vec<(usize, Vec<usize>)>,
    stop_below_com_speed: Option<f64>,
    hold_posture: bool,
}

/// The ground the controller plans for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlannedGround {
    Rigid { level: f64 },
    Deformable(DeformableGround),
}

impl PlannedGround {
    fn level(&self) -> f64 {
        match self {
            PlannedGround::Rigid { level } => *level,
            PlannedGround::Deformable(g) => g.level,
        }
    }
}

/// The semi-flat controller (paper §3.2): at each update, solve Eq. 9/11
/// with the current phase's goals (with the configured [`Solver`]) and send
/// q̇_d (Eq. 12) and τ_ff.
pub struct SemiFlatController<M, const N: usize> {
    model: M,
    phases: Vec<Phase>,
    current: usize,
    touched: Vec<usize>,
    ground: PlannedGround,
    config: SemiFlatConfig,
    records: Arc<Mutex<Vec<UpdateRecord>>>,
    /// The last command sent (the servo starts holding: zero).
    previous: Vec<f64>,
    /// (phase, joint angles at its start) of a `hold_posture` phase.
    held_posture: Option<(usize, Vec<f64>)>,
    /// Since when the COM has been slower than the next phase's `Calm`
    /// speed, s.
    calm_since: Option<f64>,
}

fn point_named(info: &crate::ModelInfo, goal: &str, name: &str) -> Result<usize, GoalError> {
    info.point_index(name)
        .ok_or_else(|| GoalError::UnknownPoint {
            goal: goal.to_string(),
            name: name.to_string(),
            known: info
                .points
                .iter()
                .map(|p| format!("`{}`", p.name))
                .collect::<Vec<_>>()
                .join(", "),
        })
}

impl<M: Model<N>, const N: usize> SemiFlatController<M, N> {
    /// Resolves the phases against the model; names that do not exist are
    /// errors.
    pub fn new(
        model: M,
        phases: &[PhaseSpec],
        ground: PlannedGround,
        config: SemiFlatConfig,
    ) -> Result<Self, GoalError> {
        let info = model.info();
        config
            .check()
            .map_err(|(path, what)| GoalError::BadNumber {
                goal: "config".into(),
                what: format!("`{}`: {what}", path.join(".")),
            })?;
        let mut resolved = Vec::with_capacity(phases.len());
        for spec in phases {
            let context = format!("phase {}", spec.name);
            let start = match &spec.start {
                PhaseStart::Immediately => Start::Immediately,
                PhaseStart::AfterTime(t) => Start::AfterTime(*t),
                PhaseStart::Calm { speed, time } => {
                    if !(speed.is_finite() && *speed > 0.0 && time.is_finite() && *time >= 0.0) {
                        return Err(GoalError::BadNumber {
                            goal: context,
                            what: format!(
                                "`start: Calm`: speed must be positive and time non-negative (got {speed}, {time})"
                            ),
                        });
                    }
                    Start::Calm {
                        speed: *speed,
                        time: *time,
                    }
                }
                PhaseStart::Touched(tips) => Start::Touched(
                    tips.iter()
                        .map(|t| point_named(info, &context, t))
                        .collect::<Result<_, _>>()?,
                ),
            };
            let mut hold = Vec::new();
            for h in &spec.hold {
                let j = info
                    .joint_index(&h.joint)
                    .ok_or_else(|| GoalError::UnknownJoint {
                        goal: context.clone(),
                        name: h.joint.clone(),
                        known: info
                            .joints
                            .iter()
                            .map(|j| format!("`{}`", j.name))
                            .collect::<Vec<_>>()
                            .join(", "),
                    })?;
                let tips = h
                    .while_closed
                    .iter()
                    .map(|t| point_named(info, &context, t))
                    .collect::<Result<_, _>>()?;
                hold.push((j, tips));
            }
            resolved.push(Phase {
                name: spec.name.clone(),
                start,
                goals: crate::control::goals::resolve_all(&spec.goals, info)?,
                hold,
                stop_below_com_speed: spec.stop_below_com_speed,
                hold_posture: spec.hold_posture,
            });
        }
        Ok(SemiFlatController {
            model,
            phases: resolved,
            current: 0,
            touched: Vec::new(),
            ground,
            config,
            records: Arc::new(Mutex::new(Vec::new())),
            previous: vec![0.0; info.joints.len()],
            held_posture: None,
            calm_since: None,
        })
    }

    /// One goal set for the whole run.
    pub fn single(
        model: M,
        goals: &[GoalSpec],
        ground: PlannedGround,
        config: SemiFlatConfig,
    ) -> Result<Self, GoalError> {
        let phase = PhaseSpec {
            name: "goals".into(),
            start: PhaseStart::Immediately,
            goals: goals.to_vec(),
            hold: Vec::new(),
            stop_below_com_speed: None,
            hold_posture: false,
        };
        Self::new(model, &[phase], ground, config)
    }

    /// The per-update records, shared: read them during or after a run.
    pub fn records(&self) -> Records {
        Arc::clone(&self.records)
    }

    /// Name of the phase in force.
    pub fn phase(&self) -> Option<&str> {
        self.phases.get(self.current).map(|p| p.name.as_str())
    }

    fn advance(&mut self, t: f64) {
        while self.current + 1 < self.phases.len() {
            let ready = match &self.phases[self.current + 1].start {
                Start::Immediately => true,
                Start::AfterTime(at) => t >= *at - 1e-12,
                Start::Touched(tips) => tips.iter().all(|p| self.touched.contains(p)),
                Start::Calm { time, .. } => self.calm_since.is_some_and(|c| t - c >= *time - 1e-12),
            };
            if !ready {
                break;
            }
            self.current += 1;
        }
    }

    /// One update from an observation (what [`Controller::command`] does,
    /// returning the record as well).
    pub fn update(&mut self, observation: &Observation) -> Result<Solution<N>, SemiFlatError> {
        for (got, _) in [(observation.q.len(), 0), (observation.qd.len(), 0)] {
            if got != N {
                return Err(SemiFlatError::Size { got, expected: N });
            }
        }
        let q = SVector::<f64, N>::from_column_slice(observation.q);
        let qd = SVector::<f64, N>::from_column_slice(observation.qd);
        let contacts: Vec<(usize, TipContact)> =
            observation.contacts.iter().map(tip_contact).collect();
        for (p, c) in &contacts {
            if *c != TipContact::Open && !self.touched.contains(p) {
                self.touched.push(*p);
            }
        }
        if let Some(Start::Calm { speed, .. }) = self.phases.get(self.current + 1).map(|p| &p.start)
        {
            let calm = (self.model.com_jacobian(&q) * qd).norm() < *speed;
            self.calm_since = match (calm, self.calm_since) {
                (true, Some(since)) => Some(since),
                (true, None) => Some(observation.t),
                (false, _) => None,
            };
        }
        self.advance(observation.t);
        if let Some(phase) = self.phases.get_mut(self.current) {
            for goal in &mut phase.goals {
                goal.anchor(&self.model, &q, &qd);
            }
        }
        let info = self.model.info();
        let empty = Phase {
            name: "none".into(),
            start: Start::Immediately,
            goals: Vec::new(),
            hold: Vec::new(),
            stop_below_com_speed: None,
            hold_posture: false,
        };
        let phase = self.phases.get(self.current).unwrap_or(&empty);
        let closed = |p: &usize| {
            contacts
                .iter()
                .any(|(c, m)| c == p && *m == TipContact::Pivot)
        };
        let held: Vec<usize> = phase
            .hold
            .iter()
            .filter(|(_, tips)| tips.iter().all(closed))
            .map(|(j, _)| *j)
            .collect();
        let deformable = match &self.ground {
            PlannedGround::Deformable(g) => Some(g),
            PlannedGround::Rigid { .. } => None,
        };
        let mut problem = Problem {
            t: observation.t,
            q: &q,
            qd: &qd,
            contacts: &contacts,
            held: &held,
            goals: &phase.goals,
            level: self.ground.level(),
            ground: deformable,
        };
        let predicted = if self.config.predict_delay {
            let h = self.config.control_delay.unwrap_or(info.control_delay);
            Some(predict_state(
                &self.model,
                &problem,
                &self.previous,
                h,
                &self.config,
            )?)
        } else {
            None
        };
        if let Some((q_next, qd_next)) = &predicted {
            problem.q = q_next;
            problem.qd = qd_next;
        }
        let mut solution = match &self.config.solver {
            Solver::Paper => solve_update(&self.model, &problem, &self.config)?,
            Solver::Constrained(options) => crate::control::constrained::solve_update(
                &self.model,
                &problem,
                observation.joints,
                &self.config,
                options,
            )?,
        };
        solution.record.predicted = predicted.is_some();
        solution.record.phase = phase.name.clone();
        if let Some(limit) = phase.stop_below_com_speed
            && (self.model.com_jacobian(&q) * qd).norm() < limit
        {
            solution.command.velocity = vec![0.0; info.joints.len()];
            solution.record.command = solution.command.velocity.clone();
            solution.record.stopped = true;
        }
        if phase.hold_posture {
            if self
                .held_posture
                .as_ref()
                .is_none_or(|(p, _)| *p != self.current)
            {
                let angles = info.joints.iter().map(|j| q[j.coordinate]).collect();
                self.held_posture = Some((self.current, angles));
            }
            let zeros = vec![0.0; info.joints.len()];
            solution.command.velocity.clone_from(&zeros);
            solution.command.feedforward.clone_from(&zeros);
            solution.command.reference = self.held_posture.as_ref().map(|(_, a)| a.clone());
            solution.record.command = zeros.clone();
            solution.record.feedforward = zeros;
            solution.record.stopped = true;
        }
        self.previous.clone_from(&solution.command.velocity);
        self.records
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .push(solution.record.clone());
        Ok(solution)
    }
}

/// A contact as the simulator reports it, as the solve sees it.
pub fn tip_contact(state: &ContactState) -> (usize, TipContact) {
    let anchor = state
        .anchor
        .map_or(Vector2::zeros(), |a| Vector2::new(a[0], a[1]));
    let contact = match state.mode {
        "pivot" => TipContact::Pivot,
        "slide" => TipContact::Slide,
        "anchored" => TipContact::Anchored {
            anchor,
            loaded: true,
        },
        "unloaded" => TipContact::Anchored {
            anchor,
            loaded: false,
        },
        _ => TipContact::Open,
    };
    (state.point, contact)
}

impl<M: Model<N>, const N: usize> Controller for SemiFlatController<M, N> {
    fn name(&self) -> String {
        "semiflat".into()
    }

    fn command(&mut self, observation: &Observation) -> Result<Command, String> {
        self.update(observation)
            .map(|s| s.command)
            .map_err(|e| e.to_string())
    }

    fn status(&self) -> crate::control::controller::ControllerStatus {
        let records = self.records.lock().unwrap_or_else(|e| e.into_inner());
        let Some(r) = records.last() else {
            return crate::control::controller::ControllerStatus {
                phase: "pending".into(),
                ..Default::default()
            };
        };
        crate::control::controller::ControllerStatus {
            phase: r.phase.clone(),
            active: r.active.clone(),
            dropped: r.dropped.clone(),
            clamped: r.clamped.iter().map(|c| c.joint.clone()).collect(),
            max_residual: r
                .goals
                .iter()
                .filter(|g| g.status == GoalStatus::Active)
                .map(|g| g.residual.abs())
                .fold(0.0, f64::max),
        }
    }
}
