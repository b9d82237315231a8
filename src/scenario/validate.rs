//! A parsed [`ScenarioSpec`] checked and resolved against its model:
//! errors as (field path, message), the initial state (a drop, a state or
//! the pre-landing), the ground, the controller and the simulator's
//! configuration.

use std::path::{Path, PathBuf};

use catland_codegen::span::Step;
use catland_runtime::ModelInfo;
use catland_runtime::contact::{DeformableGround, Friction, RigidGround, Surface};
use catland_runtime::control::controller::{Controller, HoldPosture, Passive, ReplayTable};
use catland_runtime::control::semiflat::PlannedGround;
use catland_runtime::dynamic::LandingController;
use catland_runtime::model::PointRole;
use catland_runtime::sim::flow::Stabilization;
use catland_runtime::sim::outcome::OutcomeSpec;
use catland_runtime::sim::simulate::{SimConfig, SpeedLimit};

use super::*;

pub(super) type Fail = (Vec<Step>, String);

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

pub(super) fn validate(
    spec: ScenarioSpec,
    name: &str,
    base: &Path,
    known: Option<PreLandingResult>,
) -> Result<Scenario, Fail> {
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
    if let InitialSpec::PreLanding(p) = &spec.initial
        && let catland_runtime::plan::prelanding::Search::Posture(search) = &p.search
    {
        let path = |f: &'static str| {
            vec![
                Step::Field("initial"),
                Step::Field("search"),
                Step::Field(f),
            ]
        };
        positive(path("horizon"), search.horizon)?;
        positive(path("horizon_tolerance"), search.horizon_tolerance)?;
        if let Some(r) = &search.robustness {
            let path = |f: &'static str| {
                vec![
                    Step::Field("initial"),
                    Step::Field("search"),
                    Step::Field("robustness"),
                    Step::Field(f),
                ]
            };
            positive(path("horizon"), r.horizon)?;
            if let Some(screen) = r.screen {
                positive(path("screen"), screen)?;
            }
            if let Some(window) = r.settled_for {
                positive(path("settled_for"), window)?;
            }
            if let Some(height) = r.draw_up_to {
                positive(path("draw_up_to"), height)?;
            }
            let spread = positive(path("spread"), r.spread.radians())?;
            if spread > std::f64::consts::PI {
                return Err((
                    path("spread"),
                    format!(
                        "expected an angle in (0°, 180°], found {}°",
                        spread.to_degrees()
                    ),
                ));
            }
            if r.inclination_errors.is_empty() {
                return Err((
                    path("inclination_errors"),
                    "expected at least one inclination error (0° checks the plan itself)".into(),
                ));
            }
            for (i, e) in r.inclination_errors.iter().enumerate() {
                let mut at = path("inclination_errors");
                at.push(Step::Index(i));
                finite(at, e.radians())?;
            }
        }
    }
    // The controller first: its errors come before the search's work, and
    // the search's robustness stage runs it.
    let (controller, records, landing) = match &spec.controller {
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
            let landing = LandingController {
                phases: phases.clone(),
                ground,
                config: *config,
            };
            (c, Some(r), Some(landing))
        }
        other => (controller(other, info, base)?, None, None),
    };
    let prelanding = match (&spec.initial, known) {
        (InitialSpec::PreLanding(_), Some(known)) => Some(known),
        (InitialSpec::PreLanding(p), None) => Some(
            model
                .prelanding(p, surface.as_deref(), &config, landing.as_ref())
                .map_err(|e| (field("initial"), e.to_string()))?,
        ),
        _ => None,
    };
    let (q0, qd0) = match &prelanding {
        Some(r) => (r.optimum.q.clone(), r.optimum.qd_minus.clone()),
        None => initial_state(&spec.initial, info, model.as_ref(), surface.as_deref())?,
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
            jam_force,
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
                jam_force: positive(g("jam_force"), jam_force)?,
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
    let norm = spec.integrator.error_norm;
    let tolerance = positive(
        sub("integrator", "tolerance"),
        spec.integrator
            .tolerance
            .unwrap_or(norm.default_tolerance()),
    )?;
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
    // The bracket lives in a step's own time [0, h]: below a few doubles'
    // spacing there it could never narrow (the location would not end).
    let finest = 16.0 * f64::EPSILON * step;
    if event_tolerance < finest {
        return Err((
            sub("integrator", "event_tolerance"),
            format!(
                "expected a tolerance of at least {finest:.1e} s (16 doubles' spacing at the step {step} s), found {event_tolerance}"
            ),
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
        error_norm: norm,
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
        implicit_ground: spec.integrator.implicit_ground,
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
        stop_when_settled: None,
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
