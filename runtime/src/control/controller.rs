//! Where joint velocity commands come from (SPEC.md §6).
//!
//! The simulator samples the state every control period and asks a
//! [`Controller`] for a command; the servo applies it after the control
//! delay. The semi-flat controller (paper §2.3) plugs in here; this module
//! has the simple ones: hold the posture, replay a table, or no motors.

/// The state a controller sees at a control update.
#[derive(Clone, Copy, Debug)]
pub struct Observation<'a> {
    pub t: f64,
    pub q: &'a [f64],
    pub qd: &'a [f64],
    /// q̈ at the sample (for accelerations a controller reports or uses).
    pub qdd: &'a [f64],
    /// One per contact tip, in the scenario's order.
    pub contacts: &'a [ContactState],
    /// One per revolute joint: which of its limits holds it now.
    pub joints: &'a [JointLimit],
}

/// Which limit holds a revolute joint at a sample (SPEC.md §5).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub enum JointLimit {
    /// Neither a stop nor a speed limit holds it.
    #[default]
    Free,
    /// Held at its upper angle limit by the stop.
    UpperStop,
    /// Held at its lower angle limit by the stop.
    LowerStop,
    /// Held at its speed limit (positive or negative) by the motor.
    Speed { positive: bool },
}

/// A contact tip as a controller sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactState {
    /// Point index in the model.
    pub point: usize,
    /// `"open"`, `"pivot"`, `"slide"` or `"anchored"` (a sliding anchor is
    /// reported as anchored; `"unloaded"` is accepted for controllers
    /// driven by hand).
    pub mode: &'static str,
    /// Ground force on the robot at the tip [Fx, Fy], N.
    pub force: [f64; 2],
    /// Where a pivot or a deformable spring is anchored.
    pub anchor: Option<[f64; 2]>,
}

/// One command: per revolute joint, in joint order.
#[derive(Clone, Debug, PartialEq)]
pub struct Command {
    /// q̇_d, rad/s.
    pub velocity: Vec<f64>,
    /// τ_ff, N·m (zero unless the controller computes inverse dynamics).
    pub feedforward: Vec<f64>,
    /// q_d at the instant the command takes effect, per joint, rad. `None`:
    /// the servo's reference goes on from where it was (the integral of the
    /// commands, SPEC.md §6); `Some`: the reference restarts there.
    pub reference: Option<Vec<f64>>,
}

impl Command {
    pub fn zero(joints: usize) -> Self {
        Command {
            velocity: vec![0.0; joints],
            feedforward: vec![0.0; joints],
            reference: None,
        }
    }
}

/// What a controller reports about its last update, for the time series.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ControllerStatus {
    /// The current phase (or the controller's name).
    pub phase: String,
    /// Goals met in the last update, in priority order.
    pub active: Vec<String>,
    /// Goals dropped by the clamping rule (paper Eq. 12) in the last update.
    pub dropped: Vec<String>,
    /// Joints whose command was clamped in the last update.
    pub clamped: Vec<String>,
    /// Largest |residual| of a goal in the system in the last update.
    pub max_residual: f64,
}

/// Why a controller could not command: its own typed error (e.g. a
/// `SemiFlatError`), shared so that the simulator's error stays `Clone`.
/// Two are equal when they say the same.
#[derive(Clone, Debug)]
pub struct ControllerError(std::sync::Arc<dyn std::error::Error + Send + Sync>);

impl ControllerError {
    pub fn new(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        ControllerError(std::sync::Arc::new(error))
    }
}

impl std::fmt::Display for ControllerError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for ControllerError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

impl PartialEq for ControllerError {
    fn eq(&self, other: &Self) -> bool {
        self.to_string() == other.to_string()
    }
}

pub trait Controller: Send {
    /// Name used in outputs.
    fn name(&self) -> String;
    /// Whether the servos are powered. Unpowered joints get no torque.
    fn powered(&self) -> bool {
        true
    }
    /// The command for the state sampled at `observation.t`.
    fn command(&mut self, observation: &Observation) -> Result<Command, ControllerError>;
    /// Whether every command is the first one, whatever the observation
    /// (`HoldPosture`, `Passive`): the simulator then takes the first
    /// update only, whose command stays in effect, instead of a hard stop
    /// of the steps at every control period that would change nothing.
    fn constant(&self) -> bool {
        false
    }
    /// About the last update; the simple controllers have only a name.
    fn status(&self) -> ControllerStatus {
        ControllerStatus {
            phase: self.name(),
            ..ControllerStatus::default()
        }
    }
}

/// Zero velocity command: the servos hold the initial posture.
#[derive(Clone, Debug)]
pub struct HoldPosture {
    pub joints: usize,
}

impl Controller for HoldPosture {
    fn name(&self) -> String {
        "hold".into()
    }
    fn command(&mut self, _: &Observation) -> Result<Command, ControllerError> {
        Ok(Command::zero(self.joints))
    }
    fn constant(&self) -> bool {
        true
    }
}

/// Motors off: passive joints (the servo applies no torque).
#[derive(Clone, Debug)]
pub struct Passive {
    pub joints: usize,
}

impl Controller for Passive {
    fn name(&self) -> String {
        "passive".into()
    }
    fn powered(&self) -> bool {
        false
    }
    fn command(&mut self, _: &Observation) -> Result<Command, ControllerError> {
        Ok(Command::zero(self.joints))
    }
    fn constant(&self) -> bool {
        true
    }
}

/// Replays a table of velocity commands: at a control update at time t the
/// command is the last row whose time is ≤ t (zero before the first row).
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayTable {
    /// Increasing times, s.
    pub times: Vec<f64>,
    /// One command per time.
    pub velocities: Vec<Vec<f64>>,
    pub joints: usize,
}

impl ReplayTable {
    /// Parses CSV text: a header `t,<joint>,…` naming every joint once (in
    /// any order), then rows of numbers with increasing t. Errors name the
    /// line.
    pub fn parse_csv(text: &str, joint_names: &[&str]) -> Result<Self, String> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (_, header) = lines
            .next()
            .ok_or("empty command table; expected a header `t,<joint>,…`")?;
        let columns: Vec<&str> = header.split(',').map(str::trim).collect();
        if columns.first() != Some(&"t") {
            return Err(format!(
                "line 1: the first column must be `t`, found `{}`",
                columns[0]
            ));
        }
        let mut order = Vec::with_capacity(joint_names.len());
        for name in joint_names {
            let i = columns
                .iter()
                .position(|c| c == name)
                .ok_or_else(|| format!("the header has no column for joint `{name}`"))?;
            order.push(i);
        }
        if let Some(extra) = columns[1..].iter().find(|c| !joint_names.contains(c)) {
            return Err(format!(
                "unknown column `{extra}`; expected `t` and the joints {}",
                joint_names.join(", ")
            ));
        }
        let mut table = ReplayTable {
            times: Vec::new(),
            velocities: Vec::new(),
            joints: joint_names.len(),
        };
        for (i, line) in lines {
            let values: Result<Vec<f64>, _> =
                line.split(',').map(|v| v.trim().parse::<f64>()).collect();
            let values = values.map_err(|e| format!("line {}: {e}", i + 1))?;
            if values.len() != columns.len() {
                return Err(format!(
                    "line {}: {} values; expected {}",
                    i + 1,
                    values.len(),
                    columns.len()
                ));
            }
            if let Some(v) = values.iter().find(|v| !v.is_finite()) {
                return Err(format!("line {}: {v} is not a finite number", i + 1));
            }
            if table.times.last().is_some_and(|&t| values[0] <= t) {
                return Err(format!("line {}: times must increase", i + 1));
            }
            table.times.push(values[0]);
            table
                .velocities
                .push(order.iter().map(|&c| values[c]).collect());
        }
        if table.times.is_empty() {
            return Err("the command table has a header but no rows".into());
        }
        Ok(table)
    }
}

impl Controller for ReplayTable {
    fn name(&self) -> String {
        "replay".into()
    }
    fn command(&mut self, observation: &Observation) -> Result<Command, ControllerError> {
        let row = self.times.partition_point(|&t| t <= observation.t + 1e-12);
        Ok(match row {
            0 => Command::zero(self.joints),
            r => Command {
                velocity: self.velocities[r - 1].clone(),
                feedforward: vec![0.0; self.joints],
                reference: None,
            },
        })
    }
}
