//! The experiment's jobs as a user runs them, build aside:
//! - `land/paper_experiment`: `land` with no arguments, both paper
//!   landings, their files, the figures, the animation and the report
//!   (issue 11 asks for under 0.5 s on the 2-core machine);
//! - `land/sweep_8_heights_2_grounds`: `land sweep --heights
//!   0.05,0.1,0.25,0.5,1,2,3,5 --scenario scenarios/paper_rigid.ron
//!   --scenario scenarios/paper_deformable.ron`, 32 landings with both
//!   solves, its table and figure (issue 11: under 2 s).

use std::path::Path;

use catland::experiment::sweep::{sweep_reusing, write};
use catland::experiment::{paper_scenario_loads, run_loading};
use catland::scenario::Scenario;
use criterion::{Criterion, criterion_group, criterion_main};

const SWEEP_HEIGHTS: [f64; 8] = [0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 3.0, 5.0];

/// What `land sweep` does with its scenario files: read them (each
/// searched at its own height), then sweep, reusing those searches.
fn sweep_job(out: &Path) {
    use rayon::prelude::*;
    let scenarios: Vec<Scenario> = [
        "scenarios/paper_rigid.ron",
        "scenarios/paper_deformable.ron",
    ]
    .par_iter()
    .map(|p| Scenario::load(Path::new(p)).unwrap())
    .collect();
    let searched: Vec<_> = scenarios.iter().map(|s| s.prelanding.clone()).collect();
    let specs: Vec<_> = scenarios.into_iter().map(|s| (s.name, s.spec)).collect();
    let points = sweep_reusing(
        &specs,
        &searched,
        &SWEEP_HEIGHTS,
        Path::new("scenarios"),
        false,
    )
    .unwrap();
    assert_eq!(points.len(), 32);
    write(&points, out).unwrap();
}

fn main_job(c: &mut Criterion) {
    let out = std::env::temp_dir().join(format!("catland-bench-{}", std::process::id()));
    let mut group = c.benchmark_group("land");
    group.sample_size(10);
    group.bench_function("paper_experiment", |b| {
        b.iter(|| run_loading(paper_scenario_loads(), &out).unwrap())
    });
    group.bench_function("sweep_8_heights_2_grounds", |b| {
        b.iter(|| sweep_job(&out.join("sweep")))
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&out);
}

criterion_group!(benches, main_job);
criterion_main!(benches);
