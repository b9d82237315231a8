//! The controller over the phases (paper §3.2): which phase is in force,
//! the held joints, the stop signal, the delay prediction, and the
//! [`Controller`] it is to the simulator.

use std::sync::{Arc, Mutex};

use nalgebra::{SVector, Vector2};

use crate::contact::Compliant;
use crate::control::controller::{Command, ContactState, Controller, Observation};
use crate::control::goals::{Goal, GoalError, GoalSpec, TipContact};
use crate::control::semiflat::paper_solve::{predict_state, solve_update};
use crate::control::semiflat::record::{GoalStatus, Records, UpdateRecord};
use crate::control::semiflat::rows::{
    Problem, SemiFlatError, Solution, empty_record, unsolved_record,
};
use crate::control::semiflat::spec::{
    PhaseSpec, PhaseStart, PlannedGround, SemiFlatConfig, Solver,
};
use crate::model::Model;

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
    /// The update at which the stop signal last fired, while it holds.
    stopped: Option<Stopped<N>>,
}

/// A stop signal's update, sent again while it holds
/// ([`SemiFlatConfig::stop_hold`]).
struct Stopped<const N: usize> {
    phase: usize,
    q: SVector<f64, N>,
    contacts: Vec<(usize, TipContact)>,
    qdd: SVector<f64, N>,
    command: Command,
    record: UpdateRecord,
}

impl<const N: usize> Stopped<N> {
    /// The stopped update's command again at `t`: its record is the solve's
    /// it holds (goals, q̈, λ, τ, clamps of the state it was solved at),
    /// marked `stop_held`, with no solve time and no solves.
    fn again(&self, t: f64) -> Solution<N> {
        let record = UpdateRecord {
            t,
            solve_time: 0.0,
            solves: 0,
            stop_held: true,
            ..self.record.clone()
        };
        Solution {
            qdd: self.qdd,
            command: self.command.clone(),
            record,
        }
    }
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

/// `contacts` with every open tip that is within `distance` of the rigid
/// ground at `q` planned as a pivot
/// ([`SemiFlatConfig::predict_touchdown`]).
fn predicted_touchdowns<M: Model<N>, const N: usize>(
    model: &M,
    contacts: &[(usize, TipContact)],
    q: &SVector<f64, N>,
    level: f64,
    distance: f64,
) -> Vec<(usize, TipContact)> {
    contacts
        .iter()
        .map(|&(p, c)| {
            let near = model.point_position(p, q).y - level <= distance;
            if c == TipContact::Open && near {
                (p, TipContact::Pivot)
            } else {
                (p, c)
            }
        })
        .collect()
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
            stopped: None,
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
            // A later `Calm` start waits its own time from here.
            self.calm_since = None;
        }
    }

    /// One update from an observation (what [`Controller::command`] does,
    /// returning the record as well).
    pub fn update(&mut self, observation: &Observation) -> Result<Solution<N>, SemiFlatError> {
        let solution = self.solution(observation)?;
        self.keep(solution.record.clone());
        Ok(solution)
    }

    /// Adds an update's record to the run's.
    fn keep(&self, record: UpdateRecord) {
        self.records
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .push(record);
    }

    /// One update, its record not yet kept.
    fn solution(&mut self, observation: &Observation) -> Result<Solution<N>, SemiFlatError> {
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
        if let Some(held) = self.stop_held(observation.t, &q, &qd, &contacts) {
            return Ok(held);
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
        let held = held_joints(phase, &contacts);
        let deformable = match &self.ground {
            PlannedGround::Deformable(g) => Some(g as &dyn Compliant),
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
        let started = std::time::Instant::now();
        if phase.hold_posture && !self.config.solve_held_posture {
            let solution = Solution {
                qdd: SVector::zeros(),
                command: Command::zero(info.joints.len()),
                record: empty_record(info, &problem, self.config.solver.name()),
            };
            return Ok(self.finish(solution, &q, &qd, contacts));
        }
        let h = self.config.control_delay.unwrap_or(info.control_delay);
        let (predicted, failed_prediction) = match self
            .config
            .predict_delay
            .then(|| predict_state(&self.model, &problem, &self.previous, h, &self.config))
            .transpose()
        {
            Ok(p) => (p, None),
            Err(e) => (None, Some(e)),
        };
        let planned;
        if let Some((q_next, qd_next)) = &predicted {
            problem.q = q_next;
            problem.qd = qd_next;
            if let (Some(d), PlannedGround::Rigid { level }) =
                (self.config.predict_touchdown, &self.ground)
            {
                planned = predicted_touchdowns(&self.model, &contacts, q_next, *level, d);
                problem.contacts = &planned;
            }
        }
        let solved = match (&self.config.solver, failed_prediction) {
            (_, Some(e)) => Err(e),
            (Solver::Paper, None) => solve_update(&self.model, &problem, &self.config),
            (Solver::Constrained(options), None) => {
                let solve = |problem: &Problem<N>| {
                    crate::control::constrained::solve_update(
                        &self.model,
                        problem,
                        observation.joints,
                        &self.config,
                        options,
                    )
                };
                match solve(&problem) {
                    Err(SemiFlatError::NoPlan(why)) if has_slide(problem.contacts) => {
                        let stuck = slides_as_pivots(problem.contacts);
                        let held = held_joints(phase, &stuck);
                        solve(&Problem {
                            contacts: &stuck,
                            held: &held,
                            ..problem
                        })
                        .map(|mut solution| {
                            if let Some(qp) = &mut solution.record.qp {
                                qp.warnings
                                    .push(format!("{why}: the sliding tips planned as pivots"));
                            }
                            solution
                        })
                    }
                    other => other,
                }
            }
        };
        let mut solution = match solved {
            Ok(solution) => solution,
            // A phase that holds its posture sends the held angles whatever
            // the plan finds: a failed prediction or solve is recorded, not
            // fatal.
            Err(e) if phase.hold_posture => Solution {
                qdd: SVector::zeros(),
                command: Command::zero(info.joints.len()),
                record: unsolved_record(
                    info,
                    &problem,
                    self.config.solver.name(),
                    e.to_string(),
                    started.elapsed().as_secs_f64(),
                ),
            },
            Err(e) => return Err(e),
        };
        solution.record.predicted = predicted.is_some();
        Ok(self.finish(solution, &q, &qd, contacts))
    }

    /// The update's command from its solve: the stop signal's zero speeds,
    /// a `hold_posture` phase's held angles, and the stop signal's state
    /// kept for [`SemiFlatConfig::stop_hold`].
    fn finish(
        &mut self,
        mut solution: Solution<N>,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        contacts: Vec<(usize, TipContact)>,
    ) -> Solution<N> {
        let info = self.model.info();
        // No phase (an empty list): nothing stops or holds.
        let (name, stop_below, hold_posture) = self
            .phases
            .get(self.current)
            .map_or(("none".to_string(), None, false), |p| {
                (p.name.clone(), p.stop_below_com_speed, p.hold_posture)
            });
        solution.record.phase = name;
        if let Some(limit) = stop_below
            && (self.model.com_jacobian(q) * qd).norm() < limit
        {
            solution.command.velocity = vec![0.0; info.joints.len()];
            solution.record.command = solution.command.velocity.clone();
            solution.record.stopped = true;
        }
        if hold_posture {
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
            solution.record.posture_held = true;
        }
        self.previous.clone_from(&solution.command.velocity);
        self.stopped =
            (solution.record.stopped && self.config.stop_hold.is_some()).then(|| Stopped {
                phase: self.current,
                q: *q,
                contacts,
                qdd: solution.qdd,
                command: solution.command.clone(),
                record: solution.record.clone(),
            });
        solution
    }

    /// The stopped update's command again, when the stop signal still holds
    /// in the same phase, with the same contacts and q within
    /// [`SemiFlatConfig::stop_hold`] of where it was solved; forgets it
    /// otherwise.
    fn stop_held(
        &mut self,
        t: f64,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        contacts: &[(usize, TipContact)],
    ) -> Option<Solution<N>> {
        let stopped = self.stopped.as_ref()?;
        let limit = self.phases.get(self.current)?.stop_below_com_speed?;
        let distance = self.config.stop_hold?;
        let holds = stopped.phase == self.current
            && (q - stopped.q).amax() < distance
            && stopped.contacts == contacts
            && (self.model.com_jacobian(q) * qd).norm() < limit;
        if !holds {
            self.stopped = None;
            return None;
        }
        Some(stopped.again(t))
    }
}

/// The phase's held joints whose tips are all pivots in `contacts`.
fn held_joints(phase: &Phase, contacts: &[(usize, TipContact)]) -> Vec<usize> {
    let closed = |p: &usize| {
        contacts
            .iter()
            .any(|(c, m)| c == p && *m == TipContact::Pivot)
    };
    phase
        .hold
        .iter()
        .filter(|(_, tips)| tips.iter().all(closed))
        .map(|(j, _)| *j)
        .collect()
}

fn has_slide(contacts: &[(usize, TipContact)]) -> bool {
    contacts.iter().any(|(_, c)| *c == TipContact::Slide)
}

/// `contacts` with every sliding tip planned as a pivot: when no normal
/// force keeps a sliding tip out of the ground (Painlevé's paradox; the
/// hard rows have no solution), the simulator jams it into sticking
/// (`jam_force`, README), and the plan follows it there.
fn slides_as_pivots(contacts: &[(usize, TipContact)]) -> Vec<(usize, TipContact)> {
    contacts
        .iter()
        .map(|&(p, c)| match c {
            TipContact::Slide => (p, TipContact::Pivot),
            other => (p, other),
        })
        .collect()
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

    fn command(
        &mut self,
        observation: &Observation,
    ) -> Result<Command, crate::control::controller::ControllerError> {
        let Solution {
            command, record, ..
        } = self
            .solution(observation)
            .map_err(crate::control::controller::ControllerError::new)?;
        self.keep(record);
        Ok(command)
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
