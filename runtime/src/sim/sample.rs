//! What the driver reports: events (with the chatter and event limits),
//! samples of the state, and what controllers observe.

use std::collections::BTreeMap;
use std::time::Instant;

use nalgebra::{SVector, Vector2};

use crate::control::controller::{ContactState, JointLimit};
use crate::model::Model;
use crate::sim::dense::Dense;
use crate::sim::flow::{ContactMode, Continuous, Flow, JointMode, MAX_TIPS};
use crate::sim::record::{Event, ImpactRecord, Sample};
use crate::sim::simulate::SimError;

use super::simulate::Sim;

/// How far an interpolated COM acceleration must be from the outcome's
/// calm threshold, as a factor either way, to be taken without the
/// sample's flow ([`Sim::observed_without_flow`]): below half of it or
/// above twice it. The interpolant's error would have to be half the
/// threshold (0.05 m/s² for the paper's 0.1) to change a calm verdict.
pub const ACCELERATION_MARGIN: f64 = 2.0;

impl<M: Model<N>, const N: usize> Sim<'_, M, N> {
    pub(super) fn tip_name(&self, i: usize) -> String {
        self.system.info.points[self.system.tips[i]]
            .name
            .to_string()
    }

    pub(super) fn joint_name(&self, j: usize) -> &'static str {
        self.system.info.joints[j].name
    }

    pub(super) fn tip_velocity(&self, i: usize) -> Vector2<f64> {
        self.system
            .model
            .point_jacobian(self.system.tips[i], &self.x.q)
            * self.x.qd
    }

    /// An anchored tip leaves the surface: the energy left in its springs
    /// (the tangential one, or both when leaving while still compressed)
    /// is booked as released.
    pub(super) fn release_anchor(&mut self, i: usize) {
        if let ContactMode::Anchored { anchor, sliding } = self.modes.contacts[i] {
            let surface = self.system.surface.expect("anchored needs a surface");
            let p = self.system.tips[i];
            let position = self.system.model.point_position(p, &self.x.q);
            let f = surface.anchored_force(anchor, position, self.tip_velocity(i));
            self.released_elastic += match sliding {
                Some(_) => f.stored_energy - f.tangential_energy,
                None => f.stored_energy,
            };
        }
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

    /// Passes an event to the observer and counts it.
    pub(super) fn emit(
        &mut self,
        kind: &'static str,
        subject: String,
        values: BTreeMap<&'static str, f64>,
        impact: Option<ImpactRecord>,
    ) -> Result<(), SimError> {
        if kind == "touchdown" {
            self.tracker.touchdown(self.t);
        }
        let event = Event {
            t: self.t,
            kind,
            subject,
            values,
            impact,
        };
        self.observer
            .event(&event)
            .map_err(|e| SimError::Output(e.to_string()))?;
        self.count_event(kind)
    }

    /// Feeds the current state to the outcome tracker.
    pub(super) fn observe_outcome(&mut self) {
        let model = self.system.model;
        let (q, qd) = (&self.x.q, &self.x.qd);
        let jac = model.com_jacobian(q);
        let v = jac * qd;
        let a = jac * self.flow.qdd + model.com_jdot_qd(q, qd);
        let (t, q) = (self.t, self.x.q);
        self.observe_com(t, &q, [v.x, v.y], [a.x, a.y]);
    }

    /// The outcome's observation of the dense output's state `x` at `t`
    /// (`tau` into the step of `dense`) when no observer wants the sample,
    /// without the flow evaluation its COM acceleration would cost: when
    /// the COM is at least as fast as the calm speed (the acceleration
    /// cannot make it calm), or when the acceleration read off the step's
    /// interpolant ([`Dense::acceleration_at`]) and the exact ones at the
    /// step's two ends are all clear of the calm threshold by
    /// [`ACCELERATION_MARGIN`], on the same side (`ends` keeps the ends'
    /// sides for the step's other samples). `false` (nothing observed)
    /// otherwise: the sample's flow decides.
    pub(super) fn observed_without_flow(
        &mut self,
        t: f64,
        x: &Continuous<N>,
        dense: &Dense<N>,
        tau: f64,
        ends: &mut Option<[Option<bool>; 2]>,
    ) -> bool {
        if self.observer.wants_samples() {
            return false;
        }
        let model = self.system.model;
        let jac = model.com_jacobian(&x.q);
        let v = jac * x.qd;
        if v.x.hypot(v.y) >= self.config.outcome.speed {
            self.observe_com(t, &x.q, [v.x, v.y], [f64::INFINITY; 2]);
            return true;
        }
        let com_acceleration = |jac: &nalgebra::SMatrix<f64, 2, N>, x: &Continuous<N>, qdd| {
            jac * qdd + model.com_jdot_qd(&x.q, &x.qd)
        };
        let limit = self.config.outcome.acceleration;
        // Some(calm) when clear of the threshold, None within the margin.
        let side = |a: nalgebra::Vector2<f64>| {
            let norm = a.x.hypot(a.y);
            if norm * ACCELERATION_MARGIN < limit {
                Some(true)
            } else if norm > limit * ACCELERATION_MARGIN {
                Some(false)
            } else {
                None
            }
        };
        let a = com_acceleration(&jac, x, dense.acceleration_at(tau));
        let interior = side(a);
        let agree = interior.is_some()
            && ends
                .get_or_insert_with(|| {
                    dense.ends().map(|(end, qdd)| {
                        side(com_acceleration(&model.com_jacobian(&end.q), end, *qdd))
                    })
                })
                .iter()
                .all(|&end| end == interior);
        if agree {
            self.observe_com(t, &x.q, [v.x, v.y], [a.x, a.y]);
        }
        agree
    }

    fn observe_com(&mut self, t: f64, q: &SVector<f64, N>, v: [f64; 2], a: [f64; 2]) {
        let mut touching = [false; MAX_TIPS];
        for (touches, mode) in touching.iter_mut().zip(&self.modes.contacts) {
            *touches = *mode != ContactMode::Open;
        }
        let root = if self.system.info.floating_base {
            q[2]
        } else {
            0.0
        };
        self.tracker
            .observe(&self.config.outcome, t, v, a, &touching, root);
    }

    /// Passes a sample of the current state to the observer.
    pub(super) fn record(&mut self) -> Result<(), SimError> {
        let clock = Instant::now();
        self.observe_outcome();
        if self.observer.wants_samples() {
            let sample = self.sample();
            self.observer
                .sample(&sample)
                .map_err(|e| SimError::Output(e.to_string()))?;
        }
        self.summary.time_split.output += clock.elapsed().as_secs_f64();
        Ok(())
    }

    /// [`Sim::record`] of another state at another time of the current
    /// step (same modes and schedule): a sample from the dense output.
    pub(super) fn record_at(
        &mut self,
        t: f64,
        x: Continuous<N>,
        flow: Flow<N>,
    ) -> Result<(), SimError> {
        let current = (self.t, self.x, self.flow);
        (self.t, self.x, self.flow) = (t, x, flow);
        let recorded = self.record();
        (self.t, self.x, self.flow) = current;
        recorded
    }

    pub(super) fn contact_states(&self) -> Vec<ContactState> {
        self.modes
            .contacts
            .iter()
            .enumerate()
            .map(|(i, mode)| {
                let anchor = match *mode {
                    ContactMode::Pivot { anchor } | ContactMode::Anchored { anchor, .. } => {
                        Some([anchor.x, anchor.y])
                    }
                    _ => None,
                };
                let f = self.flow.tips[i].force;
                ContactState {
                    point: self.system.tips[i],
                    mode: match mode {
                        // Controllers plan a sliding anchor as an anchor.
                        ContactMode::Anchored {
                            sliding: Some(_), ..
                        } => "anchored",
                        m => m.name(),
                    },
                    force: [f.x, f.y],
                    anchor,
                }
            })
            .collect()
    }

    pub(super) fn joint_limits(&self) -> Vec<JointLimit> {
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

    fn sample(&self) -> Sample {
        let model = self.system.model;
        let (q, qd, f) = (&self.x.q, &self.x.qd, &self.flow);
        let joints = self.system.info.joints;
        let pair = |v: Vector2<f64>| [v.x, v.y];
        let mut drift: f64 = 0.0;
        let mut active = Vec::new();
        let mut contact_mode = Vec::new();
        for (i, mode) in self.modes.contacts.iter().enumerate() {
            let position = f.tips[i].position;
            match *mode {
                ContactMode::Pivot { anchor } => drift = drift.max((position - anchor).norm()),
                ContactMode::Slide { height, .. } => drift = drift.max((position.y - height).abs()),
                _ => {}
            }
            if *mode != ContactMode::Open {
                active.push(self.tip_name(i));
            }
            contact_mode.push(mode.name());
        }
        for (j, mode) in self.modes.joints.iter().enumerate() {
            match mode {
                JointMode::Free => {}
                JointMode::AtStop { .. } => active.push(format!("{}_stop", joints[j].name)),
                JointMode::AtSpeed { .. } => active.push(format!("{}_speed", joints[j].name)),
            }
        }
        let com_jacobian = model.com_jacobian(q);
        let tips = self.system.tips.len();
        Sample {
            t: self.t,
            q: q.as_slice().to_vec(),
            qd: qd.as_slice().to_vec(),
            qdd: f.qdd.as_slice().to_vec(),
            torque: f.applied.iter().take(joints.len()).copied().collect(),
            command: (0..joints.len())
                .map(|j| self.schedule.velocity(j))
                .collect(),
            reference: (0..joints.len())
                .map(|j| self.schedule.reference(j, self.t))
                .collect(),
            contact_force: f.tips[..tips].iter().map(|t| pair(t.force)).collect(),
            contact_mode,
            tip_position: self
                .system
                .tips
                .iter()
                .map(|&p| pair(model.point_position(p, q)))
                .collect(),
            tip_velocity: (0..tips).map(|i| pair(self.tip_velocity(i))).collect(),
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
