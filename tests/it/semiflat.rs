//! The semi-flat solve (runtime/src/semiflat.rs, paper Eq. 9, 11, 12): a
//! hand-solved case, goals met exactly with the dynamics, priorities,
//! clamp-and-drop in the stated order, cat7's double rigid contact, and the
//! controller in a simulation.

use catland::models::{cat7, pendulum2};
use catland_runtime::Model;
use catland_runtime::control::controller::{ContactState, Controller, Observation};
use catland_runtime::control::goals::{
    Axis, Goal, GoalSpec, Law, Quantity, TipContact, resolve_all,
};
use catland_runtime::control::semiflat::{
    GoalStatus, HoldSpec, PhaseSpec, PhaseStart, PlannedGround, Problem, SemiFlatConfig,
    SemiFlatController, Solution, solve_update,
};
use catland_runtime::sim::flow::Stabilization;
use catland_runtime::sim::record::Recorder;
use catland_runtime::sim::simulate::{SimConfig, SpeedLimit, simulate};
use nalgebra::SVector;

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

fn solve<M: Model<N>, const N: usize>(
    model: &M,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    contacts: &[(usize, TipContact)],
    held: &[usize],
    goals: &[Goal],
    config: &SemiFlatConfig,
) -> Solution<N> {
    let problem = Problem {
        t: 0.0,
        q,
        qd,
        contacts,
        held,
        goals,
        level: 0.0,
        ground: None,
    };
    solve_update(model, &problem, config).unwrap()
}

fn config() -> SemiFlatConfig {
    SemiFlatConfig {
        control_delay: Some(H),
        ..SemiFlatConfig::default()
    }
}

/// Pendulum2 hanging at rest (q = 0, q̇ = 0, d_EOM = 0), M̄ = [[0.135,
/// 0.0375], [0.0375, 0.015]] (tests/pendulum2.rs). Goals: q1 → 0.001 timed
/// in 0.1 s, a_d = 2·0.001/0.1² = 0.2; q2 rate → 0, a_d = 0. So q̈ = [0.2, 0],
/// τ = M̄ q̈ = [0.027, 0.0075], q̇_d = q̈ h = [0.002, 0].
#[test]
fn a_case_solved_by_hand() {
    let model = pendulum2::Model;
    let goals = resolve_all(
        &[
            goal("q1 to 1 mrad", joint("q1"), 0.001, Law::timed(Some(0.1))),
            goal("q2 still", joint("q2"), 0.0, Law::rate(None)),
        ],
        model.info(),
    )
    .unwrap();
    let zero = SVector::<f64, 2>::zeros();
    let s = solve(&model, &zero, &zero, &[], &[], &goals, &config());
    assert!(
        (s.qdd[0] - 0.2).abs() < 1e-12 && s.qdd[1].abs() < 1e-12,
        "{}",
        s.qdd
    );
    let tau = &s.record.tau;
    assert!(
        (tau[0] - 0.027).abs() < 1e-12 && (tau[1] - 0.0075).abs() < 1e-12,
        "{tau:?}"
    );
    let v = &s.command.velocity;
    assert!((v[0] - 0.002).abs() < 1e-14 && v[1].abs() < 1e-14, "{v:?}");
    assert_eq!(s.command.feedforward, *tau);
    assert_eq!(s.record.active, ["q1 to 1 mrad", "q2 still"]);
    assert!(s.record.dropped.is_empty() && s.record.clamped.is_empty());
    // Feed-forward off: same command, zero τ_ff.
    let off = SemiFlatConfig {
        feedforward: false,
        ..config()
    };
    let s = solve(&model, &zero, &zero, &[], &[], &goals, &off);
    assert_eq!(s.command.feedforward, [0.0, 0.0]);
    assert!((s.command.velocity[0] - 0.002).abs() < 1e-14);
}

fn pendulum_state() -> (SVector<f64, 2>, SVector<f64, 2>) {
    (SVector::from([0.4, 0.9]), SVector::from([0.5, -0.8]))
}

/// The solved q̈ and τ satisfy the dynamics and every goal row, each
/// computed here from the model's functions and the law's formula.
#[test]
fn a_feasible_goal_set_is_met_with_the_dynamics() {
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
    let (q, qd) = pendulum_state();
    let s = solve(&model, &q, &qd, &[], &[], &goals, &config());
    assert_eq!(s.record.active.len(), 2, "{:?}", s.record);
    let (mass, d) = model.mass_matrix_and_d_eom(&q, &qd);
    let tau = SVector::<f64, 2>::from_column_slice(&s.record.tau);
    let dynamics = mass * s.qdd - d - tau;
    assert!(dynamics.amax() < 1e-9, "{dynamics}");
    assert!(s.record.dynamics_residual < 1e-9);
    let p = info.point_index("tip").unwrap();
    let (y, vy) = (
        model.point_position(p, &q).y,
        (model.point_jacobian(p, &q) * qd).y,
    );
    // The tip is moving toward −0.45? If so the smooth law applies.
    let a_tip = if (-0.45 - y) * vy > 0.0 {
        -vy * vy / (2.0 * (-0.45 - y))
    } else {
        2.0 * ((-0.45 - y) - vy * H) / (H * H)
    };
    let tip_row = (model.point_jacobian(p, &q) * s.qdd).y + model.point_jdot_qd(p, &q, &qd).y;
    assert!((tip_row - a_tip).abs() < 1e-9, "{tip_row} vs {a_tip}");
    let a_q2 = 2.0 * ((0.6 - q[1]) - qd[1] * 0.2) / 0.04;
    assert!((s.qdd[1] - a_q2).abs() < 1e-9);
    for g in &s.record.goals {
        assert!(g.residual.abs() < 1e-9, "{g:?}");
    }
    // Commands: q̇ + q̈ h.
    for c in 0..2 {
        assert!((s.command.velocity[c] - (qd[c] + s.qdd[c] * H)).abs() < 1e-12);
    }
}

#[test]
fn goals_beyond_the_degrees_of_freedom_yield_by_priority() {
    let model = pendulum2::Model;
    let specs = [
        goal("q1", joint("q1"), 0.5, Law::timed(Some(0.2))),
        goal(
            "tip x",
            Quantity::Point {
                point: "tip".into(),
                axis: Axis::X,
            },
            0.1,
            Law::timed(Some(0.2)),
        ),
        goal("q2", joint("q2"), 0.3, Law::timed(Some(0.2))),
        // Same as the first: dependent and already met.
        goal("q1 again", joint("q1"), 0.5, Law::timed(Some(0.2))),
    ];
    let goals = resolve_all(&specs, model.info()).unwrap();
    let (q, qd) = pendulum_state();
    let s = solve(&model, &q, &qd, &[], &[], &goals, &config());
    assert_eq!(s.record.active, ["q1", "tip x"]);
    assert_eq!(s.record.conflicting, ["q2"]);
    assert_eq!(s.record.redundant, ["q1 again"]);
    let r: Vec<f64> = s.record.goals.iter().map(|g| g.residual).collect();
    assert!(
        r[0].abs() < 1e-9 && r[1].abs() < 1e-9 && r[3].abs() < 1e-9,
        "{r:?}"
    );
    assert!(r[2].abs() > 1.0, "the conflicting goal is not met: {r:?}");
    assert!(s.record.dynamics_residual < 1e-9);
    // Reversed priority: q2 wins over tip x.
    let goals = resolve_all(
        &[specs[0].clone(), specs[2].clone(), specs[1].clone()],
        model.info(),
    )
    .unwrap();
    let s = solve(&model, &q, &qd, &[], &[], &goals, &config());
    assert_eq!(s.record.active, ["q1", "q2"]);
    assert_eq!(s.record.conflicting, ["tip x"]);
    // One goal: met, the rest of x is the minimum-norm choice (finite).
    let s = solve(&model, &q, &qd, &[], &[], &goals[..1], &config());
    assert_eq!(s.record.active, ["q1"]);
    assert!(s.record.goals[0].residual.abs() < 1e-9);
    assert!(s.qdd.iter().chain(&s.record.tau).all(|v| v.is_finite()));
}

/// Speed clamp (Eq. 12): q2 → 1 rad "as fast as possible" asks
/// q̇_d = 2·1/h = 200 rad/s > 10. The lowest-priority goal (q1 still) is
/// dropped — the paper's order, even though goal 1 caused the clamp — q2's
/// acceleration is fixed to (10 − 0)/h = 1000 and goal 1 then conflicts.
#[test]
fn a_speed_clamp_drops_the_lowest_goal_and_fixes_the_joint() {
    let model = pendulum2::Model;
    let goals = resolve_all(
        &[
            goal("q2 fast", joint("q2"), 1.0, Law::timed(None)),
            goal("q1 still", joint("q1"), 0.0, Law::rate(None)),
        ],
        model.info(),
    )
    .unwrap();
    let zero = SVector::<f64, 2>::zeros();
    let s = solve(&model, &zero, &zero, &[], &[], &goals, &config());
    let r = &s.record;
    assert_eq!(r.clamped.len(), 1, "{r:?}");
    assert_eq!(r.clamped[0].joint, "q2");
    assert_eq!(r.clamped[0].reason, "speed");
    assert!((r.clamped[0].unclamped - 200.0).abs() < 1e-9);
    assert_eq!(r.clamped[0].command, 10.0);
    assert_eq!(r.dropped, ["q1 still"]);
    assert_eq!(r.conflicting, ["q2 fast"]);
    assert_eq!(r.solves, 2);
    assert!((s.qdd[1] - 1000.0).abs() < 1e-9, "{}", s.qdd);
    assert_eq!(s.command.velocity[1], 10.0);
    assert!(s.command.velocity[0].abs() <= 10.0);
    assert!(r.dynamics_residual < 1e-9);
    // Without the speed clamp both goals hold.
    let free = SemiFlatConfig {
        speed_limits: false,
        ..config()
    };
    let s = solve(&model, &zero, &zero, &[], &[], &goals, &free);
    assert_eq!(s.record.active, ["q2 fast", "q1 still"]);
    assert!((s.command.velocity[1] - 200.0).abs() < 1e-9);
}

/// Joint-stop clamp (Eq. 12): q2 is 1 mrad below its 150° stop and asked to
/// move at 1 rad/s; in h it would pass the stop, so q̇_d = (q_lim − q)/h =
/// 0.1 rad/s; the lowest goal (q2's own) is dropped, q1's stays met.
#[test]
fn a_joint_stop_clamp() {
    let model = pendulum2::Model;
    let info = model.info();
    let upper = info.joints[1].upper;
    assert!((upper - 150f64.to_radians()).abs() < 1e-12);
    let goals = resolve_all(
        &[
            goal("q1 still", joint("q1"), 0.0, Law::rate(None)),
            goal("q2 at 1 rad/s", joint("q2"), 1.0, Law::rate(None)),
        ],
        info,
    )
    .unwrap();
    let q = SVector::from([0.2, upper - 1e-3]);
    let qd = SVector::from([0.0, 0.0]);
    let s = solve(&model, &q, &qd, &[], &[], &goals, &config());
    let r = &s.record;
    assert_eq!(r.clamped.len(), 1);
    assert_eq!(
        (r.clamped[0].joint.as_str(), r.clamped[0].reason),
        ("q2", "stop")
    );
    assert!((s.command.velocity[1] - 0.1).abs() < 1e-9);
    assert!((s.qdd[1] - 10.0).abs() < 1e-7);
    assert_eq!(r.dropped, ["q2 at 1 rad/s"]);
    assert_eq!(r.active, ["q1 still"]);
    assert!(r.goals[0].residual.abs() < 1e-9);
    assert!((q[1] + s.command.velocity[1] * H - upper).abs() < 1e-12);
}

/// cat7 standing on both tips on rigid ground (rear shank held, SPEC §7
/// double contact): 17 unknowns, 13 hard rows, 4 degrees of freedom for the
/// 5 goals of the double-contact phase. Everything is finite, the dynamics
/// hold, and the COM goal (lowest) does not get a degree of freedom.
#[test]
fn cat7_double_rigid_contact() {
    let model = cat7::Model;
    let info = model.info();
    let rear = info.point_index("rear_tip").unwrap();
    let front = info.point_index("front_tip").unwrap();
    let qbs = info.joint_index("qbs").unwrap();
    let force = |name: &str, point: &str, axis, target| {
        goal(
            name,
            Quantity::ContactForce {
                point: point.into(),
                axis,
                body_weights: true,
            },
            target,
            Law::timed(None),
        )
    };
    let specs = [
        force("front normal", "front_tip", Axis::Y, 0.2),
        force("rear normal", "rear_tip", Axis::Y, 0.8),
        force("front horizontal", "front_tip", Axis::X, 0.0),
        force("rear horizontal", "rear_tip", Axis::X, 0.0),
        goal(
            "com height",
            Quantity::Com { axis: Axis::Y },
            0.05,
            Law::smooth(),
        ),
    ];
    let goals = resolve_all(&specs, info).unwrap();
    // Crouched posture within the joint limits, both tips near y = 0,
    // moving slowly.
    let mut q = SVector::<f64, 8>::from([0.0, 0.0, 0.05, 0.3, -0.4, 0.5, 0.3, -0.5]);
    let lowest = model
        .point_position(rear, &q)
        .y
        .min(model.point_position(front, &q).y);
    q[1] -= lowest;
    let qd = SVector::from([0.05, -0.1, 0.02, 0.1, -0.1, 0.1, 0.05, -0.05]);
    let contacts = [(rear, TipContact::Pivot), (front, TipContact::Pivot)];
    let s = solve(&model, &q, &qd, &contacts, &[qbs], &goals, &config());
    let r = &s.record;
    assert!(s.qdd.iter().chain(&r.tau).all(|v| v.is_finite()));
    assert!(
        r.lambda
            .iter()
            .all(|(_, f)| f.iter().all(|v| v.is_finite()))
    );
    assert!(r.dynamics_residual < 1e-8, "{}", r.dynamics_residual);
    assert!(
        s.qdd[info.joints[qbs].coordinate].abs() < 1e-9,
        "qbs is held"
    );
    assert_eq!(r.held, ["qbs"]);
    assert!(r.active.len() <= 4, "4 degrees of freedom: {:?}", r.active);
    // No command saturates here: the four force goals take the four
    // degrees of freedom and the COM goal conflicts.
    assert!(r.clamped.is_empty(), "{:?}", r.clamped);
    assert_eq!(
        r.active,
        [
            "front normal",
            "rear normal",
            "front horizontal",
            "rear horizontal"
        ]
    );
    assert_eq!(r.conflicting, ["com height"]);
    assert_ne!(r.goals[4].status, GoalStatus::Active);
    assert_eq!(
        r.active.len() + r.redundant.len() + r.conflicting.len() + r.dropped.len(),
        5
    );
    for g in &r.goals {
        if g.status == GoalStatus::Active {
            assert!(g.residual.abs() < 1e-8, "{g:?}");
        }
    }
    // The contacts' accelerations are zero (pivots).
    for p in [rear, front] {
        let a = model.point_jacobian(p, &q) * s.qdd + model.point_jdot_qd(p, &q, &qd);
        assert!(a.amax() < 1e-8, "{a}");
    }
    // Dynamics with λ and τ, recomputed here.
    let (mass, d) = model.mass_matrix_and_d_eom(&q, &qd);
    let mut generalized = d;
    for (name, f) in &r.lambda {
        let p = info.point_index(name).unwrap();
        generalized += model.point_jacobian(p, &q).transpose() * nalgebra::Vector2::from(*f);
    }
    for (j, joint) in info.joints.iter().enumerate() {
        generalized[joint.coordinate] += r.tau[j];
    }
    assert!((mass * s.qdd - generalized).amax() < 1e-8);
    // The λ the active force goals set are their targets.
    let weight = info.weight();
    let lambda = |name: &str| r.lambda.iter().find(|(n, _)| n == name).unwrap().1;
    if r.goals[0].status == GoalStatus::Active {
        assert!((lambda("front_tip")[1] - 0.2 * weight).abs() < 1e-8);
    }
    if r.goals[1].status == GoalStatus::Active {
        assert!((lambda("rear_tip")[1] - 0.8 * weight).abs() < 1e-8);
    }

    // Without the held joint: 5 degrees of freedom; still finite.
    let s = solve(&model, &q, &qd, &contacts, &[], &goals, &config());
    assert!(s.qdd.iter().chain(&s.record.tau).all(|v| v.is_finite()));
    assert!(s.record.dynamics_residual < 1e-8);

    // A rank-deficient system: the same tip closed twice (dependent rows).
    // The rank-revealing solve splits λ between the copies and records the
    // deficiency (2 dependent rows); no NaN.
    let doubled = [
        (rear, TipContact::Pivot),
        (rear, TipContact::Pivot),
        (front, TipContact::Pivot),
    ];
    let s = solve(&model, &q, &qd, &doubled, &[qbs], &goals, &config());
    let r = &s.record;
    assert_eq!(r.hard_rank_deficiency, 2, "{r:#?}");
    assert!(s.qdd.iter().chain(&r.tau).all(|v| v.is_finite()));
    assert!(
        r.lambda
            .iter()
            .all(|(_, f)| f.iter().all(|v| v.is_finite()))
    );
    assert!(r.dynamics_residual < 1e-8);
    assert_eq!(r.goals.len(), 5);
    for g in &r.goals {
        assert!(g.residual.is_finite());
        if g.status == GoalStatus::Active {
            assert!(g.residual.abs() < 1e-8, "{g:?}");
        }
    }
}

/// Large goals on cat7 in double rigid contact saturate commands: every
/// clamp drops one goal (lowest first), nothing is NaN, clamped joints get
/// their clamped command.
#[test]
fn cat7_clamping_in_double_contact_drops_from_the_bottom() {
    let model = cat7::Model;
    let info = model.info();
    let rear = info.point_index("rear_tip").unwrap();
    let front = info.point_index("front_tip").unwrap();
    let specs = [
        goal("qw", joint("qw"), 0.0, Law::rate(None)),
        goal(
            "free thigh vertical",
            Quantity::BodyAngle {
                body: "front_thigh".into(),
            },
            0.0,
            Law::timed(None),
        ),
        goal(
            "com height",
            Quantity::Com { axis: Axis::Y },
            0.3,
            Law::timed(None),
        ),
        goal("qft", joint("qft"), 1.5, Law::timed(None)),
    ];
    let goals = resolve_all(&specs, info).unwrap();
    let mut q = SVector::<f64, 8>::from([0.0, 0.0, 0.05, 0.3, -0.4, 0.5, 0.3, -0.5]);
    q[1] -= model.point_position(rear, &q).y;
    let qd = SVector::zeros();
    let contacts = [(rear, TipContact::Pivot), (front, TipContact::Pivot)];
    let s = solve(&model, &q, &qd, &contacts, &[], &goals, &config());
    let r = &s.record;
    assert!(!r.clamped.is_empty());
    assert!(r.clamped[0].met, "the first clamp always fits: {r:#?}");
    assert_eq!(r.solves, r.clamped.len() + 1);
    assert_eq!(r.dropped.len(), r.clamped.len().min(r.goals.len()));
    assert!(s.qdd.iter().chain(&r.tau).all(|v| v.is_finite()));
    assert!(r.dynamics_residual < 1e-8);
    // Dropped goals are the lowest ones among those applied: no goal
    // below a dropped one is still active.
    let first_dropped = r.goals.iter().position(|g| g.status == GoalStatus::Dropped);
    let first_dropped = first_dropped.expect("a clamp drops a goal");
    assert!(
        r.goals[first_dropped..]
            .iter()
            .all(|g| g.status != GoalStatus::Active),
        "{r:#?}"
    );
    for c in &r.clamped {
        let j = info.joint_index(&c.joint).unwrap();
        assert_eq!(s.command.velocity[j], c.command);
        assert!(c.command.abs() <= info.joints[j].max_speed + 1e-12);
        let coordinate = info.joints[j].coordinate;
        // Its acceleration was fixed to the clamped value.
        let fixed = (c.command - qd[coordinate]) / H;
        if !c.met {
            continue;
        }
        assert!(
            (s.qdd[coordinate] - fixed).abs() < 1e-6,
            "{}: {} vs {fixed}",
            c.joint,
            s.qdd[coordinate]
        );
    }
    for (j, v) in s.command.velocity.iter().enumerate() {
        assert!(v.abs() <= info.joints[j].max_speed + 1e-9, "joint {j}: {v}");
    }
}

fn contact(point: usize, mode: &'static str) -> ContactState {
    ContactState {
        point,
        mode,
        force: [0.0, 0.0],
        anchor: Some([0.0, -0.6]),
    }
}

#[test]
fn the_controller_switches_phases_and_records_every_update() {
    let model = pendulum2::Model;
    let info = model.info();
    let tip = info.point_index("tip").unwrap();
    let phases = [
        PhaseSpec {
            name: "swing".into(),
            start: PhaseStart::Immediately,
            goals: vec![goal("q1", joint("q1"), 0.3, Law::smooth())],
            hold: vec![],
            hold_posture: false,
            stop_below_com_speed: None,
        },
        PhaseSpec {
            name: "stance".into(),
            start: PhaseStart::Touched(vec!["tip".into()]),
            goals: vec![goal(
                "tip force",
                Quantity::ContactForce {
                    point: "tip".into(),
                    axis: Axis::Y,
                    body_weights: true,
                },
                1.0,
                Law::timed(None),
            )],
            hold: vec![HoldSpec {
                joint: "q2".into(),
                while_closed: vec!["tip".into()],
            }],
            hold_posture: false,
            stop_below_com_speed: None,
        },
    ];
    let mut controller = SemiFlatController::new(
        model,
        &phases,
        PlannedGround::Rigid { level: -0.6 },
        config(),
    )
    .unwrap();
    let records = controller.records();
    let q = [0.1, 0.2];
    let qd = [0.0, 0.0];
    let observe = |t, contacts| observation(t, &q, &qd, contacts);
    let open = [contact(tip, "open")];
    let pivot = [contact(tip, "pivot")];
    let c = controller.command(&observe(0.0, &open)).unwrap();
    assert_eq!(c.velocity.len(), 2);
    assert_eq!(controller.phase(), Some("swing"));
    controller.command(&observe(0.01, &pivot)).unwrap();
    assert_eq!(controller.phase(), Some("stance"));
    // Sticky: in the air again, still the stance phase (force goal → reach
    // the surface, no hold while the tip is open).
    controller.command(&observe(0.02, &open)).unwrap();
    assert_eq!(controller.phase(), Some("stance"));
    let records = records.lock().unwrap();
    assert_eq!(records.len(), 3);
    assert_eq!(records[0].phase, "swing");
    assert_eq!(records[1].phase, "stance");
    assert_eq!(records[1].held, ["q2"]);
    assert_eq!(records[1].lambda.len(), 1);
    assert!(records[2].held.is_empty());
    assert!(records[2].goals[0].reaching_surface);
    // Bad names are errors at construction.
    let mut bad = phases.clone();
    bad[1].hold[0].joint = "q9".into();
    let e = SemiFlatController::new(model, &bad, PlannedGround::Rigid { level: 0.0 }, config())
        .err()
        .unwrap();
    assert!(e.to_string().contains("unknown joint `q9`"), "{e}");
    let mut bad = phases.clone();
    bad[1].start = PhaseStart::Touched(vec!["toe".into()]);
    assert!(
        SemiFlatController::new(model, &bad, PlannedGround::Rigid { level: 0.0 }, config())
            .is_err()
    );
}

fn observation<'a>(
    t: f64,
    q: &'a [f64],
    qd: &'a [f64],
    contacts: &'a [ContactState],
) -> Observation<'a> {
    Observation {
        t,
        q,
        qd,
        qdd: &[],
        contacts,
        joints: &[],
    }
}

/// pendulum2 on its stand (no ground, no stabilization needed), control
/// period and delay h.
fn pendulum_sim(duration: f64, step: f64) -> SimConfig {
    SimConfig {
        duration,
        method: catland_runtime::sim::simulate::Method::Rk4,
        step,
        tolerance: 1e-8,
        error_norm: catland_runtime::sim::simulate::ErrorNorm::Uniform,
        event_tolerance: 1e-9,
        output_interval: 0.01,
        stop_when_settled: None,
        control_period: H,
        control_delay: H,
        joint_stops: true,
        stop_resting_speed: 0.05,
        speed_limit: SpeedLimit::Constraint,
        locate_saturation: false,
        implicit_ground: true,
        energy_tolerance: 1e-6,
        stabilization: Stabilization {
            velocity_gain: 0.0,
            position_gain: 0.0,
        },
        tips: vec![],
        outcome: catland_runtime::sim::outcome::OutcomeSpec {
            feet: vec![],
            speed: 0.05,
            acceleration: 0.1,
            upright_angle: std::f64::consts::FRAC_PI_2,
        },
        max_events: 10_000,
        chatter_events: 100,
        chatter_window: 0.01,
    }
}

/// The controller in the simulator: pendulum2 swings q1 to 0.5 rad (timed
/// in 0.3 s, re-planned every update: a damped second-order approach,
/// ωn = √2/ts, ζ = 1/√2) while holding q2 still; the servo tracks the
/// commands with τ_ff after the control delay.
#[test]
fn the_controller_drives_a_simulation_to_its_goal() {
    let model = pendulum2::Model;
    let specs = [
        goal("q1", joint("q1"), 0.5, Law::timed(Some(0.3))),
        goal("q2 still", joint("q2"), 0.0, Law::rate(Some(0.05))),
    ];
    let mut controller = SemiFlatController::single(
        model,
        &specs,
        PlannedGround::Rigid { level: -1.0 },
        config(),
    )
    .unwrap();
    let records = controller.records();
    let config = pendulum_sim(2.0, 1e-3);
    let mut recorder = Recorder::default();
    let zero = SVector::<f64, 2>::zeros();
    let (summary, error) = simulate(
        &model,
        &zero,
        &zero,
        &config,
        None,
        &mut controller,
        &mut recorder,
    );
    assert!(error.is_none(), "{error:?}");
    assert_eq!(summary.controller, "semiflat");
    let last = recorder.samples.last().unwrap();
    assert!((last.q[0] - 0.5).abs() < 0.02, "q1 = {}", last.q[0]);
    assert!(last.q[1].abs() < 0.02, "q2 = {}", last.q[1]);
    assert!(last.qd[0].abs() < 0.1, "q̇1 = {}", last.qd[0]);
    let records = records.lock().unwrap();
    assert!(records.len() >= 199, "{} updates", records.len());
    assert!(records.iter().all(|r| r.dynamics_residual < 1e-9));
    assert!(
        records
            .iter()
            .all(|r| r.command.iter().all(|v| v.is_finite()))
    );
}

/// Final and worst late error of pendulum2 reaching two link angles with the
/// timed law in `ts`, planned every h with the control delay h (paper
/// Eq. 12), 0.4 s from rest; the strong pendulum2 servo (10 N·m) is not the
/// limit here, the delay is.
fn reach_two_angles(config: SemiFlatConfig, ts: f64) -> (f64, f64) {
    let model = pendulum2::Model;
    let specs = [
        goal(
            "upper",
            Quantity::BodyAngle {
                body: "upper".into(),
            },
            0.6,
            Law::timed(Some(ts)),
        ),
        goal(
            "lower",
            Quantity::BodyAngle {
                body: "lower".into(),
            },
            1.2,
            Law::timed(Some(ts)),
        ),
    ];
    let mut controller =
        SemiFlatController::single(model, &specs, PlannedGround::Rigid { level: -1.0 }, config)
            .unwrap();
    let sim = pendulum_sim(0.4, 5e-5);
    let mut recorder = Recorder::default();
    let zero = SVector::<f64, 2>::zeros();
    let (_, error) = simulate(
        &model,
        &zero,
        &zero,
        &sim,
        None,
        &mut controller,
        &mut recorder,
    );
    assert!(error.is_none(), "{error:?}");
    let err = |q: &[f64]| (q[0] - 0.6).abs().max((q[0] + q[1] - 1.2).abs());
    let last = err(&recorder.samples.last().unwrap().q);
    let late = recorder
        .samples
        .iter()
        .filter(|s| s.t >= 0.3)
        .map(|s| err(&s.q))
        .fold(0.0, f64::max);
    (last, late)
}

/// `predict_delay` and `anchor_reference` (ours): planning from the state
/// predicted at t + h, with the servo reference restarted there, settles a
/// timed goal (ts = 3h) that the literal Eq. (12) on the sampled state, with
/// the reference integrated from the start, overshoots and leaves swinging.
/// The figures are in the README (delay compensation).
#[test]
fn delay_compensation_settles_a_timed_goal_the_literal_rule_overshoots() {
    // The paper's solve, where the literal rule was measured.
    let predicted = SemiFlatConfig {
        solver: catland_runtime::control::semiflat::Solver::Paper,
        ..config()
    };
    let literal = SemiFlatConfig {
        predict_delay: false,
        anchor_reference: false,
        ..predicted
    };
    let (last, late) = reach_two_angles(predicted, 3.0 * H);
    assert!(last < 0.02 && late < 0.03, "predicted: {last} {late}");
    let (last, late) = reach_two_angles(literal, 3.0 * H);
    assert!(last > 0.2 && late > 0.2, "literal: {last} {late}");
}

/// The prediction of `predict_delay` on a case solved by hand: cat7 in the
/// air at rest, joints told to stay still, falls freely for h
/// (ŷ = y − g h²/2, ŷ̇ = −g h); told to reach 1 rad/s at its waist, the
/// waist speeds up uniformly to it and the chest turns the other way so the
/// angular momentum stays zero.
#[test]
fn the_delay_prediction_by_hand() {
    use catland_runtime::control::semiflat::predict_state;
    let model = cat7::Model;
    let info = model.info();
    let mut q = SVector::<f64, 8>::zeros();
    q[1] = 1.0;
    let qd = SVector::<f64, 8>::zeros();
    let problem = Problem {
        t: 0.0,
        q: &q,
        qd: &qd,
        contacts: &[],
        held: &[],
        goals: &[],
        level: 0.0,
        ground: None,
    };
    let still = vec![0.0; info.joints.len()];
    let (qn, qdn) = predict_state(&model, &problem, &still, H, &config()).unwrap();
    assert!((qn[1] - (1.0 - 0.5 * 9.81 * H * H)).abs() < 1e-12, "{qn}");
    assert!((qdn[1] + 9.81 * H).abs() < 1e-12, "{qdn}");
    for c in [0, 2, 3, 4, 5, 6, 7] {
        assert!(
            qn[c].abs() < 1e-12 && qdn[c].abs() < 1e-12,
            "{c}: {qn} {qdn}"
        );
    }
    let mut waist = still.clone();
    waist[info.joint_index("qw").unwrap()] = 1.0;
    let (_, qdn) = predict_state(&model, &problem, &waist, H, &config()).unwrap();
    let qw = info.joints[info.joint_index("qw").unwrap()].coordinate;
    assert!((qdn[qw] - 1.0).abs() < 1e-12);
    assert!(qdn[2] < 0.0, "the chest turns against the waist: {qdn}");
    let momentum = (model.angular_momentum_row(&q) * qdn)[0];
    assert!(momentum.abs() < 1e-12, "L = {momentum}");
}

/// The README's third finding, on the shipped stance scenarios: cat7 set
/// down on both pairs settles under `Hold` (COM at rest, both tips loaded,
/// the front pair carrying most of the weight), while the paper's
/// double-contact goals (0.2 / 0.8 BW, no horizontal force), which fix the
/// moment about the COM, tip it over onto a protected point within 0.5 s.
#[test]
fn the_paper_double_contact_split_tips_a_standing_cat_over() {
    use catland::scenario::Scenario;
    use catland_runtime::sim::simulate::SimError;
    use std::path::Path;
    let load = |name: &str| {
        Scenario::load(Path::new(&format!("scenarios/{name}.ron")))
            .unwrap_or_else(|e| panic!("{e}"))
    };
    let mut hold = load("stand_rigid_hold");
    let mut rec = Recorder::default();
    let (_, error) = hold.run(&mut rec);
    assert!(error.is_none(), "{error:?}");
    let last = rec.samples.last().unwrap();
    let speed = last.com_velocity[0].hypot(last.com_velocity[1]);
    assert!(speed < 0.05, "COM speed {speed}");
    // Both feet (the tail is a contact tip too, in the air).
    assert!(
        last.contact_mode[..2].iter().all(|m| *m == "pivot"),
        "{:?}",
        last.contact_mode
    );
    let weight = 2.865 * 9.81;
    let (rear, front) = (last.contact_force[0][1], last.contact_force[1][1]);
    assert!(
        front > 0.6 * weight
            && rear > 0.1 * weight
            && (front + rear - weight).abs() < 0.05 * weight,
        "rear {rear} N, front {front} N"
    );
    let mut goals = load("stand_rigid_paper_goals");
    let mut rec = Recorder::default();
    let (_, error) = goals.run(&mut rec);
    match error {
        Some(SimError::Crash { t, .. }) => assert!(t < 0.5, "crash at {t}"),
        other => panic!("expected a crash, got {other:?}"),
    }
}

/// Phase transitions on a scripted sequence of observations: `AfterTime`
/// waits for its time, `Touched` for every listed tip (in any order, across
/// updates), phases never go back, and the stop signal of the last phase
/// commands zero speed once the COM is slow — and not before.
#[test]
fn phases_follow_scripted_time_touches_and_the_stop_signal() {
    let model = cat7::Model;
    let info = model.info();
    let rear = info.point_index("rear_tip").unwrap();
    let front = info.point_index("front_tip").unwrap();
    let hold_waist = |name: &str, start: PhaseStart, stop: Option<f64>| PhaseSpec {
        name: name.into(),
        start,
        goals: vec![goal("waist", joint("qw"), 0.5, Law::timed(Some(0.05)))],
        hold: vec![],
        hold_posture: false,
        stop_below_com_speed: stop,
    };
    let phases = [
        hold_waist("flight", PhaseStart::Immediately, None),
        hold_waist("after", PhaseStart::AfterTime(0.03), None),
        hold_waist(
            "both",
            PhaseStart::Touched(vec!["rear_tip".into(), "front_tip".into()]),
            Some(0.1),
        ),
    ];
    let mut controller = SemiFlatController::new(
        model,
        &phases,
        PlannedGround::Rigid { level: 0.0 },
        config(),
    )
    .unwrap();
    let records = controller.records();
    let mut q = [0.0; 8];
    q[1] = 0.3;
    let moving = [0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let still = [0.0; 8];
    let open = [contact(rear, "open"), contact(front, "open")];
    let rear_down = [contact(rear, "pivot"), contact(front, "open")];
    let front_down = [contact(rear, "open"), contact(front, "pivot")];
    // (t, q̇, contacts, expected phase, expected stop)
    type Step<'a> = (f64, &'a [f64], &'a [ContactState], &'a str, bool);
    let script: [Step; 7] = [
        (0.00, &moving, &open, "flight", false),
        (0.02, &moving, &rear_down, "flight", false), // a touch, but "after" waits for 0.03
        (0.03, &moving, &open, "after", false),
        (0.04, &moving, &open, "after", false),
        (0.05, &moving, &front_down, "both", false), // rear touched earlier, front now
        (0.06, &moving, &open, "both", false),       // never goes back
        (0.07, &still, &open, "both", true),         // COM at rest: stop signal
    ];
    for (t, qd, contacts, phase, stopped) in script {
        let c = controller
            .command(&observation(t, &q, qd, contacts))
            .unwrap();
        assert_eq!(controller.phase(), Some(phase), "t = {t}");
        assert_eq!(
            c.velocity.iter().all(|v| *v == 0.0),
            stopped,
            "t = {t}: {c:?}"
        );
    }
    let records = records.lock().unwrap();
    let phases: Vec<&str> = records.iter().map(|r| r.phase.as_str()).collect();
    assert_eq!(
        phases,
        ["flight", "flight", "after", "after", "both", "both", "both"]
    );
    assert_eq!(
        records.iter().map(|r| r.stopped).collect::<Vec<_>>(),
        [false, false, false, false, false, false, true]
    );
}

/// `Calm` starts wait their own time: two in a row start one `time` apart
/// (not both at once), a fast COM restarts the wait, and a
/// `hold_posture` phase sends zero speed and no feed-forward at the angles
/// it started with, recorded as `posture_held`, not as the stop signal.
#[test]
fn calm_starts_wait_their_own_time_and_a_held_posture_is_recorded() {
    let model = cat7::Model;
    let info = model.info();
    let rear = info.point_index("rear_tip").unwrap();
    let front = info.point_index("front_tip").unwrap();
    let phase = |name: &str, start: PhaseStart, hold_posture: bool| PhaseSpec {
        name: name.into(),
        start,
        goals: vec![goal("waist", joint("qw"), 0.5, Law::timed(Some(0.05)))],
        hold: vec![],
        hold_posture,
        stop_below_com_speed: None,
    };
    let calm = || PhaseStart::Calm {
        speed: 0.5,
        time: 0.03,
    };
    let phases = [
        phase("bounce", PhaseStart::Immediately, true),
        phase("first", calm(), false),
        phase("second", calm(), false),
    ];
    let mut controller = SemiFlatController::new(
        model,
        &phases,
        PlannedGround::Rigid { level: 0.0 },
        config(),
    )
    .unwrap();
    let records = controller.records();
    let mut q = [0.0; 8];
    q[1] = 0.3;
    q[3] = 0.2;
    let fast = [0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let slow = [0.0, -0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let open = [contact(rear, "open"), contact(front, "open")];
    // (t, q̇, expected phase)
    let script: [(f64, &[f64], &str); 9] = [
        (0.00, &fast, "bounce"),
        (0.01, &slow, "bounce"), // calm from here
        (0.02, &fast, "bounce"), // not any more
        (0.03, &slow, "bounce"), // calm again from 0.03
        (0.05, &slow, "bounce"),
        (0.06, &slow, "first"), // 0.03 s calm
        (0.07, &slow, "first"), // the second's wait starts here
        (0.09, &slow, "first"),
        (0.10, &slow, "second"),
    ];
    for (t, qd, expected) in script {
        let c = controller.command(&observation(t, &q, qd, &open)).unwrap();
        assert_eq!(controller.phase(), Some(expected), "t = {t}");
        if expected == "bounce" {
            assert!(
                c.velocity.iter().chain(&c.feedforward).all(|v| *v == 0.0),
                "{c:?}"
            );
            let reference = c.reference.as_ref().expect("a reference");
            assert_eq!(reference[0], 0.2, "the waist's angle at the phase start");
        }
    }
    let records = records.lock().unwrap();
    assert!(records.iter().all(|r| !r.stopped));
    assert_eq!(
        records.iter().map(|r| r.posture_held).collect::<Vec<_>>(),
        [true, true, true, true, true, false, false, false, false]
    );
}

/// The semi-flat controller in closed loop on cat7's double rigid contact
/// (`scenarios/stand_rigid_semiflat.ron`): a goal set that holds the stance
/// is met at every update to 1e-9, with no clamp, for a whole second; the
/// cat stays on both pairs and at rest.
#[test]
fn a_feasible_stance_is_held_with_every_goal_met() {
    use catland::scenario::Scenario;
    use std::path::Path;
    let mut s = Scenario::load(Path::new("scenarios/stand_rigid_semiflat.ron"))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut rec = Recorder::default();
    let (_, error) = s.run(&mut rec);
    assert!(error.is_none(), "{error:?}");
    let records = s.records.as_ref().unwrap().lock().unwrap();
    assert!(records.len() >= 100, "{} updates", records.len());
    for r in records.iter() {
        assert_eq!(r.active.len(), 5, "t = {}: {:?}", r.t, r.goals);
        assert!(r.clamped.is_empty() && r.dropped.is_empty(), "t = {}", r.t);
        for g in &r.goals {
            assert!(
                g.residual.abs() < 1e-9,
                "t = {}: {} {}",
                r.t,
                g.name,
                g.residual
            );
        }
    }
    let last = rec.samples.last().unwrap();
    // Both feet (the tail is a contact tip too, in the air).
    assert!(
        last.contact_mode[..2].iter().all(|m| *m == "pivot"),
        "{:?}",
        last.contact_mode
    );
    let speed = last.com_velocity[0].hypot(last.com_velocity[1]);
    assert!(speed < 1e-3, "COM speed {speed}");
}

/// `predict_touchdown` (ours): a rear foot 2 mm above the ground that the
/// predicted state at t + h (falling g h²/2 ≈ 0.5 mm) brings within the
/// given height is planned as a pivot, so a goal for "both feet down"
/// applies; without it, or with a smaller height, the goal waits.
#[test]
fn a_foot_about_to_touch_is_planned_as_down() {
    use catland_runtime::control::goals::When;
    let model = cat7::Model;
    let info = model.info();
    let (rear, front) = (
        info.point_index("rear_tip").unwrap(),
        info.point_index("front_tip").unwrap(),
    );
    let mut q = SVector::<f64, 8>::zeros();
    let lowest = model.point_position(rear, &q).y;
    q[1] = 0.002 - lowest;
    assert!((model.point_position(rear, &q).y - 0.002).abs() < 1e-12);
    let qd = SVector::<f64, 8>::zeros();
    let spec = GoalSpec {
        when: When::Contacts {
            closed: vec!["rear_tip".into(), "front_tip".into()],
            open: Vec::new(),
        },
        ..goal(
            "COM y still",
            Quantity::Com { axis: Axis::Y },
            0.0,
            Law::rate(None),
        )
    };
    let contacts = [
        ContactState {
            point: rear,
            mode: "open",
            force: [0.0; 2],
            anchor: None,
        },
        ContactState {
            point: front,
            mode: "pivot",
            force: [0.0, 28.0],
            anchor: Some([model.point_position(front, &q).x, 0.0]),
        },
    ];
    let status = |predict_touchdown| {
        let config = SemiFlatConfig {
            predict_touchdown,
            ..config()
        };
        let mut c = SemiFlatController::single(
            model,
            std::slice::from_ref(&spec),
            PlannedGround::Rigid { level: 0.0 },
            config,
        )
        .unwrap();
        let solution = c
            .update(&observation(0.0, q.as_slice(), qd.as_slice(), &contacts))
            .unwrap();
        solution.record.goals[0].status
    };
    assert_eq!(status(None), GoalStatus::NotApplicable);
    assert_eq!(status(Some(0.001)), GoalStatus::NotApplicable);
    assert_ne!(status(Some(0.005)), GoalStatus::NotApplicable);
}

/// Once the stop signal fires, its update's command is sent again without
/// a solve (`stop_held`, the record the held solve's) while the same phase
/// is in force, the COM stays slower than the limit, the contacts stay as
/// they were and q within `stop_hold` of where it was solved; beyond any
/// of them the update solves again, and with `stop_hold: None` every
/// update solves.
#[test]
fn a_stopped_command_is_held_until_the_state_moves() {
    let model = cat7::Model;
    let info = model.info();
    let rear = info.point_index("rear_tip").unwrap();
    let front = info.point_index("front_tip").unwrap();
    let phase = |name: &str, start: PhaseStart| PhaseSpec {
        name: name.into(),
        start,
        goals: vec![goal("waist", joint("qw"), 0.1, Law::timed(Some(0.05)))],
        hold: vec![],
        hold_posture: false,
        stop_below_com_speed: Some(0.02),
    };
    let phases = [
        phase("stand", PhaseStart::Immediately),
        phase("again", PhaseStart::AfterTime(0.075)),
    ];
    let mut q = [0.0; 8];
    q[1] = 0.3;
    q[3] = 0.2;
    let rest = [0.0; 8];
    let fast = [0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let open = [contact(rear, "open"), contact(front, "open")];
    let pivot = [contact(rear, "pivot"), contact(front, "open")];
    let moved = |k: usize, by: f64| {
        let mut m = q;
        m[k] += by;
        m
    };
    // (t, q, q̇, contacts, expected: held without a solve)
    type Step<'a> = (f64, [f64; 8], &'a [f64], &'a [ContactState], bool);
    let script: [Step; 10] = [
        (0.00, q, &rest, &open, false), // the stop signal: solved
        (0.01, q, &rest, &open, true),
        (0.02, moved(3, 5e-5), &rest, &open, true), // within 1e-4 rad
        (0.03, moved(3, 2e-4), &rest, &open, false), // beyond: solved again
        (0.04, moved(3, 2e-4), &rest, &open, true), // held from there
        (0.05, moved(3, 2e-4), &fast, &open, false), // the COM is fast
        (0.06, moved(3, 2e-4), &rest, &open, false), // stopped again: solved
        (0.07, moved(3, 2e-4), &rest, &pivot, false), // a contact closed
        (0.08, moved(3, 2e-4), &rest, &pivot, false), // the next phase
        (0.09, moved(3, 2e-4), &rest, &pivot, true),
    ];
    for stop_hold in [Some(1e-4), None] {
        let mut controller = SemiFlatController::new(
            model,
            &phases,
            PlannedGround::Rigid { level: 0.0 },
            SemiFlatConfig {
                stop_hold,
                ..config()
            },
        )
        .unwrap();
        let records = controller.records();
        let mut sent = Vec::new();
        for (t, q, qd, contacts, _) in &script {
            sent.push(
                controller
                    .command(&observation(*t, q, qd, contacts))
                    .unwrap(),
            );
        }
        let records = records.lock().unwrap();
        for (i, (t, _, qd, _, held)) in script.iter().enumerate() {
            let r = &records[i];
            let held = *held && stop_hold.is_some();
            assert_eq!(r.stop_held, held, "t = {t}, {stop_hold:?}");
            assert_eq!(r.stopped, *qd != fast.as_slice(), "t = {t}");
            assert_eq!(r.phase, if *t < 0.075 { "stand" } else { "again" });
            assert_eq!(r.solves == 0 && r.solve_time == 0.0, held, "t = {t}");
            assert!(!r.goals.is_empty(), "t = {t}");
            if held {
                // The command and the record of the update it holds.
                assert_eq!(sent[i], sent[i - 1], "t = {t}");
                assert!(sent[i].velocity.iter().all(|v| *v == 0.0));
                let before = &records[i - 1];
                assert_eq!(
                    (&r.goals, &r.qdd, &r.tau),
                    (&before.goals, &before.qdd, &before.tau)
                );
            }
        }
    }
}
