//! The main job's landing (`scenarios/paper_rigid.ron`: both pairs at once
//! after the posture search, the constrained semi-flat solve with rest
//! goals) lands on rigid ground from every height up to 5 m, and still
//! with less friction and with a horizontal velocity at contact; the
//! paper's rear-first order crashes (README, "How the cat lands").

use std::path::Path;

use catland::scenario::Scenario;
use catland_runtime::sim::outcome::Outcome;
use catland_runtime::sim::record::Recorder;

fn run(edit: impl Fn(String) -> String, name: &str) -> Outcome {
    let text = edit(std::fs::read_to_string(format!("scenarios/{name}.ron")).unwrap());
    let mut s = Scenario::parse(&text, name, name, Path::new("scenarios"))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut rec = Recorder::default();
    let (summary, error) = s.run(&mut rec);
    if let Some(e) = &error {
        assert!(matches!(summary.outcome, Outcome::Crashed { .. }), "{e}");
    }
    let relative = summary.energy_balance_residual.abs() / summary.energy_start;
    assert!(relative < 1e-6, "balance {relative:e}");
    summary.outcome
}

fn height(h: f64) -> impl Fn(String) -> String {
    move |t| t.replace("height: 5.0, // m, paper", &format!("height: {h},"))
}

#[test]
fn the_cat_lands_on_rigid_ground_from_every_height() {
    for h in [0.1, 1.0, 5.0] {
        let outcome = run(height(h), "paper_rigid");
        match outcome {
            Outcome::Landed { settle_time, .. } => assert!(settle_time < 0.5, "H = {h}"),
            other => panic!("H = {h} m: {other:?}"),
        }
    }
}

#[test]
fn it_still_lands_with_less_friction_and_a_horizontal_velocity() {
    let mu = |t: String| {
        height(1.0)(t).replace(
            "friction: Coulomb(0.8), // ours: rubber on a hard floor",
            "friction: Coulomb(0.5),",
        )
    };
    assert!(matches!(run(mu, "paper_rigid"), Outcome::Landed { .. }));
    let sideways =
        |t: String| height(1.0)(t).replace("height: 1,", "height: 1, horizontal_speed: 0.5,");
    assert!(matches!(
        run(sideways, "paper_rigid"),
        Outcome::Landed { .. }
    ));
}

#[test]
fn the_paper_order_from_5_m_crashes() {
    let outcome = run(|t| t, "paper_rigid_rear_first");
    assert!(matches!(outcome, Outcome::Crashed { .. }), "{outcome:?}");
}
