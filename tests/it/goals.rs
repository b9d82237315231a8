//! Goals of the semi-flat input generation (runtime/src/goals.rs, paper
//! Eq. 6 and 11): the approach laws against their closed-form
//! trajectories, the goal rows against numerical second derivatives, force
//! goals by contact state, and resolution errors.

use catland::models::{cat7, pendulum2};
use catland_runtime::Model;
use catland_runtime::contact::{DeformableGround, Surface};
use catland_runtime::control::goals::{
    Axis, GoalContext, GoalError, GoalRow, GoalSpec, Law, LawUsed, Quantity, Resolved, TipContact,
    force_rate_row, kinematics, resolve_all,
};
use nalgebra::{SVector, Vector2};

const H: f64 = 0.01;

/// Integrates the double integrator g̈ = a_d exactly between updates every
/// `dt` (the law re-evaluated at each update) for `steps` updates.
fn integrate(law: &Law, mut g: f64, mut u: f64, target: f64, dt: f64, steps: usize) -> (f64, f64) {
    for _ in 0..steps {
        let (a, _) = law.acceleration(g, u, target, H);
        g += u * dt + 0.5 * a * dt * dt;
        u += a * dt;
    }
    (g, u)
}

#[test]
fn smooth_law_arrives_with_zero_rate_at_the_closed_form_time() {
    // g = 0 moving at u = 1 toward 1: constant deceleration u²/(2e) = 0.5,
    // arrival at t = 2e/u = 2 s with zero rate.
    let law = Law::smooth();
    let (a, used) = law.acceleration(0.0, 1.0, 1.0, H);
    assert_eq!(used, LawUsed::Smooth);
    assert!((a + 0.5).abs() < 1e-15);
    // The law is invariant along its own trajectory: the same a at each update.
    let (mut g, mut u) = (0.0, 1.0);
    for k in 0..199 {
        let (ak, used) = law.acceleration(g, u, 1.0, H);
        assert_eq!(used, LawUsed::Smooth, "update {k}");
        assert!((ak + 0.5).abs() < 1e-9, "update {k}: a = {ak}");
        g += u * H + 0.5 * ak * H * H;
        u += ak * H;
    }
    let (g, u) = integrate(&law, g, u, 1.0, H, 1);
    assert!((g - 1.0).abs() < 1e-9, "g(2) = {g}");
    assert!(u.abs() < 1e-9, "u(2) = {u}");
    // Halfway in time it has covered 3/4 of the way.
    let (g, u) = integrate(&law, 0.0, 1.0, 1.0, H, 100);
    assert!((g - 0.75).abs() < 1e-9 && (u - 0.5).abs() < 1e-9);
}

#[test]
fn smooth_law_falls_back_to_timed_when_moving_away_or_too_close() {
    let law = Law::Smooth {
        fallback_ts: Some(0.2),
        close: 1e-3,
    };
    let timed = Law::timed(Some(0.2));
    // Moving away from the target.
    let (a, used) = law.acceleration(0.0, -1.0, 1.0, H);
    assert_eq!(used, LawUsed::Timed);
    assert_eq!(a, timed.acceleration(0.0, -1.0, 1.0, H).0);
    // At rest.
    assert_eq!(law.acceleration(0.0, 0.0, 1.0, H).1, LawUsed::Timed);
    // Too close.
    let (a, used) = law.acceleration(0.9995, 0.3, 1.0, H);
    assert_eq!(used, LawUsed::Timed);
    assert!((a - 2.0 * (0.0005 - 0.3 * 0.2) / 0.04).abs() < 1e-12);
    // Default fallback time is h.
    let (a, _) = Law::smooth().acceleration(0.0, 0.0, 0.1, H);
    assert!((a - 2.0 * 0.1 / (H * H)).abs() < 1e-9);
}

#[test]
fn timed_law_arrives_in_ts() {
    // Evaluated once and held over ts, the constant acceleration lands on g_d.
    for (g0, u0, target, ts) in [
        (0.0, 0.7, 0.3, 0.25),
        (1.0, -2.0, -0.5, 0.04),
        (0.2, 0.0, 0.2, 1.0),
    ] {
        let law = Law::timed(Some(ts));
        let (a, used) = law.acceleration(g0, u0, target, H);
        assert_eq!(used, LawUsed::Timed);
        let g = g0 + u0 * ts + 0.5 * a * ts * ts;
        assert!((g - target).abs() < 1e-12, "g(ts) = {g}, target {target}");
    }
    // ts = h ("as fast as possible"): re-evaluated each update, it is on
    // the target after one update.
    let (g, _) = integrate(&Law::timed(None), 0.0, 3.0, 0.05, H, 1);
    assert!((g - 0.05).abs() < 1e-12);
}

#[test]
fn rate_law_reaches_the_rate_in_ts() {
    let law = Law::rate(Some(0.1));
    let (a, used) = law.acceleration(5.0, 2.0, -1.0, H);
    assert_eq!(used, LawUsed::Rate);
    assert!((2.0 + a * 0.1 - -1.0).abs() < 1e-12);
    // Re-evaluated every h with ts = h: at the rate after one update, and it stays.
    let (_, u) = integrate(&Law::rate(None), 0.0, 2.0, -1.0, H, 1);
    assert!((u + 1.0).abs() < 1e-12);
    let (_, u) = integrate(&Law::rate(None), 0.0, 2.0, -1.0, H, 7);
    assert!((u + 1.0).abs() < 1e-12);
    // With ts = 10 h re-evaluated every h: exponential, 1 − 0.9^k of the way.
    let (_, u) = integrate(&Law::rate(Some(10.0 * H)), 0.0, 0.0, 1.0, H, 10);
    assert!((u - (1.0 - 0.9f64.powi(10))).abs() < 1e-12);
}

fn spec(quantity: Quantity) -> GoalSpec {
    GoalSpec {
        name: None,
        quantity,
        target: 0.0,
        law: Law::smooth(),
        when: Default::default(),
        relative: false,
    }
}

fn cat7_state() -> (SVector<f64, 8>, SVector<f64, 8>, SVector<f64, 8>) {
    let q = SVector::from([0.1, 0.3, 0.4, 0.8, -0.3, 0.5, 0.2, -0.6]);
    let qd = SVector::from([0.3, -1.2, 0.7, -2.0, 1.5, 0.8, -1.1, 2.3]);
    let qdd = SVector::from([1.0, -3.0, 2.0, 5.0, -4.0, 3.0, 6.0, -2.0]);
    (q, qd, qdd)
}

/// g along q(t) = q + q̇ t + q̈ t²/2, second derivative at t = 0 by a central
/// difference, against T_d q̈ + J̇_d q̇ from the generated functions.
#[test]
fn kinematic_rows_match_the_second_derivative_of_g() {
    let model = cat7::Model;
    let info = model.info();
    let quantities = [
        Quantity::Point {
            point: "front_tip".into(),
            axis: Axis::Y,
        },
        Quantity::Point {
            point: "rear_tip".into(),
            axis: Axis::X,
        },
        Quantity::BodyAngle {
            body: "front_thigh".into(),
        },
        Quantity::BodyAngle {
            body: "back_shank".into(),
        },
        Quantity::Com { axis: Axis::X },
        Quantity::Com { axis: Axis::Y },
        Quantity::ComXRelative {
            a: "rear_tip".into(),
            weight_a: 0.8,
            b: "front_tip".into(),
            weight_b: 0.2,
        },
        Quantity::Joint {
            joint: "qbt".into(),
        },
    ];
    let (q, qd, qdd) = cat7_state();
    for quantity in quantities {
        let goal = spec(quantity.clone()).resolve(info).unwrap();
        let k = kinematics(&model, &goal.quantity, &q, &qd).unwrap();
        let g = |t: f64| {
            let qt = q + qd * t + qdd * (0.5 * t * t);
            kinematics(&model, &goal.quantity, &qt, &qd).unwrap().value
        };
        let dt = 1e-4;
        let numeric = (g(dt) - 2.0 * g(0.0) + g(-dt)) / (dt * dt);
        let analytic = (k.jacobian * qdd)[0] + k.convective;
        assert!(
            (numeric - analytic).abs() < 1e-5 * (1.0 + analytic.abs()),
            "{quantity:?}: numeric {numeric}, rows {analytic}"
        );
        let rate = (g(dt) - g(-dt)) / (2.0 * dt);
        assert!(
            (rate - k.rate).abs() < 1e-6 * (1.0 + rate.abs()),
            "{quantity:?}"
        );
    }
}

#[test]
fn a_goal_row_is_t_d_qdd_equals_a_d_minus_convective() {
    let model = pendulum2::Model;
    let info = model.info();
    let goal = GoalSpec {
        name: Some("tip height".into()),
        quantity: Quantity::Point {
            point: "tip".into(),
            axis: Axis::Y,
        },
        target: -0.4,
        law: Law::timed(Some(0.1)),
        when: Default::default(),
        relative: false,
    }
    .resolve(info)
    .unwrap();
    let (q, qd) = (SVector::from([0.3, 0.5]), SVector::from([1.0, -0.4]));
    let ctx = GoalContext {
        h: H,
        level: 0.0,
        ground: None,
        contacts: &[],
    };
    let GoalRow::Acceleration {
        jacobian,
        rhs,
        value,
        rate,
        law,
        ..
    } = goal.row(&model, &q, &qd, &ctx).unwrap()
    else {
        panic!("a kinematic row")
    };
    let p = info.point_index("tip").unwrap();
    assert_eq!(law, LawUsed::Timed);
    assert_eq!(value, model.point_position(p, &q).y);
    assert_eq!(jacobian, model.point_jacobian(p, &q).row(1).into_owned());
    assert!((rate - (model.point_jacobian(p, &q) * qd).y).abs() < 1e-15);
    let a_d = 2.0 * ((-0.4 - value) - rate * 0.1) / 0.01;
    let expected = a_d - model.point_jdot_qd(p, &q, &qd).y;
    assert!((rhs - expected).abs() < 1e-12);
}

fn ground() -> DeformableGround {
    DeformableGround {
        level: 0.0,
        stiffness: 2e3,
        exponent: 1.0,
        damping: 20.0,
        damping_depth: 0.01,
        friction: catland_runtime::contact::Friction::NoSlip,
    }
}

/// Ḟ of the anchored spring-damper (paper Eq. 11) along a trajectory, by
/// a central difference, against the row's `jacobian · q̈ − rhs_offset`.
#[test]
fn deformable_force_rate_row_matches_the_time_derivative_of_f() {
    let model = cat7::Model;
    let info = model.info();
    let p = info.point_index("rear_tip").unwrap();
    let (mut q, qd, qdd) = cat7_state();
    // Put the tip 4 mm deep (inside the damping ramp), anchored 1 cm behind.
    let tip = model.point_position(p, &q);
    q[1] -= tip.y + 0.004;
    let anchor = Vector2::new(model.point_position(p, &q).x - 0.01, 0.0);
    for (ground, exponent) in [
        (ground(), 1.0),
        (
            DeformableGround {
                exponent: 1.5,
                ..ground()
            },
            1.5,
        ),
    ] {
        for axis in [Axis::X, Axis::Y] {
            let row = force_rate_row(&model, &ground, anchor, p, axis, &q, &qd).unwrap();
            let force = |t: f64| {
                let qt = q + qd * t + qdd * (0.5 * t * t);
                let vt = qd + qdd * t;
                let v = model.point_jacobian(p, &qt) * vt;
                ground
                    .anchored_force(anchor, model.point_position(p, &qt), v)
                    .force[axis.index()]
            };
            assert_eq!(row.force, force(0.0));
            let dt = 1e-6;
            let numeric = (force(dt) - force(-dt)) / (2.0 * dt);
            let analytic = (row.jacobian * qdd)[0] - row.rhs_offset;
            assert!(
                (numeric - analytic).abs() < 1e-5 * (1.0 + analytic.abs()),
                "ei {exponent} {axis:?}: numeric {numeric}, row {analytic}"
            );
        }
    }
    // Above the surface the damping vanishes: no row in q̈.
    let mut q_up = q;
    q_up[1] += 0.01;
    assert!(force_rate_row(&model, &ground(), anchor, p, Axis::Y, &q_up, &qd).is_none());
}

#[test]
fn force_goals_by_contact_state() {
    let model = cat7::Model;
    let info = model.info();
    let p = info.point_index("rear_tip").unwrap();
    let force = |axis| {
        GoalSpec {
            name: None,
            quantity: Quantity::ContactForce {
                point: "rear_tip".into(),
                axis,
                body_weights: true,
            },
            target: 2.0,
            law: Law::timed(None),
            when: Default::default(),
            relative: false,
        }
        .resolve(info)
        .unwrap()
    };
    let normal = force(Axis::Y);
    assert!((normal.target - 2.0 * info.weight()).abs() < 1e-12);
    assert!((info.weight() - 2.865 * 9.81).abs() < 1e-9);
    let (mut q, qd, _) = cat7_state();
    let tip = model.point_position(p, &q);
    q[1] -= tip.y + 0.004;
    let g = ground();
    let at = |contacts: &[(usize, TipContact)], ground| {
        let ctx = GoalContext {
            h: H,
            level: 0.0,
            ground,
            contacts,
        };
        normal.row(&model, &q, &qd, &ctx)
    };
    // Rigid pivot: λ_y = F_d.
    match at(&[(p, TipContact::Pivot)], None).unwrap() {
        GoalRow::Force { point, axis, rhs } => {
            assert_eq!((point, axis), (p, Axis::Y));
            assert_eq!(rhs, normal.target);
        }
        other => panic!("{other:?}"),
    }
    // Sliding: the normal force is a multiplier, the tangential one has no row.
    assert!(matches!(
        at(&[(p, TipContact::Slide)], None).unwrap(),
        GoalRow::Force { .. }
    ));
    let tangential = force(Axis::X);
    let ctx = GoalContext {
        h: H,
        level: 0.0,
        ground: None,
        contacts: &[(p, TipContact::Slide)],
    };
    assert!(matches!(
        tangential.row(&model, &q, &qd, &ctx).unwrap(),
        GoalRow::NotApplicable { .. }
    ));
    // Open: reach the surface, smooth.
    match at(&[(p, TipContact::Open)], None).unwrap() {
        GoalRow::Acceleration {
            reaching_surface,
            value,
            ..
        } => {
            assert!(reaching_surface);
            assert!((value - model.point_position(p, &q).y).abs() < 1e-15);
        }
        other => panic!("{other:?}"),
    }
    // Anchored and loaded below the surface: the Ḟ row with Ḟ_d = (F_d − F)/h.
    let anchor = Vector2::new(model.point_position(p, &q).x, 0.0);
    let anchored = [(
        p,
        TipContact::Anchored {
            anchor,
            loaded: true,
        },
    )];
    match at(&anchored, Some(&g)).unwrap() {
        GoalRow::Acceleration {
            jacobian,
            rhs,
            value,
            rate,
            law,
            reaching_surface,
        } => {
            assert_eq!(law, LawUsed::ForceRate);
            assert!(!reaching_surface);
            let row = force_rate_row(&model, &g, anchor, p, Axis::Y, &q, &qd).unwrap();
            assert_eq!(value, row.force);
            assert!((rate - (normal.target - row.force) / H).abs() < 1e-9);
            assert_eq!(jacobian, row.jacobian);
            assert!((rhs - (rate + row.rhs_offset)).abs() < 1e-9);
        }
        other => panic!("{other:?}"),
    }
    // Anchored but no ground parameters: a clear error, not a panic.
    let e = at(&anchored, None).unwrap_err();
    assert!(matches!(e, GoalError::NoGround { .. }), "{e}");
    assert!(e.to_string().contains("rear_tip"));
    // Anchored but unloaded: reach the surface.
    let unloaded = [(
        p,
        TipContact::Anchored {
            anchor,
            loaded: false,
        },
    )];
    assert!(matches!(
        at(&unloaded, Some(&g)).unwrap(),
        GoalRow::Acceleration {
            reaching_surface: true,
            ..
        }
    ));
}

#[test]
fn unknown_names_and_bad_numbers_are_errors() {
    let info = cat7::Model.info();
    let cases: [(Quantity, &str); 4] = [
        (
            Quantity::Point {
                point: "paw".into(),
                axis: Axis::Y,
            },
            "unknown point `paw`",
        ),
        (
            Quantity::Joint {
                joint: "elbow".into(),
            },
            "unknown joint `elbow`",
        ),
        (
            Quantity::BodyAngle {
                body: "thigh".into(),
            },
            "unknown body `thigh`",
        ),
        (
            Quantity::ComXRelative {
                a: "rear_tip".into(),
                weight_a: 0.8,
                b: "front_paw".into(),
                weight_b: 0.2,
            },
            "unknown point `front_paw`",
        ),
    ];
    for (quantity, message) in cases {
        let e = spec(quantity).resolve(info).unwrap_err().to_string();
        assert!(e.contains(message), "{e}");
        assert!(e.contains("the model has"), "{e}");
    }
    let bad_ts = GoalSpec {
        law: Law::timed(Some(0.0)),
        ..spec(Quantity::Com { axis: Axis::Y })
    };
    assert!(
        bad_ts
            .resolve(info)
            .unwrap_err()
            .to_string()
            .contains("ts = 0")
    );
    let bad_target = GoalSpec {
        target: f64::NAN,
        ..spec(Quantity::Com { axis: Axis::Y })
    };
    assert!(matches!(
        bad_target.resolve(info),
        Err(GoalError::BadNumber { .. })
    ));
    // The whole list stops at the first bad goal.
    let list = [
        spec(Quantity::Com { axis: Axis::Y }),
        spec(Quantity::Joint { joint: "qx".into() }),
    ];
    assert!(resolve_all(&list, info).is_err());
}

#[test]
fn goal_specs_deserialize_from_ron() {
    let text = r#"[
        (name: Some("free thigh vertical"), quantity: BodyAngle(body: "front_thigh"), target: 0.0, law: Timed()),
        (quantity: ContactForce(point: "rear_tip", axis: Y, body_weights: true), target: 2.0, law: Timed(ts: Some(0.02))),
        (quantity: Point(point: "front_tip", axis: Y), target: 0.0, law: Smooth()),
        (quantity: ComXRelative(a: "rear_tip", weight_a: 0.8, b: "front_tip", weight_b: 0.2), target: 0.0, law: Smooth(fallback_ts: Some(0.05), close: 1e-4)),
        (quantity: Point(point: "front_tip", axis: X), target: 0.0, law: Rate()),
    ]"#;
    let specs: Vec<GoalSpec> = ron::from_str(text).unwrap();
    let goals = resolve_all(&specs, cat7::Model.info()).unwrap();
    assert_eq!(goals[0].name, "free thigh vertical");
    assert_eq!(goals[1].name, "rear_tip_force_y");
    assert_eq!(goals[2].law, Law::smooth());
    assert!(
        matches!(goals[3].quantity, Resolved::ComXRelative { weight_b, .. } if weight_b == 0.2)
    );
    assert_eq!(goals[4].law, Law::rate(None));
    // Unknown fields are refused.
    let bad = r#"(quantity: Com(axis: Y), target: 0.0, law: Smooth(), weight: 2.0)"#;
    assert!(ron::from_str::<GoalSpec>(bad).is_err());
    let bad = r#"(quantity: Com(axis: Y, offset: 1.0), target: 0.0, law: Smooth())"#;
    assert!(ron::from_str::<GoalSpec>(bad).is_err());
}

/// `when` (ours): a goal for the air has no row while a tip touches, one
/// for the ground none while nothing does; `relative` targets add the value
/// the quantity has when the phase starts.
#[test]
fn goals_apply_on_the_ground_or_in_the_air_and_anchor_relative_targets() {
    use catland_runtime::control::goals::{Applies, TipContact, When};
    let model = pendulum2::Model;
    let info = model.info();
    let tip = info.point_index("tip").unwrap();
    let spec = |when, relative| GoalSpec {
        name: None,
        quantity: Quantity::Joint { joint: "q1".into() },
        target: 0.1,
        law: Law::timed(Some(0.1)),
        when,
        relative,
    };
    let (q, qd) = (SVector::from([0.3, 0.5]), SVector::from([1.0, -0.4]));
    let touching = [(tip, TipContact::Pivot)];
    let ctx = |contacts| GoalContext {
        h: H,
        level: 0.0,
        ground: None,
        contacts,
    };
    let applies = |when, contacts| {
        !matches!(
            spec(when, false)
                .resolve(info)
                .unwrap()
                .row(&model, &q, &qd, &ctx(contacts))
                .unwrap(),
            GoalRow::NotApplicable { .. }
        )
    };
    assert!(applies(When::Always, &[]) && applies(When::Always, &touching));
    assert!(applies(When::InAir, &[]) && !applies(When::InAir, &touching));
    assert!(!applies(When::OnGround, &[]) && applies(When::OnGround, &touching));
    // `Contacts`: every `closed` tip down and every `open` one up.
    let named = |closed: &[&str]| When::Contacts {
        closed: closed.iter().map(|s| s.to_string()).collect(),
        open: Vec::new(),
    };
    assert!(applies(named(&["tip"]), &touching) && !applies(named(&["tip"]), &[]));
    let contacts = |closed: Vec<usize>, open: Vec<usize>| Applies::Contacts { closed, open };
    let (a, b) = (3, 7);
    let both = [(a, TipContact::Pivot), (b, TipContact::Slide)];
    let a_only = [(a, TipContact::Slide), (b, TipContact::Open)];
    assert!(contacts(vec![a, b], vec![]).holds(&both));
    assert!(!contacts(vec![a, b], vec![]).holds(&a_only));
    assert!(contacts(vec![a], vec![b]).holds(&a_only));
    assert!(!contacts(vec![a], vec![b]).holds(&both));
    assert!(!contacts(vec![a], vec![]).holds(&[]));
    let mut goal = spec(When::Always, true).resolve(info).unwrap();
    goal.anchor(&model, &q, &qd);
    assert!((goal.target - (0.3 + 0.1)).abs() < 1e-15, "{}", goal.target);
    goal.anchor(&model, &q, &qd);
    assert!((goal.target - 0.4).abs() < 1e-15, "anchored once");
    // Forces cannot be relative.
    let force = GoalSpec {
        quantity: Quantity::ContactForce {
            point: "tip".into(),
            axis: Axis::Y,
            body_weights: false,
        },
        ..spec(When::Always, true)
    };
    assert!(force.resolve(info).is_err());
}
