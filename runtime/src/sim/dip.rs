//! Events that happen and undo themselves inside one step (ours): an event
//! is a sign change of its function between a step's ends
//! ([`crate::sim::events`]), so a tip or protected point that dips below
//! the ground and comes back up within one step, or a joint that passes
//! its stop and returns, has no sign change to locate. For those functions
//! (heights and stop distances, the `Entering` crossings) the step's ends
//! also give the rates (a point's vertical speed, a joint's speed): the
//! cubic Hermite interpolant of (g, ġ) at both ends predicts a minimum
//! inside the step; where it predicts one below the margin, the step's
//! dense output is evaluated there, and if anything has crossed by then
//! the event is located in the step up to that instant.
//!
//! Heights are checked only where the point is within [`NEAR`] of the
//! ground at one end of the step (its rates cost a Jacobian): a dip from
//! higher up needs a reversal faster than any the accepted steps resolve.
//! (A passive cat spinning at 20 rad/s, its rear knee grazing the ground
//! by 0.1 mm for 2.2 ms: at `tolerance: 1e-5` no crash was reported;
//! `simulate::a_dip_below_the_ground_within_one_step_is_a_crash`.)

use crate::model::Model;
use crate::sim::dense::Dense;
use crate::sim::events::{EventKind, EventValues};
use crate::sim::flow::{Continuous, Flow};
use crate::sim::simulate::Sim;

/// Within this height (m) of the ground at either end of a step, a tip's
/// or protected point's height is checked for a dip inside it.
pub const NEAR: f64 = 0.01;

/// The earliest fraction s ∈ (0, 1) of a step of `h` at which the cubic
/// Hermite interpolant of g (values `g0`, `g1` and rates `d0`, `d1` at
/// its ends) has a local minimum at or below `−margin`; `None` if it has
/// none.
pub fn hermite_dip(g0: f64, d0: f64, g1: f64, d1: f64, h: f64, margin: f64) -> Option<f64> {
    let (d0, d1) = (h * d0, h * d1);
    let value = |s: f64| {
        let (s2, s3) = (s * s, s * s * s);
        (2.0 * s3 - 3.0 * s2 + 1.0) * g0
            + (s3 - 2.0 * s2 + s) * d0
            + (3.0 * s2 - 2.0 * s3) * g1
            + (s3 - s2) * d1
    };
    // p'(s) = a s² + b s + c, p''(s) = 2 a s + b.
    let a = 6.0 * (g0 - g1) + 3.0 * (d0 + d1);
    let b = 6.0 * (g1 - g0) - 4.0 * d0 - 2.0 * d1;
    let c = d0;
    let mut roots = [f64::NAN; 2];
    if a.abs() <= 1e-12 * (b.abs() + c.abs()) {
        if b != 0.0 {
            roots[0] = -c / b;
        }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return None;
        }
        let q = -0.5 * (b + b.signum() * disc.sqrt());
        roots = [q / a, if q != 0.0 { c / q } else { f64::NAN }];
    }
    roots.sort_by(f64::total_cmp);
    roots
        .into_iter()
        .filter(|s| *s > 0.0 && *s < 1.0 && 2.0 * a * s + b > 0.0)
        .find(|s| value(*s) <= -margin)
}

impl<M: Model<N>, const N: usize> Sim<'_, M, N> {
    /// A dip inside the accepted step of `dense` from `x0` to `x1` (event
    /// values `g0`, `g1`, nothing crossed between them): the instant τ
    /// (from the step's start) where the dense output has something
    /// crossed, with the event values and flow there, to locate the event
    /// in [0, τ]. `None` when no dip is predicted, or the dense output at
    /// the predicted minimum has nothing crossed (or no flow).
    pub(super) fn dip_inside(
        &mut self,
        dense: &Dense<N>,
        (x0, x1): (&Continuous<N>, &Continuous<N>),
        g0: &EventValues,
        g1: &EventValues,
    ) -> Option<(f64, EventValues, Flow<N>)> {
        let model = self.system.model;
        let (mut trig0, mut trig1) = (None, None);
        let mut vertical_speeds = |p: usize| {
            let t0 = trig0.get_or_insert_with(|| model.trig(&x0.q));
            let (_, j0, _) = model.point_kinematics_with(t0, p, &x0.q, &x0.qd);
            let t1 = trig1.get_or_insert_with(|| model.trig(&x1.q));
            let (_, j1, _) = model.point_kinematics_with(t1, p, &x1.q, &x1.qd);
            ((j0 * x0.qd)[1], (j1 * x1.qd)[1])
        };
        let mut earliest: Option<f64> = None;
        for (kind, a, b, margin) in g0.entering_pairs(g1) {
            let (d0, d1) = match kind {
                EventKind::Touchdown(_) | EventKind::Crash(_) if a.min(b) >= NEAR => continue,
                EventKind::Touchdown(i) => vertical_speeds(self.system.tips[i]),
                EventKind::Crash(p) => vertical_speeds(p),
                EventKind::StopReached(j, upper) => {
                    let c = self.system.info.joints[j].coordinate;
                    let sign = if upper { -1.0 } else { 1.0 };
                    (sign * x0.qd[c], sign * x1.qd[c])
                }
                _ => continue,
            };
            if let Some(s) = hermite_dip(a, d0, b, d1, dense.h, margin) {
                earliest = Some(earliest.map_or(s, |e| e.min(s)));
            }
        }
        let tau = earliest? * dense.h;
        let x = dense.at(tau);
        let flow = self.flow_at(dense.t0 + tau, &x).ok()?;
        let mut g = EventValues::default();
        self.values_into(&x, &flow, &mut g);
        g0.any_crossed(&g).then_some((tau, g, flow))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parabola_through_the_ground_dips_at_its_vertex() {
        // g(s) = (s − 1/2)² − 0.01 over a unit step: the cubic Hermite of
        // its ends is the parabola itself.
        let dip = hermite_dip(0.24, -1.0, 0.24, 1.0, 1.0, 1e-9).unwrap();
        assert!((dip - 0.5).abs() < 1e-12, "{dip}");
        // Lifted by 0.02 it stays above the ground; within the margin, too.
        assert_eq!(hermite_dip(0.26, -1.0, 0.26, 1.0, 1.0, 1e-9), None);
        assert_eq!(hermite_dip(0.25, -1.0, 0.25, 1.0, 1.0, 1e-9), None);
        // A step of h scales the rates: the same curve over h = 0.1.
        let dip = hermite_dip(0.24, -10.0, 0.24, 10.0, 0.1, 1e-9).unwrap();
        assert!((dip - 0.5).abs() < 1e-12, "{dip}");
    }

    #[test]
    fn monotone_and_rising_steps_have_no_dip() {
        assert_eq!(hermite_dip(0.3, -1.0, 0.1, -0.2, 1.0, 1e-9), None);
        assert_eq!(hermite_dip(0.1, 0.5, 0.3, 0.1, 1.0, 1e-9), None);
        // A maximum inside is no dip.
        assert_eq!(hermite_dip(0.1, 1.0, 0.1, -1.0, 1.0, 1e-9), None);
        // A linear rate (a = 0): one extremum, found.
        let dip = hermite_dip(0.0, -1.0, 0.0, 1.0, 1.0, 1e-9);
        assert!(dip.is_some_and(|s| (s - 0.5).abs() < 1e-12), "{dip:?}");
    }

    #[test]
    fn a_step_falling_at_both_ends_dips_near_its_start() {
        // p(s) = 0.01 − s + 3 s² − 2 s³: a minimum (−0.086) at s = 0.21,
        // then a maximum; the end keeps falling.
        let dip = hermite_dip(0.01, -1.0, 0.01, -1.0, 1.0, 1e-9);
        assert!(dip.is_some_and(|s| s > 0.0 && s < 0.5), "{dip:?}");
    }
}
