//! What a simulation is told (`SimConfig`: the scenario's numerical
//! choices) and how it can fail (`SimError`).

use crate::dynamics::constrained::SolveError;
use crate::sim::flow::{MAX_TIPS, Stabilization};
use crate::sim::integrator::Method;
use crate::sim::outcome::OutcomeSpec;

/// How motor speed limits act (SPEC.md §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpeedLimit {
    /// A switching constraint q̈_j = 0 at the limit, and commands clamped.
    Constraint,
    /// Only the servo's commands are clamped.
    ServoOnly,
    /// The motor's torque–speed envelope (ours): no constraint row; the
    /// torque available in the direction of motion falls linearly from
    /// T_lim at rest to 0 at u_lim ([`Servo::envelope`](crate::sim::servo::Servo::envelope)), commands clamped.
    Envelope,
    /// No speed limit at all.
    Off,
}

/// How the adaptive methods weigh a step's error estimate on the speeds
/// (scenario `integrator.error_norm`; under both the coordinates q are held
/// to `tolerance · (1 + |q_k|)` unweighted). Each has its own default
/// tolerance ([`ErrorNorm::default_tolerance`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ErrorNorm {
    /// Every speed's error within `tolerance · (1 + |q̇_k|)` (m/s, rad/s
    /// alike).
    Uniform,
    /// Speed k taken as `w_k q̇_k` with `w_k = √(M̄_kk / m)` at the run's
    /// start, m the mobile mass (ours): its error `w_k e_k` within
    /// `tolerance · (1 + w_k |q̇_k|)`. `w_k q̇_k` is the speed (m/s) at
    /// which the whole mass would carry the kinetic energy of q̇_k alone
    /// with the other joints locked (M̄'s diagonal, not the full quadratic
    /// form); a floating base's translations keep weight 1. A light
    /// shank's fast servo mode is then held to the accuracy its energy
    /// needs, not to that of the body's translation; the positions are not
    /// weighted. The default (README, *Integrator and step study*): at its
    /// tolerance of 1e-8 the shipped drops and landings take 1.9–2.2×
    /// fewer steps than `Uniform` at 1e-7, with every event of them within
    /// 1e-6 s of the reference.
    Inertia,
}

impl ErrorNorm {
    /// The adaptive methods' tolerance when the scenario gives none: 1e-7
    /// under `Uniform`, 1e-8 under `Inertia` (its weights loosen the light
    /// joints' speeds ~100×; at 1e-7 a stop's release on the shipped drops
    /// moved by 1.1–1.4e-6 s, at 1e-8 by at most 3.1e-7 s; README,
    /// *Integrator and step study*).
    pub fn default_tolerance(self) -> f64 {
        match self {
            ErrorNorm::Uniform => 1e-7,
            ErrorNorm::Inertia => 1e-8,
        }
    }
}

/// The numbers of a run that are not in the model.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Simulated time, s.
    pub duration: f64,
    /// How the flow is integrated between events ([`Method`]).
    pub method: Method,
    /// Largest step, s (RK4: the step it starts with and returns to).
    pub step: f64,
    /// Local error tolerance of the adaptive methods: each step's embedded
    /// error estimate must stay within `tolerance · (1 + |y|)` on every
    /// coordinate and speed (m, rad, m/s, rad/s), the speeds weighed by
    /// `error_norm`. Unused by RK4.
    pub tolerance: f64,
    /// How the speeds' error estimates are weighed ([`ErrorNorm`]).
    pub error_norm: ErrorNorm,
    /// The energy balance's tolerance, relative to the run's energy scale
    /// E_ref = max(|E₀|, m g · 0.01 m): each step's share of it is
    /// `energy_tolerance · E_ref · h / duration`; a step that misses its
    /// share is halved and taken again, and a run whose final residual
    /// misses the whole tolerance fails (never a silently wrong success).
    pub energy_tolerance: f64,
    /// Width of the bracket an event is located in, s (default 1e-12: the
    /// adaptive methods locate on the dense output, a few more secant
    /// trials per event; with 1e-9 the bracket's bias, amplified by the
    /// ill-conditioned events after it, was the largest event-time error
    /// of the shipped drops: README, *Integrator and step study*).
    pub event_tolerance: f64,
    /// Time between output samples, s (events add samples).
    pub output_interval: f64,
    /// Time between control updates, s.
    pub control_period: f64,
    /// Control delay h, s.
    pub control_delay: f64,
    pub joint_stops: bool,
    /// A joint resting at its stop that a neighbour's impact would move
    /// off it slower than this stays (rad/s; ends Zeno sequences between
    /// stops, as the surface's bounce threshold does between contacts).
    pub stop_resting_speed: f64,
    pub speed_limit: SpeedLimit,
    /// Locate the instants a servo enters or leaves torque saturation.
    pub locate_saturation: bool,
    /// The adaptive methods take the deformable ground's spring-damper,
    /// linearised at each step's start, into their implicit part with the
    /// servos' PD ([`crate::sim::integrator::GroundSplit`]); else it is
    /// explicit.
    pub implicit_ground: bool,
    pub stabilization: Stabilization,
    /// Point indices of the tips that may touch the ground.
    pub tips: Vec<usize>,
    /// What counts as landed (feet, settle thresholds).
    pub outcome: OutcomeSpec,
    /// End the run once it has been landed for this long, s: calm by
    /// `outcome`'s thresholds, on every foot and upright at every output
    /// sample (and event) of that stretch; the run ends at the first step
    /// end after it, and its outcome is that end's (`landed`, unless
    /// something moved within that step). What a full run would do later
    /// is not known: a cat at rest that would crash or tip over after the
    /// window counts as landed. `None`: the run goes on to `duration`.
    pub stop_when_settled: Option<f64>,
    /// Stop after this many events.
    pub max_events: usize,
    /// Stop when more than `chatter_events` events fall within `chatter_window` s.
    pub chatter_events: usize,
    pub chatter_window: f64,
}

impl Default for SimConfig {
    /// The scenario file's defaults (README, *Scenario format*), one
    /// simulated second, no contact tips.
    fn default() -> Self {
        SimConfig {
            duration: 1.0,
            method: Method::Ark436,
            step: Method::Ark436.default_step(),
            tolerance: ErrorNorm::Inertia.default_tolerance(),
            error_norm: ErrorNorm::Inertia,
            energy_tolerance: 1e-6,
            event_tolerance: 1e-12,
            output_interval: 1e-3,
            control_period: 0.01,
            control_delay: 0.01,
            joint_stops: true,
            stop_resting_speed: 0.05,
            speed_limit: SpeedLimit::Constraint,
            locate_saturation: true,
            implicit_ground: true,
            stabilization: Stabilization {
                velocity_gain: 20.0,
                position_gain: 100.0,
            },
            tips: Vec::new(),
            outcome: OutcomeSpec {
                feet: Vec::new(),
                speed: 0.05,
                acceleration: 0.1,
                upright_angle: std::f64::consts::FRAC_PI_2,
            },
            stop_when_settled: None,
            max_events: 100_000,
            chatter_events: 200,
            chatter_window: 1e-3,
        }
    }
}

/// Why a run stopped before its end.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("at t = {t:.6} s: {source}")]
    Solve { t: f64, source: SolveError },
    #[error("at t = {t:.6} s: the state is not finite ({what})")]
    NonFinite { t: f64, what: String },
    #[error(
        "crash at t = {t:.6} s: protected point `{point}` reached the ground at {speed:.3} m/s"
    )]
    Crash { t: f64, point: String, speed: f64 },
    #[error("at t = {t:.6} s: the impact problem has no consistent solution: {message}")]
    ImpactInconsistent { t: f64, message: String },
    #[error("at t = 0: `{point}` starts {depth:.3e} m below the ground")]
    InitialPenetration { point: String, depth: f64 },
    #[error(
        "chattering at t = {t:.6} s: {events} events within {window} s (limit `chatter_events`)"
    )]
    Chatter { t: f64, events: usize, window: f64 },
    #[error("stopped at t = {t:.6} s after {0} events (limit `max_events`)", .events)]
    TooManyEvents { t: f64, events: usize },
    #[error(
        "at t = {t:.6} s: no consistent contact and limit set after {rounds} rounds (rows {rows}; relative violation {violation:.3e})"
    )]
    ActiveSet {
        t: f64,
        rounds: usize,
        rows: String,
        violation: f64,
    },
    #[error("at t = {t:.6} s: the controller failed: {source}")]
    Controller {
        t: f64,
        #[source]
        source: crate::control::controller::ControllerError,
    },
    #[error("model `{0}` can only be simulated as generated code (rebuild with it in models/)")]
    Unsupported(String),
    #[error("writing output: {0}")]
    Output(String),
    #[error("{0} contact tips; at most {max} are supported", max = MAX_TIPS)]
    TooManyTips(usize),
    #[error(
        "at t = {t:.6} s: the energy balance residual {residual:.3e} J exceeds the tolerance {limit:.3e} J (`integrator.energy_tolerance`); {advice}"
    )]
    Accuracy {
        t: f64,
        residual: f64,
        limit: f64,
        advice: &'static str,
    },
    #[error(
        "at t = {t:.6} s: the local error estimate is {estimate:.3e} times `integrator.tolerance` at the shortest step ({step:.1e} s): the flow is not smooth there (a switch no event locates); check the model and scenario, or raise `integrator.tolerance`"
    )]
    LocalError { t: f64, estimate: f64, step: f64 },
}
