//! The constrained semi-flat solve (SPEC.md §7, "ours, the default"): the
//! goal rows of paper Eq. (9) (Eq. 11 on the deformable ground) in their
//! priority order become the levels of one lexicographic program
//! ([`crate::control::qp`]) whose constraints are what the robot and the
//! ground cannot break; the limits of paper Eq. (12) become bounds over the
//! control period h instead of clamps that drop goals.
//!
//! Unknowns `x = [q̈ (N), λ (2 per pivot, 1 per slide), λ_stop (one per
//! joint held at a stop), τ (one per joint)]`, scaled to g, body weights
//! (BW) and each joint's torque limit so that units do not decide.
//!
//! **Hard rows** (every solution satisfies them):
//!
//! ```text
//! M̄ q̈ − T_cᵀ λ − S λ_stop − B τ = d_EOM + Σ J_iᵀ F_i    dynamics_<coordinate>
//! λ_n ≥ 0                                              normal_<tip>
//! |λ_t| ≤ μ λ_n           (μ = `friction`; None: none)  friction_<tip>_forward/_backward
//! J_n q̈ + J̇_n q̇ ≥ 0       (a closed tip does not sink) ground_<tip>
//! τ_min ≤ τ ≤ τ_max       (±T_lim, or the envelope)     tau_<joint>
//! λ_stop pushes inward, q̈ does not move it outward     stop_torque_<joint>, stop_<joint>
//! ```
//!
//! A slide's friction force is −μ sign(v_t) λ_n. The envelope (option
//! `torque_speed_envelope`) is the motor's torque–speed line:
//! `τ ≤ T_lim·clamp(1 − q̇/u_lim, −1, 1)`, `τ ≥ −T_lim·clamp(1 + q̇/u_lim, −1, 1)`.
//! The stop torque's complementarity (it acts only while q̈_j = 0) is not a
//! convex constraint and is not imposed: the regularisation keeps λ_stop
//! small where nothing needs it.
//!
//! **Softened rows, three levels above every goal** (a torque limit can
//! make them infeasible; each level minimises the Euclidean norm of its
//! rows' excess, in g):
//!
//! ```text
//! 1  J q̈ = −J̇ q̇                              closure_<tip>_<x|y>  (closed rigid contacts)
//!    q̈_j = 0                                  hold_<joint>         (phase `hold`)
//! 2  ÿ ≥ −k_p (y − level − c) − k_d ẏ         barrier_<point>      (every Protected point)
//! 3  −u_lim ≤ q̇ + q̈ h ≤ u_lim                 speed_<joint>  (beyond it: q̈ not away from it)
//!    q_min ≤ q + q̇ h + ½ q̈ h² ≤ q_max         position_<joint>
//! ```
//!
//! In that order **(ours)**: a closed contact stays closed unless nothing
//! else is possible (the ground decides that, not the plan); a protected
//! point reaching the ground ends the run, a joint planned past its speed or
//! stop only meets the servo's saturation or the stop.
//!
//! **Then one level per applicable goal**, in priority order: `T_d q̈ = a_d −
//! J̇_d q̇` (divided by g), `λ_i = F_d` (by BW), a deformable force-rate row
//! (by BW/h). Then the regularisation `min Σ (w q̈/g)² + (w τ/T_lim)² +
//! (w λ/BW)² + (w λ_stop/T_lim)²`: what the goals leave free is held
//! still.
//!
//! **Why a strict hierarchy, not weights (ours).** The paper's goals are
//! lexicographic (a goal yields only to the goals above it), and that is
//! what the clamp-and-drop rule approximates. With five goals plus the
//! softened limits, weights several orders apart would need some 15 orders
//! of magnitude between the top and the bottom: more than a double holds,
//! and far more than an interior-point method resolves at its 1e-8
//! tolerance. One solve per level costs more, but a level is solved only
//! when its exact candidate fails ([`crate::control::qp`]): a feasible goal
//! set takes no interior-point solve, and polishing meets it to rounding
//! error.
//!
//! **Commands.** `q̇_d = q̇ + q̈ h`, `τ_ff = τ` (when `feedforward`), the
//! reference anchored and the state predicted as in the paper solve. The
//! command then passes a final clamp, `q + ½ (q̇ + q̇_d) h` inside the stops
//! (the position bound above, read for the command) and `|q̇_d| ≤ u_lim`,
//! which acts only where a softened row was violated; the record says so.
//! Where polishing fails, the interior-point solution's τ, λ, λ_stop are
//! clipped into their hard bounds and q̈ taken from the dynamics before
//! the command is formed.

use std::time::Instant;

use nalgebra::{DVector, SVector};
use serde::{Deserialize, Serialize};

use crate::control::controller::{Command, JointLimit};
use crate::control::goals::{GoalContext, GoalRow, LawUsed};
use crate::control::qp::{self, Program, Row, Settings, Side};
use crate::control::semiflat::{
    Clamp, GoalStatus, Layout, Problem, QpRecord, SemiFlatConfig, SemiFlatError, Solution,
    UpdateRecord, as_x_row, closure_rows, contact_force, dynamics_rows, goal_outcome,
};
use crate::model::{Model, PointRole};

/// The constrained solve's choices (all ours). RON:
/// `solver: Constrained((friction: 0.8, barrier_kp: 1111.0, …))`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ConstrainedConfig {
    /// Coulomb μ of the planned rigid ground; `None`: no friction limit (the
    /// paper's pivot). Default 0.8 (rubber on a hard floor, SPEC.md §5).
    #[serde(default = "default_friction")]
    pub friction: Option<f64>,
    /// Bound τ by the motor's torque–speed envelope instead of ±T_lim.
    /// Default false (the simulator's default speed limit is a constraint).
    #[serde(default)]
    pub torque_speed_envelope: bool,
    /// The barrier on every protected point. Default true.
    #[serde(default = "yes")]
    pub barrier: bool,
    /// k_p of the barrier, 1/s². Default 1111 = 1/T², k_d = 66.7 1/s = 2/T:
    /// critically damped with T = 0.03 s = 3h. A point approaching the
    /// ground is planned to stop over a few control periods: faster than
    /// the delay h cannot be tracked, slower wastes the height that remains.
    #[serde(default = "default_barrier_kp")]
    pub barrier_kp: f64,
    /// k_d of the barrier, 1/s. Default 66.7 (see `barrier_kp`).
    #[serde(default = "default_barrier_kd")]
    pub barrier_kd: f64,
    /// The height above the ground the barrier steers toward, m: `y − level`
    /// in the barrier is measured from `level + barrier_clearance`. Default
    /// 0.01 (a point approaching exactly the ground level would touch it
    /// with the first tracking error).
    #[serde(default = "default_barrier_clearance")]
    pub barrier_clearance: f64,
    /// Regularisation weight of q̈/g (every coordinate). Default 1: what the
    /// goals leave free is held still rather than let go (a tie-break on
    /// torque alone lets the free directions fall under gravity).
    #[serde(default = "one")]
    pub acceleration_weight: f64,
    /// Regularisation weight of τ/T_lim. Default 0.1.
    #[serde(default = "default_torque_weight")]
    pub torque_weight: f64,
    /// Regularisation weight of λ/BW. Default 0.01 (keeps internal
    /// squeezes between two closed tips small).
    #[serde(default = "default_force_weight")]
    pub force_weight: f64,
    /// Regularisation weight of λ_stop/T_lim. Default 0.01.
    #[serde(default = "default_force_weight")]
    pub stop_weight: f64,
    /// A goal counts as met (`Active`) when its residual is below this, in
    /// g for accelerations, BW for forces, BW/h for force rates. Default 1e-6.
    #[serde(default = "default_goal_tolerance")]
    pub goal_tolerance: f64,
    /// The interior-point gap and feasibility tolerances. Default 1e-8
    /// (1e-9 doubles the iterations; polishing gives the exact solution).
    #[serde(default = "default_qp_tolerance")]
    pub qp_tolerance: f64,
    /// How far a level may move a row of a level above from its optimum,
    /// normalised units. Default 1e-8.
    #[serde(default = "default_band")]
    pub band: f64,
    /// Distance to a bound below which an inequality is active, normalised
    /// units. Default 1e-6.
    #[serde(default = "default_active_tolerance")]
    pub active_tolerance: f64,
    /// Replace the interior-point solution by the exact one on its active
    /// set when that is admissible. Default true.
    #[serde(default = "yes")]
    pub polish: bool,
    /// How much worse than the interior-point optimum a level of the
    /// polished solution may be, as a fraction of it (plus `band`): the
    /// interior-point optimum uses the `band` of the levels above, and
    /// where torque limits make the problem stiff that buys it slightly
    /// more than the exact optimum gets. Default 1e-4.
    #[serde(default = "default_polish_tolerance")]
    pub polish_tolerance: f64,
    /// Interior-point iterations per solve. Default 100.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: u32,
}

fn default_friction() -> Option<f64> {
    Some(0.8)
}
fn yes() -> bool {
    true
}
fn one() -> f64 {
    1.0
}
fn default_barrier_kp() -> f64 {
    1.0 / (0.03 * 0.03)
}
fn default_barrier_kd() -> f64 {
    2.0 / 0.03
}
fn default_barrier_clearance() -> f64 {
    0.01
}
fn default_torque_weight() -> f64 {
    0.1
}
fn default_force_weight() -> f64 {
    0.01
}
fn default_goal_tolerance() -> f64 {
    1e-6
}
fn default_qp_tolerance() -> f64 {
    1e-8
}
fn default_band() -> f64 {
    1e-8
}
fn default_active_tolerance() -> f64 {
    1e-6
}
fn default_polish_tolerance() -> f64 {
    1e-4
}
fn default_max_iterations() -> u32 {
    100
}

impl Default for ConstrainedConfig {
    fn default() -> Self {
        ConstrainedConfig {
            friction: default_friction(),
            torque_speed_envelope: false,
            barrier: true,
            barrier_kp: default_barrier_kp(),
            barrier_kd: default_barrier_kd(),
            barrier_clearance: default_barrier_clearance(),
            acceleration_weight: 1.0,
            torque_weight: default_torque_weight(),
            force_weight: default_force_weight(),
            stop_weight: default_force_weight(),
            goal_tolerance: default_goal_tolerance(),
            qp_tolerance: default_qp_tolerance(),
            band: default_band(),
            active_tolerance: default_active_tolerance(),
            polish: true,
            polish_tolerance: default_polish_tolerance(),
            max_iterations: default_max_iterations(),
        }
    }
}

impl ConstrainedConfig {
    /// `Err((field, expectation))` for a bad number.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if let Some(mu) = self.friction
            && !(mu.is_finite() && mu >= 0.0)
        {
            return Err(("friction", format!("expected μ ≥ 0 or None, found {mu}")));
        }
        for (name, v) in [
            ("barrier_kp", self.barrier_kp),
            ("barrier_kd", self.barrier_kd),
            ("barrier_clearance", self.barrier_clearance),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((name, format!("expected a number ≥ 0, found {v}")));
            }
        }
        for (name, v) in [
            ("acceleration_weight", self.acceleration_weight),
            ("torque_weight", self.torque_weight),
            ("force_weight", self.force_weight),
            ("stop_weight", self.stop_weight),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((name, format!("expected a positive weight, found {v}")));
            }
        }
        for (name, v) in [
            ("goal_tolerance", self.goal_tolerance),
            ("qp_tolerance", self.qp_tolerance),
            ("band", self.band),
            ("active_tolerance", self.active_tolerance),
            ("polish_tolerance", self.polish_tolerance),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err((name, format!("expected a tolerance in (0, 1), found {v}")));
            }
        }
        if self.max_iterations == 0 {
            return Err(("max_iterations", "expected at least 1".into()));
        }
        Ok(())
    }
}

/// Command changes of the final clamp below this are not recorded, rad/s.
const CLAMP_NOISE: f64 = 1e-6;

fn unit_row(width: usize, col: usize, value: f64) -> DVector<f64> {
    let mut a = DVector::zeros(width);
    a[col] = value;
    a
}

/// An interior-point solution meets the hard rows only to its tolerance:
/// clip τ, λ and λ_stop into their bounds (torque, cone, stop sign) and
/// take q̈ from the equations of motion, so that the plan sent obeys them
/// to rounding; the softened rows move by as little.
#[allow(clippy::too_many_arguments)]
fn project(
    x: &mut DVector<f64>,
    n: usize,
    program: &Program,
    d: &DVector<f64>,
    layout: &Layout,
    dyn_a: &nalgebra::DMatrix<f64>,
    dyn_b: &DVector<f64>,
    friction: Option<f64>,
) {
    // Single-variable hard bounds (τ, λ_n, λ_stop, stop q̈ excluded: q̈
    // follows from the dynamics).
    for r in &program.hard {
        let nonzero: Vec<usize> = (0..r.a.len()).filter(|&i| r.a[i] != 0.0).collect();
        if let [i] = nonzero[..]
            && i >= n
        {
            let v = x[i] / d[i] * r.a[i];
            let clipped = v.clamp(r.lower, r.upper);
            x[i] = clipped / r.a[i] * d[i];
        }
    }
    if let Some(mu) = friction {
        for l in layout.lambda.iter().filter(|l| l.rows == 2) {
            let normal = x[l.col + 1].max(0.0);
            x[l.col + 1] = normal;
            x[l.col] = x[l.col].clamp(-mu * normal, mu * normal);
        }
    }
    // M̄ q̈ = b − (the force columns) x.
    let forces = dyn_a.columns(n, dyn_a.ncols() - n) * x.rows(n, x.len() - n);
    let mass = dyn_a.columns(0, n).into_owned();
    if let Some(qdd) = mass.lu().solve(&(dyn_b - forces)) {
        x.rows_mut(0, n).copy_from(&qdd);
    }
}

/// One constrained update (module doc). `joints` is the stop state of each
/// joint at the sample (empty: none at a stop). Never returns non-finite
/// numbers for a finite state.
pub fn solve_update<M: Model<N>, const N: usize>(
    model: &M,
    problem: &Problem<N>,
    joints: &[JointLimit],
    config: &SemiFlatConfig,
    options: &ConstrainedConfig,
) -> Result<Solution<N>, SemiFlatError> {
    let start = Instant::now();
    let info = model.info();
    let (q, qd) = (problem.q, problem.qd);
    if !q.iter().chain(qd.iter()).all(|v| v.is_finite()) {
        return Err(SemiFlatError::NonFinite);
    }
    let h = config.control_delay.unwrap_or(info.control_delay);
    if !(h.is_finite() && h > 0.0) {
        return Err(SemiFlatError::Delay(h));
    }
    let g = if info.gravity > 0.0 {
        info.gravity
    } else {
        1.0
    };
    let bw = if info.weight() > 0.0 {
        info.weight()
    } else {
        1.0
    };
    // Joints held at a stop, and which one (+1 upper, −1 lower).
    let stop_side = |j: usize| match joints.get(j) {
        Some(JointLimit::UpperStop) => 1.0,
        Some(JointLimit::LowerStop) => -1.0,
        _ => 0.0,
    };
    let stops: Vec<usize> = (0..info.joints.len())
        .filter(|&j| stop_side(j) != 0.0)
        .collect();
    let layout = Layout::with(problem.contacts, N, &stops, info.joints.len(), |i| {
        let (p, _) = problem.contacts[i];
        let vt = (model.point_jacobian(p, q) * qd).x;
        match options.friction {
            Some(mu) if vt.abs() > 1e-9 => -mu * vt.signum(),
            _ => 0.0,
        }
    });
    let width = layout.width;
    // x = D x̃: x̃ in g, BW and torque limits.
    let mut d = DVector::from_element(width, g);
    for l in &layout.lambda {
        for r in 0..l.rows {
            d[l.col + r] = bw;
        }
    }
    for &(j, col) in &layout.stops {
        d[col] = info.joints[j].max_torque;
    }
    for (j, joint) in info.joints.iter().enumerate() {
        d[layout.tau + j] = joint.max_torque;
    }
    let scaled = |a: &DVector<f64>, unit: f64| a.component_mul(&d) / unit;
    let tip = |l: &crate::control::semiflat::ContactColumns| {
        info.points[problem.contacts[l.contact].0].name
    };

    // Hard rows.
    let mut hard = Vec::new();
    let (dyn_a, dyn_b) = dynamics_rows(model, problem, &layout)?;
    for i in 0..N {
        let a = scaled(&dyn_a.row(i).transpose(), 1.0);
        let norm = a.norm().max(f64::MIN_POSITIVE);
        hard.push(Row::equal(
            format!("dynamics_{}", info.coordinates[i]),
            a / norm,
            dyn_b[i] / norm,
        ));
    }
    for (j, joint) in info.joints.iter().enumerate() {
        let (lower, upper) = if options.torque_speed_envelope {
            let u = qd[joint.coordinate] / joint.max_speed;
            (-(1.0 + u).clamp(-1.0, 1.0), (1.0 - u).clamp(-1.0, 1.0))
        } else {
            (-1.0, 1.0)
        };
        hard.push(Row::between(
            format!("tau_{}", joint.name),
            unit_row(width, layout.tau + j, 1.0),
            lower,
            upper,
        ));
    }
    for l in &layout.lambda {
        let name = tip(l);
        let normal = l.col + l.rows - 1;
        hard.push(Row::between(
            format!("normal_{name}"),
            unit_row(width, normal, 1.0),
            0.0,
            f64::INFINITY,
        ));
        if let (2, Some(mu)) = (l.rows, options.friction) {
            for (side, sign) in [("forward", 1.0), ("backward", -1.0)] {
                let mut a = DVector::zeros(width);
                a[l.col] = sign;
                a[normal] = -mu;
                let norm = a.norm();
                hard.push(Row::between(
                    format!("friction_{name}_{side}"),
                    a / norm,
                    f64::NEG_INFINITY,
                    0.0,
                ));
            }
        }
        let p = problem.contacts[l.contact].0;
        let mut a = DVector::zeros(width);
        let jac = model.point_jacobian(p, q);
        for c in 0..N {
            a[c] = jac[(1, c)];
        }
        hard.push(Row::between(
            format!("ground_{name}"),
            scaled(&a, g),
            -model.point_jdot_qd(p, q, qd).y / g,
            f64::INFINITY,
        ));
    }
    for &(j, col) in &layout.stops {
        let name = info.joints[j].name;
        let c = info.joints[j].coordinate;
        let (lower, upper) = if stop_side(j) > 0.0 {
            (f64::NEG_INFINITY, 0.0)
        } else {
            (0.0, f64::INFINITY)
        };
        hard.push(Row::between(
            format!("stop_torque_{name}"),
            unit_row(width, col, 1.0),
            lower,
            upper,
        ));
        hard.push(Row::between(
            format!("stop_{name}"),
            unit_row(width, c, 1.0),
            lower,
            upper,
        ));
    }

    // The softened rows.
    // (contacts and holds, barriers, Eq. 12 over h)
    let (mut physics, mut barriers, mut limits) = (Vec::new(), Vec::new(), Vec::new());
    let (con_a, con_b) = closure_rows(model, problem, &layout);
    let mut k = 0;
    for l in &layout.lambda {
        for axis in (2 - l.rows)..2 {
            physics.push(Row::equal(
                format!("closure_{}_{}", tip(l), ["x", "y"][axis]),
                scaled(&con_a.row(k).transpose(), g),
                con_b[k] / g,
            ));
            k += 1;
        }
    }
    for &j in problem.held {
        let joint = &info.joints[j];
        physics.push(Row::equal(
            format!("hold_{}", joint.name),
            unit_row(width, joint.coordinate, 1.0),
            0.0,
        ));
    }
    for joint in info.joints {
        let c = joint.coordinate;
        let a = unit_row(width, c, 1.0);
        if config.speed_limits {
            let u = joint.max_speed;
            let upper = ((u - qd[c]) / h).max(0.0);
            let lower = ((-u - qd[c]) / h).min(0.0);
            limits.push(Row::between(
                format!("speed_{}", joint.name),
                a.clone(),
                lower / g,
                upper / g,
            ));
        }
        if config.joint_stops {
            let reach = q[c] + qd[c] * h;
            limits.push(Row::between(
                format!("position_{}", joint.name),
                a,
                2.0 * (joint.lower - reach) / (h * h * g),
                2.0 * (joint.upper - reach) / (h * h * g),
            ));
        }
    }
    if options.barrier {
        for (p, point) in info.points.iter().enumerate() {
            if point.role != PointRole::Protected {
                continue;
            }
            let jac = model.point_jacobian(p, q);
            let y = model.point_position(p, q).y - problem.level - options.barrier_clearance;
            let vy = (jac * qd).y;
            let mut a = DVector::zeros(width);
            for c in 0..N {
                a[c] = jac[(1, c)];
            }
            let bound =
                -options.barrier_kp * y - options.barrier_kd * vy - model.point_jdot_qd(p, q, qd).y;
            barriers.push(Row::between(
                format!("barrier_{}", point.name),
                scaled(&a, g),
                bound / g,
                f64::INFINITY,
            ));
        }
    }

    // The goals, one level each.
    let ctx = GoalContext {
        h,
        level: problem.level,
        ground: problem.ground,
        contacts: problem.contacts,
    };
    let mut levels: Vec<Vec<Row>> = [physics, barriers, limits]
        .into_iter()
        .filter(|l| !l.is_empty())
        .collect();
    let softened = levels.len();
    let mut rows = Vec::with_capacity(problem.goals.len());
    let mut level_of = Vec::with_capacity(problem.goals.len());
    for goal in problem.goals {
        let row = goal.row(model, q, qd, &ctx)?;
        let x_row = as_x_row(&row, problem, &layout);
        let unit = match row {
            GoalRow::Acceleration {
                law: LawUsed::ForceRate,
                ..
            } => bw / h,
            GoalRow::Acceleration { .. } => g,
            _ => bw,
        };
        level_of.push(x_row.as_ref().map(|(a, rhs)| {
            levels.push(vec![Row::equal(
                goal.name.clone(),
                scaled(a, unit),
                rhs / unit,
            )]);
            levels.len() - 1
        }));
        rows.push((row, x_row));
    }
    let mut weights = DVector::zeros(width);
    for c in 0..N {
        weights[c] = options.acceleration_weight;
    }
    for l in &layout.lambda {
        for r in 0..l.rows {
            weights[l.col + r] = options.force_weight;
        }
    }
    for &(_, col) in &layout.stops {
        weights[col] = options.stop_weight;
    }
    for j in 0..info.joints.len() {
        weights[layout.tau + j] = options.torque_weight;
    }
    let program = Program {
        n: width,
        hard,
        levels,
        weights,
    };
    let settings = Settings {
        tolerance: options.qp_tolerance,
        band: options.band,
        active: options.active_tolerance,
        rank: config.rank_tolerance,
        feasibility: options.qp_tolerance,
        verify: options.polish_tolerance,
        polish: options.polish,
        max_iterations: options.max_iterations,
        level_regularization: 1e-8,
    };
    let solved = qp::solve(&program, &settings).map_err(|e| SemiFlatError::Qp(e.to_string()))?;
    let mut x = solved.x.component_mul(&d);
    if !solved.exact {
        project(
            &mut x,
            N,
            &program,
            &d,
            &layout,
            &dyn_a,
            &dyn_b,
            options.friction,
        );
    }
    let qdd = SVector::<f64, N>::from_iterator(x.rows(0, N).iter().copied());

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
            r.name.clone()
        }
    };
    let qp_record = QpRecord {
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
            .map(|(r, e)| (r.name.clone(), *e))
            .collect(),
        stop_torque: layout
            .stops
            .iter()
            .map(|&(j, col)| (info.joints[j].name.to_string(), x[col]))
            .collect(),
        exact: solved.exact,
        hard_excess: solved.hard_excess,
        warnings: solved.warnings.clone(),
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
        clamped: Vec::new(),
        held: problem
            .held
            .iter()
            .map(|&j| info.joints[j].name.to_string())
            .collect(),
        solver: "constrained",
        solve_time: 0.0,
        solves: solved.interior_point_solves,
        dynamics_residual: (&dyn_a * &x - &dyn_b).amax(),
        hard_rank_deficiency: 0,
        qdd: qdd.as_slice().to_vec(),
        lambda: layout
            .lambda
            .iter()
            .map(|l| contact_force(info, problem, l, &x))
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
        qp: Some(qp_record),
    };
    for (goal, ((row, x_row), level)) in problem.goals.iter().zip(rows.iter().zip(&level_of)) {
        let (status, residual) = match (x_row, level) {
            (Some((a, rhs)), Some(k)) => {
                let met = solved.excess[*k][0].abs() <= options.goal_tolerance;
                (
                    if met {
                        GoalStatus::Active
                    } else {
                        GoalStatus::Unmet
                    },
                    a.dot(&x) - rhs,
                )
            }
            _ => (GoalStatus::NotApplicable, 0.0),
        };
        record.push_goal(goal_outcome(goal, Some(row), status, residual));
    }

    // Commands and the final clamp.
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
    record.solve_time = start.elapsed().as_secs_f64();
    Ok(Solution {
        qdd,
        command: Command {
            velocity,
            feedforward,
            reference: config
                .anchor_reference
                .then(|| info.joints.iter().map(|j| q[j.coordinate]).collect()),
        },
        record,
    })
}
