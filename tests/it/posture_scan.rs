//! `land scan`: the seeded posture scan draws the same postures for the
//! same seed, within its spread and the joint limits, runs each at every
//! height as the scenario itself would run, and says why it cannot scan a
//! scenario without a `Drop`.

use std::path::Path;

use catland::experiment::posture_scan::{ScanSpec, csv, ranked, scan};
use catland::experiment::sweep::at_height;
use catland::scenario::Scenario;
use catland_runtime::sim::record::Discard;

use crate::common::land;

fn springs(duration: f64) -> Scenario {
    let mut s = Scenario::load(Path::new("scenarios/paper_deformable.ron")).unwrap();
    s.spec.duration = duration;
    s
}

#[test]
fn a_scan_is_reproducible_and_keeps_within_its_spread_and_the_limits() {
    let scenario = springs(0.06);
    let spec = ScanSpec {
        samples: 6,
        seed: 7,
        spread: 20f64.to_radians(),
        heights: vec![1.0, 0.1],
    };
    let first = scan(&scenario, &spec, false).unwrap();
    let again = scan(&scenario, &spec, false).unwrap();
    assert_eq!(first, again, "the same seed, the same scan");
    let other = scan(
        &scenario,
        &ScanSpec {
            seed: 8,
            ..spec.clone()
        },
        false,
    )
    .unwrap();
    assert_ne!(
        first[1].posture, other[1].posture,
        "another seed, other postures"
    );
    assert_eq!(first.len(), 7);
    let own = &first[0];
    let info = scenario.model.info();
    for s in &first {
        // The runs in height order, one per height.
        let heights: Vec<f64> = s.runs.iter().map(|r| r.height).collect();
        assert_eq!(heights, [0.1, 1.0]);
        assert!((s.inclination - own.inclination).abs() <= spec.spread);
        for (name, angle) in &s.posture {
            let joint = info.joints.iter().find(|j| &j.name == name).unwrap();
            assert!(
                *angle >= joint.lower - 1e-12 && *angle <= joint.upper + 1e-12,
                "{name}"
            );
            assert!(
                (angle - own.posture[name]).abs() <= spec.spread + 1e-12,
                "{name}"
            );
        }
    }
    // Sample 0 is the file's own touchdown: its front knee hits from 1 m
    // within the first compression (README, "How the cat lands").
    let qfs = own.posture["qfs"];
    assert!((qfs - (-10f64).to_radians()).abs() < 1e-12);
    let one_metre = &own.runs[1];
    assert_eq!(one_metre.point.as_deref(), Some("front_knee"));
    assert!(one_metre.end < 0.05);
    assert_eq!(csv(&first).lines().count(), 8);
    assert_eq!(ranked(&first).len(), 7);
}

/// A scanned run is the scenario's own run at that height.
#[test]
fn sample_zero_runs_as_the_scenario_does() {
    let scenario = springs(0.06);
    let spec = ScanSpec {
        samples: 0,
        seed: 1,
        spread: 0.1,
        heights: vec![1.0],
    };
    let found = scan(&scenario, &spec, false).unwrap();
    let mut direct = Scenario::from_spec(
        at_height(&scenario.spec, 1.0, scenario.model.info().gravity),
        "direct",
        Path::new("scenarios"),
    )
    .unwrap();
    let (summary, _) = direct.run(&mut Discard);
    let run = &found[0].runs[0];
    assert_eq!(run.outcome, summary.outcome.name());
    match &summary.outcome {
        catland_runtime::sim::outcome::Outcome::Crashed { point, t, .. } => {
            assert_eq!(run.point.as_ref(), Some(point));
            assert_eq!(run.end, *t);
        }
        other => panic!("the 1 m run crashes, got {other:?}"),
    }
}

#[test]
fn a_scan_needs_a_drop_and_a_positive_spread() {
    let out = land(&[
        "scan",
        "--scenario",
        "scenarios/paper_rigid.ron",
        "--samples",
        "1",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("scenarios/paper_rigid.ron") && err.contains("`Drop`"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let out = land(&[
        "scan",
        "--scenario",
        "scenarios/paper_deformable.ron",
        "--spread",
        "0",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--spread"), "{err}");
}
