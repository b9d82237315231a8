//! Additive Runge–Kutta (IMEX) steps of paper Eq. (1) in time: the servo's
//! linear PD part implicit, everything else explicit (ours, SPEC.md §6).
//!
//! The flow of [`crate::sim::flow`] is split, over one step from (t0, q0),
//! into
//!
//! ```text
//! f_I(t, q, q̇) = ( q̇,  G0 s(t, q, q̇) )              (implicit: stiff, linear)
//! f_E(t, q, q̇) = ( 0,  q̈(t, q, q̇) − G0 s(t, q, q̇) )  (explicit: the rest)
//! ```
//!
//! with `s = Kp (q_d(t) − q) + Kd (q̇_d − q̇)` the unsaturated servos'
//! torques (SPEC.md §6) and `G0 = G(q0)` the constrained inverse of paper
//! Eq. (1) at the step's start (q̈ = G(q) τ for a generalized force τ with
//! the closed rows' right-hand sides zero; M̄(q0) and the rows T(q0), F(q0)
//! of the step's frozen modes). The sum is exactly Eq. (1) at every state,
//! whatever G0 is; only the split is ours. The servo's damping
//! Kd = 1.2 N·m·s/rad on a shank of ~6e-5 kg·m² makes a pole near
//! −2e4 s⁻¹: the implicit part takes it, so the step follows the motion,
//! not the servo's time constant.
//!
//! G is frozen per step, not followed along the stages, for the cost: since
//! G0 is a constant of the step, the split stays an exact additive one
//! (f_E takes `(G(q) − G0) s`, small over a step) and the pair's additive
//! order conditions hold as they do for any split, while f_I becomes
//! linear in (q, q̇). An implicit stage `Y = X + hγ f_I(Y)` with
//! `q = Q + hγ q̇` and `δ = q̇ − V` is then one constrained solve
//!
//! ```text
//! [ M̄(q0) + hγ Kd + (hγ)² Kp   Fᵀ(q0) ] [ δ ]   [ hγ s(t, Q + hγ V, V) ]
//! [ T(q0)                       0      ] [ −μ ] = [ 0                   ]
//! ```
//!
//! (the matrix the issue names; s is affine, `s(t, Q + hγ (V + δ), V + δ)
//! = s(t, Q + hγ V, V) − (Kd + hγ Kp) δ`), whose matrix is the same for
//! every stage of the step (ESDIRK: one γ). It is factored once per step
//! ([`ConstrainedFactor`]); each stage, and the error filter, is one
//! product with that factorisation, and since `δ = hγ G0 s(t, q, q̇)` at
//! the stage's own (q, q̇), the stage's f_I is `δ / hγ` exactly.
//!
//! On deformable ground the anchored tips' spring-damper (paper Eq. 11)
//! joins the implicit part, linearised at the step's start
//! ([`GroundSplit`], `integrator.implicit_ground`): s gains
//! `F₀ − K (q − q₀) − C (q̇ − q̇₀)` and the stage matrix
//! `M̄ + hγ (Kd + C) + (hγ)² (Kp + K)`; s stays affine, so the stage is
//! still one product with the step's factorisation.
//!
//! The tableaus are Kennedy & Carpenter's (Appl. Numer. Math. 44, 2003):
//! ARK3(2)4L\[2\]SA and ARK4(3)6L\[2\]SA, an ESDIRK (L-stable, stiffly accurate)
//! paired with an explicit method sharing b, b̂ and c; and the first-order
//! IMEX Euler (forward–backward) with the explicit Euler as its embedding,
//! MuJoCo's `implicitfast` idea with the position term implicit too. Since
//! b is shared, the new state is `q⁺ = q + h Σ bᵢ q̇ᵢ`,
//! `q̇⁺ = q̇ + h Σ bᵢ q̈ᵢ` with the stages' whole flows, and the work
//! accumulators take the same quadrature `W⁺ = W + h Σ bᵢ Ẇᵢ`: the energy
//! balance is consistent with the integrator.

use nalgebra::{SMatrix, SVector};

use crate::dynamics::constrained::{ConstrainedFactor, ConstraintRows, SolveError, solve};
use crate::model::Model;
use crate::sim::flow::{ContactMode, Continuous, Flow, Modes, ServoMode, System, Work};
use crate::sim::servo::CommandSchedule;

/// The integration method between events (scenario `integrator.method`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Method {
    /// Classical explicit Runge–Kutta at a fixed largest step, halved and
    /// doubled by the energy balance; events bisected by re-integration;
    /// output times cut the steps.
    Rk4,
    /// IMEX Euler: explicit Euler for f_E, implicit Euler for f_I (first
    /// order; MuJoCo `implicitfast`-like), adaptive.
    ImexEuler,
    /// ARK3(2)4L\[2\]SA (third order, 4 stages), adaptive.
    Ark324,
    /// ARK4(3)6L\[2\]SA (fourth order, 6 stages), adaptive: the default.
    Ark436,
}

impl Method {
    /// The largest step when the scenario gives none, s.
    pub fn default_step(self) -> f64 {
        match self {
            Method::Rk4 => 5e-5,
            _ => 1e-2,
        }
    }

    /// The name used in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Method::Rk4 => "rk4",
            Method::ImexEuler => "imex_euler",
            Method::Ark324 => "ark324",
            Method::Ark436 => "ark436",
        }
    }

    /// The additive tableau of an adaptive method (`None` for RK4).
    pub fn tableau(self) -> Option<&'static Tableau> {
        match self {
            Method::Rk4 => None,
            Method::ImexEuler => Some(&IMEX_EULER),
            Method::Ark324 => Some(&ARK324),
            Method::Ark436 => Some(&ARK436),
        }
    }
}

/// Most stages of a tableau.
pub const MAX_STAGES: usize = 6;

/// An additive Runge–Kutta pair: explicit `ae`, diagonally implicit `ai`
/// with `ai[i][i] = gamma` for i ≥ 1 and `ai[0][0] = 0` (ESDIRK); shared
/// weights `b`, embedded weights `b_hat`, nodes `c`.
#[derive(Clone, Debug, PartialEq)]
pub struct Tableau {
    pub stages: usize,
    pub ae: [[f64; MAX_STAGES]; MAX_STAGES],
    pub ai: [[f64; MAX_STAGES]; MAX_STAGES],
    pub b: [f64; MAX_STAGES],
    pub b_hat: [f64; MAX_STAGES],
    pub c: [f64; MAX_STAGES],
    pub gamma: f64,
    /// Order of the method.
    pub order: u32,
    /// The local error estimate `h Σ (bᵢ − b̂ᵢ) fᵢ` scales as h^estimate_order.
    pub estimate_order: u32,
}

const Z: [f64; MAX_STAGES] = [0.0; MAX_STAGES];

const fn row(v: &[f64]) -> [f64; MAX_STAGES] {
    let mut r = Z;
    let mut i = 0;
    while i < v.len() {
        r[i] = v[i];
        i += 1;
    }
    r
}

/// IMEX Euler: stage 2 = explicit Euler on f_E, implicit Euler on f_I.
pub static IMEX_EULER: Tableau = Tableau {
    stages: 2,
    ae: [row(&[]), row(&[1.0]), Z, Z, Z, Z],
    ai: [row(&[]), row(&[0.0, 1.0]), Z, Z, Z, Z],
    b: row(&[0.0, 1.0]),
    b_hat: row(&[1.0, 0.0]),
    c: row(&[0.0, 1.0]),
    gamma: 1.0,
    order: 1,
    estimate_order: 2,
};

const G3: f64 = 1767732205903.0 / 4055673282236.0;

/// Kennedy & Carpenter ARK3(2)4L\[2\]SA.
pub static ARK324: Tableau = Tableau {
    stages: 4,
    ae: [
        row(&[]),
        row(&[1767732205903.0 / 2027836641118.0]),
        row(&[
            5535828885825.0 / 10492691773637.0,
            788022342437.0 / 10882634858940.0,
        ]),
        row(&[
            6485989280629.0 / 16251701735622.0,
            -4246266847089.0 / 9704473918619.0,
            10755448449292.0 / 10357097424841.0,
        ]),
        Z,
        Z,
    ],
    ai: [
        row(&[]),
        row(&[G3, G3]),
        row(&[
            2746238789719.0 / 10658868560708.0,
            -640167445237.0 / 6845629431997.0,
            G3,
        ]),
        row(&[
            1471266399579.0 / 7840856788654.0,
            -4482444167858.0 / 7529755066697.0,
            11266239266428.0 / 11593286722821.0,
            G3,
        ]),
        Z,
        Z,
    ],
    b: row(&[
        1471266399579.0 / 7840856788654.0,
        -4482444167858.0 / 7529755066697.0,
        11266239266428.0 / 11593286722821.0,
        G3,
    ]),
    b_hat: row(&[
        2756255671327.0 / 12835298489170.0,
        -10771552573575.0 / 22201958757719.0,
        9247589265047.0 / 10645013368117.0,
        2193209047091.0 / 5459859503100.0,
    ]),
    c: row(&[0.0, 1767732205903.0 / 2027836641118.0, 0.6, 1.0]),
    gamma: G3,
    order: 3,
    estimate_order: 3,
};

/// Kennedy & Carpenter ARK4(3)6L\[2\]SA.
pub static ARK436: Tableau = Tableau {
    stages: 6,
    ae: [
        row(&[]),
        row(&[0.5]),
        row(&[13861.0 / 62500.0, 6889.0 / 62500.0]),
        row(&[
            -116923316275.0 / 2393684061468.0,
            -2731218467317.0 / 15368042101831.0,
            9408046702089.0 / 11113171139209.0,
        ]),
        row(&[
            -451086348788.0 / 2902428689909.0,
            -2682348792572.0 / 7519795681897.0,
            12662868775082.0 / 11960479115383.0,
            3355817975965.0 / 11060851509271.0,
        ]),
        row(&[
            647845179188.0 / 3216320057751.0,
            73281519250.0 / 8382639484533.0,
            552539513391.0 / 3454668386233.0,
            3354512671639.0 / 8306763924573.0,
            4040.0 / 17871.0,
        ]),
    ],
    ai: [
        row(&[]),
        row(&[0.25, 0.25]),
        row(&[8611.0 / 62500.0, -1743.0 / 31250.0, 0.25]),
        row(&[
            5012029.0 / 34652500.0,
            -654441.0 / 2922500.0,
            174375.0 / 388108.0,
            0.25,
        ]),
        row(&[
            15267082809.0 / 155376265600.0,
            -71443401.0 / 120774400.0,
            730878875.0 / 902184768.0,
            2285395.0 / 8070912.0,
            0.25,
        ]),
        row(&[
            82889.0 / 524892.0,
            0.0,
            15625.0 / 83664.0,
            69875.0 / 102672.0,
            -2260.0 / 8211.0,
            0.25,
        ]),
    ],
    b: row(&[
        82889.0 / 524892.0,
        0.0,
        15625.0 / 83664.0,
        69875.0 / 102672.0,
        -2260.0 / 8211.0,
        0.25,
    ]),
    b_hat: row(&[
        4586570599.0 / 29645900160.0,
        0.0,
        178811875.0 / 945068544.0,
        814220225.0 / 1159782912.0,
        -3700637.0 / 11593932.0,
        61727.0 / 225920.0,
    ]),
    c: row(&[0.0, 0.5, 83.0 / 250.0, 31.0 / 50.0, 17.0 / 20.0, 1.0]),
    gamma: 0.25,
    order: 4,
    estimate_order: 4,
};

/// The servo part the implicit stages take: per coordinate, the gains of
/// the servos that act linearly over the step (zero elsewhere), and the
/// command they track; and the deformable ground's linearised
/// spring-damper when it is implicit too.
#[derive(Clone, Copy, Debug)]
pub struct ServoSplit<const N: usize> {
    pub kp: SVector<f64, N>,
    pub kd: SVector<f64, N>,
    /// q̇_d per coordinate (clamped to the motor's speed), rad/s.
    pub velocity: SVector<f64, N>,
    /// Whether any coordinate is implicit.
    pub any: bool,
    pub ground: Option<GroundSplit<N>>,
}

/// The anchored tips' ground force (paper Eq. 11) linearised at the step's
/// start (q₀, q̇₀), as the generalized force `F₀ − K (q − q₀) − C (q̇ − q̇₀)`
/// with `K = Σ Jᵀ diag(k_x, k_y) J`, `C = Σ c Jᵀ J` (J a tip's Jacobian at
/// q₀, k its springs' slopes, c the damping there; a sliding tip's normal
/// axis only, its friction stays explicit) and F₀ that force at the start
/// (ours). Both matrices are symmetric and positive semi-definite, so the
/// stage matrix stays positive definite. The damper, Cvs = 20 N·s/m on a
/// tip whose effective mass is a few grams, is a pole of order −1e4 s⁻¹.
/// The split stays exact whatever the linearisation: f_E takes the rest.
#[derive(Clone, Copy, Debug)]
pub struct GroundSplit<const N: usize> {
    pub stiffness: SMatrix<f64, N, N>,
    pub damping: SMatrix<f64, N, N>,
    pub force: SVector<f64, N>,
    pub q: SVector<f64, N>,
    pub qd: SVector<f64, N>,
}

impl<M: Model<N>, const N: usize> System<'_, M, N> {
    /// The split for a step starting at `flow`: every powered servo whose
    /// demanded torque is inside its bounds acts as `Kp (q_d − q) + Kd (q̇_d
    /// − q̇)` until the next located event (saturation is an event); one at
    /// its torque–speed envelope acts as the envelope's slope `−T_lim/u_lim`
    /// on q̇. Saturated servos with a constant bound are explicit.
    pub fn servo_split(
        &self,
        flow: &Flow<N>,
        x: &Continuous<N>,
        modes: &Modes,
        schedule: &CommandSchedule,
    ) -> ServoSplit<N> {
        let mut split = ServoSplit {
            kp: SVector::zeros(),
            kd: SVector::zeros(),
            velocity: SVector::zeros(),
            any: false,
            ground: None,
        };
        if !self.powered {
            return split;
        }
        for (j, joint) in self.info.joints.iter().enumerate() {
            let c = joint.coordinate;
            let servo = &self.servos[j];
            let (lo, hi) = servo.torque_bounds(x.qd[c]);
            let tau = flow.demanded[j];
            let (linear, upper) = if self.frozen_saturation {
                match modes.servos[j] {
                    ServoMode::Linear => (true, false),
                    ServoMode::AtBound { upper } => (false, upper),
                }
            } else {
                (tau > lo && tau < hi, tau >= hi)
            };
            if linear {
                split.kp[c] = servo.kp;
                split.kd[c] = servo.kd;
                split.velocity[c] = schedule
                    .velocity(j)
                    .clamp(-servo.max_speed, servo.max_speed);
                split.any = true;
            } else if servo.envelope && servo.max_speed.is_finite() {
                // On the envelope's sloped part the bound is ±T(1 ∓ q̇/u):
                // a damping T/u about q̇ = 0, the rest is constant.
                let r = x.qd[c] / servo.max_speed;
                let sloped = if upper {
                    (1.0 - r).abs() < 1.0
                } else {
                    (1.0 + r).abs() < 1.0
                };
                if sloped {
                    split.kd[c] = servo.max_torque / servo.max_speed;
                    split.any = true;
                }
            }
        }
        split
    }

    /// The anchored tips' [`GroundSplit`] at `x` (`None` when no tip is
    /// anchored and pushed, or the ground is explicit by the config).
    pub fn ground_split(&self, x: &Continuous<N>, modes: &Modes) -> Option<GroundSplit<N>> {
        let surface = self.surface.filter(|_| self.implicit_ground)?;
        let mut split = GroundSplit {
            stiffness: SMatrix::zeros(),
            damping: SMatrix::zeros(),
            force: SVector::zeros(),
            q: x.q,
            qd: x.qd,
        };
        let mut any = false;
        // One set of sines and cosines for every anchored tip.
        let mut trig = None;
        for (i, mode) in modes.contacts.iter().enumerate() {
            let ContactMode::Anchored { anchor, sliding } = *mode else {
                continue;
            };
            let p = self.tips[i];
            let trig = trig.get_or_insert_with(|| self.model.trig(&x.q));
            let (position, jac, _) = self.model.point_kinematics_with(trig, p, &x.q, &x.qd);
            let f = surface.anchored_force(anchor, position, jac * x.qd).force;
            if f.y <= 0.0 {
                // Not pushing: the force is clamped to zero (no pulling).
                continue;
            }
            let (k, c) = surface.anchored_slopes(anchor, position);
            let axes: &[usize] = if sliding.is_none() { &[0, 1] } else { &[1] };
            for &a in axes {
                let row = jac.row(a);
                let outer = row.transpose() * row;
                split.stiffness += outer * k[a];
                split.damping += outer * c;
                split.force += row.transpose() * f[a];
            }
            any = true;
        }
        any.then_some(split)
    }

    /// s(t, q, q̇) of the split: the implicit part's generalized force.
    fn split_force(
        &self,
        split: &ServoSplit<N>,
        t: f64,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        schedule: &CommandSchedule,
    ) -> SVector<f64, N> {
        let mut s = SVector::zeros();
        for (j, joint) in self.info.joints.iter().enumerate() {
            let c = joint.coordinate;
            if split.kp[c] != 0.0 {
                s[c] += split.kp[c] * (schedule.reference(j, t) - q[c]);
            }
            s[c] += split.kd[c] * (split.velocity[c] - qd[c]);
        }
        if let Some(g) = &split.ground {
            // By reference: K and C are not copied for each product (by
            // value they were, twice a stage; clippy's op_ref would have
            // the copies back).
            #[allow(clippy::op_ref)]
            let linearised = g.force - &g.stiffness * (q - g.q) - &g.damping * (qd - g.qd);
            s += linearised;
        }
        s
    }

    /// Bit j set for each servo j whose demanded torque in `flow` (at `x`)
    /// is in another mode than its frozen one in `modes`: past its
    /// saturation event (0 unless [`System::frozen_saturation`]). A servo
    /// whose bounds meet (the envelope beyond twice its speed limit) has
    /// one torque whatever its mode, and is not counted.
    pub fn beyond_bounds(&self, flow: &Flow<N>, x: &Continuous<N>, modes: &Modes) -> u64 {
        if !self.frozen_saturation {
            return 0;
        }
        debug_assert!(self.info.joints.len() <= 64, "one bit per joint");
        let mut bits = 0;
        for (j, joint) in self.info.joints.iter().enumerate() {
            let servo = &self.servos[j];
            let qd = x.qd[joint.coordinate];
            let (lo, hi) = servo.torque_bounds(qd);
            if lo < hi && servo.mode_of(flow.demanded[j], qd) != modes.servos[j] {
                bits |= 1 << j;
            }
        }
        bits
    }

    /// The implicit part's matrices at the step's start `q`: M̄(q) and
    /// the closed rows of `modes` (right-hand sides zero).
    fn implicit_matrices(
        &self,
        q: &SVector<f64, N>,
        modes: &Modes,
    ) -> (SMatrix<f64, N, N>, ConstraintRows<N>) {
        (self.model.mass_matrix(q), self.stage_rows(q, modes))
    }
}

/// What one additive step computed.
pub struct ArkStep<const N: usize> {
    pub x: Continuous<N>,
    /// The local error estimate on q and q̇.
    pub error_q: SVector<f64, N>,
    pub error_qd: SVector<f64, N>,
    /// Flow evaluations, constrained solves and factorisations made (a
    /// stage's product with the step's factorisation is not counted).
    pub flows: usize,
    /// Bit j: servo j's demanded torque was in another mode than its frozen
    /// one at some stage ([`System::beyond_bounds`]).
    pub beyond_bounds: u64,
}

/// One additive Runge–Kutta step of `h` from `x` at `t` (flow `k1` there)
/// with frozen modes, schedule and split, G0 frozen at `x.q` (module doc).
#[allow(clippy::too_many_arguments)]
pub fn ark_step<M: Model<N>, const N: usize>(
    system: &System<M, N>,
    tableau: &Tableau,
    split: &ServoSplit<N>,
    t: f64,
    x: &Continuous<N>,
    k1: &Flow<N>,
    h: f64,
    modes: &Modes,
    schedule: &CommandSchedule,
) -> Result<ArkStep<N>, SolveError> {
    let s = tableau.stages;
    let hg = h * tableau.gamma;
    let mut v = [SVector::<f64, N>::zeros(); MAX_STAGES];
    let mut a = [SVector::<f64, N>::zeros(); MAX_STAGES];
    let mut fi = [SVector::<f64, N>::zeros(); MAX_STAGES];
    let mut w = [Work::default(); MAX_STAGES];
    let mut flows = 0;
    let mut beyond_bounds = 0;
    v[0] = x.qd;
    a[0] = k1.qdd;
    w[0] = k1.work_rate;
    // hγ Kd + (hγ)² Kp on M̄'s diagonal.
    let extra = split.kd * hg + split.kp * (hg * hg);
    let stiff = if split.any || split.ground.is_some() {
        let (mut mass, rows) = system.implicit_matrices(&x.q, modes);
        // Stage 0 is explicit (ESDIRK): f_I there is G0 s itself.
        let s0 = system.split_force(split, t, &x.q, &x.qd, schedule);
        fi[0] = solve(&mass, &s0, &rows)?.qdd;
        for c in 0..N {
            mass[(c, c)] += extra[c];
        }
        if let Some(g) = &split.ground {
            mass += g.damping * hg + g.stiffness * (hg * hg);
        }
        flows += 2;
        Some(ConstrainedFactor::new(&mass, &rows)?)
    } else {
        None
    };
    // One buffer for every stage's flow (each sets it all again).
    let mut f = Flow::empty();
    for i in 1..s {
        let mut q_base = x.q;
        let mut v_base = x.qd;
        for j in 0..i {
            let (ae, ai) = (tableau.ae[i][j] * h, tableau.ai[i][j] * h);
            q_base += v[j] * ai;
            v_base += (a[j] - fi[j]) * ae + fi[j] * ai;
        }
        let ti = t + tableau.c[i] * h;
        let mut delta = SVector::<f64, N>::zeros();
        if let Some(stiff) = &stiff {
            // s is affine in (q, q̇): s(t, Q + hγ (V + δ), V + δ) =
            // s(t, Q + hγ V, V) − (Kd + C + hγ (Kp + K)) δ (C, K the
            // ground's, when implicit), whence the one solve.
            let y = system.split_force(split, ti, &(q_base + v_base * hg), &v_base, schedule) * hg;
            delta = stiff.response(&y);
            fi[i] = delta / hg;
        }
        v[i] = v_base + delta;
        let stage = Continuous {
            q: q_base + v[i] * hg,
            qd: v[i],
            work: x.work,
        };
        system.flow_into(ti, &stage, modes, schedule, &mut f)?;
        flows += 1;
        beyond_bounds |= system.beyond_bounds(&f, &stage, modes);
        a[i] = f.qdd;
        w[i] = f.work_rate;
    }
    let mut out = *x;
    let mut error_q = SVector::zeros();
    let mut error_qd = SVector::zeros();
    for i in 0..s {
        let (b, d) = (tableau.b[i] * h, (tableau.b[i] - tableau.b_hat[i]) * h);
        out.q += v[i] * b;
        out.qd += a[i] * b;
        out.work = out.work + w[i] * b;
        error_q += v[i] * d;
        error_qd += a[i] * d;
    }
    if let Some(stiff) = &stiff {
        // The raw estimate carries the stiff components' quasi-static lag,
        // which the L-stable method damps: filter it through
        // (I − hγ J_I)⁻¹ with J_I = ∂f_I/∂(q, q̇) (Hairer & Wanner's estimate
        // for stiff problems), the stages' matrix again; it leaves the
        // non-stiff components as they are.
        let mut y = -(error_qd.component_mul(&extra) + error_q.component_mul(&split.kp) * hg);
        if let Some(g) = &split.ground {
            y -= (g.damping * hg + g.stiffness * (hg * hg)) * error_qd + g.stiffness * error_q * hg;
        }
        error_qd += stiff.response(&y);
        error_q += error_qd * hg;
    }
    Ok(ArkStep {
        x: out,
        error_q,
        error_qd,
        flows,
        beyond_bounds,
    })
}
