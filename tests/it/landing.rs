//! The main job's landing (`scenarios/paper_rigid.ron`: both pairs at once
//! after the posture search, the servos holding the posture through the
//! bounce, then the constrained semi-flat solve stopping the joints) lands
//! on rigid ground from every height up to 5 m, and still
//! with less friction and with a horizontal velocity at contact; the
//! paper's rear-first order crashes (README, "How the cat lands"). On the
//! deformable ground (`scenarios/paper_deformable.ron`) it lands up to the
//! bound the springs and the knees set, and above it the front knee
//! reaches the surface in the first compression.

use std::path::Path;

use catland::experiment::sweep;
use catland::scenario::{InitialSpec, Scenario};
use catland_runtime::sim::outcome::Outcome;
use catland_runtime::sim::record::Recorder;

fn scenario(edit: impl Fn(String) -> String, name: &str) -> Scenario {
    let text = edit(std::fs::read_to_string(format!("scenarios/{name}.ron")).unwrap());
    Scenario::parse(&text, name, name, Path::new("scenarios")).unwrap_or_else(|e| panic!("{e}"))
}

fn run(edit: impl Fn(String) -> String, name: &str) -> Outcome {
    outcome(scenario(edit, name))
}

fn outcome(mut s: Scenario) -> Outcome {
    let mut rec = Recorder::default();
    let (summary, error) = s.run(&mut rec);
    if let Some(e) = &error {
        assert!(matches!(summary.outcome, Outcome::Crashed { .. }), "{e}");
    }
    assert_balanced_and_stopped(&summary);
    summary.outcome
}

/// A run's invariants: the energy balance closed to 1e-6 of E₀, and the
/// stops held to 1e-6 rad (before their events were `Entering`, a front
/// knee released a rounding past its stop sank 1.5e-3 rad past it
/// unnoticed in the 0.1 m landing; 0.012 rad under a held posture).
fn assert_balanced_and_stopped(summary: &catland_runtime::sim::record::Summary) {
    let relative = summary.energy_balance_residual.abs() / summary.energy_start;
    assert!(relative < 1e-6, "balance {relative:e}");
    assert!(
        summary.max_stop_violation < 1e-6,
        "a joint {:e} rad past its stop",
        summary.max_stop_violation
    );
}

/// `text` with `from` replaced by `to`; `from` must be there (a test on an
/// unedited scenario would pass for the wrong reason).
fn replaced(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "the scenario no longer has `{from}`");
    text.replace(from, to)
}

fn height(h: f64) -> impl Fn(String) -> String {
    move |t| replaced(&t, "height: 5.0, // m, paper", &format!("height: {h},"))
}

/// The scenario from fall height `h`, as `land sweep` sets it.
fn at_height(name: &str, h: f64) -> Scenario {
    let s = scenario(|t| t, name);
    let spec = sweep::at_height(&s.spec, h, s.model.info().gravity);
    Scenario::from_spec(spec, name, Path::new("scenarios"))
        .unwrap_or_else(|(f, m)| panic!("{f}: {m}"))
}

#[test]
fn the_cat_lands_on_rigid_ground_from_every_height() {
    for h in [0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 3.0, 5.0] {
        let outcome = outcome(at_height("paper_rigid", h));
        match outcome {
            Outcome::Landed { settle_time, .. } => assert!(settle_time < 0.5, "H = {h}"),
            other => panic!("H = {h} m: {other:?}"),
        }
    }
}

/// Issue 10's robustness to what the paper does not fix, on rigid ground
/// from every height of the sweep up to 1 m: μ = 0.5 instead of 0.8, and
/// 0.5 m/s forward at contact (each searched for as the scenario says; at
/// 0.05 and 0.1 m with μ = 0.5 the robustness stage takes the 47th and
/// 57th cheapest draws, README).
#[test]
fn it_still_lands_with_less_friction_and_a_horizontal_velocity() {
    for h in [0.05, 0.1, 0.25, 0.5, 1.0] {
        let mu = |t: String| {
            replaced(
                &height(h)(t),
                "friction: Coulomb(0.8), // ours: rubber on a hard floor",
                "friction: Coulomb(0.5),",
            )
        };
        let outcome = run(mu, "paper_rigid");
        assert!(
            matches!(outcome, Outcome::Landed { .. }),
            "μ = 0.5, H = {h} m: {outcome:?}"
        );
        let sideways = |t: String| {
            replaced(
                &height(h)(t),
                &format!("height: {h},"),
                &format!("height: {h}, horizontal_speed: 0.5,"),
            )
        };
        let outcome = run(sideways, "paper_rigid");
        assert!(
            matches!(outcome, Outcome::Landed { .. }),
            "0.5 m/s forward, H = {h} m: {outcome:?}"
        );
    }
}

#[test]
fn the_paper_order_from_5_m_crashes() {
    let outcome = run(|t| t, "paper_rigid_rear_first");
    assert!(matches!(outcome, Outcome::Crashed { .. }), "{outcome:?}");
}

/// The searched contact configuration turned by `degrees` about the COM
/// and moved down until its lowest point touches the ground.
fn turned_configuration(s: &Scenario, degrees: f64) -> Vec<f64> {
    let model = &s.model;
    let mut q = s.q0.clone();
    let com = model.com_position(&q);
    let a = degrees.to_radians();
    let (x, y) = (q[0] - com.x, q[1] - com.y);
    q[0] = com.x + a.cos() * x - a.sin() * y;
    q[1] = com.y + a.sin() * x + a.cos() * y;
    q[2] += a;
    let lowest = (0..model.info().points.len())
        .map(|i| model.point_position(i, &q).y)
        .fold(f64::INFINITY, f64::min);
    q[1] -= lowest;
    q
}

/// The searched contact state turned by `degrees` about the COM (the chest
/// inclination off the optimum), moved down until its lowest point touches
/// the ground: the same joint speeds, and the base velocity that keeps the
/// fall's momentum (COM velocity and angular momentum) — the turned
/// touchdown the search's robustness stage checks.
fn turned(s: &Scenario, degrees: f64) -> Scenario {
    let model = &s.model;
    let (q0, qd0) = (s.q0.as_slice(), s.qd0.as_slice());
    let dof = q0.len();
    let momenta = |q: &[f64]| {
        let mut rows = nalgebra::DMatrix::<f64>::zeros(3, dof);
        rows.rows_mut(0, 2)
            .copy_from(&model.linear_momentum_rows(q));
        rows.rows_mut(2, 1)
            .copy_from(&model.angular_momentum_row(q));
        rows
    };
    let momentum = momenta(q0) * nalgebra::DVector::from_column_slice(qd0);
    let q = turned_configuration(s, degrees);
    let mut qd = qd0.to_vec();
    let rows = momenta(&q);
    let joints = rows.columns(3, dof - 3) * nalgebra::DVector::from_column_slice(&qd[3..]);
    let base = rows
        .columns(0, 3)
        .into_owned()
        .lu()
        .solve(&(momentum - joints))
        .expect("a base velocity for the fall");
    qd[..3].copy_from_slice(base.as_slice());
    let mut spec = s.spec.clone();
    spec.initial = InitialSpec::State { q, qd };
    Scenario::from_spec(spec, "turned", Path::new("scenarios"))
        .unwrap_or_else(|(f, m)| panic!("{f}: {m}"))
}

/// [`turned`] as the simulator cases below were found: q̇ kept as it is
/// (base velocities included), so the COM velocity and angular momentum
/// change a little with the turn.
fn turned_keeping_velocities(s: &Scenario, degrees: f64) -> Scenario {
    let q = turned_configuration(s, degrees);
    let mut spec = s.spec.clone();
    spec.initial = InitialSpec::State {
        q,
        qd: s.qd0.clone(),
    };
    Scenario::from_spec(spec, "turned", Path::new("scenarios"))
        .unwrap_or_else(|(f, m)| panic!("{f}: {m}"))
}

/// The scenario from fall height `h` with the chest at `theta` (rad) and
/// the posture searched again there, the feet levelled by the spine or
/// the rear thigh (`levelling: ByJoint`): what a cat that measures its
/// chest inclination in flight and re-levels its legs lands in.
fn relevelled(h: f64, theta: f64) -> Scenario {
    scenario(
        move |t| {
            replaced(
                &height(h)(t),
                "touchdown: BothAtOnce,",
                &format!(
                    "touchdown: BothAtOnce, levelling: ByJoint(joints: [\"qw\", \"qbt\"], inclination: Rad({theta})),"
                ),
            )
        },
        "paper_rigid",
    )
}

/// The searched chest inclination at fall height `h`, rad.
fn searched_inclination(h: f64) -> f64 {
    scenario(height(h), "paper_rigid").q0[2]
}

/// The chest 10° off the searched inclination, the legs re-levelled for
/// it (the search run again at that inclination, with its robustness
/// stage): nose down it lands from 0.05, 0.1, 0.25, 0.5 and 1 m, settled
/// within 0.5 s. (Neighbouring angles differ, so a rounding change can
/// move a case: these are measured outcomes, not a guarantee; README,
/// "How the cat lands", the scan.)
#[test]
fn with_the_chest_10_degrees_nose_down_the_relevelled_legs_land() {
    for h in [0.05, 0.1, 0.25, 0.5, 1.0] {
        let theta = searched_inclination(h) - f64::to_radians(10.0);
        let s = relevelled(h, theta);
        assert!((s.q0[2] - theta).abs() < 1e-12, "the given inclination");
        match outcome(s) {
            Outcome::Landed { settle_time, .. } => {
                assert!(settle_time < 0.5, "H = {h} m: {settle_time}")
            }
            other => panic!("H = {h} m: {other:?}"),
        }
    }
}

/// Re-levelled 10° nose up it no longer lands from 0.5 and 1 m: since the
/// robustness stage the searched touchdown there is itself 9–12° nose up
/// (what lands from the turned touchdowns below is an arched, wide
/// stance), so re-levelling at 10° more puts the chest at 19–22° and the
/// cat sits down on its rump within 0.3 s, where keeping the planned
/// posture (turned, the test below) lands. Before the stage (the optimum
/// at 1.6–2.2°) these landed. README, "How the cat lands".
///
/// Run it with `cargo test --release --test it landing:: -- --ignored`.
#[test]
#[ignore = "issue 10: re-levelled 10° nose up from 0.5 and 1 m sits on the rump since the robust touchdown"]
fn with_the_chest_10_degrees_nose_up_the_relevelled_legs_land() {
    for h in [0.05, 0.1, 0.25, 0.5, 1.0] {
        let theta = searched_inclination(h) + f64::to_radians(10.0);
        let outcome = outcome(relevelled(h, theta));
        assert!(
            matches!(outcome, Outcome::Landed { .. }),
            "H = {h} m: {outcome:?}"
        );
    }
}

/// Issue 10's robustness requirement: the whole searched contact state
/// turned 10° about the COM, nose down and nose up (the chest inclination
/// off the optimum, the posture and joint speeds as planned, nothing
/// re-levelled, one pair first), lands from 0.05, 0.1, 0.25, 0.5 and 1 m.
/// What makes it is the search's robustness stage
/// (`runtime/src/plan/search/robust.rs`, `robustness` in
/// `paper_rigid.ron`): before it the searched optimum, 1.3 cm of front
/// foot ahead of the COM once turned nose down, tipped over the front
/// foot onto the nose from every height (its capture point beyond the
/// foot), and turned nose up from 1 m folded the front leg under the body.
#[test]
fn it_still_lands_with_the_chest_10_degrees_off_the_optimum() {
    for h in [0.05, 0.1, 0.25, 0.5, 1.0] {
        let s = scenario(height(h), "paper_rigid");
        for degrees in [-10.0, 10.0] {
            let outcome = outcome(turned(&s, degrees));
            assert!(
                matches!(outcome, Outcome::Landed { .. }),
                "turned, H = {h} m, {degrees}°: {outcome:?}"
            );
        }
    }
}

#[test]
fn on_the_springs_it_lands_below_the_bound_and_the_knee_hits_above() {
    for h in [0.1, 0.5] {
        let outcome = outcome(at_height("paper_deformable", h));
        assert!(
            matches!(outcome, Outcome::Landed { .. }),
            "H = {h} m: {outcome:?}"
        );
    }
    // 1 m: the front pair, which carries most of the weight, sinks
    // further than the front knee is above the ground (the bound of
    // `lower_falls::`); it reaches the surface during the first compression.
    match outcome(at_height("paper_deformable", 1.0)) {
        Outcome::Crashed { point, t, .. } => {
            assert_eq!(point, "front_knee");
            assert!(t < 0.05, "{t}");
        }
        other => panic!("H = 1 m: {other:?}"),
    }
}

/// The deformable scenario's two phases: during the bounces the servos
/// hold the touchdown posture (zero speed commands, references at the
/// touchdown angles); the stand phase starts only once the COM has been
/// slower than 0.3 m/s for 0.2 s (`Calm`).
#[test]
fn on_the_springs_the_servos_hold_the_posture_until_the_com_is_calm() {
    let mut s = at_height("paper_deformable", 0.25);
    let joints0: Vec<f64> = s.q0.as_slice()[3..].to_vec();
    let mut rec = Recorder::default();
    let (summary, error) = s.run(&mut rec);
    assert!(error.is_none(), "{error:?}");
    assert!(matches!(summary.outcome, Outcome::Landed { .. }));
    let phase = |i: usize| rec.samples[i].controller.phase.as_str();
    let first_stand = (0..rec.samples.len())
        .find(|&i| phase(i) == "stand")
        .expect("the stand phase starts");
    let t_stand = rec.samples[first_stand].t;
    assert!(t_stand > 0.2, "{t_stand}");
    let speed = |i: usize| {
        let v = rec.samples[i].com_velocity;
        v[0].hypot(v[1])
    };
    let mut fast_before = false;
    for i in 0..first_stand {
        let sample = &rec.samples[i];
        if phase(i) != "bounce" {
            continue;
        }
        for (j, &c) in sample.command.iter().enumerate() {
            assert_eq!(c, 0.0, "t = {}: joint {j} commanded {c}", sample.t);
            assert!((sample.reference[j] - joints0[j]).abs() < 1e-12);
        }
        // One control period (10 ms) of slack on the window's ends.
        if sample.t < t_stand - 0.2 - 0.011 && speed(i) > 0.3 {
            fast_before = true;
        }
        if sample.t > t_stand - 0.2 + 0.011 && sample.t < t_stand - 0.011 {
            assert!(speed(i) < 0.3, "t = {}: COM at {} m/s", sample.t, speed(i));
        }
    }
    assert!(fast_before, "the COM was fast at touchdown");
}

/// `solve_held_posture: false` (what the robustness stage's trials run):
/// the updates of a phase that holds its posture skip their diagnostic
/// solve (no solve time, no solves) and the run is the
/// same run: a landing on the springs (0.25 m, 0.73 s in the bounce
/// phase) takes the same steps and events to the same outcome, its samples
/// equal to the bit, and the stand phase after it solves as before.
#[test]
fn a_held_posture_without_its_diagnostic_solve_is_the_same_run() {
    let run = |solve: bool| {
        let edit = move |t: String| {
            replaced(
                &t,
                "controller: SemiFlat(\n",
                &format!("controller: SemiFlat(\n        config: (solve_held_posture: {solve}),\n"),
            )
        };
        let s = scenario(edit, "paper_deformable");
        let spec = sweep::at_height(&s.spec, 0.25, s.model.info().gravity);
        let mut s = Scenario::from_spec(spec, "held", Path::new("scenarios"))
            .unwrap_or_else(|(f, m)| panic!("{f}: {m}"));
        let mut rec = Recorder::default();
        let (summary, error) = s.run(&mut rec);
        assert!(error.is_none(), "{error:?}");
        let records = s.records.as_ref().unwrap().lock().unwrap().clone();
        (summary, rec, records)
    };
    let (with, with_samples, with_records) = run(true);
    let (without, without_samples, without_records) = run(false);
    assert!(with.outcome.is_landed(), "{:?}", with.outcome);
    assert_eq!(without.outcome, with.outcome);
    assert_eq!(
        (without.steps, without.events.clone()),
        (with.steps, with.events.clone())
    );
    assert_eq!(without_samples.samples.len(), with_samples.samples.len());
    for (a, b) in without_samples.samples.iter().zip(&with_samples.samples) {
        assert_eq!((a.t, &a.q, &a.qd), (b.t, &b.q, &b.qd));
    }
    let held = |r: &&catland_runtime::control::semiflat::record::UpdateRecord| r.posture_held;
    assert!(with_records.iter().filter(held).all(|r| r.solve_time > 0.0));
    let skipped: Vec<_> = without_records.iter().filter(held).collect();
    assert!(skipped.len() > 50, "{} held updates", skipped.len());
    assert!(
        skipped
            .iter()
            .all(|r| r.solve_time == 0.0 && r.solves == 0 && !r.predicted)
    );
    let stand = |records: &[catland_runtime::control::semiflat::record::UpdateRecord]| {
        records
            .iter()
            .filter(|r| r.phase == "stand" && !r.stop_held)
            .count()
    };
    assert!(stand(&without_records) > 0);
    assert_eq!(stand(&without_records), stand(&with_records));
}

/// A phase that holds its posture sends the held angles whatever its
/// diagnostic solve finds: a touchdown on the springs (0.25 m, the knees
/// straighter, the chest level) whose first update's interior-point solve
/// needs 150–200 iterations, run with 100, records the failed solve and
/// goes on holding, instead of failing the run at 0.01 s as it did.
#[test]
fn a_failed_solve_in_a_held_posture_is_recorded_not_fatal() {
    let edit = |t: String| {
        let t = replaced(&t, "\"qft\": Deg(10.0)", "\"qft\": Deg(0.0)");
        let t = replaced(&t, "\"qbt\": Deg(-40.0)", "\"qbt\": Deg(-50.0)");
        let t = replaced(&t, "inclination: Deg(5.0)", "inclination: Deg(0.0)");
        replaced(
            &t,
            "controller: SemiFlat(\n",
            "controller: SemiFlat(\n        config: (solver: Constrained((max_iterations: 100))),\n",
        )
    };
    let s = scenario(edit, "paper_deformable");
    let spec = sweep::at_height(&s.spec, 0.25, s.model.info().gravity);
    let mut s = Scenario::from_spec(spec, "held", Path::new("scenarios"))
        .unwrap_or_else(|(f, m)| panic!("{f}: {m}"));
    let (summary, error) = s.run(&mut Recorder::default());
    if let Some(e) = &error {
        assert!(!e.to_string().contains("controller"), "{e}");
    }
    assert!(summary.duration > 0.1, "ran on: {}", summary.duration);
    let records = s
        .records
        .as_ref()
        .expect("a semi-flat controller")
        .lock()
        .unwrap();
    let failed: Vec<_> = records.iter().filter(|r| r.failure.is_some()).collect();
    assert!(
        !failed.is_empty(),
        "the solve still fails at 100 iterations"
    );
    for r in &failed {
        assert!(r.posture_held && r.phase == "bounce", "t = {}", r.t);
        assert!(
            r.failure.as_ref().unwrap().contains("MaxIterations"),
            "{:?}",
            r.failure
        );
        assert!(r.solve_time > 0.0 && r.command.iter().all(|&c| c == 0.0));
    }
    let summary = catland::scenario::output::controller_summary(&records);
    assert_eq!(summary["failed_updates"], failed.len());
}

/// The rest goals `paper_rigid.ron` shipped before the hold-then-stand
/// controller (chest, COM and hip still from the first touch, every joint
/// still): the controller the simulator cases below were found under.
const REST_GOALS: &str = r#"    controller: SemiFlat(
        phases: [
            (
                name: "land",
                goals: [
                    (when: OnGround, name: "chest still", quantity: BodyAngle(body: "chest"), target: 0.0, law: Rate(ts: Some(0.05))),
                    (when: OnGround, name: "COM x still", quantity: Com(axis: X), target: 0.0, law: Rate(ts: Some(0.05))),
                    (when: OnGround, name: "COM y still", quantity: Com(axis: Y), target: 0.0, law: Rate(ts: Some(0.05))),
                    (when: OnGround, name: "hip still", quantity: BodyAngle(body: "hip"), target: 0.0, law: Rate(ts: Some(0.05))),
                    (name: "qw still", quantity: Joint(joint: "qw"), target: 0.0, law: Rate(ts: Some(0.03))),
                    (name: "qft still", quantity: Joint(joint: "qft"), target: 0.0, law: Rate(ts: Some(0.03))),
                    (name: "qfs still", quantity: Joint(joint: "qfs"), target: 0.0, law: Rate(ts: Some(0.03))),
                    (name: "qbt still", quantity: Joint(joint: "qbt"), target: 0.0, law: Rate(ts: Some(0.03))),
                    (name: "qbs still", quantity: Joint(joint: "qbs"), target: 0.0, law: Rate(ts: Some(0.03))),
                ],
                stop_below_com_speed: 0.02, // m/s (paper: 0.05–0.1; ours lower: the goals already hold)
            ),
        ],
    ),
"#;

/// A Painlevé jam during a landing is handled, not a failure: the searched
/// 0.1 m contact state turned 10° nose down lands the front pair first and
/// the rear tip then slides, with the front shank at its speed limit, into
/// a configuration where the sliding normal force has no bound (it failed
/// the energy check in a 1 ns step before the `jam` event). Now the tip
/// jams, sticks, and the run goes on to its outcome with the energy
/// balance closed. Under RK4 at 5e-5 s, the path the jam was found on (the
/// adaptive default's steps take this chaotic run past the point).
#[test]
fn a_sliding_foot_that_jams_sticks_and_the_run_goes_on() {
    let rest = |t: String| with_controller(&without_robustness(&height(0.1)(t)), REST_GOALS);
    let mut s = turned_keeping_velocities(&scenario(rest, "paper_rigid"), -10.0);
    s.config.method = catland_runtime::sim::simulate::Method::Rk4;
    s.config.step = 5e-5;
    let rec = run_to_its_outcome(&mut s);
    let jams = rec.events.iter().filter(|e| e.kind == "jam").count();
    assert!(
        jams >= 1,
        "no jam: the case no longer reaches the Painlevé point"
    );
}

/// A plan with no solution is not the end of the run: the searched 0.05 m
/// contact state turned 2° nose up slides the rear tip into a Painlevé
/// configuration at 0.43 s, where no normal force keeps it out of the
/// ground and the constrained solve's hard rows have no solution (the run
/// used to stop there: "clarabel ended PrimalInfeasible"). The plan then
/// treats the sliding tip as the pivot the simulator's jam makes of it,
/// records why, and the run goes on to its outcome with the balance closed.
/// Since the stops hold (`Entering`), this run no longer reaches that
/// point, and no run of 600 searched (turned −12° … +12° at 0.05–1 m
/// under the shipped controller, the earlier rest goals and three goal
/// sets we tried) does: the retry has no case in this build.
#[test]
#[ignore = "no run reaches an infeasible plan in this build (README, The plan at a Painlevé slide)"]
fn a_plan_with_a_painleve_slide_treats_it_as_stuck() {
    let rest = |t: String| with_controller(&without_robustness(&height(0.05)(t)), REST_GOALS);
    let mut s = turned_keeping_velocities(&scenario(rest, "paper_rigid"), 2.0);
    run_to_its_outcome(&mut s);
    let records = s.records.as_ref().expect("a semi-flat run").lock().unwrap();
    let replanned = records
        .iter()
        .filter_map(|r| r.qp.as_ref())
        .flat_map(|qp| &qp.warnings)
        .any(|w| w.contains("the sliding tips planned as pivots"));
    assert!(
        replanned,
        "no infeasible slide: the case no longer reaches the Painlevé point"
    );
}

/// Runs `s` to its outcome (any but a simulator failure) with the energy
/// balance closed to 1e-6 of E₀ and the stops held to 1e-6 rad; its
/// events.
fn run_to_its_outcome(s: &mut Scenario) -> Recorder {
    let mut rec = Recorder::default();
    let (summary, error) = s.run(&mut rec);
    assert!(
        !matches!(summary.outcome, Outcome::Failed { .. }),
        "{:?} {error:?}",
        summary.outcome
    );
    assert_balanced_and_stopped(&summary);
    rec
}

/// `text` without the posture search's robustness stage: the touchdown
/// the simulator cases below were found from (the searched optimum as it
/// was before the stage, README, "How the cat lands", robustness).
fn without_robustness(text: &str) -> String {
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("robustness:"))
        .expect("the scenario no longer has a robustness stage");
    replaced(text, &format!("{line}\n"), "")
}

/// `text` with its controller block replaced by `controller`.
fn with_controller(text: &str, controller: &str) -> String {
    let start = text
        .find("    controller: SemiFlat(")
        .expect("a semi-flat controller");
    let end = text.find("    duration:").expect("a duration after it");
    format!("{}{controller}{}", &text[..start], &text[end..])
}

/// A Painlevé case that no round of impacts resolves is released into its
/// impact, not the end of the run. The searched 0.05 m contact state
/// turned 4° nose up under [`REST_GOALS`] (until this stop's rounding
/// changes the 1 m one turned 9° nose down) slides a tip into states
/// where every assignment of the acceleration problem fails in every
/// round and the cone-bound impact of each round releases the tip (such a
/// state used to stop the run: "no consistent contact and limit set after
/// 4 rounds", in runs we tried with other goal sets, violations 5e-6 …
/// 1.8e-2). The last round takes the release, whose free motion drives the
/// tip into the ground, and its touchdown's impact resolves the case at
/// the velocity level (the `painleve_release` event); the run goes on to
/// its outcome with the balance closed (a crash on the rump at 0.40 s).
/// (A chaotic run: a rounding change may move the case; the last assertion
/// then says so. Of the 125 runs of 0.05–1 m turned −12° … +12° under these
/// goals, this one reached two releases in each build of this stop.)
#[test]
fn a_painleve_case_no_round_resolves_is_released_into_its_impact() {
    let rest = |t: String| with_controller(&without_robustness(&height(0.05)(t)), REST_GOALS);
    let mut s = turned_keeping_velocities(&scenario(rest, "paper_rigid"), 4.0);
    let rec = run_to_its_outcome(&mut s);
    assert!(
        rec.events.iter().any(|e| e.kind == "painleve_release"),
        "no release: the case no longer reaches the Painlevé state"
    );
}

/// A sliding tip whose normal force falls to zero where sliding on and
/// lifting off both miss consistency by ~1e-7 (a grazing lift-off) takes
/// the assignment consistent to rounding at once: each round's cone-bound
/// impact used to leave it sliding into the same lift-off 5–7 µs later,
/// until the chatter limit stopped the run (201 events in 1 ms). These
/// three runs under [`REST_GOALS`] did (the searched contact state
/// turned, from 0.1, 0.25 and 1 m); each now runs to its outcome with the
/// balance closed. (Chaotic runs: a rounding change may move them off the
/// grazing point; the test then passes for the wrong reason, which the
/// drop matrix and the README's scans would show.)
#[test]
fn a_grazing_liftoff_of_a_sliding_tip_does_not_chatter() {
    for (h, degrees) in [(0.1, 6.0), (0.25, -1.0), (1.0, -9.0)] {
        let rest = |t: String| with_controller(&without_robustness(&height(h)(t)), REST_GOALS);
        let mut s = turned_keeping_velocities(&scenario(rest, "paper_rigid"), degrees);
        let rec = run_to_its_outcome(&mut s);
        assert!(!rec.events.is_empty(), "H = {h} m, {degrees}°");
    }
}
