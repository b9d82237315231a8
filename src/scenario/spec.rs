//! The scenario file's types as written (serde, unknown fields denied),
//! with their defaults; every choice the paper leaves open is one of these
//! fields (README, "Scenario files").

use std::collections::BTreeMap;

use catland_codegen::model::Angle;
use catland_runtime::contact::Friction;
use catland_runtime::control::semiflat::{PhaseSpec, SemiFlatConfig};
use catland_runtime::plan::prelanding::PreLandingSpec;
use catland_runtime::sim::simulate::{ErrorNorm, Method, SimConfig};
use serde::Deserialize;

/// The scenario file as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename = "Scenario", deny_unknown_fields)]
pub struct ScenarioSpec {
    /// A model compiled into the binary (`models/NAME.ron`).
    pub model: String,
    pub initial: InitialSpec,
    pub ground: GroundSpec,
    /// Tips that may touch the ground; default: every `Tip` point.
    #[serde(default)]
    pub contacts: Option<Vec<String>>,
    pub controller: ControllerSpec,
    #[serde(default)]
    pub motors: MotorSpec,
    /// Simulated time, s.
    pub duration: f64,
    #[serde(default)]
    pub control: ControlSpec,
    #[serde(default)]
    pub integrator: IntegratorSpec,
    #[serde(default)]
    pub stabilization: StabilizationSpec,
    #[serde(default)]
    pub output: OutputSpec,
    #[serde(default)]
    pub limits: LimitSpec,
    #[serde(default)]
    pub outcome: OutcomeFields,
    /// Ours: fall heights, m, highest first. When the run does not land
    /// from its own height, `land` runs it again from each of these in
    /// turn and shows the highest that lands beside it (a fall no posture
    /// of this robot survives on this ground, e.g. 5 m on the paper's
    /// springs).
    #[serde(default)]
    pub highest_landing: Vec<f64>,
}

/// What counts as a landing (SPEC.md §7; ours but the paper's thresholds).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutcomeFields {
    /// Tips that must all be on the ground; default every contact tip.
    #[serde(default)]
    pub feet: Option<Vec<String>>,
    /// COM speed below which the robot is at rest, m/s (paper 0.05).
    #[serde(default = "default_settle_speed")]
    pub settle_speed: f64,
    /// COM acceleration below which it is at rest, m/s² (paper 0.1).
    #[serde(default = "default_settle_acceleration")]
    pub settle_acceleration: f64,
    /// Largest |root angle| of an upright robot.
    #[serde(default = "default_upright")]
    pub upright: Angle,
}

fn default_settle_speed() -> f64 {
    0.05
}
fn default_settle_acceleration() -> f64 {
    0.1
}
fn default_upright() -> Angle {
    Angle::Deg(90.0)
}

impl Default for OutcomeFields {
    fn default() -> Self {
        OutcomeFields {
            feet: None,
            settle_speed: default_settle_speed(),
            settle_acceleration: default_settle_acceleration(),
            upright: default_upright(),
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum InitialSpec {
    /// Released at rest (or with a COM velocity) with the lowest tip or
    /// protected point `clearance` above the ground (floating base only).
    Drop {
        clearance: f64,
        /// Every joint's angle.
        posture: BTreeMap<String, Angle>,
        /// The root body's absolute angle θ.
        #[serde(default = "zero_angle")]
        inclination: Angle,
        /// x of the root's reference point, m.
        #[serde(default)]
        x: f64,
        /// Initial velocity of every point (no rotation), m/s.
        #[serde(default)]
        velocity: (f64, f64),
    },
    /// q and q̇ in the model's coordinate order.
    State { q: Vec<f64>, qd: Vec<f64> },
    /// The paper's pre-landing phase (paper Eq. 7): the front-body
    /// inclination and pre-impact joint speeds optimised for a fall from
    /// `height`; the run starts at the contact instant with q̇⁻.
    PreLanding(Box<PreLandingSpec>),
}

fn zero_angle() -> Angle {
    Angle::Rad(0.0)
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum GroundSpec {
    /// No ground: nothing touches, nothing crashes.
    None,
    Rigid {
        #[serde(default)]
        level: f64,
        /// Normal restitution e_n (paper: 0.05).
        restitution: f64,
        /// Tangential restitution e_t; default e_n (E = e·I on the contacts
        /// alone never gains energy; an impact that also stops a joint, a
        /// plastic row, can at e near 1: [`RigidGround`]'s doc).
        ///
        /// [`RigidGround`]: catland_runtime::contact::rigid::RigidGround
        #[serde(default)]
        tangential_restitution: Option<f64>,
        /// Arrival speed below which an impact is plastic, m/s.
        bounce_threshold: f64,
        /// `Coulomb(μ)` or `NoSlip` (the paper's pivot); default Coulomb(0.8).
        #[serde(default = "default_friction")]
        friction: Friction,
        /// Normal force of a sliding contact, body weights, beyond which it
        /// is jammed and gets a tangential impact (ours; default 50).
        #[serde(default = "default_jam_force")]
        jam_force: f64,
    },
    Deformable {
        #[serde(default)]
        level: f64,
        /// Ks, N/m^ei.
        stiffness: f64,
        /// ei.
        exponent: f64,
        /// Cvs, N·s/m.
        damping: f64,
        /// di, m.
        damping_depth: f64,
        /// Caps the tangential force at μ·F_n: `Coulomb(μ)`, or `NoSlip`
        /// (the paper's anchor); default Coulomb(0.8).
        #[serde(default = "default_friction")]
        friction: Friction,
    },
}

/// μ = 0.8 (ours: rubber on a hard floor).
fn default_friction() -> Friction {
    Friction::Coulomb(0.8)
}

#[derive(Clone, Debug, Deserialize)]
pub enum ControllerSpec {
    /// Servos hold the initial posture (zero velocity command).
    Hold,
    /// Motors off.
    Passive,
    /// Velocity commands from a CSV file (`t,<joint>,…`), relative to the
    /// scenario file.
    Replay(String),
    /// The semi-flat controller (paper §2.3, Eqs. 6, 9, 11, 12): goal sets
    /// by phase, in priority order.
    SemiFlat {
        phases: Vec<PhaseSpec>,
        #[serde(default)]
        config: SemiFlatConfig,
    },
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorSpec {
    #[serde(default = "default_speed_limit")]
    pub speed_limit: SpeedLimitSpec,
    /// Angle limits as switching constraints.
    #[serde(default = "yes")]
    pub joint_stops: bool,
    /// rad/s: a joint at rest on its stop that another impact would move
    /// off slower than this stays there (no Zeno sequence between stops).
    #[serde(default = "default_stop_resting_speed")]
    pub stop_resting_speed: f64,
}

fn default_stop_resting_speed() -> f64 {
    0.05
}

impl Default for MotorSpec {
    fn default() -> Self {
        MotorSpec {
            speed_limit: SpeedLimitSpec::Constraint,
            joint_stops: true,
            stop_resting_speed: default_stop_resting_speed(),
        }
    }
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub enum SpeedLimitSpec {
    Constraint,
    ServoOnly,
    /// The motor's torque–speed envelope (no constraint row).
    Envelope,
    Off,
}

fn default_speed_limit() -> SpeedLimitSpec {
    SpeedLimitSpec::Constraint
}

fn yes() -> bool {
    true
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    /// Time between control updates, s; default: the model's control delay.
    #[serde(default)]
    pub period: Option<f64>,
    /// Control delay h, s; default: the model's.
    #[serde(default)]
    pub delay: Option<f64>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorSpec {
    /// `Ark436` (default), `Rk4`, `Ark324` or `ImexEuler` (README,
    /// *Integrator and step study*).
    #[serde(default = "default_method")]
    pub method: Method,
    /// Largest step, s; default: the method's (RK4 5e-5, the others 1e-2).
    #[serde(default)]
    pub step: Option<f64>,
    /// Local error tolerance of the adaptive methods (m, rad, m/s, rad/s,
    /// relative to 1 + |y|); default: the error norm's, 1e-8 under
    /// `Inertia`, 1e-7 under `Uniform` (`ErrorNorm::default_tolerance`).
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// How the speeds' error estimates are weighed: `Inertia` (default,
    /// ours) or `Uniform` (README, *Integrator and step study*).
    #[serde(default = "default_error_norm")]
    pub error_norm: ErrorNorm,
    /// Event location bracket, s.
    #[serde(default = "default_event_tolerance")]
    pub event_tolerance: f64,
    /// Locate torque-saturation switches as events.
    #[serde(default = "yes")]
    pub locate_saturation: bool,
    /// The adaptive methods: the deformable ground's spring-damper in the
    /// implicit part (ours).
    #[serde(default = "yes")]
    pub implicit_ground: bool,
    /// Energy balance tolerance relative to the run's energy scale.
    #[serde(default = "default_energy_tolerance")]
    pub energy_tolerance: f64,
}

fn default_method() -> Method {
    SimConfig::default().method
}

fn default_error_norm() -> ErrorNorm {
    SimConfig::default().error_norm
}

fn default_jam_force() -> f64 {
    50.0
}

fn default_energy_tolerance() -> f64 {
    1e-6
}

fn default_event_tolerance() -> f64 {
    SimConfig::default().event_tolerance
}

impl Default for IntegratorSpec {
    fn default() -> Self {
        IntegratorSpec {
            method: default_method(),
            step: None,
            tolerance: None,
            error_norm: default_error_norm(),
            energy_tolerance: default_energy_tolerance(),
            event_tolerance: default_event_tolerance(),
            locate_saturation: true,
            implicit_ground: true,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StabilizationSpec {
    /// Baumgarte kv, 1/s.
    #[serde(default = "default_kv")]
    pub velocity_gain: f64,
    /// Baumgarte kp, 1/s².
    #[serde(default = "default_kp")]
    pub position_gain: f64,
}

fn default_kv() -> f64 {
    20.0
}
fn default_kp() -> f64 {
    100.0
}

impl Default for StabilizationSpec {
    fn default() -> Self {
        StabilizationSpec {
            velocity_gain: default_kv(),
            position_gain: default_kp(),
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Time between CSV rows, s (events add rows).
    #[serde(default = "default_interval")]
    pub interval: f64,
}

fn default_interval() -> f64 {
    1e-3
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            interval: default_interval(),
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitSpec {
    #[serde(default = "default_max_events")]
    pub max_events: usize,
    #[serde(default = "default_chatter_events")]
    pub chatter_events: usize,
    /// s
    #[serde(default = "default_chatter_window")]
    pub chatter_window: f64,
}

fn default_max_events() -> usize {
    100_000
}
fn default_chatter_events() -> usize {
    200
}
fn default_chatter_window() -> f64 {
    1e-3
}

impl Default for LimitSpec {
    fn default() -> Self {
        LimitSpec {
            max_events: default_max_events(),
            chatter_events: default_chatter_events(),
            chatter_window: default_chatter_window(),
        }
    }
}
