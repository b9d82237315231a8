//! Servo and control delay (SPEC.md §6).
//!
//! Commands are joint velocities q̇_d. A command computed from the state
//! sampled at t_k takes effect at t_k + h (the control delay) and holds
//! until the next one takes effect (zero-order hold). The servo tracks the
//! integral of the command: `τ = sat(τ_ff + Kp (q_d − q) + Kd (q̇_d − q̇), ±T_lim)`.

use std::collections::VecDeque;

use crate::control::controller::Command;
use crate::model::JointInfo;
use crate::sim::flow::ServoMode;

/// The reference a servo tracks, piecewise linear in time.
#[derive(Clone, Debug)]
pub struct CommandSchedule {
    /// q_d at `since`, per joint.
    reference: Vec<f64>,
    /// Effective command q̇_d, per joint.
    velocity: Vec<f64>,
    /// Effective feed-forward torque, per joint.
    feedforward: Vec<f64>,
    since: f64,
    /// Commands waiting for their delay to pass: (time they take effect, command).
    pending: VecDeque<(f64, Command)>,
}

impl CommandSchedule {
    /// Starts holding `posture` (joint angles) with zero velocity command.
    pub fn holding(posture: &[f64]) -> Self {
        CommandSchedule {
            reference: posture.to_vec(),
            velocity: vec![0.0; posture.len()],
            feedforward: vec![0.0; posture.len()],
            since: 0.0,
            pending: VecDeque::new(),
        }
    }

    /// Queues a command that takes effect at `effective_at`.
    pub fn push(&mut self, effective_at: f64, command: Command) {
        self.pending.push_back((effective_at, command));
    }

    /// When the next queued command takes effect.
    pub fn next_change(&self) -> Option<f64> {
        self.pending.front().map(|(t, _)| *t)
    }

    /// Makes every command due at or before `t` effective. q_d stays
    /// continuous unless the command brings its own reference. Whether the
    /// servo law changed: a command equal to the one in effect (the hold
    /// controllers send the same one every update), with no reference of
    /// its own or the one q_d already has, changes nothing, and the
    /// simulator need not settle its modes again.
    pub fn advance_to(&mut self, t: f64) -> bool {
        let mut changed = false;
        while self.pending.front().is_some_and(|(at, _)| *at <= t) {
            let (at, command) = self.pending.pop_front().expect("checked");
            for (r, v) in self.reference.iter_mut().zip(&self.velocity) {
                *r += v * (at - self.since);
            }
            self.since = at;
            if let Some(reference) = command.reference {
                changed |= reference != self.reference;
                self.reference = reference;
            }
            changed |= command.velocity != self.velocity || command.feedforward != self.feedforward;
            self.velocity = command.velocity;
            self.feedforward = command.feedforward;
        }
        changed
    }

    /// q_d(t) of joint `j`.
    pub fn reference(&self, j: usize, t: f64) -> f64 {
        self.reference[j] + self.velocity[j] * (t - self.since)
    }

    /// q̇_d of joint `j`.
    pub fn velocity(&self, j: usize) -> f64 {
        self.velocity[j]
    }

    pub fn feedforward(&self, j: usize) -> f64 {
        self.feedforward[j]
    }
}

/// The servo law of one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Servo {
    pub kp: f64,
    pub kd: f64,
    pub max_torque: f64,
    /// Commands beyond ±max_speed are clamped (the motor's speed limit).
    pub max_speed: f64,
    /// The motor's torque–speed envelope (ours, SPEC.md §5): the torque
    /// available in the direction of motion falls linearly from T_lim at
    /// rest to 0 at u_lim (and brakes beyond it, as a DC motor's back-EMF
    /// does), `τ ∈ [−T_lim·c(1 + q̇/u_lim), T_lim·c(1 − q̇/u_lim)]` with
    /// c = clamp(·, −1, 1). `false`: `|τ| ≤ T_lim` at every speed.
    pub envelope: bool,
}

/// The torque of one joint before saturation and after.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoTorque {
    pub demanded: f64,
    pub applied: f64,
}

impl Servo {
    pub fn of(joint: &JointInfo) -> Self {
        Servo {
            kp: joint.kp,
            kd: joint.kd,
            max_torque: joint.max_torque,
            max_speed: joint.max_speed,
            envelope: false,
        }
    }

    /// The torque the motor can give at speed `qd`: (lowest, highest), N·m.
    pub fn torque_bounds(&self, qd: f64) -> (f64, f64) {
        if !self.envelope || !self.max_speed.is_finite() {
            return (-self.max_torque, self.max_torque);
        }
        let r = qd / self.max_speed;
        (
            -self.max_torque * (1.0 + r).clamp(-1.0, 1.0),
            self.max_torque * (1.0 - r).clamp(-1.0, 1.0),
        )
    }

    /// The mode a demanded torque is in at speed `qd`: linear strictly
    /// inside the bounds (where the saturation event's function is
    /// positive), else at the bound it passed.
    pub fn mode_of(&self, demanded: f64, qd: f64) -> ServoMode {
        let (lo, hi) = self.torque_bounds(qd);
        if demanded > lo && demanded < hi {
            ServoMode::Linear
        } else {
            ServoMode::AtBound {
                upper: demanded >= hi,
            }
        }
    }

    /// The torque a frozen `mode` gives: the demanded one when linear, the
    /// bound at speed `qd` when saturated.
    pub fn frozen(&self, demanded: f64, qd: f64, mode: ServoMode) -> f64 {
        match mode {
            ServoMode::Linear => demanded,
            ServoMode::AtBound { upper } => {
                let (lo, hi) = self.torque_bounds(qd);
                if upper { hi } else { lo }
            }
        }
    }

    /// τ = sat(τ_ff + Kp (q_d − q) + Kd (q̇_d − q̇), [τ_min(q̇), τ_max(q̇)])
    /// ([`Servo::torque_bounds`]).
    pub fn torque(
        &self,
        feedforward: f64,
        q_ref: f64,
        qd_ref: f64,
        q: f64,
        qd: f64,
    ) -> ServoTorque {
        let qd_ref = qd_ref.clamp(-self.max_speed, self.max_speed);
        let demanded = feedforward + self.kp * (q_ref - q) + self.kd * (qd_ref - qd);
        let (lo, hi) = self.torque_bounds(qd);
        ServoTorque {
            demanded,
            applied: demanded.clamp(lo, hi),
        }
    }
}
