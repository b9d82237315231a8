//! What became of a run (SPEC.md §7, ours): `landed`, `crashed`,
//! `tipped_over` or `not_settled` — and `failed` when the simulation
//! itself stopped.
//!
//! Settled is the paper's criterion: the COM slower than `speed` and
//! accelerating less than `acceleration`, from some instant to the end of
//! the run. A settled run has landed when every foot is on the ground and
//! the root body is upright (|θ| below `upright_angle`); otherwise it
//! tipped over. Only tips touch the ground without a crash, so a landed
//! run rests on feet and tail only.

use serde::Serialize;

/// The thresholds of the classification.
#[derive(Clone, Debug, PartialEq)]
pub struct OutcomeSpec {
    /// Tips (indices into the simulation's tips) that must all be on the
    /// ground for a landing.
    pub feet: Vec<usize>,
    /// COM speed below which the robot counts as at rest, m/s (paper: 0.05).
    pub speed: f64,
    /// COM acceleration below which it counts as at rest, m/s² (paper: 0.1).
    pub acceleration: f64,
    /// Largest |root angle| of an upright robot, rad.
    pub upright_angle: f64,
}

/// The outcome of a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Outcome {
    /// Settled on its feet; `settle_time` from the first touchdown, s.
    Landed { settled_at: f64, settle_time: f64 },
    /// A protected point reached the ground.
    Crashed { point: String, t: f64, speed: f64 },
    /// Settled, but not on every foot or not upright.
    TippedOver { settled_at: f64, reason: String },
    /// Still moving at the end of the run.
    #[default]
    NotSettled,
    /// The simulation stopped for another reason (see `failure`).
    Failed { reason: String },
}

/// Follows a run sample by sample.
#[derive(Clone, Debug, Default)]
pub struct OutcomeTracker {
    /// Since when the COM has been at rest (None while it moves).
    calm_since: Option<f64>,
    /// Since when it has been at rest on every foot, upright (None
    /// otherwise), and the last observation's time.
    landed_since: Option<f64>,
    last_observed: f64,
    first_touchdown: Option<f64>,
    /// At the last observation: every foot touching, root angle.
    feet_down: bool,
    root_angle: f64,
}

impl OutcomeTracker {
    /// One state: COM velocity and acceleration, whether each of the
    /// simulation's tips touches, the root angle.
    pub fn observe(
        &mut self,
        spec: &OutcomeSpec,
        t: f64,
        com_velocity: [f64; 2],
        com_acceleration: [f64; 2],
        touching: &[bool],
        root_angle: f64,
    ) {
        let calm = com_velocity[0].hypot(com_velocity[1]) < spec.speed
            && com_acceleration[0].hypot(com_acceleration[1]) < spec.acceleration;
        self.calm_since = if calm {
            self.calm_since.or(Some(t))
        } else {
            None
        };
        self.feet_down = spec
            .feet
            .iter()
            .all(|&f| touching.get(f).copied().unwrap_or(false));
        self.root_angle = root_angle;
        let landed = calm && self.feet_down && root_angle.abs() <= spec.upright_angle;
        self.landed_since = if landed {
            self.landed_since.or(Some(t))
        } else {
            None
        };
        self.last_observed = t;
    }

    /// The first touchdown, for the settle time.
    pub fn touchdown(&mut self, t: f64) {
        self.first_touchdown.get_or_insert(t);
    }

    /// How long the run has been landed at its last observation: calm, on
    /// every foot and upright at every observation since the first of an
    /// unbroken run of such ones (`None` when the last was not).
    pub fn landed_for(&self) -> Option<f64> {
        self.landed_since.map(|at| self.last_observed - at)
    }

    /// The outcome of a run that ended normally.
    pub fn settled(&self, spec: &OutcomeSpec) -> Outcome {
        let Some(at) = self.calm_since else {
            return Outcome::NotSettled;
        };
        if !self.feet_down {
            return Outcome::TippedOver {
                settled_at: at,
                reason: "not every foot is on the ground".into(),
            };
        }
        if self.root_angle.abs() > spec.upright_angle {
            return Outcome::TippedOver {
                settled_at: at,
                reason: format!("the root body is at {:.0}°", self.root_angle.to_degrees()),
            };
        }
        Outcome::Landed {
            settled_at: at,
            settle_time: at - self.first_touchdown.unwrap_or(0.0),
        }
    }
}

impl Outcome {
    pub fn is_landed(&self) -> bool {
        matches!(self, Outcome::Landed { .. })
    }

    /// The name used in tables: `landed`, `crashed`, …
    pub fn name(&self) -> &'static str {
        match self {
            Outcome::Landed { .. } => "landed",
            Outcome::Crashed { .. } => "crashed",
            Outcome::TippedOver { .. } => "tipped_over",
            Outcome::NotSettled => "not_settled",
            Outcome::Failed { .. } => "failed",
        }
    }
}
