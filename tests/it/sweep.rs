//! `land sweep`: one landing per (scenario, height), the contact speed
//! follows the height, and the table, JSON and figure are written.

use std::path::Path;

use catland::experiment::sweep::{at_height, csv, sweep, write};
use catland::scenario::{InitialSpec, Scenario};

#[test]
fn sweep_runs_each_height_and_writes_its_table() {
    let s = Scenario::load(Path::new("scenarios/drop_rigid.ron")).unwrap();
    let moved = at_height(&s.spec, 2.0, 9.81);
    match moved.initial {
        InitialSpec::Drop { velocity, .. } => {
            assert!((velocity.1 + (2.0f64 * 9.81 * 2.0).sqrt()).abs() < 1e-12)
        }
        _ => panic!("a drop"),
    }
    let mut short = s.spec.clone();
    short.duration = 0.2;
    let specs = vec![("drop_rigid".to_string(), short)];
    let points = sweep(&specs, &[0.0, 0.1], Path::new("scenarios"), false).unwrap();
    assert_eq!(points.len(), 2);
    assert_eq!(points[0].height, 0.0);
    assert!(points.iter().all(|p| p.surface == "rigid"));
    // Falling from higher hits harder.
    assert!(points[1].peak_joint_impulse > points[0].peak_joint_impulse);
    let table = csv(&points);
    assert_eq!(table.lines().count(), 3);
    assert!(table.starts_with("scenario,surface,solver,height_m,outcome,completed"));
    // A Hold drop has no semi-flat solve to compare; the impacts took energy.
    assert!(points.iter().all(|p| p.solver == "—"));
    assert!(points[1].impact_dissipated > points[0].impact_dissipated);
    assert!(points.iter().all(|p| !p.outcome.is_empty()));
    let dir = std::env::temp_dir().join(format!("catland-sweep-{}", std::process::id()));
    write(&points, &dir).unwrap();
    for f in ["sweep.csv", "sweep.json", "sweep.png", "sweep.svg"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A semi-flat scenario runs with both solves, side by side.
#[test]
fn a_semiflat_scenario_runs_with_both_solves() {
    let s = Scenario::load(Path::new("scenarios/stand_rigid_semiflat.ron")).unwrap();
    let mut short = s.spec.clone();
    short.duration = 0.1;
    let specs = vec![("stand".to_string(), short)];
    let points = sweep(&specs, &[0.0], Path::new("scenarios"), false).unwrap();
    let solvers: Vec<&str> = points.iter().map(|p| p.solver.as_str()).collect();
    assert_eq!(solvers, ["constrained", "paper"]);
}

/// The sweep searches the pre-landing once per (scenario, height) and
/// gives it to both solves: the paper solve's scenario built with the
/// constrained one's search is the one its own search builds.
#[test]
fn both_solves_land_from_the_same_searched_touchdown() {
    use catland::experiment::sweep::with_paper_solver;
    let s = Scenario::load(Path::new("scenarios/paper_rigid_rear_first.ron")).unwrap();
    let spec = at_height(&s.spec, 0.5, 9.81);
    let constrained = Scenario::from_spec(spec.clone(), "c", Path::new("scenarios")).unwrap();
    let paper = with_paper_solver(&spec).expect("a semi-flat scenario");
    let searched = Scenario::from_spec(paper.clone(), "p", Path::new("scenarios")).unwrap();
    let shared = Scenario::from_spec_with_prelanding(
        paper,
        "p",
        Path::new("scenarios"),
        constrained.prelanding.clone(),
    )
    .unwrap();
    assert_eq!(shared.q0, searched.q0);
    assert_eq!(shared.qd0, searched.qd0);
    assert_eq!(shared.prelanding, searched.prelanding);
    assert_ne!(shared.qd0, s.qd0, "the height changed the fall");
}

/// `land sweep` has searched each scenario it loaded at the scenario's own
/// height; at that height the sweep takes that search instead of running
/// it again, and lands exactly as a sweep that searches; at another
/// height it searches.
#[test]
fn the_sweep_reuses_the_search_of_the_loaded_scenario_at_its_height() {
    use catland::experiment::sweep::sweep_reusing;
    let text = std::fs::read_to_string("scenarios/paper_rigid_rear_first.ron")
        .unwrap()
        .replace("height: 5.0, // m, paper", "height: 0.25,")
        .replace("duration: 1.5,", "duration: 0.3,");
    let s = Scenario::parse(&text, "rear_first_0.25m", "r", Path::new("scenarios")).unwrap();
    let specs = vec![("r".to_string(), s.spec.clone())];
    let searched = vec![s.prelanding.clone()];
    assert!(searched[0].is_some());
    let base = Path::new("scenarios");
    let reused = sweep_reusing(&specs, &searched, &[0.25], base, false).unwrap();
    let fresh = sweep(&specs, &[0.25], base, false).unwrap();
    assert_eq!(csv(&reused), csv(&fresh));
    // Another height's search given as the scenario's own is taken at its
    // height (that is the reuse, and it changes the landing); at another
    // height it is not.
    let higher = at_height(&s.spec, 0.5, 9.81);
    let wrong = Scenario::from_spec(higher, "r", base)
        .unwrap()
        .prelanding
        .unwrap();
    let other = sweep_reusing(&specs, &[Some(wrong.clone())], &[0.3], base, false).unwrap();
    assert_eq!(
        csv(&other),
        csv(&sweep(&specs, &[0.3], base, false).unwrap())
    );
    let taken = sweep_reusing(&specs, &[Some(wrong)], &[0.25], base, false).unwrap();
    assert_ne!(csv(&taken), csv(&fresh));
}
