//! The impact of one instant (paper Eq. 3 as one complementarity problem,
//! [`crate::dynamics::impact`]) and its in-joint impulses (paper Eq. 4/8),
//! applied to the simulation's state and recorded.

use std::collections::BTreeMap;

use nalgebra::{SVector, Vector2};

use crate::dynamics::impact::{ConstraintId, ImpactConstraint, solve_impact};
use crate::dynamics::in_joint::in_joint_impulses;
use crate::model::Model;
use crate::sim::active_set::ImpactCandidates;
use crate::sim::flow::{JointMode, Modes};
use crate::sim::record::{ImpactRecord, JointImpulseRecord};
use crate::sim::simulate::{SimError, VELOCITY_TOLERANCE};

use super::simulate::Sim;

impl<M: Model<N>, const N: usize> Sim<'_, M, N> {
    /// Solves the impact of `candidates` and applies q̇⁺. Arriving tips
    /// that were open in `before` get a `touchdown` event first.
    pub(super) fn impact(
        &mut self,
        candidates: &ImpactCandidates,
        before: &Modes,
    ) -> Result<(), SimError> {
        let (q, qd_minus) = (self.x.q, self.x.qd);
        let model = self.system.model;
        let info = self.system.info;
        let friction = self
            .system
            .surface
            .map_or(crate::contact::Friction::NoSlip, |s| s.friction());
        let mut constraints = Vec::new();
        let mut restitution = Vec::new();
        for &(i, e_t, e_n, arriving) in &candidates.tips {
            let name = self.tip_name(i);
            if arriving && before.contacts[i] == crate::sim::flow::ContactMode::Open {
                let v = self.tip_velocity(i);
                let mut values = BTreeMap::new();
                values.insert("normal_speed", -v.y);
                values.insert("tangential_speed", v.x);
                self.emit("touchdown", name.clone(), values, None)?;
            }
            let jac = model.point_jacobian(self.system.tips[i], &q);
            constraints.push(
                ImpactConstraint::contact(&name, &jac, e_n, e_t)
                    .at_point(self.system.tips[i])
                    .with_friction(if candidates.sticking.contains(&i) {
                        crate::contact::Friction::NoSlip
                    } else {
                        friction
                    }),
            );
            restitution.push((name, [e_t, e_n]));
        }
        for &(j, upper, _) in &candidates.stops {
            let name = format!("{}_stop", info.joints[j].name);
            constraints.push(ImpactConstraint::joint_stop(
                &name,
                info.joints[j].coordinate,
                upper,
            ));
        }
        let mass = model.mass_matrix(&q);
        let solve = |constraints: &[ImpactConstraint]| {
            solve_impact(&mass, &qd_minus, constraints).map_err(|e| SimError::ImpactInconsistent {
                t: self.t,
                message: e.to_string(),
            })
        };
        let mut result = solve(&constraints)?;
        // No Zeno: a resting tip (stop) that this impact would lift
        // (release) slower than the resting speed stays closed.
        let resting = self.system.surface.map_or(0.0, |s| s.resting_speed());
        let mut held = Vec::new();
        for (k, &(i, .., arriving)) in candidates.tips.iter().enumerate() {
            let v = model.point_jacobian(self.system.tips[i], &q) * result.qd_plus;
            if !arriving && v.y > 0.0 && v.y < resting {
                constraints[k] = constraints[k].clone().held();
                held.push(self.tip_name(i));
            }
        }
        let offset = candidates.tips.len();
        for (k, &(j, upper, arriving)) in candidates.stops.iter().enumerate() {
            let c = info.joints[j].coordinate;
            let inward = if upper { -1.0 } else { 1.0 } * result.qd_plus[c];
            if !arriving && inward > 0.0 && inward < self.config.stop_resting_speed {
                constraints[offset + k] = constraints[offset + k].clone().held();
                held.push(format!("{}_stop", info.joints[j].name));
            }
        }
        if !held.is_empty() {
            result = solve(&constraints)?;
        }
        let ke_before = model.kinetic_energy(&q, &qd_minus);
        let ke_after = model.kinetic_energy(&q, &result.qd_plus);
        self.x.qd = result.qd_plus;
        self.impact_loss += ke_before - ke_after;
        let s = &mut self.summary;
        s.max_complementarity_residual = s.max_complementarity_residual.max(result.residual);
        // Speed-limit constraints do not act in impacts; the acceleration
        // problem decides them again. A joint the impact slowed by less
        // than the resting speed is offered to it as still at its limit
        // (else the release and the reach a few µs later can cycle with a
        // resting contact: Zeno).
        for (j, mode) in self.modes.joints.iter_mut().enumerate() {
            if let JointMode::AtSpeed { positive } = *mode {
                let joint = &info.joints[j];
                let v = result.qd_plus[joint.coordinate];
                let near = v.abs() >= joint.max_speed - self.config.stop_resting_speed;
                if !(near && positive == (v > 0.0)) {
                    *mode = JointMode::Free;
                }
            }
        }
        let mut record = ImpactRecord {
            contact_impulses: Vec::new(),
            stop_impulses: Vec::new(),
            released: result.released.clone(),
            sliding: result.sliding(),
            bounced: Vec::new(),
            restitution,
            kinetic_energy_before: ke_before,
            kinetic_energy_after: ke_after,
            qd_minus: qd_minus.as_slice().to_vec(),
            qd_plus: result.qd_plus.as_slice().to_vec(),
            joint_impulses: Vec::new(),
            rotational_residual: 0.0,
            complementarity_residual: result.residual,
            held,
        };
        let mut on_points = Vec::new();
        for &(i, ..) in &candidates.tips {
            let name = self.tip_name(i);
            if let Some(r) = result.impulse_of(ConstraintId::Point(self.system.tips[i])) {
                record.contact_impulses.push((name.clone(), [r[0], r[1]]));
                on_points.push((self.system.tips[i], Vector2::new(r[0], r[1])));
                if self.tip_velocity(i).y > VELOCITY_TOLERANCE {
                    record.bounced.push(name);
                }
            }
        }
        let mut on_stops = Vec::new();
        for &(j, ..) in &candidates.stops {
            let joint = &info.joints[j];
            if let Some(r) = result.impulse_of(ConstraintId::Stop(joint.coordinate)) {
                record.stop_impulses.push((joint.name.to_string(), r[0]));
                on_stops.push((joint.coordinate, r[0]));
            }
        }
        self.joint_impulses(
            &q,
            &(self.x.qd - qd_minus),
            &on_points,
            &on_stops,
            &mut record,
        )?;
        let mut values = BTreeMap::new();
        values.insert("energy_loss", ke_before - ke_after);
        self.emit("impact", String::new(), values, Some(record))
    }

    /// In-joint impulses of an impact (paper Eq. 4/8) into its record.
    fn joint_impulses(
        &self,
        q: &SVector<f64, N>,
        delta: &SVector<f64, N>,
        contacts: &[(usize, Vector2<f64>)],
        stops: &[(usize, f64)],
        record: &mut ImpactRecord,
    ) -> Result<(), SimError> {
        let result =
            in_joint_impulses(self.system.model, q, delta, contacts, stops).map_err(|e| {
                SimError::NonFinite {
                    t: self.t,
                    what: format!("in-joint impulses: {e}"),
                }
            })?;
        record.rotational_residual = result.rotational_residual;
        record.joint_impulses = result
            .joints
            .iter()
            .map(|j| JointImpulseRecord {
                joint: j.name.clone(),
                x: j.force.x,
                y: j.force.y,
                parallel: j.child_axis.parallel,
                perpendicular: j.child_axis.perpendicular,
                parent_parallel: j.parent_axis.parallel,
                parent_perpendicular: j.parent_axis.perpendicular,
                moment: j.moment,
            })
            .collect();
        Ok(())
    }
}
