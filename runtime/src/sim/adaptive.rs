//! The adaptive driver (ours, SPEC.md §5–§6): additive Runge–Kutta steps
//! ([`crate::sim::integrator`]) with error and energy control between the
//! hard stops (control updates, command changes, the end), events located
//! on the step's dense output ([`crate::sim::dense`]) by an Illinois secant
//! iteration instead of re-integration, output samples read from the dense
//! output instead of ending steps.
//!
//! A step of h is accepted when its embedded error estimate is within
//! `tolerance · (1 + |y|)` on every coordinate and speed (the speeds
//! weighed by `error_norm`, [`crate::sim::config::ErrorNorm`]) and its change of
//! the energy balance within its share `energy_tolerance · E_ref · h /
//! (2 · duration)` (the same share as RK4's, [`Sim::energy_check`]); the
//! next step is `0.9 h · min(err^(−1/p̂), (ΔE/share)^(−1/p))` clamped to
//! [0.2 h, 4 h] and to `step`. After an event the step restarts from
//! 0.01 (1 + |y|)/|f| (Hairer, Nørsett & Wanner's starting step), small when
//! an impact has left a fast servo transient.

use std::time::Instant;

use crate::dynamics::constrained::SolveError;
use crate::model::Model;
use crate::sim::dense::Dense;
use crate::sim::events::{EventValues, event_values_into};
use crate::sim::flow::{Continuous, Flow};
use crate::sim::integrator::{ServoSplit, Tableau, ark_step};
use crate::sim::simulate::{JAM_STEP, MIN_STEP, SimError};

use super::simulate::Sim;

/// A step within this factor of the next hard stop goes to it (rather
/// than in two halves): the step the error control proposes carries the
/// safety factor 0.9, so a step 5 % longer still meets its error bound.
const STRETCH: f64 = 1.05;

/// How far a step of `h` may go to end at a hard stop: `h` stretched by
/// [`STRETCH`], within `largest` (by a rounding: a step capped at the
/// control period meets the period's end a rounding late, and went there
/// in two halves). Not at [`MIN_STEP`]: a stretched shortest step is longer
/// than the shortest, and refused, it would be tried again unchanged.
fn reach(h: f64, largest: f64) -> f64 {
    if h <= MIN_STEP {
        return h;
    }
    (h * STRETCH).min(largest * (1.0 + 1e-9)).max(h)
}

/// Why a step could not be taken (the caller refines it).
enum StepFailure {
    Solve(SolveError),
    /// The step's end state or its flow is not finite.
    NonFinite,
}

impl From<SolveError> for StepFailure {
    fn from(e: SolveError) -> Self {
        StepFailure::Solve(e)
    }
}

/// Which end of the bracket a trial replaced.
#[derive(Clone, Copy, PartialEq)]
enum Side {
    Low,
    High,
}

impl<M: Model<N>, const N: usize> Sim<'_, M, N> {
    pub(super) fn run_adaptive(&mut self, tableau: &'static Tableau) -> Result<(), SimError> {
        let end = self.config.duration;
        self.h = self.starting_step();
        while self.t < end - 1e-12 && !self.settled_long_enough() {
            let stop = self.next_hard_stop().min(end);
            let mut g0 = std::mem::take(&mut self.scratch[0]);
            self.values_into(&self.x, &self.flow, &mut g0);
            let mut split =
                self.system
                    .servo_split(&self.flow, &self.x, &self.modes, &self.schedule);
            split.ground = self.system.ground_split(&self.x, &self.modes);
            let result = self.adaptive_step(tableau, &split, stop, &g0);
            self.scratch[0] = g0;
            result?;
        }
        Ok(())
    }

    pub(super) fn values_into(&self, x: &Continuous<N>, flow: &Flow<N>, out: &mut EventValues) {
        event_values_into(&self.system, x, &self.modes, flow, self.switches, out);
    }

    /// One accepted step toward `stop` (refined until accepted), then its
    /// output samples and, if an event lies inside it, the event.
    fn adaptive_step(
        &mut self,
        tableau: &Tableau,
        split: &ServoSplit<N>,
        stop: f64,
        g0: &EventValues,
    ) -> Result<(), SimError> {
        let t0 = self.t;
        let (t1, x1, f1, jam_only) = loop {
            let remaining = stop - t0;
            let t1 = if self.reach() >= remaining {
                stop
            } else if 2.0 * self.h > remaining {
                // Two even steps rather than a sliver at the stop.
                t0 + 0.5 * remaining
            } else {
                t0 + self.h
            };
            if let Some((x1, f1, jam_only)) = self.try_step(tableau, split, t1 - t0)? {
                break (t1, x1, f1, jam_only);
            }
        };
        let dense = Dense::new(t0, t1 - t0, (&self.x, &self.flow), (&x1, &f1));
        let mut g1 = std::mem::take(&mut self.scratch[1]);
        self.values_into(&x1, &f1, &mut g1);
        if jam_only {
            g1.only_jams_since(g0);
            debug_assert!(g0.any_crossed(&g1), "a jam-only step crosses its jam");
        }
        // The bracket of the earliest event: the step's end when something
        // has crossed there, else an instant inside it where a dip has
        // (`sim::dip`), else none.
        let (hi, g_hi, f_hi) = if g0.any_crossed(&g1) {
            (t1 - t0, g1, f1)
        } else {
            let dip = if jam_only {
                None
            } else {
                let x0 = self.x;
                self.dip_inside(&dense, (&x0, &x1), g0, &g1)
            };
            self.scratch[1] = g1;
            let Some(dip) = dip else {
                self.samples_until(&dense, t1)?;
                self.t = t1;
                self.x = x1;
                self.flow = f1;
                self.after_step();
                return self.time_events();
            };
            dip
        };
        let clock = Instant::now();
        let (tau, x, flow) = self.locate_dense(&dense, g0, g_hi, f_hi, hi, jam_only)?;
        self.summary.time_split.event_location += clock.elapsed().as_secs_f64();
        let check = self.energy_check(tau, &x, &flow);
        // The step ends at the event, not at t1: its share of the drift too.
        self.balance_drift -= self.energy_check(t1 - t0, &x1, &f1).change;
        // (1.5: a step of MIN_STEP can end a rounding past it, and halving
        // it would give the same step again.)
        if check.error > check.share && tau > 1.5 * MIN_STEP {
            // The interpolated event state misses the balance the step
            // met: take a shorter step instead.
            self.summary.rejected_steps += 1;
            // Integrate to the event instead: a step that ends just past
            // it reads the event state off its end, not its interpolant
            // (past it by at least 1 ns: the integrated crossing differs
            // from the interpolated one by more than a 1e-12 s bracket).
            let to_event = tau + self.config.event_tolerance.max(1e-9);
            let h = t1 - t0;
            self.h = if to_event < 0.9 * h {
                to_event
            } else {
                0.5 * h
            }
            .max(MIN_STEP);
            return Ok(());
        }
        self.balance_drift += check.change;
        self.samples_until(&dense, t0 + tau)?;
        self.t = if (t0 + tau - stop).abs() < 1e-12 {
            stop
        } else {
            t0 + tau
        };
        self.x = x;
        self.flow = flow;
        self.after_step();
        let clock = Instant::now();
        let kinds = std::mem::take(&mut self.crossed);
        let handled = self.handle(&kinds);
        self.crossed = kinds;
        handled?;
        self.summary.time_split.event_handling += clock.elapsed().as_secs_f64();
        self.record()?;
        if self.t == stop {
            self.time_events()?;
        }
        self.h = self.h.min(self.starting_step());
        Ok(())
    }

    /// One step of `h` from the current state: its end and the flow there
    /// if accepted (`self.h` becomes the next step), `None` if refused
    /// (`self.h` smaller). An error when the step cannot be refined further.
    /// The flag: accepted unrefined because it crosses a jam, so that the
    /// jam is the only event its dense output may locate (its other event
    /// values come from an inaccurate step: a crash read off one was once
    /// reported at 9e23 m/s).
    fn try_step(
        &mut self,
        tableau: &Tableau,
        split: &ServoSplit<N>,
        h: f64,
    ) -> Result<Option<(Continuous<N>, Flow<N>, bool)>, SimError> {
        let clock = Instant::now();
        let t1 = self.t + h;
        let step = ark_step(
            &self.system,
            tableau,
            split,
            self.t,
            &self.x,
            &self.flow,
            h,
            &self.modes,
            &self.schedule,
        );
        self.summary.steps += 1;
        let ended = step.map_err(StepFailure::from).and_then(|s| {
            self.summary.flow_evaluations += s.flows + 1;
            let finite = s.x.q.iter().chain(s.x.qd.iter()).all(|v| v.is_finite());
            let flow = self.system.flow(t1, &s.x, &self.modes, &self.schedule)?;
            if finite && flow.qdd.iter().all(|v| v.is_finite()) {
                Ok((s, flow))
            } else {
                Err(StepFailure::NonFinite)
            }
        });
        self.summary.time_split.integration += clock.elapsed().as_secs_f64();
        let (step, flow) = match ended {
            // A servo out of its frozen mode at a stage but back in it at
            // the end crossed its saturation event twice within the step
            // (the frozen law then gave more than the motor can, or than
            // the law asks): refine.
            Ok((s, f))
                if s.beyond_bounds & !self.system.beyond_bounds(&f, &s.x, &self.modes) != 0
                    && h > MIN_STEP =>
            {
                self.summary.rejected_steps += 1;
                self.h = (0.5 * h).max(MIN_STEP);
                return Ok(None);
            }
            Ok(ended) => ended,
            Err(failure) if h <= MIN_STEP => {
                return Err(match failure {
                    StepFailure::Solve(source) => SimError::Solve { t: t1, source },
                    StepFailure::NonFinite => SimError::NonFinite {
                        t: t1,
                        what: "the step's end state or q̈ there".into(),
                    },
                });
            }
            Err(_) => {
                self.summary.rejected_steps += 1;
                self.h = (0.25 * h).max(MIN_STEP);
                return Ok(None);
            }
        };
        let tol = self.config.tolerance;
        let mut err: f64 = 0.0;
        for k in 0..N {
            let scale_q = tol * (1.0 + self.x.q[k].abs().max(step.x.q[k].abs()));
            // Speed k as w_k q̇_k (`ErrorNorm`): its error and its size alike.
            let w = self.speed_weights[k];
            let scale_qd = tol * (1.0 + w * self.x.qd[k].abs().max(step.x.qd[k].abs()));
            err = err
                .max(step.error_q[k].abs() / scale_q)
                .max(w * step.error_qd[k].abs() / scale_qd);
        }
        let energy = self.energy_check(h, &step.x, &flow);
        let ratio = if energy.error <= energy.rounding {
            0.0
        } else {
            energy.error / energy.share
        };
        let grow = |r: f64, p: u32| {
            if r > 0.0 {
                r.powf(-1.0 / p as f64)
            } else {
                f64::INFINITY
            }
        };
        let factor = 0.9 * grow(err, tableau.estimate_order).min(grow(ratio, tableau.order));
        if (err > 1.0 || ratio > 1.0) && err.is_finite() && self.jams(&flow) {
            if h > JAM_STEP {
                // Approach the jam on accurate steps ([`JAM_STEP`]).
                self.summary.rejected_steps += 1;
                self.h = 0.5 * h;
                return Ok(None);
            }
            // Not refined further: the event location ends the step at the jam.
            self.balance_drift += energy.change;
            return Ok(Some((step.x, flow, true)));
        }
        if err > 1.0 || ratio > 1.0 || !err.is_finite() {
            // As for RK4 (`Sim::accurate`): a step this short whose only
            // miss is its energy share crosses a kink the event functions
            // do not locate; accepted while the run's whole balance keeps
            // within half its tolerance. (Accepting a missed error estimate
            // too was tried: the 0.1 m landing turned 2° under the earlier
            // rest goals, 6.7× the tolerance at 1 ns, then missed its
            // balance by 8.9e-6 J a step later.)
            let whole = (self.balance_drift + energy.change).abs();
            let within = whole <= 0.5 * self.config.energy_tolerance * self.energy_scale;
            match (h <= MIN_STEP).then(|| at_shortest_step(err, within)) {
                Some(Shortest::AcceptEnergyOnly) => {
                    self.balance_drift += energy.change;
                    self.h = MIN_STEP;
                    return Ok(Some((step.x, flow, false)));
                }
                // The error estimate, not the balance, is what misses (it
                // used to be reported as an energy residual below its
                // tolerance).
                Some(Shortest::LocalError) => {
                    return Err(SimError::LocalError {
                        t: self.t,
                        estimate: err,
                        step: h,
                    });
                }
                Some(Shortest::Accuracy) => {
                    return Err(SimError::Accuracy {
                        t: self.t,
                        residual: energy.error,
                        limit: energy.share,
                        advice: "the steps cannot be refined further: raise `integrator.energy_tolerance`, or check the model and scenario",
                    });
                }
                None => {}
            }
            self.summary.rejected_steps += 1;
            self.h = (h * factor.clamp(0.1, 0.5)).max(MIN_STEP);
            return Ok(None);
        }
        self.balance_drift += energy.change;
        self.h = (h * factor.clamp(0.2, 4.0))
            .min(self.largest_step())
            .max(MIN_STEP);
        Ok(Some((step.x, flow, false)))
    }

    /// How far the next step may go to end at a hard stop ([`reach`]).
    fn reach(&self) -> f64 {
        reach(self.h, self.largest_step())
    }

    /// `integrator.step`, and for a constant controller (asked once,
    /// [`crate::control::controller::Controller::constant`]) at most the
    /// control period, which bounded the steps as the updates' hard stops.
    pub(super) fn largest_step(&self) -> f64 {
        if self.controller.constant() {
            self.config.step.min(self.config.control_period)
        } else {
            self.config.step
        }
    }

    /// The step to restart with: 0.01 (1 + |y|)/|f| (y = (q, q̇), f = (q̇, q̈)).
    fn starting_step(&self) -> f64 {
        let y = self.x.q.amax().max(self.x.qd.amax());
        let f = self.x.qd.amax().max(self.flow.qdd.amax());
        let h = if f > 0.0 {
            0.01 * (1.0 + y) / f
        } else {
            f64::INFINITY
        };
        h.min(self.largest_step()).max(10.0 * MIN_STEP)
    }

    /// Locates the first crossing inside an accepted step on its dense
    /// output: Illinois secant steps on the crossed functions' distances
    /// from their thresholds (bisection when the bracket stalls), each
    /// trial one flow evaluation at the interpolated state, until the
    /// bracket is narrower than `event_tolerance`. Returns the bracket's
    /// right end (where the crossing has happened), the state and flow
    /// there; the crossed events in `self.crossed`.
    fn locate_dense(
        &mut self,
        dense: &Dense<N>,
        g0: &EventValues,
        mut g_hi: EventValues,
        f_hi: Flow<N>,
        hi: f64,
        jam_only: bool,
    ) -> Result<(f64, Continuous<N>, Flow<N>), SimError> {
        let tolerance = self.config.event_tolerance;
        let (mut lo, mut hi) = (0.0, hi);
        let (mut x_hi, mut f_hi) = (dense.at(hi), f_hi);
        let mut g_lo = std::mem::take(&mut self.scratch[2]);
        g_lo.copy_from(g0);
        let mut g = std::mem::take(&mut self.scratch[3]);
        let mut weights = (1.0, 1.0);
        let mut last = None;
        let mut widths = [f64::INFINITY; 2];
        let mut failure = None;
        while hi - lo > tolerance {
            let width = hi - lo;
            let mut tau = if width > 0.5 * widths[1] {
                lo + 0.5 * width
            } else {
                lo + g0.secant(&g_lo, &g_hi, weights) * width
            };
            tau = tau.clamp(lo + 0.5 * tolerance, hi - 0.5 * tolerance);
            let x = dense.at(tau);
            let f = match self.flow_at(dense.t0 + tau, &x) {
                Ok(f) => f,
                Err(e) => {
                    failure = Some(e);
                    break;
                }
            };
            self.values_into(&x, &f, &mut g);
            if jam_only {
                g.only_jams_since(g0);
            }
            let side = if g0.any_crossed(&g) {
                (hi, x_hi, f_hi) = (tau, x, f);
                std::mem::swap(&mut g_hi, &mut g);
                Side::High
            } else {
                lo = tau;
                std::mem::swap(&mut g_lo, &mut g);
                Side::Low
            };
            // Illinois: an end kept twice has its distance halved.
            weights = match (last == Some(side), side) {
                (false, _) => (1.0, 1.0),
                (true, Side::High) => (0.5 * weights.0, weights.1),
                (true, Side::Low) => (weights.0, 0.5 * weights.1),
            };
            last = Some(side);
            widths = [width, widths[0]];
        }
        g0.crossed_into(&g_hi, &mut self.crossed);
        self.scratch[1] = g_hi;
        self.scratch[2] = g_lo;
        self.scratch[3] = g;
        match failure {
            Some(e) => Err(e),
            None => Ok((hi, x_hi, f_hi)),
        }
    }

    /// Output samples due before `until` inside the step of `dense`, each
    /// from the interpolated state and the flow there.
    fn samples_until(&mut self, dense: &Dense<N>, until: f64) -> Result<(), SimError> {
        // The step's ends' sides of the calm threshold, once per step.
        let mut ends = None;
        loop {
            let at = self.next_output as f64 * self.config.output_interval;
            if at >= until - 1e-12 {
                return Ok(());
            }
            let tau = (at - dense.t0).max(0.0);
            let x = dense.at(tau);
            self.next_output += 1;
            if self.observed_without_flow(at, &x, dense, tau, &mut ends) {
                continue;
            }
            let flow = self.flow_at(at, &x)?;
            self.record_at(at, x, flow)?;
        }
    }
}

/// What a refused step at the shortest step ([`MIN_STEP`]) means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Shortest {
    /// Only its energy share misses, with the run's whole balance within
    /// half its tolerance: accepted (a kink no event locates).
    AcceptEnergyOnly,
    /// The local error estimate misses (or is NaN): the flow is not smooth
    /// there.
    LocalError,
    /// The energy balance misses beyond what the run allows.
    Accuracy,
}

/// [`Shortest`] from the step's scaled error estimate `err` (≤ 1 meets
/// the tolerance) and whether the run's whole balance stays `within` half
/// its tolerance.
fn at_shortest_step(err: f64, within: bool) -> Shortest {
    if err <= 1.0 && within {
        Shortest::AcceptEnergyOnly
    } else if err > 1.0 || err.is_nan() {
        Shortest::LocalError
    } else {
        Shortest::Accuracy
    }
}

#[cfg(test)]
mod tests {
    /// A step stretches to a stop within 5 %, within the largest step by a
    /// rounding only, and the shortest step not at all (a refused one
    /// would come back unchanged).
    #[test]
    fn a_step_stretches_to_a_near_stop_within_the_largest_step() {
        use super::{MIN_STEP, reach};
        assert!((reach(1e-3, 1.0) - 1.05e-3).abs() < 1e-15);
        let near = reach(9.9e-3, 1e-2);
        assert!((1e-2..=1e-2 * (1.0 + 1e-9)).contains(&near), "{near}");
        assert!(reach(1e-2, 1e-2) <= 1e-2 * (1.0 + 1e-9));
        assert_eq!(reach(MIN_STEP, 1.0), MIN_STEP);
        assert_eq!(reach(0.5 * MIN_STEP, 1.0), 0.5 * MIN_STEP);
    }

    use super::*;

    /// At the shortest step a missed error estimate is reported as such,
    /// not as an energy residual below its tolerance; a step whose only
    /// miss is its energy share is accepted while the run's balance holds.
    /// (The run that first showed it, the searched 0.1 m contact state
    /// turned 2° under the earlier rest goals, 6.7× the tolerance at 1 ns
    /// at 0.1376 s, no longer reaches that switch since the servos'
    /// saturation became a frozen mode and a refused event state a step to
    /// the event: it runs on to a rump crash at 0.84 s with its balance
    /// closed. No run we know reaches the verdict now, so it is tested
    /// here.)
    #[test]
    fn a_missed_error_estimate_at_the_shortest_step_is_a_local_error() {
        assert_eq!(at_shortest_step(6.7, true), Shortest::LocalError);
        assert_eq!(at_shortest_step(f64::NAN, true), Shortest::LocalError);
        assert_eq!(at_shortest_step(6.7, false), Shortest::LocalError);
        assert_eq!(at_shortest_step(0.5, true), Shortest::AcceptEnergyOnly);
        assert_eq!(at_shortest_step(1.0, true), Shortest::AcceptEnergyOnly);
        assert_eq!(at_shortest_step(0.5, false), Shortest::Accuracy);
        let text = SimError::LocalError {
            t: 0.1376,
            estimate: 6.7,
            step: MIN_STEP,
        }
        .to_string();
        assert!(
            text.contains("local error estimate") && !text.contains("energy balance"),
            "{text}"
        );
    }
}
