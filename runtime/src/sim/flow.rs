//! The continuous part of the hybrid system: q̈ for a frozen set of contact
//! and joint modes (paper Eq. 1 with the servo torques, the deformable
//! ground's forces and the active switching constraints).

use std::ops::{Add, Mul};

use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector2};

use crate::contact::Surface;
use crate::dynamics::constrained::{ConstraintRows, SolveError, solve};
use crate::model::{Model, ModelInfo};
use crate::sim::servo::{CommandSchedule, Servo, ServoTorque};

/// Work done on the robot since the start, J, by source. Integrated with
/// the state, so the energy balance closes to the integrator's accuracy.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Work {
    /// ∫ τ·q̇ dt of the servos.
    pub servo: f64,
    /// ∫ F_damper·v dt of the deformable ground's dampers (≤ 0).
    pub damper: f64,
    /// ∫ λ q̇_j dt of the speed-limit constraints (≤ 0).
    pub speed_limit: f64,
    /// ∫ λ·(T q̇) dt of the contact and stop constraints: zero for exact
    /// constraints, so it measures the drift correction's effect.
    pub constraint: f64,
}

impl Add for Work {
    type Output = Work;
    fn add(self, o: Work) -> Work {
        Work {
            servo: self.servo + o.servo,
            damper: self.damper + o.damper,
            speed_limit: self.speed_limit + o.speed_limit,
            constraint: self.constraint + o.constraint,
        }
    }
}

impl Mul<f64> for Work {
    type Output = Work;
    fn mul(self, s: f64) -> Work {
        Work {
            servo: self.servo * s,
            damper: self.damper * s,
            speed_limit: self.speed_limit * s,
            constraint: self.constraint * s,
        }
    }
}

/// The integrated state: q, q̇ and the work accumulators.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Continuous<const N: usize> {
    pub q: SVector<f64, N>,
    pub qd: SVector<f64, N>,
    pub work: Work,
}

/// A tip's relation to the ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactMode {
    Open,
    /// Rigid ground: the tip is held at `anchor` (x and y).
    Pivot {
        anchor: Vector2<f64>,
    },
    /// Rigid ground, sliding: only the normal row is held (y = `height`),
    /// the tip moves freely along the surface until its tangential velocity
    /// vanishes (then it pivots). The state a pivot falls back to when
    /// holding it would need a pulling normal force (Painlevé-like cases),
    /// and the state after an impact whose tangential row slipped.
    Slide {
        height: f64,
    },
    /// Deformable ground: a spring-damper anchored at `anchor`; `loaded`
    /// while its normal force is positive.
    Anchored {
        anchor: Vector2<f64>,
        loaded: bool,
    },
}

/// A revolute joint's switching constraint (SPEC.md §5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointMode {
    Free,
    /// Held at its upper (or lower) angle limit: q̈_j = 0.
    AtStop {
        upper: bool,
    },
    /// Held at its speed limit (positive or negative): q̈_j = 0.
    AtSpeed {
        positive: bool,
    },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Modes {
    /// One per contact tip, in the order of [`System::tips`].
    pub contacts: Vec<ContactMode>,
    /// One per revolute joint.
    pub joints: Vec<JointMode>,
}

/// Baumgarte stabilisation of the closed constraints:
/// `T q̈ = −J̇ q̇ − kv (T q̇ − v*) − kp (c(q) − c*)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stabilization {
    /// kv, 1/s.
    pub velocity_gain: f64,
    /// kp, 1/s².
    pub position_gain: f64,
}

/// Position and Jacobian of a tip, computed once per evaluation.
#[derive(Clone, Copy, Debug)]
struct TipKinematics<const N: usize> {
    position: Vector2<f64>,
    jacobian: SMatrix<f64, 2, N>,
}

/// Everything fixed during a simulation.
pub struct System<'a, M, const N: usize> {
    pub model: &'a M,
    pub info: &'static ModelInfo,
    /// Point indices of the tips that may touch the ground.
    pub tips: Vec<usize>,
    /// Point indices of the protected points (a crash if below the ground).
    pub protected: Vec<usize>,
    pub surface: Option<&'a dyn Surface>,
    pub servos: Vec<Servo>,
    pub powered: bool,
    pub stabilization: Stabilization,
}

/// q̈ and everything else known at one state.
#[derive(Clone, Debug)]
pub struct Flow<const N: usize> {
    pub qdd: SVector<f64, N>,
    pub work_rate: Work,
    /// Per joint.
    pub torque: Vec<ServoTorque>,
    /// Per tip: the ground force on the robot (λ of a pivot, the applied
    /// spring-damper force of an anchored tip), N.
    pub contact_force: Vec<Vector2<f64>>,
    /// Per tip: a pivot's λ_y, or an anchored tip's spring-damper F_y
    /// before the no-pulling rule; 0 for open tips.
    pub normal_force: Vec<f64>,
    /// Per joint: the multiplier of its switching constraint (0 if free).
    pub joint_lambda: Vec<f64>,
    /// Energy in the loaded springs of the deformable ground, J.
    pub stored_energy: f64,
}

impl<'a, M: Model<N>, const N: usize> System<'a, M, N> {
    /// Angle limit the joint is held at, by mode.
    fn stop_angle(&self, j: usize, upper: bool) -> f64 {
        let joint = &self.info.joints[j];
        if upper { joint.upper } else { joint.lower }
    }

    /// Paper Eq. (1) with the servo torques and the ground forces, for the
    /// given modes, at time `t` (the servo reference moves with time).
    pub fn flow(
        &self,
        t: f64,
        x: &Continuous<N>,
        modes: &Modes,
        schedule: &CommandSchedule,
    ) -> Result<Flow<N>, SolveError> {
        let (q, qd) = (&x.q, &x.qd);
        let (mass, mut forces) = self.model.mass_matrix_and_d_eom(q, qd);
        let joints = self.info.joints;
        let mut work_rate = Work::default();
        let mut torque = Vec::with_capacity(joints.len());
        for (j, joint) in joints.iter().enumerate() {
            let c = joint.coordinate;
            let tau = if self.powered {
                self.servos[j].torque(
                    schedule.feedforward(j),
                    schedule.reference(j, t),
                    schedule.velocity(j),
                    q[c],
                    qd[c],
                )
            } else {
                ServoTorque {
                    demanded: 0.0,
                    applied: 0.0,
                }
            };
            forces[c] += tau.applied;
            work_rate.servo += tau.applied * qd[c];
            torque.push(tau);
        }
        let tips = self.tips.len();
        // Position and Jacobian of every tip touching the ground, once.
        let kinematics: Vec<Option<TipKinematics<N>>> = modes
            .contacts
            .iter()
            .zip(&self.tips)
            .map(|(mode, &p)| {
                (*mode != ContactMode::Open).then(|| TipKinematics {
                    position: self.model.point_position(p, q),
                    jacobian: self.model.point_jacobian(p, q),
                })
            })
            .collect();
        let mut contact_force = vec![Vector2::zeros(); tips];
        let mut normal_force = vec![0.0; tips];
        let mut stored_energy = 0.0;
        let mut rows = 0;
        for (i, mode) in modes.contacts.iter().enumerate() {
            match mode {
                ContactMode::Open => {}
                ContactMode::Pivot { .. } => rows += 2,
                ContactMode::Slide { .. } => rows += 1,
                ContactMode::Anchored { anchor, loaded } => {
                    let TipKinematics {
                        position,
                        jacobian: jac,
                    } = kinematics[i].expect("touching tips have kinematics");
                    let surface = self.surface.expect("anchored tips need a surface");
                    let f = surface.anchored_force(*anchor, position, jac * qd);
                    normal_force[i] = f.force.y;
                    if *loaded {
                        forces += jac.transpose() * f.force;
                        contact_force[i] = f.force;
                        work_rate.damper += f.damper_power;
                        stored_energy += f.stored_energy;
                    }
                }
            }
        }
        rows += modes
            .joints
            .iter()
            .filter(|m| **m != JointMode::Free)
            .count();
        let system = self.constraint_rows(rows, q, qd, modes, &kinematics);
        let solution = solve(&mass, &forces, &system)?;
        let lambda = &solution.lambda;
        let mut joint_lambda = vec![0.0; joints.len()];
        let mut k = 0;
        for (i, mode) in modes.contacts.iter().enumerate() {
            let (f, rows) = match mode {
                ContactMode::Pivot { .. } => (Vector2::new(lambda[k], lambda[k + 1]), 2),
                ContactMode::Slide { .. } => (Vector2::new(0.0, lambda[k]), 1),
                _ => continue,
            };
            k += rows;
            let v = kinematics[i]
                .expect("touching tips have kinematics")
                .jacobian
                * qd;
            work_rate.constraint += f.dot(&v);
            contact_force[i] = f;
            normal_force[i] = f.y;
        }
        for (j, mode) in modes.joints.iter().enumerate() {
            let c = joints[j].coordinate;
            match mode {
                JointMode::Free => continue,
                JointMode::AtStop { .. } => work_rate.constraint += lambda[k] * qd[c],
                JointMode::AtSpeed { .. } => work_rate.speed_limit += lambda[k] * qd[c],
            }
            joint_lambda[j] = lambda[k];
            k += 1;
        }
        Ok(Flow {
            qdd: solution.qdd,
            work_rate,
            torque,
            contact_force,
            normal_force,
            joint_lambda,
            stored_energy,
        })
    }

    /// The rows of every closed constraint, assembled once.
    fn constraint_rows(
        &self,
        rows: usize,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        modes: &Modes,
        kinematics: &[Option<TipKinematics<N>>],
    ) -> ConstraintRows<N> {
        let Stabilization {
            velocity_gain: kv,
            position_gain: kp,
        } = self.stabilization;
        let mut jacobian = DMatrix::zeros(rows, N);
        let mut rhs = DVector::zeros(rows);
        let mut k = 0;
        for (i, mode) in modes.contacts.iter().enumerate() {
            let p = self.tips[i];
            if let ContactMode::Pivot { anchor } = mode {
                let TipKinematics {
                    position,
                    jacobian: jac,
                } = kinematics[i].expect("touching tips have kinematics");
                let drift = position - anchor;
                let b = -self.model.point_jdot_qd(p, q, qd) - kv * (jac * qd) - kp * drift;
                jacobian.rows_mut(k, 2).copy_from(&jac);
                rhs[k] = b.x;
                rhs[k + 1] = b.y;
                k += 2;
            }
            if let ContactMode::Slide { height } = mode {
                let TipKinematics {
                    position,
                    jacobian: jac,
                } = kinematics[i].expect("touching tips have kinematics");
                let drift = position.y - height;
                let b =
                    -self.model.point_jdot_qd(p, q, qd).y - kv * (jac.row(1) * qd)[0] - kp * drift;
                jacobian.row_mut(k).copy_from(&jac.row(1));
                rhs[k] = b;
                k += 1;
            }
        }
        for (j, mode) in modes.joints.iter().enumerate() {
            let c = self.info.joints[j].coordinate;
            let b = match *mode {
                JointMode::Free => continue,
                JointMode::AtStop { upper } => {
                    -kv * qd[c] - kp * (q[c] - self.stop_angle(j, upper))
                }
                JointMode::AtSpeed { positive } => {
                    let limit = self.info.joints[j].max_speed;
                    -kv * (qd[c] - if positive { limit } else { -limit })
                }
            };
            jacobian[(k, c)] = 1.0;
            rhs[k] = b;
            k += 1;
        }
        ConstraintRows { jacobian, rhs }
    }
}

/// One classical Runge–Kutta step of size `h` from `x` at `t` with frozen
/// modes and schedule; returns the new state.
pub fn rk4_step<M: Model<N>, const N: usize>(
    system: &System<M, N>,
    t: f64,
    x: &Continuous<N>,
    k1: &Flow<N>,
    h: f64,
    modes: &Modes,
    schedule: &CommandSchedule,
) -> Result<Continuous<N>, SolveError> {
    // Stage i moves q with the velocity of stage i − 1 and q̇ with its q̈.
    let stage = |from: &Continuous<N>, f: &Flow<N>, a: f64| Continuous {
        q: x.q + from.qd * a,
        qd: x.qd + f.qdd * a,
        work: x.work + f.work_rate * a,
    };
    let x2 = stage(x, k1, h / 2.0);
    let k2 = system.flow(t + h / 2.0, &x2, modes, schedule)?;
    let x3 = stage(&x2, &k2, h / 2.0);
    let k3 = system.flow(t + h / 2.0, &x3, modes, schedule)?;
    let x4 = stage(&x3, &k3, h);
    let k4 = system.flow(t + h, &x4, modes, schedule)?;
    let w = h / 6.0;
    Ok(Continuous {
        q: x.q + (x.qd + x2.qd * 2.0 + x3.qd * 2.0 + x4.qd) * w,
        qd: x.qd + (k1.qdd + k2.qdd * 2.0 + k3.qdd * 2.0 + k4.qdd) * w,
        work: x.work + (k1.work_rate + k2.work_rate * 2.0 + k3.work_rate * 2.0 + k4.work_rate) * w,
    })
}
