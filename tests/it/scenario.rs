//! Scenario files: the shipped ones load; bad input gets file, line:column,
//! field and expectation; `land simulate` exits non-zero on a failed run
//! and keeps its files.

use std::path::Path;

use super::common::land_command;
use catland::scenario::Scenario;

fn error(text: &str) -> String {
    match Scenario::parse(text, "bad.ron", "bad", Path::new(".")) {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

const GOOD: &str = r#"Scenario(
    model: "cat7",
    initial: Drop(clearance: 0.05, posture: {"qw": Deg(0.0), "qft": Deg(0.0), "qfs": Deg(0.0), "qbt": Deg(0.0), "qbs": Deg(0.0)}),
    ground: Rigid(restitution: 0.05, bounce_threshold: 0.05),
    controller: Hold,
    duration: 0.5,
)"#;

#[test]
fn shipped_scenarios_load() {
    let mut names: Vec<_> = std::fs::read_dir("scenarios")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    names.sort();
    assert!(names.len() >= 10, "{names:?}");
    for path in names {
        Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    }
    Scenario::parse(GOOD, "good.ron", "good", Path::new(".")).unwrap();
}

/// The integrator's tolerance defaults to its error norm's (1e-8 under
/// the default `Inertia`, 1e-7 under `Uniform`); a given one is kept, and
/// a bad one is still an error.
#[test]
fn the_tolerance_defaults_to_the_error_norms() {
    use catland_runtime::sim::simulate::ErrorNorm;
    let with = |integrator: &str| {
        let text = GOOD.replace(
            "duration: 0.5,",
            &format!("duration: 0.5, integrator: {integrator},"),
        );
        let s = Scenario::parse(&text, "good.ron", "good", Path::new(".")).unwrap();
        (s.config.error_norm, s.config.tolerance)
    };
    let plain = Scenario::parse(GOOD, "good.ron", "good", Path::new(".")).unwrap();
    assert_eq!(
        (plain.config.error_norm, plain.config.tolerance),
        (ErrorNorm::Inertia, 1e-8)
    );
    assert_eq!(with("(error_norm: Uniform)"), (ErrorNorm::Uniform, 1e-7));
    assert_eq!(with("(error_norm: Inertia)"), (ErrorNorm::Inertia, 1e-8));
    assert_eq!(
        with("(error_norm: Uniform, tolerance: 3e-8)"),
        (ErrorNorm::Uniform, 3e-8)
    );
    assert_eq!(with("(tolerance: 1e-6)"), (ErrorNorm::Inertia, 1e-6));
    let bad = error(&GOOD.replace(
        "duration: 0.5,",
        "duration: 0.5, integrator: (tolerance: -1.0),",
    ));
    assert!(bad.contains("integrator.tolerance"), "{bad}");
}

#[test]
fn bad_scenarios_say_where_and_what() {
    let cases = [
        (
            GOOD.replace("cat7", "dog9"),
            "bad.ron:2:5: `model`: unknown model `dog9`",
        ),
        (
            GOOD.replace("restitution: 0.05", "restitution: 1.5"),
            "`ground.restitution`: expected a restitution coefficient in [0, 1], found 1.5",
        ),
        (
            GOOD.replace("duration: 0.5", "duration: -1.0"),
            "`duration`: expected a positive number",
        ),
        (
            GOOD.replace("\"qbs\": Deg(0.0)", "\"qxx\": Deg(0.0)"),
            "`initial.posture`: unknown joint `qxx`",
        ),
        (
            GOOD.replace(", \"qbs\": Deg(0.0)", ""),
            "missing joint `qbs`",
        ),
        (
            GOOD.replace("\"qfs\": Deg(0.0)", "\"qfs\": Deg(170.0)"),
            "joint `qfs` starts at 2.9671 rad, outside its limits",
        ),
        (
            GOOD.replace("controller: Hold", "controller: Hold, speed: 3"),
            "bad.ron",
        ),
        (
            GOOD.replace(
                "duration: 0.5,",
                "duration: 0.5, integrator: (step: 1e-4, event_tolerance: 1e-3),",
            ),
            "`integrator.event_tolerance`: expected a tolerance below the step",
        ),
        (
            GOOD.replace(
                "duration: 0.5,",
                "duration: 0.5, integrator: (step: 1e-2, event_tolerance: 1e-20),",
            ),
            "`integrator.event_tolerance`: expected a tolerance of at least 3.6e-17 s",
        ),
        (
            GOOD.replace("model: \"cat7\"", "model: \"pendulum2\""),
            "`Drop` needs a floating base",
        ),
        (
            GOOD.replace("controller: Hold", "controller: Replay(\"nope.csv\")"),
            "`controller`: cannot read ./nope.csv",
        ),
        (
            GOOD.replace(
                "Rigid(restitution: 0.05, bounce_threshold: 0.05)",
                "Deformable(stiffness: 0.0, exponent: 1.0, damping: 20.0, damping_depth: 0.01)",
            ),
            "`ground.stiffness`: expected a positive number, found 0",
        ),
        (
            GOOD.replace(
                "controller: Hold",
                "controller: SemiFlat(phases: [(name: \"a\", goals: [])], \
                 config: (predict_touchdown: Some(-0.01)))",
            ),
            "`controller.config.predict_touchdown`: expected a non-negative height in m, found -0.01",
        ),
        (
            GOOD.replace(
                "bounce_threshold: 0.05)",
                "bounce_threshold: 0.05, jam_force: -1.0)",
            ),
            "`ground.jam_force`: expected a positive number, found -1",
        ),
        (
            GOOD.replace(
                "initial: Drop(clearance: 0.05, posture: {\"qw\": Deg(0.0), \"qft\": Deg(0.0), \"qfs\": Deg(0.0), \"qbt\": Deg(0.0), \"qbs\": Deg(0.0)})",
                "initial: PreLanding((posture: {}, height: 1.0, inclination_range: (Deg(-40.0), Deg(40.0)), search: Posture((horizon_tolerance: 0.0))))",
            ),
            "`initial.search.horizon_tolerance`: expected a positive number, found 0",
        ),
        (
            GOOD.replace(
                "initial: Drop(clearance: 0.05, posture: {\"qw\": Deg(0.0), \"qft\": Deg(0.0), \"qfs\": Deg(0.0), \"qbt\": Deg(0.0), \"qbs\": Deg(0.0)})",
                "initial: PreLanding((posture: {}, height: 1.0, inclination_range: (Deg(-40.0), Deg(40.0)), search: Posture((robustness: Some((inclination_errors: [Deg(10.0)], screen: Some(-0.5)))))))",
            ),
            "`initial.search.robustness.screen`: expected a positive number, found -0.5",
        ),
        (
            GOOD.replace(
                "initial: Drop(clearance: 0.05, posture: {\"qw\": Deg(0.0), \"qft\": Deg(0.0), \"qfs\": Deg(0.0), \"qbt\": Deg(0.0), \"qbs\": Deg(0.0)})",
                "initial: PreLanding((posture: {}, height: 1.0, inclination_range: (Deg(-40.0), Deg(40.0)), search: Posture((robustness: Some((inclination_errors: [Deg(10.0)], settled_for: Some(0.0)))))))",
            ),
            "`initial.search.robustness.settled_for`: expected a positive number, found 0",
        ),
        (
            GOOD.replace(
                "initial: Drop(clearance: 0.05, posture: {\"qw\": Deg(0.0), \"qft\": Deg(0.0), \"qfs\": Deg(0.0), \"qbt\": Deg(0.0), \"qbs\": Deg(0.0)})",
                "initial: PreLanding((posture: {}, height: 1.0, inclination_range: (Deg(-40.0), Deg(40.0)), search: Posture((robustness: Some((inclination_errors: [Deg(10.0)], draw_up_to: Some(-1.0)))))))",
            ),
            "`initial.search.robustness.draw_up_to`: expected a positive number, found -1",
        ),
        (
            GOOD.replace(
                "initial: Drop(clearance: 0.05, posture: {\"qw\": Deg(0.0), \"qft\": Deg(0.0), \"qfs\": Deg(0.0), \"qbt\": Deg(0.0), \"qbs\": Deg(0.0)})",
                "initial: PreLanding((posture: {}, height: 1.0, inclination_range: (Deg(-40.0), Deg(40.0)), search: Posture((robustness: Some((inclination_errors: []))))))",
            ),
            "`initial.search.robustness.inclination_errors`: expected at least one inclination error",
        ),
        (
            GOOD.replace(
                "controller: Hold",
                "controller: SemiFlat(phases: [(name: \"a\", goals: [(when: Contacts(closed: [\"nose\"]), \
                 quantity: Joint(joint: \"qw\"), target: 0.0, law: Rate())])])",
            ),
            "`nose` is not a contact tip",
        ),
        (
            GOOD.replace(
                "controller: Hold",
                "controller: SemiFlat(phases: [(name: \"a\", goals: [(when: Contacts(), \
                 quantity: Joint(joint: \"qw\"), target: 0.0, law: Rate())])])",
            ),
            "`when: Contacts` names no tip",
        ),
        (
            GOOD.replace(
                "duration: 0.5",
                "duration: 0.5, highest_landing: [1.0, -0.5]",
            ),
            "`highest_landing[1]`: expected a positive number",
        ),
        (
            GOOD.replace(
                "controller: Hold",
                "controller: SemiFlat(phases: [(name: \"a\", goals: [], hold_posture: true), \
                 (name: \"b\", start: Calm(speed: 0.0, time: 0.2), goals: [])])",
            ),
            "speed must be positive",
        ),
        (
            GOOD.replace(
                "controller: Hold",
                "controller: SemiFlat(phases: [(name: \"a\", goals: []), \
                 (name: \"b\", start: Calm(speed: 0.3, time: -1.0), goals: [])])",
            ),
            "time non-negative",
        ),
        (
            GOOD.replace(
                "duration: 0.5",
                "duration: 0.5, highest_landing: [0.5, 1.0]",
            ),
            "`highest_landing[1]`: expected the heights highest first, found 1 after 0.5",
        ),
    ];
    for (text, expected) in cases {
        let e = error(&text);
        assert!(e.contains(expected), "`{e}` lacks `{expected}`");
    }
    assert!(
        error("Scenario(model: \"cat7\"").starts_with("bad.ron:1:"),
        "syntax errors have a position"
    );
}

#[test]
fn simulate_writes_its_files_and_a_failed_run_keeps_them() {
    let dir = std::env::temp_dir().join(format!("catland-sim-{}", std::process::id()));
    let out = land_command()
        .args([
            "simulate",
            "--scenario",
            "scenarios/pendulum_stop.ron",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["completed"], true);
    assert!(summary["events"]["stop_reached"].as_u64().unwrap() >= 1);
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header[..3], ["t", "q_q1", "q_q2"]);
    assert!(csv.lines().count() > 1000);
    assert!(!csv.contains("NaN") && !csv.contains("inf"));
    // A crash: non-zero exit, the reason, the files up to the failure.
    let crash = dir.join("crash.ron");
    std::fs::write(
        &crash,
        GOOD.replace("clearance: 0.05", "clearance: 0.3")
            .replace("\"qw\": Deg(0.0)", "\"qw\": Deg(20.0)")
            .replace("\"qfs\": Deg(0.0)", "\"qfs\": Deg(20.0)")
            .replace("\"qbs\": Deg(0.0)", "\"qbs\": Deg(-20.0)")
            .replace("duration: 0.5", "duration: 2.0"),
    )
    .unwrap();
    let out_dir = dir.join("crash");
    let out = land_command()
        .args(["simulate", "--scenario"])
        .arg(&crash)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("crash at t =") && !stderr.contains("panicked"),
        "{stderr}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["completed"], false);
    assert_eq!(summary["crashed"], true);
    let events = std::fs::read_to_string(out_dir.join("events.jsonl")).unwrap();
    assert!(events.lines().last().unwrap().contains("\"crash\""));
    let rows = std::fs::read_to_string(out_dir.join("timeseries.csv"))
        .unwrap()
        .lines()
        .count();
    assert!(rows > 100, "{rows} rows");
    // Bad input: a clear error, no files.
    let out = land_command()
        .args(["simulate", "--scenario", "models/cat7.ron"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.starts_with("error: models/cat7.ron:"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
