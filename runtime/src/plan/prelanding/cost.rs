//! The cost of one contact instant (paper §3.1, §4.1): the static
//! stability index, the tip speed, the harmful in-joint impulses.

use nalgebra::{SVector, Vector2};

use crate::dynamics::in_joint::{InJointImpulses, JointType};
use crate::model::Model;
use crate::plan::prelanding::resolve::Resolved;
use crate::plan::prelanding::{
    JointImpulseSummary, PreLandingSpec, StabilityIndex, TipVelocityInstant,
};

/// The static stability index of [`StabilityIndex`] at q, tip c touching.
pub(super) fn stability_index<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    r: &Resolved,
    q: &SVector<f64, N>,
    c: usize,
) -> f64 {
    let com = model.com_position(q);
    let xc = model.point_position(c, q).x;
    let xs: Vec<f64> = r
        .tips
        .iter()
        .map(|&t| model.point_position(t, q).x)
        .collect();
    let mean_all = xs.iter().sum::<f64>() / xs.len() as f64;
    let others: Vec<f64> = r
        .tips
        .iter()
        .zip(&xs)
        .filter(|(t, _)| **t != c)
        .map(|(_, x)| *x)
        .collect();
    let d = if others.is_empty() {
        0.0
    } else {
        others.iter().sum::<f64>() / others.len() as f64 - xc
    };
    let dmin = spec.min_tip_distance;
    match spec.stability {
        StabilityIndex::TipMeanRatio => (com.x - xc).abs() / (mean_all - xc).abs().max(dmin),
        StabilityIndex::FromTarget(f) => (com.x - (xc + f * d)).abs() / d.abs().max(dmin),
    }
}

/// |tip velocity| at the instant [`PreLandingSpec::tip_velocity`] says.
pub(super) fn tip_speed(
    spec: &PreLandingSpec,
    tip_before: &Vector2<f64>,
    tip_after: &Vector2<f64>,
) -> f64 {
    match spec.tip_velocity {
        TipVelocityInstant::AfterImpact => tip_after.norm(),
        TipVelocityInstant::Approach => tip_before.norm(),
    }
}

/// The revolute joints' impulses along their child links (paper Eq. 8).
pub(super) fn revolute_summaries(ij: &InJointImpulses) -> Vec<JointImpulseSummary> {
    ij.joints
        .iter()
        .filter(|j| matches!(j.joint, JointType::Revolute { .. }))
        .map(|j| JointImpulseSummary {
            name: j.name.clone(),
            force: [j.force.x, j.force.y],
            parallel: j.child_axis.parallel,
            perpendicular: j.child_axis.perpendicular,
        })
        .collect()
}
