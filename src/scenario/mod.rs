//! Scenario files (`scenarios/*.ron`): what to simulate, on which ground,
//! with which controller, and every numerical choice of the run.
//!
//! Errors name the file, the line:column, the field and what was expected,
//! as for model files.

pub mod output;
pub mod run;

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use catland_codegen::model::Angle;
use catland_codegen::span::{Position, SpanTree, Step, path_string};
use catland_runtime::ModelInfo;
use catland_runtime::contact::{DeformableGround, Friction, RigidGround, Surface};
use catland_runtime::control::controller::{Controller, HoldPosture, Passive, ReplayTable};
use catland_runtime::control::semiflat::{PhaseSpec, PlannedGround, Records, SemiFlatConfig};
use catland_runtime::model::PointRole;
use catland_runtime::plan::prelanding::{PreLandingResult, PreLandingSpec};
use catland_runtime::sim::flow::Stabilization;
use catland_runtime::sim::outcome::OutcomeSpec;
use catland_runtime::sim::record::{Observer, Summary};
use catland_runtime::sim::simulate::{Method, SimConfig, SimError, SpeedLimit};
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
        /// Tangential restitution e_t; default e_n (E = e·I never gains energy).
        #[serde(default)]
        tangential_restitution: Option<f64>,
        /// Arrival speed below which an impact is plastic, m/s.
        bounce_threshold: f64,
        /// `Coulomb(μ)` or `NoSlip` (the paper's pivot); default Coulomb(0.8).
        #[serde(default = "default_friction")]
        friction: Friction,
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
    /// `Rk4` (default), `Ark436`, `Ark324` or `ImexEuler` (README,
    /// *Integrator and step study*).
    #[serde(default = "default_method")]
    pub method: Method,
    /// Largest step, s; default: the method's (RK4 5e-5, the others 1e-2).
    #[serde(default)]
    pub step: Option<f64>,
    /// Local error tolerance of the adaptive methods (m, rad, m/s, rad/s,
    /// relative to 1 + |y|).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Event location bracket, s.
    #[serde(default = "default_event_tolerance")]
    pub event_tolerance: f64,
    /// Locate torque-saturation switches as events.
    #[serde(default = "yes")]
    pub locate_saturation: bool,
    /// Energy balance tolerance relative to the run's energy scale.
    #[serde(default = "default_energy_tolerance")]
    pub energy_tolerance: f64,
}

fn default_method() -> Method {
    SimConfig::default().method
}

fn default_tolerance() -> f64 {
    SimConfig::default().tolerance
}

fn default_energy_tolerance() -> f64 {
    1e-6
}

fn default_event_tolerance() -> f64 {
    1e-9
}

impl Default for IntegratorSpec {
    fn default() -> Self {
        IntegratorSpec {
            method: default_method(),
            step: None,
            tolerance: default_tolerance(),
            energy_tolerance: default_energy_tolerance(),
            event_tolerance: default_event_tolerance(),
            locate_saturation: true,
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

/// A scenario-file error, with where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioError {
    pub file: String,
    pub position: Option<Position>,
    pub field: String,
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(p) = self.position {
            write!(f, ":{}:{}", p.line, p.column)?;
        }
        if self.field.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": `{}`: {}", self.field, self.message)
        }
    }
}

impl std::error::Error for ScenarioError {}

/// A validated scenario, ready to run on its model.
pub struct Scenario {
    pub name: String,
    pub spec: ScenarioSpec,
    /// The generated model it runs on.
    pub model: Box<dyn catland_runtime::DynModel>,
    pub q0: Vec<f64>,
    pub qd0: Vec<f64>,
    pub config: SimConfig,
    pub surface: Option<Box<dyn Surface>>,
    pub controller: Box<dyn Controller>,
    /// The semi-flat controller's per-update records, when it is one.
    pub records: Option<Records>,
    /// The pre-landing optimisation, when the initial state comes from it.
    pub prelanding: Option<PreLandingResult>,
    /// The directory relative file names (command tables) are read from.
    pub base: PathBuf,
}

type Fail = (Vec<Step>, String);

fn field(name: &'static str) -> Vec<Step> {
    vec![Step::Field(name)]
}

fn at(path: &[Step], more: &[Step]) -> Vec<Step> {
    path.iter().chain(more).cloned().collect()
}

fn finite(path: Vec<Step>, v: f64) -> Result<f64, Fail> {
    if v.is_finite() && v.abs() <= 1e12 {
        Ok(v)
    } else {
        Err((
            path,
            format!("expected a finite number of magnitude ≤ 1e12, found {v}"),
        ))
    }
}

fn positive(path: Vec<Step>, v: f64) -> Result<f64, Fail> {
    let v = finite(path.clone(), v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err((path, format!("expected a positive number, found {v}")))
    }
}

fn non_negative(path: Vec<Step>, v: f64) -> Result<f64, Fail> {
    let v = finite(path.clone(), v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err((path, format!("expected a number ≥ 0, found {v}")))
    }
}

fn fraction(path: Vec<Step>, v: f64) -> Result<f64, Fail> {
    let v = finite(path.clone(), v)?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err((
            path,
            format!("expected a restitution coefficient in [0, 1], found {v}"),
        ))
    }
}

impl Scenario {
    /// Simulates the scenario from its initial state, reporting to `observer`.
    pub fn run(&mut self, observer: &mut dyn Observer) -> (Summary, Option<SimError>) {
        self.model.simulate(
            &self.q0,
            &self.qd0,
            &self.config,
            self.surface.as_deref(),
            self.controller.as_mut(),
            observer,
        )
    }

    /// The names of the contact tips, in sample order.
    pub fn tip_names(&self) -> Vec<&'static str> {
        let info = self.model.info();
        self.config
            .tips
            .iter()
            .map(|&p| info.points[p].name)
            .collect()
    }

    /// Reads, parses and validates a scenario file against the compiled models.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            file: file.clone(),
            position: None,
            field: String::new(),
            message: format!("cannot read the file: {e}"),
        })?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Scenario::parse(&text, &file, &name, &base)
    }

    /// Validates an already parsed spec (a sweep changes one field of a
    /// loaded scenario and builds it again); errors carry the field path.
    pub fn from_spec(
        spec: ScenarioSpec,
        name: &str,
        base: &Path,
    ) -> Result<Scenario, (String, String)> {
        validate(spec, name, base).map_err(|(path, message)| (path_string(&path), message))
    }

    /// Parses scenario text; `file` names it in errors and `base` is the
    /// directory relative file names (command tables) are read from.
    pub fn parse(
        text: &str,
        file: &str,
        name: &str,
        base: &Path,
    ) -> Result<Scenario, ScenarioError> {
        let options = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        let spec: ScenarioSpec = options.from_str(text).map_err(|e| {
            let position = Position {
                line: e.span.start.line,
                column: e.span.start.col,
            };
            ScenarioError {
                file: file.to_string(),
                position: Some(position),
                field: SpanTree::scan(text).path_at(position),
                message: e.code.to_string(),
            }
        })?;
        validate(spec, name, base).map_err(|(path, message)| ScenarioError {
            file: file.to_string(),
            position: SpanTree::scan(text).locate(&path),
            field: path_string(&path),
            message,
        })
    }
}

fn validate(spec: ScenarioSpec, name: &str, base: &Path) -> Result<Scenario, Fail> {
    let model = crate::generated_model(&spec.model).ok_or_else(|| {
        (
            field("model"),
            format!(
                "unknown model `{}`; compiled models: {}",
                spec.model,
                crate::models::MODEL_NAMES.join(", ")
            ),
        )
    })?;
    let info = model.info();
    let duration = positive(field("duration"), spec.duration)?;
    for (i, &h) in spec.highest_landing.iter().enumerate() {
        let path = at(&field("highest_landing"), &[Step::Index(i)]);
        positive(path.clone(), h)?;
        if i > 0 && h >= spec.highest_landing[i - 1] {
            return Err((
                path,
                format!(
                    "expected the heights highest first, found {h} after {}",
                    spec.highest_landing[i - 1]
                ),
            ));
        }
    }
    let tips = contact_tips(&spec, info)?;
    let surface = ground(&spec.ground)?;
    let config = sim_config(&spec, info, duration, tips)?;
    let prelanding = match &spec.initial {
        InitialSpec::PreLanding(p) => Some(
            model
                .prelanding(p, surface.as_deref(), &config)
                .map_err(|e| (field("initial"), e.to_string()))?,
        ),
        _ => None,
    };
    let (q0, qd0) = match &prelanding {
        Some(r) => (r.optimum.q.clone(), r.optimum.qd_minus.clone()),
        None => initial_state(&spec.initial, info, model.as_ref(), surface.as_deref())?,
    };
    let (controller, records) = match &spec.controller {
        ControllerSpec::SemiFlat { phases, config } => {
            config.check().map_err(|(fields, message)| {
                let mut path = vec![Step::Field("controller"), Step::Field("config")];
                path.extend(fields.into_iter().map(Step::Field));
                (path, message)
            })?;
            let ground = match spec.ground {
                GroundSpec::Deformable {
                    level,
                    stiffness,
                    exponent,
                    damping,
                    damping_depth,
                    friction,
                } => PlannedGround::Deformable(DeformableGround {
                    level,
                    stiffness,
                    exponent,
                    damping,
                    damping_depth,
                    friction,
                }),
                GroundSpec::Rigid { level, .. } => PlannedGround::Rigid { level },
                GroundSpec::None => PlannedGround::Rigid { level: -1e9 },
            };
            let (c, r) = model
                .semiflat_controller(phases, ground, *config)
                .map_err(|e| (field("controller"), e.to_string()))?;
            (c, Some(r))
        }
        other => (controller(other, info, base)?, None),
    };
    Ok(Scenario {
        name: name.to_string(),
        model,
        q0,
        qd0,
        config,
        surface,
        controller,
        records,
        prelanding,
        spec,
        base: base.to_path_buf(),
    })
}

fn contact_tips(spec: &ScenarioSpec, info: &ModelInfo) -> Result<Vec<usize>, Fail> {
    let Some(names) = &spec.contacts else {
        return Ok((0..info.points.len())
            .filter(|&i| info.points[i].role == PointRole::Tip)
            .collect());
    };
    let mut tips = Vec::new();
    for (k, name) in names.iter().enumerate() {
        let path = vec![Step::Field("contacts"), Step::Index(k)];
        let i = info.point_index(name).ok_or_else(|| {
            let tips: Vec<_> = info
                .points
                .iter()
                .filter(|p| p.role == PointRole::Tip)
                .map(|p| p.name)
                .collect();
            (
                path.clone(),
                format!(
                    "unknown point `{name}`; the model's tips: {}",
                    tips.join(", ")
                ),
            )
        })?;
        if info.points[i].role != PointRole::Tip {
            return Err((
                path,
                format!("`{name}` is not a tip (role Tip) of the model"),
            ));
        }
        if tips.contains(&i) {
            return Err((path, format!("`{name}` is listed twice")));
        }
        tips.push(i);
    }
    Ok(tips)
}

fn ground(spec: &GroundSpec) -> Result<Option<Box<dyn Surface>>, Fail> {
    let g = |f: &'static str| vec![Step::Field("ground"), Step::Field(f)];
    Ok(match *spec {
        GroundSpec::None => None,
        GroundSpec::Rigid {
            level,
            restitution,
            tangential_restitution,
            bounce_threshold,
            friction,
        } => {
            let normal = fraction(g("restitution"), restitution)?;
            let tangential = match tangential_restitution {
                Some(e) => fraction(g("tangential_restitution"), e)?,
                None => normal,
            };
            Some(Box::new(RigidGround {
                level: finite(g("level"), level)?,
                normal_restitution: normal,
                tangential_restitution: tangential,
                bounce_threshold: non_negative(g("bounce_threshold"), bounce_threshold)?,
                friction: friction_of(g("friction"), friction)?,
            }))
        }
        GroundSpec::Deformable {
            level,
            stiffness,
            exponent,
            damping,
            damping_depth,
            friction,
        } => Some(Box::new(DeformableGround {
            level: finite(g("level"), level)?,
            stiffness: positive(g("stiffness"), stiffness)?,
            exponent: positive(g("exponent"), exponent)?,
            damping: non_negative(g("damping"), damping)?,
            damping_depth: positive(g("damping_depth"), damping_depth)?,
            friction: friction_of(g("friction"), friction)?,
        })),
    })
}

/// The feet (by name, among the contact tips) and thresholds of a landing.
fn outcome_spec(o: &OutcomeFields, info: &ModelInfo, tips: &[usize]) -> Result<OutcomeSpec, Fail> {
    let sub = |f: &'static str| vec![Step::Field("outcome"), Step::Field(f)];
    let feet = match &o.feet {
        None => (0..tips.len()).collect(),
        Some(names) => names
            .iter()
            .enumerate()
            .map(|(k, name)| {
                tips.iter()
                    .position(|&p| info.points[p].name == name)
                    .ok_or_else(|| {
                        let known: Vec<&str> = tips.iter().map(|&p| info.points[p].name).collect();
                        (
                            vec![Step::Field("outcome"), Step::Field("feet"), Step::Index(k)],
                            format!(
                                "`{name}` is not a contact tip of this scenario; expected one of {}",
                                known.join(", ")
                            ),
                        )
                    })
            })
            .collect::<Result<_, _>>()?,
    };
    Ok(OutcomeSpec {
        feet,
        speed: positive(sub("settle_speed"), o.settle_speed)?,
        acceleration: positive(sub("settle_acceleration"), o.settle_acceleration)?,
        upright_angle: positive(sub("upright"), o.upright.radians())?,
    })
}

/// A friction coefficient must be finite and ≥ 0.
fn friction_of(path: Vec<Step>, friction: Friction) -> Result<Friction, Fail> {
    match friction {
        Friction::Coulomb(mu) => Ok(Friction::Coulomb(non_negative(path, mu)?)),
        Friction::NoSlip => Ok(Friction::NoSlip),
    }
}

fn initial_state(
    spec: &InitialSpec,
    info: &ModelInfo,
    model: &dyn catland_runtime::DynModel,
    surface: Option<&dyn Surface>,
) -> Result<(Vec<f64>, Vec<f64>), Fail> {
    let dof = info.dof();
    let path = field("initial");
    let (q, qd) = match spec {
        InitialSpec::State { q, qd } => {
            for (name, v) in [("q", q), ("qd", qd)] {
                if v.len() != dof {
                    return Err((
                        at(&path, &[Step::Field(name)]),
                        format!(
                            "{} values; expected {dof} ({})",
                            v.len(),
                            info.coordinates.join(", ")
                        ),
                    ));
                }
                for (i, x) in v.iter().enumerate() {
                    finite(at(&path, &[Step::Field(name), Step::Index(i)]), *x)?;
                }
            }
            (q.clone(), qd.clone())
        }
        InitialSpec::PreLanding(_) => unreachable!("solved in validate"),
        InitialSpec::Drop {
            clearance,
            posture,
            inclination,
            x,
            velocity,
        } => {
            if !info.floating_base {
                return Err((
                    path,
                    format!(
                        "`Drop` needs a floating base; model `{}` is fixed: use `State`",
                        info.name
                    ),
                ));
            }
            let clearance = non_negative(at(&path, &[Step::Field("clearance")]), *clearance)?;
            let mut q = vec![0.0; dof];
            q[0] = finite(at(&path, &[Step::Field("x")]), *x)?;
            q[2] = finite(
                at(&path, &[Step::Field("inclination")]),
                inclination.radians(),
            )?;
            let posture_path = at(&path, &[Step::Field("posture")]);
            if let Some(extra) = posture.keys().find(|k| info.joint_index(k).is_none()) {
                let names: Vec<_> = info.joints.iter().map(|j| j.name).collect();
                return Err((
                    posture_path,
                    format!(
                        "unknown joint `{extra}`; the model's joints: {}",
                        names.join(", ")
                    ),
                ));
            }
            for joint in info.joints {
                let angle = posture.get(joint.name).ok_or_else(|| {
                    (
                        posture_path.clone(),
                        format!("missing joint `{}`; give every joint's angle", joint.name),
                    )
                })?;
                q[joint.coordinate] = finite(posture_path.clone(), angle.radians())?;
            }
            let level = surface.map_or(0.0, |s| s.level());
            let lowest = (0..info.points.len())
                .filter(|&i| info.points[i].role != PointRole::Marker)
                .map(|i| model.point_position(i, &q).y)
                .fold(f64::INFINITY, f64::min);
            q[1] = level + clearance - if lowest.is_finite() { lowest } else { 0.0 };
            let mut qd = vec![0.0; dof];
            qd[0] = finite(at(&path, &[Step::Field("velocity")]), velocity.0)?;
            qd[1] = finite(at(&path, &[Step::Field("velocity")]), velocity.1)?;
            (q, qd)
        }
    };
    for joint in info.joints {
        let v = q[joint.coordinate];
        if v < joint.lower - 1e-12 || v > joint.upper + 1e-12 {
            return Err((
                path,
                format!(
                    "joint `{}` starts at {:.4} rad, outside its limits [{:.4}, {:.4}]",
                    joint.name, v, joint.lower, joint.upper
                ),
            ));
        }
    }
    Ok((q, qd))
}

fn sim_config(
    spec: &ScenarioSpec,
    info: &ModelInfo,
    duration: f64,
    tips: Vec<usize>,
) -> Result<SimConfig, Fail> {
    let sub = |a: &'static str, b: &'static str| vec![Step::Field(a), Step::Field(b)];
    let delay = match spec.control.delay {
        Some(d) => positive(sub("control", "delay"), d)?,
        None => model_control_delay(info),
    };
    let period = match spec.control.period {
        Some(p) => positive(sub("control", "period"), p)?,
        None => delay,
    };
    let method = spec.integrator.method;
    let step = positive(
        sub("integrator", "step"),
        spec.integrator.step.unwrap_or(method.default_step()),
    )?;
    let tolerance = positive(sub("integrator", "tolerance"), spec.integrator.tolerance)?;
    let event_tolerance = positive(
        sub("integrator", "event_tolerance"),
        spec.integrator.event_tolerance,
    )?;
    if event_tolerance >= step {
        return Err((
            sub("integrator", "event_tolerance"),
            format!("expected a tolerance below the step {step} s, found {event_tolerance}"),
        ));
    }
    let limits = &spec.limits;
    if limits.chatter_events == 0 || limits.max_events == 0 {
        return Err((field("limits"), "event limits must be at least 1".into()));
    }
    Ok(SimConfig {
        duration,
        method,
        step,
        tolerance,
        event_tolerance,
        output_interval: positive(sub("output", "interval"), spec.output.interval)?,
        control_period: period,
        control_delay: delay,
        joint_stops: spec.motors.joint_stops,
        stop_resting_speed: non_negative(
            sub("motors", "stop_resting_speed"),
            spec.motors.stop_resting_speed,
        )?,
        speed_limit: match spec.motors.speed_limit {
            SpeedLimitSpec::Constraint => SpeedLimit::Constraint,
            SpeedLimitSpec::ServoOnly => SpeedLimit::ServoOnly,
            SpeedLimitSpec::Envelope => SpeedLimit::Envelope,
            SpeedLimitSpec::Off => SpeedLimit::Off,
        },
        locate_saturation: spec.integrator.locate_saturation,
        energy_tolerance: positive(
            sub("integrator", "energy_tolerance"),
            spec.integrator.energy_tolerance,
        )?,
        stabilization: Stabilization {
            velocity_gain: non_negative(
                sub("stabilization", "velocity_gain"),
                spec.stabilization.velocity_gain,
            )?,
            position_gain: non_negative(
                sub("stabilization", "position_gain"),
                spec.stabilization.position_gain,
            )?,
        },
        outcome: outcome_spec(&spec.outcome, info, &tips)?,
        tips,
        max_events: limits.max_events,
        chatter_events: limits.chatter_events,
        chatter_window: positive(sub("limits", "chatter_window"), limits.chatter_window)?,
    })
}

/// The model's control delay h (model file `control_delay`).
fn model_control_delay(info: &ModelInfo) -> f64 {
    info.control_delay
}

fn controller(
    spec: &ControllerSpec,
    info: &ModelInfo,
    base: &Path,
) -> Result<Box<dyn Controller>, Fail> {
    let joints = info.joints.len();
    Ok(match spec {
        ControllerSpec::Hold => Box::new(HoldPosture { joints }),
        ControllerSpec::Passive => Box::new(Passive { joints }),
        ControllerSpec::SemiFlat { .. } => unreachable!("built in validate"),
        ControllerSpec::Replay(file) => {
            let path: PathBuf = base.join(file);
            let text = std::fs::read_to_string(&path).map_err(|e| {
                (
                    field("controller"),
                    format!("cannot read {}: {e}", path.display()),
                )
            })?;
            let names: Vec<&str> = info.joints.iter().map(|j| j.name).collect();
            let table = ReplayTable::parse_csv(&text, &names)
                .map_err(|e| (field("controller"), format!("{}: {e}", path.display())))?;
            Box::new(table)
        }
    })
}
