//! The compass search's moves, the contact configuration of a candidate
//! and the horizon simulation that decides its feasibility.

use nalgebra::SVector;

use crate::control::controller::HoldPosture;
use crate::model::Model;
#[cfg(doc)]
use crate::plan::search::Levelling;
use crate::plan::search::{Candidate, Coordinate, Point, Searcher, TouchdownOrder};
use crate::sim::record::Discard;
use crate::sim::simulate::{SimConfig, simulate};

impl<M: Model<N>, const N: usize> Searcher<'_, M, N> {
    pub(super) fn clamp_joints(&self, joints: &[f64]) -> Vec<f64> {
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
    pub(super) fn descend(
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
            let levelled = self.levelling.map(|(j, _)| j);
            coordinates.extend(
                (0..joints)
                    .filter(|&j| Some(j) != levelled)
                    .map(Coordinate::Angle),
            );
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
    /// the feet cannot be levelled (both at once) in the inclination range
    /// or, [`Levelling::ByJoint`], within the levelling joint's limits.
    pub(super) fn configuration(&self, x: &Point) -> Option<SVector<f64, N>> {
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
            TouchdownOrder::BothAtOnce if self.levelling.is_some() => {
                let (j, theta) = self.levelling?;
                q[2] = theta;
                self.level_with_joint(j, &mut q)?;
                theta
            }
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

    /// Newton's iteration on joint `j`'s angle (from its value in `q`,
    /// kept within its limits) until both feet are level; `None` when it
    /// does not converge there.
    fn level_with_joint(&self, j: usize, q: &mut SVector<f64, N>) -> Option<()> {
        let joint = &self.model.info().joints[j];
        let c = joint.coordinate;
        let m = self.spec.limit_margin.radians();
        let (lo, hi) = (joint.lower + m, (joint.upper - m).max(joint.lower + m));
        let (a, b) = self.feet;
        for _ in 0..30 {
            let gap = self.model.point_position(a, q).y - self.model.point_position(b, q).y;
            if gap.abs() < 1e-13 {
                return Some(());
            }
            let slope =
                self.model.point_jacobian(a, q)[(1, c)] - self.model.point_jacobian(b, q)[(1, c)];
            if slope.abs() < 1e-9 {
                return None;
            }
            q[c] = (q[c] - gap / slope).clamp(lo, hi);
        }
        let gap = self.model.point_position(a, q).y - self.model.point_position(b, q).y;
        (gap.abs() < 1e-10).then_some(())
    }

    /// The run's configuration for a horizon check of `horizon` s: the
    /// spec's horizon method, tolerance and error norm.
    pub(super) fn horizon_config(&self, horizon: f64) -> SimConfig {
        let (method, step) = match self.spec.horizon_method {
            Some(m) if m != self.config.method => (m, m.default_step()),
            _ => (self.config.method, self.config.step),
        };
        SimConfig {
            duration: horizon,
            output_interval: horizon,
            method,
            step,
            tolerance: self.spec.horizon_tolerance,
            error_norm: self.spec.horizon_error_norm,
            ..self.config.clone()
        }
    }

    /// The candidate with the horizon simulated: infeasible if a protected
    /// point reaches the ground (or the run fails) within the horizon.
    pub(super) fn feasible(&mut self, mut c: Candidate) -> Candidate {
        if !c.infeasible.is_empty() || !self.check_horizon {
            return c;
        }
        self.simulations += 1;
        let (q, qd) = (
            SVector::<f64, N>::from_column_slice(&c.q),
            SVector::<f64, N>::from_column_slice(&c.qd_minus),
        );
        if let Some(e) = self.hold(&q, &qd, self.spec.horizon) {
            c.infeasible
                .push(format!("within {} s of the impact: {e}", self.spec.horizon));
        }
        c
    }

    /// Why the run from (q, q̇) for `horizon` with the servos holding the
    /// posture fails (a protected point on the ground, or the run's own
    /// failure); `None` when it does not.
    pub(super) fn hold(
        &mut self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        horizon: f64,
    ) -> Option<String> {
        let config = self.horizon_config(horizon);
        let mut hold = HoldPosture {
            joints: self.model.info().joints.len(),
        };
        let (_, error) = simulate(
            self.model,
            q,
            qd,
            &config,
            self.surface,
            &mut hold,
            &mut Discard,
        );
        error.map(|e| e.to_string())
    }
}
