//! Event functions of the hybrid system and their location in time.
//!
//! Each mode has a set of scalar functions g(t) of the state; an event is a
//! sign change of one of them inside a step. The step is bisected (each
//! trial re-integrates from the step's start with the same modes) until the
//! crossing is bracketed within the tolerance; the event is handled at the
//! bracket's right end, where the crossing has happened.

use crate::model::Model;
use crate::sim::flow::{ContactMode, Continuous, Flow, JointMode, Modes, ServoMode, System};

/// What a sign change means.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum EventKind {
    /// An open tip reaches the surface (index into the tips).
    Touchdown(usize),
    /// A pivot's or slider's normal force reaches zero.
    Liftoff(usize),
    /// A sliding tip's tangential velocity reaches zero (rigid: the active
    /// set decides whether it sticks; deformable: it re-anchors).
    Stick(usize),
    /// A sticking tip's tangential force reaches the friction limit μ F_n.
    Slip(usize),
    /// A sliding rigid tip's normal force reaches the surface's jam force
    /// (a Painlevé configuration ahead: [`crate::contact::rigid`]).
    Jam(usize),
    /// An anchored tip comes back above the surface.
    Leave(usize),
    /// A protected point reaches the surface (index into the points).
    Crash(usize),
    /// A free joint reaches an angle limit (joint index, upper).
    StopReached(usize, bool),
    /// A stopped joint's constraint would pull.
    StopReleased(usize),
    /// A free joint reaches its speed limit (joint index, positive).
    SpeedReached(usize, bool),
    /// A speed-limited joint's constraint would pull.
    SpeedReleased(usize),
    /// A servo's demanded torque crosses its limit (joint index).
    Saturation(usize),
}

impl EventKind {
    /// The name used in event files and summaries.
    pub fn name(&self) -> &'static str {
        match self {
            EventKind::Touchdown(_) => "touchdown",
            EventKind::Liftoff(_) => "liftoff",
            EventKind::Stick(_) => "stick",
            EventKind::Slip(_) => "slip",
            EventKind::Jam(_) => "jam",
            EventKind::Leave(_) => "leave",
            EventKind::Crash(_) => "crash",
            EventKind::StopReached(..) => "stop_reached",
            EventKind::StopReleased(_) => "stop_released",
            EventKind::SpeedReached(..) => "speed_limit_reached",
            EventKind::SpeedReleased(_) => "speed_limit_released",
            EventKind::Saturation(_) => "saturation",
        }
    }
}

/// How g must cross zero to be an event. The margins are a hysteresis:
/// a function that starts at zero (a contact closed at the instant its
/// force vanished, a tip released at the surface) triggers only once it is
/// clearly beyond, by more than the complementarity solve's tolerance, so
/// an event is never followed by its own echo.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Crossing {
    /// From above −margin to ≤ −margin.
    Falling(f64),
    /// Either way through 0.
    Either,
    /// To ≤ −margin from above, or a further margin down from below (a tip
    /// left below the surface by a located event must not sink unnoticed).
    Entering(f64),
}

/// The event functions of one state, in a fixed order for given modes.
#[derive(Clone, Debug, Default)]
pub struct EventValues {
    values: Vec<(EventKind, f64, Crossing)>,
}

fn triggered(crossing: Crossing, before: f64, after: f64) -> bool {
    match crossing {
        Crossing::Falling(m) => before > -m && after <= -m,
        Crossing::Either => (before > 0.0) != (after > 0.0),
        Crossing::Entering(m) => after <= -m && (before > -m || after < before - m),
    }
}

/// Margin of the speed events (tangential and joint speeds), m/s or rad/s.
pub const SPEED_MARGIN: f64 = 1e-9;

/// Margin of the (dimensionless) jam function.
const JAM_MARGIN: f64 = 1e-9;

/// The jam event's function of a sliding tip's normal force λ_n:
/// `jam/|λ_n| − 1`. It is zero at λ_n = `jam`, continuous through the
/// pole where λ_n passes from +∞ to −∞ (a step that jumps over a Painlevé
/// point still sees it cross, and bisection finds λ_n = `jam` before it),
/// and never crosses at a liftoff (λ_n through 0 keeps it at +∞).
fn jam_function(jam: f64, normal: f64) -> f64 {
    if normal == 0.0 {
        f64::INFINITY
    } else {
        jam / normal.abs() - 1.0
    }
}

/// Whether a sliding tip's jam function crosses between two flows at the
/// same modes: a step that misses its energy share because it crosses a
/// Painlevé point is not refined but located.
pub fn jam_crossed<const N: usize>(
    jam: f64,
    modes: &Modes,
    before: &Flow<N>,
    after: &Flow<N>,
) -> bool {
    jam.is_finite()
        && modes.contacts.iter().enumerate().any(|(i, mode)| {
            matches!(mode, ContactMode::Slide { .. })
                && triggered(
                    Crossing::Falling(JAM_MARGIN),
                    jam_function(jam, before.tips[i].normal),
                    jam_function(jam, after.tips[i].normal),
                )
        })
}

/// Hysteresis margins of the event functions (see [`Crossing`]).
#[derive(Clone, Copy, Debug)]
struct Margins {
    /// Heights and joint angles, m or rad.
    position: f64,
    /// Tangential and joint speeds, m/s or rad/s.
    speed: f64,
    /// Contact forces, N.
    force: f64,
}

impl EventValues {
    /// The events between `self` (start of a step) and `after` (same modes).
    pub fn crossed(&self, after: &EventValues) -> Vec<EventKind> {
        let mut out = Vec::new();
        self.crossed_into(after, &mut out);
        out
    }

    /// Makes `self` a copy of `other` (reusing its buffer).
    pub fn copy_from(&mut self, other: &EventValues) {
        self.values.clear();
        self.values.extend_from_slice(&other.values);
    }

    /// Every function but the jams' set back to its value in `before`, so
    /// that only a jam can cross: what a step accepted unrefined for its
    /// jam (`sim/adaptive.rs`) may locate, its other values being
    /// read off an inaccurate step.
    pub fn only_jams_since(&mut self, before: &EventValues) {
        for ((kind, value, _), (_, b, _)) in self.values.iter_mut().zip(&before.values) {
            if !matches!(kind, EventKind::Jam(_)) {
                *value = *b;
            }
        }
    }

    /// [`EventValues::crossed`] into a reused buffer.
    pub fn crossed_into(&self, after: &EventValues, out: &mut Vec<EventKind>) {
        debug_assert_eq!(self.values.len(), after.values.len());
        out.clear();
        out.extend(
            self.values
                .iter()
                .zip(&after.values)
                .filter(|((_, b, c), (_, a, _))| triggered(*c, *b, *a))
                .map(|((k, ..), _)| *k),
        );
    }

    /// The `Entering` functions (heights, stop distances) above their
    /// threshold both in `self` (a step's start) and in `after` (its end):
    /// kind, the two values and the margin ([`crate::sim::dip`] checks
    /// them for a dip inside the step).
    pub fn entering_pairs<'a>(
        &'a self,
        after: &'a EventValues,
    ) -> impl Iterator<Item = (EventKind, f64, f64, f64)> + 'a {
        self.values
            .iter()
            .zip(&after.values)
            .filter_map(|((kind, b, c), (_, a, _))| match *c {
                Crossing::Entering(m) if *b > -m && *a > -m => Some((*kind, *b, *a, m)),
                _ => None,
            })
    }

    /// Whether any event lies between `self` (start of a step) and `after`.
    pub fn any_crossed(&self, after: &EventValues) -> bool {
        self.values
            .iter()
            .zip(&after.values)
            .any(|((_, b, c), (_, a, _))| triggered(*c, *b, *a))
    }

    /// The secant estimate (as a fraction of the bracket) of the earliest
    /// crossing between `lo` (nothing crossed since `self`, the step's
    /// start) and `hi` (something crossed), each end's distance from the
    /// threshold scaled by its Illinois weight. Each crossing's threshold
    /// is where `triggered` switches: −margin, 0, or (for a tip already
    /// below the surface) its start value − margin.
    pub fn secant(&self, lo: &EventValues, hi: &EventValues, weights: (f64, f64)) -> f64 {
        let mut earliest: f64 = 1.0;
        for (((_, before, crossing), (_, g_lo, _)), (_, g_hi, _)) in
            self.values.iter().zip(&lo.values).zip(&hi.values)
        {
            if !triggered(*crossing, *before, *g_hi) {
                continue;
            }
            let threshold = match *crossing {
                Crossing::Falling(m) => -m,
                Crossing::Either => 0.0,
                Crossing::Entering(m) if *before > -m => -m,
                Crossing::Entering(m) => before - m,
            };
            let (a, b) = (
                weights.0 * (g_lo - threshold),
                weights.1 * (g_hi - threshold),
            );
            let fraction = if a != b { a / (a - b) } else { 0.5 };
            if fraction.is_finite() {
                earliest = earliest.min(fraction.clamp(0.0, 1.0));
            }
        }
        earliest
    }
}

/// Which optional events the configuration asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventSwitches {
    pub joint_stops: bool,
    pub speed_limit_constraint: bool,
    pub saturation: bool,
}

/// g for every event of the current modes. Touching tips' kinematics come
/// from `flow` (computed once per evaluation); open tips and protected
/// points are evaluated here.
pub fn event_values<M: Model<N>, const N: usize>(
    system: &System<M, N>,
    x: &Continuous<N>,
    modes: &Modes,
    flow: &Flow<N>,
    switches: EventSwitches,
) -> EventValues {
    let mut out = EventValues {
        values: Vec::with_capacity(4 * modes.contacts.len() + 3 * modes.joints.len() + 8),
    };
    event_values_into(system, x, modes, flow, switches, &mut out);
    out
}

/// [`event_values`] into a reused buffer (no allocation once it has grown).
pub fn event_values_into<M: Model<N>, const N: usize>(
    system: &System<M, N>,
    x: &Continuous<N>,
    modes: &Modes,
    flow: &Flow<N>,
    switches: EventSwitches,
    out: &mut EventValues,
) {
    let values = &mut out.values;
    values.clear();
    let mut push = |k, g, c| values.push((k, g, c));
    let m = Margins {
        position: 1e-9,
        speed: SPEED_MARGIN,
        force: 1e-7 * system.info.weight().max(1.0),
    };
    if let Some(surface) = system.surface {
        let level = surface.level();
        let limited = system.friction().is_finite();
        let jam = system.jam_force();
        // One set of sines and cosines for every point's height.
        let mut trig = None;
        let mut height = |p: usize| {
            let trig = trig.get_or_insert_with(|| system.model.trig(&x.q));
            system.model.point_position_with(trig, p, &x.q).y - level
        };
        for (i, mode) in modes.contacts.iter().enumerate() {
            let tip = &flow.tips[i];
            match *mode {
                ContactMode::Open => push(
                    EventKind::Touchdown(i),
                    height(system.tips[i]),
                    Crossing::Entering(m.position),
                ),
                ContactMode::Pivot { .. } => {
                    push(
                        EventKind::Liftoff(i),
                        tip.normal,
                        Crossing::Falling(m.force),
                    );
                    if limited {
                        push(
                            EventKind::Slip(i),
                            tip.friction_margin,
                            Crossing::Falling(m.force),
                        );
                    }
                }
                ContactMode::Slide { direction, .. } => {
                    push(
                        EventKind::Liftoff(i),
                        tip.normal,
                        Crossing::Falling(m.force),
                    );
                    push(
                        EventKind::Stick(i),
                        direction * tip.velocity.x,
                        Crossing::Falling(m.speed),
                    );
                    if jam.is_finite() {
                        push(
                            EventKind::Jam(i),
                            jam_function(jam, tip.normal),
                            Crossing::Falling(JAM_MARGIN),
                        );
                    }
                }
                ContactMode::Anchored { sliding, .. } => {
                    push(
                        EventKind::Leave(i),
                        level - tip.position.y,
                        Crossing::Falling(m.position),
                    );
                    match sliding {
                        None if limited => push(
                            EventKind::Slip(i),
                            tip.friction_margin,
                            Crossing::Falling(m.force),
                        ),
                        None => {}
                        Some(s) => push(
                            EventKind::Stick(i),
                            s * tip.velocity.x,
                            Crossing::Falling(m.speed),
                        ),
                    }
                }
            }
        }
        for &p in &system.protected {
            push(
                EventKind::Crash(p),
                height(p),
                Crossing::Entering(m.position),
            );
        }
    }
    for (j, mode) in modes.joints.iter().enumerate() {
        let joint = &system.info.joints[j];
        let (q, qd) = (x.q[joint.coordinate], x.qd[joint.coordinate]);
        // A joint not held at a stop can reach one (also while it runs at
        // its speed limit). `Entering`: a joint released a rounding past
        // its stop (λ through zero there) must not pass through it unnoticed
        // when the load turns (it once sank 0.012 rad past the front knee's
        // stop, with no event, over a 1.5 s stand). Below its stop a joint
        // must sink a further 1e-9 rad within one step to be caught: a
        // slower creep is not, and shows in the summary's
        // `max_stop_violation` instead.
        if switches.joint_stops && !matches!(mode, JointMode::AtStop { .. }) {
            push(
                EventKind::StopReached(j, true),
                joint.upper - q,
                Crossing::Entering(m.position),
            );
            push(
                EventKind::StopReached(j, false),
                q - joint.lower,
                Crossing::Entering(m.position),
            );
        }
        match *mode {
            JointMode::Free => {
                if switches.speed_limit_constraint {
                    let limit = joint.max_speed;
                    // `Falling`, not `Entering`: a joint whose speed limit
                    // yielded in a Painlevé case (`Sim::settle`) runs free
                    // past it until it is back inside; re-reaching the
                    // limit at once would undo the yield (a chatter).
                    push(
                        EventKind::SpeedReached(j, true),
                        limit - qd,
                        Crossing::Falling(m.speed),
                    );
                    push(
                        EventKind::SpeedReached(j, false),
                        qd + limit,
                        Crossing::Falling(m.speed),
                    );
                }
            }
            // The stop pushes back inside: λ ≤ 0 at an upper stop, ≥ 0 at a lower one.
            JointMode::AtStop { upper } => {
                let push_sign = if upper { -1.0 } else { 1.0 };
                push(
                    EventKind::StopReleased(j),
                    push_sign * flow.joint_lambda[j],
                    Crossing::Falling(1e-7 * joint.max_torque),
                )
            }
            // The speed limit holds back: λ ≤ 0 at +limit, ≥ 0 at −limit.
            JointMode::AtSpeed { positive } => {
                let hold_sign = if positive { -1.0 } else { 1.0 };
                push(
                    EventKind::SpeedReleased(j),
                    hold_sign * flow.joint_lambda[j],
                    Crossing::Falling(1e-7 * joint.max_torque),
                )
            }
        }
        if switches.saturation && system.powered {
            let (lo, hi) = system.servos[j].torque_bounds(qd);
            let tau = flow.demanded[j];
            // Positive while the demanded torque is inside its bounds; a
            // saturated servo watches only its own bound (negative beyond
            // it), so that leaving it, however far the demand goes within
            // a step, is a crossing too.
            let g = match modes.servos.get(j) {
                Some(ServoMode::AtBound { upper: true }) if system.frozen_saturation => hi - tau,
                Some(ServoMode::AtBound { upper: false }) if system.frozen_saturation => tau - lo,
                _ => (hi - tau).min(tau - lo),
            };
            push(EventKind::Saturation(j), g, Crossing::Either);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The jam function crosses once at λ_n = jam, keeps crossing when a
    /// step jumps over the pole (λ_n from +large to −large), and never at
    /// a liftoff (λ_n through 0).
    #[test]
    fn the_jam_function_crosses_at_the_jam_force_and_through_the_pole() {
        let jam = 100.0;
        let crosses = |a: f64, b: f64| {
            triggered(
                Crossing::Falling(JAM_MARGIN),
                jam_function(jam, a),
                jam_function(jam, b),
            )
        };
        assert_eq!(jam_function(jam, jam), 0.0);
        assert!(crosses(50.0, 150.0));
        assert!(!crosses(50.0, 99.0) && !crosses(150.0, 1e6));
        assert!(crosses(50.0, -1e6), "over the pole");
        assert!(!crosses(1e-3, -1e-3) && !crosses(1e-3, 0.0), "liftoff");
        assert!(!crosses(150.0, 50.0), "falling back is no jam");
    }
}
