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

use serde::{Deserialize, Serialize};

use crate::contact::{Friction, Surface};
use crate::control::controller::HoldPosture;
use crate::dynamics::impact::{ImpactConstraint, solve_impact};
use crate::dynamics::in_joint::{JointType, in_joint_impulses};
use crate::model::{Model, PointRole};
use crate::plan::prelanding::Angle;
use crate::sim::record::Discard;
use crate::sim::simulate::{SimConfig, simulate};
use nalgebra::{SMatrix, SVector, Vector2};

/// Which feet touch first.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
pub enum TouchdownOrder {
    /// The first foot only (the paper: the rear pair first).
    FirstFoot,
    /// Both feet at once, level.
    #[default]
    BothAtOnce,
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
    /// Candidates evaluated at most.
    #[serde(default = "default_evaluations")]
    pub max_evaluations: usize,
}

fn yes() -> bool {
    true
}
fn default_horizon() -> f64 {
    0.05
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
            feet: None,
            speeds: true,
            horizon: default_horizon(),
            limit_margin: default_margin(),
            weights: SearchWeights::default(),
            first_step: default_first_step(),
            last_step: default_last_step(),
            speed_step: default_speed_step(),
            max_evaluations: default_evaluations(),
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
    /// Cost of the winning descent's start and of each move it accepted.
    pub history: Vec<f64>,
}

/// Why the search found nothing.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SearchError {
    #[error("`feet`: `{0}` is not a tip of the model")]
    UnknownFoot(String),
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
    surface: Option<&'a dyn Surface>,
    config: &'a SimConfig,
    evaluations: usize,
    simulations: usize,
    /// Whether moves must pass the horizon simulation.
    check_horizon: bool,
    /// The spec's posture (joint angles) the posture term measures from.
    reference: Vec<f64>,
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
    let mut s = Searcher {
        model,
        spec,
        fall,
        feet,
        surface,
        config,
        evaluations: 0,
        simulations: 0,
        check_horizon: true,
        reference: starts.first().map(|s| s.1.clone()).unwrap_or_default(),
    };
    let mut best: Option<(Point, Candidate, Vec<f64>)> = None;
    let mut reasons = Vec::new();
    for (inclination, joints) in starts {
        let start = Point {
            inclination: *inclination,
            joints: s.clamp_joints(joints),
            speeds: vec![0.0; info.joints.len()],
        };
        let Some(c) = s.evaluate(&start) else {
            reasons.push("a start posture cannot touch with its feet".to_string());
            continue;
        };
        let c = s.feasible(c);
        if !c.infeasible.is_empty() {
            reasons.push(c.infeasible.join("; "));
            continue;
        }
        let mut history = vec![c.cost];
        let (p, c) = s.descend(start, c, &mut history);
        if best.as_ref().is_none_or(|(_, b, _)| c.cost < b.cost) {
            best = Some((p, c, history));
        }
    }
    if best.is_none() {
        // Nothing survives the horizon (a fall no posture lands, e.g. on
        // soft ground from high up): the best posture by cost alone, its
        // failure recorded, so that the run shows what happens.
        s.check_horizon = false;
        for (inclination, joints) in starts {
            let start = Point {
                inclination: *inclination,
                joints: s.clamp_joints(joints),
                speeds: vec![0.0; info.joints.len()],
            };
            let Some(c) = s.evaluate(&start) else {
                continue;
            };
            if c.cost.is_finite() {
                let mut history = vec![c.cost];
                let (p, c) = s.descend(start, c, &mut history);
                if best.as_ref().is_none_or(|(_, b, _)| c.cost < b.cost) {
                    best = Some((p, c, history));
                }
            }
        }
        s.check_horizon = true;
        if let Some((p, c, h)) = best.take() {
            best = Some((p, s.feasible(c), h));
        }
    }
    let (_, best, history) = best.ok_or_else(|| SearchError::NoStart(reasons.join(" | ")))?;
    Ok(SearchResult {
        best,
        evaluations: s.evaluations,
        simulations: s.simulations,
        history,
    })
}

impl<M: Model<N>, const N: usize> Searcher<'_, M, N> {
    fn clamp_joints(&self, joints: &[f64]) -> Vec<f64> {
        let m = self.spec.limit_margin.radians();
        self.model
            .info()
            .joints
            .iter()
            .zip(joints)
            .map(|(j, &a)| a.clamp(j.lower + m, (j.upper - m).max(j.lower + m)))
            .collect()
    }

    /// Compass search from a feasible start.
    fn descend(
        &mut self,
        mut x: Point,
        mut best: Candidate,
        history: &mut Vec<f64>,
    ) -> (Point, Candidate) {
        let joints = x.joints.len();
        let mut step = self.spec.first_step.radians();
        let mut speed_step = self.spec.speed_step;
        let last = self.spec.last_step.radians();
        let first_foot = self.spec.touchdown == TouchdownOrder::FirstFoot;
        while step >= last && self.evaluations < self.spec.max_evaluations {
            let mut improved = false;
            // Coordinates: inclination (first foot only), angles, speeds.
            let mut coordinates = Vec::new();
            if first_foot {
                coordinates.push(Coordinate::Inclination);
            }
            coordinates.extend((0..joints).map(Coordinate::Angle));
            if self.spec.speeds {
                coordinates.extend((0..joints).map(Coordinate::Speed));
            }
            for &k in &coordinates {
                for sign in [1.0, -1.0] {
                    let mut y = x.clone();
                    match k {
                        Coordinate::Inclination => {
                            y.inclination = (y.inclination + sign * step)
                                .clamp(self.fall.inclination.0, self.fall.inclination.1)
                        }
                        Coordinate::Angle(j) => {
                            y.joints[j] += sign * step;
                            y.joints = self.clamp_joints(&y.joints);
                        }
                        Coordinate::Speed(j) => {
                            let u = self.model.info().joints[j].max_speed;
                            y.speeds[j] = (y.speeds[j] + sign * speed_step).clamp(-u, u);
                        }
                    }
                    if y == x {
                        continue;
                    }
                    let Some(c) = self.evaluate(&y) else { continue };
                    if c.cost < best.cost - 1e-12 * best.cost.abs() {
                        let c = self.feasible(c);
                        if c.infeasible.is_empty() {
                            x = y;
                            best = c;
                            history.push(best.cost);
                            improved = true;
                            break;
                        }
                    }
                }
            }
            if !improved {
                step *= 0.5;
                speed_step *= 0.5;
            }
        }
        (x, best)
    }

    /// q at a candidate with the first foot at the origin; `None` when
    /// the feet cannot be levelled (both at once) in the inclination range.
    fn configuration(&self, x: &Point) -> Option<SVector<f64, N>> {
        let info = self.model.info();
        let mut q = SVector::<f64, N>::zeros();
        for (j, &a) in info.joints.iter().zip(&x.joints) {
            q[j.coordinate] = a;
        }
        let (a, b) = self.feet;
        let height_difference = |theta: f64, q: &mut SVector<f64, N>| {
            q[2] = theta;
            self.model.point_position(a, q).y - self.model.point_position(b, q).y
        };
        q[2] = match self.spec.touchdown {
            TouchdownOrder::FirstFoot => x.inclination,
            TouchdownOrder::BothAtOnce => {
                let (mut lo, mut hi) = self.fall.inclination;
                let (flo, fhi) = (height_difference(lo, &mut q), height_difference(hi, &mut q));
                if flo * fhi > 0.0 {
                    return None;
                }
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if flo * height_difference(mid, &mut q) <= 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                0.5 * (lo + hi)
            }
        };
        let p = self.model.point_position(a, &q);
        q[0] -= p.x;
        q[1] -= p.y;
        Some(q)
    }

    /// The cost of a candidate (feasibility at contact only).
    fn evaluate(&mut self, x: &Point) -> Option<Candidate> {
        self.evaluations += 1;
        let model = self.model;
        let info = model.info();
        let q = self.configuration(x)?;
        let mut infeasible = Vec::new();
        let (a, b) = self.feet;
        let both = self.spec.touchdown == TouchdownOrder::BothAtOnce;
        for (i, p) in info.points.iter().enumerate() {
            if i == a || (both && i == b) || p.role == PointRole::Marker {
                continue;
            }
            if model.point_position(i, &q).y < 1e-6 {
                infeasible.push(format!("`{}` touches at contact", p.name));
            }
        }
        // Joint speeds, then the base from the fall's momentum: A q̇ = m v,
        // a q̇ = 0 (3 rows in the base velocities).
        let mut qd = SVector::<f64, N>::zeros();
        for (j, &v) in info.joints.iter().zip(&x.speeds) {
            qd[j.coordinate] = v;
        }
        let rows: SMatrix<f64, 3, N> = {
            let mut r = SMatrix::<f64, 3, N>::zeros();
            r.fixed_rows_mut::<2>(0)
                .copy_from(&model.linear_momentum_rows(&q));
            r.fixed_rows_mut::<1>(2)
                .copy_from(&model.angular_momentum_row(&q));
            r
        };
        let m = info.mobile_mass;
        let target = nalgebra::Vector3::new(
            m * self.fall.com_velocity[0],
            m * self.fall.com_velocity[1],
            0.0,
        ) - rows * qd;
        let base = rows
            .fixed_columns::<3>(0)
            .into_owned()
            .lu()
            .solve(&target)?;
        for k in 0..3 {
            qd[k] = base[k];
        }
        // The impact: the touching feet and the joints at their stops.
        let (e_t, e_n) = self.fall.restitution;
        let mut constraints = vec![
            ImpactConstraint::contact(info.points[a].name, &model.point_jacobian(a, &q), e_n, e_t)
                .with_friction(self.fall.friction),
        ];
        if both {
            constraints.push(
                ImpactConstraint::contact(
                    info.points[b].name,
                    &model.point_jacobian(b, &q),
                    e_n,
                    e_t,
                )
                .with_friction(self.fall.friction),
            );
        }
        for j in info.joints {
            let c = j.coordinate;
            for (at, upper) in [
                (q[c] >= j.upper - 1e-9, true),
                (q[c] <= j.lower + 1e-9, false),
            ] {
                if at {
                    constraints.push(ImpactConstraint::joint_stop(j.name, c, upper));
                }
            }
        }
        let r = solve_impact(&model.mass_matrix(&q), &qd, &constraints).ok()?;
        let ke0 = model.kinetic_energy(&q, &qd);
        let ke1 = model.kinetic_energy(&q, &r.qd_plus);
        let mut impulses = Vec::new();
        let mut on_points = Vec::new();
        let mut tip_velocity_after = [0.0, 0.0];
        let mut tip_speed: f64 = 0.0;
        let feet: Vec<usize> = if both { vec![a, b] } else { vec![a] };
        for &f in &feet {
            let name = info.points[f].name;
            let p = r
                .impulse(name)
                .map_or(Vector2::zeros(), |p| Vector2::new(p[0], p[1]));
            impulses.push((name.to_string(), [p.x, p.y]));
            on_points.push((f, p));
            let v = model.point_jacobian(f, &q) * r.qd_plus;
            if v.norm() >= tip_speed {
                tip_speed = v.norm();
                tip_velocity_after = [v.x, v.y];
            }
        }
        let mut on_stops = Vec::new();
        for j in info.joints {
            if let Some(p) = r.impulse(j.name) {
                on_stops.push((j.coordinate, p[0]));
            }
        }
        let harmful = in_joint_impulses(model, &q, &(r.qd_plus - qd), &on_points, &on_stops)
            .map(|ji| {
                ji.joints
                    .iter()
                    .filter(|j| matches!(j.joint, JointType::Revolute { .. }))
                    .map(|j| j.child_axis.perpendicular.abs())
                    .sum::<f64>()
            })
            .unwrap_or(f64::INFINITY);
        // Stability: the COM over the feet (both: the middle; first foot:
        // the paper's index, 0 over the touching foot).
        let com = model.com_position(&q).x;
        let (xa, xb) = (model.point_position(a, &q).x, model.point_position(b, &q).x);
        let stability = if both {
            (com - 0.5 * (xa + xb)).abs() / (0.5 * (xb - xa).abs()).max(0.01)
        } else {
            (com - xa).abs() / (0.5 * (xb - xa).abs()).max(0.01)
        };
        let w = &self.spec.weights;
        let deviation: f64 = x
            .joints
            .iter()
            .zip(&self.reference)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            + q[2].powi(2);
        let com_after = (model.com_jacobian(&q) * r.qd_plus).norm();
        let cost = w.posture * deviation
            + w.com_velocity * com_after
            + w.stability * stability
            + w.tip_velocity * tip_speed
            + w.harmful_impulse * harmful
            + w.remaining_energy * ke1 / ke0.max(1e-12);
        Some(Candidate {
            q: q.as_slice().to_vec(),
            qd_minus: qd.as_slice().to_vec(),
            qd_plus: r.qd_plus.as_slice().to_vec(),
            impulses,
            tip_velocity_after,
            stability_index: stability,
            tip_speed,
            harmful_impulse: harmful,
            kinetic_energy_before: ke0,
            kinetic_energy_after: ke1,
            cost: if infeasible.is_empty() {
                cost
            } else {
                f64::INFINITY
            },
            infeasible,
        })
    }

    /// The candidate with the horizon simulated: infeasible if a protected
    /// point reaches the ground (or the run fails) within the horizon.
    fn feasible(&mut self, mut c: Candidate) -> Candidate {
        if !c.infeasible.is_empty() || !self.check_horizon {
            return c;
        }
        self.simulations += 1;
        let config = SimConfig {
            duration: self.spec.horizon,
            output_interval: self.spec.horizon,
            ..self.config.clone()
        };
        let q = SVector::<f64, N>::from_column_slice(&c.q);
        let qd = SVector::<f64, N>::from_column_slice(&c.qd_minus);
        let mut hold = HoldPosture {
            joints: self.model.info().joints.len(),
        };
        let (_, error) = simulate(
            self.model,
            &q,
            &qd,
            &config,
            self.surface,
            &mut hold,
            &mut Discard,
        );
        if let Some(e) = error {
            c.infeasible
                .push(format!("within {} s of the impact: {e}", self.spec.horizon));
        }
        c
    }
}
