//! Time per semi-flat update on cat7 (SPEC.md §7): the constrained solve
//! (the default) beside the paper solve (Eq. 9 with clamp-and-drop), in
//! single contact (rear tip pivoting) and double contact (both tips), each
//! with a goal set it can meet (the joints held still, the goals of
//! `scenarios/stand_rigid_semiflat.ron`) and with the paper's goals of
//! `scenarios/paper_rigid.ron`, which the limits do not allow. The state is
//! the stance of `stand_rigid_semiflat.ron`, joints moving.

use std::path::Path;

use catland::models::cat7;
use catland::scenario::{ControllerSpec, Scenario};
use catland_runtime::Model;
use catland_runtime::control::constrained;
use catland_runtime::control::goals::{Goal, GoalSpec, Law, Quantity, TipContact, resolve_all};
use catland_runtime::control::semiflat::{Problem, SemiFlatConfig, Solver, solve_update};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::SVector;

/// (name, contacts, goals)
type Case<'a> = (&'a str, &'a [(usize, TipContact)], Vec<Goal>);

fn phase_goals(file: &str, phase: usize) -> Vec<GoalSpec> {
    let s = Scenario::load(Path::new(file)).unwrap();
    match &s.spec.controller {
        ControllerSpec::SemiFlat { phases, .. } => phases[phase].goals.clone(),
        _ => panic!("{file}: not a semi-flat scenario"),
    }
}

fn updates(c: &mut Criterion) {
    let model = cat7::Model;
    let info = model.info();
    let stance = Scenario::load(Path::new("scenarios/stand_rigid_semiflat.ron")).unwrap();
    let q = SVector::<f64, 8>::from_column_slice(&stance.q0);
    let qd = SVector::<f64, 8>::from([0.0, 0.0, 0.0, 0.5, -0.3, 0.2, 0.1, -0.4]);
    let rear = info.point_index("rear_tip").unwrap();
    let front = info.point_index("front_tip").unwrap();
    let still: Vec<GoalSpec> = info
        .joints
        .iter()
        .map(|j| GoalSpec {
            name: Some(format!("{} still", j.name)),
            quantity: Quantity::Joint {
                joint: j.name.into(),
            },
            target: 0.0,
            law: Law::rate(None),
            when: Default::default(),
            relative: false,
        })
        .collect();
    let resolve = |specs: &[GoalSpec]| -> Vec<Goal> { resolve_all(specs, info).unwrap() };
    let single = [(rear, TipContact::Pivot), (front, TipContact::Open)];
    let double = [(rear, TipContact::Pivot), (front, TipContact::Pivot)];
    let cases: [Case; 4] = [
        ("single_hold", &single, resolve(&still)),
        (
            "single_paper_goals",
            &single,
            // The paper's goal sets: the rear-first landing's two phases
            // (paper_rigid.ron has one phase for both pairs now).
            resolve(&phase_goals("scenarios/paper_rigid_rear_first.ron", 0)),
        ),
        (
            "double_feasible",
            &double,
            resolve(&phase_goals("scenarios/stand_rigid_semiflat.ron", 0)),
        ),
        (
            "double_paper_goals",
            &double,
            resolve(&phase_goals("scenarios/paper_rigid_rear_first.ron", 1)),
        ),
    ];
    let config = SemiFlatConfig::default();
    let Solver::Constrained(options) = config.solver else {
        unreachable!("the default is the constrained solve")
    };
    let mut group = c.benchmark_group("semiflat_update");
    for (name, contacts, goals) in &cases {
        let problem = Problem {
            t: 0.0,
            q: &q,
            qd: &qd,
            contacts,
            held: &[],
            goals,
            level: 0.0,
            ground: None,
        };
        let s = constrained::solve_update(&model, &problem, &[], &config, &options).unwrap();
        let r = &s.record;
        eprintln!(
            "{name}: constrained: {} of {} goals met, {} interior-point solves, exact {}",
            r.active.len(),
            r.goals.len(),
            r.solves,
            r.qp.as_ref().unwrap().exact
        );
        let paper = solve_update(&model, &problem, &config).unwrap();
        eprintln!(
            "{name}: paper: {} met, {} dropped, {} clamped",
            paper.record.active.len(),
            paper.record.dropped.len(),
            paper.record.clamped.len()
        );
        group.bench_function(format!("constrained/{name}"), |b| {
            b.iter(|| {
                constrained::solve_update(
                    &model,
                    std::hint::black_box(&problem),
                    &[],
                    &config,
                    &options,
                )
                .unwrap()
            })
        });
        group.bench_function(format!("paper/{name}"), |b| {
            b.iter(|| solve_update(&model, std::hint::black_box(&problem), &config).unwrap())
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = updates
}
criterion_main!(benches);
