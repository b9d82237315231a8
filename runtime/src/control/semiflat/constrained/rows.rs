//! The rows of the constrained program (module doc of
//! [`super`]): the hard rows, the three softened levels, one level per
//! goal and the regularisation weights, all over the scaled x̃ (x = D x̃).

use nalgebra::{DMatrix, DVector};

use crate::control::controller::JointLimit;
use crate::control::goals::{GoalContext, GoalRow, LawUsed};
use crate::control::qp::{Row, RowName};
use crate::control::semiflat::constrained::ConstrainedConfig;
use crate::control::semiflat::{
    ContactColumns, Layout, Problem, SemiFlatConfig, SemiFlatError, as_x_row, closure_rows,
};
use crate::model::{Model, ModelInfo, PointRole};

/// x = D x̃: the layout and the units of x̃ (g, BW, torque limits).
pub(super) struct Scaling {
    pub layout: Layout,
    pub d: DVector<f64>,
    /// Gravity, or 1 without it, m/s².
    pub g: f64,
    /// Body weight, or 1 without it, N.
    pub bw: f64,
}

impl Scaling {
    pub fn new(info: &ModelInfo, layout: Layout) -> Self {
        let g = if info.gravity > 0.0 {
            info.gravity
        } else {
            1.0
        };
        let bw = if info.weight() > 0.0 {
            info.weight()
        } else {
            1.0
        };
        let width = layout.width;
        // x = D x̃: x̃ in g, BW and torque limits.
        let mut d = DVector::from_element(width, g);
        for l in &layout.lambda {
            for r in 0..l.rows {
                d[l.col + r] = bw;
            }
        }
        for &(j, col) in &layout.stops {
            d[col] = info.joints[j].max_torque;
        }
        for (j, joint) in info.joints.iter().enumerate() {
            d[layout.tau + j] = joint.max_torque;
        }
        Scaling { layout, d, g, bw }
    }

    pub fn scaled(&self, a: &DVector<f64>, unit: f64) -> DVector<f64> {
        a.component_mul(&self.d) / unit
    }
}

/// Which stop joint `j` is held at: +1 upper, −1 lower, 0 none.
pub(super) fn stop_side(joints: &[JointLimit], j: usize) -> f64 {
    match joints.get(j) {
        Some(JointLimit::UpperStop) => 1.0,
        Some(JointLimit::LowerStop) => -1.0,
        _ => 0.0,
    }
}

pub(super) fn unit_row(width: usize, col: usize, value: f64) -> DVector<f64> {
    let mut a = DVector::zeros(width);
    a[col] = value;
    a
}

fn tip<const N: usize>(info: &ModelInfo, problem: &Problem<N>, l: &ContactColumns) -> &'static str {
    info.points[problem.contacts[l.contact].0].name
}

/// The hard rows: dynamics, torque bounds, normal forces, friction cones,
/// ground rows, stop signs.
pub(super) fn hard_rows<M: Model<N>, const N: usize>(
    model: &M,
    problem: &Problem<N>,
    s: &Scaling,
    (dyn_a, dyn_b): (&DMatrix<f64>, &DVector<f64>),
    joints: &[JointLimit],
    options: &ConstrainedConfig,
) -> Vec<Row> {
    let info = model.info();
    let (q, qd) = (problem.q, problem.qd);
    let (layout, g, width) = (&s.layout, s.g, s.layout.width);
    let mut hard = Vec::new();
    for i in 0..N {
        let a = s.scaled(&dyn_a.row(i).transpose(), 1.0);
        let norm = a.norm().max(f64::MIN_POSITIVE);
        hard.push(Row::equal(
            RowName::of("dynamics", info.coordinates[i]),
            a / norm,
            dyn_b[i] / norm,
        ));
    }
    for (j, joint) in info.joints.iter().enumerate() {
        let (lower, upper) = if options.torque_speed_envelope {
            let u = qd[joint.coordinate] / joint.max_speed;
            (-(1.0 + u).clamp(-1.0, 1.0), (1.0 - u).clamp(-1.0, 1.0))
        } else {
            (-1.0, 1.0)
        };
        hard.push(Row::between(
            RowName::of("tau", joint.name),
            unit_row(width, layout.tau + j, 1.0),
            lower,
            upper,
        ));
    }
    for l in &layout.lambda {
        let name = tip(info, problem, l);
        let normal = l.col + l.rows - 1;
        hard.push(Row::between(
            RowName::of("normal", name),
            unit_row(width, normal, 1.0),
            0.0,
            f64::INFINITY,
        ));
        if let (2, Some(mu)) = (l.rows, options.friction) {
            for (side, sign) in [("forward", 1.0), ("backward", -1.0)] {
                let mut a = DVector::zeros(width);
                a[l.col] = sign;
                a[normal] = -mu;
                let norm = a.norm();
                hard.push(Row::between(
                    RowName::detailed("friction", name, side),
                    a / norm,
                    f64::NEG_INFINITY,
                    0.0,
                ));
            }
        }
        let p = problem.contacts[l.contact].0;
        let mut a = DVector::zeros(width);
        let jac = model.point_jacobian(p, q);
        for c in 0..N {
            a[c] = jac[(1, c)];
        }
        hard.push(Row::between(
            RowName::of("ground", name),
            s.scaled(&a, g),
            -model.point_jdot_qd(p, q, qd).y / g,
            f64::INFINITY,
        ));
    }
    for &(j, col) in &layout.stops {
        let name = info.joints[j].name;
        let c = info.joints[j].coordinate;
        let (lower, upper) = if stop_side(joints, j) > 0.0 {
            (f64::NEG_INFINITY, 0.0)
        } else {
            (0.0, f64::INFINITY)
        };
        hard.push(Row::between(
            RowName::of("stop_torque", name),
            unit_row(width, col, 1.0),
            lower,
            upper,
        ));
        hard.push(Row::between(
            RowName::of("stop", name),
            unit_row(width, c, 1.0),
            lower,
            upper,
        ));
    }
    hard
}

/// The softened levels, in order: contacts and holds, barriers, Eq. 12
/// over h (empty ones left out).
pub(super) fn softened_levels<M: Model<N>, const N: usize>(
    model: &M,
    problem: &Problem<N>,
    s: &Scaling,
    h: f64,
    config: &SemiFlatConfig,
    options: &ConstrainedConfig,
) -> Vec<Vec<Row>> {
    let info = model.info();
    let (q, qd) = (problem.q, problem.qd);
    let (layout, g, width) = (&s.layout, s.g, s.layout.width);
    let (mut physics, mut barriers, mut limits) = (Vec::new(), Vec::new(), Vec::new());
    let (con_a, con_b) = closure_rows(model, problem, layout);
    let mut k = 0;
    for l in &layout.lambda {
        for axis in (2 - l.rows)..2 {
            physics.push(Row::equal(
                RowName::detailed("closure", tip(info, problem, l), ["x", "y"][axis]),
                s.scaled(&con_a.row(k).transpose(), g),
                con_b[k] / g,
            ));
            k += 1;
        }
    }
    for &j in problem.held {
        let joint = &info.joints[j];
        physics.push(Row::equal(
            RowName::of("hold", joint.name),
            unit_row(width, joint.coordinate, 1.0),
            0.0,
        ));
    }
    for joint in info.joints {
        let c = joint.coordinate;
        let a = unit_row(width, c, 1.0);
        if config.speed_limits {
            let u = joint.max_speed;
            let upper = ((u - qd[c]) / h).max(0.0);
            let lower = ((-u - qd[c]) / h).min(0.0);
            limits.push(Row::between(
                RowName::of("speed", joint.name),
                a.clone(),
                lower / g,
                upper / g,
            ));
        }
        if config.joint_stops {
            let reach = q[c] + qd[c] * h;
            limits.push(Row::between(
                RowName::of("position", joint.name),
                a,
                2.0 * (joint.lower - reach) / (h * h * g),
                2.0 * (joint.upper - reach) / (h * h * g),
            ));
        }
    }
    if options.barrier {
        for (p, point) in info.points.iter().enumerate() {
            if point.role != PointRole::Protected {
                continue;
            }
            let jac = model.point_jacobian(p, q);
            let y = model.point_position(p, q).y - problem.level - options.barrier_clearance;
            let vy = (jac * qd).y;
            let mut a = DVector::zeros(width);
            for c in 0..N {
                a[c] = jac[(1, c)];
            }
            let bound =
                -options.barrier_kp * y - options.barrier_kd * vy - model.point_jdot_qd(p, q, qd).y;
            barriers.push(Row::between(
                RowName::of("barrier", point.name),
                s.scaled(&a, g),
                bound / g,
                f64::INFINITY,
            ));
        }
    }
    [physics, barriers, limits]
        .into_iter()
        .filter(|l| !l.is_empty())
        .collect()
}

/// Each goal's row in the solve and over x, and its level in the program.
pub(super) type GoalRows<const N: usize> = Vec<(GoalRow<N>, Option<(DVector<f64>, f64)>)>;

/// The goals, one level each, appended to `levels`: per goal its row, its
/// row over x, and its level (None when not applicable).
pub(super) fn goal_levels<M: Model<N>, const N: usize>(
    model: &M,
    problem: &Problem<N>,
    s: &Scaling,
    h: f64,
    levels: &mut Vec<Vec<Row>>,
) -> Result<(GoalRows<N>, Vec<Option<usize>>), SemiFlatError> {
    let (q, qd) = (problem.q, problem.qd);
    let (g, bw) = (s.g, s.bw);
    let ctx = GoalContext {
        h,
        level: problem.level,
        ground: problem.ground,
        contacts: problem.contacts,
    };
    let mut rows = Vec::with_capacity(problem.goals.len());
    let mut level_of = Vec::with_capacity(problem.goals.len());
    for goal in problem.goals {
        let row = goal.row(model, q, qd, &ctx)?;
        let x_row = as_x_row(&row, problem, &s.layout);
        let unit = match row {
            GoalRow::Acceleration {
                law: LawUsed::ForceRate,
                ..
            } => bw / h,
            GoalRow::Acceleration { .. } => g,
            _ => bw,
        };
        level_of.push(x_row.as_ref().map(|(a, rhs)| {
            levels.push(vec![Row::equal(
                goal.name.clone(),
                s.scaled(a, unit),
                rhs / unit,
            )]);
            levels.len() - 1
        }));
        rows.push((row, x_row));
    }
    Ok((rows, level_of))
}

/// The regularisation's weights per column of x̃.
pub(super) fn weights(
    layout: &Layout,
    n: usize,
    joints: usize,
    options: &ConstrainedConfig,
) -> DVector<f64> {
    let mut weights = DVector::zeros(layout.width);
    for c in 0..n {
        weights[c] = options.acceleration_weight;
    }
    for l in &layout.lambda {
        for r in 0..l.rows {
            weights[l.col + r] = options.force_weight;
        }
    }
    for &(_, col) in &layout.stops {
        weights[col] = options.stop_weight;
    }
    for j in 0..joints {
        weights[layout.tau + j] = options.torque_weight;
    }
    weights
}
