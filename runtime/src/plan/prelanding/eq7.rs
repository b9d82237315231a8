//! Paper Eq. (7) at one inclination: the linear system in
//! `z = [q̇⁻, q̇⁺, ρ]` (hard rows, goal levels, the smallest joint speeds),
//! solved by priority ([`priority_solve`]) with the clamp-and-drop rule,
//! then the in-joint impulses and the cost ([`super::cost`]).

use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector2};

use crate::dynamics::in_joint::in_joint_impulses;
use crate::model::Model;
use crate::numerics::Axis;
use crate::numerics::priority::priority_solve;
use crate::plan::prelanding::cost::{revolute_summaries, stability_index, tip_speed};
use crate::plan::prelanding::resolve::{Resolved, configuration, resolve};
use crate::plan::prelanding::{
    ClampedJoint, ContactSolution, CostTerms, PreGoal, PreGoalOutcome, PreLandingError,
    PreLandingSpec,
};

/// Paper Eq. (7) with the clamp-and-drop rule, in-joint impulses (Eq. 4/8)
/// and the cost, at one inclination.
pub fn solve_contact<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    inclination: f64,
) -> Result<ContactSolution, PreLandingError> {
    let r = resolve(model.info(), spec)?;
    Ok(solve_resolved(model, spec, &r, inclination))
}

/// The rows of Eq. (7) at one contact configuration, over
/// `z = [q̇⁻ (N), q̇⁺ (N), ρ (2)]`.
struct System<const N: usize> {
    /// The hard rows without clamps (module doc of [`super`]).
    hard: DMatrix<f64>,
    hard_b: DVector<f64>,
    /// One level per goal, in priority order.
    goal_rows: Vec<(DMatrix<f64>, DVector<f64>)>,
    /// Last level: the smallest pre-impact joint speeds.
    reg: DMatrix<f64>,
    reg_b: DVector<f64>,
    /// J_c of the touching tip.
    jc: SMatrix<f64, 2, N>,
}

/// Offsets of q̇⁻, q̇⁺, ρ in z.
const fn offsets<const N: usize>() -> (usize, usize, usize) {
    (0, N, 2 * N)
}

fn system<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    r: &Resolved,
    q: &SVector<f64, N>,
    c: usize,
) -> System<N> {
    let info = model.info();
    let dim = 2 * N + 2;
    let (im, ip, ir) = offsets::<N>(); // offsets of q̇⁻, q̇⁺, ρ in z
    let mbar = model.mass_matrix(q);
    let jc = model.point_jacobian(c, q);
    let a_lin = model.linear_momentum_rows(q);
    let a_ang = model.angular_momentum_row(q);
    let mass = info.total_mass;
    let g = info.gravity;
    let v_fall = (2.0 * g * spec.height).sqrt();
    let e = [spec.restitution.tangential, spec.restitution.normal];

    // Hard rows without clamps.
    let base_rows = N + 2 + 3;
    let mut hard = DMatrix::zeros(base_rows, dim);
    let mut hard_b = DVector::zeros(base_rows);
    for i in 0..N {
        for k in 0..N {
            hard[(i, ip + k)] = mbar[(i, k)];
            hard[(i, im + k)] = -mbar[(i, k)];
        }
        for a in 0..2 {
            hard[(i, ir + a)] = -jc[(a, i)];
        }
    }
    for a in 0..2 {
        for k in 0..N {
            hard[(N + a, ip + k)] = jc[(a, k)];
            hard[(N + a, im + k)] = e[a] * jc[(a, k)];
        }
    }
    for k in 0..N {
        hard[(N + 2, im + k)] = a_lin[(0, k)];
        hard[(N + 3, im + k)] = a_lin[(1, k)];
        hard[(N + 4, im + k)] = a_ang[(0, k)];
    }
    hard_b[N + 3] = -mass * v_fall;

    // Goal rows.
    let bw = info.weight();
    let goal_rows: Vec<(DMatrix<f64>, DVector<f64>)> = spec
        .goals
        .iter()
        .zip(&r.goal_joints)
        .map(|(goal, joint)| {
            let mut row = DMatrix::zeros(1, dim);
            let mut b = DVector::zeros(1);
            match goal {
                PreGoal::ContactVelocity(a) => {
                    for k in 0..N {
                        row[(0, im + k)] = jc[(a.index(), k)];
                    }
                }
                PreGoal::Impulse(a) => {
                    row[(0, ir + a.index())] = 1.0;
                    b[0] = bw
                        * match a {
                            Axis::X => spec.impulse_target.x_seconds,
                            Axis::Y => spec.impulse_target.y_seconds,
                        };
                }
                PreGoal::JointSpeed { speed, .. } => {
                    let j = &info.joints[joint.expect("resolved")];
                    row[(0, im + j.coordinate)] = 1.0;
                    b[0] = *speed;
                }
            }
            (row, b)
        })
        .collect();
    // Last level: the smallest pre-impact joint speeds.
    let nj = info.joints.len();
    let mut reg = DMatrix::zeros(nj, dim);
    for (k, j) in info.joints.iter().enumerate() {
        reg[(k, im + j.coordinate)] = 1.0;
    }
    let reg_b = DVector::zeros(nj);
    System {
        hard,
        hard_b,
        goal_rows,
        reg,
        reg_b,
        jc,
    }
}

/// The clamp-and-drop loop (paper §3.1): solve, clamp the joint furthest
/// beyond its speed limit, drop the lowest goal still active, again. Returns
/// z, which goals stayed active, the clamps and the dropped goals' names.
fn clamp_and_drop<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    r: &Resolved,
    sys: &System<N>,
) -> (DVector<f64>, Vec<bool>, Vec<ClampedJoint>, Vec<String>) {
    let info = model.info();
    let dim = 2 * N + 2;
    let (im, _, _) = offsets::<N>();
    let (hard, hard_b) = (&sys.hard, &sys.hard_b);
    let (goal_rows, reg, reg_b) = (&sys.goal_rows, &sys.reg, &sys.reg_b);
    let base_rows = hard.nrows();
    let mut active = vec![true; spec.goals.len()];
    let mut clamped: Vec<ClampedJoint> = Vec::new();
    let mut clamp_rows: Vec<(usize, f64)> = Vec::new(); // (coordinate, speed)
    let mut dropped = Vec::new();
    let z = loop {
        let rows = base_rows + clamp_rows.len();
        let mut a = DMatrix::zeros(rows, dim);
        let mut b = DVector::zeros(rows);
        a.rows_mut(0, base_rows).copy_from(hard);
        b.rows_mut(0, base_rows).copy_from(hard_b);
        for (k, &(coord, speed)) in clamp_rows.iter().enumerate() {
            a[(base_rows + k, im + coord)] = 1.0;
            b[base_rows + k] = speed;
        }
        let mut levels: Vec<(DMatrix<f64>, DVector<f64>)> = goal_rows
            .iter()
            .zip(&active)
            .filter(|(_, on)| **on)
            .map(|(l, _)| l.clone())
            .collect();
        levels.push((reg.clone(), reg_b.clone()));
        let z = priority_solve(dim, (&a, &b), &levels, 1e-10);
        // The worst violation among the joints not yet clamped.
        let worst = info
            .joints
            .iter()
            .enumerate()
            .filter(|(_, j)| !clamp_rows.iter().any(|&(c, _)| c == j.coordinate))
            .map(|(k, j)| (k, z[im + j.coordinate].abs() / r.limits[k]))
            .filter(|&(_, ratio)| ratio > 1.0 + 1e-9)
            .max_by(|x, y| x.1.total_cmp(&y.1));
        let Some((k, _)) = worst else { break z };
        let j = &info.joints[k];
        let speed = z[im + j.coordinate].signum() * r.limits[k];
        clamp_rows.push((j.coordinate, speed));
        let dropped_goal = active.iter().rposition(|&on| on).map(|i| {
            active[i] = false;
            let name = spec.goals[i].name();
            dropped.push(name.clone());
            name
        });
        clamped.push(ClampedJoint {
            name: j.name.to_string(),
            speed,
            dropped_goal,
        });
    };
    (z, active, clamped, dropped)
}

pub(super) fn solve_resolved<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    r: &Resolved,
    inclination: f64,
) -> ContactSolution {
    let info = model.info();
    let (q, c, reasons) = configuration(model, r, inclination);
    let (im, ip, ir) = offsets::<N>();
    let sys = system(model, spec, r, &q, c);
    let (jc, goal_rows) = (sys.jc, &sys.goal_rows);
    let (z, active, clamped, dropped) = clamp_and_drop(model, spec, r, &sys);
    let qd_minus = SVector::<f64, N>::from_fn(|i, _| z[im + i]);
    let qd_plus = SVector::<f64, N>::from_fn(|i, _| z[ip + i]);
    let rho = Vector2::new(z[ir], z[ir + 1]);
    let goals = spec
        .goals
        .iter()
        .zip(goal_rows)
        .zip(&active)
        .enumerate()
        .map(|(i, ((goal, (row, b)), &on))| PreGoalOutcome {
            priority: i + 1,
            name: goal.name(),
            active: on,
            residual: (row * &z - b)[0],
        })
        .collect();

    let tip_before = jc * qd_minus;
    let tip_after = jc * qd_plus;
    let delta = qd_plus - qd_minus;
    let (joint_impulses, rotational_residual) =
        match in_joint_impulses(model, &q, &delta, &[(c, rho)], &[]) {
            Ok(ij) => (revolute_summaries(&ij), ij.rotational_residual),
            // Only on index errors, which `resolve` rules out.
            Err(_) => (Vec::new(), f64::INFINITY),
        };
    let harmful: f64 = joint_impulses.iter().map(|j| j.perpendicular.abs()).sum();

    let com = model.com_position(&q);
    let stability_index = stability_index(model, spec, r, &q, c);
    let tip_speed = tip_speed(spec, &tip_before, &tip_after);
    let w = spec.weights;
    let feasible = reasons.is_empty();
    let mut cost =
        w.stability * stability_index + w.tip_velocity * tip_speed + w.harmful_impulse * harmful;
    if !feasible {
        cost += spec.infeasible_cost;
    }
    let (a_lin, a_ang) = (
        model.linear_momentum_rows(&q),
        model.angular_momentum_row(&q),
    );
    let vcom = a_lin * qd_minus / info.total_mass;
    ContactSolution {
        inclination,
        coordinates: info.coordinates.iter().map(|s| s.to_string()).collect(),
        q: q.iter().copied().collect(),
        qd_minus: qd_minus.iter().copied().collect(),
        qd_plus: qd_plus.iter().copied().collect(),
        contact_tip: info.points[c].name.to_string(),
        contact_impulse: [rho.x, rho.y],
        tip_velocity_before: [tip_before.x, tip_before.y],
        tip_velocity_after: [tip_after.x, tip_after.y],
        com_position: [com.x, com.y],
        com_velocity_before: [vcom.x, vcom.y],
        angular_momentum_before: (a_ang * qd_minus)[0],
        joint_impulses,
        rotational_residual,
        goals,
        dropped_goals: dropped,
        clamped_joints: clamped,
        feasible,
        infeasible_reasons: reasons,
        terms: CostTerms {
            stability_index,
            tip_speed,
            harmful_impulse: harmful,
            cost,
        },
    }
}
