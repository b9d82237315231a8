//! The pre-landing posture search (ours, the default; SPEC.md §7): beyond
//! paper Eq. (7)'s one-dimensional search of the chest inclination with a
//! fixed posture, search the posture (every joint within its limits) and
//! the pre-impact joint speeds, with the touchdown order as an option —
//! the rear pair first (the paper) or both pairs at once.
//!
//! At a candidate (inclination, joint angles, joint speeds): the robot is
//! placed with its first foot (both feet, level) on the ground; the base
//! velocity follows from the fall (COM velocity [v_x, −√(2 g H)], zero
//! angular momentum about the COM); the impact is solved as one
//! complementarity problem (paper Eq. 3 with the ground's restitution and
//! friction, joints at their stops included) and its in-joint impulses
//! (Eq. 4/8). The cost is the paper's
//! `w_s · stability + w_v · |tip velocity after impact| + w_i · Σ harmful`
//! plus `w_e · KE⁺/KE⁻`, the share of the fall's kinetic energy the impact
//! leaves to the servos (which can absorb only ~17 J of a 5 m fall's
//! 140 J). Hard feasibility: every joint within its limits, no other tip or
//! protected point below the ground at contact, and no protected point on
//! the ground within `horizon` after the impact with the servos holding the
//! posture (a short simulation of the run's own ground and limits: the
//! first command takes effect only one control delay later).
//!
//! The search is a compass (pattern) search: from each start, each
//! coordinate is moved by ± its step while that lowers the cost and stays
//! feasible; when no move helps the steps are halved, down to the final
//! step. The feasibility simulation runs only for a move that lowers the
//! cost.
//!
//! Files: the search's types and its driver below, `compass` (the moves,
//! the configuration of a candidate, the horizon check), `candidate`
//! (the impact and the cost of one candidate).

mod candidate;
mod compass;
mod robust;

pub use robust::{Robustness, RobustnessReport};

use crate::control::controller::Controller;

/// Builds a fresh copy of the controller the landing runs (the robustness
/// stage's trial runs; each needs its own state).
pub type LandingControllerFactory<'a> = &'a (dyn Fn() -> Box<dyn Controller> + Sync);

use serde::{Deserialize, Serialize};

use crate::contact::{Friction, Surface};
use crate::model::{Model, PointRole};
use crate::numerics::Angle;
use crate::sim::integrator::Method;
use crate::sim::simulate::{ErrorNorm, SimConfig};

/// Which feet touch first.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
pub enum TouchdownOrder {
    /// The first foot only (the paper: the rear pair first).
    FirstFoot,
    /// Both feet at once, level.
    #[default]
    BothAtOnce,
}

/// How the feet are levelled when both touch at once (ours).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
pub enum Levelling {
    /// By the chest inclination (the default): the posture decides it.
    #[default]
    ByInclination,
    /// The chest inclination at contact is given (measured in flight, or
    /// off the optimum) and one of `joints` levels the feet: the search
    /// runs once per joint (that joint no longer one of its coordinates)
    /// and keeps the cheapest result.
    ByJoint {
        joints: Vec<String>,
        inclination: Angle,
    },
}

/// Weights of the search's cost.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SearchWeights {
    /// × the stability index (paper: 500).
    #[serde(default = "w_stability")]
    pub stability: f64,
    /// × |tip velocity after the impact| (paper: 1000).
    #[serde(default = "w_tip")]
    pub tip_velocity: f64,
    /// × Σ harmful in-joint impulses (paper: 500).
    #[serde(default = "w_harmful")]
    pub harmful_impulse: f64,
    /// × KE⁺/KE⁻ (ours).
    #[serde(default = "w_energy")]
    pub remaining_energy: f64,
    /// × |COM velocity after the impact|, s/m (ours): what the feet must
    /// stop after the impact.
    #[serde(default = "w_com")]
    pub com_velocity: f64,
    /// × Σ (joint angle − the spec's posture)² + θ², rad² (ours): the
    /// posture the robot lands in is the one its controller then stands in.
    #[serde(default = "w_posture")]
    pub posture: f64,
}

fn w_stability() -> f64 {
    500.0
}
fn w_tip() -> f64 {
    1000.0
}
fn w_harmful() -> f64 {
    500.0
}
fn w_energy() -> f64 {
    10_000.0
}
fn w_posture() -> f64 {
    1000.0
}
fn w_com() -> f64 {
    1000.0
}

impl Default for SearchWeights {
    fn default() -> Self {
        SearchWeights {
            stability: w_stability(),
            tip_velocity: w_tip(),
            harmful_impulse: w_harmful(),
            remaining_energy: w_energy(),
            posture: w_posture(),
            com_velocity: w_com(),
        }
    }
}

/// The posture search's fields (scenario: `search: Posture((..))`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PostureSearch {
    #[serde(default)]
    pub touchdown: TouchdownOrder,
    /// `BothAtOnce`: what levels the feet ([`Levelling`]).
    #[serde(default)]
    pub levelling: Levelling,
    /// The feet: the first touches first (`FirstFoot`); both are level
    /// (`BothAtOnce`). Default: the model's first two tips.
    #[serde(default)]
    pub feet: Option<(String, String)>,
    /// Search the pre-impact joint speeds too (else they are zero).
    #[serde(default = "yes")]
    pub speeds: bool,
    /// Time after the impact, servos holding, in which no protected point
    /// may reach the ground, s.
    #[serde(default = "default_horizon")]
    pub horizon: f64,
    /// How the horizon is integrated (ours): the adaptive `Ark436` by
    /// default at its own default step and the run's tolerances; the
    /// run's method when `None`.
    #[serde(default = "default_horizon_method")]
    pub horizon_method: Option<Method>,
    /// The horizon's local error tolerance (an adaptive method's, relative
    /// to 1 + |y|; ours): a feasibility check, looser than a run's. The
    /// run's energy and event tolerances still apply.
    #[serde(default = "default_horizon_tolerance")]
    pub horizon_tolerance: f64,
    /// How the horizon weighs its speeds' error estimates (ours; the
    /// run's `integrator.error_norm` does not apply): `Inertia` by
    /// default, the question being only whether a protected point lands.
    #[serde(default = "default_horizon_error_norm")]
    pub horizon_error_norm: ErrorNorm,
    /// `BothAtOnce`: the landing posture's stance load
    /// ([`crate::dynamics::stance`]: the least max |τ_j| / T_lim,j that
    /// holds it at rest on both feet) must not exceed this; `None`: not
    /// checked. 1 is the servos' torque limits.
    #[serde(default)]
    pub stance_load: Option<f64>,
    /// Joint angles stay this far inside their limits.
    #[serde(default = "default_margin")]
    pub limit_margin: Angle,
    #[serde(default)]
    pub weights: SearchWeights,
    /// First and last step of the angles.
    #[serde(default = "default_first_step")]
    pub first_step: Angle,
    #[serde(default = "default_last_step")]
    pub last_step: Angle,
    /// First step of the joint speeds, rad/s (halved with the angles').
    #[serde(default = "default_speed_step")]
    pub speed_step: f64,
    /// Candidates evaluated at most, per start.
    #[serde(default = "default_evaluations")]
    pub max_evaluations: usize,
    /// The inclination errors the touchdown must survive (ours;
    /// [`Robustness`]); `None`: the optimum as found.
    #[serde(default)]
    pub robustness: Option<Robustness>,
}

fn yes() -> bool {
    true
}
fn default_horizon() -> f64 {
    0.05
}
fn default_horizon_method() -> Option<Method> {
    Some(Method::Ark436)
}
fn default_horizon_tolerance() -> f64 {
    1e-6
}
fn default_horizon_error_norm() -> ErrorNorm {
    ErrorNorm::Inertia
}
fn default_margin() -> Angle {
    Angle::Deg(0.0)
}
fn default_first_step() -> Angle {
    Angle::Deg(8.0)
}
fn default_last_step() -> Angle {
    Angle::Deg(0.25)
}
fn default_speed_step() -> f64 {
    2.0
}
fn default_evaluations() -> usize {
    6000
}

impl Default for PostureSearch {
    fn default() -> Self {
        PostureSearch {
            touchdown: TouchdownOrder::default(),
            levelling: Levelling::default(),
            feet: None,
            speeds: true,
            horizon: default_horizon(),
            horizon_method: default_horizon_method(),
            horizon_tolerance: default_horizon_tolerance(),
            horizon_error_norm: default_horizon_error_norm(),
            stance_load: None,
            limit_margin: default_margin(),
            weights: SearchWeights::default(),
            first_step: default_first_step(),
            last_step: default_last_step(),
            speed_step: default_speed_step(),
            max_evaluations: default_evaluations(),
            robustness: None,
        }
    }
}

/// The fall the search lands from.
#[derive(Clone, Copy, Debug)]
pub struct Fall {
    /// COM velocity at contact [v_x, v_y], m/s.
    pub com_velocity: [f64; 2],
    /// Range of the root body's absolute angle, rad.
    pub inclination: (f64, f64),
    /// Restitution (e_t, e_n) and friction of the ground's impacts.
    pub restitution: (f64, f64),
    pub friction: Friction,
}

/// One evaluated candidate.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Candidate {
    pub q: Vec<f64>,
    pub qd_minus: Vec<f64>,
    pub qd_plus: Vec<f64>,
    /// (foot, impulse [x, y] on the robot, N·s).
    pub impulses: Vec<(String, [f64; 2])>,
    pub tip_velocity_after: [f64; 2],
    pub stability_index: f64,
    pub tip_speed: f64,
    pub harmful_impulse: f64,
    pub kinetic_energy_before: f64,
    pub kinetic_energy_after: f64,
    /// The stance load on both feet (`BothAtOnce`; [`crate::dynamics::stance`]).
    pub stance_load: Option<f64>,
    pub cost: f64,
    /// Empty when feasible (so far: the horizon is simulated lazily).
    pub infeasible: Vec<String>,
}

/// The search's result: the best candidate and how it was found.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SearchResult {
    pub best: Candidate,
    pub evaluations: usize,
    pub simulations: usize,
    /// Cost of the winning descent's start and of each move it accepted
    /// (and the robust touchdown's, when one replaced the optimum).
    pub history: Vec<f64>,
    /// What the robustness stage found, when the spec asks for one and a
    /// feasible optimum was found (a search that falls back to the best
    /// infeasible posture runs no stage).
    pub robustness: Option<RobustnessReport>,
}

/// Why the search found nothing.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SearchError {
    #[error("`feet`: `{0}` is not a tip of the model")]
    UnknownFoot(String),
    #[error("`levelling`: `{0}` is not a joint of the model")]
    UnknownJoint(String),
    #[error("`levelling`: `joints` is empty; name at least one joint")]
    NoLevellingJoint,
    #[error("`levelling`: the inclination {0} rad is not a finite angle")]
    BadInclination(f64),
    #[error("the model needs two tips as feet")]
    NoFeet,
    #[error("no feasible start: {0}")]
    NoStart(String),
}

/// A coordinate of the search.
#[derive(Clone, Copy, Debug)]
enum Coordinate {
    Inclination,
    /// Joint index.
    Angle(usize),
    Speed(usize),
}

/// What one candidate is made of: joint angles and speeds (per joint),
/// and the root angle (searched for `FirstFoot`, levelling the feet for
/// `BothAtOnce`).
#[derive(Clone, Debug, PartialEq)]
struct Point {
    inclination: f64,
    joints: Vec<f64>,
    speeds: Vec<f64>,
}

struct Searcher<'a, M, const N: usize> {
    model: &'a M,
    spec: &'a PostureSearch,
    fall: Fall,
    feet: (usize, usize),
    /// `Levelling::ByJoint`: the levelling joint's index and the given
    /// root angle, rad.
    levelling: Option<(usize, f64)>,
    surface: Option<&'a dyn Surface>,
    config: &'a SimConfig,
    evaluations: usize,
    simulations: usize,
    /// Whether moves must pass the horizon simulation.
    check_horizon: bool,
    /// The landing's controller, for the robustness stage's runs (servos
    /// holding the posture without one).
    landing: Option<LandingControllerFactory<'a>>,
    /// The spec's posture (joint angles) the posture term measures from.
    reference: Vec<f64>,
}

/// A descent's end: its point, candidate and cost history.
type Best = (Point, Candidate, Vec<f64>);

impl<M: Model<N>, const N: usize> Searcher<'_, M, N> {
    /// Descends from each start (with the current levelling), keeping the
    /// cheapest end in `best` (the earlier start on a tie); `feasible_starts`:
    /// a start must pass the horizon check (else only its cost must be
    /// finite). The starts' descents are independent: run at once, each
    /// with its own evaluation budget (`max_evaluations` per start), and
    /// merged in their order, so the result is that of descending from
    /// each in turn with its own budget (and the old shared budget's,
    /// while the cap does not bind: 1 900–4 500 of 6 000 measured).
    fn descend_from(
        &mut self,
        starts: &[(f64, Vec<f64>)],
        feasible_starts: bool,
        best: &mut Option<Best>,
        reasons: &mut Vec<String>,
    ) {
        use rayon::prelude::*;
        let ends: Vec<(Result<Option<Best>, String>, usize, usize)> = starts
            .par_iter()
            .map(|start| {
                let mut own = Searcher {
                    evaluations: 0,
                    simulations: 0,
                    reference: self.reference.clone(),
                    ..*self
                };
                let end = own.descend_one(start, feasible_starts);
                (end, own.evaluations, own.simulations)
            })
            .collect();
        for (end, evaluations, simulations) in ends {
            self.evaluations += evaluations;
            self.simulations += simulations;
            match end {
                Ok(Some((p, c, history))) => {
                    if best.as_ref().is_none_or(|(_, b, _)| c.cost < b.cost) {
                        *best = Some((p, c, history));
                    }
                }
                Ok(None) => {}
                Err(reason) => reasons.push(reason),
            }
        }
    }

    /// The descent from one start: its end, `None` for a start of
    /// infinite cost (`feasible_starts` false), or why the start fails.
    fn descend_one(
        &mut self,
        (inclination, angles): &(f64, Vec<f64>),
        feasible_starts: bool,
    ) -> Result<Option<Best>, String> {
        let joints = self.model.info().joints.len();
        let start = Point {
            inclination: *inclination,
            joints: self.clamp_joints(angles),
            speeds: vec![0.0; joints],
        };
        let Some(c) = self.evaluate(&start) else {
            return Err("a start posture cannot touch with its feet".to_string());
        };
        let c = if feasible_starts {
            let c = self.feasible(c);
            if !c.infeasible.is_empty() {
                return Err(c.infeasible.join("; "));
            }
            c
        } else if c.cost.is_finite() {
            c
        } else {
            return Ok(None);
        };
        let mut history = vec![c.cost];
        let (p, c) = self.descend(start, c, &mut history);
        Ok(Some((p, c, history)))
    }
}

/// Searches from each start posture (joint angles, rad, per joint; the
/// first start's inclination is used as the first inclination).
pub fn search<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PostureSearch,
    fall: Fall,
    starts: &[(f64, Vec<f64>)],
    surface: Option<&dyn Surface>,
    config: &SimConfig,
) -> Result<SearchResult, SearchError> {
    search_landing(model, spec, fall, starts, surface, config, None)
}

/// [`search`], the robustness stage's runs driven by the landing's own
/// controller (`landing`), servos holding the posture without it.
pub fn search_landing<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PostureSearch,
    fall: Fall,
    starts: &[(f64, Vec<f64>)],
    surface: Option<&dyn Surface>,
    config: &SimConfig,
    landing: Option<LandingControllerFactory>,
) -> Result<SearchResult, SearchError> {
    let info = model.info();
    let tips: Vec<usize> = (0..info.points.len())
        .filter(|&i| info.points[i].role == PointRole::Tip)
        .collect();
    let foot = |name: &str| {
        info.point_index(name)
            .filter(|i| tips.contains(i))
            .ok_or_else(|| SearchError::UnknownFoot(name.to_string()))
    };
    let feet = match &spec.feet {
        Some((a, b)) => (foot(a)?, foot(b)?),
        None if tips.len() >= 2 => (tips[0], tips[1]),
        None => return Err(SearchError::NoFeet),
    };
    // One pass per levelling joint (one pass when the inclination levels).
    let passes: Vec<Option<(usize, f64)>> = match &spec.levelling {
        Levelling::ByInclination => vec![None],
        Levelling::ByJoint {
            joints,
            inclination,
        } => joints
            .iter()
            .map(|name| {
                info.joints
                    .iter()
                    .position(|j| j.name == name.as_str())
                    .map(|j| Some((j, inclination.radians())))
                    .ok_or_else(|| SearchError::UnknownJoint(name.clone()))
            })
            .collect::<Result<_, _>>()?,
    };
    if let Levelling::ByJoint { inclination, .. } = &spec.levelling
        && !inclination.radians().is_finite()
    {
        return Err(SearchError::BadInclination(inclination.radians()));
    }
    if passes.is_empty() {
        return Err(SearchError::NoLevellingJoint);
    }
    let mut s = Searcher {
        model,
        spec,
        fall,
        feet,
        levelling: None,
        surface,
        config,
        evaluations: 0,
        simulations: 0,
        check_horizon: true,
        landing,
        reference: starts.first().map(|s| s.1.clone()).unwrap_or_default(),
    };
    let mut best: Option<Best> = None;
    let mut reasons = Vec::new();
    // The levelling of the pass the best came from.
    let mut best_pass = passes[0];
    for &pass in &passes {
        s.levelling = pass;
        let before = best.as_ref().map(|b| b.1.cost.to_bits());
        s.descend_from(starts, true, &mut best, &mut reasons);
        if best.as_ref().map(|b| b.1.cost.to_bits()) != before {
            best_pass = pass;
        }
    }
    let mut robustness = None;
    if let Some(r) = &spec.robustness
        && let Some(b) = best.take()
    {
        s.levelling = best_pass;
        let (b, report) = s.robust(b, r);
        best = Some(b);
        robustness = Some(report);
    }
    if best.is_none() {
        // Nothing survives the horizon (a fall no posture lands, e.g. on
        // soft ground from high up): the best posture by cost alone, its
        // failure recorded, so that the run shows what happens.
        s.check_horizon = false;
        for &pass in &passes {
            s.levelling = pass;
            s.descend_from(starts, false, &mut best, &mut reasons);
        }
        s.check_horizon = true;
        if let Some((p, c, h)) = best.take() {
            best = Some((p, s.feasible(c), h));
        }
    }
    reasons.sort();
    reasons.dedup();
    let (_, best, history) = best.ok_or_else(|| SearchError::NoStart(reasons.join(" | ")))?;
    Ok(SearchResult {
        best,
        evaluations: s.evaluations,
        simulations: s.simulations,
        history,
        robustness,
    })
}
