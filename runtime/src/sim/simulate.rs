//! The event-located hybrid simulator (SPEC.md §5–§6).
//!
//! Between events the modes (contacts, joint constraints) and the servo's
//! command are frozen and the state is integrated with the classical
//! Runge–Kutta method ([`crate::sim::flow::rk4_step`]); steps are cut at the
//! control updates, at command changes (after the control delay) and at
//! output times. A sign change of an event function inside a step is
//! located by bisection ([`crate::sim::events`]) to `event_tolerance`; at the
//! event the modes change, impacts (paper Eq. 3) are applied, and the
//! active set is made consistent again (pulling constraints released,
//! constraints that must close closed). A burst of events faster than the
//! chatter limit stops the run with that reason.

use std::collections::{BTreeMap, VecDeque};
use std::time::Instant;

use nalgebra::{SVector, Vector2};

use crate::contact::{Surface, Touchdown};
use crate::control::controller::{ContactState, Controller, JointLimit, Observation};
use crate::dynamics::constrained::SolveError;
use crate::dynamics::impact::{ImpactConstraint, solve_impact};
use crate::dynamics::in_joint::in_joint_impulses;
use crate::model::Model;
use crate::sim::events::{EventKind, EventSwitches, EventValues, event_values};
use crate::sim::flow::{
    ContactMode, Continuous, Flow, JointMode, Modes, Stabilization, System, Work, rk4_step,
};
use crate::sim::record::{
    Dissipation, Event, ImpactRecord, JointImpulseRecord, Observer, Sample, Summary,
};
use crate::sim::servo::{CommandSchedule, Servo};

/// How motor speed limits act (SPEC.md §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpeedLimit {
    /// A switching constraint q̈_j = 0 at the limit, and commands clamped.
    Constraint,
    /// Only the servo's commands are clamped.
    ServoOnly,
    /// No speed limit at all.
    Off,
}

/// The numbers of a run that are not in the model.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Simulated time, s.
    pub duration: f64,
    /// Runge–Kutta step, s.
    pub step: f64,
    /// Width of the bracket an event is located in, s.
    pub event_tolerance: f64,
    /// Time between output samples, s (events add samples).
    pub output_interval: f64,
    /// Time between control updates, s.
    pub control_period: f64,
    /// Control delay h, s.
    pub control_delay: f64,
    pub joint_stops: bool,
    pub speed_limit: SpeedLimit,
    /// Locate the instants a servo enters or leaves torque saturation.
    pub locate_saturation: bool,
    pub stabilization: Stabilization,
    /// Point indices of the tips that may touch the ground.
    pub tips: Vec<usize>,
    /// Stop after this many events.
    pub max_events: usize,
    /// Stop when more than `chatter_events` events fall within `chatter_window` s.
    pub chatter_events: usize,
    pub chatter_window: f64,
}

/// Why a run stopped before its end.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("at t = {t:.6} s: {source}")]
    Solve { t: f64, source: SolveError },
    #[error("at t = {t:.6} s: the state is not finite ({what})")]
    NonFinite { t: f64, what: String },
    #[error("crash at t = {t:.6} s: protected point `{point}` reached the ground")]
    Crash { t: f64, point: String },
    #[error("at t = 0: `{point}` starts {depth:.3e} m below the ground")]
    InitialPenetration { point: String, depth: f64 },
    #[error(
        "chattering at t = {t:.6} s: {events} events within {window} s (limit `chatter_events`)"
    )]
    Chatter { t: f64, events: usize, window: f64 },
    #[error("stopped at t = {t:.6} s after {0} events (limit `max_events`)", .events)]
    TooManyEvents { t: f64, events: usize },
    #[error("at t = {t:.6} s: the active set did not settle after {iterations} changes")]
    ActiveSet { t: f64, iterations: usize },
    #[error("at t = {t:.6} s: the controller failed: {message}")]
    Controller { t: f64, message: String },
    #[error("model `{0}` can only be simulated as generated code (rebuild with it in models/)")]
    Unsupported(String),
    #[error("writing output: {0}")]
    Output(String),
}

/// Limits below which a state counts as "at" a surface or limit.
const POSITION_TOLERANCE: f64 = 1e-9;
const VELOCITY_TOLERANCE: f64 = 1e-9;
const MAX_SETTLE: usize = 64;

struct Sim<'a, M, const N: usize> {
    system: System<'a, M, N>,
    config: &'a SimConfig,
    controller: &'a mut dyn Controller,
    observer: &'a mut dyn Observer,
    switches: EventSwitches,
    t: f64,
    x: Continuous<N>,
    flow: Flow<N>,
    modes: Modes,
    schedule: CommandSchedule,
    impact_loss: f64,
    released_elastic: f64,
    summary: Summary,
    recent_events: VecDeque<f64>,
    event_count: usize,
    next_output: usize,
    next_control: usize,
}

/// Simulates `model` from (q0, q̇0) and reports to `observer`. The summary
/// is returned in every case; `summary.failure` says why a run stopped
/// early, and the error is returned beside it.
pub fn simulate<M: Model<N>, const N: usize>(
    model: &M,
    q0: &SVector<f64, N>,
    qd0: &SVector<f64, N>,
    config: &SimConfig,
    surface: Option<&dyn Surface>,
    controller: &mut dyn Controller,
    observer: &mut dyn Observer,
) -> (Summary, Option<SimError>) {
    let start = Instant::now();
    let info = model.info();
    let speed_off = config.speed_limit == SpeedLimit::Off;
    let servos = info
        .joints
        .iter()
        .map(|j| Servo {
            max_speed: if speed_off {
                f64::INFINITY
            } else {
                j.max_speed
            },
            ..Servo::of(j)
        })
        .collect();
    let protected = info
        .points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.role == crate::model::PointRole::Protected)
        .map(|(i, _)| i)
        .collect();
    let system = System {
        model,
        info,
        tips: config.tips.clone(),
        protected,
        surface,
        servos,
        powered: controller.powered(),
        stabilization: config.stabilization,
    };
    let posture: Vec<f64> = info.joints.iter().map(|j| q0[j.coordinate]).collect();
    let modes = Modes {
        contacts: vec![ContactMode::Open; config.tips.len()],
        joints: vec![JointMode::Free; info.joints.len()],
    };
    let summary = Summary {
        model: info.name.to_string(),
        surface: surface.map_or("none", |s| s.kind()).to_string(),
        controller: controller.name(),
        ..Summary::default()
    };
    let x = Continuous {
        q: *q0,
        qd: *qd0,
        work: Work::default(),
    };
    let schedule = CommandSchedule::holding(&posture);
    let flow = match system.flow(0.0, &x, &modes, &schedule) {
        Ok(f) => f,
        Err(source) => {
            let e = SimError::Solve { t: 0.0, source };
            let summary = Summary {
                failure: Some(e.to_string()),
                ..summary
            };
            return (summary, Some(e));
        }
    };
    let mut sim = Sim {
        switches: EventSwitches {
            joint_stops: config.joint_stops,
            speed_limit_constraint: config.speed_limit == SpeedLimit::Constraint,
            saturation: config.locate_saturation,
        },
        system,
        config,
        controller,
        observer,
        t: 0.0,
        x,
        flow,
        modes,
        schedule,
        impact_loss: 0.0,
        released_elastic: 0.0,
        summary,
        recent_events: VecDeque::new(),
        event_count: 0,
        next_output: 0,
        next_control: 0,
    };
    sim.summary.energy_start = sim.energy();
    let result = sim.run();
    sim.finish(start, result)
}

impl<'a, M: Model<N>, const N: usize> Sim<'a, M, N> {
    fn run(&mut self) -> Result<(), SimError> {
        self.check_initial()?;
        self.settle()?;
        self.time_events()?;
        let end = self.config.duration;
        while self.t < end - 1e-12 {
            let t_next = self
                .next_time_event()
                .min(self.t + self.config.step)
                .min(end);
            let clock = Instant::now();
            let h = t_next - self.t;
            let (x_end, flow_end) = self.integrate(h)?;
            self.summary.steps += 1;
            self.summary.time_split.integration += clock.elapsed().as_secs_f64();
            let g0 = self.event_values(&self.x, &self.flow);
            let g1 = self.event_values(&x_end, &flow_end);
            let crossed = g0.crossed(&g1);
            if crossed.is_empty() {
                self.t = t_next;
                self.x = x_end;
                self.flow = flow_end;
                self.after_step();
                self.time_events()?;
            } else {
                let clock = Instant::now();
                let (dt, x, flow, kinds) = self.locate(h, &g0, x_end, flow_end, crossed)?;
                self.summary.time_split.event_location += clock.elapsed().as_secs_f64();
                self.t += dt;
                self.x = x;
                self.flow = flow;
                self.after_step();
                let clock = Instant::now();
                self.handle(&kinds)?;
                self.settle()?;
                self.summary.time_split.event_handling += clock.elapsed().as_secs_f64();
                self.record()?;
                if (self.t - t_next).abs() < 1e-12 {
                    self.t = t_next;
                    self.time_events()?;
                }
            }
        }
        Ok(())
    }

    fn finish(
        mut self,
        start: Instant,
        result: Result<(), SimError>,
    ) -> (Summary, Option<SimError>) {
        let w = self.x.work;
        let dissipated = Dissipation {
            impacts: self.impact_loss,
            dampers: -w.damper,
            released_elastic: self.released_elastic,
            servos: -w.servo,
            speed_limits: -w.speed_limit,
            constraints: -w.constraint,
        };
        let energy_end = self.energy();
        let s = &mut self.summary;
        s.duration = self.t;
        s.energy_end = energy_end;
        s.dissipated = dissipated;
        s.energy_balance_residual = s.energy_start - s.energy_end - dissipated.total();
        s.wall_time = start.elapsed().as_secs_f64();
        let error = result.err();
        if let Some(e) = &error {
            s.failure = Some(e.to_string());
            s.crashed = matches!(e, SimError::Crash { .. });
        }
        (self.summary, error)
    }

    fn check_initial(&self) -> Result<(), SimError> {
        let Some(surface) = self.system.surface else {
            return Ok(());
        };
        let points = self.system.tips.iter().chain(&self.system.protected);
        for &p in points {
            let depth = surface.level() - self.system.model.point_position(p, &self.x.q).y;
            if depth > POSITION_TOLERANCE {
                let point = self.system.info.points[p].name.to_string();
                return Err(SimError::InitialPenetration { point, depth });
            }
        }
        Ok(())
    }

    fn energy(&self) -> f64 {
        let (q, qd) = (&self.x.q, &self.x.qd);
        self.system.model.kinetic_energy(q, qd)
            + self.system.model.potential_energy(q)
            + self.flow.stored_energy
    }

    fn flow_at(&mut self, t: f64, x: &Continuous<N>) -> Result<Flow<N>, SimError> {
        self.summary.flow_evaluations += 1;
        self.system
            .flow(t, x, &self.modes, &self.schedule)
            .map_err(|source| SimError::Solve { t, source })
    }

    /// One Runge–Kutta step of `h` from the current state, and the flow at its end.
    fn integrate(&mut self, h: f64) -> Result<(Continuous<N>, Flow<N>), SimError> {
        let t = self.t + h;
        let x = rk4_step(
            &self.system,
            self.t,
            &self.x,
            &self.flow,
            h,
            &self.modes,
            &self.schedule,
        )
        .map_err(|source| SimError::Solve { t, source })?;
        self.summary.flow_evaluations += 3;
        if !(x.q.iter().chain(x.qd.iter()).all(|v| v.is_finite())) {
            return Err(SimError::NonFinite {
                t,
                what: "q or q̇".into(),
            });
        }
        let flow = self.flow_at(t, &x)?;
        if !flow.qdd.iter().all(|v| v.is_finite()) {
            return Err(SimError::NonFinite {
                t,
                what: "q̈".into(),
            });
        }
        Ok((x, flow))
    }

    fn event_values(&self, x: &Continuous<N>, flow: &Flow<N>) -> EventValues {
        event_values(&self.system, x, &self.modes, flow, self.switches)
    }

    /// Bisects the step for the first sign change; returns the step to the
    /// bracket's right end, the state there and the events crossed.
    #[allow(clippy::type_complexity)]
    fn locate(
        &mut self,
        h: f64,
        g0: &EventValues,
        mut x_hi: Continuous<N>,
        mut flow_hi: Flow<N>,
        mut crossed: Vec<EventKind>,
    ) -> Result<(f64, Continuous<N>, Flow<N>, Vec<EventKind>), SimError> {
        let (mut lo, mut hi) = (0.0, h);
        while hi - lo > self.config.event_tolerance {
            let mid = 0.5 * (lo + hi);
            let (x, flow) = self.integrate(mid)?;
            let c = g0.crossed(&self.event_values(&x, &flow));
            if c.is_empty() {
                lo = mid;
            } else {
                (hi, x_hi, flow_hi, crossed) = (mid, x, flow, c);
            }
        }
        Ok((hi, x_hi, flow_hi, crossed))
    }

    /// Drift, penetration and force extremes after a step.
    fn after_step(&mut self) {
        let level = self.system.surface.map_or(0.0, |s| s.level());
        for (i, mode) in self.modes.contacts.iter().enumerate() {
            let p = self.system.tips[i];
            let position = self.system.model.point_position(p, &self.x.q);
            if self.system.surface.is_some() {
                let s = &mut self.summary;
                s.max_penetration = s.max_penetration.max(level - position.y);
            }
            let f = self.flow.contact_force[i];
            self.summary.max_normal_force = self.summary.max_normal_force.max(f.y);
            if let ContactMode::Slide { height } = mode {
                let s = &mut self.summary;
                s.max_drift = s.max_drift.max((position.y - height).abs());
            }
            if let ContactMode::Pivot { anchor } = mode {
                let s = &mut self.summary;
                s.max_drift = s.max_drift.max((position - anchor).norm());
                if f.y > 1e-6 * self.system.info.weight().max(1e-12) {
                    s.max_friction_ratio = s.max_friction_ratio.max(f.x.abs() / f.y);
                }
            }
        }
    }

    fn next_time_event(&self) -> f64 {
        let output = self.next_output as f64 * self.config.output_interval;
        let control = self.next_control as f64 * self.config.control_period;
        let change = self.schedule.next_change().unwrap_or(f64::INFINITY);
        output.min(control).min(change)
    }

    /// Control updates, command changes and output samples due now.
    fn time_events(&mut self) -> Result<(), SimError> {
        let due = |at: f64, t: f64| at <= t + 1e-12;
        let t = self.t;
        if due(self.next_control as f64 * self.config.control_period, t) {
            self.next_control += 1;
            let contacts = self.contact_states();
            let joints = self.joint_limits();
            let obs = Observation {
                t,
                q: self.x.q.as_slice(),
                qd: self.x.qd.as_slice(),
                qdd: self.flow.qdd.as_slice(),
                contacts: &contacts,
                joints: &joints,
            };
            let command = self
                .controller
                .command(&obs)
                .map_err(|message| SimError::Controller { t, message })?;
            self.schedule.push(t + self.config.control_delay, command);
        }
        if self.schedule.next_change().is_some_and(|at| due(at, t)) {
            self.schedule.advance_to(t + 1e-12);
            self.flow = self.flow_at(t, &self.x.clone())?;
            self.settle()?;
        }
        if due(self.next_output as f64 * self.config.output_interval, t) {
            self.next_output += 1;
            self.record()?;
        }
        Ok(())
    }

    fn contact_states(&self) -> Vec<ContactState> {
        self.modes
            .contacts
            .iter()
            .enumerate()
            .map(|(i, mode)| {
                let (name, anchor) = match *mode {
                    ContactMode::Open => ("open", None),
                    ContactMode::Pivot { anchor } => ("pivot", Some([anchor.x, anchor.y])),
                    ContactMode::Slide { .. } => ("slide", None),
                    ContactMode::Anchored { anchor, loaded } => (
                        if loaded { "anchored" } else { "unloaded" },
                        Some([anchor.x, anchor.y]),
                    ),
                };
                let f = self.flow.contact_force[i];
                ContactState {
                    point: self.system.tips[i],
                    mode: name,
                    force: [f.x, f.y],
                    anchor,
                }
            })
            .collect()
    }

    fn joint_limits(&self) -> Vec<JointLimit> {
        self.modes
            .joints
            .iter()
            .map(|mode| match *mode {
                JointMode::Free => JointLimit::Free,
                JointMode::AtStop { upper: true } => JointLimit::UpperStop,
                JointMode::AtStop { upper: false } => JointLimit::LowerStop,
                JointMode::AtSpeed { positive } => JointLimit::Speed { positive },
            })
            .collect()
    }

    fn tip_name(&self, i: usize) -> String {
        self.system.info.points[self.system.tips[i]]
            .name
            .to_string()
    }

    fn joint_name(&self, j: usize) -> &'static str {
        self.system.info.joints[j].name
    }

    /// Applies the mode changes of the events crossed at this instant.
    fn handle(&mut self, kinds: &[EventKind]) -> Result<(), SimError> {
        let mut touchdowns = Vec::new();
        let mut stops = Vec::new();
        for &kind in kinds {
            if let EventKind::Crash(p) = kind {
                let point = self.system.info.points[p].name.to_string();
                self.emit(kind, point.clone(), BTreeMap::new(), None)?;
                return Err(SimError::Crash { t: self.t, point });
            }
        }
        for &kind in kinds {
            let mut values = BTreeMap::new();
            let subject = match kind {
                EventKind::Touchdown(i) => {
                    touchdowns.push(i);
                    let v = self.tip_velocity(i);
                    values.insert("normal_speed", -v.y);
                    values.insert("tangential_speed", v.x);
                    self.tip_name(i)
                }
                EventKind::StopReached(j, upper) => {
                    stops.push((j, upper));
                    values.insert("speed", self.x.qd[self.system.info.joints[j].coordinate]);
                    self.joint_name(j).to_string()
                }
                EventKind::Liftoff(i) => {
                    self.modes.contacts[i] = ContactMode::Open;
                    self.tip_name(i)
                }
                EventKind::Stick(i) => {
                    let p = self.system.tips[i];
                    let anchor = self.system.model.point_position(p, &self.x.q);
                    self.modes.contacts[i] = ContactMode::Pivot { anchor };
                    self.tip_name(i)
                }
                EventKind::Unload(i) | EventKind::Reload(i) => {
                    let loaded = matches!(kind, EventKind::Reload(_));
                    self.set_loaded(i, loaded);
                    self.tip_name(i)
                }
                EventKind::Leave(i) => {
                    self.set_loaded(i, false);
                    self.modes.contacts[i] = ContactMode::Open;
                    self.tip_name(i)
                }
                EventKind::StopReleased(j) | EventKind::SpeedReleased(j) => {
                    values.insert("lambda", self.flow.joint_lambda[j]);
                    self.modes.joints[j] = JointMode::Free;
                    self.joint_name(j).to_string()
                }
                // The active-set update decides whether the limit holds.
                EventKind::SpeedReached(..) => continue,
                EventKind::Saturation(j) => {
                    values.insert("torque", self.flow.torque[j].demanded);
                    self.joint_name(j).to_string()
                }
                EventKind::Crash(_) | EventKind::Slip(_) => unreachable!("not crossing events"),
            };
            self.emit(kind, subject, values, None)?;
        }
        self.touch_and_stop(&touchdowns, &stops)?;
        self.flow = self.flow_at(self.t, &self.x.clone())?;
        Ok(())
    }

    /// Switches an anchored tip's load; the spring energy that appears or
    /// vanishes with it is booked.
    fn set_loaded(&mut self, i: usize, loaded: bool) {
        if let ContactMode::Anchored {
            anchor,
            loaded: was,
        } = self.modes.contacts[i]
        {
            if was != loaded {
                let surface = self.system.surface.expect("anchored needs a surface");
                let p = self.system.tips[i];
                let position = self.system.model.point_position(p, &self.x.q);
                let f = surface.anchored_force(anchor, position, self.tip_velocity(i));
                self.released_elastic += if loaded { -1.0 } else { 1.0 } * f.stored_energy;
            }
            self.modes.contacts[i] = ContactMode::Anchored { anchor, loaded };
        }
    }

    fn tip_velocity(&self, i: usize) -> Vector2<f64> {
        self.system
            .model
            .point_jacobian(self.system.tips[i], &self.x.q)
            * self.x.qd
    }

    /// Touchdowns (an impact on rigid ground, an anchor on deformable
    /// ground) and stops reached, handled together.
    fn touch_and_stop(&mut self, tips: &[usize], stops: &[(usize, bool)]) -> Result<(), SimError> {
        let mut impact_tips = Vec::new();
        for &i in tips {
            let surface = self.system.surface.expect("touchdown needs a surface");
            let speed = -self.tip_velocity(i).y;
            match surface.touchdown(speed) {
                Touchdown::Anchor => {
                    let p = self.system.tips[i];
                    let position = self.system.model.point_position(p, &self.x.q);
                    let anchor = Vector2::new(position.x, surface.level());
                    self.modes.contacts[i] = ContactMode::Anchored {
                        anchor,
                        loaded: true,
                    };
                }
                Touchdown::Impact { tangential, normal } => {
                    impact_tips.push((i, tangential, normal))
                }
            }
        }
        if !impact_tips.is_empty() || !stops.is_empty() {
            self.impact(&impact_tips, stops)?;
        }
        Ok(())
    }

    /// Paper Eq. (3) with every closed pivot and held stop, the new contacts
    /// (tip, e_t, e_n) and the new stops (joint, upper).
    fn impact(
        &mut self,
        new_tips: &[(usize, f64, f64)],
        new_stops: &[(usize, bool)],
    ) -> Result<(), SimError> {
        let (q, qd_minus) = (self.x.q, self.x.qd);
        let model = self.system.model;
        let info = self.system.info;
        let mut constraints = Vec::new();
        let mut restitution = Vec::new();
        let mut tips_in = Vec::new();
        for (i, mode) in self.modes.contacts.iter().enumerate() {
            if let ContactMode::Pivot { .. } | ContactMode::Slide { .. } = mode {
                let jac = model.point_jacobian(self.system.tips[i], &q);
                constraints.push(ImpactConstraint::contact(&self.tip_name(i), &jac, 0.0, 0.0));
                tips_in.push(i);
            }
        }
        for &(i, e_t, e_n) in new_tips {
            let jac = model.point_jacobian(self.system.tips[i], &q);
            constraints.push(ImpactConstraint::contact(&self.tip_name(i), &jac, e_n, e_t));
            restitution.push((self.tip_name(i), [e_t, e_n]));
            tips_in.push(i);
        }
        let mut stops_in = Vec::new();
        for (j, mode) in self.modes.joints.iter().enumerate() {
            if let JointMode::AtStop { upper } = *mode {
                stops_in.push((j, upper));
            }
        }
        stops_in.extend_from_slice(new_stops);
        for &(j, upper) in &stops_in {
            let name = format!("{}_stop", info.joints[j].name);
            constraints.push(ImpactConstraint::joint_stop(
                &name,
                info.joints[j].coordinate,
                N,
                upper,
            ));
        }
        let mass = model.mass_matrix(&q);
        let result = solve_impact(&mass, &qd_minus, &constraints)
            .map_err(|source| SimError::Solve { t: self.t, source })?;
        let ke_before = model.kinetic_energy(&q, &qd_minus);
        let ke_after = model.kinetic_energy(&q, &result.qd_plus);
        self.x.qd = result.qd_plus;
        self.impact_loss += ke_before - ke_after;
        let impulse = |name: &str| {
            result
                .impulses
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, r)| r.clone())
        };
        let mut record = ImpactRecord {
            contact_impulses: Vec::new(),
            stop_impulses: Vec::new(),
            released: result.released.clone(),
            slipped: result.slipped.clone(),
            bounced: Vec::new(),
            restitution,
            kinetic_energy_before: ke_before,
            kinetic_energy_after: ke_after,
            qd_minus: qd_minus.as_slice().to_vec(),
            qd_plus: result.qd_plus.as_slice().to_vec(),
            joint_impulses: Vec::new(),
            rotational_residual: 0.0,
        };
        for i in tips_in {
            let name = self.tip_name(i);
            let p = self.system.tips[i];
            let kept = impulse(&name);
            let v = model.point_jacobian(p, &q) * self.x.qd;
            let slipped = result.slipped.contains(&name);
            let position = model.point_position(p, &q);
            self.modes.contacts[i] = match (&kept, self.modes.contacts[i]) {
                (Some(_), _) if slipped && v.y <= VELOCITY_TOLERANCE => {
                    ContactMode::Slide { height: position.y }
                }
                (Some(_), ContactMode::Pivot { anchor }) if v.y <= VELOCITY_TOLERANCE => {
                    ContactMode::Pivot { anchor }
                }
                (Some(_), _) if v.y <= VELOCITY_TOLERANCE => {
                    ContactMode::Pivot { anchor: position }
                }
                (Some(_), _) => {
                    record.bounced.push(name.clone());
                    ContactMode::Open
                }
                (None, _) => ContactMode::Open,
            };
            if let Some(r) = kept {
                record.contact_impulses.push((name, [r[0], r[1]]));
            }
        }
        for (j, upper) in stops_in {
            let name = format!("{}_stop", info.joints[j].name);
            self.modes.joints[j] = match impulse(&name) {
                Some(r) => {
                    record
                        .stop_impulses
                        .push((info.joints[j].name.to_string(), r[0]));
                    JointMode::AtStop { upper }
                }
                None => JointMode::Free,
            };
        }
        for mode in self.modes.joints.iter_mut() {
            if let JointMode::AtSpeed { .. } = mode {
                *mode = JointMode::Free;
            }
        }
        self.joint_impulses(&q, &(self.x.qd - qd_minus), &mut record)?;
        let mut values = BTreeMap::new();
        values.insert("energy_loss", ke_before - ke_after);
        self.emit_impact(values, record)
    }

    /// In-joint impulses of an impact (paper Eq. 4/8) into its record.
    fn joint_impulses(
        &self,
        q: &SVector<f64, N>,
        delta: &SVector<f64, N>,
        record: &mut ImpactRecord,
    ) -> Result<(), SimError> {
        let info = self.system.info;
        let contacts: Vec<(usize, Vector2<f64>)> = record
            .contact_impulses
            .iter()
            .map(|(n, r)| (info.point_index(n).expect("tip"), Vector2::new(r[0], r[1])))
            .collect();
        let stops: Vec<(usize, f64)> = record
            .stop_impulses
            .iter()
            .map(|(n, r)| {
                (
                    info.joints[info.joint_index(n).expect("joint")].coordinate,
                    *r,
                )
            })
            .collect();
        let result =
            in_joint_impulses(self.system.model, q, delta, &contacts, &stops).map_err(|e| {
                SimError::NonFinite {
                    t: self.t,
                    what: format!("in-joint impulses: {e}"),
                }
            })?;
        record.rotational_residual = result.rotational_residual;
        record.joint_impulses = result
            .joints
            .iter()
            .map(|j| JointImpulseRecord {
                joint: j.name.clone(),
                x: j.force.x,
                y: j.force.y,
                parallel: j.child_axis.parallel,
                perpendicular: j.child_axis.perpendicular,
                parent_parallel: j.parent_axis.parallel,
                parent_perpendicular: j.parent_axis.perpendicular,
                moment: j.moment,
            })
            .collect();
        Ok(())
    }

    /// Makes the active set consistent: releases pulling constraints and
    /// closes those the state runs into, until nothing changes.
    ///
    /// A constraint released right after this update closed it is not closed
    /// again in the same update (neither state is consistent, as in
    /// Painlevé-like cases); the integrator goes on and the events of the
    /// next steps decide, under the chatter limit.
    fn settle(&mut self) -> Result<(), SimError> {
        let mut closed = Vec::new();
        let mut blocked = Vec::new();
        for _ in 0..MAX_SETTLE {
            self.flow = self.flow_at(self.t, &self.x.clone())?;
            if let Some(released) = self.release_one()? {
                let reopened = match released {
                    EventKind::Liftoff(i) | EventKind::Unload(i) => EventKind::Touchdown(i),
                    EventKind::StopReleased(j) => EventKind::StopReached(j, true),
                    EventKind::SpeedReleased(j) => EventKind::SpeedReached(j, true),
                    other => other,
                };
                if closed.contains(&reopened) {
                    blocked.push(reopened);
                }
                continue;
            }
            match self.close_one(&blocked)? {
                Some(kind) => closed.push(kind),
                None => return Ok(()),
            }
        }
        Err(SimError::ActiveSet {
            t: self.t,
            iterations: MAX_SETTLE,
        })
    }

    /// Releases the most pulling constraint, if any.
    fn release_one(&mut self) -> Result<Option<EventKind>, SimError> {
        let tolerance = 1e-9 * self.system.info.weight().max(1.0);
        let mut worst: Option<(f64, EventKind)> = None;
        let mut consider = |pull: f64, kind| {
            if pull > tolerance && worst.is_none_or(|(w, _)| pull > w) {
                worst = Some((pull, kind));
            }
        };
        for (i, mode) in self.modes.contacts.iter().enumerate() {
            match mode {
                ContactMode::Pivot { .. } | ContactMode::Slide { .. } => {
                    consider(-self.flow.normal_force[i], EventKind::Liftoff(i))
                }
                ContactMode::Anchored { loaded: true, .. } => {
                    consider(-self.flow.normal_force[i], EventKind::Unload(i))
                }
                _ => {}
            }
        }
        for (j, mode) in self.modes.joints.iter().enumerate() {
            let lambda = self.flow.joint_lambda[j];
            match *mode {
                JointMode::Free => {}
                JointMode::AtStop { upper } => consider(
                    if upper { lambda } else { -lambda },
                    EventKind::StopReleased(j),
                ),
                JointMode::AtSpeed { positive } => consider(
                    if positive { lambda } else { -lambda },
                    EventKind::SpeedReleased(j),
                ),
            }
        }
        match worst {
            // A pivot that would pull first tries sliding.
            Some((_, EventKind::Liftoff(i)))
                if matches!(self.modes.contacts[i], ContactMode::Pivot { .. }) =>
            {
                let p = self.system.tips[i];
                let height = self.system.model.point_position(p, &self.x.q).y;
                self.modes.contacts[i] = ContactMode::Slide { height };
                self.emit(EventKind::Slip(i), self.tip_name(i), BTreeMap::new(), None)?;
                Ok(Some(EventKind::Slip(i)))
            }
            Some((_, kind)) => {
                self.handle(&[kind])?;
                Ok(Some(kind))
            }
            None => Ok(None),
        }
    }

    /// Closes one constraint the state runs into, if any, and says which
    /// (as the kind `Touchdown(tip)`, `StopReached(joint, true)` or
    /// `SpeedReached(joint, true)`).
    fn close_one(&mut self, blocked: &[EventKind]) -> Result<Option<EventKind>, SimError> {
        if let Some(surface) = self.system.surface {
            for i in 0..self.modes.contacts.len() {
                let p = self.system.tips[i];
                let height = self.system.model.point_position(p, &self.x.q).y - surface.level();
                let kind = EventKind::Touchdown(i);
                if self.modes.contacts[i] != ContactMode::Open
                    || height > POSITION_TOLERANCE
                    || blocked.contains(&kind)
                {
                    continue;
                }
                let v = self.tip_velocity(i).y;
                let a = (self.system.model.point_jacobian(p, &self.x.q) * self.flow.qdd
                    + self.system.model.point_jdot_qd(p, &self.x.q, &self.x.qd))
                .y;
                if v < -VELOCITY_TOLERANCE {
                    self.handle(&[kind])?;
                    return Ok(Some(kind));
                }
                if v <= VELOCITY_TOLERANCE && a < 0.0 {
                    // Resting contact: closes without an impulse.
                    let position = self.system.model.point_position(p, &self.x.q);
                    self.modes.contacts[i] = match surface.touchdown(0.0) {
                        Touchdown::Impact { .. } => ContactMode::Pivot { anchor: position },
                        Touchdown::Anchor => ContactMode::Anchored {
                            anchor: Vector2::new(position.x, surface.level()),
                            loaded: true,
                        },
                    };
                    let mut values = BTreeMap::new();
                    values.insert("normal_speed", -v);
                    self.emit(kind, self.tip_name(i), values, None)?;
                    return Ok(Some(kind));
                }
            }
        }
        for j in 0..self.modes.joints.len() {
            if self.modes.joints[j] != JointMode::Free {
                continue;
            }
            let joint = &self.system.info.joints[j];
            let c = joint.coordinate;
            let (q, qd, qdd) = (self.x.q[c], self.x.qd[c], self.flow.qdd[c]);
            let stop = EventKind::StopReached(j, true);
            if self.switches.joint_stops && !blocked.contains(&stop) {
                for upper in [true, false] {
                    let (beyond, outward) = if upper {
                        (q >= joint.upper - POSITION_TOLERANCE, 1.0)
                    } else {
                        (q <= joint.lower + POSITION_TOLERANCE, -1.0)
                    };
                    let (v, a) = (outward * qd, outward * qdd);
                    if !beyond {
                        continue;
                    }
                    if v > VELOCITY_TOLERANCE {
                        self.handle(&[EventKind::StopReached(j, upper)])?;
                        return Ok(Some(stop));
                    }
                    if v >= -VELOCITY_TOLERANCE && a > 0.0 {
                        self.modes.joints[j] = JointMode::AtStop { upper };
                        let mut values = BTreeMap::new();
                        values.insert("speed", qd);
                        self.emit(
                            EventKind::StopReached(j, upper),
                            joint.name.into(),
                            values,
                            None,
                        )?;
                        return Ok(Some(stop));
                    }
                }
            }
            let speed = EventKind::SpeedReached(j, true);
            if self.switches.speed_limit_constraint
                && !blocked.contains(&speed)
                && qd.abs() >= joint.max_speed - VELOCITY_TOLERANCE
                && qdd * qd.signum() > 0.0
            {
                self.modes.joints[j] = JointMode::AtSpeed { positive: qd > 0.0 };
                let mut values = BTreeMap::new();
                values.insert("speed", qd);
                let kind = EventKind::SpeedReached(j, qd > 0.0);
                self.emit(kind, joint.name.to_string(), values, None)?;
                return Ok(Some(speed));
            }
        }
        Ok(None)
    }

    fn count_event(&mut self, kind: &'static str) -> Result<(), SimError> {
        *self.summary.events.entry(kind.to_string()).or_default() += 1;
        self.event_count += 1;
        let t = self.t;
        if self.event_count > self.config.max_events {
            return Err(SimError::TooManyEvents {
                t,
                events: self.event_count,
            });
        }
        self.recent_events.push_back(t);
        let window = self.config.chatter_window;
        while self.recent_events.front().is_some_and(|&s| s < t - window) {
            self.recent_events.pop_front();
        }
        if self.recent_events.len() > self.config.chatter_events {
            return Err(SimError::Chatter {
                t,
                events: self.recent_events.len(),
                window,
            });
        }
        Ok(())
    }

    fn emit(
        &mut self,
        kind: EventKind,
        subject: String,
        values: BTreeMap<&'static str, f64>,
        impact: Option<ImpactRecord>,
    ) -> Result<(), SimError> {
        let event = Event {
            t: self.t,
            kind: kind.name(),
            subject,
            values,
            impact,
        };
        self.observer
            .event(&event)
            .map_err(|e| SimError::Output(e.to_string()))?;
        self.count_event(kind.name())
    }

    fn emit_impact(
        &mut self,
        values: BTreeMap<&'static str, f64>,
        record: ImpactRecord,
    ) -> Result<(), SimError> {
        let event = Event {
            t: self.t,
            kind: "impact",
            subject: String::new(),
            values,
            impact: Some(record),
        };
        self.observer
            .event(&event)
            .map_err(|e| SimError::Output(e.to_string()))?;
        self.count_event("impact")
    }

    /// Passes a sample of the current state to the observer.
    fn record(&mut self) -> Result<(), SimError> {
        let clock = Instant::now();
        let sample = self.sample();
        self.observer
            .sample(&sample)
            .map_err(|e| SimError::Output(e.to_string()))?;
        self.summary.time_split.output += clock.elapsed().as_secs_f64();
        Ok(())
    }

    fn sample(&self) -> Sample {
        let model = self.system.model;
        let (q, qd, f) = (&self.x.q, &self.x.qd, &self.flow);
        let joints = self.system.info.joints;
        let pair = |v: Vector2<f64>| [v.x, v.y];
        let mut drift: f64 = 0.0;
        let mut active = Vec::new();
        let mut contact_mode = Vec::new();
        for (i, mode) in self.modes.contacts.iter().enumerate() {
            let p = self.system.tips[i];
            contact_mode.push(match mode {
                ContactMode::Open => "open",
                ContactMode::Pivot { anchor } => {
                    drift = drift.max((model.point_position(p, q) - anchor).norm());
                    active.push(self.tip_name(i));
                    "pivot"
                }
                ContactMode::Slide { height } => {
                    drift = drift.max((model.point_position(p, q).y - height).abs());
                    active.push(self.tip_name(i));
                    "slide"
                }
                ContactMode::Anchored { loaded: true, .. } => {
                    active.push(self.tip_name(i));
                    "anchored"
                }
                ContactMode::Anchored { .. } => "unloaded",
            });
        }
        for (j, mode) in self.modes.joints.iter().enumerate() {
            match mode {
                JointMode::Free => {}
                JointMode::AtStop { .. } => active.push(format!("{}_stop", joints[j].name)),
                JointMode::AtSpeed { .. } => active.push(format!("{}_speed", joints[j].name)),
            }
        }
        let com_jacobian = model.com_jacobian(q);
        Sample {
            t: self.t,
            q: q.as_slice().to_vec(),
            qd: qd.as_slice().to_vec(),
            qdd: f.qdd.as_slice().to_vec(),
            torque: f.torque.iter().map(|t| t.applied).collect(),
            command: (0..joints.len())
                .map(|j| self.schedule.velocity(j))
                .collect(),
            reference: (0..joints.len())
                .map(|j| self.schedule.reference(j, self.t))
                .collect(),
            contact_force: f.contact_force.iter().map(|v| pair(*v)).collect(),
            contact_mode,
            tip_position: self
                .system
                .tips
                .iter()
                .map(|&p| pair(model.point_position(p, q)))
                .collect(),
            tip_velocity: (0..self.system.tips.len())
                .map(|i| pair(self.tip_velocity(i)))
                .collect(),
            com_position: pair(model.com_position(q)),
            com_velocity: pair(com_jacobian * qd),
            com_acceleration: pair(com_jacobian * f.qdd + model.com_jdot_qd(q, qd)),
            kinetic_energy: model.kinetic_energy(q, qd),
            potential_energy: model.potential_energy(q),
            elastic_energy: f.stored_energy,
            work: self.x.work,
            impact_loss: self.impact_loss,
            released_elastic: self.released_elastic,
            drift,
            active,
            controller: self.controller.status(),
        }
    }
}
