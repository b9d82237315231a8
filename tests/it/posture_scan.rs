//! `land scan`: the seeded posture scan draws the same postures for the
//! same seed, within its spread and the joint limits, runs each at every
//! height as the scenario itself would run, and says why it cannot scan a
//! scenario without a `Drop`.

use std::path::Path;

use catland::experiment::posture_scan::{ScanSample, ScanSpec, csv, ranked, scan, summary};
use catland::experiment::sweep::at_height;
use catland::scenario::{InitialSpec, Scenario, ScenarioSpec};
use catland_codegen::model::Angle;
use catland_runtime::sim::outcome::Outcome;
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
        // One run per height, in the scan's order of heights.
        let heights: Vec<f64> = s.runs.iter().map(|r| r.height).collect();
        assert_eq!(heights, [1.0, 0.1]);
        assert!((s.inclination - own.inclination).abs() <= spec.spread);
        for (name, angle) in &s.posture {
            let joint = info.joints.iter().find(|j| j.name == *name).unwrap();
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
    let one_metre = &own.runs[0];
    assert_eq!(one_metre.point.as_deref(), Some("front_knee"));
    assert!(one_metre.end < 0.05);
    let table = csv(&first);
    assert_eq!(table.lines().count(), 8);
    // One field per header column in every row (no comma inside a field).
    let columns = table.lines().next().unwrap().split(',').count();
    assert_eq!(columns, 1 + 5 + 1 + 2 * 2);
    assert!(
        table.lines().all(|l| l.split(',').count() == columns),
        "{table}"
    );
    let best = ranked(&first)[0].landed();
    assert!(first.iter().all(|s| s.landed() <= best));
    // The summary counts each height's own runs (the heights are not in
    // ascending order here).
    let text = summary("springs", &spec, &first);
    for h in [1.0, 0.1] {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("H = {h} m:")))
            .unwrap();
        for point in ["front_knee", "rear_knee", "nose", "rump"] {
            let n = first
                .iter()
                .flat_map(|s| &s.runs)
                .filter(|r| r.height == h && r.point.as_deref() == Some(point))
                .count();
            if n > 0 {
                assert!(line.contains(&format!("crashed ({point}) {n}")), "{line}");
            }
        }
    }
    // A drawn sample runs as its own posture does.
    let k = 3;
    let direct = run_directly(&scenario, &with_posture(&scenario.spec, &first[k]), 1.0);
    assert_eq!(first[k].runs[0].outcome, direct.name());
    if let Outcome::Crashed { point, t, .. } = &direct {
        assert_eq!(first[k].runs[0].point.as_ref(), Some(point));
        assert_eq!(first[k].runs[0].end, *t);
    }
}

/// The spec with the sample's touchdown, written here independently of
/// the scan's own code (so that a scan ignoring its draws would fail).
fn with_posture(spec: &ScenarioSpec, sample: &ScanSample) -> ScenarioSpec {
    let mut spec = spec.clone();
    let InitialSpec::Drop {
        posture,
        inclination,
        ..
    } = &mut spec.initial
    else {
        panic!("a Drop")
    };
    for (joint, angle) in posture.iter_mut() {
        *angle = Angle::Rad(sample.posture[joint]);
    }
    *inclination = Angle::Rad(sample.inclination);
    spec
}

fn run_directly(scenario: &Scenario, spec: &ScenarioSpec, height: f64) -> Outcome {
    let gravity = scenario.model.info().gravity;
    let mut direct = Scenario::from_spec(
        at_height(spec, height, gravity),
        "direct",
        Path::new("scenarios"),
    )
    .unwrap();
    direct.run(&mut Discard).0.outcome
}

/// A landing's row: its settle time, and as many fields as the header.
#[test]
fn a_landed_run_fills_its_row() {
    let scenario = springs(3.0);
    let spec = ScanSpec {
        samples: 0,
        seed: 1,
        spread: 0.1,
        heights: vec![0.1],
    };
    let found = scan(&scenario, &spec, false).unwrap();
    assert_eq!(found[0].runs[0].outcome, "landed");
    let table = csv(&found);
    let mut lines = table.lines();
    let columns = lines.next().unwrap().split(',').count();
    let row = lines.next().unwrap();
    assert_eq!(row.split(',').count(), columns, "{row}");
    assert!(row.ends_with(&format!(
        "landed,settled {:.3} s",
        found[0].runs[0].settle_time.unwrap()
    )));
}

/// The library refuses what the command line refuses.
#[test]
fn a_spread_or_height_out_of_range_is_an_error() {
    let scenario = springs(0.06);
    for (spread, heights) in [
        (0.0, vec![1.0]),
        (f64::NAN, vec![1.0]),
        (4.0, vec![1.0]),
        (0.1, vec![f64::NAN]),
        (0.1, vec![-1.0]),
    ] {
        let spec = ScanSpec {
            samples: 1,
            seed: 1,
            spread,
            heights,
        };
        let err = scan(&scenario, &spec, false).unwrap_err().to_string();
        assert!(err.contains("`scan`"), "{err}");
    }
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
    let (ran, _) = direct.run(&mut Discard);
    let run = &found[0].runs[0];
    assert_eq!(run.outcome, ran.outcome.name());
    match &ran.outcome {
        Outcome::Crashed { point, t, .. } => {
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
    // Refused before it is validated: a `PreLanding` whose height is wrong
    // is refused for not being a `Drop` (its search would run first).
    let dir = std::env::temp_dir().join(format!("catland-scan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let wrong = dir.join("wrong_height.ron");
    let text = std::fs::read_to_string("scenarios/paper_rigid.ron").unwrap();
    assert!(text.contains("height: 5.0,"));
    std::fs::write(&wrong, text.replace("height: 5.0,", "height: -1.0,")).unwrap();
    let out = land(&["scan", "--scenario", wrong.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("wrong_height.ron") && err.contains("`Drop`"),
        "{err}"
    );
    let out = land(&[
        "scan",
        "--scenario",
        wrong
            .to_str()
            .unwrap()
            .replace("wrong_height", "missing")
            .as_str(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("missing.ron"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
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
