//! The shipped drops and both paper landings, old RK4 path beside the
//! adaptive default (README, *Integrator and step study*): wall time per
//! run under criterion, and before it one table (stderr) per scenario and
//! method (a fresh scenario per run): wall time per simulated second, real-time factor, the
//! controller's share (the semi-flat QP), the energy balance residual
//! relative to E₀, the outcome, and the largest event-time difference
//! from a reference run (RK4 at a tenth of the shipped step) with the
//! events that have no counterpart there. Then the parts of a flow
//! evaluation.

use std::path::Path;
use std::time::Instant;

use catland::experiment::lower_falls::load_named;
use catland::scenario::Scenario;
use catland_runtime::sim::record::{Discard, Recorder, event_difference};
use catland_runtime::sim::simulate::{ErrorNorm, Method};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};

/// `paper_deformable_0.5m`: the deformable landing `land` shows (the
/// shipped one from 0.5 m, its highest fall that lands); from 5 m it
/// crashes within 11 ms.
const SCENARIOS: [&str; 5] = [
    "drop_rigid",
    "drop_deformable",
    "paper_rigid",
    "paper_deformable",
    "paper_deformable_0.5m",
];

/// The paths compared: the old RK4 at 5e-5 s, the adaptive `Ark436` with
/// every speed's error alike (`Uniform`, the default until this stop) and
/// with the speeds' errors weighed by inertia (`Inertia`, the default),
/// each at its norm's default tolerance (1e-7, 1e-8).
fn methods() -> [(&'static str, Method, f64, ErrorNorm); 3] {
    let ark = (Method::Ark436, Method::Ark436.default_step());
    [
        ("rk4", Method::Rk4, 5e-5, ErrorNorm::Uniform),
        ("ark436", ark.0, ark.1, ErrorNorm::Uniform),
        ("inertia", ark.0, ark.1, ErrorNorm::Inertia),
    ]
}

fn load(name: &str, method: Method, step: f64, norm: ErrorNorm) -> Scenario {
    // `NAME_0.5m`: NAME from 0.5 m, as `land` runs its lower falls.
    let mut s = load_named(Path::new("scenarios"), name).unwrap();
    s.config.method = method;
    s.config.step = step;
    s.config.error_norm = norm;
    s.config.tolerance = norm.default_tolerance();
    s
}

fn report() {
    eprintln!(
        "\n{:<17} {:<7} {:>11} {:>8} {:>7} {:>10} {:>12} {:>11} {:>9}",
        "scenario",
        "method",
        "wall/sim s",
        "RTF",
        "QP",
        "residual",
        "outcome",
        "max |Δt|",
        "unmatched"
    );
    for name in SCENARIOS {
        let mut ref_events = Recorder::default();
        load(name, Method::Rk4, 5e-6, ErrorNorm::Uniform).run(&mut ref_events);
        for (label, method, step, norm) in methods() {
            let mut rec = Recorder::default();
            let (summary, _) = load(name, method, step, norm).run(&mut rec);
            let runs = 3;
            let mut walls = Vec::new();
            let mut control = 0.0;
            for _ in 0..runs {
                // A fresh scenario each run: the semi-flat controller
                // keeps its phase from one run to the next.
                let mut s = load(name, method, step, norm);
                let clock = Instant::now();
                let (summary, _) = s.run(&mut Discard);
                walls.push(clock.elapsed().as_secs_f64());
                control += summary.time_split.control / runs as f64;
            }
            walls.sort_by(f64::total_cmp);
            let wall = walls[runs / 2];
            let simulated = summary.duration.max(1e-12);
            let (dt, unmatched, missing) = event_difference(&rec.events, &ref_events.events);
            eprintln!(
                "{:<21} {:<7} {:>9.2} ms {:>8.0} {:>6.0}% {:>10.1e} {:>12} {:>9.1e} s {:>5}/{:<3}",
                name,
                label,
                1e3 * wall / simulated,
                simulated / wall,
                100.0 * control / wall,
                summary.energy_balance_residual / summary.energy_start,
                summary.outcome.name(),
                dt,
                unmatched,
                missing,
            );
        }
    }
    eprintln!(
        "(RTF = simulated s / wall s, median of 3; QP = the controller's share; \
         residual relative to E₀; Δt and unmatched (run/reference) against RK4 at 5e-6 s)\n"
    );
}

fn landings(c: &mut Criterion) {
    report();
    let mut group = c.benchmark_group("simulate");
    group.sample_size(10);
    for name in SCENARIOS {
        for (label, method, step, norm) in methods() {
            group.bench_function(format!("{name}/{label}"), |b| {
                b.iter_batched(
                    || load(name, method, step, norm),
                    |mut s| s.run(&mut Discard).0,
                    BatchSize::PerIteration,
                )
            });
        }
    }
    group.finish();
}

/// The parts of one flow evaluation with both rigid tips pivoting, to split
/// the cost of a step: dynamics (M̄, d_EOM), tip kinematics (three calls,
/// or the one sharing sines and cosines), the solve.
fn flow_parts(c: &mut Criterion) {
    use catland::models::cat7;
    use catland_runtime::Model;
    use catland_runtime::dynamics::constrained::{ConstraintRows, solve};
    use nalgebra::{SMatrix, SVector};
    let m = cat7::Model;
    let q = SVector::<f64, 8>::from([0.0, 0.2, 0.1, 0.3, 0.2, -0.2, -0.1, 0.2]);
    let qd = SVector::<f64, 8>::from([0.1, -0.3, 0.2, 0.5, -0.4, 0.3, 0.2, -0.1]);
    let tips = [0usize, 1];
    let mut group = c.benchmark_group("flow_parts");
    group.bench_function("mass_matrix_and_d_eom", |b| {
        b.iter(|| m.mass_matrix_and_d_eom(std::hint::black_box(&q), &qd))
    });
    group.bench_function("two_tip_kinematics", |b| {
        b.iter(|| {
            tips.map(|p| {
                (
                    m.point_position(p, std::hint::black_box(&q)),
                    m.point_jacobian(p, &q),
                    m.point_jdot_qd(p, &q, &qd),
                )
            })
        })
    });
    group.bench_function("two_tip_kinematics_shared", |b| {
        b.iter(|| tips.map(|p| m.point_kinematics(p, std::hint::black_box(&q), &qd)))
    });
    let (mass, d) = m.mass_matrix_and_d_eom(&q, &qd);
    let mut rows = ConstraintRows::<8>::empty();
    for p in tips {
        let j: SMatrix<f64, 2, 8> = m.point_jacobian(p, &q);
        rows.push(&j, &(-m.point_jdot_qd(p, &q, &qd)));
    }
    group.bench_function("solve_4_rows", |b| {
        b.iter(|| solve(std::hint::black_box(&mass), &d, &rows).unwrap())
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = landings, flow_parts
}
criterion_main!(benches);
