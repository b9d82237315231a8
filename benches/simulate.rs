//! One simulated second of the passive drop on each ground (the shipped
//! scenarios), wall time per run; the real-time factor is 1 s / that time.

use std::path::Path;

use catland::scenario::Scenario;
use catland_runtime::record::Discard;
use criterion::{Criterion, criterion_group, criterion_main};

fn drop_one_second(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulate_1s");
    group.sample_size(10);
    for name in ["drop_rigid", "drop_deformable"] {
        let mut s = Scenario::load(Path::new(&format!("scenarios/{name}.ron"))).unwrap();
        group.bench_function(name, |b| {
            b.iter(|| {
                let (summary, error) = s.model.simulate(
                    &s.q0,
                    &s.qd0,
                    &s.config,
                    s.surface.as_deref(),
                    s.controller.as_mut(),
                    &mut Discard,
                );
                assert!(error.is_none());
                summary
            })
        });
    }
    group.finish();
}

criterion_group!(benches, drop_one_second);
criterion_main!(benches);
