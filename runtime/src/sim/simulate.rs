//! The event-located hybrid simulator (SPEC.md §5–§6): the driver.
//!
//! Between events the modes (contacts, joint constraints) and the servo's
//! command are frozen and the state is integrated with the classical
//! Runge–Kutta method ([`crate::sim::flow::rk4_step`]); steps are cut at the
//! control updates, at command changes (after the control delay) and at
//! output times. A sign change of an event function inside a step is
//! located by bisection ([`crate::sim::events`]) to `event_tolerance`. At the
//! event every candidate contact and limit is decided at once
//! (`sim/active_set.rs`): one impact complementarity problem if
//! anything arrives with speed (paper Eq. 3, `sim/impact.rs`), then
//! one acceleration-level problem that sets the modes. A burst of events
//! faster than the chatter limit stops the run with that reason.

use std::collections::VecDeque;
use std::time::Instant;

use nalgebra::SVector;

use crate::contact::Surface;
use crate::control::controller::Controller;
use crate::model::Model;
use crate::sim::events::{
    EventKind, EventSwitches, EventValues, event_values, event_values_into, jam_crossed,
};
use crate::sim::flow::{
    ContactMode, Continuous, Flow, JointMode, MAX_TIPS, Modes, ServoMode, System, Work, rk4_step,
};
pub use crate::sim::integrator::Method;
use crate::sim::outcome::{Outcome, OutcomeTracker};
use crate::sim::record::{Dissipation, Observer, Summary};
use crate::sim::servo::{CommandSchedule, Servo};

pub use crate::sim::config::{ErrorNorm, SimConfig, SimError, SpeedLimit};

/// Limits below which a state counts as "at" a surface or limit.
pub(super) const POSITION_TOLERANCE: f64 = 1e-9;
/// |v_n| below which a tip at the surface is at rest on it (m/s), and an
/// outward joint speed below which a joint at its stop rests there (rad/s).
pub(super) const VELOCITY_TOLERANCE: f64 = 1e-6;
/// |v_t| below which a touching tip counts as not sliding, m/s.
pub(super) const TANGENTIAL_REST: f64 = 1e-6;

pub(super) struct Sim<'a, M, const N: usize> {
    pub(super) system: System<'a, M, N>,
    pub(super) config: &'a SimConfig,
    pub(super) controller: &'a mut dyn Controller,
    pub(super) observer: &'a mut dyn Observer,
    pub(super) switches: EventSwitches,
    pub(super) t: f64,
    pub(super) x: Continuous<N>,
    pub(super) flow: Flow<N>,
    pub(super) modes: Modes,
    pub(super) schedule: CommandSchedule,
    pub(super) impact_loss: f64,
    pub(super) released_elastic: f64,
    pub(super) summary: Summary,
    pub(super) recent_events: VecDeque<f64>,
    pub(super) event_count: usize,
    pub(super) next_output: usize,
    pub(super) next_control: usize,
    /// The step the integrator takes next, s (≤ `config.step`).
    pub(super) h: f64,
    /// The energy scale the balance tolerance is relative to, J.
    pub(super) energy_scale: f64,
    /// Σ over the accepted steps of the balance's change: the integrator's
    /// error so far (impacts, between steps, are not in it), J.
    pub(super) balance_drift: f64,
    pub(super) tracker: OutcomeTracker,
    /// Reused event-function buffers (start, bracket ends, trial).
    pub(super) scratch: [EventValues; 4],
    /// Reused list of crossed events.
    pub(super) crossed: Vec<EventKind>,
    /// Per speed, the weight of its error estimate ([`ErrorNorm`]).
    pub(super) speed_weights: SVector<f64, N>,
}

/// A step's energy-balance change and what it may be, J.
pub(super) struct EnergyCheck {
    /// b1 − b0 (signed), J.
    pub(super) change: f64,
    pub(super) error: f64,
    /// `energy_tolerance · E_ref · h / duration` / 2 (at least `rounding`).
    pub(super) share: f64,
    pub(super) rounding: f64,
}

/// Steps are not halved below this, s.
pub(super) const MIN_STEP: f64 = 1e-9;

/// The longest step accepted unrefined because it crosses a sliding tip's
/// jam ([`EventKind::Jam`]), s: a longer one is refined first, since a
/// step that jumps toward Painlevé's pole has an end state (and so a dense
/// output) of no use even near its start; a step that is merely
/// inaccurate can show the jam at its end too (a crash read off one such
/// step was reported at 9e23 m/s).
pub(super) const JAM_STEP: f64 = 10.0 * MIN_STEP;

/// The weights of the speeds' error estimates ([`ErrorNorm`]): under
/// `Inertia`, `√(M̄_kk(q0) / m)` with m the robot's mobile mass (1 for a
/// floating base's translations), 1 where M̄_kk is not a finite
/// non-negative number.
fn speed_weights<M: Model<N>, const N: usize>(
    model: &M,
    q0: &SVector<f64, N>,
    norm: ErrorNorm,
) -> SVector<f64, N> {
    let mass = model.info().mobile_mass;
    match norm {
        ErrorNorm::Inertia if mass > 0.0 && mass.is_finite() => {
            let m = model.mass_matrix(q0);
            SVector::from_fn(|k, _| {
                let inertia = m[(k, k)];
                if inertia.is_finite() && inertia >= 0.0 {
                    (inertia / mass).sqrt()
                } else {
                    1.0
                }
            })
        }
        _ => SVector::repeat(1.0),
    }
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
    let servos = info
        .joints
        .iter()
        .map(|j| Servo {
            max_speed: if config.speed_limit == SpeedLimit::Off {
                f64::INFINITY
            } else {
                j.max_speed
            },
            envelope: config.speed_limit == SpeedLimit::Envelope,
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
        implicit_ground: config.implicit_ground,
        frozen_saturation: config.locate_saturation && controller.powered(),
    };
    let posture: Vec<f64> = info.joints.iter().map(|j| q0[j.coordinate]).collect();
    let modes = Modes {
        contacts: vec![ContactMode::Open; config.tips.len()],
        joints: vec![JointMode::Free; info.joints.len()],
        servos: vec![ServoMode::Linear; info.joints.len()],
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
    let fail = |e: SimError| {
        let summary = Summary {
            failure: Some(e.to_string()),
            ..summary.clone()
        };
        (summary, Some(e))
    };
    if config.tips.len() > MAX_TIPS {
        return fail(SimError::TooManyTips(config.tips.len()));
    }
    let flow = match system.flow(0.0, &x, &modes, &schedule) {
        Ok(f) => f,
        Err(source) => return fail(SimError::Solve { t: 0.0, source }),
    };
    let mut sim = Sim {
        switches: EventSwitches {
            joint_stops: config.joint_stops,
            // Motors off: no motor speed limit.
            speed_limit_constraint: config.speed_limit == SpeedLimit::Constraint
                && controller.powered(),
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
        h: config.step,
        energy_scale: 0.0,
        balance_drift: 0.0,
        tracker: OutcomeTracker::default(),
        scratch: Default::default(),
        crossed: Vec::new(),
        speed_weights: speed_weights(model, q0, config.error_norm),
    };
    sim.summary.energy_start = sim.energy();
    sim.energy_scale = sim
        .summary
        .energy_start
        .abs()
        .max(info.mobile_mass * info.gravity * 0.01)
        .max(f64::MIN_POSITIVE);
    let result = sim.run();
    sim.finish(start, result)
}

impl<'a, M: Model<N>, const N: usize> Sim<'a, M, N> {
    fn run(&mut self) -> Result<(), SimError> {
        self.check_initial()?;
        self.settle(&[], &[])?;
        self.time_events()?;
        match self.config.method.tableau() {
            None => self.run_rk4(),
            Some(tableau) => self.run_adaptive(tableau),
        }
    }

    /// RK4 at the largest step the energy balance allows (≤ `step`): every
    /// time event (output samples included) ends a step, events are
    /// bisected by re-integrating from the step's start.
    fn run_rk4(&mut self) -> Result<(), SimError> {
        let end = self.config.duration;
        while self.t < end - 1e-12 && !self.settled_long_enough() {
            let t_next = self
                .next_time_event()
                .min(self.t + self.h.min(self.largest_step()))
                .min(end);
            let clock = Instant::now();
            let h = t_next - self.t;
            let (x_end, flow_end) = self.integrate(h)?;
            self.summary.steps += 1;
            self.summary.time_split.integration += clock.elapsed().as_secs_f64();
            if !self.accurate(h, &x_end, &flow_end)? {
                continue;
            }
            // Reused buffers: no allocation on a step without an event.
            let mut g0 = std::mem::take(&mut self.scratch[0]);
            let mut g1 = std::mem::take(&mut self.scratch[1]);
            event_values_into(
                &self.system,
                &self.x,
                &self.modes,
                &self.flow,
                self.switches,
                &mut g0,
            );
            event_values_into(
                &self.system,
                &x_end,
                &self.modes,
                &flow_end,
                self.switches,
                &mut g1,
            );
            let any = g0.any_crossed(&g1);
            let crossed = if any { g0.crossed(&g1) } else { Vec::new() };
            self.scratch[1] = g1;
            if !any {
                self.scratch[0] = g0;
                self.t = t_next;
                self.x = x_end;
                self.flow = flow_end;
                self.after_step();
                self.time_events()?;
            } else {
                let clock = Instant::now();
                let trial_end = self.balance(&x_end, &flow_end);
                let located = self.locate(h, &g0, x_end, flow_end, crossed);
                self.scratch[0] = g0;
                let (dt, x, flow, kinds) = located?;
                self.summary.time_split.event_location += clock.elapsed().as_secs_f64();
                // The step taken ends at the event: its share of the drift
                // replaces the trial step's.
                self.balance_drift += self.balance(&x, &flow) - trial_end;
                self.t += dt;
                self.x = x;
                self.flow = flow;
                self.after_step();
                let clock = Instant::now();
                self.handle(&kinds)?;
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

    /// Whether the run has been landed for `stop_when_settled` s at its
    /// last observation (to a rounding of the sample times), and ends.
    pub(super) fn settled_long_enough(&self) -> bool {
        self.config.stop_when_settled.is_some_and(|window| {
            self.tracker
                .landed_for()
                .is_some_and(|d| d >= window - 1e-9)
        })
    }

    /// Work done on the robot minus its energy: constant along an exact
    /// solution between events.
    pub(super) fn balance(&self, x: &Continuous<N>, flow: &Flow<N>) -> f64 {
        let w = x.work;
        let energy = self.system.model.kinetic_energy(&x.q, &x.qd)
            + self.system.model.potential_energy(&x.q)
            + flow.stored_energy;
        w.servo + w.damper + w.speed_limit + w.constraint + w.friction - energy
    }

    /// The change of the energy balance over a step of `h` from the current
    /// state to `x_end`, against the step's share of the tolerance.
    pub(super) fn energy_check(
        &self,
        h: f64,
        x_end: &Continuous<N>,
        flow_end: &Flow<N>,
    ) -> EnergyCheck {
        let (b0, b1) = (
            self.balance(&self.x, &self.flow),
            self.balance(x_end, flow_end),
        );
        // Rounding in the balance (sums of terms of the energy's size) is
        // not the integrator's error: below it a step is always accepted.
        let rounding = 1e-12 * (self.energy_scale + b0.abs() + b1.abs());
        EnergyCheck {
            change: b1 - b0,
            error: (b1 - b0).abs(),
            share: (0.5 * self.config.energy_tolerance * self.energy_scale * h
                / self.config.duration)
                .max(rounding),
            rounding,
        }
    }

    /// Whether a step to `flow_end` crosses a sliding tip's jam
    /// ([`EventKind::Jam`]).
    pub(super) fn jams(&self, flow_end: &Flow<N>) -> bool {
        jam_crossed(self.system.jam_force(), &self.modes, &self.flow, flow_end)
    }

    /// Whether a step of `h` to `x_end` met its share of the energy
    /// tolerance; if not, the next step is halved (and `false` returned:
    /// take it again). A step well inside its share lets the next one grow.
    fn accurate(
        &mut self,
        h: f64,
        x_end: &Continuous<N>,
        flow_end: &Flow<N>,
    ) -> Result<bool, SimError> {
        let EnergyCheck {
            change,
            error,
            share,
            rounding,
        } = self.energy_check(h, x_end, flow_end);
        if error > share && h <= JAM_STEP && self.jams(flow_end) {
            // Not refined: the event location ends the step at the jam.
            self.balance_drift += change;
            return Ok(true);
        }
        if error > share {
            // A step this short that still misses its share crosses a kink
            // the event functions do not locate (a switch inside the flow):
            // accepted while the run's whole balance keeps within half its
            // tolerance (the end of the run checks the whole of it).
            let whole = (self.balance_drift + change).abs();
            if h <= MIN_STEP && whole <= 0.5 * self.config.energy_tolerance * self.energy_scale {
                self.balance_drift += change;
                return Ok(true);
            }
            if h <= MIN_STEP {
                return Err(SimError::Accuracy {
                    t: self.t,
                    residual: error,
                    limit: share,
                    advice: "the steps cannot be refined further: raise the tolerance, or check the model and scenario",
                });
            }
            self.summary.rejected_steps += 1;
            self.h = (0.5 * h).max(MIN_STEP);
            return Ok(false);
        }
        self.balance_drift += change;
        // RK4's local error grows as h⁵: doubling keeps it within share
        // when it is below share/32 now.
        if (error < share / 32.0 || error <= rounding) && h >= 0.999 * self.h {
            self.h = (2.0 * self.h).min(self.largest_step());
        }
        Ok(true)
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
            friction: -w.friction,
        };
        let energy_end = self.energy();
        let s = &mut self.summary;
        s.duration = self.t;
        s.energy_end = energy_end;
        s.dissipated = dissipated;
        s.energy_balance_residual = s.energy_start - s.energy_end - dissipated.total();
        s.wall_time = start.elapsed().as_secs_f64();
        let limit = self.config.energy_tolerance * self.energy_scale;
        let result = result.and_then(|()| {
            if s.energy_balance_residual.abs() > limit {
                Err(SimError::Accuracy {
                    t: self.t,
                    residual: s.energy_balance_residual,
                    limit,
                    advice: if self.config.method == Method::Rk4 {
                        "reduce `integrator.step`"
                    } else {
                        "reduce `integrator.tolerance`"
                    },
                })
            } else {
                Ok(())
            }
        });
        let error = result.err();
        self.summary.outcome = match &error {
            None => {
                self.observe_outcome();
                self.tracker.settled(&self.config.outcome)
            }
            Some(SimError::Crash { t, point, speed }) => Outcome::Crashed {
                point: point.clone(),
                t: *t,
                speed: *speed,
            },
            Some(e) => Outcome::Failed {
                reason: e.to_string(),
            },
        };
        let s = &mut self.summary;
        if let Some(e) = &error {
            s.failure = Some(e.to_string());
            s.crashed = matches!(e, SimError::Crash { .. });
        }
        (self.summary, error)
    }

    pub(super) fn check_initial(&self) -> Result<(), SimError> {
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

    pub(super) fn energy(&self) -> f64 {
        let (q, qd) = (&self.x.q, &self.x.qd);
        self.system.model.kinetic_energy(q, qd)
            + self.system.model.potential_energy(q)
            + self.flow.stored_energy
    }

    pub(super) fn flow_at(&mut self, t: f64, x: &Continuous<N>) -> Result<Flow<N>, SimError> {
        self.summary.flow_evaluations += 1;
        self.system
            .flow(t, x, &self.modes, &self.schedule)
            .map_err(|source| SimError::Solve { t, source })
    }

    /// Each servo's [`ServoMode`] from its demanded torque at the current
    /// state and command (the flow is not refreshed): after an impact, a
    /// command change or a saturation event, before the modes are settled.
    pub(super) fn servo_modes(&mut self) {
        if !self.system.frozen_saturation {
            return;
        }
        for (j, joint) in self.system.info.joints.iter().enumerate() {
            let c = joint.coordinate;
            let servo = &self.system.servos[j];
            let tau = servo.torque(
                self.schedule.feedforward(j),
                self.schedule.reference(j, self.t),
                self.schedule.velocity(j),
                self.x.q[c],
                self.x.qd[c],
            );
            self.modes.servos[j] = servo.mode_of(tau.demanded, self.x.qd[c]);
        }
    }

    /// The flow at the current state and modes.
    pub(super) fn refresh(&mut self) -> Result<(), SimError> {
        let x = self.x;
        self.flow = self.flow_at(self.t, &x)?;
        Ok(())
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

    /// Drift, penetration, stop and force extremes after a step.
    pub(super) fn after_step(&mut self) {
        if self.config.joint_stops {
            for joint in self.system.info.joints {
                let q = self.x.q[joint.coordinate];
                let past = (joint.lower - q).max(q - joint.upper);
                let s = &mut self.summary;
                s.max_stop_violation = s.max_stop_violation.max(past);
            }
        }
        let level = self.system.surface.map_or(0.0, |s| s.level());
        for (i, mode) in self.modes.contacts.iter().enumerate() {
            let tip = self.flow.tips[i];
            let s = &mut self.summary;
            s.max_normal_force = s.max_normal_force.max(tip.force.y);
            match *mode {
                ContactMode::Open => {}
                ContactMode::Anchored { .. } => {
                    s.max_penetration = s.max_penetration.max(level - tip.position.y);
                }
                ContactMode::Slide { height, .. } => {
                    s.max_penetration = s.max_penetration.max(level - tip.position.y);
                    s.max_drift = s.max_drift.max((tip.position.y - height).abs());
                }
                ContactMode::Pivot { anchor } => {
                    s.max_penetration = s.max_penetration.max(level - tip.position.y);
                    s.max_drift = s.max_drift.max((tip.position - anchor).norm());
                    if tip.force.y > 1e-6 * self.system.info.weight().max(1e-12) {
                        s.max_friction_ratio =
                            s.max_friction_ratio.max(tip.force.x.abs() / tip.force.y);
                    }
                }
            }
        }
    }

    fn next_time_event(&self) -> f64 {
        let output = self.next_output as f64 * self.config.output_interval;
        output.min(self.next_hard_stop())
    }

    /// The next control update or command change: the dynamics (or what
    /// the controller sees) changes there, so a step ends there.
    pub(super) fn next_hard_stop(&self) -> f64 {
        let control = self.next_control as f64 * self.config.control_period;
        let change = self.schedule.next_change().unwrap_or(f64::INFINITY);
        control.min(change)
    }

    /// Control updates, command changes and output samples due now.
    pub(super) fn time_events(&mut self) -> Result<(), SimError> {
        let due = |at: f64, t: f64| at <= t + 1e-12;
        let t = self.t;
        if due(self.next_control as f64 * self.config.control_period, t) {
            self.next_control += 1;
            let contacts = self.contact_states();
            let joints = self.joint_limits();
            let obs = crate::control::controller::Observation {
                t,
                q: self.x.q.as_slice(),
                qd: self.x.qd.as_slice(),
                qdd: self.flow.qdd.as_slice(),
                contacts: &contacts,
                joints: &joints,
            };
            let clock = Instant::now();
            let command = self.controller.command(&obs);
            self.summary.time_split.control += clock.elapsed().as_secs_f64();
            let command = command.map_err(|source| SimError::Controller { t, source })?;
            self.schedule.push(t + self.config.control_delay, command);
            if self.controller.constant() {
                // Its first command stays in effect: no more updates.
                self.next_control = usize::MAX;
            }
        }
        // A command equal to the one in effect leaves the flow as it is.
        if self.schedule.next_change().is_some_and(|at| due(at, t))
            && self.schedule.advance_to(t + 1e-12)
        {
            self.refresh()?;
            self.settle(&[], &[])?;
        }
        if due(self.next_output as f64 * self.config.output_interval, t) {
            self.next_output += 1;
            self.record()?;
        }
        Ok(())
    }
}
