//! The hybrid simulator on whole runs: located events, energy balance,
//! drift, convergence order, stops, Zeno and chatter limits.

use std::path::Path;

use catland::scenario::Scenario;
use catland_runtime::sim::record::{Recorder, Summary};
use catland_runtime::sim::simulate::SimError;

fn scenario(text: &str) -> Scenario {
    Scenario::parse(text, "test.ron", "test", Path::new(".")).unwrap_or_else(|e| panic!("{e}"))
}

fn run(s: &mut Scenario) -> (Summary, Option<SimError>, Recorder) {
    let mut rec = Recorder::default();
    let (summary, error) = s.run(&mut rec);
    (summary, error, rec)
}

fn shipped(name: &str) -> Scenario {
    Scenario::load(Path::new(&format!("scenarios/{name}.ron"))).unwrap_or_else(|e| panic!("{e}"))
}

const POSTURE: &str =
    r#"{"qw": Deg(0.0), "qft": Deg(20.0), "qfs": Deg(-10.0), "qbt": Deg(-10.0), "qbs": Deg(10.0)}"#;

#[test]
fn touchdown_of_a_free_fall_is_located_to_a_microsecond() {
    // Zero joint speeds, zero rotation, servos at their reference: the cat
    // falls as one rigid body, so the lowest tip lands at √(2h/g). RK4 at
    // three steps, and the default method (its largest step given).
    for (clearance, method, step) in [
        (0.1, "Rk4", 5e-5),
        (0.37, "Rk4", 1e-4),
        (0.05, "Rk4", 3e-5),
        (0.1, "Ark436", 1e-2),
        (0.37, "Ark436", 1e-2),
    ] {
        let mut s = scenario(&format!(
            "Scenario(model: \"cat7\", initial: Drop(clearance: {clearance}, posture: {POSTURE}),
             ground: Rigid(restitution: 0.05, bounce_threshold: 0.05), controller: Hold,
             duration: {}, integrator: (method: {method}, step: {step}))",
            (2.0 * clearance / 9.81_f64).sqrt() + 0.01
        ));
        let (_, error, rec) = run(&mut s);
        assert!(error.is_none(), "{error:?}");
        let first = rec
            .events
            .iter()
            .find(|e| e.kind == "touchdown")
            .expect("lands");
        let exact = (2.0 * clearance / 9.81_f64).sqrt();
        assert!(
            (first.t - exact).abs() < 1e-6,
            "touchdown at {} s, closed form {exact} s",
            first.t
        );
        let v = first.values["normal_speed"];
        assert!((v - 9.81 * exact).abs() < 1e-6, "arrival speed {v}");
    }
}

#[test]
fn passive_drops_balance_energy_and_rigid_contacts_do_not_drift() {
    for name in ["drop_rigid", "drop_deformable"] {
        let mut s = shipped(name);
        let (summary, error, rec) = run(&mut s);
        assert!(error.is_none(), "{name}: {error:?}");
        assert!((summary.duration - 1.0).abs() < 1e-9);
        // The default (ark436 at 1e-7): the step study in the README puts
        // the residual of these runs below 5e-10 relative; 1e-6 is the
        // run's own tolerance.
        let relative = summary.energy_balance_residual.abs() / summary.energy_start;
        assert!(relative < 1e-6, "{name}: balance residual {relative:e}");
        let d = summary.dissipated;
        assert!(
            d.impacts >= 0.0 && d.dampers >= 0.0 && d.speed_limits >= -1e-12,
            "{d:?}"
        );
        assert!(summary.energy_end < summary.energy_start);
        // Every sample closes the same balance, not only the last.
        for sample in rec.samples.iter().step_by(50) {
            let e = sample.kinetic_energy + sample.potential_energy + sample.elastic_energy;
            let w = sample.work;
            let balance = summary.energy_start
                + w.servo
                + w.damper
                + w.speed_limit
                + w.constraint
                + w.friction
                - sample.impact_loss
                - sample.released_elastic
                - e;
            assert!(
                balance.abs() < 1e-6 * summary.energy_start,
                "{name} at {}: {balance}",
                sample.t
            );
        }
        if name == "drop_rigid" {
            assert!(summary.events["impact"] > 0);
            for i in rec.events.iter().filter_map(|e| e.impact.as_ref()) {
                assert!(
                    i.rotational_residual < 1e-9,
                    "residual {}",
                    i.rotational_residual
                );
                assert!(!i.joint_impulses.is_empty());
            }
            assert!(summary.max_drift < 1e-6, "drift {}", summary.max_drift);
            assert!(
                summary.max_stop_violation < 1e-6,
                "stop violation {}",
                summary.max_stop_violation
            );
            assert!(
                summary.max_penetration < 1e-6,
                "penetration {}",
                summary.max_penetration
            );
        } else {
            assert!(
                !summary.events.contains_key("impact")
                    || rec.events.iter().all(|e| {
                        e.impact
                            .as_ref()
                            .is_none_or(|i| i.contact_impulses.is_empty())
                    }),
                "no contact impulses on the deformable ground"
            );
            assert!(summary.max_penetration > 1e-3, "the ground deforms");
        }
    }
}

#[test]
fn deformable_ground_at_rest_carries_the_weight() {
    // A block on two feet (cat7's weak servos never come to rest) dropped
    // off-centre with a spin, until it rests on both springs.
    let mut s = scenario(
        "Scenario(model: \"block2\", initial: State(q: [0.0, 0.02, 0.1], qd: [0.3, 0.0, 1.0]),
         ground: Deformable(stiffness: 2e3, exponent: 1.0, damping: 20.0, damping_depth: 0.01),
         controller: Passive, duration: 8.0, output: (interval: 0.01))",
    );
    let (summary, error, rec) = run(&mut s);
    assert!(error.is_none(), "{error:?}");
    let last = rec.samples.last().unwrap();
    let weight = 2.0 * 9.81;
    let normal: f64 = last.contact_force.iter().map(|f| f[1]).sum();
    let speed = last.com_velocity[0].hypot(last.com_velocity[1]);
    assert!(speed < 1e-6, "not at rest: COM speed {speed}");
    assert!(
        (normal - weight).abs() < 1e-6 * weight,
        "normal forces {normal} N, weight {weight} N"
    );
    assert!(
        last.contact_mode.iter().all(|m| *m == "anchored"),
        "{:?}",
        last.contact_mode
    );
    assert!(summary.energy_balance_residual.abs() < 1e-6 * summary.energy_start.abs().max(1.0));
}

#[test]
fn on_the_deformable_ground_friction_only_dissipates() {
    // drop_deformable's tips slip on the springs several times, some
    // while moving toward their anchor: friction must oppose each slide
    // (its work never grows) and a slide must end by sticking or leaving
    // (it once took its direction from the spring's force: the front tip
    // slid 16 ms gaining 1.7 mJ, and never stuck).
    let mut s = shipped("drop_deformable");
    let (summary, error, rec) = run(&mut s);
    assert!(error.is_none(), "{error:?}");
    let slips = rec.events.iter().filter(|e| e.kind == "slip").count();
    assert!(slips >= 3, "the drop slips ({slips})");
    for w in rec.samples.windows(2) {
        assert!(
            w[1].work.friction <= w[0].work.friction + 1e-12,
            "friction work grows at t = {}: {} -> {}",
            w[1].t,
            w[0].work.friction,
            w[1].work.friction
        );
    }
    for (i, e) in rec.events.iter().enumerate() {
        if e.kind != "slip" || e.values["tangential_speed"].abs() < 1e-6 {
            continue;
        }
        let ended = rec.events[i + 1..]
            .iter()
            .find(|n| n.subject == e.subject && ["stick", "leave"].contains(&n.kind));
        let ended =
            ended.unwrap_or_else(|| panic!("the slide of {} at {} never ends", e.subject, e.t));
        if ended.kind == "stick" {
            // Sliding decelerated it to rest: its speed had the sign the
            // friction opposed.
            assert!(ended.t > e.t, "{}", e.subject);
        }
    }
    assert!(summary.energy_balance_residual.abs() < 1e-6 * summary.energy_start);
}

/// A passive cat spinning at 20 rad/s, legs folded along the spine, over
/// a ground at `level`; its rear knee's first low point is 0.27597 m.
fn spinning_over(level: f64) -> Scenario {
    scenario(&format!(
        "Scenario(model: \"cat7\",
         initial: State(q: [0.0, 0.5, 0.0, 0.0, 1.5707963267948966, 0.0, -1.5707963267948966, 0.0],
                        qd: [0.0, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
         ground: Deformable(level: {level}, stiffness: 2e3, exponent: 1.0, damping: 20.0,
                            damping_depth: 0.01),
         contacts: [], controller: Passive, duration: 0.1,
         integrator: (event_tolerance: 1e-12, tolerance: 1e-5), output: (interval: 0.1))"
    ))
}

#[test]
fn a_dip_below_the_ground_within_one_step_is_a_crash() {
    // The knee grazes the ground by 0.1 mm for 2.2 ms, inside one step at
    // this tolerance: both ends of the step above the ground, once no
    // crash (`sim::dip`).
    let (_, error, _) = run(&mut spinning_over(0.27596946777273296));
    match error {
        Some(SimError::Crash { t, point, .. }) => {
            assert_eq!(point, "rear_knee");
            assert!((0.0605..0.0612).contains(&t), "crash at {t}");
        }
        other => panic!("expected the rear knee's crash, got {other:?}"),
    }
    // 0.1 mm lower the knee clears it: no crash is made up.
    let (summary, error, _) = run(&mut spinning_over(0.27596946777273296 - 2e-4));
    assert!(error.is_none(), "{error:?}");
    assert!(!summary.crashed);
}

fn pendulum_swing(step: f64) -> Vec<f64> {
    let mut s = scenario(&format!(
        "Scenario(model: \"pendulum2\", initial: State(q: [1.0, 0.5], qd: [0.0, 2.0]),
         ground: None, controller: Passive, duration: 0.4, motors: (joint_stops: false,
         speed_limit: Off), integrator: (method: Rk4, step: {step}), output: (interval: 0.4))"
    ));
    let (_, error, rec) = run(&mut s);
    assert!(error.is_none(), "{error:?}");
    let last = rec.samples.last().unwrap();
    assert!((last.t - 0.4).abs() < 1e-12);
    last.q.iter().chain(&last.qd).copied().collect()
}

#[test]
fn integrator_converges_with_order_four() {
    let reference = pendulum_swing(1e-4 / 16.0);
    let error = |h: f64| {
        let x = pendulum_swing(h);
        x.iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let (e1, e2, e3) = (error(4e-3), error(2e-3), error(1e-3));
    let (p1, p2) = ((e1 / e2).log2(), (e2 / e3).log2());
    assert!(
        p1 > 3.5 && p2 > 3.8,
        "observed orders {p1:.2}, {p2:.2} (errors {e1:e}, {e2:e}, {e3:e})"
    );
}

#[test]
fn pendulum_hits_its_elbow_stop_plastically_and_stays() {
    let mut s = shipped("pendulum_stop");
    let (summary, error, rec) = run(&mut s);
    assert!(error.is_none(), "{error:?}");
    let stop = rec
        .events
        .iter()
        .find(|e| e.kind == "stop_reached")
        .expect("reaches the stop");
    assert_eq!(stop.subject, "q2");
    let impact = rec
        .events
        .iter()
        .find(|e| e.kind == "impact")
        .unwrap()
        .impact
        .as_ref()
        .unwrap();
    let (joint, rho) = &impact.stop_impulses[0];
    assert_eq!(joint, "q2");
    // The lower stop pushes the joint up: a positive generalized impulse,
    // and after it the joint does not move inward (plastic).
    assert!(*rho > 0.0, "{rho}");
    assert!(impact.qd_plus[1].abs() < 1e-12, "{:?}", impact.qd_plus);
    assert!(impact.kinetic_energy_after < impact.kinetic_energy_before);
    let lower = -5f64.to_radians();
    for sample in &rec.samples {
        assert!(
            sample.q[1] > lower - 1e-6,
            "q2 = {} beyond the stop at t = {}",
            sample.q[1],
            sample.t
        );
    }
    assert!(summary.energy_balance_residual.abs() < 1e-6);
}

#[test]
fn bounces_end_in_a_plastic_impact() {
    // e = 0.6: a rigid body would bounce forever (Zeno); the threshold ends it.
    let mut s = scenario(&format!(
        "Scenario(model: \"cat7\", initial: Drop(clearance: 0.05, posture: {POSTURE}, inclination: Deg(5.0)),
         ground: Rigid(restitution: 0.6, bounce_threshold: 0.1), controller: Hold,
         duration: 0.3)"
    ));
    let (summary, error, rec) = run(&mut s);
    assert!(error.is_none(), "{error:?}");
    let plastic = rec
        .events
        .iter()
        .filter_map(|e| e.impact.as_ref())
        .any(|i| i.restitution.iter().any(|(_, e)| *e == [0.0, 0.0]) && i.bounced.is_empty());
    assert!(plastic, "no plastic impact");
    assert!(summary.events["touchdown"] < 100, "{:?}", summary.events);
}

#[test]
fn chatter_limit_stops_the_run_with_the_reason() {
    let mut s = scenario(&format!(
        "Scenario(model: \"cat7\", initial: Drop(clearance: 0.05, posture: {POSTURE}, inclination: Deg(5.0)),
         ground: Rigid(restitution: 0.6, bounce_threshold: 0.0), controller: Hold,
         duration: 0.6, limits: (chatter_events: 3, chatter_window: 0.05))"
    ));
    let (summary, error, _) = run(&mut s);
    assert!(matches!(error, Some(SimError::Chatter { .. })), "{error:?}");
    assert!(summary.failure.unwrap().contains("chattering"));
    assert!(summary.duration < 0.6);
}

#[test]
fn a_crash_stops_the_run_and_says_which_point() {
    let mut s = scenario(
        "Scenario(model: \"cat7\", initial: Drop(clearance: 0.3, posture: {\"qw\": Deg(20.0),
         \"qft\": Deg(-10.0), \"qfs\": Deg(20.0), \"qbt\": Deg(10.0), \"qbs\": Deg(-20.0)},
         inclination: Deg(-5.0)), ground: Rigid(restitution: 0.05, bounce_threshold: 0.05),
         controller: Hold, duration: 1.0)",
    );
    let (summary, error, rec) = run(&mut s);
    match error {
        Some(SimError::Crash { point, t, speed }) => {
            assert_eq!(point, "nose");
            assert!((summary.duration - t).abs() < 1e-12);
            // Falling onto the nose: the crash speed is the nose's.
            assert!(speed > 0.1, "crash speed {speed}");
            assert_eq!(rec.events.last().unwrap().values["speed"], speed);
        }
        other => panic!("expected a crash, got {other:?}"),
    }
    assert!(summary.crashed);
    assert_eq!(rec.events.last().unwrap().kind, "crash");
}

/// The two runs that chattered before one complementarity problem decided
/// every event (`chattering at t = 0.3036 s` and `at 0.259 s`): the
/// paper's scenario from 2 cm at the arched-cat inclinations, and the
/// shipped Hold drop from 10 cm. Both run to their end or to a crash; every
/// event state satisfies the complementarity conditions.
#[test]
fn the_runs_that_chattered_run_to_their_end_or_crash() {
    let paper = std::fs::read_to_string("scenarios/paper_rigid.ron")
        .unwrap()
        .replace("height: 5.0", "height: 0.02")
        .replace(
            "inclination_range: (Deg(-80.0), Deg(80.0))",
            "inclination_range: (Deg(-80.0), Deg(-10.0))",
        );
    let drop = std::fs::read_to_string("scenarios/drop_rigid.ron")
        .unwrap()
        .replace("clearance: 0.02", "clearance: 0.1");
    assert!(paper.contains("height: 0.02") && drop.contains("clearance: 0.1"));
    for (name, text) in [("paper 2 cm", paper), ("drop 10 cm", drop)] {
        let mut s = Scenario::parse(&text, name, name, Path::new("scenarios"))
            .unwrap_or_else(|e| panic!("{e}"));
        let (summary, error, rec) = run(&mut s);
        match &error {
            None => assert!((summary.duration - s.config.duration).abs() < 1e-9),
            Some(SimError::Crash { .. }) => {}
            Some(e) => panic!("{name}: {e}"),
        }
        assert!(summary.max_complementarity_residual < 1e-9, "{name}");
        let relative = summary.energy_balance_residual.abs() / summary.energy_start.abs();
        assert!(relative < 1e-6, "{name}: balance {relative:e}");
        // No burst of events at one instant.
        let most_at_one_instant = rec
            .events
            .chunk_by(|a, b| a.t == b.t)
            .map(|c| c.len())
            .max()
            .unwrap_or(0);
        assert!(
            most_at_one_instant < 20,
            "{name}: {most_at_one_instant} events at one instant"
        );
    }
}

/// The outcome of a run (SPEC.md §7): settled means COM slower than
/// 0.05 m/s and accelerating less than 0.1 m/s² to the end; landed needs
/// every foot down and the root upright.
#[test]
fn outcomes_are_classified_by_the_papers_settle_criterion() {
    use catland_runtime::sim::outcome::{Outcome, OutcomeSpec, OutcomeTracker};
    let spec = OutcomeSpec {
        feet: vec![0, 1],
        speed: 0.05,
        acceleration: 0.1,
        upright_angle: std::f64::consts::FRAC_PI_2,
    };
    let mut t = OutcomeTracker::default();
    t.touchdown(0.1);
    t.observe(&spec, 0.2, [0.3, 0.0], [0.0, 0.0], &[true, true], 0.0);
    assert_eq!(t.settled(&spec), Outcome::NotSettled);
    t.observe(&spec, 0.5, [0.01, 0.0], [0.0, 0.05], &[true, true], 0.0);
    t.observe(&spec, 0.9, [0.0, 0.0], [0.0, 0.0], &[true, true], 0.1);
    assert_eq!(
        t.settled(&spec),
        Outcome::Landed {
            settled_at: 0.5,
            settle_time: 0.4
        }
    );
    // A foot in the air at the end: tipped over.
    t.observe(&spec, 1.0, [0.0, 0.0], [0.0, 0.0], &[true, false], 0.1);
    assert!(matches!(t.settled(&spec), Outcome::TippedOver { .. }));
    // Upside down.
    t.observe(&spec, 1.1, [0.0, 0.0], [0.0, 0.0], &[true, true], 2.0);
    assert!(matches!(t.settled(&spec), Outcome::TippedOver { .. }));
    // Moving again at the end (the bounce's top: at rest but accelerating).
    t.observe(&spec, 1.2, [0.0, 0.0], [0.0, -9.81], &[false, false], 0.0);
    assert_eq!(t.settled(&spec), Outcome::NotSettled);
}

/// Issue 11: no silently wrong run. `drop_rigid.ron` with `step: 1.0`
/// printed a residual of −7.1 J on 8 J and exited 0; with every method the
/// steps are now refined by the energy balance (or the run fails with the
/// figure and the advice), never a success beyond the tolerance.
#[test]
fn a_huge_step_is_refined_or_fails_never_silently_wrong() {
    use catland_runtime::sim::simulate::Method;
    // (ImexEuler, first order, closes too but takes ~2e6 steps: left out.)
    for method in [Method::Rk4, Method::Ark436, Method::Ark324] {
        let mut s = shipped("drop_rigid");
        s.config.method = method;
        s.config.step = 1.0;
        let (summary, error) = s.run(&mut catland_runtime::sim::record::Discard);
        let limit = 1e-6 * summary.energy_start.abs();
        match error {
            None => assert!(
                summary.energy_balance_residual.abs() <= limit,
                "{method:?}: residual {} J beyond {limit} J and no failure",
                summary.energy_balance_residual
            ),
            Some(e @ SimError::Accuracy { .. }) => {
                let text = e.to_string();
                assert!(text.contains("reduce") || text.contains("raise"), "{text}");
            }
            Some(e) => panic!("{method:?}: {e}"),
        }
    }
}

/// Issue 11: the deformable ground's spring-damper in the adaptive
/// method's implicit part (`integrator.implicit_ground`, the default)
/// changes the split, not the solution: the same drop onto the springs
/// lands with the same events (to the event tolerances) and final state,
/// with the balance closed, in fewer steps than with the ground explicit
/// (16 057 against 22 490 over 1 s at a tolerance of 1e-8, README step
/// study).
#[test]
fn the_ground_in_the_implicit_part_takes_fewer_steps_to_the_same_drop() {
    use catland_runtime::sim::record::event_difference;
    let drop = |implicit_ground: bool| {
        let mut s = shipped("drop_deformable");
        s.config.duration = 0.6;
        s.config.tolerance = 1e-8;
        s.config.implicit_ground = implicit_ground;
        let (summary, error, rec) = run(&mut s);
        assert!(error.is_none(), "{error:?}");
        let relative = summary.energy_balance_residual.abs() / summary.energy_start;
        assert!(
            relative < 1e-6,
            "implicit ground {implicit_ground}: balance {relative:e}"
        );
        (summary, rec)
    };
    let (implicit, with) = drop(true);
    let (explicit, without) = drop(false);
    assert_eq!(with.events.len(), without.events.len());
    let (dt, unmatched, missing) = event_difference(&with.events, &without.events);
    assert!(
        dt < 1e-6 && unmatched == 0 && missing == 0,
        "events differ by {dt:e} s ({unmatched}/{missing} unmatched)"
    );
    let (a, b) = (
        with.samples.last().unwrap(),
        without.samples.last().unwrap(),
    );
    let gap =
        a.q.iter()
            .zip(&b.q)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
    assert!(gap < 1e-6, "final q differs by {gap:e}");
    assert!(
        (implicit.steps as f64) < 0.85 * explicit.steps as f64,
        "{} steps with the ground implicit, {} explicit",
        implicit.steps,
        explicit.steps
    );
}

/// The shipped rigid drop with `fields` added to its `integrator`, run:
/// it must land with its balance closed to 1e-6 of E₀.
fn shipped_drop_with(fields: &str) -> (Scenario, Summary, Recorder) {
    let text = std::fs::read_to_string("scenarios/drop_rigid.ron").unwrap();
    let edited = text.replace(
        "integrator: (event_tolerance: 1e-12)",
        &format!("integrator: (event_tolerance: 1e-12, {fields})"),
    );
    assert_ne!(edited, text, "the shipped drop's integrator line moved");
    let mut s = scenario(&edited);
    let (summary, error, rec) = run(&mut s);
    assert!(error.is_none(), "{fields}: {error:?}");
    assert!(
        matches!(
            summary.outcome,
            catland_runtime::sim::outcome::Outcome::Landed { .. }
        ),
        "{fields}: {:?}",
        summary.outcome
    );
    let relative = summary.energy_balance_residual.abs() / summary.energy_start;
    assert!(relative < 1e-6, "{fields}: balance {relative:e}");
    (s, summary, rec)
}

/// A run's touchdowns, impacts and lift-offs.
fn contact_events(rec: &Recorder) -> Vec<catland_runtime::sim::record::Event> {
    rec.events
        .iter()
        .filter(|e| matches!(e.kind, "touchdown" | "impact" | "liftoff"))
        .cloned()
        .collect()
}

/// Issue 11: `integrator.error_norm: Inertia` weighs each speed's error
/// estimate by √(M̄_kk / m), so the shanks' fast servo modes (60–70 g
/// links, weights 0.008–0.011) no longer set the step. The
/// shipped rigid drop, each norm at its default tolerance (1e-8 and 1e-7),
/// takes under 0.6 of the steps (889 against 1 699 in the README's step
/// study; 399 at 1e-7) to the same landing: the balance closed, the
/// touchdowns, impacts and lift-offs where the uniform norm puts them.
/// Events that are ill-conditioned (a stop's multiplier crossing zero at a
/// graze) may move more; every event stays within 1e-5 s, none unmatched.
#[test]
fn the_inertia_norm_takes_fewer_steps_to_the_same_drop() {
    use catland_runtime::sim::record::event_difference;
    let (_, uniform, by_uniform) = shipped_drop_with("error_norm: Uniform");
    let (_, inertia, by_inertia) = shipped_drop_with("error_norm: Inertia");
    let (a, b) = (contact_events(&by_inertia), contact_events(&by_uniform));
    assert!(!a.is_empty());
    let (dt, unmatched, missing) = event_difference(&a, &b);
    assert!(
        dt < 1e-6 && unmatched == 0 && missing == 0,
        "contact events differ by {dt:e} s ({unmatched}/{missing} unmatched)"
    );
    let (dt, unmatched, missing) = event_difference(&by_inertia.events, &by_uniform.events);
    assert!(
        dt < 1e-5 && unmatched == 0 && missing == 0,
        "events differ by {dt:e} s ({unmatched}/{missing} unmatched)"
    );
    assert!(
        (inertia.steps as f64) < 0.6 * uniform.steps as f64,
        "{} steps under the inertia norm, {} uniform",
        inertia.steps,
        uniform.steps
    );
}

/// Issue 11: a servo's saturation is a mode frozen over a step
/// (`ServoMode`), switched at its located event, as the contacts and the
/// stops are: the flow a step integrates has no kink at the torque bound,
/// so the steps need not be refined onto it. The shipped rigid drop
/// saturates its servos at the impacts; every sample's torque is the PD
/// law's demand clamped to the motor's ±T_lim (so no mode is stale: a
/// saturated servo whose demand left its bound gives the demand), the run
/// lands with its balance closed, and against
/// the per-state clamp (`locate_saturation: false`, the kink inside the
/// steps) the contact events agree to 1e-6 s with fewer refused steps.
#[test]
fn a_saturated_servo_is_a_mode_switched_at_its_event() {
    use catland_runtime::sim::record::event_difference;
    let drop = |locate: bool| {
        let (s, summary, rec) = shipped_drop_with(&format!("locate_saturation: {locate}"));
        for sample in &rec.samples {
            for (j, joint) in s.model.info().joints.iter().enumerate() {
                let c = joint.coordinate;
                let command = sample.command[j].clamp(-joint.max_speed, joint.max_speed);
                let demanded = joint.kp * (sample.reference[j] - sample.q[c])
                    + joint.kd * (command - sample.qd[c]);
                let want = demanded.clamp(-joint.max_torque, joint.max_torque);
                let tau = sample.torque[j];
                assert!(
                    (tau - want).abs() <= 1e-9 && tau.abs() <= joint.max_torque * (1.0 + 1e-12),
                    "t = {}, {}: torque {tau}, the clamped law {want}",
                    sample.t,
                    joint.name
                );
            }
        }
        (summary, rec)
    };
    let (frozen, by_mode) = drop(true);
    let (clamped, by_clamp) = drop(false);
    let saturations = by_mode
        .events
        .iter()
        .filter(|e| e.kind == "saturation")
        .count();
    assert!(saturations >= 3, "{saturations} saturation events");
    let (dt, unmatched, missing) =
        event_difference(&contact_events(&by_mode), &contact_events(&by_clamp));
    assert!(
        dt < 1e-6 && unmatched == 0 && missing == 0,
        "contact events differ by {dt:e} s ({unmatched}/{missing} unmatched)"
    );
    eprintln!(
        "frozen: {} steps, {} refused; clamped: {} steps, {} refused",
        frozen.steps, frozen.rejected_steps, clamped.steps, clamped.rejected_steps
    );
    assert!(
        frozen.rejected_steps < clamped.rejected_steps,
        "{} refused steps with the mode frozen, {} with the clamp",
        frozen.rejected_steps,
        clamped.rejected_steps
    );
}

/// Issue 11: with no observer of the samples, the outcome's calm test
/// reads a sample's COM acceleration off the step's interpolant unless it
/// lies within a factor 2 of the threshold (`ACCELERATION_MARGIN`), where
/// the sample's flow decides. The verdict and the settle instant are those
/// of the recorded run (every sample's flow evaluated), for fewer flows.
#[test]
fn an_unrecorded_run_settles_where_a_recorded_one_does() {
    use catland_runtime::sim::record::Discard;
    for name in ["drop_rigid", "drop_deformable", "stand_rigid_semiflat"] {
        let (recorded, error, _) = run(&mut shipped(name));
        assert!(error.is_none(), "{name}: {error:?}");
        let (unrecorded, error) = shipped(name).run(&mut Discard);
        assert!(error.is_none(), "{name}: {error:?}");
        assert!(
            recorded.outcome.is_landed(),
            "{name}: {:?}",
            recorded.outcome
        );
        assert_eq!(unrecorded.outcome, recorded.outcome, "{name}");
        assert_eq!(unrecorded.steps, recorded.steps, "{name}: the same steps");
        assert!(
            unrecorded.flow_evaluations + 300 < recorded.flow_evaluations,
            "{name}: {} flows against {}",
            unrecorded.flow_evaluations,
            recorded.flow_evaluations
        );
    }
}

/// A controller whose every command is the first (`HoldPosture`) is asked
/// once: its command stays in effect and no control update cuts the steps
/// after it. The shipped rigid drop (under the inertia norm, whose steps at
/// rest reach the 10 ms control period) lands as under the same hold asked
/// at every control period, its contact events within 1e-6 s, every event
/// matched, in fewer steps (399 against 452 when written).
#[test]
fn a_constant_controller_is_asked_once() {
    use catland_runtime::control::controller::{
        Command, Controller, ControllerError, HoldPosture, Observation,
    };
    use catland_runtime::sim::record::event_difference;
    /// The hold, asked at every update (`constant` left `false`).
    struct Asked(HoldPosture);
    impl Controller for Asked {
        fn name(&self) -> String {
            self.0.name()
        }
        fn command(&mut self, o: &Observation) -> Result<Command, ControllerError> {
            self.0.command(o)
        }
    }
    use catland_runtime::sim::simulate::ErrorNorm;
    // At the tolerance this was measured at (1e-7; at the norm's default
    // 1e-8 the error control, not the period, limits most steps: 889
    // against 938).
    let mut once = shipped("drop_rigid");
    once.config.error_norm = ErrorNorm::Inertia;
    once.config.tolerance = 1e-7;
    assert!(once.controller.constant(), "the shipped drop holds");
    let (by_once, error, once_rec) = run(&mut once);
    assert!(error.is_none(), "{error:?}");
    let mut asked = shipped("drop_rigid");
    asked.config.error_norm = ErrorNorm::Inertia;
    asked.config.tolerance = 1e-7;
    asked.controller = Box::new(Asked(HoldPosture { joints: 5 }));
    let (by_asked, error, asked_rec) = run(&mut asked);
    assert!(error.is_none(), "{error:?}");
    assert!(by_once.outcome.is_landed() && by_asked.outcome.is_landed());
    let (dt, unmatched, missing) =
        event_difference(&contact_events(&once_rec), &contact_events(&asked_rec));
    assert!(
        dt < 1e-6 && unmatched == 0 && missing == 0,
        "{dt:e} ({unmatched}/{missing})"
    );
    let (dt, unmatched, missing) = event_difference(&once_rec.events, &asked_rec.events);
    assert!(
        dt < 1e-5 && unmatched == 0 && missing == 0,
        "{dt:e} ({unmatched}/{missing})"
    );
    assert!(
        (by_once.steps as f64) < 0.93 * by_asked.steps as f64,
        "{} steps asked once, {} asked every period",
        by_once.steps,
        by_asked.steps
    );
}

/// A semi-flat cat standing still takes one step per control period: the
/// steps there are capped at the period (inertia norm) or limited by the
/// error control just short of it (uniform), and a step within 5 % of the
/// next update goes to it (`STRETCH`). Before, each period's end, met a
/// rounding late or a percent short, was reached in two halves. The
/// shipped stance run to 2 s takes at most 120 steps more than to 1 s (100 updates;
/// 196 more before, uniform norm).
#[test]
fn a_cat_at_rest_takes_about_one_step_per_control_period() {
    use catland_runtime::sim::simulate::ErrorNorm;
    for norm in [ErrorNorm::Uniform, ErrorNorm::Inertia] {
        let steps = |duration: f64| {
            let mut s = shipped("stand_rigid_semiflat");
            s.config.error_norm = norm;
            s.config.duration = duration;
            let (summary, error, _) = run(&mut s);
            assert!(error.is_none(), "{error:?}");
            summary.steps
        };
        let (one, two) = (steps(1.0), steps(2.0));
        assert!(
            two - one <= 120,
            "{norm:?}: {one} steps to 1 s, {two} to 2 s"
        );
    }
}

/// `stop_when_settled` ends a run once it has been landed for that long:
/// the same outcome, settled at the same instant as the full run (whose
/// trajectory it is, up to its end), and it ends within one output sample
/// (and one control period's step) of `settled_at + window`; the energy
/// balance still holds at its end. A window just longer than the full
/// run's landed stretch is never reached: the run goes on to its end, the
/// same run.
#[test]
fn a_run_told_to_stop_when_settled_ends_its_window_after_settling() {
    for name in ["drop_rigid", "stand_rigid_semiflat"] {
        let (full, error, _) = run(&mut shipped(name));
        assert!(error.is_none(), "{name}: {error:?}");
        let catland_runtime::sim::outcome::Outcome::Landed { settled_at, .. } = full.outcome else {
            panic!("{name}: {:?}", full.outcome);
        };
        let window = 0.2;
        assert!(
            settled_at + window + 0.1 < full.duration,
            "{name}: room to stop early"
        );
        let mut early = shipped(name);
        early.config.stop_when_settled = Some(window);
        let interval = early.config.output_interval;
        let (stopped, error, _) = run(&mut early);
        assert!(error.is_none(), "{name}: {error:?}");
        assert_eq!(stopped.outcome, full.outcome, "{name}");
        assert!(
            stopped.duration >= settled_at + window
                && stopped.duration <= settled_at + window + interval + 0.011,
            "{name}: ended at {} s, settled at {settled_at} s",
            stopped.duration
        );
        assert!(stopped.steps < full.steps, "{name}");
        assert!(
            stopped.energy_balance_residual.abs() <= 1e-6 * stopped.energy_start.abs().max(1.0),
            "{name}: {}",
            stopped.energy_balance_residual
        );
        // Longer than the full run stays landed: it runs to its end.
        let mut never = shipped(name);
        never.config.stop_when_settled = Some(full.duration - settled_at + 2.0 * interval);
        let (whole, _, _) = run(&mut never);
        assert_eq!(whole.duration, full.duration, "{name}");
        assert_eq!(whole.steps, full.steps, "{name}");
    }
}

/// Issue 11's accuracy criterion as a test, on the four scenarios of
/// `cargo bench --bench simulate`: under the default integrator (`Ark436`,
/// the inertia norm at its tolerance of 1e-8) each run has the reference's
/// outcome, every event within 1e-6 s of the reference's and none
/// unmatched, and its energy balance within 1e-6 of E₀. The reference is
/// RK4 at 5e-6 s, a tenth of the old path's step. At 1e-7 under the same
/// norm, drop_rigid's and drop_deformable's stop releases miss it by
/// 1.1–1.4e-6 s (README, *Integrator and step study*).
#[test]
fn the_default_integrator_puts_every_event_within_a_microsecond_of_the_reference() {
    use catland_runtime::sim::record::event_difference;
    use catland_runtime::sim::simulate::{ErrorNorm, Method};
    // `NAME_0.5m`: NAME from 0.5 m, as `land` runs its lower falls.
    let load = |name: &str| {
        catland::experiment::lower_falls::load_named(Path::new("scenarios"), name).unwrap()
    };
    for name in [
        "drop_rigid",
        "drop_deformable",
        "paper_rigid",
        "paper_deformable_0.5m",
    ] {
        let mut run_default = load(name);
        assert_eq!(
            (
                run_default.config.method,
                run_default.config.error_norm,
                run_default.config.tolerance
            ),
            (Method::Ark436, ErrorNorm::Inertia, 1e-8),
            "{name}: the shipped scenario runs the default integrator"
        );
        let (summary, error, rec) = run(&mut run_default);
        assert!(error.is_none(), "{name}: {error:?}");
        let mut reference = load(name);
        reference.config.method = Method::Rk4;
        reference.config.step = 5e-6;
        let (ref_summary, ref_error, ref_rec) = run(&mut reference);
        assert!(ref_error.is_none(), "{name} (reference): {ref_error:?}");
        assert_eq!(summary.outcome.name(), ref_summary.outcome.name(), "{name}");
        let (dt, unmatched, missing) = event_difference(&rec.events, &ref_rec.events);
        assert!(
            dt <= 1e-6 && unmatched == 0 && missing == 0,
            "{name}: events {dt:e} s from the reference's ({unmatched}/{missing} unmatched)"
        );
        let relative = summary.energy_balance_residual.abs() / summary.energy_start.abs();
        assert!(relative <= 1e-6, "{name}: balance {relative:e} of E₀");
    }
}
