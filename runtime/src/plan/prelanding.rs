//! The pre-landing phase, paper §3.1 and §4.1, Eq. (7): the optimal
//! front-body inclination at the first contact and the joint speeds the
//! motors should have when the tips hit the ground.
//!
//! Generic over any floating-base [`Model`] (`q = [x, y, θ, joints…]`).
//!
//! # The contact instant
//!
//! For an inclination θ (the root body's absolute angle; for cat7 the chest,
//! negative = nose down) the posture fixes every joint angle
//! ([`JointTarget`]: a relative joint angle, or a body's absolute angle,
//! converted with the angles of the bodies above it). The robot is then
//! translated so that its lowest tip (a point with role `Tip`) is at the
//! origin, on the ground y = 0: that tip makes the contact.
//!
//! # Paper Eq. (7): one linear system for q̇⁻, q̇⁺ and ρ
//!
//! Unknowns `z = [q̇⁻ (N), q̇⁺ (N), ρ (2)]`. Hard rows, always kept:
//!
//! ```text
//! M̄ (q̇⁺ − q̇⁻) − J_cᵀ ρ = 0                 impact law, Eq. (3) row 1   (N rows)
//! J_c q̇⁺ + E J_c q̇⁻ = 0                    restitution law, Eq. (3) row 2 (2 rows)
//! A q̇⁻ = m_total [0, −√(2 g H)]            COM velocity of the fall     (2 rows)
//! a q̇⁻ = 0                                 zero angular momentum about the COM (1 row)
//! q̇⁻_j = ±u_lim,j                          every clamped joint          (1 row each)
//! ```
//!
//! (A, a: the generated `linear_momentum_rows`, `angular_momentum_row`; they
//! play the part of the paper's `H_eqhc` and of its COM-velocity rows. Given
//! the joint speeds they fix ẋ, ẏ, θ̇.) Both rows of Eq. (3) are hard: the
//! outcome of the impact is physics, not a goal, so whatever goals are
//! dropped, q̇⁺ and ρ are those of a Newtonian impact from q̇⁻.
//!
//! Goals, in priority order ([`PreGoal`], a list in the spec; the paper's
//! five by default): 1, 2 contact-point velocity = 0 (x, y); 3, 4 contact
//! impulse = "the body weight" (see [`ImpulseTarget`]); 5 waist speed = 0.
//! The paper writes goals 1, 2 on the approach velocity `J_c q̇⁻` (its row
//! `[0 0 T_cp]`); with the restitution law that is the same as the SPEC's
//! "post-impact tip velocity = 0" (`J_c q̇⁺ = −E J_c q̇⁻`), and it stays
//! meaningful for a plastic impact (E = 0). Goals 1, 2 and 3, 4 conflict
//! (a tip that does not approach receives no impulse): the solve is a
//! lexicographic (priority) least-squares solve, so a lower goal is met as
//! nearly as the higher ones allow. Remaining freedom is spent on the
//! smallest pre-impact joint speeds (a last, unnamed level), and then on
//! the minimum-norm z.
//!
//! Motor limits, the clamp-and-drop rule (paper §3.1, SPEC.md §7): while a
//! pre-impact joint speed exceeds its limit, the joint with the largest
//! |q̇⁻_j| / u_lim,j is clamped to the limit (a hard row), the
//! lowest-priority goal still active is dropped, and the system is solved
//! again. At most one clamp per joint, so the loop ends.
//!
//! The solve ([`priority_solve`]) is a null-space cascade of SVDs with a
//! relative rank tolerance: rank-revealing, never NaN for finite input.
//!
//! # In-joint impulses (paper Eq. 4/8)
//!
//! [`in_joint_impulses`] with Δq̇ = q̇⁺ − q̇⁻ and the contact impulse ρ on the
//! touching tip. The harmful impulse of a revolute joint is |perpendicular
//! component| of its force impulse along the **child** link's axis
//! (`BodyInfo::axis`, e.g. the thigh's axis for the hip–thigh joint); the
//! cost sums these over the revolute joints.
//!
//! # The cost and the search (paper §3.1, §4.1)
//!
//! `cost(θ) = w_s · stability index + w_v · |tip velocity| + w_i · Σ harmful`
//! (paper: 500, 1000, 500; [`CostWeights`]). The paper's stability index
//! is "COM position divided by the mean leg pairs tips horizontal
//! position"; our reading ([`StabilityIndex`], default
//! [`StabilityIndex::TipMeanRatio`]): horizontal positions measured from the
//! touching tip, `|x_com − x_c| / max(|x̄_tips − x_c|, d_min)` with x̄_tips
//! the mean x of all tips: 0 with the COM over the touching tip, 1 with it
//! over the middle of the tips. The tip velocity term is, by default, the
//! post-impact one (SPEC.md §7, paper §4.1 "after impact velocity vector of
//! contact point"); [`TipVelocityInstant::Approach`] uses the approach
//! velocity instead (the paper's reported [0.63, −9.84] is clearly that one).
//!
//! θ is scanned on a grid over the range and the best feasible grid point is
//! refined by golden-section search between its neighbours. Infeasible
//! inclinations (a joint of the posture outside its limits, a protected
//! point below the ground, the wrong tip touching when
//! [`PreLandingSpec::contact_tip`] is set) get `infeasible_cost` added and
//! are never chosen.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector, SVector, Vector2};
use serde::{Deserialize, Serialize};

use crate::contact::{Friction, Surface};
use crate::dynamics::in_joint::{JointType, in_joint_impulses};
use crate::model::{Model, ModelInfo, PointRole};
use crate::plan::search::{self, Fall, PostureSearch, SearchError, TouchdownOrder};
use crate::sim::simulate::SimConfig;

/// An angle in a scenario file: `Rad(1.2)` or `Deg(30.0)`.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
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

/// One component of a planar vector.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
pub enum Axis {
    X,
    Y,
}

impl Axis {
    fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
        }
    }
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
    fn name(&self) -> String {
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
    Posture(PostureSearch),
}

impl Default for Search {
    fn default() -> Self {
        Search::Posture(PostureSearch::default())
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

/// One goal after the solve.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct GoalStatus {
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
    /// |tip velocity| at the instant [`PreLandingSpec::tip_velocity`] says, m/s.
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
    /// Of [`in_joint_impulses`]: should vanish.
    pub rotational_residual: f64,
    pub goals: Vec<GoalStatus>,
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
    pub evaluations: usize,
    pub simulations: usize,
    /// Cost after each accepted move.
    pub history: Vec<f64>,
}

// ---------------------------------------------------------------------------
// Priority least squares.

/// An orthonormal basis of the orthogonal complement of the orthonormal
/// columns `range` in R^dim: pivoted modified Gram–Schmidt (twice) on the
/// columns of the projector I − range rangeᵀ.
fn complement(range: &[DVector<f64>], dim: usize) -> DMatrix<f64> {
    let want = dim.saturating_sub(range.len());
    let mut basis: Vec<DVector<f64>> = range.to_vec();
    let mut out = Vec::with_capacity(want);
    let mut candidates: Vec<DVector<f64>> = (0..dim)
        .map(|i| {
            let mut e = DVector::zeros(dim);
            e[i] = 1.0;
            e
        })
        .collect();
    for _ in 0..want {
        for c in candidates.iter_mut() {
            for _ in 0..2 {
                for v in &basis {
                    let d = v.dot(c);
                    *c -= v * d;
                }
            }
        }
        let Some((k, _)) = candidates
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.norm().total_cmp(&y.1.norm()))
        else {
            break;
        };
        let c = candidates.swap_remove(k);
        let norm = c.norm();
        if norm < 1e-8 {
            break;
        }
        let v = c / norm;
        basis.push(v.clone());
        out.push(v);
    }
    let mut m = DMatrix::zeros(dim, out.len());
    for (k, v) in out.iter().enumerate() {
        m.set_column(k, v);
    }
    m
}

/// Least-squares solve of `a x ≈ b` restricted to x = n w, and the null
/// space of `a n` inside n: returns (n w, new n). Only tall matrices go
/// to the SVD (nalgebra's SVD of a zero-padded square matrix was seen to
/// lose accuracy).
fn level_step(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    n: &DMatrix<f64>,
    tol: f64,
) -> (DVector<f64>, DMatrix<f64>) {
    let dim = n.nrows();
    let r = n.ncols();
    if r == 0 || a.nrows() == 0 {
        return (DVector::zeros(dim), n.clone());
    }
    let bmat = a * n;
    let m = bmat.nrows();
    let mut w = DVector::zeros(r);
    let basis = if m >= r {
        // B = U Σ Vᵀ, V r × r.
        let svd = bmat.svd(true, true);
        let (u, vt) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
        let mut null = Vec::new();
        for i in 0..r {
            let s = svd.singular_values[i];
            if s > tol {
                w += vt.row(i).transpose() * (u.column(i).dot(b) / s);
            } else {
                null.push(vt.row(i).transpose());
            }
        }
        let mut basis = DMatrix::zeros(r, null.len());
        for (k, v) in null.iter().enumerate() {
            basis.set_column(k, v);
        }
        basis
    } else {
        // Bᵀ = U Σ Vᵀ (U r × m): B = V Σ Uᵀ.
        let svd = bmat.transpose().svd(true, true);
        let (u, vt) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
        let mut range = Vec::new();
        for i in 0..m {
            let s = svd.singular_values[i];
            if s > tol {
                let ui = u.column(i).into_owned();
                w += &ui * (vt.row(i).transpose().dot(b) / s);
                range.push(ui);
            }
        }
        complement(&range, r)
    };
    (n * w, n * basis)
}

/// Lexicographic least squares: `hard` rows exactly (in the least-squares
/// sense if inconsistent), then each level in order, each as nearly as the
/// previous ones allow, then the minimum norm. Rank decisions use the
/// relative tolerance `rel_tol` (of each level's Frobenius norm). Finite in,
/// finite out.
pub fn priority_solve(
    dim: usize,
    hard: (&DMatrix<f64>, &DVector<f64>),
    levels: &[(DMatrix<f64>, DVector<f64>)],
    rel_tol: f64,
) -> DVector<f64> {
    let mut z = DVector::zeros(dim);
    let mut n = DMatrix::identity(dim, dim);
    let all = std::iter::once((hard.0, hard.1)).chain(levels.iter().map(|(a, b)| (a, b)));
    for (a, b) in all {
        let tol = rel_tol * a.norm().max(f64::MIN_POSITIVE);
        let residual = b - a * &z;
        let (dz, next) = level_step(a, &residual, &n, tol);
        z += dz;
        n = next;
    }
    z
}

// ---------------------------------------------------------------------------
// The contact instant.

struct Resolved {
    /// Per joint (model joint order): the posture target.
    targets: Vec<JointTarget>,
    limits: Vec<f64>,
    tips: Vec<usize>,
    contact_tip: Option<usize>,
    goal_joints: Vec<Option<usize>>,
}

fn resolve(info: &ModelInfo, spec: &PreLandingSpec) -> Result<Resolved, PreLandingError> {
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

fn configuration<M: Model<N>, const N: usize>(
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

/// Paper Eq. (7) with the clamp-and-drop rule, in-joint impulses (Eq. 4/8)
/// and the cost, at one inclination.
pub fn solve_contact<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    inclination: f64,
) -> Result<ContactSolution, PreLandingError> {
    let r = resolve(model.info(), spec)?;
    Ok(solve_resolved(model, spec, &r, inclination))
}

fn solve_resolved<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    r: &Resolved,
    inclination: f64,
) -> ContactSolution {
    let info = model.info();
    let (q, c, reasons) = configuration(model, r, inclination);
    let dim = 2 * N + 2;
    let (im, ip, ir) = (0, N, 2 * N); // offsets of q̇⁻, q̇⁺, ρ in z
    let mbar = model.mass_matrix(&q);
    let jc = model.point_jacobian(c, &q);
    let a_lin = model.linear_momentum_rows(&q);
    let a_ang = model.angular_momentum_row(&q);
    let mass = info.total_mass;
    let g = info.gravity;
    let v_fall = (2.0 * g * spec.height).sqrt();
    let e = [spec.restitution.tangential, spec.restitution.normal];

    // Hard rows without clamps.
    let base_rows = N + 2 + 3;
    let mut hard = DMatrix::zeros(base_rows, dim);
    let mut hard_b = DVector::zeros(base_rows);
    for i in 0..N {
        for k in 0..N {
            hard[(i, ip + k)] = mbar[(i, k)];
            hard[(i, im + k)] = -mbar[(i, k)];
        }
        for a in 0..2 {
            hard[(i, ir + a)] = -jc[(a, i)];
        }
    }
    for a in 0..2 {
        for k in 0..N {
            hard[(N + a, ip + k)] = jc[(a, k)];
            hard[(N + a, im + k)] = e[a] * jc[(a, k)];
        }
    }
    for k in 0..N {
        hard[(N + 2, im + k)] = a_lin[(0, k)];
        hard[(N + 3, im + k)] = a_lin[(1, k)];
        hard[(N + 4, im + k)] = a_ang[(0, k)];
    }
    hard_b[N + 3] = -mass * v_fall;

    // Goal rows.
    let bw = info.weight();
    let goal_rows: Vec<(DMatrix<f64>, DVector<f64>)> = spec
        .goals
        .iter()
        .zip(&r.goal_joints)
        .map(|(goal, joint)| {
            let mut row = DMatrix::zeros(1, dim);
            let mut b = DVector::zeros(1);
            match goal {
                PreGoal::ContactVelocity(a) => {
                    for k in 0..N {
                        row[(0, im + k)] = jc[(a.index(), k)];
                    }
                }
                PreGoal::Impulse(a) => {
                    row[(0, ir + a.index())] = 1.0;
                    b[0] = bw
                        * match a {
                            Axis::X => spec.impulse_target.x_seconds,
                            Axis::Y => spec.impulse_target.y_seconds,
                        };
                }
                PreGoal::JointSpeed { speed, .. } => {
                    let j = &info.joints[joint.expect("resolved")];
                    row[(0, im + j.coordinate)] = 1.0;
                    b[0] = *speed;
                }
            }
            (row, b)
        })
        .collect();
    // Last level: the smallest pre-impact joint speeds.
    let nj = info.joints.len();
    let mut reg = DMatrix::zeros(nj, dim);
    for (k, j) in info.joints.iter().enumerate() {
        reg[(k, im + j.coordinate)] = 1.0;
    }
    let reg_b = DVector::zeros(nj);

    let mut active = vec![true; spec.goals.len()];
    let mut clamped: Vec<ClampedJoint> = Vec::new();
    let mut clamp_rows: Vec<(usize, f64)> = Vec::new(); // (coordinate, speed)
    let mut dropped = Vec::new();
    let z = loop {
        let rows = base_rows + clamp_rows.len();
        let mut a = DMatrix::zeros(rows, dim);
        let mut b = DVector::zeros(rows);
        a.rows_mut(0, base_rows).copy_from(&hard);
        b.rows_mut(0, base_rows).copy_from(&hard_b);
        for (k, &(coord, speed)) in clamp_rows.iter().enumerate() {
            a[(base_rows + k, im + coord)] = 1.0;
            b[base_rows + k] = speed;
        }
        let mut levels: Vec<(DMatrix<f64>, DVector<f64>)> = goal_rows
            .iter()
            .zip(&active)
            .filter(|(_, on)| **on)
            .map(|(l, _)| l.clone())
            .collect();
        levels.push((reg.clone(), reg_b.clone()));
        let z = priority_solve(dim, (&a, &b), &levels, 1e-10);
        // The worst violation among the joints not yet clamped.
        let worst = info
            .joints
            .iter()
            .enumerate()
            .filter(|(_, j)| !clamp_rows.iter().any(|&(c, _)| c == j.coordinate))
            .map(|(k, j)| (k, z[im + j.coordinate].abs() / r.limits[k]))
            .filter(|&(_, ratio)| ratio > 1.0 + 1e-9)
            .max_by(|x, y| x.1.total_cmp(&y.1));
        let Some((k, _)) = worst else { break z };
        let j = &info.joints[k];
        let speed = z[im + j.coordinate].signum() * r.limits[k];
        clamp_rows.push((j.coordinate, speed));
        let dropped_goal = active.iter().rposition(|&on| on).map(|i| {
            active[i] = false;
            let name = spec.goals[i].name();
            dropped.push(name.clone());
            name
        });
        clamped.push(ClampedJoint {
            name: j.name.to_string(),
            speed,
            dropped_goal,
        });
    };

    let qd_minus = SVector::<f64, N>::from_fn(|i, _| z[im + i]);
    let qd_plus = SVector::<f64, N>::from_fn(|i, _| z[ip + i]);
    let rho = Vector2::new(z[ir], z[ir + 1]);
    let goals = spec
        .goals
        .iter()
        .zip(&goal_rows)
        .zip(&active)
        .enumerate()
        .map(|(i, ((goal, (row, b)), &on))| GoalStatus {
            priority: i + 1,
            name: goal.name(),
            active: on,
            residual: (row * &z - b)[0],
        })
        .collect();

    let tip_before = jc * qd_minus;
    let tip_after = jc * qd_plus;
    let delta = qd_plus - qd_minus;
    let (joint_impulses, rotational_residual) =
        match in_joint_impulses(model, &q, &delta, &[(c, rho)], &[]) {
            Ok(ij) => (revolute_summaries(&ij), ij.rotational_residual),
            // Only on index errors, which `resolve` rules out.
            Err(_) => (Vec::new(), f64::INFINITY),
        };
    let harmful: f64 = joint_impulses.iter().map(|j| j.perpendicular.abs()).sum();

    // Stability index.
    let com = model.com_position(&q);
    let xc = model.point_position(c, &q).x;
    let xs: Vec<f64> = r
        .tips
        .iter()
        .map(|&t| model.point_position(t, &q).x)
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
    let stability_index = match spec.stability {
        StabilityIndex::TipMeanRatio => (com.x - xc).abs() / (mean_all - xc).abs().max(dmin),
        StabilityIndex::FromTarget(f) => (com.x - (xc + f * d)).abs() / d.abs().max(dmin),
    };
    let tip_speed = match spec.tip_velocity {
        TipVelocityInstant::AfterImpact => tip_after.norm(),
        TipVelocityInstant::Approach => tip_before.norm(),
    };
    let w = spec.weights;
    let feasible = reasons.is_empty();
    let mut cost =
        w.stability * stability_index + w.tip_velocity * tip_speed + w.harmful_impulse * harmful;
    if !feasible {
        cost += spec.infeasible_cost;
    }
    let vcom = a_lin * qd_minus / mass;
    ContactSolution {
        inclination,
        coordinates: info.coordinates.iter().map(|s| s.to_string()).collect(),
        q: q.iter().copied().collect(),
        qd_minus: qd_minus.iter().copied().collect(),
        qd_plus: qd_plus.iter().copied().collect(),
        contact_tip: info.points[c].name.to_string(),
        contact_impulse: [rho.x, rho.y],
        tip_velocity_before: [tip_before.x, tip_before.y],
        tip_velocity_after: [tip_after.x, tip_after.y],
        com_position: [com.x, com.y],
        com_velocity_before: [vcom.x, vcom.y],
        angular_momentum_before: (a_ang * qd_minus)[0],
        joint_impulses,
        rotational_residual,
        goals,
        dropped_goals: dropped,
        clamped_joints: clamped,
        feasible,
        infeasible_reasons: reasons,
        terms: CostTerms {
            stability_index,
            tip_speed,
            harmful_impulse: harmful,
            cost,
        },
    }
}

/// The 1-D search over the inclination: grid scan, then golden-section
/// refinement between the best feasible grid point's neighbours.
pub fn optimise<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    surface: Option<&dyn Surface>,
    config: &SimConfig,
) -> Result<PreLandingResult, PreLandingError> {
    let r = resolve(model.info(), spec)?;
    if let Search::Posture(search) = &spec.search {
        return posture(model, spec, search, &r, surface, config);
    }
    let (lo, hi) = (
        spec.inclination_range.0.radians(),
        spec.inclination_range.1.radians(),
    );
    let n = spec.grid_points;
    let mut curve = Vec::new();
    let eval = |theta: f64, refinement: bool, curve: &mut Vec<CurvePoint>| {
        let s = solve_resolved(model, spec, &r, theta);
        curve.push(CurvePoint {
            inclination: theta,
            feasible: s.feasible,
            refinement,
            terms: s.terms,
        });
        s
    };
    let grid: Vec<f64> = (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect();
    let mut best: Option<(usize, ContactSolution)> = None;
    for (i, &theta) in grid.iter().enumerate() {
        let s = eval(theta, false, &mut curve);
        if s.feasible
            && best
                .as_ref()
                .is_none_or(|(_, b)| s.terms.cost < b.terms.cost)
        {
            best = Some((i, s));
        }
    }
    let Some((i, mut best)) = best else {
        let reason = curve_reason(model, &r, &grid);
        return Err(PreLandingError::NoFeasibleInclination(reason));
    };
    // Golden section on [θ_{i−1}, θ_{i+1}].
    let (mut a, mut b) = (grid[i.saturating_sub(1)], grid[(i + 1).min(n - 1)]);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = b - phi * (b - a);
    let mut x2 = a + phi * (b - a);
    let mut s1 = eval(x1, true, &mut curve);
    let mut s2 = eval(x2, true, &mut curve);
    let mut iterations = 0;
    while b - a > spec.refine_tolerance && iterations < 200 {
        iterations += 1;
        if s1.terms.cost <= s2.terms.cost {
            b = x2;
            x2 = x1;
            s2 = s1;
            x1 = b - phi * (b - a);
            s1 = eval(x1, true, &mut curve);
        } else {
            a = x1;
            x1 = x2;
            s1 = s2;
            x2 = a + phi * (b - a);
            s2 = eval(x2, true, &mut curve);
        }
    }
    for s in [s1, s2] {
        if s.feasible && s.terms.cost < best.terms.cost {
            best = s;
        }
    }
    curve.sort_by(|p, q| p.inclination.total_cmp(&q.inclination));
    Ok(PreLandingResult {
        optimum: best,
        cost_curve: curve,
        search: None,
    })
}

/// The revolute joints' impulses along their child links (paper Eq. 8).
fn revolute_summaries(ij: &crate::dynamics::in_joint::InJointImpulses) -> Vec<JointImpulseSummary> {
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

/// The posture search ([`crate::plan::search`]) from the spec's posture and
/// from straight joints, as a [`PreLandingResult`].
fn posture<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    search: &PostureSearch,
    r: &Resolved,
    surface: Option<&dyn Surface>,
    config: &SimConfig,
) -> Result<PreLandingResult, PreLandingError> {
    let info = model.info();
    let (lo, hi) = (
        spec.inclination_range.0.radians(),
        spec.inclination_range.1.radians(),
    );
    let theta = 0.0_f64.clamp(lo, hi);
    let (q, _, _) = configuration(model, r, theta);
    let joints = |q: &SVector<f64, N>| info.joints.iter().map(|j| q[j.coordinate]).collect();
    let starts = vec![(theta, joints(&q)), (theta, vec![0.0; info.joints.len()])];
    let (e_t, e_n) = (spec.restitution.tangential, spec.restitution.normal);
    let fall = Fall {
        com_velocity: [
            spec.horizontal_speed,
            -(2.0 * info.gravity * spec.height).sqrt(),
        ],
        inclination: (lo, hi),
        restitution: (e_t, e_n),
        friction: surface.map_or(Friction::NoSlip, |s| s.friction()),
    };
    let found = search::search(model, search, fall, &starts, surface, config)?;
    let c = &found.best;
    let q = SVector::<f64, N>::from_column_slice(&c.q);
    let (qd_minus, qd_plus) = (
        SVector::<f64, N>::from_column_slice(&c.qd_minus),
        SVector::<f64, N>::from_column_slice(&c.qd_plus),
    );
    let (tip_name, impulse) = c.impulses[0].clone();
    let tip = info.point_index(&tip_name).expect("a foot");
    let on_points: Vec<(usize, Vector2<f64>)> = c
        .impulses
        .iter()
        .map(|(n, p)| {
            (
                info.point_index(n).expect("a foot"),
                Vector2::new(p[0], p[1]),
            )
        })
        .collect();
    let joint_impulses = in_joint_impulses(model, &q, &(qd_plus - qd_minus), &on_points, &[]).ok();
    let jac = model.point_jacobian(tip, &q);
    let (before, com_v) = (jac * qd_minus, model.com_jacobian(&q) * qd_minus);
    let com = model.com_position(&q);
    let optimum = ContactSolution {
        inclination: q[2],
        coordinates: info.coordinates.iter().map(|c| c.to_string()).collect(),
        q: c.q.clone(),
        qd_minus: c.qd_minus.clone(),
        qd_plus: c.qd_plus.clone(),
        contact_tip: tip_name,
        contact_impulse: impulse,
        tip_velocity_before: [before.x, before.y],
        tip_velocity_after: c.tip_velocity_after,
        com_position: [com.x, com.y],
        com_velocity_before: [com_v.x, com_v.y],
        angular_momentum_before: (model.angular_momentum_row(&q) * qd_minus)[0],
        joint_impulses: joint_impulses
            .as_ref()
            .map(revolute_summaries)
            .unwrap_or_default(),
        rotational_residual: joint_impulses.map_or(0.0, |j| j.rotational_residual),
        goals: Vec::new(),
        dropped_goals: Vec::new(),
        clamped_joints: Vec::new(),
        feasible: c.infeasible.is_empty(),
        infeasible_reasons: c.infeasible.clone(),
        terms: CostTerms {
            stability_index: c.stability_index,
            tip_speed: c.tip_speed,
            harmful_impulse: c.harmful_impulse,
            cost: c.cost,
        },
    };
    Ok(PreLandingResult {
        optimum,
        cost_curve: Vec::new(),
        search: Some(PostureReport {
            touchdown: search.touchdown,
            impulses: c.impulses.clone(),
            kinetic_energy_before: c.kinetic_energy_before,
            kinetic_energy_after: c.kinetic_energy_after,
            dissipated_fraction: 1.0 - c.kinetic_energy_after / c.kinetic_energy_before.max(1e-300),
            evaluations: found.evaluations,
            simulations: found.simulations,
            history: found.history,
        }),
    })
}

fn curve_reason<M: Model<N>, const N: usize>(model: &M, r: &Resolved, grid: &[f64]) -> String {
    let (_, _, reasons) = configuration(model, r, grid[grid.len() / 2]);
    format!(
        "e.g. at {:.1}°: {}",
        grid[grid.len() / 2].to_degrees(),
        reasons.join("; ")
    )
}
