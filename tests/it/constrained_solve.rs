//! The constrained semi-flat solve (runtime/src/control/{constrained,qp}.rs,
//! SPEC.md §7 "ours"): feasible goal sets met to 1e-9, infeasible ones by
//! priority with the hard constraints kept, no command beyond a limit, the
//! barrier on protected points (planned and in closed loop), and its
//! configuration in scenario files.

use std::path::Path;

use catland::models::{cat7, pendulum2};
use catland::scenario::{ControllerSpec, Scenario};
use catland_runtime::Model;
use catland_runtime::control::constrained::{ConstrainedConfig, solve_update};
use catland_runtime::control::controller::JointLimit;
use catland_runtime::control::goals::{
    Axis, Goal, GoalSpec, Law, Quantity, TipContact, resolve_all,
};
use catland_runtime::control::semiflat::{
    GoalStatus, Problem, SemiFlatConfig, Solution, Solver, solve_update as paper_update,
};
use catland_runtime::sim::record::Recorder;
use catland_runtime::sim::simulate::SimError;
use nalgebra::{SVector, Vector2};
use proptest::prelude::*;

const H: f64 = 0.01;

fn goal(name: &str, quantity: Quantity, target: f64, law: Law) -> GoalSpec {
    GoalSpec {
        name: Some(name.into()),
        quantity,
        target,
        law,
        when: Default::default(),
        relative: false,
    }
}

fn joint(name: &str) -> Quantity {
    Quantity::Joint { joint: name.into() }
}

fn force(point: &str, axis: Axis) -> Quantity {
    Quantity::ContactForce {
        point: point.into(),
        axis,
        body_weights: true,
    }
}

fn config() -> SemiFlatConfig {
    SemiFlatConfig {
        control_delay: Some(H),
        ..SemiFlatConfig::default()
    }
}

fn options(config: &SemiFlatConfig) -> ConstrainedConfig {
    match config.solver {
        Solver::Constrained(c) => c,
        Solver::Paper => panic!("the default solver is the constrained one"),
    }
}

/// One constrained update; `level` is the ground the barrier keeps the
/// protected points above.
#[allow(clippy::too_many_arguments)]
fn solve<M: Model<N>, const N: usize>(
    model: &M,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    contacts: &[(usize, TipContact)],
    goals: &[Goal],
    joints: &[JointLimit],
    level: f64,
    config: &SemiFlatConfig,
) -> Solution<N> {
    let problem = Problem {
        t: 0.0,
        q,
        qd,
        contacts,
        held: &[],
        goals,
        level,
        ground: None,
    };
    solve_update(model, &problem, joints, config, &options(config)).unwrap()
}

/// The hard constraints, recomputed from the model: the equations of motion
/// with λ, τ and the stop torques, λ_n ≥ 0, Coulomb friction, |τ| ≤ T_lim.
/// Returns the dynamics residual, N or N·m.
fn check_hard<M: Model<N>, const N: usize>(
    model: &M,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    s: &Solution<N>,
    mu: Option<f64>,
) -> f64 {
    let info = model.info();
    let r = &s.record;
    assert_eq!(r.solver, "constrained");
    let (mass, d) = model.mass_matrix_and_d_eom(q, qd);
    let mut generalized = d;
    for (name, f) in &r.lambda {
        let p = info.point_index(name).unwrap();
        generalized += model.point_jacobian(p, q).transpose() * Vector2::from(*f);
        assert!(f[1] >= -1e-9, "{name}: pulling normal force {f:?}");
        if let Some(mu) = mu {
            assert!(
                f[0].abs() <= mu * f[1] + 1e-9,
                "{name}: {f:?} outside the cone"
            );
        }
    }
    let qp = r.qp.as_ref().unwrap();
    for (j, joint) in info.joints.iter().enumerate() {
        generalized[joint.coordinate] += r.tau[j];
        assert!(
            r.tau[j].abs() <= joint.max_torque * (1.0 + 1e-9),
            "{}: τ = {}",
            joint.name,
            r.tau[j]
        );
    }
    for (name, torque) in &qp.stop_torque {
        generalized[info.joints[info.joint_index(name).unwrap()].coordinate] += torque;
    }
    let residual = (mass * s.qdd - generalized).amax();
    assert!(residual < 1e-9, "dynamics residual {residual}");
    assert!(r.dynamics_residual < 1e-9);
    residual
}

/// pendulum2 (a 2-link leg on a fixed base) with the goal set of
/// tests/semiflat.rs: both goals met to 1e-9 by the constrained solve too,
/// each residual recomputed here from the model and the law's formula; no
/// interior-point solve is needed, and the command is q̇ + q̈ h with τ_ff = τ.
#[test]
fn a_feasible_goal_set_is_met_to_1e_9_on_a_fixed_leg() {
    let model = pendulum2::Model;
    let info = model.info();
    let goals = resolve_all(
        &[
            goal(
                "tip height",
                Quantity::Point {
                    point: "tip".into(),
                    axis: Axis::Y,
                },
                -0.45,
                Law::smooth(),
            ),
            goal("q2", joint("q2"), 0.6, Law::timed(Some(0.2))),
        ],
        info,
    )
    .unwrap();
    let q = SVector::from([0.4, 0.9]);
    let qd = SVector::from([0.5, -0.8]);
    let s = solve(&model, &q, &qd, &[], &goals, &[], -1.0, &config());
    let r = &s.record;
    assert_eq!(r.active, ["tip height", "q2"], "{r:#?}");
    assert!(r.unmet.is_empty() && r.clamped.is_empty());
    check_hard(&model, &q, &qd, &s, None);
    let p = info.point_index("tip").unwrap();
    let (y, vy) = (
        model.point_position(p, &q).y,
        (model.point_jacobian(p, &q) * qd).y,
    );
    let a_tip = if (-0.45 - y) * vy > 0.0 {
        -vy * vy / (2.0 * (-0.45 - y))
    } else {
        2.0 * ((-0.45 - y) - vy * H) / (H * H)
    };
    let tip = (model.point_jacobian(p, &q) * s.qdd).y + model.point_jdot_qd(p, &q, &qd).y;
    assert!((tip - a_tip).abs() < 1e-9, "{tip} vs {a_tip}");
    let a_q2 = 2.0 * ((0.6 - q[1]) - qd[1] * 0.2) / 0.04;
    assert!((s.qdd[1] - a_q2).abs() < 1e-9);
    for g in &r.goals {
        assert!(g.residual.abs() < 1e-9, "{g:?}");
    }
    assert_eq!(r.goals[0].unit, "m/s²");
    assert_eq!(r.goals[1].unit, "rad/s²");
    let qp = r.qp.as_ref().unwrap();
    assert!(qp.exact && r.solves == 0, "{qp:?}");
    for c in 0..2 {
        assert!((s.command.velocity[c] - (qd[c] + s.qdd[c] * H)).abs() < 1e-12);
    }
    assert_eq!(s.command.feedforward, r.tau);

    // The same leg with its elbow held at its 150° stop: the goal on q1
    // is met, the stop torque pushes inward and q2 does not move outward.
    let upper = info.joints[1].upper;
    let goals = resolve_all(&[goal("q1", joint("q1"), 0.2, Law::timed(Some(0.1)))], info).unwrap();
    let q = SVector::from([0.5, upper]);
    let qd = SVector::from([0.3, 0.0]);
    let stops = [JointLimit::Free, JointLimit::UpperStop];
    let s = solve(&model, &q, &qd, &[], &goals, &stops, -1.0, &config());
    let r = &s.record;
    check_hard(&model, &q, &qd, &s, None);
    assert_eq!(r.active, ["q1"]);
    assert!(r.goals[0].residual.abs() < 1e-9, "{r:#?}");
    let qp = r.qp.as_ref().unwrap();
    assert_eq!(qp.stop_torque.len(), 1);
    assert!(qp.stop_torque[0].1 <= 1e-12, "{qp:?}");
    assert!(s.qdd[1] <= 1e-9);
    assert!(q[1] + 0.5 * (qd[1] + s.command.velocity[1]) * H <= upper + 1e-12);
}

/// cat7's stance of `scenarios/stand_rigid_semiflat.ron`, one update: the
/// scenario's five goals are met to 1e-9 with both tips closed, friction
/// (μ = 0.8) and the torque limits kept.
#[test]
fn a_feasible_stance_is_met_to_1e_9_on_cat7() {
    let scenario = Scenario::load(Path::new("scenarios/stand_rigid_semiflat.ron")).unwrap();
    let ControllerSpec::SemiFlat { phases, .. } = &scenario.spec.controller else {
        panic!("a semi-flat scenario")
    };
    let model = cat7::Model;
    let info = model.info();
    let goals = resolve_all(&phases[0].goals, info).unwrap();
    let q = SVector::<f64, 8>::from_column_slice(&scenario.q0);
    let qd = SVector::<f64, 8>::zeros();
    let rear = info.point_index("rear_tip").unwrap();
    let front = info.point_index("front_tip").unwrap();
    let contacts = [(rear, TipContact::Pivot), (front, TipContact::Pivot)];
    let s = solve(&model, &q, &qd, &contacts, &goals, &[], 0.0, &config());
    let r = &s.record;
    assert_eq!(r.active.len(), 5, "{r:#?}");
    for g in &r.goals {
        assert!(g.residual.abs() < 1e-9, "{g:?}");
    }
    check_hard(&model, &q, &qd, &s, Some(0.8));
    assert!(r.qp.as_ref().unwrap().exact);
    // The contacts stay closed and no limit is passed: nothing is slack.
    assert!(r.qp.as_ref().unwrap().slack.is_empty(), "{:?}", r.qp);
    for p in [rear, front] {
        let a = model.point_jacobian(p, &q) * s.qdd + model.point_jdot_qd(p, &q, &qd);
        assert!(a.amax() < 1e-9, "{a}");
    }
    // The paper solve meets the same goals.
    let problem = Problem {
        t: 0.0,
        q: &q,
        qd: &qd,
        contacts: &contacts,
        held: &[],
        goals: &goals,
        level: 0.0,
        ground: None,
    };
    let paper = paper_update(&model, &problem, &config()).unwrap();
    assert_eq!(paper.record.active.len(), 5);
    assert_eq!(paper.record.solver, "paper");
}

/// Normalised residual of each goal (what its row is divided by: g for an
/// acceleration, BW for a force).
fn normalised(s: &Solution<8>, weight: f64) -> Vec<f64> {
    s.record
        .goals
        .iter()
        .map(|g| match g.unit {
            "N" => g.residual.abs() / weight,
            _ => g.residual.abs() / 9.81,
        })
        .collect()
}

/// An infeasible goal set on cat7's stance on a slippery floor (μ = 0.3): a
/// horizontal rear force outside the friction cone and a chest turn "as
/// fast as possible" that needs far more than 1.67 N·m. The hard constraints hold (dynamics to
/// 1e-9, λ_n ≥ 0, |λ_t| ≤ μ λ_n, |τ| ≤ T_lim); the goals are met by
/// priority in the hierarchy sense: a goal's residual does not depend on the
/// goals below it, and no goal does better lower in the list.
#[test]
fn an_infeasible_goal_set_keeps_the_hard_constraints_and_the_priorities() {
    let scenario = Scenario::load(Path::new("scenarios/stand_rigid_semiflat.ron")).unwrap();
    let model = cat7::Model;
    let info = model.info();
    let q = SVector::<f64, 8>::from_column_slice(&scenario.q0);
    let qd = SVector::<f64, 8>::from([0.0, 0.0, 0.0, 0.5, -0.3, 0.2, 0.1, -0.4]);
    let rear = info.point_index("rear_tip").unwrap();
    let front = info.point_index("front_tip").unwrap();
    let contacts = [(rear, TipContact::Pivot), (front, TipContact::Pivot)];
    let specs = vec![
        goal(
            "rear normal",
            force("rear_tip", Axis::Y),
            0.8,
            Law::timed(None),
        ),
        goal(
            "rear push",
            force("rear_tip", Axis::X),
            0.8,
            Law::timed(None),
        ),
        goal(
            "chest down fast",
            Quantity::BodyAngle {
                body: "chest".into(),
            },
            -0.6,
            Law::timed(None),
        ),
        goal(
            "COM low",
            Quantity::Com { axis: Axis::Y },
            0.05,
            Law::timed(Some(0.05)),
        ),
        goal(
            "front push",
            force("front_tip", Axis::X),
            -0.3,
            Law::timed(None),
        ),
    ];
    let weight = info.weight();
    let slippery = SemiFlatConfig {
        solver: Solver::Constrained(ConstrainedConfig {
            friction: Some(0.3),
            ..options(&config())
        }),
        ..config()
    };
    let run = |specs: &[GoalSpec]| {
        let goals = resolve_all(specs, info).unwrap();
        let s = solve(&model, &q, &qd, &contacts, &goals, &[], 0.0, &slippery);
        check_hard(&model, &q, &qd, &s, Some(0.3));
        s
    };
    let all = run(&specs);
    let r = &all.record;
    assert!(!r.unmet.is_empty(), "an infeasible set: {r:#?}");
    assert!(r.dropped.is_empty(), "nothing is dropped");
    let qp = r.qp.as_ref().unwrap();
    assert!(
        qp.active.iter().any(|a| a.starts_with("friction_rear_tip")),
        "{:?}",
        qp.active
    );
    assert!(
        qp.active.iter().any(|a| a.starts_with("tau_")),
        "{:?}",
        qp.active
    );
    let residuals = normalised(&all, weight);
    // Goal 1 is met; goal 2 wants λx = λy and gets the cone's edge, μ λy.
    assert_eq!(r.goals[0].status, GoalStatus::Active);
    let lambda = r.lambda.iter().find(|(n, _)| n == "rear_tip").unwrap().1;
    // (To the interior-point tolerance: this set is one where polishing
    // does not find the active set and the interior-point solution, its
    // hard rows projected, is sent.)
    assert!(
        (lambda[1] - 0.8 * weight).abs() < 1e-6 * weight,
        "{lambda:?}"
    );
    assert!(
        (lambda[0] - 0.3 * lambda[1]).abs() < 1e-6 * weight,
        "{lambda:?}"
    );
    for k in 0..specs.len() {
        // The goals below k do not change how well k is met.
        let alone = normalised(&run(&specs[..=k]), weight);
        assert!(
            (alone[k] - residuals[k]).abs() <= 1e-6 * (1.0 + residuals[k]),
            "goal {k}: {} with the goals below, {} without",
            residuals[k],
            alone[k]
        );
        // Moving k to the top does not make it worse met.
        let mut top = specs.clone();
        let g = top.remove(k);
        top.insert(0, g);
        let first = normalised(&run(&top), weight)[0];
        assert!(
            first <= residuals[k] + 1e-6,
            "goal {k}: {first} at the top, {} in place",
            residuals[k]
        );
    }
    // Priority, read the other way: the chest goal ahead of the forces gets
    // more of the torque and is met better than in place.
    let mut chest_first = specs.clone();
    let g = chest_first.remove(2);
    chest_first.insert(0, g);
    let s = run(&chest_first);
    let chest = normalised(&s, weight)[0];
    assert!(chest < residuals[2] - 1e-3, "{chest} vs {}", residuals[2]);
}

/// pendulum2 asked for q1 → 1 rad "as fast as possible" (2·1/h² = 2e4
/// rad/s², far beyond its 10 N·m) above q2 held still: goal 1 gets all the
/// torque it can use (a torque bound active) and is met as closely as that
/// allows rather than dropped; the command stays within the speed limit.
#[test]
fn a_torque_limited_goal_is_met_as_closely_as_the_torque_allows() {
    let model = pendulum2::Model;
    let info = model.info();
    let goals = resolve_all(
        &[
            goal("q1 fast", joint("q1"), 1.0, Law::timed(None)),
            goal("q2 still", joint("q2"), 0.0, Law::rate(None)),
        ],
        info,
    )
    .unwrap();
    let q = SVector::from([0.0, 0.5]);
    let qd = SVector::from([0.0, 0.0]);
    let s = solve(&model, &q, &qd, &[], &goals, &[], -1.0, &config());
    let r = &s.record;
    check_hard(&model, &q, &qd, &s, None);
    assert_eq!(r.goals[0].status, GoalStatus::Unmet);
    assert!(r.dropped.is_empty());
    let qp = r.qp.as_ref().unwrap();
    assert!(qp.active.iter().any(|a| a.starts_with("tau_q1")), "{qp:?}");
    // As closely as the torque allows: q̈1 is the largest the bounds give,
    // which no other solution of the hard rows beats.
    assert!(s.qdd[0] > 10.0, "{}", s.qdd[0]);
    for v in &s.command.velocity {
        assert!(v.abs() <= 10.0 + 1e-9);
    }
}

/// The motor's torque–speed envelope (option): at 90 % of its speed limit
/// pendulum2's shoulder has 10 % of its torque left forward and all of it
/// backward; without the option, all of it both ways.
#[test]
fn the_torque_speed_envelope_bounds_the_torque() {
    let model = pendulum2::Model;
    let info = model.info();
    let envelope = SemiFlatConfig {
        solver: Solver::Constrained(ConstrainedConfig {
            torque_speed_envelope: true,
            ..options(&config())
        }),
        ..config()
    };
    let q = SVector::from([0.0, 0.5]);
    let qd = SVector::from([9.0, 0.0]);
    let forward = resolve_all(
        &[goal("q1 faster", joint("q1"), 100.0, Law::rate(None))],
        info,
    )
    .unwrap();
    let s = solve(&model, &q, &qd, &[], &forward, &[], -1.0, &envelope);
    check_hard(&model, &q, &qd, &s, None);
    assert!((s.record.tau[0] - 1.0).abs() < 1e-6, "{:?}", s.record.tau);
    assert!(
        s.record
            .qp
            .as_ref()
            .unwrap()
            .active
            .contains(&"tau_q1_upper".to_string())
    );
    let s = solve(&model, &q, &qd, &[], &forward, &[], -1.0, &config());
    assert!(s.record.tau[0] > 9.0, "{:?}", s.record.tau);
    let backward = resolve_all(
        &[goal("q1 slower", joint("q1"), -100.0, Law::rate(None))],
        info,
    )
    .unwrap();
    let s = solve(&model, &q, &qd, &[], &backward, &[], -1.0, &envelope);
    assert!((s.record.tau[0] + 10.0).abs() < 1e-6, "{:?}", s.record.tau);
}

fn joint_state(
    info: &catland_runtime::ModelInfo,
    picks: &[(f64, f64, u8)],
) -> (Vec<f64>, Vec<f64>, Vec<JointLimit>) {
    let mut q = Vec::new();
    let mut qd = Vec::new();
    let mut limits = Vec::new();
    for (joint, &(a, v, stop)) in info.joints.iter().zip(picks) {
        let (angle, speed, limit) = match stop % 4 {
            0 => (joint.upper, 0.0, JointLimit::UpperStop),
            1 => (joint.lower, 0.0, JointLimit::LowerStop),
            _ => (
                joint.lower + a * (joint.upper - joint.lower),
                v * 2.0 * joint.max_speed,
                JointLimit::Free,
            ),
        };
        q.push(angle);
        qd.push(speed);
        limits.push(limit);
    }
    (q, qd, limits)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Random cat7 states (joints anywhere in their range, some held at a
    /// stop, speeds up to twice the limit), random contacts and a goal set
    /// that asks a lot: no command passes a speed limit or (over h) a stop,
    /// no τ_ff passes a torque limit, a stop torque pushes inward.
    #[test]
    fn commands_never_pass_a_limit(
        picks in prop::collection::vec((0.0..1.0f64, -1.0..1.0f64, 0u8..12), 5),
        base in (-0.5..0.5f64, -2.0..2.0f64, -2.0..2.0f64, -3.0..3.0f64),
        closed in (any::<bool>(), any::<bool>()),
        targets in (-1.5..1.5f64, 0.0..2.0f64, -0.5..0.5f64),
    ) {
        let model = cat7::Model;
        let info = model.info();
        let (qj, qdj, limits) = joint_state(info, &picks);
        let mut q = SVector::<f64, 8>::zeros();
        let mut qd = SVector::<f64, 8>::zeros();
        q[1] = 0.25;
        q[2] = base.0;
        qd[0] = base.1;
        qd[1] = base.2;
        qd[2] = base.3;
        for (j, joint) in info.joints.iter().enumerate() {
            q[joint.coordinate] = qj[j];
            qd[joint.coordinate] = qdj[j];
        }
        let rear = info.point_index("rear_tip").unwrap();
        let front = info.point_index("front_tip").unwrap();
        let mode = |c: bool| if c { TipContact::Pivot } else { TipContact::Open };
        let contacts = [(rear, mode(closed.0)), (front, mode(closed.1))];
        let goals = resolve_all(
            &[
                goal("waist", joint("qw"), targets.0, Law::timed(None)),
                goal("rear normal", force("rear_tip", Axis::Y), targets.1, Law::timed(None)),
                goal(
                    "chest",
                    Quantity::BodyAngle { body: "chest".into() },
                    targets.2,
                    Law::timed(Some(0.05)),
                ),
                goal("qbs", joint("qbs"), -targets.0, Law::timed(None)),
            ],
            info,
        )
        .unwrap();
        let s = solve(&model, &q, &qd, &contacts, &goals, &limits, 0.0, &config());
        let r = &s.record;
        for (j, joint) in info.joints.iter().enumerate() {
            let c = joint.coordinate;
            let v = s.command.velocity[j];
            prop_assert!(v.is_finite());
            prop_assert!(v.abs() <= joint.max_speed + 1e-9, "{}: {v}", joint.name);
            // Over h the joint stays inside its stops, unless it moves
            // toward one too fast for any command within the speed limit
            // to keep it there: then the command is that limit, away from
            // the stop.
            let reach = q[c] + 0.5 * (qd[c] + v) * H;
            let inside = reach <= joint.upper + 1e-9 && reach >= joint.lower - 1e-9;
            let upper_needs = 2.0 * (joint.upper - q[c]) / H - qd[c];
            let lower_needs = 2.0 * (joint.lower - q[c]) / H - qd[c];
            let hopeless = (upper_needs < -joint.max_speed && v == -joint.max_speed)
                || (lower_needs > joint.max_speed && v == joint.max_speed);
            prop_assert!(
                inside || hopeless,
                "{}: reaches {reach} outside [{}, {}] with q̇_d = {v}", joint.name, joint.lower, joint.upper
            );
            prop_assert!(s.command.feedforward[j].abs() <= joint.max_torque * (1.0 + 1e-9));
        }
        let qp = r.qp.as_ref().unwrap();
        for (name, torque) in &qp.stop_torque {
            let j = info.joint_index(name).unwrap();
            match limits[j] {
                JointLimit::UpperStop => prop_assert!(*torque <= 1e-9),
                _ => prop_assert!(*torque >= -1e-9),
            }
        }
        prop_assert!(r.dynamics_residual < 1e-8, "{}", r.dynamics_residual);
        for (_, f) in &r.lambda {
            prop_assert!(f[1] >= -1e-9 && f[0].abs() <= 0.8 * f[1] + 1e-9, "{f:?}");
        }
    }
}

/// A scenario text for cat7: `posture` (joint: degrees), the controller.
fn cat7_scenario(posture: &str, inclination: f64, controller: &str, duration: f64) -> Scenario {
    let text = format!(
        r#"Scenario(
    model: "cat7",
    initial: Drop(clearance: 0.0, posture: {{{posture}}}, inclination: Deg({inclination})),
    ground: Rigid(restitution: 0.05, bounce_threshold: 0.05),
    controller: {controller},
    duration: {duration},
)"#
    );
    Scenario::parse(&text, "test.ron", "test", Path::new(".")).unwrap_or_else(|e| panic!("{e}"))
}

/// The barrier rows' bound at a state: −k_p (y − level − c) − k_d ẏ.
fn barrier_bound(o: &ConstrainedConfig, y: f64, vy: f64, level: f64) -> f64 {
    -o.barrier_kp * (y - level - o.barrier_clearance) - o.barrier_kd * vy
}

/// A scripted fall: cat7 on its rear tip, legs straight, front pair folded
/// back, motors off, tips forward onto its nose (0.2 s). At each control
/// update of that fall the constrained solve plans with goals that hold the
/// joints still: with the barrier, the nose's planned ÿ respects the bound
/// wherever the 1.67 N·m motors can, is never below the plan without the
/// barrier, and is raised where the bound binds; the barrier's slack is
/// recorded.
#[test]
fn the_barrier_holds_in_a_scripted_fall() {
    let posture =
        r#""qw": Deg(0.0), "qft": Deg(-90.0), "qfs": Deg(0.0), "qbt": Deg(0.0), "qbs": Deg(0.0)"#;
    let mut fall = cat7_scenario(posture, 0.0, "Passive", 1.0);
    let mut rec = Recorder::default();
    let (_, error) = fall.run(&mut rec);
    assert!(
        matches!(&error, Some(SimError::Crash { point, .. }) if point == "nose"),
        "{error:?}"
    );
    let model = cat7::Model;
    let info = model.info();
    let nose = info.point_index("nose").unwrap();
    let rear = info.point_index("rear_tip").unwrap();
    let specs: Vec<GoalSpec> = ["qw", "qft", "qfs", "qbt", "qbs"]
        .iter()
        .map(|j| goal(&format!("{j} still"), joint(j), 0.0, Law::rate(None)))
        .collect();
    let goals = resolve_all(&specs, info).unwrap();
    let with = config();
    let o = options(&with);
    let without = SemiFlatConfig {
        solver: Solver::Constrained(ConstrainedConfig {
            barrier: false,
            ..o
        }),
        ..config()
    };
    let (mut met, mut binding, mut raised) = (0, 0, 0);
    let mut next = 0.0;
    for sample in &rec.samples {
        if sample.t < next || sample.contact_mode[0] != "pivot" {
            continue;
        }
        next = sample.t + H;
        let q = SVector::<f64, 8>::from_column_slice(&sample.q);
        let qd = SVector::<f64, 8>::from_column_slice(&sample.qd);
        let contacts = [(rear, TipContact::Pivot)];
        let jac = model.point_jacobian(nose, &q);
        let ydd = |s: &Solution<8>| (jac * s.qdd).y + model.point_jdot_qd(nose, &q, &qd).y;
        let bound = barrier_bound(&o, model.point_position(nose, &q).y, (jac * qd).y, 0.0);
        let a = solve(&model, &q, &qd, &contacts, &goals, &[], 0.0, &with);
        let b = solve(&model, &q, &qd, &contacts, &goals, &[], 0.0, &without);
        check_hard(&model, &q, &qd, &a, Some(0.8));
        let slack = a
            .record
            .qp
            .as_ref()
            .unwrap()
            .slack
            .iter()
            .find(|(n, _)| n == "barrier_nose")
            .map(|s| s.1);
        match slack {
            None => {
                assert!(
                    ydd(&a) >= bound - 1e-9,
                    "t {}: ÿ {} < {bound}",
                    sample.t,
                    ydd(&a)
                );
                met += 1;
            }
            Some(e) => {
                // The recorded slack is the shortfall, in g.
                assert!(
                    ((ydd(&a) - bound) / 9.81 - e).abs() < 1e-6,
                    "t {}: {e}",
                    sample.t
                );
                binding += 1;
            }
        }
        assert!(
            ydd(&a) >= ydd(&b) - 1e-6 * (1.0 + ydd(&b).abs()),
            "t {}: {} < {}",
            sample.t,
            ydd(&a),
            ydd(&b)
        );
        if bound > ydd(&b) + 1e-6 {
            // Where the plan without the barrier passes the bound, the
            // barrier closes a good part of the gap.
            let gap = bound - ydd(&b);
            assert!(
                ydd(&a) - ydd(&b) > 0.2 * gap.min(5.0),
                "t {}: the barrier does not act",
                sample.t
            );
            raised += 1;
        }
    }
    assert!(
        met >= 10 && binding >= 3 && raised >= 3,
        "{met} {binding} {raised}"
    );
}

/// pendulum2 swinging down toward a ground it would hit with its elbow:
/// strong motors (10 N·m) can always meet the barrier, so at every update
/// of the scripted (passive) swing the planned ÿ of the elbow respects the
/// bound; without the barrier the plan passes it.
#[test]
fn the_barrier_bound_is_met_wherever_the_motors_allow() {
    let model = pendulum2::Model;
    let info = model.info();
    let elbow = info.point_index("elbow").unwrap();
    let level = -0.2;
    let goals = resolve_all(
        &[
            goal("q1 down", joint("q1"), 0.0, Law::timed(Some(0.05))),
            goal("q2 still", joint("q2"), 0.0, Law::rate(None)),
        ],
        info,
    )
    .unwrap();
    let with = config();
    let o = options(&with);
    let without = SemiFlatConfig {
        solver: Solver::Constrained(ConstrainedConfig {
            barrier: false,
            ..o
        }),
        ..config()
    };
    let mut passed = 0;
    // A swing down from horizontal toward the ground (the elbow reaches
    // it at q1 = 48°), at the speed of the released pendulum up to 3 rad/s.
    for k in 0..30 {
        let q1 = (90.0 - 40.0 * k as f64 / 30.0f64).to_radians();
        let q = SVector::from([q1, 1.0]);
        let qd = SVector::from([
            -(2.0 * 9.81 * 0.3 * q1.cos().max(1e-3)).sqrt().min(3.0),
            0.0,
        ]);
        let jac = model.point_jacobian(elbow, &q);
        let ydd = |s: &Solution<2>| (jac * s.qdd).y + model.point_jdot_qd(elbow, &q, &qd).y;
        let bound = barrier_bound(&o, model.point_position(elbow, &q).y, (jac * qd).y, level);
        let a = solve(&model, &q, &qd, &[], &goals, &[], level, &with);
        check_hard(&model, &q, &qd, &a, None);
        assert!(ydd(&a) >= bound - 1e-9, "q1 {q1}: ÿ {} < {bound}", ydd(&a));
        let b = solve(&model, &q, &qd, &[], &goals, &[], level, &without);
        if ydd(&b) < bound - 1e-6 {
            passed += 1;
        }
    }
    assert!(
        passed >= 3,
        "without the barrier the bound is passed {passed} times"
    );
}

/// The scenario of a cat whose goals drive its nose into the ground
/// (`scenarios/stand_rigid_nose_down.ron`): the paper solve meets them and
/// crashes on the nose; the constrained solve keeps the nose above the
/// ground for the whole run, and lasts longer.
#[test]
fn the_barrier_keeps_the_nose_up_in_closed_loop() {
    let path = Path::new("scenarios/stand_rigid_nose_down.ron");
    let mut constrained = Scenario::load(path).unwrap();
    let mut spec = constrained.spec.clone();
    if let ControllerSpec::SemiFlat { config, .. } = &mut spec.controller {
        config.solver = Solver::Paper;
    }
    let mut paper = Scenario::from_spec(spec, "paper", Path::new("scenarios")).unwrap();
    let mut rec = Recorder::default();
    let (_, error) = paper.run(&mut rec);
    let t_paper = match error {
        Some(SimError::Crash { t, point, .. }) if point == "nose" => t,
        other => panic!("the paper solve crashes on the nose: {other:?}"),
    };
    let nose = cat7::INFO.point_index("nose").unwrap();
    let model = cat7::Model;
    let mut rec = Recorder::default();
    let (summary, error) = constrained.run(&mut rec);
    let t_end = rec.samples.last().unwrap().t;
    if let Some(SimError::Crash { point, .. }) = &error {
        assert_ne!(point, "nose", "{summary:?}");
    }
    assert!(t_end > t_paper + 0.1, "{t_end} vs {t_paper}");
    let lowest = rec
        .samples
        .iter()
        .map(|s| {
            model
                .point_position(nose, &SVector::<f64, 8>::from_column_slice(&s.q))
                .y
        })
        .fold(f64::INFINITY, f64::min);
    assert!(lowest > 0.0, "the nose reached {lowest}");
    let records = constrained.records.as_ref().unwrap().lock().unwrap();
    assert!(records.iter().all(|r| r.solver == "constrained"));
    assert!(
        records.iter().any(|r| r
            .qp
            .as_ref()
            .unwrap()
            .active
            .iter()
            .any(|a| a == "barrier_nose")),
        "the nose's barrier acts"
    );
}

/// pendulum2 on its stand over a ground 0.2 m below the shoulder, told to
/// swing its upper link down (which puts the elbow 0.1 m into the ground):
/// the paper solve crashes the elbow, the constrained solve stops it above
/// the ground for the whole second.
#[test]
fn the_barrier_stops_a_protected_point_in_closed_loop() {
    let text = |solver: &str| {
        format!(
            r#"Scenario(
    model: "pendulum2",
    initial: State(q: [1.5707963267948966, 2.5], qd: [0.0, 0.0]),
    ground: Rigid(level: -0.2, restitution: 0.05, bounce_threshold: 0.05),
    controller: SemiFlat(
        phases: [(name: "down", goals: [
            (name: "q1 down", quantity: Joint(joint: "q1"), target: 0.0, law: Timed(ts: Some(0.2))),
            (name: "q2 still", quantity: Joint(joint: "q2"), target: 0.0, law: Rate()),
        ])],
        config: ({solver}),
    ),
    duration: 1.0,
)"#
        )
    };
    let run = |solver: &str| {
        let mut s = Scenario::parse(&text(solver), "p.ron", "p", Path::new(".")).unwrap();
        let mut rec = Recorder::default();
        let (_, error) = s.run(&mut rec);
        (error, rec)
    };
    let (error, _) = run("solver: Paper");
    assert!(
        matches!(&error, Some(SimError::Crash { point, .. }) if point == "elbow"),
        "{error:?}"
    );
    let (error, rec) = run("");
    assert!(error.is_none(), "{error:?}");
    let model = pendulum2::Model;
    let elbow = pendulum2::INFO.point_index("elbow").unwrap();
    let lowest = rec
        .samples
        .iter()
        .map(|s| {
            model
                .point_position(elbow, &SVector::<f64, 2>::from_column_slice(&s.q))
                .y
        })
        .fold(f64::INFINITY, f64::min);
    // It settles at the barrier's clearance, 1 cm above the ground.
    assert!(
        lowest > -0.191 && lowest < -0.185,
        "the elbow's lowest: {lowest}"
    );
}

fn parse_error(text: &str) -> String {
    match Scenario::parse(text, "bad.ron", "bad", Path::new(".")) {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

const SEMIFLAT: &str = r#"Scenario(
    model: "cat7",
    initial: Drop(clearance: 0.05, posture: {"qw": Deg(0.0), "qft": Deg(0.0), "qfs": Deg(0.0), "qbt": Deg(0.0), "qbs": Deg(0.0)}),
    ground: Rigid(restitution: 0.05, bounce_threshold: 0.05),
    controller: SemiFlat(
        phases: [(name: "p", goals: [(quantity: Joint(joint: "qw"), target: 0.0, law: Rate())])],
        config: (
            solver: SOLVER,
        ),
    ),
    duration: 0.5,
)"#;

/// `solver: Constrained((..))` and `solver: Paper` parse in a scenario
/// file; bad numbers and unknown fields say file, line:column and field.
#[test]
fn the_solver_config_parses_in_scenarios_and_bad_values_say_where() {
    let parse = |solver: &str| {
        let text = SEMIFLAT.replace("SOLVER", solver);
        let s = Scenario::parse(&text, "good.ron", "good", Path::new("."))
            .unwrap_or_else(|e| panic!("{e}"));
        let ControllerSpec::SemiFlat { config, .. } = s.spec.controller else {
            panic!()
        };
        config.solver
    };
    assert_eq!(parse("Paper"), Solver::Paper);
    assert_eq!(parse("Constrained(())"), Solver::default());
    let Solver::Constrained(c) = parse(
        "Constrained((friction: 0.5, torque_speed_envelope: true, barrier_kp: 400.0, barrier_kd: 40.0))",
    ) else {
        panic!()
    };
    assert_eq!(c.friction, Some(0.5));
    assert!(c.torque_speed_envelope);
    assert_eq!((c.barrier_kp, c.barrier_kd), (400.0, 40.0));
    assert_eq!(c.qp_tolerance, ConstrainedConfig::default().qp_tolerance);
    let Solver::Constrained(c) = parse("Constrained((friction: None))") else {
        panic!()
    };
    assert_eq!(c.friction, None);
    // A scenario without `config` gets the constrained solve.
    let text = SEMIFLAT.replace("config: (\n            solver: SOLVER,\n        ),", "");
    let s = Scenario::parse(&text, "good.ron", "good", Path::new(".")).unwrap();
    let ControllerSpec::SemiFlat { config, .. } = s.spec.controller else {
        panic!()
    };
    assert_eq!(config.solver, Solver::default());

    for (solver, expected) in [
        (
            "Constrained((friction: -1.0))",
            "bad.ron:8:34: `controller.config.solver.friction`: expected μ ≥ 0 or None, found -1",
        ),
        (
            "Constrained((barrier_kp: -3.0))",
            "`controller.config.solver.barrier_kp`: expected a number ≥ 0, found -3",
        ),
        (
            "Constrained((qp_tolerance: 0.0))",
            "`controller.config.solver.qp_tolerance`: expected a tolerance in (0, 1)",
        ),
        (
            "Constrained((torque_weight: 0.0))",
            "`controller.config.solver.torque_weight`: expected a positive weight",
        ),
        ("Constrained((frction: 0.5))", "bad.ron:8:"),
        ("Constrained((frction: 0.5))", "frction"),
        ("Quadratic", "bad.ron:8:"),
    ] {
        let e = parse_error(&SEMIFLAT.replace("SOLVER", solver));
        assert!(e.contains(expected), "`{e}` lacks `{expected}`");
    }
    let e = parse_error(&SEMIFLAT.replace("solver: SOLVER", "control_delay: -0.01"));
    assert!(
        e.contains("`controller.config.control_delay`: expected a positive"),
        "{e}"
    );
}
