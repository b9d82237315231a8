//! Paper Eq. (1) on cat7: closed contacts hold, and the multipliers are the
//! ground forces (Newton's law for the centre of mass closes).

use catland::models::cat7;
use catland_runtime::Model as _;
use catland_runtime::dynamics::constrained::{
    ConstrainedFactor, ConstraintRows, SolveError, solve, solve_free,
};
use nalgebra::{SVector, Vector2};

type V8 = SVector<f64, 8>;

fn state(k: usize) -> (V8, V8) {
    let q = V8::from([
        0.02 * k as f64,
        0.25,
        0.3,
        1.2 - 0.1 * k as f64,
        -0.4,
        0.6,
        0.3,
        -0.8,
    ]);
    let qd = V8::from([0.6, -2.0, 0.5, 0.1 * k as f64, 3.0, -2.0, 1.0, 2.5]);
    (q, qd)
}

fn tip(name: &str) -> usize {
    cat7::INFO.point_index(name).unwrap()
}

#[test]
fn free_flight_without_constraints_is_m_inverse_d() {
    let m = cat7::Model;
    let (q, qd) = state(0);
    let (mm, d) = m.mass_matrix_and_d_eom(&q, &qd);
    let sol = solve(&mm, &d, &ConstraintRows::empty()).unwrap();
    assert!((mm * sol.qdd - d).amax() < 1e-12);
    // The COM falls at g.
    let a = m.com_jacobian(&q) * sol.qdd + m.com_jdot_qd(&q, &qd);
    assert!((a - Vector2::new(0.0, -9.81)).amax() < 1e-10, "{a}");
}

#[test]
fn the_free_solve_is_the_solve_without_rows_to_the_bit() {
    // The flow takes `solve_free` when no row is closed: it must be that
    // solve, not another rounding of it.
    let m = cat7::Model;
    for k in 0..5 {
        let (q, qd) = state(k);
        let (mm, d) = m.mass_matrix_and_d_eom(&q, &qd);
        let free = solve_free(&mm, &d).unwrap();
        let rows = solve(&mm, &d, &ConstraintRows::empty()).unwrap();
        assert_eq!(free.qdd, rows.qdd);
        assert_eq!((free.lambda, free.rows), (rows.lambda, rows.rows));
    }
    let mut singular = cat7::Model.mass_matrix(&state(0).0);
    singular[(3, 3)] = -1.0;
    assert!(matches!(
        solve_free(&singular, &V8::zeros()),
        Err(SolveError::MassMatrix)
    ));
}

#[test]
fn closed_contacts_do_not_accelerate_and_lambda_is_the_ground_force() {
    let m = cat7::Model;
    for k in 0..5 {
        let (q, qd) = state(k);
        let (mm, d) = m.mass_matrix_and_d_eom(&q, &qd);
        // Joint torques: any; they are internal and cancel in the COM balance.
        let tau = V8::from([0.0, 0.0, 0.0, 0.3, -0.5, 0.2, 0.7, -1.0]);
        let mut rows = ConstraintRows::empty();
        for name in ["rear_tip", "front_tip"] {
            let i = tip(name);
            rows.push(&m.point_jacobian(i, &q), &(-m.point_jdot_qd(i, &q, &qd)));
        }
        let sol = solve(&mm, &(d + tau), &rows).unwrap();
        for name in ["rear_tip", "front_tip"] {
            let i = tip(name);
            let a = m.point_jacobian(i, &q) * sol.qdd + m.point_jdot_qd(i, &q, &qd);
            assert!(a.amax() < 1e-10, "{name} accelerates: {a}");
        }
        // m a_com = Σλ + m g.
        let mass = cat7::INFO.total_mass;
        let a = m.com_jacobian(&q) * sol.qdd + m.com_jdot_qd(&q, &qd);
        let forces = Vector2::new(sol.lambda[0] + sol.lambda[2], sol.lambda[1] + sol.lambda[3]);
        let residual = mass * a - forces - Vector2::new(0.0, -mass * 9.81);
        assert!(residual.amax() < 1e-9, "{residual}");
    }
}

#[test]
fn dependent_rows_are_an_error_not_nan() {
    let m = cat7::Model;
    let (q, qd) = state(1);
    let (mm, d) = m.mass_matrix_and_d_eom(&q, &qd);
    let i = tip("rear_tip");
    let mut rows = ConstraintRows::empty();
    rows.push(&m.point_jacobian(i, &q), &Vector2::zeros());
    rows.push(&m.point_jacobian(i, &q), &Vector2::zeros());
    assert!(solve(&mm, &d, &rows).is_err());
}

#[test]
fn repeated_rows_and_more_rows_than_coordinates_are_dependent() {
    let m = cat7::Model;
    let (q, qd) = state(1);
    let (mm, d) = m.mass_matrix_and_d_eom(&q, &qd);
    // The same tip twice: 4 rows of rank 2.
    let mut twice = ConstraintRows::empty();
    for _ in 0..2 {
        twice.push(&m.point_jacobian(tip("rear_tip"), &q), &Vector2::zeros());
    }
    assert!(matches!(
        solve(&mm, &d, &twice),
        Err(SolveError::DependentConstraints(4))
    ));
    // Both tips pinned and every joint held: 9 rows on 8 coordinates.
    let mut all = ConstraintRows::empty();
    for t in ["rear_tip", "front_tip"] {
        all.push(&m.point_jacobian(tip(t), &q), &Vector2::zeros());
    }
    for c in 3..8 {
        let mut row = nalgebra::SMatrix::<f64, 1, 8>::zeros();
        row[c] = 1.0;
        all.push(&row, &nalgebra::SVector::<f64, 1>::zeros());
    }
    assert!(matches!(
        solve(&mm, &d, &all),
        Err(SolveError::DependentConstraints(9))
    ));
}

/// The factorisation the implicit stages reuse ([`ConstrainedFactor`]) gives
/// [`solve`]'s q̈ for zero right-hand sides: without rows, with two pivots
/// (F = T, Cholesky), with a sliding row whose force is tilted by friction
/// and a held joint (F ≠ T, LU), and with M̄ shifted on its diagonal; the
/// held rows do not move. Dependent rows are the same error.
#[test]
fn the_reused_factorisation_matches_solve() {
    let m = cat7::Model;
    for k in 0..5 {
        let (q, qd) = state(k);
        let (mut mm, _) = m.mass_matrix_and_d_eom(&q, &qd);
        if k % 2 == 1 {
            for c in 3..8 {
                mm[(c, c)] += 1e-3 * c as f64;
            }
        }
        let (rear, front) = (tip("rear_tip"), tip("front_tip"));
        let mut pivots = ConstraintRows::empty();
        pivots.push(&m.point_jacobian(rear, &q), &Vector2::zeros());
        pivots.push(&m.point_jacobian(front, &q), &Vector2::zeros());
        let mut sliding = ConstraintRows::empty();
        let jac = m.point_jacobian(front, &q);
        let normal = jac.row(1).into_owned();
        sliding.push_with_force(&normal, &(normal - jac.row(0) * 0.4), 0.0);
        let mut held = nalgebra::SMatrix::<f64, 1, 8>::zeros();
        held[5] = 1.0;
        sliding.push_row(&held, 0.0);
        for rows in [ConstraintRows::empty(), pivots, sliding] {
            let factor = ConstrainedFactor::new(&mm, &rows).unwrap();
            for f in [
                V8::from([0.0, 0.0, 0.0, 0.3, -0.5, 0.2, 0.7, -1.0]),
                V8::from([1.0, -2.0, 0.5, 0.0, 0.1, 0.0, -0.2, 0.4]),
            ] {
                let x = factor.response(&f);
                let reference = solve(&mm, &f, &rows).unwrap().qdd;
                assert!(
                    (x - reference).amax() < 1e-9 * (1.0 + reference.amax()),
                    "{} rows: {x} vs {reference}",
                    rows.len()
                );
                let moved = rows.jacobian * x;
                assert!(moved.amax() < 1e-9 * (1.0 + x.amax()), "{moved}");
            }
        }
        let mut twice = ConstraintRows::empty();
        for _ in 0..2 {
            twice.push(&m.point_jacobian(rear, &q), &Vector2::zeros());
        }
        assert!(matches!(
            ConstrainedFactor::new(&mm, &twice),
            Err(SolveError::DependentConstraints(4))
        ));
    }
}

/// Every row count the solve runs at its own size (1–8 on cat7), with the
/// force along the row (Cholesky) or tilted from it (LU), against the
/// whole saddle-point system of Eq. (1) solved densely by LU: q̈ and λ to
/// 1e-10, and the factorisation's response with the rows held.
#[test]
fn every_row_count_matches_the_saddle_point_system() {
    use nalgebra::{DMatrix, DVector, SMatrix};
    let m = cat7::Model;
    let (q, qd) = state(2);
    let (mm, d) = m.mass_matrix_and_d_eom(&q, &qd);
    let entry = |i: usize, j: usize| ((i * 13 + j * 7) % 17) as f64 / 17.0 - 0.45;
    for tilted in [false, true] {
        for k in 1..=8 {
            let mut rows = ConstraintRows::<8>::empty();
            for r in 0..k {
                let row = SMatrix::<f64, 1, 8>::from_fn(|_, j| entry(r, j) + (r == j) as u8 as f64);
                let force = if tilted {
                    row + SMatrix::<f64, 1, 8>::from_fn(|_, j| 0.3 * entry(j, r))
                } else {
                    row
                };
                rows.push_with_force(&row, &force, 0.1 * r as f64 - 0.2);
            }
            let sol = solve(&mm, &d, &rows).unwrap();
            // [M̄ −Fᵀ; T 0] [q̈; λ] = [d; rhs]
            let mut kkt = DMatrix::<f64>::zeros(8 + k, 8 + k);
            let mut b = DVector::<f64>::zeros(8 + k);
            for i in 0..8 {
                for j in 0..8 {
                    kkt[(i, j)] = mm[(i, j)];
                }
                b[i] = d[i];
            }
            for r in 0..k {
                for j in 0..8 {
                    kkt[(j, 8 + r)] = -rows.forces[(r, j)];
                    kkt[(8 + r, j)] = rows.jacobian[(r, j)];
                }
                b[8 + r] = rows.rhs[r];
            }
            let x = kkt.lu().solve(&b).expect("regular");
            let scale = 1.0 + x.amax();
            for i in 0..8 {
                assert!(
                    (sol.qdd[i] - x[i]).abs() < 1e-10 * scale,
                    "k = {k}, tilted {tilted}"
                );
            }
            for r in 0..k {
                assert!((sol.lambda[r] - x[8 + r]).abs() < 1e-10 * scale, "k = {k}");
            }
            assert!(sol.lambda.rows(k, 8 - k).iter().all(|&l| l == 0.0));
            // The factorisation's response is the solve with the rows held
            // (T x = 0).
            let g = ConstrainedFactor::new(&mm, &rows).unwrap().response(&d);
            let mut held = ConstraintRows::<8>::empty();
            for r in 0..k {
                held.push_with_force(
                    &rows.jacobian.row(r).into_owned(),
                    &rows.forces.row(r).into_owned(),
                    0.0,
                );
            }
            let want = solve(&mm, &d, &held).unwrap().qdd;
            // G is formed as M̄⁻¹ minus a projection: its rounding scales
            // with M̄⁻¹ d, not with the (small) held response.
            let free = solve(&mm, &d, &ConstraintRows::empty()).unwrap().qdd;
            assert!(
                (g - want).amax() < 1e-10 * (1.0 + free.amax()),
                "k = {k}: {g} {want}"
            );
        }
    }
}
