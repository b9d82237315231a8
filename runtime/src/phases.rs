//! The landing phases of paper §3: pre-landing (falling), single contact,
//! double contact, the stop signal and settling, switched on events.
//!
//! The machine sees, at each control update, how many tips are closed and
//! the COM's speed and acceleration; which goals each phase pursues is the
//! scenario's business.

use serde::{Deserialize, Serialize};

/// A phase of the landing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Phase {
    /// Falling, before the first touchdown.
    PreLanding,
    /// One tip on the ground.
    SingleContact,
    /// Both tips on the ground.
    DoubleContact,
    /// Off the ground again after a contact (a bounce).
    Flight,
    /// The stop signal: COM speed below `stop_speed`, zero joint speed commanded.
    Stop,
    /// COM speed and acceleration below the settle thresholds.
    Settled,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::PreLanding => "pre_landing",
            Phase::SingleContact => "single_contact",
            Phase::DoubleContact => "double_contact",
            Phase::Flight => "flight",
            Phase::Stop => "stop",
            Phase::Settled => "settled",
        }
    }
}

/// Thresholds of the stop signal and of settling (SPEC.md §7).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseRules {
    /// COM speed below which the stop signal is given, m/s (paper 0.05–0.1).
    pub stop_speed: f64,
    /// Settled: COM speed below this, m/s (paper 0.05).
    pub settle_speed: f64,
    /// Settled: COM acceleration below this, m/s² (paper 0.1).
    pub settle_acceleration: f64,
    /// The stop signal is not given before this long after the first
    /// touchdown, s (the COM slows through zero at the bottom of a bounce).
    pub stop_after: f64,
}

/// What the machine looks at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhaseInput {
    pub t: f64,
    /// Tips closed on the ground (pivots, slides or loaded springs).
    pub closed: usize,
    pub com_speed: f64,
    pub com_acceleration: f64,
}

#[derive(Clone, Debug)]
pub struct PhaseMachine {
    pub rules: PhaseRules,
    phase: Phase,
    first_contact: Option<f64>,
    /// (time, phase entered), starting with (t0, PreLanding).
    pub history: Vec<(f64, Phase)>,
}

impl PhaseMachine {
    pub fn new(rules: PhaseRules, t0: f64) -> Self {
        PhaseMachine {
            rules,
            phase: Phase::PreLanding,
            first_contact: None,
            history: vec![(t0, Phase::PreLanding)],
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Time of the first touchdown seen.
    pub fn first_contact(&self) -> Option<f64> {
        self.first_contact
    }

    fn by_contacts(closed: usize) -> Phase {
        match closed {
            0 => Phase::Flight,
            1 => Phase::SingleContact,
            _ => Phase::DoubleContact,
        }
    }

    /// Takes one observation; returns the new phase if it changed.
    pub fn update(&mut self, input: &PhaseInput) -> Option<Phase> {
        if input.closed > 0 && self.first_contact.is_none() {
            self.first_contact = Some(input.t);
        }
        let r = &self.rules;
        let next = match self.phase {
            Phase::PreLanding if input.closed == 0 => Phase::PreLanding,
            Phase::Settled => Phase::Settled,
            Phase::Stop => {
                if input.com_speed < r.settle_speed
                    && input.com_acceleration < r.settle_acceleration
                {
                    Phase::Settled
                } else {
                    Phase::Stop
                }
            }
            _ => {
                let since = self.first_contact.map_or(0.0, |t0| input.t - t0);
                if input.closed > 0 && since >= r.stop_after && input.com_speed < r.stop_speed {
                    Phase::Stop
                } else {
                    Self::by_contacts(input.closed)
                }
            }
        };
        (next != self.phase).then(|| {
            self.phase = next;
            self.history.push((input.t, next));
            next
        })
    }
}
