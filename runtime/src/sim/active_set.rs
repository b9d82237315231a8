//! Deciding the modes at an event (SPEC.md §5): every candidate contact and
//! limit at once.
//!
//! At an event the crossed functions only say that something may change.
//! [`Sim::settle`] then (1) applies one impact
//! ([`crate::sim::impact`], paper Eq. 3 as a complementarity problem) if any
//! touching tip moves into the ground or any joint at a stop moves outward,
//! and (2) solves one acceleration-level complementarity problem over the
//! touching rigid tips (`λ_n ≥ 0 ⟂ a_n ≥ 0`, Coulomb friction, sliding
//! tips with `λ_t = −μ λ_n sign(v_t)`), the joints at their stops and, with
//! `speed_limit: Constraint`, the joints at their speed limits — with the
//! same drift-correction terms as the flow, so the solution is the flow's.
//! Its statuses are the new modes. When no assignment is consistent
//! (Painlevé-type inconsistency) the touching tips get a tangential impact
//! and the problem is solved again; if it still has no solution the speed
//! limits' switching constraints yield (the motor model gives way before
//! the contacts do); in the last round, the nearest assignment that is
//! consistent but for rows released into their constraint is taken
//! ([`released_rows`], a `painleve_release` event counted in the
//! summary's `painleve_releases`: their arrival's impact resolves the
//! case); releasing every row qualifies unless a contact is held, so the
//! error naming the rows (never a loop) is left for held contacts and
//! dependent rows. Each failed round is a `painleve` event. The deformable ground's
//! switches (anchor, leave, slip, stick) are explicit mode changes
//! done in [`Sim::handle`] before settling.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector, SMatrix, Vector2};

use crate::contact::{Friction, Touchdown};
use crate::dynamics::complementarity::NO_SLIP_FALLBACK;
use crate::dynamics::complementarity::{
    ContactRows, ContactStatus, Guess, Inconsistent, LimitRow, Problem, Row, Solution, Tangential,
};
use crate::model::Model;
use crate::sim::events::{EventKind, SPEED_MARGIN};
use crate::sim::flow::{ContactMode, JointMode, Modes, Stabilization};
use crate::sim::simulate::{POSITION_TOLERANCE, SimError, TANGENTIAL_REST, VELOCITY_TOLERANCE};

use super::simulate::Sim;

/// Rounds of impact and acceleration solve at one instant.
const MAX_ROUNDS: usize = 4;

/// In the last round, the least violating assignment is taken when its
/// relative violation is within this (and recorded as the run's
/// complementarity residual): rounding, not a missing solution. Measured
/// cases: a sliding rear tip beside a pivoting front one (μ = 0.8, a
/// re-levelled 1 m fall with the chest 10° nose up) whose every
/// assignment misses the strict
/// [`crate::dynamics::complementarity::TOLERANCE`] by 2–7e-8 for 0.2 ms;
/// the drop matrix's 0.3 m, 60°, μ = 0.8 run under the servo hold, 5e-7
/// (test `drops::a_contact_set_consistent_to_rounding_is_taken`). Taken in
/// every round instead, it ends two drop-matrix runs later with no
/// consistent set at all (violations 0.12 and 0.17); it is taken in the
/// first round only at a sliding tip's lift-off ([`Sim::settle_with`]).
const ROUNDING_VIOLATION: f64 = 1e-6;

/// The rows a [`Problem::solve_releasing`] solution releases into their
/// constraint (separated tips and inactive limits with w < 0): in a
/// Painlevé case no assignment fits, and the last round takes the nearest
/// one that is consistent but for such rows, so that they arrive and their
/// impact (paper Eq. 3, inside the cone) resolves the case at the velocity
/// level, as time-stepping schemes do (Stewart, SIAM Review 2000) (ours).
/// Measured: landings under goal sets we tried, a front tip sliding under
/// λ_n ≈ 20 N whose every assignment failed by 5e-6 … 1.8e-2 in every
/// round (test
/// `landing::a_painleve_case_no_round_resolves_is_released_into_its_impact`),
/// and a drop-matrix run whose front knee's stop would have to pull
/// (7e-3), each resolved by one release.
fn released_rows(s: &Solution) -> Vec<Row> {
    let tips = s
        .contacts
        .iter()
        .enumerate()
        .filter(|(_, c)| c.status == ContactStatus::Separated && c.normal_value < 0.0)
        .map(|(k, _)| Row::ContactNormal(k));
    let limits = s
        .limits
        .iter()
        .enumerate()
        .filter(|(_, l)| !l.active && l.value < 0.0)
        .map(|(k, _)| Row::Limit(k));
    tips.chain(limits).collect()
}

/// A limit row of the acceleration problem: which joint, and what holds it.
#[derive(Clone, Copy, Debug)]
enum Limit {
    Stop { joint: usize, upper: bool },
    Speed { joint: usize, positive: bool },
}

/// Candidates of one instant's impact: (tip, e_t, e_n, arriving) and
/// (joint, upper, arriving).
pub(super) struct ImpactCandidates {
    pub(super) tips: Vec<(usize, f64, f64, bool)>,
    pub(super) stops: Vec<(usize, bool, bool)>,
    /// Tips whose impact sticks whatever the cone (μ = ∞): the jammed ones.
    pub(super) sticking: Vec<usize>,
}

impl ImpactCandidates {
    fn arriving(&self) -> bool {
        self.tips.iter().any(|t| t.3) || self.stops.iter().any(|s| s.2)
    }
}

impl<M: Model<N>, const N: usize> Sim<'_, M, N> {
    /// Applies the events crossed at this instant, then settles.
    pub(super) fn handle(&mut self, kinds: &[EventKind]) -> Result<(), SimError> {
        for &kind in kinds {
            if let EventKind::Crash(p) = kind {
                let point = self.system.info.points[p].name.to_string();
                let height = self.system.model.point_position(p, &self.x.q).y
                    - self.system.surface.map_or(0.0, |s| s.level());
                let speed = (self.system.model.point_jacobian(p, &self.x.q) * self.x.qd).y;
                let mut values = BTreeMap::new();
                values.insert("height", height);
                values.insert("speed", -speed);
                self.emit(kind.name(), point.clone(), values, None)?;
                return Err(SimError::Crash {
                    t: self.t,
                    point,
                    speed: -speed,
                });
            }
        }
        let mut at_rest = Vec::new();
        let mut jammed = Vec::new();
        for &kind in kinds {
            match kind {
                EventKind::Saturation(j) => {
                    let mut values = BTreeMap::new();
                    values.insert("torque", self.flow.demanded[j]);
                    self.emit(kind.name(), self.joint_name(j).into(), values, None)?;
                }
                EventKind::Touchdown(i) if !self.rigid() => self.anchor(i)?,
                EventKind::Leave(i) => {
                    self.release_anchor(i);
                    self.modes.contacts[i] = ContactMode::Open;
                    self.emit(kind.name(), self.tip_name(i), BTreeMap::new(), None)?;
                }
                EventKind::Slip(i) | EventKind::Stick(i) if !self.rigid() => {
                    self.anchored_friction(i, matches!(kind, EventKind::Slip(_)))?
                }
                EventKind::Stick(i) => at_rest.push(i),
                EventKind::Jam(i) => {
                    let mut values = BTreeMap::new();
                    values.insert("normal_force", self.flow.tips[i].normal);
                    values.insert("tangential_speed", self.tip_velocity(i).x);
                    self.emit(kind.name(), self.tip_name(i), values, None)?;
                    jammed.push(i);
                }
                // Rigid contacts, stops and speed limits: settling decides.
                _ => {}
            }
        }
        self.refresh()?;
        // A sliding tip whose normal force reached zero: a grazing
        // lift-off, where sliding on and lifting off can both miss
        // consistency by rounding.
        let grazing = kinds.iter().any(|k| {
            matches!(k, EventKind::Liftoff(i) if matches!(self.modes.contacts[*i], ContactMode::Slide { .. }))
        });
        self.settle_with(&at_rest, &jammed, grazing)
    }

    pub(super) fn rigid(&self) -> bool {
        self.system
            .surface
            .is_some_and(|s| matches!(s.touchdown(1.0), Touchdown::Impact { .. }))
    }

    /// A tip reaching the deformable ground is anchored there (no impulse).
    fn anchor(&mut self, i: usize) -> Result<(), SimError> {
        let surface = self.system.surface.expect("touchdown needs a surface");
        let p = self.system.tips[i];
        let position = self.system.model.point_position(p, &self.x.q);
        let v = self.tip_velocity(i);
        self.modes.contacts[i] = ContactMode::Anchored {
            anchor: Vector2::new(position.x, surface.level()),
            sliding: None,
        };
        let mut values = BTreeMap::new();
        values.insert("normal_speed", -v.y);
        values.insert("tangential_speed", v.x);
        self.emit("touchdown", self.tip_name(i), values, None)
    }

    /// An anchored tip starts sliding (its tangential force reached μ F_n:
    /// the tangential spring's energy is released) or stops sliding (it
    /// re-anchors where it is, with an unstretched tangential spring).
    fn anchored_friction(&mut self, i: usize, slip: bool) -> Result<(), SimError> {
        let ContactMode::Anchored { anchor, .. } = self.modes.contacts[i] else {
            return Ok(());
        };
        let tip = self.flow.tips[i];
        let surface = self.system.surface.expect("anchored needs a surface");
        let (anchor, sliding) = if slip {
            let f = surface.anchored_force(anchor, tip.position, tip.velocity);
            self.released_elastic += f.tangential_energy;
            (anchor, Some(slide_direction(tip.velocity.x, f.force.x)))
        } else {
            (Vector2::new(tip.position.x, anchor.y), None)
        };
        self.modes.contacts[i] = ContactMode::Anchored { anchor, sliding };
        let mut values = BTreeMap::new();
        values.insert("tangential_speed", tip.velocity.x);
        values.insert("normal_force", tip.normal);
        let kind = if slip { "slip" } else { "stick" };
        self.emit(kind, self.tip_name(i), values, None)
    }

    /// Makes the modes consistent with the state: impacts, then one
    /// acceleration-level complementarity problem (see the module doc).
    /// `at_rest`: tips whose tangential speed has just crossed zero;
    /// `jammed`: sliding tips that get a sticking tangential impact in the
    /// first round ([`EventKind::Jam`]).
    pub(super) fn settle(&mut self, at_rest: &[usize], jammed: &[usize]) -> Result<(), SimError> {
        self.settle_with(at_rest, jammed, false)
    }

    /// [`Sim::settle`]; `grazing`: the event is a sliding tip's lift-off,
    /// where an assignment consistent to rounding is taken in the first
    /// round already (the cone-bound impact of a Painlevé round would leave
    /// the tip sliding into the same lift-off microseconds later, a chatter).
    fn settle_with(
        &mut self,
        at_rest: &[usize],
        jammed: &[usize],
        grazing: bool,
    ) -> Result<(), SimError> {
        let before = self.modes.clone();
        let mut announced = vec![false; self.modes.contacts.len()];
        let mut failure = None;
        for round in 0..MAX_ROUNDS {
            let candidates = if round == 0 {
                let mut c = self.impact_candidates(|i| jammed.contains(&i));
                c.sticking = jammed.to_vec();
                c
            } else {
                self.impact_candidates(|_| true)
            };
            if candidates.arriving() {
                for &(i, .., arriving) in &candidates.tips {
                    announced[i] |= arriving && before.contacts[i] == ContactMode::Open;
                }
                self.impact(&candidates, &before)?;
            }
            self.servo_modes();
            // Last resort: the motor's speed limit yields (it is a motor
            // model, not a contact; the joint runs free until its next
            // event).
            let speed_limits = round + 2 < MAX_ROUNDS;
            let last = round + 1 == MAX_ROUNDS;
            let rounding = last || (round == 0 && grazing);
            match self.decide_modes(at_rest, speed_limits, rounding, last) {
                Ok(released) => {
                    if let Some(rows) = released {
                        self.summary.painleve_releases += 1;
                        let mut values = BTreeMap::new();
                        values.insert("round", round as f64);
                        self.emit("painleve_release", rows, values, None)?;
                    }
                    self.refresh()?;
                    return self.announce(&before, &announced);
                }
                Err(failed) => {
                    let (inconsistent, names) = *failed;
                    let mut values = BTreeMap::new();
                    values.insert("violation", inconsistent.violation);
                    values.insert("round", round as f64);
                    self.emit("painleve", names.clone(), values, None)?;
                    failure = Some((inconsistent.violation, names));
                }
            }
        }
        let (violation, rows) = failure.expect("a failed round");
        Err(SimError::ActiveSet {
            t: self.t,
            rounds: MAX_ROUNDS,
            rows,
            violation,
        })
    }

    /// Tips on the rigid ground and joints at their stops that an impact
    /// at this instant involves. Touching tips that slide and that
    /// `tangential` names count as arriving (the tangential impact of a
    /// Painlevé case).
    pub(super) fn impact_candidates(&self, tangential: impl Fn(usize) -> bool) -> ImpactCandidates {
        let mut tips = Vec::new();
        if let Some(surface) = self.system.surface.filter(|_| self.rigid()) {
            for (i, mode) in self.modes.contacts.iter().enumerate() {
                let p = self.system.tips[i];
                let height = self.system.model.point_position(p, &self.x.q).y - surface.level();
                let closed = mode.is_closed_rigid();
                if !closed && height > POSITION_TOLERANCE {
                    continue;
                }
                let v = self.tip_velocity(i);
                if v.y < -VELOCITY_TOLERANCE {
                    let (e_t, e_n) = match surface.touchdown(-v.y) {
                        Touchdown::Impact { tangential, normal } => (tangential, normal),
                        Touchdown::Anchor => (0.0, 0.0),
                    };
                    tips.push((i, e_t, e_n, true));
                } else if closed || v.y <= VELOCITY_TOLERANCE {
                    let sliding = tangential(i) && v.x.abs() > TANGENTIAL_REST;
                    tips.push((i, 0.0, 0.0, sliding));
                }
            }
        }
        let mut stops = Vec::new();
        if self.config.joint_stops {
            for (j, joint) in self.system.info.joints.iter().enumerate() {
                let (q, qd) = (self.x.q[joint.coordinate], self.x.qd[joint.coordinate]);
                for upper in [true, false] {
                    let (at, outward) = if upper {
                        (q >= joint.upper - POSITION_TOLERANCE, qd)
                    } else {
                        (q <= joint.lower + POSITION_TOLERANCE, -qd)
                    };
                    let held = self.modes.joints[j] == JointMode::AtStop { upper };
                    if at && (outward > VELOCITY_TOLERANCE) {
                        stops.push((j, upper, true));
                    } else if at && (held || outward >= -VELOCITY_TOLERANCE) {
                        stops.push((j, upper, false));
                    }
                }
            }
        }
        ImpactCandidates {
            tips,
            stops,
            sticking: Vec::new(),
        }
    }

    /// The acceleration-level complementarity problem over the touching
    /// rigid tips and the joints at their limits; sets the modes from its
    /// solution, and returns the names of the rows it released into their
    /// constraint when `last_round` had to ([`released_rows`]). On
    /// failure, the error and the names of the failing rows.
    fn decide_modes(
        &mut self,
        at_rest: &[usize],
        speed_limits: bool,
        take_rounding: bool,
        last_round: bool,
    ) -> Result<Option<String>, Box<(Inconsistent, String)>> {
        let Stabilization {
            velocity_gain: kv,
            position_gain: kp,
        } = self.system.stabilization;
        let model = self.system.model;
        let (q, qd) = (self.x.q, self.x.qd);
        let applied = self
            .system
            .applied(self.t, &self.x, &self.modes, &self.schedule);
        let mass = DMatrix::from_column_slice(N, N, applied.mass.as_slice());
        let free = match applied.mass.cholesky() {
            Some(c) => DVector::from_column_slice(c.solve(&applied.forces).as_slice()),
            None => {
                let e = Inconsistent {
                    tried: 0,
                    rows: Vec::new(),
                    violation: f64::INFINITY,
                    best: None,
                };
                return Err(Box::new((e, "mass matrix".into())));
            }
        };
        let friction = self
            .system
            .surface
            .map_or(Friction::NoSlip, |s| s.friction());
        let level = self.system.surface.map_or(0.0, |s| s.level());
        let mut tips = Vec::new();
        let mut contacts = Vec::new();
        let mut guess = Guess {
            contacts: Vec::new(),
            limits: Vec::new(),
        };
        if self.rigid() {
            for (i, mode) in self.modes.contacts.iter().enumerate() {
                let p = self.system.tips[i];
                let position = model.point_position(p, &q);
                let jac: SMatrix<f64, 2, N> = model.point_jacobian(p, &q);
                let v = jac * qd;
                let touching = mode.is_closed_rigid() || position.y - level <= POSITION_TOLERANCE;
                if !touching || v.y.abs() > VELOCITY_TOLERANCE {
                    continue;
                }
                let jdot = model.point_jdot_qd(p, &q, &qd);
                let anchor_x = match mode {
                    ContactMode::Pivot { anchor } => anchor.x,
                    _ => position.x,
                };
                let tangential = if at_rest.contains(&i) || v.x.abs() <= TANGENTIAL_REST {
                    Tangential::Free
                } else {
                    Tangential::Sliding(v.x.signum())
                };
                // μ = ∞ cannot slide: a tip an impact left slipping slips
                // freely until it stops, then sticks.
                let friction = match (friction, tangential) {
                    (Friction::NoSlip, Tangential::Sliding(_)) => {
                        Friction::Coulomb(NO_SLIP_FALLBACK)
                    }
                    (f, _) => f,
                };
                guess.contacts.push(match (*mode, tangential) {
                    (_, Tangential::Sliding(s)) => ContactStatus::Slide(s),
                    (ContactMode::Slide { direction, .. }, _) if friction.coefficient() > 0.0 => {
                        ContactStatus::Slide(direction)
                    }
                    _ if friction.coefficient() == 0.0 => ContactStatus::Slide(1.0),
                    _ => ContactStatus::Stick,
                });
                contacts.push(ContactRows {
                    normal: DVector::from_iterator(N, jac.row(1).iter().copied()),
                    tangent: DVector::from_iterator(N, jac.row(0).iter().copied()),
                    normal_offset: jdot.y + kv * v.y + kp * (position.y - level),
                    tangent_offset: jdot.x + kv * v.x + kp * (position.x - anchor_x),
                    friction,
                    tangential,
                    held: false,
                });
                tips.push((i, position));
            }
        }
        let mut limits = Vec::new();
        let mut rows = Vec::new();
        for (j, joint) in self.system.info.joints.iter().enumerate() {
            let c = joint.coordinate;
            let limit = self.limit_at(j, q[c], qd[c]);
            let Some(limit) = limit.filter(|l| speed_limits || matches!(l, Limit::Stop { .. }))
            else {
                continue;
            };
            let (sign, offset) = match limit {
                Limit::Stop { upper, .. } => {
                    let outward = if upper { 1.0 } else { -1.0 };
                    let stop = self.system.stop_angle(j, upper);
                    (outward, -outward * (kv * qd[c] + kp * (q[c] - stop)))
                }
                Limit::Speed { positive, .. } => {
                    let s = if positive { 1.0 } else { -1.0 };
                    (s, -s * kv * (qd[c] - s * joint.max_speed))
                }
            };
            let mut row = DVector::zeros(N);
            row[c] = -sign;
            rows.push(LimitRow { row, offset });
            limits.push(limit);
            guess.limits.push(true);
        }
        let problem = Problem {
            mass,
            free,
            contacts,
            limits: rows,
            bilateral: Vec::new(),
        };
        let mut released = None;
        let solution = match problem.solve(&guess) {
            Ok(s) => s,
            Err(Inconsistent {
                violation,
                best: Some(best),
                ..
            }) if take_rounding && violation <= ROUNDING_VIOLATION => Solution {
                residual: best.residual.max(violation),
                ..*best
            },
            Err(e) => {
                let release = last_round.then(|| problem.solve_releasing(&guess).ok());
                let Some(Some(s)) = release else {
                    let names = self.row_names(&e.rows, &tips, &limits);
                    return Err(Box::new((e, names)));
                };
                released = Some(self.row_names(&released_rows(&s), &tips, &limits));
                s
            }
        };
        let s = &mut self.summary;
        s.max_complementarity_residual = s.max_complementarity_residual.max(solution.residual);
        self.set_modes(&solution, &tips, &limits, level);
        Ok(released)
    }

    /// The limit that holds joint `j` now, if any: a stop it rests at, or
    /// (with `speed_limit: Constraint`) the speed limit it runs at.
    fn limit_at(&self, j: usize, q: f64, qd: f64) -> Option<Limit> {
        let joint = &self.system.info.joints[j];
        if self.config.joint_stops {
            for upper in [true, false] {
                let (at, outward) = if upper {
                    (q >= joint.upper - POSITION_TOLERANCE, qd)
                } else {
                    (q <= joint.lower + POSITION_TOLERANCE, -qd)
                };
                if at && outward.abs() <= VELOCITY_TOLERANCE {
                    return Some(Limit::Stop { joint: j, upper });
                }
            }
        }
        let speed_limited = self.switches.speed_limit_constraint;
        // A joint an impact slowed by less than the resting speed stays at
        // its limit (no Zeno cycle of release and reach).
        let kept = matches!(self.modes.joints[j], JointMode::AtSpeed { positive } if positive == (qd > 0.0))
            && qd.abs() >= joint.max_speed - self.config.stop_resting_speed;
        if speed_limited && (kept || qd.abs() >= joint.max_speed - VELOCITY_TOLERANCE) {
            return Some(Limit::Speed {
                joint: j,
                positive: qd > 0.0,
            });
        }
        None
    }

    /// The modes of a consistent solution.
    fn set_modes(
        &mut self,
        solution: &crate::dynamics::complementarity::Solution,
        tips: &[(usize, Vector2<f64>)],
        limits: &[Limit],
        level: f64,
    ) {
        let mut modes = Modes {
            contacts: self.modes.contacts.clone(),
            joints: vec![JointMode::Free; self.modes.joints.len()],
            servos: self.modes.servos.clone(),
        };
        if self.rigid() {
            for m in modes.contacts.iter_mut() {
                *m = ContactMode::Open;
            }
        }
        for (&(i, position), outcome) in tips.iter().zip(&solution.contacts) {
            modes.contacts[i] = match (outcome.status, self.modes.contacts[i]) {
                (ContactStatus::Separated, _) => ContactMode::Open,
                (ContactStatus::Stick, ContactMode::Pivot { anchor }) => {
                    ContactMode::Pivot { anchor }
                }
                (ContactStatus::Stick, _) => ContactMode::Pivot {
                    anchor: Vector2::new(position.x, level),
                },
                (ContactStatus::Slide(s), _) => ContactMode::Slide {
                    height: level,
                    direction: s,
                },
            };
        }
        for (limit, outcome) in limits.iter().zip(&solution.limits) {
            if !outcome.active {
                continue;
            }
            match *limit {
                Limit::Stop { joint, upper } => modes.joints[joint] = JointMode::AtStop { upper },
                Limit::Speed { joint, positive } => {
                    modes.joints[joint] = JointMode::AtSpeed { positive }
                }
            }
        }
        self.modes = modes;
    }

    /// Names of the rows of a failed problem, for its error.
    fn row_names(&self, rows: &[Row], tips: &[(usize, Vector2<f64>)], limits: &[Limit]) -> String {
        let names: Vec<String> = rows
            .iter()
            .map(|r| match *r {
                Row::ContactNormal(k) => format!("{}_normal", self.tip_name(tips[k].0)),
                Row::ContactTangent(k) => format!("{}_tangent", self.tip_name(tips[k].0)),
                Row::Limit(k) => match limits[k] {
                    Limit::Stop { joint, .. } => format!("{}_stop", self.joint_name(joint)),
                    Limit::Speed { joint, .. } => format!("{}_speed", self.joint_name(joint)),
                },
            })
            .collect();
        names.join(", ")
    }

    /// Events for what changed between `before` and the settled modes.
    fn announce(&mut self, before: &Modes, announced: &[bool]) -> Result<(), SimError> {
        for (i, &announced) in announced.iter().enumerate() {
            let (old, new) = (before.contacts[i], self.modes.contacts[i]);
            let kind = match (old, new) {
                (ContactMode::Open, ContactMode::Pivot { .. } | ContactMode::Slide { .. }) => {
                    (!announced).then_some("touchdown")
                }
                (ContactMode::Pivot { .. } | ContactMode::Slide { .. }, ContactMode::Open) => {
                    Some("liftoff")
                }
                (ContactMode::Pivot { .. }, ContactMode::Slide { .. }) => Some("slip"),
                (ContactMode::Slide { .. }, ContactMode::Pivot { .. }) => Some("stick"),
                (
                    ContactMode::Slide { direction: a, .. },
                    ContactMode::Slide { direction: b, .. },
                ) if a != b => Some("slip"),
                _ => None,
            };
            if let Some(kind) = kind {
                let v = self.tip_velocity(i);
                let tip = self.flow.tips[i];
                let mut values = BTreeMap::new();
                values.insert("normal_speed", -v.y);
                values.insert("tangential_speed", v.x);
                values.insert("normal_force", tip.force.y);
                values.insert("tangential_force", tip.force.x);
                self.emit(kind, self.tip_name(i), values, None)?;
            }
        }
        for j in 0..before.joints.len() {
            let (old, new) = (before.joints[j], self.modes.joints[j]);
            let kind = match (old, new) {
                (a, b) if a == b => None,
                (_, JointMode::AtStop { .. }) => Some("stop_reached"),
                (_, JointMode::AtSpeed { .. }) => Some("speed_limit_reached"),
                (JointMode::AtStop { .. }, JointMode::Free) => Some("stop_released"),
                (JointMode::AtSpeed { .. }, JointMode::Free) => Some("speed_limit_released"),
                (JointMode::Free, JointMode::Free) => None,
            };
            if let Some(kind) = kind {
                let mut values = BTreeMap::new();
                values.insert("speed", self.x.qd[self.system.info.joints[j].coordinate]);
                values.insert("lambda", self.flow.joint_lambda[j]);
                self.emit(kind, self.joint_name(j).into(), values, None)?;
            }
        }
        Ok(())
    }
}

/// The sign an anchored tip slides with once its tangential force reaches
/// μ F_n: its tangential velocity's, so that friction, `−μ F_n sign(v_t)`,
/// opposes the slide and the stick event (`sign · v_t` falling through
/// zero) can follow; at rest (|v_t| ≤ the events' [`SPEED_MARGIN`]) the
/// way the ground's tangential spring was holding it, −sign(F_t).
/// (Taken from the spring's force alone, a tip slipping while it moved
/// toward its anchor was pushed along its motion: `drop_deformable`'s
/// front tip gained 1.7 mJ of friction work in 16 ms, and never stuck.)
fn slide_direction(tangential_speed: f64, tangential_force: f64) -> f64 {
    if tangential_speed.abs() > SPEED_MARGIN {
        tangential_speed.signum()
    } else {
        -tangential_force.signum()
    }
}
