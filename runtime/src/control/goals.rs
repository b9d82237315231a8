//! Goals of the semi-flat input generation (paper §2.4 "Goal functions",
//! Eq. 5/6; SPEC.md §7).
//!
//! A goal is a function g(q) of the configuration (or a contact force) with
//! a target g_d and an approach law. Differentiating `g(q) = g_d` twice
//! gives the goal's row in the accelerations (paper Eq. 6):
//!
//! ```text
//! T_d q̈ = a_d − J̇_d q̇        T_d = ∂g/∂q, J̇_d q̇ = (∂(T_d q̇)/∂q) q̇
//! ```
//!
//! with a_d from the approach law. T_d and J̇_d q̇ come from the generated
//! Jacobians and convective terms (no finite differences). A goal list is
//! ordered by priority: first = most important.
//!
//! Force goals (paper §3.2, Eq. 9 and 11): on a rigid closed contact the
//! force is a multiplier λ of the solve, and the goal is the row
//! `λ_axis = F_d`. On the deformable ground the force
//! `F = −Ks d^ei − C(p) v` of an anchored tip is a function of the state; its
//! time derivative is linear in q̈ through the damping term,
//!
//! ```text
//! Ḟ = −Ks ei |d|^(ei−1) v − C'(p) ṗ v − C(p) (J q̈ + J̇ q̇),   ṗ = −v_y,
//! ```
//!
//! so the goal is the row
//!
//! ```text
//! −C J_axis q̈ = Ḟ_d + Ks ei |d|^(ei−1) v_axis + C'(p) ṗ v_axis + C (J̇ q̇)_axis
//! ```
//!
//! with the target rate Ḟ_d = (F_d − F)/ts **(ours)**, ts the law's time
//! constant (see [`Law::force_time`]). Where the
//! tip is off the surface (open, unloaded, or at zero penetration where C = 0
//! and the row vanishes) a force goal becomes "reach the surface": tip height
//! → surface level, smooth (paper §3.2: "goal constraints on contact force
//! vector will force the leg tip to reach the surface if it detaches").

use nalgebra::{SMatrix, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::contact::Surface;
use crate::contact::deformable::{DeformableGround, cubic_step};
use crate::model::{Model, ModelInfo};

/// A component of a planar vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
pub enum Axis {
    /// Horizontal (forward).
    X,
    /// Vertical (up).
    Y,
}

impl Axis {
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
        }
    }
}

/// What a goal controls, as written in a scenario file (names, not indices).
///
/// The position-level quantities g(q) are also the speed goals: with the
/// [`Law::Rate`] law the target is the rate ġ (a point's horizontal speed,
/// a joint speed).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Quantity {
    /// A named point's x or y (a tip height is `Point(point: "...", axis: Y)`), m.
    Point { point: String, axis: Axis },
    /// A body's absolute angle, rad (a thigh "vertical" is 0 for cat7's legs).
    BodyAngle { body: String },
    /// The centre of mass's x or y, m.
    Com { axis: Axis },
    /// `COM_x − (weight_a · x_a + weight_b · x_b)`, m: the static stability
    /// goal "COM x → rear tip x + 20 % of the tip distance" is
    /// `a: "rear_tip", weight_a: 0.8, b: "front_tip", weight_b: 0.2`, target 0.
    ComXRelative {
        a: String,
        weight_a: f64,
        b: String,
        weight_b: f64,
    },
    /// A revolute joint's relative angle, rad.
    Joint { joint: String },
    /// The ground force on the robot at a tip, N (x or y); the target is in
    /// body weights (×[`ModelInfo::weight`]) when `body_weights` is true.
    ContactForce {
        point: String,
        axis: Axis,
        #[serde(default)]
        body_weights: bool,
    },
}

fn default_close() -> f64 {
    1e-6
}

/// An approach law (paper Eq. 6; SPEC.md §7). Time constants default to
/// the control delay h ("as fast as possible").
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub enum Law {
    /// Constant deceleration arriving with zero rate:
    /// `a_d = −u² / (2 (g_d − g))`. When not moving toward the target, or
    /// closer than `close` (in the goal's unit), falls back to
    /// [`Law::Timed`] with `fallback_ts` (default h) **(ours)**.
    Smooth {
        #[serde(default)]
        fallback_ts: Option<f64>,
        #[serde(default = "default_close")]
        close: f64,
    },
    /// Arrival in ts at constant acceleration:
    /// `a_d = 2 ((g_d − g) − u ts) / ts²` (ts = h: as fast as possible).
    Timed {
        #[serde(default)]
        ts: Option<f64>,
    },
    /// The target is a rate u_d: `a_d = (u_d − u) / ts`.
    Rate {
        #[serde(default)]
        ts: Option<f64>,
    },
}

/// Which formula a law used at one update.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum LawUsed {
    Smooth,
    /// The timed law, also as the smooth law's fallback.
    Timed,
    Rate,
    /// A force goal on an anchored tip: Ḟ_d = (F_d − F)/ts.
    ForceRate,
    /// A rigid contact force goal: λ = F_d.
    ForceDirect,
}

impl Law {
    /// The smooth approach (paper Eq. 6, first law).
    pub fn smooth() -> Self {
        Law::Smooth {
            fallback_ts: None,
            close: default_close(),
        }
    }

    /// The timed approach in `ts`; `None` = h.
    pub fn timed(ts: Option<f64>) -> Self {
        Law::Timed { ts }
    }

    /// The rate goal with time constant `ts`; `None` = h.
    pub fn rate(ts: Option<f64>) -> Self {
        Law::Rate { ts }
    }

    /// The law's time constant at control delay `h`.
    fn ts(&self, h: f64) -> f64 {
        match *self {
            Law::Smooth { fallback_ts, .. } => fallback_ts.unwrap_or(h),
            Law::Timed { ts } | Law::Rate { ts } => ts.unwrap_or(h),
        }
    }

    /// The time constant a force goal on the deformable ground approaches
    /// F_d with: Ḟ_d = (F_d − F)/ts (timed: ts; rate: ts; smooth: its
    /// fallback ts) **(ours)**. Default h.
    pub fn force_time(&self, h: f64) -> f64 {
        self.ts(h)
    }

    /// Desired acceleration a_d of a quantity at `value` moving at `rate`
    /// toward `target` (a rate for [`Law::Rate`]), paper Eq. 6.
    pub fn acceleration(&self, value: f64, rate: f64, target: f64, h: f64) -> (f64, LawUsed) {
        let timed = |ts: f64| 2.0 * ((target - value) - rate * ts) / (ts * ts);
        match *self {
            Law::Smooth { close, .. } => {
                let error = target - value;
                if error.abs() > close && rate * error > 0.0 {
                    (-rate * rate / (2.0 * error), LawUsed::Smooth)
                } else {
                    (timed(self.ts(h)), LawUsed::Timed)
                }
            }
            Law::Timed { .. } => (timed(self.ts(h)), LawUsed::Timed),
            Law::Rate { .. } => ((target - rate) / self.ts(h), LawUsed::Rate),
        }
    }

    fn check(&self, goal: &str) -> Result<(), GoalError> {
        let bad = |what: &str, v: f64| GoalError::BadNumber {
            goal: goal.to_string(),
            what: format!("{what} = {v}; expected a finite number > 0"),
        };
        let positive = |v: f64| v.is_finite() && v > 0.0;
        match *self {
            Law::Smooth { fallback_ts, close } => {
                if let Some(ts) = fallback_ts.filter(|t| !positive(*t)) {
                    return Err(bad("fallback_ts", ts));
                }
                if !(close.is_finite() && close >= 0.0) {
                    return Err(GoalError::BadNumber {
                        goal: goal.to_string(),
                        what: format!("close = {close}; expected a finite number ≥ 0"),
                    });
                }
            }
            Law::Timed { ts } | Law::Rate { ts } => {
                if let Some(ts) = ts.filter(|t| !positive(*t)) {
                    return Err(bad("ts", ts));
                }
            }
        }
        Ok(())
    }
}

/// One goal as written in a scenario file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSpec {
    /// Shown in records; default: made from the quantity.
    #[serde(default)]
    pub name: Option<String>,
    pub quantity: Quantity,
    /// g_d (a rate for [`Law::Rate`]; N or body weights for forces).
    pub target: f64,
    pub law: Law,
    /// When the goal applies (default: always).
    #[serde(default)]
    pub when: When,
    /// The target is relative to the quantity's value when the phase
    /// starts (ours): `target: 0.0, relative: true` holds a joint, a body
    /// angle or the COM where the phase finds it (kinematic quantities only).
    #[serde(default)]
    pub relative: bool,
}

/// When a goal applies (ours): in the air a robot cannot move its COM and
/// should hold the posture it lands in; on the ground it can.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
pub enum When {
    #[default]
    Always,
    /// While some contact tip touches the ground.
    OnGround,
    /// While no contact tip touches it.
    InAir,
}

impl When {
    /// Whether the goal applies with these contacts.
    pub fn holds(self, contacts: &[(usize, TipContact)]) -> bool {
        let touching = contacts.iter().any(|(_, c)| *c != TipContact::Open);
        match self {
            When::Always => true,
            When::OnGround => touching,
            When::InAir => !touching,
        }
    }
}

/// Why a goal spec does not fit a model.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GoalError {
    #[error("goal `{goal}`: unknown point `{name}`; the model has {known}")]
    UnknownPoint {
        goal: String,
        name: String,
        known: String,
    },
    #[error("goal `{goal}`: unknown joint `{name}`; the model has {known}")]
    UnknownJoint {
        goal: String,
        name: String,
        known: String,
    },
    #[error("goal `{goal}`: unknown body `{name}`; the model has {known}")]
    UnknownBody {
        goal: String,
        name: String,
        known: String,
    },
    #[error("goal `{goal}`: {what}")]
    BadNumber { goal: String, what: String },
    #[error("model `{0}` has no semi-flat controller (only generated models do)")]
    Unsupported(String),
    #[error(
        "goal `{goal}`: tip `{point}` is anchored on deformable ground, but no deformable ground was given"
    )]
    NoGround { goal: String, point: String },
}

/// A quantity with names resolved to indices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Resolved {
    Point {
        point: usize,
        axis: Axis,
    },
    BodyAngle {
        body: usize,
    },
    Com {
        axis: Axis,
    },
    ComXRelative {
        a: usize,
        weight_a: f64,
        b: usize,
        weight_b: f64,
    },
    /// Index in q.
    Joint {
        coordinate: usize,
    },
    ContactForce {
        point: usize,
        axis: Axis,
    },
}

/// A goal resolved against a model.
#[derive(Clone, Debug, PartialEq)]
pub struct Goal {
    pub name: String,
    pub quantity: Resolved,
    /// g_d; forces in N.
    pub target: f64,
    pub law: Law,
    pub when: When,
    /// The target is relative to the value when the phase starts; the
    /// controller adds that value once ([`Goal::anchor`]).
    pub relative: bool,
}

fn names(list: impl Iterator<Item = &'static str>) -> String {
    let v: Vec<String> = list.map(|n| format!("`{n}`")).collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

impl GoalSpec {
    /// The default name: made from the quantity.
    pub fn display_name(&self) -> String {
        if let Some(n) = &self.name {
            return n.clone();
        }
        match &self.quantity {
            Quantity::Point { point, axis } => format!("{point}_{}", axis.name()),
            Quantity::BodyAngle { body } => format!("{body}_angle"),
            Quantity::Com { axis } => format!("com_{}", axis.name()),
            Quantity::ComXRelative { a, b, .. } => format!("com_x_rel_{a}_{b}"),
            Quantity::Joint { joint } => joint.clone(),
            Quantity::ContactForce { point, axis, .. } => {
                format!("{point}_force_{}", axis.name())
            }
        }
    }

    /// Resolves the names against `info`; unknown names and bad numbers are errors.
    pub fn resolve(&self, info: &ModelInfo) -> Result<Goal, GoalError> {
        let goal = self.display_name();
        let point = |name: &str| {
            info.point_index(name)
                .ok_or_else(|| GoalError::UnknownPoint {
                    goal: goal.clone(),
                    name: name.to_string(),
                    known: names(info.points.iter().map(|p| p.name)),
                })
        };
        let finite = |what: &str, v: f64| {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(GoalError::BadNumber {
                    goal: goal.clone(),
                    what: format!("{what} = {v} is not finite"),
                })
            }
        };
        let mut target = finite("target", self.target)?;
        let quantity = match &self.quantity {
            Quantity::Point { point: p, axis } => Resolved::Point {
                point: point(p)?,
                axis: *axis,
            },
            Quantity::BodyAngle { body } => Resolved::BodyAngle {
                body: info
                    .bodies
                    .iter()
                    .position(|b| b.name == body)
                    .ok_or_else(|| GoalError::UnknownBody {
                        goal: goal.clone(),
                        name: body.clone(),
                        known: names(info.bodies.iter().map(|b| b.name)),
                    })?,
            },
            Quantity::Com { axis } => Resolved::Com { axis: *axis },
            Quantity::ComXRelative {
                a,
                weight_a,
                b,
                weight_b,
            } => Resolved::ComXRelative {
                a: point(a)?,
                weight_a: finite("weight_a", *weight_a)?,
                b: point(b)?,
                weight_b: finite("weight_b", *weight_b)?,
            },
            Quantity::Joint { joint } => Resolved::Joint {
                coordinate: info
                    .joint_index(joint)
                    .map(|j| info.joints[j].coordinate)
                    .ok_or_else(|| GoalError::UnknownJoint {
                        goal: goal.clone(),
                        name: joint.clone(),
                        known: names(info.joints.iter().map(|j| j.name)),
                    })?,
            },
            Quantity::ContactForce {
                point: p,
                axis,
                body_weights,
            } => {
                if *body_weights {
                    target *= info.weight();
                }
                Resolved::ContactForce {
                    point: point(p)?,
                    axis: *axis,
                }
            }
        };
        self.law.check(&goal)?;
        if self.relative && matches!(quantity, Resolved::ContactForce { .. }) {
            return Err(GoalError::BadNumber {
                goal,
                what: "`relative` targets apply to kinematic quantities, not to forces".into(),
            });
        }
        Ok(Goal {
            name: goal,
            quantity,
            target,
            law: self.law,
            when: self.when,
            relative: self.relative,
        })
    }
}

/// Resolves a goal list (priority order kept).
pub fn resolve_all(specs: &[GoalSpec], info: &ModelInfo) -> Result<Vec<Goal>, GoalError> {
    specs.iter().map(|s| s.resolve(info)).collect()
}

/// A tip's contact as the semi-flat solve sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TipContact {
    Open,
    /// Rigid ground, both rows closed: λ = [Fx, Fy] are unknowns.
    Pivot,
    /// Rigid ground, sliding: only the normal row is closed (λ = Fy).
    Slide,
    /// Deformable ground: a spring-damper anchored at `anchor`.
    Anchored {
        anchor: Vector2<f64>,
        loaded: bool,
    },
}

/// What a goal row needs besides the state.
#[derive(Clone, Copy, Debug)]
pub struct GoalContext<'a> {
    /// Control delay h, s.
    pub h: f64,
    /// Surface height, m (for "reach the surface").
    pub level: f64,
    /// The deformable ground's parameters, if the ground is deformable.
    pub ground: Option<&'a DeformableGround>,
    /// (point index, contact) of every contact tip.
    pub contacts: &'a [(usize, TipContact)],
}

impl GoalContext<'_> {
    pub fn contact(&self, point: usize) -> TipContact {
        self.contacts
            .iter()
            .find(|(p, _)| *p == point)
            .map_or(TipContact::Open, |(_, c)| *c)
    }
}

/// g(q), its rate ġ = T_d q̇, its row T_d and J̇_d q̇ at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics<const N: usize> {
    pub value: f64,
    pub rate: f64,
    pub jacobian: SMatrix<f64, 1, N>,
    pub convective: f64,
}

/// A goal's row in the semi-flat system at one update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GoalRow<const N: usize> {
    /// `jacobian · q̈ = rhs` (paper Eq. 6: T_d q̈ = a_d − J̇_d q̇; for a
    /// deformable force goal the Ḟ row of the module doc).
    Acceleration {
        jacobian: SMatrix<f64, 1, N>,
        rhs: f64,
        /// g now (F for a force goal).
        value: f64,
        /// ġ now (Ḟ_d for a force goal).
        rate: f64,
        law: LawUsed,
        /// A force goal turned into "tip height → surface".
        reaching_surface: bool,
    },
    /// `λ_axis` of the rigid contact at `point` = `rhs` (paper Eq. 9).
    Force { point: usize, axis: Axis, rhs: f64 },
    /// No row in this state (the tangential force of a sliding tip, which is
    /// zero by the slide model).
    NotApplicable { reason: &'static str },
}

/// g, ġ, T_d and J̇_d q̇ of a kinematic quantity; `None` for a force.
pub fn kinematics<M: Model<N>, const N: usize>(
    model: &M,
    quantity: &Resolved,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
) -> Option<Kinematics<N>> {
    let (value, jacobian, convective) = match *quantity {
        Resolved::Point { point, axis } => {
            let k = axis.index();
            (
                model.point_position(point, q)[k],
                model.point_jacobian(point, q).row(k).into_owned(),
                model.point_jdot_qd(point, q, qd)[k],
            )
        }
        Resolved::BodyAngle { body } => {
            let bodies = model.info().bodies.len();
            let mut angles = vec![0.0; bodies];
            let mut jacobians = vec![SMatrix::<f64, 3, N>::zeros(); bodies];
            let mut convective = vec![Vector3::zeros(); bodies];
            model.body_angles(q, &mut angles);
            model.body_jacobians(q, &mut jacobians);
            model.body_convective(q, qd, &mut convective);
            (
                angles[body],
                jacobians[body].row(2).into_owned(),
                convective[body][2],
            )
        }
        Resolved::Com { axis } => {
            let k = axis.index();
            (
                model.com_position(q)[k],
                model.com_jacobian(q).row(k).into_owned(),
                model.com_jdot_qd(q, qd)[k],
            )
        }
        Resolved::ComXRelative {
            a,
            weight_a,
            b,
            weight_b,
        } => {
            let value = model.com_position(q).x
                - weight_a * model.point_position(a, q).x
                - weight_b * model.point_position(b, q).x;
            let jacobian = model.com_jacobian(q).row(0)
                - model.point_jacobian(a, q).row(0) * weight_a
                - model.point_jacobian(b, q).row(0) * weight_b;
            let convective = model.com_jdot_qd(q, qd).x
                - weight_a * model.point_jdot_qd(a, q, qd).x
                - weight_b * model.point_jdot_qd(b, q, qd).x;
            (value, jacobian, convective)
        }
        Resolved::Joint { coordinate } => {
            let mut jacobian = SMatrix::<f64, 1, N>::zeros();
            jacobian[coordinate] = 1.0;
            (q[coordinate], jacobian, 0.0)
        }
        Resolved::ContactForce { .. } => return None,
    };
    Some(Kinematics {
        value,
        rate: (jacobian * qd)[0],
        jacobian,
        convective,
    })
}

impl Goal {
    /// Makes a relative target absolute with the quantity's value at this
    /// state (done once, when the goal's phase starts).
    pub fn anchor<M: Model<N>, const N: usize>(
        &mut self,
        model: &M,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) {
        if self.relative
            && let Some(k) = kinematics(model, &self.quantity, q, qd)
        {
            self.target += k.value;
            self.relative = false;
        }
    }

    /// The goal's row at state (q, q̇) (paper Eq. 6, 9, 11).
    pub fn row<M: Model<N>, const N: usize>(
        &self,
        model: &M,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        ctx: &GoalContext,
    ) -> Result<GoalRow<N>, GoalError> {
        if !self.when.holds(ctx.contacts) {
            return Ok(GoalRow::NotApplicable {
                reason: match self.when {
                    When::InAir => "applies in the air",
                    _ => "applies on the ground",
                },
            });
        }
        if let Some(k) = kinematics(model, &self.quantity, q, qd) {
            let (a, law) = self.law.acceleration(k.value, k.rate, self.target, ctx.h);
            return Ok(GoalRow::Acceleration {
                jacobian: k.jacobian,
                rhs: a - k.convective,
                value: k.value,
                rate: k.rate,
                law,
                reaching_surface: false,
            });
        }
        let Resolved::ContactForce { point, axis } = self.quantity else {
            unreachable!("kinematics covers every other quantity")
        };
        match ctx.contact(point) {
            TipContact::Pivot => Ok(GoalRow::Force {
                point,
                axis,
                rhs: self.target,
            }),
            TipContact::Slide if axis == Axis::Y => Ok(GoalRow::Force {
                point,
                axis,
                rhs: self.target,
            }),
            TipContact::Slide => Ok(GoalRow::NotApplicable {
                reason: "a sliding tip has no tangential force",
            }),
            TipContact::Anchored {
                anchor,
                loaded: true,
            } => {
                let ground = ctx.ground.ok_or_else(|| GoalError::NoGround {
                    goal: self.name.clone(),
                    point: model.info().points[point].name.to_string(),
                })?;
                match force_rate_row(model, ground, anchor, point, axis, q, qd) {
                    Some(r) => {
                        let rate = (self.target - r.force) / self.law.force_time(ctx.h);
                        Ok(GoalRow::Acceleration {
                            jacobian: r.jacobian,
                            rhs: rate + r.rhs_offset,
                            value: r.force,
                            rate,
                            law: LawUsed::ForceRate,
                            reaching_surface: false,
                        })
                    }
                    None => self.reach_surface(model, point, q, qd, ctx),
                }
            }
            TipContact::Open | TipContact::Anchored { loaded: false, .. } => {
                self.reach_surface(model, point, q, qd, ctx)
            }
        }
    }

    /// "Reach the surface": tip height → level, smooth (with this goal's
    /// fallback time if its law is smooth, else h).
    fn reach_surface<M: Model<N>, const N: usize>(
        &self,
        model: &M,
        point: usize,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        ctx: &GoalContext,
    ) -> Result<GoalRow<N>, GoalError> {
        let law = match self.law {
            Law::Smooth { .. } => self.law,
            _ => Law::smooth(),
        };
        let quantity = Resolved::Point {
            point,
            axis: Axis::Y,
        };
        let k = kinematics(model, &quantity, q, qd).expect("a point is kinematic");
        let (a, used) = law.acceleration(k.value, k.rate, ctx.level, ctx.h);
        Ok(GoalRow::Acceleration {
            jacobian: k.jacobian,
            rhs: a - k.convective,
            value: k.value,
            rate: k.rate,
            law: used,
            reaching_surface: true,
        })
    }
}

/// The Ḟ row of an anchored tip: `jacobian · q̈ = Ḟ + rhs_offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceRateRow<const N: usize> {
    /// F_axis now, N (before the no-pulling rule).
    pub force: f64,
    /// −C(p) J_axis.
    pub jacobian: SMatrix<f64, 1, N>,
    /// Ks ei |d|^(ei−1) v_axis + C'(p) ṗ v_axis + C(p) (J̇ q̇)_axis.
    pub rhs_offset: f64,
}

/// The time derivative of the deformable ground's force (paper Eq. 11) on
/// one axis as a row in q̈: `Ḟ = jacobian · q̈ − rhs_offset`. `None` where the
/// damping vanishes (the tip at or above the surface), since Ḟ does not
/// depend on q̈ there.
pub fn force_rate_row<M: Model<N>, const N: usize>(
    model: &M,
    ground: &DeformableGround,
    anchor: Vector2<f64>,
    point: usize,
    axis: Axis,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
) -> Option<ForceRateRow<N>> {
    let k = axis.index();
    let position = model.point_position(point, q);
    let jac = model.point_jacobian(point, q);
    let v = jac * qd;
    let penetration = ground.level - position.y;
    let c = ground.damping * cubic_step(penetration, ground.damping_depth);
    if c <= 0.0 {
        return None;
    }
    let s = (penetration / ground.damping_depth).clamp(0.0, 1.0);
    let dc_dp = if s > 0.0 && s < 1.0 {
        ground.damping * 6.0 * s * (1.0 - s) / ground.damping_depth
    } else {
        0.0
    };
    let p_dot = -v.y;
    let d = (position - anchor)[k];
    let ei = ground.exponent;
    let spring_slope = ground.stiffness * ei * d.abs().powf(ei - 1.0);
    let spring_slope = if spring_slope.is_finite() {
        spring_slope
    } else {
        0.0
    };
    let force = ground.anchored_force(anchor, position, v).force[k];
    Some(ForceRateRow {
        force,
        jacobian: jac.row(k) * -c,
        rhs_offset: spring_slope * v[k]
            + dc_dp * p_dot * v[k]
            + c * model.point_jdot_qd(point, q, qd)[k],
    })
}
