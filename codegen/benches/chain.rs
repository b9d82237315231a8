//! Generation time and generated-code size for planar chains of 2…30 links.
//!
//! `cargo bench -p catland-codegen --bench chain`. Sizes and operation counts
//! are printed once per chain (they do not depend on timing).

use catland_codegen::Tmt;
use catland_codegen::chain::chain;
use catland_codegen::emit::{self, Config};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;

const LINKS: [usize; 6] = [2, 5, 10, 15, 20, 30];

fn generate(links: usize) -> String {
    let model = chain(links);
    let tmt = Tmt::build(&model);
    emit::model_file(&model, &tmt, &Config::default())
}

fn sizes() {
    println!("links  dof  graph_nodes  mass_matrix_ops  d_eom_ops  code_bytes  code_lines");
    for n in LINKS {
        let model = chain(n);
        let tmt = Tmt::build(&model);
        let ops = |name: &str| tmt.operation_count(tmt.function(name).unwrap()).total();
        let code = emit::model_file(&model, &tmt, &Config::default());
        println!(
            "{n:>5}  {:>3}  {:>11}  {:>15}  {:>9}  {:>10}  {:>10}",
            model.dof(),
            tmt.graph.len(),
            ops("mass_matrix"),
            ops("d_eom"),
            code.len(),
            code.lines().count()
        );
    }
}

fn generation(c: &mut Criterion) {
    sizes();
    let mut g = c.benchmark_group("generate chain");
    g.sample_size(10);
    for n in LINKS {
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            b.iter(|| generate(black_box(n)))
        });
    }
    g.finish();
}

criterion_group!(benches, generation);
criterion_main!(benches);
