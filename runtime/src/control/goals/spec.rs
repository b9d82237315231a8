//! A goal as a scenario file writes it ([`GoalSpec`]: quantity, target,
//! approach law of paper Eq. 6, when it applies), and resolved against a
//! model ([`Goal`]: names turned into indices).

use serde::{Deserialize, Serialize};

use crate::control::goals::TipContact;
use crate::model::{ModelInfo, PointRole};
use crate::numerics::Axis;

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
/// should hold the posture it lands in; on the ground it can; with one
/// foot down the other should come down before the body is stopped.
#[derive(Clone, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
pub enum When {
    #[default]
    Always,
    /// While some contact tip touches the ground.
    OnGround,
    /// While no contact tip touches it.
    InAir,
    /// While every `closed` tip touches the ground and every `open` one is
    /// off it: `Contacts(closed: ["rear_tip", "front_tip"])` is standing
    /// on both pairs of feet; `Contacts(closed: ["front_tip"], open:
    /// ["rear_tip"])` is the front pair down, the rear still to put down.
    Contacts {
        #[serde(default)]
        closed: Vec<String>,
        #[serde(default)]
        open: Vec<String>,
    },
}

/// [`When`] with its tip names resolved to point indices.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Applies {
    #[default]
    Always,
    OnGround,
    InAir,
    Contacts {
        closed: Vec<usize>,
        open: Vec<usize>,
    },
}

impl Applies {
    /// Whether the goal applies with these contacts.
    pub fn holds(&self, contacts: &[(usize, TipContact)]) -> bool {
        let closed = |p: &usize| {
            contacts
                .iter()
                .any(|(q, c)| q == p && *c != TipContact::Open)
        };
        let touching = contacts.iter().any(|(_, c)| *c != TipContact::Open);
        match self {
            Applies::Always => true,
            Applies::OnGround => touching,
            Applies::InAir => !touching,
            Applies::Contacts { closed: c, open } => {
                c.iter().all(closed) && !open.iter().any(closed)
            }
        }
    }

    /// Why a goal that does not apply has no row.
    pub fn reason(&self) -> &'static str {
        match self {
            Applies::Always => "applies always",
            Applies::OnGround => "applies on the ground",
            Applies::InAir => "applies in the air",
            Applies::Contacts { .. } => "applies with other tips on the ground",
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
    pub when: Applies,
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
        let tips = |list: &[String]| -> Result<Vec<usize>, GoalError> {
            list.iter()
                .map(|n| {
                    let p = point(n)?;
                    if info.points[p].role != PointRole::Tip {
                        return Err(GoalError::BadNumber {
                            goal: goal.clone(),
                            what: format!(
                                "`when`: `{n}` is not a contact tip; the model's tips are {}",
                                names(
                                    info.points
                                        .iter()
                                        .filter(|p| p.role == PointRole::Tip)
                                        .map(|p| p.name)
                                )
                            ),
                        });
                    }
                    Ok(p)
                })
                .collect()
        };
        let when = match &self.when {
            When::Always => Applies::Always,
            When::OnGround => Applies::OnGround,
            When::InAir => Applies::InAir,
            When::Contacts { closed, open } => {
                if closed.is_empty() && open.is_empty() {
                    return Err(GoalError::BadNumber {
                        goal,
                        what: "`when: Contacts` names no tip (give `closed` or `open`)".into(),
                    });
                }
                Applies::Contacts {
                    closed: tips(closed)?,
                    open: tips(open)?,
                }
            }
        };
        Ok(Goal {
            name: goal,
            quantity,
            target,
            law: self.law,
            when,
            relative: self.relative,
        })
    }
}

/// Resolves a goal list (priority order kept).
pub fn resolve_all(specs: &[GoalSpec], info: &ModelInfo) -> Result<Vec<Goal>, GoalError> {
    specs.iter().map(|s| s.resolve(info)).collect()
}
