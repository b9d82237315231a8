//! The `*Spec` types: a model file as written (serde + ron, unknown fields
//! denied).

use serde::Deserialize;

/// An angle in a model file: `Rad(1.2)` or `Deg(30.0)`; stored in radians.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub enum Angle {
    Rad(f64),
    Deg(f64),
}

impl Angle {
    pub fn radians(self) -> f64 {
        match self {
            Angle::Rad(r) => r,
            Angle::Deg(d) => d.to_radians(),
        }
    }
}

impl Default for Angle {
    fn default() -> Self {
        Angle::Rad(0.0)
    }
}

/// The root of the tree: a floating planar base (`q = [x, y, θ, …]`) or a
/// body welded to the world at a pose (`q = [q1, …]`).
#[derive(Clone, Debug, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum RootSpec {
    #[default]
    Floating,
    Fixed {
        x: f64,
        y: f64,
        #[serde(default)]
        angle: Angle,
    },
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LimitsSpec {
    pub lower: Angle,
    pub upper: Angle,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MotorSpec {
    /// Speed limit, rad/s (symmetric).
    pub max_speed: f64,
    /// Torque limit, N·m (symmetric).
    pub max_torque: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ServoSpec {
    /// Position gain Kp, N·m/rad.
    pub kp: f64,
    /// Velocity gain Kd, N·m·s/rad.
    pub kd: f64,
}

/// The joint that attaches a body to its parent.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum JointSpec {
    Revolute {
        /// Coordinate name of the relative angle.
        name: String,
        parent: String,
        /// Joint position in the parent's frame, m.
        at: (f64, f64),
        limits: LimitsSpec,
        motor: MotorSpec,
        servo: ServoSpec,
        /// Rotor inertia reflected to the joint (a geared servo's rotor
        /// times the gear ratio squared), kg·m², ≥ 0. Default 0 (the
        /// paper). Added to M̄'s diagonal on the joint's coordinate
        /// (SPEC.md §5; MuJoCo's `armature`, Pinocchio's `model.armature`).
        #[serde(default)]
        armature: f64,
    },
    Fixed {
        parent: String,
        at: (f64, f64),
        /// Angle of the child frame relative to the parent frame.
        #[serde(default)]
        angle: Angle,
    },
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    pub name: String,
    /// kg
    pub mass: f64,
    /// Planar inertia about the centre of mass, kg·m².
    pub inertia: f64,
    /// Centre of mass in the body's frame, m.
    pub com: (f64, f64),
    /// Absent for the root body.
    #[serde(default)]
    pub joint: Option<JointSpec>,
    /// Link axis in the body's frame (non-zero; normalised on load), used to
    /// split in-joint impulses into parallel and perpendicular components.
    /// Default (1, 0).
    #[serde(default)]
    pub axis: Option<(f64, f64)>,
}

/// What a named point is for.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
pub enum PointRole {
    /// A leg tip: may touch the ground.
    Tip,
    /// Must never go below the ground (a crash if it does).
    Protected,
    /// Only reported.
    Marker,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    pub name: String,
    pub body: String,
    /// Position in the body's frame, m.
    pub at: (f64, f64),
    pub role: PointRole,
}

/// A model file as written.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, rename = "Model")]
pub struct ModelSpec {
    pub name: String,
    /// Gravity along −y, m/s².
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    #[serde(default)]
    pub root: RootSpec,
    pub bodies: Vec<BodySpec>,
    #[serde(default)]
    pub points: Vec<PointSpec>,
    /// Control delay h, s (> 0). Default 0.01 (the paper's value).
    #[serde(default = "default_control_delay")]
    pub control_delay: f64,
}

fn default_gravity() -> f64 {
    9.81
}

/// The paper's control delay h, s (§2.4: Dynamixel RX-64).
pub const DEFAULT_CONTROL_DELAY: f64 = 0.01;

fn default_control_delay() -> f64 {
    DEFAULT_CONTROL_DELAY
}

/// A body's link axis when the file gives none.
pub const DEFAULT_AXIS: [f64; 2] = [1.0, 0.0];
