//! The pre-landing problem as a scenario file writes it ([`PreLandingSpec`]:
//! posture, fall, goals of Eq. 7, cost weights, search) and its errors.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::numerics::{Angle, Axis};
use crate::plan::search::{PostureSearch, SearchError};

/// How the posture gives one joint.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub enum JointTarget {
    /// The relative joint angle q_j.
    Relative(Angle),
    /// The absolute angle of the body the joint moves (its angle from its
    /// zero-configuration orientation; for a cat7 leg segment, the angle
    /// from vertical, counter-clockwise positive): q_j = target − angle of
    /// the body with q_j = 0, so it depends on θ and the joints above.
    Absolute(Angle),
}

/// A goal of paper Eq. (7).
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub enum PreGoal {
    /// Contact-point approach velocity component = 0 (paper goals 1, 2;
    /// with the restitution law the post-impact one is then 0 too).
    ContactVelocity(Axis),
    /// Contact impulse component = [`ImpulseTarget`] (paper goals 3, 4).
    Impulse(Axis),
    /// Pre-impact speed of a joint, rad/s (paper goal 5: waist at 0).
    JointSpeed { joint: String, speed: f64 },
}

impl PreGoal {
    pub(super) fn name(&self) -> String {
        match self {
            PreGoal::ContactVelocity(a) => format!("contact velocity {a:?} = 0"),
            PreGoal::Impulse(a) => format!("contact impulse {a:?} = target"),
            PreGoal::JointSpeed { joint, speed } => format!("{joint} speed = {speed}"),
        }
    }
}

/// Paper goals 3, 4: "impulse vector equivalents to the body weight". An
/// impulse (N·s) cannot equal a weight (N); our reading **(ours)**: the
/// body weight acting for a time, `ρ_d = BW · [x_seconds, y_seconds]`,
/// default `[0, h]` with h = 0.01 s the control delay (BW·h = 0.281 N·s for
/// cat7, the order of the paper's 0.339).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImpulseTarget {
    pub x_seconds: f64,
    pub y_seconds: f64,
}

impl Default for ImpulseTarget {
    fn default() -> Self {
        ImpulseTarget {
            x_seconds: 0.0,
            y_seconds: 0.01,
        }
    }
}

/// Restitution of the contact, paper Eq. (3) (paper: E = 0.05).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Restitution {
    pub tangential: f64,
    pub normal: f64,
}

impl Default for Restitution {
    fn default() -> Self {
        Restitution {
            tangential: 0.05,
            normal: 0.05,
        }
    }
}

/// Weights of the cost (paper §4.1: 500, 1000, 500).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CostWeights {
    pub stability: f64,
    pub tip_velocity: f64,
    pub harmful_impulse: f64,
}

impl Default for CostWeights {
    fn default() -> Self {
        CostWeights {
            stability: 500.0,
            tip_velocity: 1000.0,
            harmful_impulse: 500.0,
        }
    }
}

/// The static stability index (paper §3.1: "COM position divided by the
/// mean leg pairs tips horizontal position"). Horizontal positions are
/// measured from the touching tip c; D = mean x of the other tips − x_c.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq)]
pub enum StabilityIndex {
    /// `|x_com − x_c| / max(|x̄_tips − x_c|, d_min)`, x̄_tips the mean x of
    /// all tips (= x_c + D/2 for two tips). The literal reading, with the
    /// touching tip as origin.
    #[default]
    TipMeanRatio,
    /// `|x_com − (x_c + f·D)| / max(|D|, d_min)`: distance from the
    /// single-contact stability target (SPEC.md §7: f = 0.2).
    FromTarget(f64),
}

/// Which tip velocity the cost uses.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
pub enum TipVelocityInstant {
    /// `|J_c q̇⁺|` (SPEC.md §7).
    #[default]
    AfterImpact,
    /// `|J_c q̇⁻|`, the approach velocity.
    Approach,
}

fn default_grid_points() -> usize {
    41
}
fn default_goals() -> Vec<PreGoal> {
    vec![
        PreGoal::ContactVelocity(Axis::X),
        PreGoal::ContactVelocity(Axis::Y),
        PreGoal::Impulse(Axis::X),
        PreGoal::Impulse(Axis::Y),
        PreGoal::JointSpeed {
            joint: "qw".into(),
            speed: 0.0,
        },
    ]
}
fn default_min_tip_distance() -> f64 {
    0.01
}
fn default_infeasible_cost() -> f64 {
    1e6
}
fn default_refine_tolerance() -> f64 {
    1e-6
}

/// The pre-landing problem, as a scenario file holds it.
///
/// ```text
/// (
///     posture: {
///         "qw": Relative(Deg(84.0)),
///         "qft": Absolute(Deg(-3.0)), "qfs": Absolute(Deg(3.0)),
///         "qbt": Absolute(Deg(3.0)),  "qbs": Absolute(Deg(-3.0)),
///     },
///     height: 5.0,
///     inclination_range: (Deg(-80.0), Deg(80.0)),
/// )
/// ```
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PreLandingSpec {
    /// One entry per revolute joint, by joint name.
    pub posture: BTreeMap<String, JointTarget>,
    /// Fall height H of the COM, m: COM velocity [0, −√(2 g H)] at contact.
    pub height: f64,
    /// [θ_min, θ_max] of the root body's absolute angle.
    pub inclination_range: (Angle, Angle),
    #[serde(default)]
    pub weights: CostWeights,
    /// Grid points of the scan (≥ 2), endpoints included.
    #[serde(default = "default_grid_points")]
    pub grid_points: usize,
    /// Goals of Eq. (7), highest priority first.
    #[serde(default = "default_goals")]
    pub goals: Vec<PreGoal>,
    #[serde(default)]
    pub impulse_target: ImpulseTarget,
    #[serde(default)]
    pub restitution: Restitution,
    #[serde(default)]
    pub stability: StabilityIndex,
    /// d_min of [`StabilityIndex`], m.
    #[serde(default = "default_min_tip_distance")]
    pub min_tip_distance: f64,
    #[serde(default)]
    pub tip_velocity: TipVelocityInstant,
    /// When set, an inclination where another tip is the lowest is infeasible.
    #[serde(default)]
    pub contact_tip: Option<String>,
    /// Replaces every joint's motor speed limit, rad/s (studies, tests).
    #[serde(default)]
    pub speed_limit: Option<f64>,
    /// Added to the cost of an infeasible inclination.
    #[serde(default = "default_infeasible_cost")]
    pub infeasible_cost: f64,
    /// Golden-section stops when the bracket is this narrow, rad.
    #[serde(default = "default_refine_tolerance")]
    pub refine_tolerance: f64,
    /// Horizontal COM velocity at contact, m/s (the paper: 0).
    #[serde(default)]
    pub horizontal_speed: f64,
    /// `Posture((..))` (ours, the default: posture, joint speeds and
    /// touchdown order searched, [`crate::plan::search`]) or `Paper` (the
    /// one-dimensional inclination search of Eq. 7 with the posture fixed).
    #[serde(default)]
    pub search: Search,
}

/// Which pre-landing search.
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub enum Search {
    /// Paper Eq. (7): the inclination, posture fixed, rear tip first.
    Paper,
    /// Ours: posture, pre-impact joint speeds (and the inclination for a
    /// first-foot touchdown) searched.
    Posture(Box<PostureSearch>),
}

impl Default for Search {
    fn default() -> Self {
        Search::Posture(Box::default())
    }
}

impl PreLandingSpec {
    /// The paper's problem (SPEC.md §7) for cat7's joint names.
    pub fn paper_cat7() -> Self {
        let deg = |d: f64| Angle::Deg(d);
        let posture = [
            ("qw", JointTarget::Relative(deg(84.0))),
            ("qft", JointTarget::Absolute(deg(-3.0))),
            ("qfs", JointTarget::Absolute(deg(3.0))),
            ("qbt", JointTarget::Absolute(deg(3.0))),
            ("qbs", JointTarget::Absolute(deg(-3.0))),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        PreLandingSpec {
            posture,
            height: 5.0,
            inclination_range: (deg(-80.0), deg(80.0)),
            weights: CostWeights::default(),
            grid_points: default_grid_points(),
            goals: default_goals(),
            impulse_target: ImpulseTarget::default(),
            restitution: Restitution::default(),
            stability: StabilityIndex::default(),
            min_tip_distance: default_min_tip_distance(),
            tip_velocity: TipVelocityInstant::default(),
            contact_tip: None,
            speed_limit: None,
            infeasible_cost: default_infeasible_cost(),
            refine_tolerance: default_refine_tolerance(),
            horizontal_speed: 0.0,
            search: Search::Paper,
        }
    }
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PreLandingError {
    #[error("model `{0}` has no pre-landing solve (only generated models do)")]
    Unsupported(String),
    #[error("the pre-landing phase needs a floating base (q = [x, y, θ, joints…])")]
    NotFloating,
    #[error("the model has no tip (a point with role Tip)")]
    NoTips,
    #[error("`posture`: unknown joint `{0}`")]
    UnknownJoint(String),
    #[error("`posture`: joint `{0}` missing")]
    MissingJoint(String),
    #[error("`goals`: unknown joint `{0}`")]
    UnknownGoalJoint(String),
    #[error("`contact_tip`: `{0}` is not a tip of the model")]
    UnknownTip(String),
    #[error("`{0}`: {1}")]
    Parameter(&'static str, String),
    #[error("no feasible inclination in the range ({0})")]
    NoFeasibleInclination(String),
    #[error("posture search: {0}")]
    Search(#[from] SearchError),
}
