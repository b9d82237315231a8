//! A goal's row at one state (paper Eq. 6, 9, 11): g, ġ, T_d and J̇_d q̇
//! from the generated Jacobians, the approach law's a_d, the force rows on
//! rigid and deformable ground, "reach the surface".

use nalgebra::{SMatrix, SVector, Vector2, Vector3};

use crate::contact::Compliant;
use crate::control::goals::{Goal, GoalError, Law, LawUsed, Resolved};
use crate::model::Model;
use crate::numerics::Axis;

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
    pub ground: Option<&'a dyn Compliant>,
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
                reason: self.when.reason(),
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
    ground: &dyn Compliant,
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
    let penetration = ground.level() - position.y;
    let (c, dc_dp) = ground.damping(penetration);
    if c <= 0.0 {
        return None;
    }
    let p_dot = -v.y;
    let d = (position - anchor)[k];
    let spring_slope = ground.spring_slope(d);
    let force = ground.anchored_force(anchor, position, v).force[k];
    Some(ForceRateRow {
        force,
        jacobian: jac.row(k) * -c,
        rhs_offset: spring_slope * v[k]
            + dc_dp * p_dot * v[k]
            + c * model.point_jdot_qd(point, q, qd)[k],
    })
}
