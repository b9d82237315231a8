//! The paper's solve of one update (Eq. 9/11, clamp-and-drop of Eq. 12)
//! and the delay prediction ([`predict_state`]).

use nalgebra::{DMatrix, DVector, SVector};

use crate::control::controller::Command;
use crate::control::goals::GoalContext;
use crate::control::semiflat::record::{Clamp, GoalStatus, UpdateRecord, goal_outcome};
use crate::control::semiflat::rows::{
    Layout, Problem, SemiFlatError, Solution, as_x_row, hard_rows, solution_record,
};
use crate::control::semiflat::spec::{SemiFlatConfig, Solver};
use crate::model::Model;
use crate::numerics::priority::{Prioritized, RowStatus, prioritized};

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
        let (j, unclamped, command, reason) = furthest_beyond(new_clamps);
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

/// Excesses this close (relative) to the largest count as tied with it.
const TIE: f64 = 1e-9;

/// Of the clamps (joint, unclamped, command, reason), the one furthest
/// beyond its limit; of those tied with it to rounding ([`TIE`]), the last
/// joint. (A symmetric case, two joints asked the same acceleration, is a
/// tie whose winner rounding must not pick: it decides which goal drops.)
fn furthest_beyond(
    mut clamps: Vec<(usize, f64, f64, &'static str)>,
) -> (usize, f64, f64, &'static str) {
    let excess = |c: &(usize, f64, f64, &str)| (c.1 - c.2).abs();
    let largest = clamps.iter().map(excess).fold(0.0, f64::max);
    let at = clamps
        .iter()
        .rposition(|c| excess(c) >= largest * (1.0 - TIE))
        // None only if every excess is NaN: the last, as the fold took.
        .unwrap_or(clamps.len() - 1);
    clamps.swap_remove(at)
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
        clamped: clamps
            .into_iter()
            .zip(&solved.status)
            .map(|(c, s)| Clamp {
                met: *s != RowStatus::Conflicting,
                ..c
            })
            .collect(),
        solves,
        dynamics_residual,
        hard_rank_deficiency: solved.hard_deficiency,
        ..solution_record(info, problem, layout, x, &qdd, Solver::Paper.name())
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Two joints beyond their limits by the same amount to rounding: the
    /// later one is clamped first, whichever rounding made larger; a clear
    /// winner is clamped first wherever it stands.
    #[test]
    fn the_furthest_clamp_ties_to_the_later_joint() {
        let tied = |first: f64, second: f64| {
            furthest_beyond(vec![
                (0, first, 1000.0, "speed"),
                (1, second, 1000.0, "speed"),
            ])
            .0
        };
        let third = 1333.333333333333;
        assert_eq!(tied(third, third), 1);
        assert_eq!(tied(third + 1e-12, third), 1);
        assert_eq!(tied(third, third + 1e-12), 1);
        assert_eq!(tied(1400.0, third), 0);
        assert_eq!(tied(third, 1400.0), 1);
    }
}
