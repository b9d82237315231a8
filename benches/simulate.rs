//! One simulated second of the passive drop on each ground (the shipped
//! scenarios), wall time per run; the real-time factor is 1 s / that time.

use std::path::Path;

use catland::scenario::Scenario;
use catland_runtime::sim::record::Discard;
use criterion::{Criterion, criterion_group, criterion_main};

fn drop_one_second(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulate_1s");
    group.sample_size(10);
    for name in ["drop_rigid", "drop_deformable"] {
        let mut s = Scenario::load(Path::new(&format!("scenarios/{name}.ron"))).unwrap();
        group.bench_function(name, |b| {
            b.iter(|| {
                let (summary, error) = s.run(&mut Discard);
                assert!(error.is_none());
                summary
            })
        });
    }
    group.finish();
}

criterion_group!(benches, drop_one_second);

/// The parts of one flow evaluation with both rigid tips pivoting, to split
/// the cost of a step: dynamics (M̄, d_EOM), tip kinematics, the solve.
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

criterion_group!(parts, flow_parts);
criterion_main!(benches, parts);
