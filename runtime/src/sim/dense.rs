//! Dense output of one accepted step: the state anywhere inside it without
//! integrating again (event location, output samples).
//!
//! q is the quintic Hermite interpolant of (q, q̇, q̈) at both ends, q̇ its
//! derivative (so q̇ = dq/dt holds inside the step too), and each work
//! accumulator the cubic Hermite interpolant of (W, Ẇ) at both ends. The
//! interpolation error is O(h⁶) in q and O(h⁴) in W, below the step's own
//! error for the steps the error control accepts. q̈ is read as the
//! interpolant's second derivative only where an estimate will do (the
//! outcome's calm test, [`Dense::acceleration_at`]).

use nalgebra::SVector;

use crate::sim::flow::{Continuous, Flow, Work};

/// One step's ends: state and flow at t0 and at t0 + h.
#[derive(Clone, Copy, Debug)]
pub struct Dense<const N: usize> {
    pub t0: f64,
    pub h: f64,
    x0: Continuous<N>,
    a0: SVector<f64, N>,
    w0: Work,
    x1: Continuous<N>,
    a1: SVector<f64, N>,
    w1: Work,
}

impl<const N: usize> Dense<N> {
    pub fn new(
        t0: f64,
        h: f64,
        (x0, f0): (&Continuous<N>, &Flow<N>),
        (x1, f1): (&Continuous<N>, &Flow<N>),
    ) -> Self {
        Dense {
            t0,
            h,
            x0: *x0,
            a0: f0.qdd,
            w0: f0.work_rate,
            x1: *x1,
            a1: f1.qdd,
            w1: f1.work_rate,
        }
    }

    /// The state at t0 + τ, 0 ≤ τ ≤ h (the ends exactly).
    pub fn at(&self, tau: f64) -> Continuous<N> {
        if tau <= 0.0 {
            return self.x0;
        }
        if tau >= self.h {
            return self.x1;
        }
        let h = self.h;
        let s = tau / h;
        let (s2, s3) = (s * s, s * s * s);
        let (s4, s5) = (s3 * s, s3 * s2);
        // Quintic Hermite basis (values) and its derivative (per unit s).
        let p0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
        let p1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
        let p2 = 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5;
        let p3 = 1.0 - p0;
        let p4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
        let p5 = 0.5 * s3 - s4 + 0.5 * s5;
        let d0 = -30.0 * s2 + 60.0 * s3 - 30.0 * s4;
        let d1 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4;
        let d2 = s - 4.5 * s2 + 6.0 * s3 - 2.5 * s4;
        let d3 = -d0;
        let d4 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4;
        let d5 = 1.5 * s2 - 4.0 * s3 + 2.5 * s4;
        let (x0, x1) = (&self.x0, &self.x1);
        let q = x0.q * p0
            + x0.qd * (p1 * h)
            + self.a0 * (p2 * h * h)
            + x1.q * p3
            + x1.qd * (p4 * h)
            + self.a1 * (p5 * h * h);
        let qd = (x0.q * d0 + x1.q * d3) / h
            + x0.qd * d1
            + self.a0 * (d2 * h)
            + x1.qd * d4
            + self.a1 * (d5 * h);
        // Cubic Hermite of the work.
        let c0 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let c1 = (s3 - 2.0 * s2 + s) * h;
        let c2 = 1.0 - c0;
        let c3 = (s3 - s2) * h;
        Continuous {
            q,
            qd,
            work: x0.work * c0 + self.w0 * c1 + x1.work * c2 + self.w1 * c3,
        }
    }

    /// The step's two ends: state and (exact) q̈.
    pub fn ends(&self) -> [(&Continuous<N>, &SVector<f64, N>); 2] {
        [(&self.x0, &self.a0), (&self.x1, &self.a1)]
    }

    /// The interpolant's q̈ at t0 + τ, 0 ≤ τ ≤ h: the ends' q̈ exactly, inside
    /// the step within O(h⁴) of the flow's (the quintic's second
    /// derivative, a cubic; it reproduces any quintic motion exactly).
    pub fn acceleration_at(&self, tau: f64) -> SVector<f64, N> {
        let h = self.h;
        let s = (tau / h).clamp(0.0, 1.0);
        let (s2, s3) = (s * s, s * s * s);
        // Second derivatives (per unit s²) of the basis of `at`.
        let e0 = -60.0 * s + 180.0 * s2 - 120.0 * s3;
        let e1 = -36.0 * s + 96.0 * s2 - 60.0 * s3;
        let e2 = 1.0 - 9.0 * s + 18.0 * s2 - 10.0 * s3;
        let e4 = -24.0 * s + 84.0 * s2 - 60.0 * s3;
        let e5 = 3.0 * s - 12.0 * s2 + 10.0 * s3;
        let (x0, x1) = (&self.x0, &self.x1);
        (x0.q - x1.q) * (e0 / (h * h)) + (x0.qd * e1 + x1.qd * e4) / h + self.a0 * e2 + self.a1 * e5
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::flow::Work;

    /// q(t) = Σ c_k t^k up to t⁵ in each coordinate, from t0 = 0.3 over h = 0.02.
    fn quintic(t: f64) -> [SVector<f64, 2>; 3] {
        let c = [
            [0.1, -2.0, 3.0, 40.0, -500.0, 7000.0],
            [1.0, 0.5, -8.0, 0.0, 90.0, -3000.0],
        ];
        let eval = |d: usize| {
            SVector::<f64, 2>::from_fn(|i, _| {
                (d..6)
                    .map(|k| {
                        let falling: f64 = (0..d).map(|m| (k - m) as f64).product();
                        c[i][k] * falling * t.powi((k - d) as i32)
                    })
                    .sum()
            })
        };
        [eval(0), eval(1), eval(2)]
    }

    #[test]
    fn a_quintic_motion_is_interpolated_exactly_to_its_acceleration() {
        let (t0, h) = (0.3, 0.02);
        let end = |t: f64| {
            let [q, qd, qdd] = quintic(t);
            let x = Continuous {
                q,
                qd,
                work: Work::default(),
            };
            (x, qdd)
        };
        let ((x0, a0), (x1, a1)) = (end(t0), end(t0 + h));
        let dense = Dense {
            t0,
            h,
            x0,
            a0,
            w0: Work::default(),
            x1,
            a1,
            w1: Work::default(),
        };
        for k in 0..=10 {
            let tau = h * k as f64 / 10.0;
            let [q, qd, qdd] = quintic(t0 + tau);
            let x = dense.at(tau);
            let scale = 1.0 + qdd.norm();
            assert!((x.q - q).norm() < 1e-12 * (1.0 + q.norm()), "q at {tau}");
            assert!((x.qd - qd).norm() < 1e-11 * (1.0 + qd.norm()), "q̇ at {tau}");
            let a = dense.acceleration_at(tau);
            assert!(
                (a - qdd).norm() < 1e-9 * scale,
                "q̈ at {tau}: {a} against {qdd}"
            );
        }
    }
}
