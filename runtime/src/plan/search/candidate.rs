//! One candidate of the posture search: placed on the ground, given the
//! fall's momentum, its impact solved (paper Eq. 3, with the joints at
//! their stops) with its in-joint impulses (Eq. 4/8), and its cost.

use nalgebra::{SMatrix, SVector, Vector2};

use crate::dynamics::impact::{ConstraintId, ImpactConstraint, ImpactResult, solve_impact};
use crate::dynamics::in_joint::{JointType, in_joint_impulses};
use crate::dynamics::stance::stance_load;
use crate::model::{Model, PointRole};
use crate::plan::search::{Candidate, Point, Searcher, TouchdownOrder};

/// What the impact leaves at the touching feet.
struct Feet {
    /// (foot, impulse [x, y] on the robot) of every touching foot.
    impulses: Vec<(String, [f64; 2])>,
    on_points: Vec<(usize, Vector2<f64>)>,
    /// The fastest touching foot's velocity after the impact.
    tip_velocity_after: [f64; 2],
    tip_speed: f64,
}

impl<M: Model<N>, const N: usize> Searcher<'_, M, N> {
    /// The cost of a candidate (feasibility at contact only).
    pub(super) fn evaluate(&mut self, x: &Point) -> Option<Candidate> {
        self.evaluations += 1;
        let model = self.model;
        let q = self.configuration(x)?;
        let mut infeasible = self.touching(&q);
        let stance_load = self
            .both()
            .then(|| stance_load(model, &q, self.feet, self.fall.friction));
        if let (Some(limit), Some(load)) = (self.spec.stance_load, stance_load)
            && load > limit
        {
            infeasible.push(format!(
                "the servos cannot hold the landing posture (stance load {load:.2} > {limit})"
            ));
        }
        let qd = self.fall_velocity(x, &q)?;
        let r = self.impact(&q, &qd)?;
        let ke0 = model.kinetic_energy(&q, &qd);
        let ke1 = model.kinetic_energy(&q, &r.qd_plus);
        let feet = self.feet_after(&q, &r);
        let info = model.info();
        let mut on_stops = Vec::new();
        for j in info.joints {
            if let Some(p) = r.impulse_of(ConstraintId::Stop(j.coordinate)) {
                on_stops.push((j.coordinate, p[0]));
            }
        }
        let harmful = in_joint_impulses(model, &q, &(r.qd_plus - qd), &feet.on_points, &on_stops)
            .map(|ji| {
                ji.joints
                    .iter()
                    .filter(|j| matches!(j.joint, JointType::Revolute { .. }))
                    .map(|j| j.child_axis.perpendicular.abs())
                    .sum::<f64>()
            })
            .unwrap_or(f64::INFINITY);
        let stability = self.stability(&q);
        let w = &self.spec.weights;
        // From q: a levelling joint's angle is set there, not in x.
        let deviation: f64 = info
            .joints
            .iter()
            .zip(&self.reference)
            .map(|(j, b)| (q[j.coordinate] - b).powi(2))
            .sum::<f64>()
            + q[2].powi(2);
        let com_after = (model.com_jacobian(&q) * r.qd_plus).norm();
        let cost = w.posture * deviation
            + w.com_velocity * com_after
            + w.stability * stability
            + w.tip_velocity * feet.tip_speed
            + w.harmful_impulse * harmful
            + w.remaining_energy * ke1 / ke0.max(1e-12);
        Some(Candidate {
            q: q.as_slice().to_vec(),
            qd_minus: qd.as_slice().to_vec(),
            qd_plus: r.qd_plus.as_slice().to_vec(),
            impulses: feet.impulses,
            tip_velocity_after: feet.tip_velocity_after,
            stability_index: stability,
            tip_speed: feet.tip_speed,
            harmful_impulse: harmful,
            kinetic_energy_before: ke0,
            kinetic_energy_after: ke1,
            stance_load,
            cost: if infeasible.is_empty() {
                cost
            } else {
                f64::INFINITY
            },
            infeasible,
        })
    }

    fn both(&self) -> bool {
        self.spec.touchdown == TouchdownOrder::BothAtOnce
    }

    /// Why the candidate is infeasible at contact: points other than the
    /// touching feet (and markers) on or below the ground.
    fn touching(&self, q: &SVector<f64, N>) -> Vec<String> {
        let model = self.model;
        let info = model.info();
        let mut infeasible = Vec::new();
        let (a, b) = self.feet;
        let both = self.both();
        for (i, p) in info.points.iter().enumerate() {
            if i == a || (both && i == b) || p.role == PointRole::Marker {
                continue;
            }
            if model.point_position(i, q).y < 1e-6 {
                infeasible.push(format!("`{}` touches at contact", p.name));
            }
        }
        infeasible
    }

    /// Joint speeds, then the base from the fall's momentum: A q̇ = m v,
    /// a q̇ = 0 (3 rows in the base velocities).
    pub(super) fn fall_velocity(&self, x: &Point, q: &SVector<f64, N>) -> Option<SVector<f64, N>> {
        let model = self.model;
        let info = model.info();
        let mut qd = SVector::<f64, N>::zeros();
        for (j, &v) in info.joints.iter().zip(&x.speeds) {
            qd[j.coordinate] = v;
        }
        let rows: SMatrix<f64, 3, N> = {
            let mut r = SMatrix::<f64, 3, N>::zeros();
            r.fixed_rows_mut::<2>(0)
                .copy_from(&model.linear_momentum_rows(q));
            r.fixed_rows_mut::<1>(2)
                .copy_from(&model.angular_momentum_row(q));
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
        Some(qd)
    }

    /// The impact: the touching feet and the joints at their stops.
    fn impact(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> Option<ImpactResult<N>> {
        let model = self.model;
        let info = model.info();
        let (a, b) = self.feet;
        let (e_t, e_n) = self.fall.restitution;
        let mut constraints = vec![
            ImpactConstraint::contact(info.points[a].name, &model.point_jacobian(a, q), e_n, e_t)
                .at_point(a)
                .with_friction(self.fall.friction),
        ];
        if self.both() {
            constraints.push(
                ImpactConstraint::contact(
                    info.points[b].name,
                    &model.point_jacobian(b, q),
                    e_n,
                    e_t,
                )
                .at_point(b)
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
        solve_impact(&model.mass_matrix(q), qd, &constraints).ok()
    }

    /// The touching feet's impulses and velocities after the impact.
    fn feet_after(&self, q: &SVector<f64, N>, r: &ImpactResult<N>) -> Feet {
        let model = self.model;
        let info = model.info();
        let (a, b) = self.feet;
        let mut impulses = Vec::new();
        let mut on_points = Vec::new();
        let mut tip_velocity_after = [0.0, 0.0];
        let mut tip_speed: f64 = 0.0;
        let feet: Vec<usize> = if self.both() { vec![a, b] } else { vec![a] };
        for &f in &feet {
            let name = info.points[f].name;
            let p = r
                .impulse_of(ConstraintId::Point(f))
                .map_or(Vector2::zeros(), |p| Vector2::new(p[0], p[1]));
            impulses.push((name.to_string(), [p.x, p.y]));
            on_points.push((f, p));
            let v = model.point_jacobian(f, q) * r.qd_plus;
            if v.norm() >= tip_speed {
                tip_speed = v.norm();
                tip_velocity_after = [v.x, v.y];
            }
        }
        Feet {
            impulses,
            on_points,
            tip_velocity_after,
            tip_speed,
        }
    }

    /// Stability: the COM over the feet (both: the middle; first foot:
    /// the paper's index, 0 over the touching foot).
    fn stability(&self, q: &SVector<f64, N>) -> f64 {
        let model = self.model;
        let (a, b) = self.feet;
        let com = model.com_position(q).x;
        let (xa, xb) = (model.point_position(a, q).x, model.point_position(b, q).x);
        if self.both() {
            (com - 0.5 * (xa + xb)).abs() / (0.5 * (xb - xa).abs()).max(0.01)
        } else {
            (com - xa).abs() / (0.5 * (xb - xa).abs()).max(0.01)
        }
    }
}
