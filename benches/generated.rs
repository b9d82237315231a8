//! Generated code against the interpreter, on cat7 (issue #2 asks ≥ 10×).
//!
//! `cargo bench --bench generated`; the ratio is the interpreted time over the
//! generated time of the same group, measured in one run. Two forms of
//! "M̄ + d_EOM": the two separate functions, and the combined
//! `mass_matrix_and_d_eom` that shares sines and cosines (what a simulation
//! step calls); the interpreter runs the same two forms on its tapes.

use catland::models::cat7;
use catland_codegen::{Interpreter, Model};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::SVector;
use std::hint::black_box;

fn state() -> (SVector<f64, 8>, SVector<f64, 8>) {
    let q = SVector::from([0.1, 0.5, 0.3, 1.2, -0.4, 0.6, 0.3, -0.8]);
    let qd = SVector::from([0.6, -9.0, 0.5, 0.0, 6.2, 6.2, -6.2, 6.2]);
    (q, qd)
}

fn interpreter() -> Interpreter {
    let src = catland::generated_source("cat7").expect("cat7 is generated");
    // With the generated code's sines and cosines: the ratio is the code's.
    Interpreter::new(Model::parse(src, "models/cat7.ron").expect("cat7 is valid"))
        .with_trig(catland::cli::interpreted::RUNTIME_TRIG)
}

fn mass_matrix_and_d_eom(c: &mut Criterion) {
    let (q, qd) = state();
    let interp = interpreter();
    let (mm, de) = (
        interp.function_index("mass_matrix").unwrap(),
        interp.function_index("d_eom").unwrap(),
    );
    let mut g = c.benchmark_group("cat7 mass_matrix + d_eom");
    g.bench_function("generated", |b| {
        b.iter(|| {
            let q = black_box(&q);
            (cat7::mass_matrix(q), cat7::d_eom(q, black_box(&qd)))
        })
    });
    // The interpreter reuses its buffers (no allocation per call).
    let (mut regs, mut m_out, mut d_out) = (Vec::new(), Vec::new(), Vec::new());
    g.bench_function("interpreted", |b| {
        b.iter(|| {
            let (q, qd) = (black_box(q.as_slice()), black_box(qd.as_slice()));
            interp.evaluate_into(mm, q, qd, &mut regs, &mut m_out);
            interp.evaluate_into(de, q, qd, &mut regs, &mut d_out);
            (m_out[3], d_out[5])
        })
    });
    g.finish();
    let both = interp.function_index("mass_matrix_and_d_eom").unwrap();
    let mut g = c.benchmark_group("cat7 mass_matrix_and_d_eom");
    g.bench_function("generated", |b| {
        b.iter(|| cat7::mass_matrix_and_d_eom(black_box(&q), black_box(&qd)))
    });
    let (mut regs, mut out) = (Vec::new(), Vec::new());
    g.bench_function("interpreted", |b| {
        b.iter(|| {
            interp.evaluate_into(
                both,
                black_box(q.as_slice()),
                black_box(qd.as_slice()),
                &mut regs,
                &mut out,
            );
            out[3]
        })
    });
    g.finish();
}

fn point_jacobians(c: &mut Criterion) {
    use catland_runtime::Model as _;
    let (q, _) = state();
    let interp = interpreter();
    let names: Vec<usize> = cat7::INFO
        .points
        .iter()
        .map(|p| {
            interp
                .function_index(&format!("{}_jacobian", p.name))
                .unwrap()
        })
        .collect();
    let model = cat7::Model;
    let mut g = c.benchmark_group("cat7 point jacobians");
    g.bench_function("generated", |b| {
        b.iter(|| {
            let q = black_box(&q);
            (0..cat7::INFO.points.len())
                .map(|i| model.point_jacobian(i, q))
                .fold(0.0, |acc, j| acc + j[(1, 2)])
        })
    });
    let (mut regs, mut out) = (Vec::new(), Vec::new());
    g.bench_function("interpreted", |b| {
        b.iter(|| {
            let q = black_box(q.as_slice());
            names.iter().fold(0.0, |acc, &i| {
                interp.evaluate_into(i, q, &[], &mut regs, &mut out);
                acc + out[10]
            })
        })
    });
    g.finish();
}

/// cat7's six absolute angles, formed as its generated code forms them.
fn absolute_angles(q: &SVector<f64, 8>) -> [f64; 6] {
    let waist = q[2] + q[3];
    let front = q[2] + q[4];
    let back = waist + q[6];
    [q[2], waist, front, front + q[5], back, back + q[7]]
}

/// The six `sin_cos` calls of cat7's `mass_matrix_and_d_eom` (one per
/// absolute angle) alone, beside the whole function: the share a
/// vectorised sine and cosine could at most save (issue 11).
fn trigonometry(c: &mut Criterion) {
    let (q, qd) = state();
    let mut g = c.benchmark_group("cat7 trigonometry");
    g.bench_function("six_sin_cos", |b| {
        b.iter(|| absolute_angles(black_box(&q)).map(f64::sin_cos))
    });
    g.bench_function("six_sin_cos_libm", |b| {
        // What the generated code calls (`numerics::trig`, libm's kernels).
        b.iter(|| absolute_angles(black_box(&q)).map(catland_runtime::numerics::trig::sin_cos))
    });
    #[cfg(target_os = "linux")]
    g.bench_function("six_sincos_glibc", |b| {
        // glibc's fused sincos (one range reduction per angle), for
        // comparison only.
        unsafe extern "C" {
            fn sincos(x: f64, s: *mut f64, c: *mut f64);
        }
        b.iter(|| {
            absolute_angles(black_box(&q)).map(|a| {
                let (mut s, mut c) = (0.0, 0.0);
                // SAFETY: glibc's sincos writes one f64 through each pointer.
                unsafe { sincos(a, &mut s, &mut c) };
                (s, c)
            })
        })
    });
    g.bench_function("mass_matrix_and_d_eom", |b| {
        b.iter(|| cat7::mass_matrix_and_d_eom(black_box(&q), black_box(&qd)))
    });
    g.finish();
}

criterion_group!(
    benches,
    mass_matrix_and_d_eom,
    point_jacobians,
    trigonometry
);
criterion_main!(benches);
