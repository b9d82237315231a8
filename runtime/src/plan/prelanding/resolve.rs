//! The spec resolved against a model (names to indices, numbers checked)
//! and the contact configuration at one inclination.

use nalgebra::SVector;

use crate::model::{Model, ModelInfo, PointRole};
use crate::plan::prelanding::{JointTarget, PreGoal, PreLandingError, PreLandingSpec};

pub(super) struct Resolved {
    /// Per joint (model joint order): the posture target.
    pub(super) targets: Vec<JointTarget>,
    pub(super) limits: Vec<f64>,
    pub(super) tips: Vec<usize>,
    pub(super) contact_tip: Option<usize>,
    pub(super) goal_joints: Vec<Option<usize>>,
}

pub(super) fn resolve(
    info: &ModelInfo,
    spec: &PreLandingSpec,
) -> Result<Resolved, PreLandingError> {
    if !info.floating_base {
        return Err(PreLandingError::NotFloating);
    }
    for name in spec.posture.keys() {
        if info.joint_index(name).is_none() {
            return Err(PreLandingError::UnknownJoint(name.clone()));
        }
    }
    let targets = info
        .joints
        .iter()
        .map(|j| {
            spec.posture
                .get(j.name)
                .copied()
                .ok_or_else(|| PreLandingError::MissingJoint(j.name.to_string()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let tips: Vec<usize> = (0..info.points.len())
        .filter(|&i| info.points[i].role == PointRole::Tip)
        .collect();
    if tips.is_empty() {
        return Err(PreLandingError::NoTips);
    }
    let contact_tip = match &spec.contact_tip {
        None => None,
        Some(name) => Some(
            tips.iter()
                .copied()
                .find(|&i| info.points[i].name == name)
                .ok_or_else(|| PreLandingError::UnknownTip(name.clone()))?,
        ),
    };
    let goal_joints = spec
        .goals
        .iter()
        .map(|g| match g {
            PreGoal::JointSpeed { joint, .. } => info
                .joint_index(joint)
                .map(Some)
                .ok_or_else(|| PreLandingError::UnknownGoalJoint(joint.clone())),
            _ => Ok(None),
        })
        .collect::<Result<Vec<_>, _>>()?;
    let finite = |what: &'static str, v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(PreLandingError::Parameter(
                what,
                format!("{v} is not finite"),
            ))
        }
    };
    finite("height", spec.height)?;
    if spec.height < 0.0 {
        return Err(PreLandingError::Parameter(
            "height",
            format!("{} < 0", spec.height),
        ));
    }
    let (lo, hi) = (
        spec.inclination_range.0.radians(),
        spec.inclination_range.1.radians(),
    );
    finite("inclination_range", lo)?;
    finite("inclination_range", hi)?;
    if lo > hi {
        return Err(PreLandingError::Parameter(
            "inclination_range",
            "min > max".into(),
        ));
    }
    if spec.grid_points < 2 {
        return Err(PreLandingError::Parameter(
            "grid_points",
            "expected at least 2".into(),
        ));
    }
    for (what, v) in [
        ("weights.stability", spec.weights.stability),
        ("weights.tip_velocity", spec.weights.tip_velocity),
        ("weights.harmful_impulse", spec.weights.harmful_impulse),
        ("restitution.normal", spec.restitution.normal),
        ("restitution.tangential", spec.restitution.tangential),
        ("impulse_target.x_seconds", spec.impulse_target.x_seconds),
        ("impulse_target.y_seconds", spec.impulse_target.y_seconds),
        ("min_tip_distance", spec.min_tip_distance),
        ("infeasible_cost", spec.infeasible_cost),
        ("refine_tolerance", spec.refine_tolerance),
    ] {
        finite(what, v)?;
    }
    if spec.min_tip_distance <= 0.0 || spec.refine_tolerance <= 0.0 {
        return Err(PreLandingError::Parameter(
            "min_tip_distance/refine_tolerance",
            "expected > 0".into(),
        ));
    }
    if let Some(u) = spec.speed_limit
        && (u.is_nan() || u <= 0.0)
    {
        return Err(PreLandingError::Parameter(
            "speed_limit",
            format!("{u}: expected > 0 (may be inf)"),
        ));
    }
    let limits = info
        .joints
        .iter()
        .map(|j| spec.speed_limit.unwrap_or(j.max_speed))
        .collect();
    Ok(Resolved {
        targets,
        limits,
        tips,
        contact_tip,
        goal_joints,
    })
}

/// The contact configuration at inclination θ: q with the lowest tip at the
/// origin, that tip's index, and why it is infeasible (empty if it is not).
pub fn contact_configuration<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    inclination: f64,
) -> Result<(SVector<f64, N>, usize, Vec<String>), PreLandingError> {
    let info = model.info();
    let r = resolve(info, spec)?;
    Ok(configuration(model, &r, inclination))
}

pub(super) fn configuration<M: Model<N>, const N: usize>(
    model: &M,
    r: &Resolved,
    inclination: f64,
) -> (SVector<f64, N>, usize, Vec<String>) {
    let info = model.info();
    let mut q = SVector::<f64, N>::zeros();
    q[2] = inclination;
    let mut angles = vec![0.0; info.bodies.len()];
    let mut reasons = Vec::new();
    // Joints are in body order, parents first: fill them one at a time.
    for (j, target) in info.joints.iter().zip(&r.targets) {
        q[j.coordinate] = match *target {
            JointTarget::Relative(a) => a.radians(),
            JointTarget::Absolute(a) => {
                q[j.coordinate] = 0.0;
                model.body_angles(&q, &mut angles);
                a.radians() - angles[j.body]
            }
        };
        let v = q[j.coordinate];
        if v < j.lower - 1e-12 || v > j.upper + 1e-12 {
            reasons.push(format!(
                "joint {} at {:.2}° outside [{:.1}°, {:.1}°]",
                j.name,
                v.to_degrees(),
                j.lower.to_degrees(),
                j.upper.to_degrees()
            ));
        }
    }
    let lowest = r
        .tips
        .iter()
        .copied()
        .min_by(|&a, &b| {
            let (ya, yb) = (model.point_position(a, &q).y, model.point_position(b, &q).y);
            ya.total_cmp(&yb)
        })
        .expect("at least one tip");
    let p = model.point_position(lowest, &q);
    q[0] -= p.x;
    q[1] -= p.y;
    if let Some(c) = r.contact_tip
        && c != lowest
    {
        reasons.push(format!(
            "{} touches first, not {}",
            info.points[lowest].name, info.points[c].name
        ));
    }
    for (i, point) in info.points.iter().enumerate() {
        if point.role == PointRole::Protected {
            let y = model.point_position(i, &q).y;
            if y < -1e-9 {
                reasons.push(format!("{} below the ground ({y:.4} m)", point.name));
            }
        }
    }
    (q, lowest, reasons)
}
