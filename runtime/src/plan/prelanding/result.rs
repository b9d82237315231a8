//! What the pre-landing returns: the contact instant at one inclination
//! ([`ContactSolution`]), the cost curve, the posture search's report.

use serde::Serialize;

use crate::plan::search::{RobustnessReport, TouchdownOrder};

/// One goal after the solve.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PreGoalOutcome {
    /// 1 = highest priority.
    pub priority: usize,
    pub name: String,
    /// false: dropped by the clamp-and-drop rule.
    pub active: bool,
    /// Goal row value − target after the solve (0 when met).
    pub residual: f64,
}

/// A joint fixed at its speed limit, in clamping order.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ClampedJoint {
    pub name: String,
    /// The clamped pre-impact speed, rad/s.
    pub speed: f64,
    /// The goal dropped for it (None when none was left).
    pub dropped_goal: Option<String>,
}

/// A revolute joint's force impulse along the child link's axis (paper
/// Eq. 8, ρ_pp = R ρ).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct JointImpulseSummary {
    pub name: String,
    /// Force impulse of the parent on the child, world frame, N·s.
    pub force: [f64; 2],
    pub parallel: f64,
    /// Signed; |perpendicular| is the harmful impulse.
    pub perpendicular: f64,
}

/// The cost of one inclination.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct CostTerms {
    pub stability_index: f64,
    /// |tip velocity| at the instant [`PreLandingSpec::tip_velocity`](crate::plan::prelanding::spec::PreLandingSpec::tip_velocity)
    /// says, m/s.
    pub tip_speed: f64,
    /// Σ |perpendicular| over the revolute joints, N·s.
    pub harmful_impulse: f64,
    /// Weighted sum (+ the infeasible penalty).
    pub cost: f64,
}

/// The contact instant at one inclination: paper Eq. (7), (4)/(8), cost.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ContactSolution {
    /// Root body's absolute angle θ, rad.
    pub inclination: f64,
    pub coordinates: Vec<String>,
    pub q: Vec<f64>,
    pub qd_minus: Vec<f64>,
    pub qd_plus: Vec<f64>,
    pub contact_tip: String,
    /// On the robot, N·s.
    pub contact_impulse: [f64; 2],
    pub tip_velocity_before: [f64; 2],
    pub tip_velocity_after: [f64; 2],
    pub com_position: [f64; 2],
    pub com_velocity_before: [f64; 2],
    /// About the COM, before the impact (0 by construction).
    pub angular_momentum_before: f64,
    pub joint_impulses: Vec<JointImpulseSummary>,
    /// Of [`in_joint_impulses`](crate::dynamics::in_joint::in_joint_impulses): should vanish.
    pub rotational_residual: f64,
    pub goals: Vec<PreGoalOutcome>,
    /// Names, in dropping order.
    pub dropped_goals: Vec<String>,
    pub clamped_joints: Vec<ClampedJoint>,
    pub feasible: bool,
    pub infeasible_reasons: Vec<String>,
    pub terms: CostTerms,
}

/// One evaluated inclination of the search.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CurvePoint {
    pub inclination: f64,
    pub feasible: bool,
    /// false: a grid point; true: a golden-section evaluation.
    pub refinement: bool,
    pub terms: CostTerms,
}

/// The optimum and the whole cost curve (sorted by inclination; empty for
/// the posture search, whose record is `search`).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PreLandingResult {
    #[serde(flatten)]
    pub optimum: ContactSolution,
    pub cost_curve: Vec<CurvePoint>,
    /// The posture search's record, when it ran.
    pub search: Option<PostureReport>,
}

/// What the posture search found and how.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PostureReport {
    pub touchdown: TouchdownOrder,
    /// (foot, impulse [x, y] on the robot, N·s) of every touching foot.
    pub impulses: Vec<(String, [f64; 2])>,
    pub kinetic_energy_before: f64,
    pub kinetic_energy_after: f64,
    /// 1 − KE⁺/KE⁻.
    pub dissipated_fraction: f64,
    /// The landing posture's stance load on both feet (`BothAtOnce`):
    /// the least max |τ_j| / T_lim,j that holds it at rest.
    pub stance_load: Option<f64>,
    pub evaluations: usize,
    pub simulations: usize,
    /// Cost after each accepted move.
    pub history: Vec<f64>,
    /// The robustness stage's findings (`robustness` in the search spec).
    pub robustness: Option<RobustnessReport>,
}
