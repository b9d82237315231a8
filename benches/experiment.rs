//! The main job, `land` with no arguments: both paper landings, their
//! files, the figures, the animation and the report (the issue asks for
//! under 5 s on the 2-core machine, build aside).

use catland::experiment::{paper_scenario_loads, run_loading};
use criterion::{Criterion, criterion_group, criterion_main};

fn main_job(c: &mut Criterion) {
    let out = std::env::temp_dir().join(format!("catland-bench-{}", std::process::id()));
    let mut group = c.benchmark_group("land");
    group.sample_size(10);
    group.bench_function("paper_experiment", |b| {
        b.iter(|| run_loading(paper_scenario_loads(), &out).unwrap())
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&out);
}

criterion_group!(benches, main_job);
criterion_main!(benches);
