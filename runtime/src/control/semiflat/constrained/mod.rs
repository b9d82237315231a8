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

//!
//! Files: `config` (the choices), `rows` (the program's rows),
//! `record` (the record and the command); the update itself below.

mod config;
mod record;
mod rows;

use std::time::Instant;

use nalgebra::{DMatrix, DVector, SVector};

pub use config::ConstrainedConfig;

use crate::control::controller::JointLimit;
use crate::control::qp::{self, Program, Settings};
use crate::control::semiflat::{
    Layout, Problem, SemiFlatConfig, SemiFlatError, Solution, dynamics_rows,
};
use crate::model::Model;
use rows::{Scaling, goal_levels, hard_rows, softened_levels, stop_side, weights};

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
    dyn_a: &DMatrix<f64>,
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
    // Joints held at a stop.
    let stops: Vec<usize> = (0..info.joints.len())
        .filter(|&j| stop_side(joints, j) != 0.0)
        .collect();
    let layout = Layout::with(problem.contacts, N, &stops, info.joints.len(), |i| {
        let (p, _) = problem.contacts[i];
        let vt = (model.point_jacobian(p, q) * qd).x;
        match options.friction {
            Some(mu) if vt.abs() > 1e-9 => -mu * vt.signum(),
            _ => 0.0,
        }
    });
    let scaling = Scaling::new(info, layout);
    let (layout, d) = (&scaling.layout, &scaling.d);

    let (dyn_a, dyn_b) = dynamics_rows(model, problem, layout)?;
    let hard = hard_rows(model, problem, &scaling, (&dyn_a, &dyn_b), joints, options);
    let mut levels = softened_levels(model, problem, &scaling, h, config, options);
    let softened = levels.len();
    let goals = goal_levels(model, problem, &scaling, h, &mut levels)?;
    let program = Program {
        n: layout.width,
        hard,
        levels,
        weights: weights(layout, N, info.joints.len(), options),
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
    let solved = qp::solve(&program, &settings).map_err(|e| match e {
        qp::QpError::NoSolution(_) => SemiFlatError::NoPlan(e.to_string()),
        _ => SemiFlatError::Qp(e.to_string()),
    })?;
    let mut x = solved.x.component_mul(d);
    if !solved.exact {
        project(
            &mut x,
            N,
            &program,
            d,
            layout,
            &dyn_a,
            &dyn_b,
            options.friction,
        );
    }
    let qdd = SVector::<f64, N>::from_iterator(x.rows(0, N).iter().copied());
    let qp_record = record::qp_record(info, &program, &solved, softened, layout, &x, options);
    let record = record::update_record(
        info,
        problem,
        layout,
        (&dyn_a, &dyn_b),
        &x,
        &qdd,
        &solved,
        qp_record,
        (&goals.0, &goals.1),
        options,
    );
    let mut solution = record::command(info, problem, qdd, h, config, record);
    solution.record.solve_time = start.elapsed().as_secs_f64();
    Ok(solution)
}
