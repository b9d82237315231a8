//! The continuous part of the hybrid system: q̈ for a frozen set of contact
//! and joint modes (paper Eq. 1 with the servo torques, the deformable
//! ground's forces and the closed switching constraints), in named stages
//! over fixed-size buffers: applied forces ([`System::applied`]), closed
//! rows ([`System::closed_rows`]), the solve and what it means
//! ([`System::flow`]).

use std::ops::{Add, Mul};

use nalgebra::{SMatrix, SVector, Vector2};

use crate::contact::{Friction, Surface};
use crate::dynamics::complementarity::NO_SLIP_FALLBACK;
use crate::dynamics::constrained::{ConstraintRows, SolveError, solve, solve_free};
use crate::model::{Model, ModelInfo};
use crate::sim::servo::{CommandSchedule, Servo};

/// Most tips a simulation may have (fixed-size per-tip buffers).
pub const MAX_TIPS: usize = 8;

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
    /// ∫ F_t v_t dt of sliding friction, rigid and deformable (≤ 0).
    pub friction: f64,
}

impl Add for Work {
    type Output = Work;
    fn add(self, o: Work) -> Work {
        Work {
            servo: self.servo + o.servo,
            damper: self.damper + o.damper,
            speed_limit: self.speed_limit + o.speed_limit,
            constraint: self.constraint + o.constraint,
            friction: self.friction + o.friction,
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
            friction: self.friction * s,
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
    /// Rigid ground, sticking: the tip is held at `anchor` (x and y).
    Pivot {
        anchor: Vector2<f64>,
    },
    /// Rigid ground, sliding with tangential velocity of sign `direction`:
    /// the normal row holds y = `height`, friction is −μ λ_n `direction`.
    Slide {
        height: f64,
        direction: f64,
    },
    /// Deformable ground: a spring-damper anchored at `anchor`, which never
    /// pulls (its normal force is max(0, F_y), continuous in the state);
    /// `sliding` (the sign of the tangential velocity) while its tangential
    /// force is at μ·F_n.
    Anchored {
        anchor: Vector2<f64>,
        sliding: Option<f64>,
    },
}

impl ContactMode {
    /// A rigid contact that holds the tip on the surface.
    pub fn is_closed_rigid(&self) -> bool {
        matches!(self, ContactMode::Pivot { .. } | ContactMode::Slide { .. })
    }

    /// The name used in outputs.
    pub fn name(&self) -> &'static str {
        match self {
            ContactMode::Open => "open",
            ContactMode::Pivot { .. } => "pivot",
            ContactMode::Slide { .. } => "slide",
            ContactMode::Anchored {
                sliding: Some(_), ..
            } => "anchored_sliding",
            ContactMode::Anchored { .. } => "anchored",
        }
    }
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

/// A powered servo's torque law between events (ours, SPEC.md §6): as
/// contacts and stops, frozen over a step. `Linear` gives the PD law's
/// demanded torque as it is, `AtBound` the motor's bound at the current
/// speed; the saturation event (the demanded torque through a bound) is
/// where the mode switches, so that the flow a step integrates has no kink
/// at the bound and the step need not be refined onto it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ServoMode {
    Linear,
    AtBound { upper: bool },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Modes {
    /// One per contact tip, in the order of [`System::tips`].
    pub contacts: Vec<ContactMode>,
    /// One per revolute joint.
    pub joints: Vec<JointMode>,
    /// One per revolute joint (used when [`System::frozen_saturation`]).
    pub servos: Vec<ServoMode>,
}

impl Modes {
    /// Whether any constraint is closed: a rigid contact held (pivot or
    /// slide) or a joint held (at a stop or its speed limit).
    pub fn any_closed(&self) -> bool {
        self.contacts.iter().any(ContactMode::is_closed_rigid)
            || self.joints.iter().any(|j| *j != JointMode::Free)
    }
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

/// Everything fixed during a simulation.
pub struct System<'a, M, const N: usize> {
    pub model: &'a M,
    pub info: &'static ModelInfo,
    /// Point indices of the tips that may touch the ground (≤ [`MAX_TIPS`]).
    pub tips: Vec<usize>,
    /// Point indices of the protected points (a crash if below the ground).
    pub protected: Vec<usize>,
    pub surface: Option<&'a dyn Surface>,
    pub servos: Vec<Servo>,
    pub powered: bool,
    pub stabilization: Stabilization,
    /// The adaptive methods' implicit part takes the deformable ground
    /// ([`crate::sim::integrator::GroundSplit`]).
    pub implicit_ground: bool,
    /// The servos' saturation follows [`Modes::servos`] (switched at the
    /// located saturation events) instead of clamping each state's torque:
    /// on when the saturation events are located and the servos powered.
    pub frozen_saturation: bool,
}

/// What the flow knows of one tip.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TipFlow {
    /// Position and velocity (touching tips only; zero for open ones).
    pub position: Vector2<f64>,
    pub velocity: Vector2<f64>,
    /// The ground force on the robot (λ of a rigid contact, the applied
    /// spring-damper force of an anchored tip), N.
    pub force: Vector2<f64>,
    /// A rigid contact's λ_n, or an anchored tip's spring-damper F_y before
    /// the no-pulling rule; 0 for open tips.
    pub normal: f64,
    /// μ F_n − |F_t| of a sticking contact (the friction cone's margin);
    /// +∞ without a friction limit.
    pub friction_margin: f64,
}

/// q̈ and everything else known at one state.
#[derive(Clone, Copy, Debug)]
pub struct Flow<const N: usize> {
    pub qdd: SVector<f64, N>,
    pub work_rate: Work,
    /// Servo torque per joint (first `joints` entries), before and after
    /// saturation, N·m.
    pub demanded: SVector<f64, N>,
    pub applied: SVector<f64, N>,
    /// Per tip, in the order of [`System::tips`].
    pub tips: [TipFlow; MAX_TIPS],
    /// Per joint: the multiplier of its switching constraint (0 if free).
    pub joint_lambda: SVector<f64, N>,
    /// Energy in the loaded springs of the deformable ground, J.
    pub stored_energy: f64,
}

impl<const N: usize> Flow<N> {
    /// All zero: what an evaluation starts from (it sets the friction
    /// margin of each tip it has a mode for).
    pub fn empty() -> Self {
        Flow {
            qdd: SVector::zeros(),
            work_rate: Work::default(),
            demanded: SVector::zeros(),
            applied: SVector::zeros(),
            tips: [TipFlow::default(); MAX_TIPS],
            joint_lambda: SVector::zeros(),
            stored_energy: 0.0,
        }
    }
}

/// The applied (non-constraint) part of one evaluation.
pub struct Applied<const N: usize> {
    pub mass: SMatrix<f64, N, N>,
    /// d_EOM + servo torques + deformable ground forces.
    pub forces: SVector<f64, N>,
    pub flow: Flow<N>,
}

impl<'a, M: Model<N>, const N: usize> System<'a, M, N> {
    /// Angle limit the joint is held at, by mode.
    pub fn stop_angle(&self, j: usize, upper: bool) -> f64 {
        let joint = &self.info.joints[j];
        if upper { joint.upper } else { joint.lower }
    }

    /// μ of the surface (∞ without one or for `NoSlip`).
    pub fn friction(&self) -> f64 {
        self.surface
            .map_or(Friction::NoSlip, |s| s.friction())
            .coefficient()
    }

    /// The normal force beyond which a sliding tip jams, N (the surface's
    /// `jam_force` in body weights; ∞ without a surface).
    pub fn jam_force(&self) -> f64 {
        self.surface
            .map_or(f64::INFINITY, |s| s.jam_force() * self.info.weight())
    }

    /// μ of a sliding contact: the surface's, or [`NO_SLIP_FALLBACK`] for
    /// `NoSlip` (a tip slips under μ = ∞ only where sticking would pull).
    pub fn sliding_friction(&self) -> f64 {
        let mu = self.friction();
        if mu.is_finite() { mu } else { NO_SLIP_FALLBACK }
    }

    /// Stage 1: M̄, d_EOM, the servo torques and the deformable ground's
    /// forces for the given modes; the flow without constraint forces.
    pub fn applied(
        &self,
        t: f64,
        x: &Continuous<N>,
        modes: &Modes,
        schedule: &CommandSchedule,
    ) -> Applied<N> {
        let mut flow = Flow::empty();
        let trig = self.model.trig(&x.q);
        let (mass, mut forces) = self.model.mass_matrix_and_d_eom_with(&trig, &x.q, &x.qd);
        self.add_applied(t, x, &trig, modes, schedule, &mut forces, &mut flow);
        Applied { mass, forces, flow }
    }

    /// Stage 1 in place: the servo torques and the deformable ground's
    /// forces added to `forces` (d_EOM), the rest of the stage written
    /// into `flow` (every field set again). A step evaluates the flow at
    /// each stage: nothing of the size of M̄ or a [`Flow`] is copied here.
    /// `trig`: `model.trig(&x.q)`, shared with the caller's M̄.
    #[allow(clippy::too_many_arguments)]
    pub fn add_applied(
        &self,
        t: f64,
        x: &Continuous<N>,
        trig: &M::Trig,
        modes: &Modes,
        schedule: &CommandSchedule,
        forces: &mut SVector<f64, N>,
        flow: &mut Flow<N>,
    ) {
        let (q, qd) = (&x.q, &x.qd);
        *flow = Flow::empty();
        if self.powered {
            for (j, joint) in self.info.joints.iter().enumerate() {
                let c = joint.coordinate;
                let tau = self.servos[j].torque(
                    schedule.feedforward(j),
                    schedule.reference(j, t),
                    schedule.velocity(j),
                    q[c],
                    qd[c],
                );
                let applied = if self.frozen_saturation {
                    self.servos[j].frozen(tau.demanded, qd[c], modes.servos[j])
                } else {
                    tau.applied
                };
                forces[c] += applied;
                flow.work_rate.servo += applied * qd[c];
                flow.demanded[j] = tau.demanded;
                flow.applied[j] = applied;
            }
        }
        let mu = self.friction();
        for (i, mode) in modes.contacts.iter().enumerate() {
            let tip = &mut flow.tips[i];
            tip.friction_margin = f64::INFINITY;
            let ContactMode::Anchored { anchor, sliding } = *mode else {
                continue;
            };
            let p = self.tips[i];
            // The flow's sines and cosines (J̇ q̇ unused).
            let (position, jac, _) = self.model.point_kinematics_with(trig, p, q, qd);
            tip.position = position;
            tip.velocity = jac * qd;
            let surface = self.surface.expect("anchored tips need a surface");
            let f = surface.anchored_force(anchor, tip.position, tip.velocity);
            tip.normal = f.force.y;
            // No pulling: the normal force is max(0, F_y); what the clamp
            // takes away acts as damping (it dissipates the spring's power).
            let normal = f.force.y.max(0.0);
            flow.work_rate.damper += (normal - f.spring.y) * tip.velocity.y;
            let force = match sliding {
                None => {
                    tip.friction_margin = mu * normal - f.force.x.abs();
                    flow.work_rate.damper += f.damper.x * tip.velocity.x;
                    flow.stored_energy += f.stored_energy;
                    Vector2::new(f.force.x, normal)
                }
                Some(s) => {
                    let fx = -s * mu * normal;
                    flow.work_rate.friction += fx * tip.velocity.x;
                    flow.stored_energy += f.stored_energy - f.tangential_energy;
                    Vector2::new(fx, normal)
                }
            };
            *forces += jac.transpose() * force;
            tip.force = force;
        }
    }

    /// Stage 2: the rows of every closed constraint, with their Baumgarte
    /// terms, pushed onto `rows` (given empty; built in place, not
    /// returned: a step's stages each build them); a sliding contact's
    /// force acts along n − μ s t. Fills the touching tips' kinematics
    /// into `flow`. `trig`: `model.trig(&x.q)`.
    pub fn closed_rows(
        &self,
        x: &Continuous<N>,
        trig: &M::Trig,
        modes: &Modes,
        flow: &mut Flow<N>,
        rows: &mut ConstraintRows<N>,
    ) {
        let (q, qd) = (&x.q, &x.qd);
        let Stabilization {
            velocity_gain: kv,
            position_gain: kp,
        } = self.stabilization;
        let mu = self.sliding_friction();
        for (i, mode) in modes.contacts.iter().enumerate() {
            if !mode.is_closed_rigid() {
                continue;
            }
            let (position, jac, jdot) = self.model.point_kinematics_with(trig, self.tips[i], q, qd);
            let velocity = jac * qd;
            flow.tips[i].position = position;
            flow.tips[i].velocity = velocity;
            match *mode {
                ContactMode::Pivot { anchor } => {
                    let b = -jdot - kv * velocity - kp * (position - anchor);
                    rows.push(&jac, &b);
                }
                ContactMode::Slide { height, direction } => {
                    let b = -jdot.y - kv * velocity.y - kp * (position.y - height);
                    let normal = jac.row(1).into_owned();
                    let force = if mu > 0.0 {
                        normal - jac.row(0) * (mu * direction)
                    } else {
                        normal
                    };
                    rows.push_with_force(&normal, &force, b);
                }
                _ => unreachable!("closed rigid modes"),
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
                    // Drift past the limit is pulled back; a joint held
                    // just below it (kept through an impact) is not pushed
                    // up to it: the constraint only resists.
                    let limit = self.info.joints[j].max_speed;
                    let over = if positive {
                        (qd[c] - limit).max(0.0)
                    } else {
                        (qd[c] + limit).min(0.0)
                    };
                    -kv * over
                }
            };
            let mut row = SMatrix::<f64, 1, N>::zeros();
            row[c] = 1.0;
            rows.push_row(&row, b);
        }
    }

    /// The closed rows at `q` with zero right-hand sides (what an implicit
    /// stage's constrained response G(q) τ keeps: [`crate::sim::integrator`]);
    /// a sliding contact's force along n − μ s t, as in [`System::closed_rows`].
    pub fn stage_rows(&self, q: &SVector<f64, N>, modes: &Modes) -> ConstraintRows<N> {
        let mu = self.sliding_friction();
        let mut rows = ConstraintRows::empty();
        for (i, mode) in modes.contacts.iter().enumerate() {
            match *mode {
                ContactMode::Pivot { .. } => {
                    let jac: SMatrix<f64, 2, N> = self.model.point_jacobian(self.tips[i], q);
                    rows.push(&jac, &Vector2::zeros());
                }
                ContactMode::Slide { direction, .. } => {
                    let jac: SMatrix<f64, 2, N> = self.model.point_jacobian(self.tips[i], q);
                    let normal = jac.row(1).into_owned();
                    let force = if mu > 0.0 {
                        normal - jac.row(0) * (mu * direction)
                    } else {
                        normal
                    };
                    rows.push_with_force(&normal, &force, 0.0);
                }
                _ => {}
            }
        }
        for (j, mode) in modes.joints.iter().enumerate() {
            if *mode != JointMode::Free {
                let mut row = SMatrix::<f64, 1, N>::zeros();
                row[self.info.joints[j].coordinate] = 1.0;
                rows.push_row(&row, 0.0);
            }
        }
        rows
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
        let mut flow = Flow::empty();
        self.flow_into(t, x, modes, schedule, &mut flow)?;
        Ok(flow)
    }

    /// [`System::flow`] into `flow` (every field set again; on an error
    /// its contents are unspecified).
    pub fn flow_into(
        &self,
        t: f64,
        x: &Continuous<N>,
        modes: &Modes,
        schedule: &CommandSchedule,
        flow: &mut Flow<N>,
    ) -> Result<(), SolveError> {
        // M̄ and d_EOM used where the model returns them (no binding
        // moves them).
        // One set of sines and cosines for M̄, d_EOM and every tip.
        let trig = self.model.trig(&x.q);
        let mut dynamics = self.model.mass_matrix_and_d_eom_with(&trig, &x.q, &x.qd);
        self.add_applied(t, x, &trig, modes, schedule, &mut dynamics.1, flow);
        let solution = if modes.any_closed() {
            let mut rows = ConstraintRows::empty();
            self.closed_rows(x, &trig, modes, flow, &mut rows);
            solve(&dynamics.0, &dynamics.1, &rows)?
        } else {
            // Free flight, anchored tips, free joints: no rows to build.
            solve_free(&dynamics.0, &dynamics.1)?
        };
        flow.qdd = solution.qdd;
        let lambda = &solution.lambda;
        let qd = &x.qd;
        let mu = self.friction();
        let mu_slide = self.sliding_friction();
        let mut k = 0;
        for (i, mode) in modes.contacts.iter().enumerate() {
            let tip = &mut flow.tips[i];
            match *mode {
                ContactMode::Pivot { .. } => {
                    let f = Vector2::new(lambda[k], lambda[k + 1]);
                    k += 2;
                    flow.work_rate.constraint += f.dot(&tip.velocity);
                    tip.force = f;
                    tip.normal = f.y;
                    tip.friction_margin = mu * f.y - f.x.abs();
                }
                ContactMode::Slide { direction, .. } => {
                    let n = lambda[k];
                    k += 1;
                    let fx = -mu_slide * direction * n;
                    flow.work_rate.constraint += n * tip.velocity.y;
                    flow.work_rate.friction += fx * tip.velocity.x;
                    tip.force = Vector2::new(fx, n);
                    tip.normal = n;
                }
                _ => {}
            }
        }
        for (j, mode) in modes.joints.iter().enumerate() {
            let c = self.info.joints[j].coordinate;
            match mode {
                JointMode::Free => continue,
                JointMode::AtStop { .. } => flow.work_rate.constraint += lambda[k] * qd[c],
                JointMode::AtSpeed { .. } => flow.work_rate.speed_limit += lambda[k] * qd[c],
            }
            flow.joint_lambda[j] = lambda[k];
            k += 1;
        }
        Ok(())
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
