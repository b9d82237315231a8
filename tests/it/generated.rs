//! The generated equations of motion, checked against the interpreter, finite
//! differences, independent recomputation from T̄ and the model's masses, the
//! energy identity, and a short free-flight integration (SPEC.md §4).
//!
//! Every random test runs a deterministic proptest runner (fixed seed, no
//! regression files), so a failure reproduces on every run.

use catland::cli::interpreted::InterpretedModel;
use catland::cli::report::{DynamicsReport, dynamics_report};
use catland::cli::state::State;
use catland::models::{self, cat7};
use catland_codegen::Interpreter;
use catland_runtime::{DynModel, Model};
use nalgebra::{DMatrix, SMatrix, SVector, Vector2, Vector3};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};

// ---------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------

/// A proptest runner with a fixed seed and no failure-persistence files.
fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha))
}

fn check_all<S: Strategy>(
    cases: u32,
    strategy: S,
    test: impl Fn(S::Value) -> Result<(), TestCaseError>,
) {
    if let Err(e) = runner(cases).run(&strategy, test) {
        panic!("{e}");
    }
}

/// `|a − b| ≤ tol · max(|a|, |b|, scale)`.
fn close(a: f64, b: f64, tol: f64, scale: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs()).max(scale)
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// Entry-wise comparison of two slices; `scale` floors the relative error so
/// that entries far below the quantity's magnitude are compared to it.
fn compare(
    what: &str,
    got: &[f64],
    want: &[f64],
    tol: f64,
    scale: f64,
) -> Result<(), TestCaseError> {
    prop_assert_eq!(got.len(), want.len(), "{}: lengths differ", what);
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        prop_assert!(
            a.is_finite() && b.is_finite() && close(*a, *b, tol, scale),
            "{}[{}]: {} vs {} (|Δ| = {:e}, tol {:e} × max(|a|, |b|, {:e}))",
            what,
            i,
            a,
            b,
            (a - b).abs(),
            tol,
            scale
        );
    }
    Ok(())
}

fn compare_mat<const R: usize, const C: usize>(
    what: &str,
    got: &SMatrix<f64, R, C>,
    want: &SMatrix<f64, R, C>,
    tol: f64,
) -> Result<(), TestCaseError> {
    // Absolute tolerance (scale 1): the finite-difference errors below are
    // absolute, in metres, radians or m/s².
    compare(what, got.as_slice(), want.as_slice(), tol, 1.0)
}

/// Central-difference Jacobian of `f` at `q` (columns ∂f/∂q_k).
fn jacobian_fd<const R: usize, const N: usize>(
    f: impl Fn(&SVector<f64, N>) -> SVector<f64, R>,
    q: &SVector<f64, N>,
    h: f64,
) -> SMatrix<f64, R, N> {
    let mut j = SMatrix::<f64, R, N>::zeros();
    for k in 0..N {
        let (mut qp, mut qm) = (*q, *q);
        qp[k] += h;
        qm[k] -= h;
        j.set_column(k, &((f(&qp) - f(&qm)) / (2.0 * h)));
    }
    j
}

/// The convective term J̇ q̇ = d/dt [J(q + t q̇)] q̇ at t = 0, by central differences.
fn convective_fd<const R: usize, const N: usize>(
    jac: impl Fn(&SVector<f64, N>) -> SMatrix<f64, R, N>,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    h: f64,
) -> SVector<f64, R> {
    (jac(&(q + qd * h)) - jac(&(q - qd * h))) * qd / (2.0 * h)
}

fn vector<const N: usize>(a: [f64; N]) -> SVector<f64, N> {
    SVector::from_column_slice(&a)
}

/// Random (q, q̇) for a model with N coordinates: positions in ±1 m (base),
/// angles in ±π, speeds in ±3 (m/s or rad/s).
fn state_strategy<const N: usize>() -> impl Strategy<Value = ([f64; N], [f64; N])> {
    (
        proptest::array::uniform::<_, N>(-std::f64::consts::PI..std::f64::consts::PI),
        proptest::array::uniform::<_, N>(-3.0..3.0f64),
    )
}

// Finite-difference tolerances. Central differences with step h have a
// truncation error h²/6·|f'''| and a rounding error ≈ ε·|f|/h. Positions here
// are at most ~4 m (|x| ≤ π plus < 1 m of linkage), link lengths ≤ 0.3 m, so
// with h = 1e-5: truncation ≲ 1e-10·1/6 ≈ 2e-11, rounding ≲ 2.2e-16·4/1e-5 ≈
// 1e-10. The Jacobian test allows 1e-8 (two orders of margin); a wrong entry
// is off by O(0.01–1).
const FD_STEP: f64 = 1e-5;
const FD_TOL_JACOBIAN: f64 = 1e-8;
// J̇q̇ differences the Jacobian along q̇ (|q̇| ≤ 3·√8 ≈ 8.5): the step in q is
// |q̇|·h, so truncation ≲ (8.5·1e-5)²/6·|J'''|·|q̇| ≈ 1e-9·0.7·8.5 ≈ 6e-9 and
// rounding ≲ ε·|J|·|q̇|·√8/h ≈ 2e-10. Allow 1e-6 m/s²; a missing or wrong
// convective term is off by O(|q̇|²·0.1) ≈ 0.1–10 m/s².
const FD_TOL_CONVECTIVE: f64 = 1e-6;

// ---------------------------------------------------------------------------
// 1. Generated = interpreted, on every quantity of the dynamics report
// ---------------------------------------------------------------------------

fn interpreted(name: &str) -> InterpretedModel {
    let src = catland::generated_source(name).unwrap_or_else(|| panic!("no source for `{name}`"));
    let model = catland_codegen::Model::parse(src, name).unwrap_or_else(|e| panic!("{e}"));
    InterpretedModel::new(Interpreter::new(model))
}

/// Every number of a report, by quantity, with the shape checked on the way.
fn quantities(r: &DynamicsReport, dof: usize) -> Vec<(String, Vec<f64>)> {
    let matrix = |name: &str, rows: &[Vec<f64>], n_rows: usize| -> (String, Vec<f64>) {
        assert_eq!(
            rows.len(),
            n_rows,
            "{name}: {} rows, expected {n_rows}",
            rows.len()
        );
        for row in rows {
            assert_eq!(
                row.len(),
                dof,
                "{name}: a row has {} entries, expected {dof}",
                row.len()
            );
        }
        (name.to_string(), rows.concat())
    };
    assert_eq!(r.d_eom.len(), dof);
    assert_eq!(r.angular_momentum_row.len(), dof);
    let mut v = vec![
        matrix("mass_matrix", &r.mass_matrix, dof),
        ("d_eom".into(), r.d_eom.clone()),
        matrix("linear_momentum_rows", &r.linear_momentum_rows, 2),
        (
            "angular_momentum_row".into(),
            r.angular_momentum_row.clone(),
        ),
        ("kinetic_energy".into(), vec![r.kinetic_energy]),
        ("potential_energy".into(), vec![r.potential_energy]),
    ];
    for (name, p) in r
        .points
        .iter()
        .map(|(n, p)| (n.as_str(), p))
        .chain([("com", &r.com)])
    {
        v.push((format!("{name}.position"), p.position.to_vec()));
        v.push(matrix(&format!("{name}.jacobian"), &p.jacobian, 2));
        v.push((format!("{name}.jdot_qd"), p.jdot_qd.to_vec()));
    }
    v
}

#[test]
fn registry_matches_model_names_and_sources() {
    let registry = models::registry();
    let names: Vec<&str> = registry.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, models::MODEL_NAMES);
    for (name, model) in &registry {
        assert_eq!(model.name(), *name);
        assert!(
            catland::generated_source(name).is_some(),
            "no source for `{name}`"
        );
        assert!(catland::generated_model(name).is_some());
    }
    assert!(catland::generated_model("no_such_model").is_none());
    assert!(catland::generated_source("no_such_model").is_none());
}

/// Every quantity of the dynamics report, generated against interpreted, at
/// random states.
fn check_generated_equals_interpreted(
    name: &str,
    generated: &dyn catland_runtime::DynModel,
    interp: &InterpretedModel,
) {
    // Both evaluate the same expression DAG in the same order, so agreement
    // is expected to the last bit; 1e-12 relative (to the larger of the entry
    // and the quantity's largest entry) leaves room for nothing but rounding.
    const TOL: f64 = 1e-12;
    let dof = generated.dof();
    assert_eq!(interp.dof(), dof, "{name}");
    assert_eq!(interp.coordinates(), generated.coordinates(), "{name}");
    assert_eq!(interp.point_names(), generated.point_names(), "{name}");
    let strategy = (
        proptest::collection::vec(-3.0..3.0f64, dof),
        proptest::collection::vec(-4.0..4.0f64, dof),
    );
    check_all(48, strategy, |(q, qd)| {
        let state = State { q, qd };
        let g = dynamics_report(generated, &state).expect("valid state");
        let i = dynamics_report(interp, &state).expect("valid state");
        prop_assert_eq!(&g.coordinates, &i.coordinates);
        prop_assert_eq!(&g.q, &state.q);
        prop_assert_eq!(&g.qd, &state.qd);
        prop_assert_eq!(&i.q, &state.q);
        prop_assert_eq!(&i.qd, &state.qd);
        let keys = |r: &DynamicsReport| r.points.keys().cloned().collect::<Vec<_>>();
        prop_assert_eq!(keys(&g), keys(&i));
        let (gq, iq) = (quantities(&g, dof), quantities(&i, dof));
        prop_assert_eq!(gq.len(), iq.len());
        for ((what, a), (what_i, b)) in gq.iter().zip(&iq) {
            prop_assert_eq!(what, what_i);
            let scale = max_abs(a).max(max_abs(b));
            compare(&format!("{name}: {what}"), a, b, TOL, scale)?;
        }
        Ok(())
    });
}

#[test]
fn generated_equals_interpreted_on_every_report_quantity() {
    for (name, generated) in models::registry() {
        check_generated_equals_interpreted(name, generated.as_ref(), &interpreted(name));
    }
}

/// Generated and interpreted evaluate the same DAG with the same operations
/// in the same order: every entry of every report quantity is bit-identical
/// (a change of the emitted text, names or constants, must not change a bit).
#[test]
fn generated_equals_interpreted_bit_for_bit() {
    for (name, generated) in models::registry() {
        let interp = interpreted(name);
        let dof = generated.dof();
        let strategy = (
            proptest::collection::vec(-3.0..3.0f64, dof),
            proptest::collection::vec(-4.0..4.0f64, dof),
        );
        check_all(32, strategy, |(q, qd)| {
            let state = State { q, qd };
            let g = dynamics_report(generated.as_ref(), &state).expect("valid state");
            let i = dynamics_report(&interp, &state).expect("valid state");
            for ((what, a), (_, b)) in quantities(&g, dof).iter().zip(&quantities(&i, dof)) {
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                prop_assert_eq!(bits(a), bits(b), "{}: {}", name, what);
            }
            Ok(())
        });
    }
}

#[test]
fn cat7_body_functions_equal_interpreted() {
    // The per-body functions are not in the report; compare them directly.
    const TOL: f64 = 1e-12;
    let interp = interpreted("cat7");
    let ip = interp.interpreter();
    let nb = cat7::BODIES;
    check_all(32, state_strategy::<8>(), |(q, qd)| {
        let (q, qd) = (vector(q), vector(qd));
        let (qs, qds) = (q.as_slice(), qd.as_slice());
        let poses: Vec<f64> = cat7::body_poses(&q)
            .iter()
            .flat_map(|v| v.iter().copied())
            .collect();
        let jac: Vec<f64> = cat7::body_jacobians(&q)
            .iter()
            .flat_map(|m| (0..3).flat_map(move |r| (0..8).map(move |c| m[(r, c)])))
            .collect();
        let conv: Vec<f64> = cat7::body_convective(&q, &qd)
            .iter()
            .flat_map(|v| v.iter().copied())
            .collect();
        let angles = cat7::body_angles(&q).to_vec();
        prop_assert_eq!(poses.len(), 3 * nb);
        for (what, got, qd_arg) in [
            ("body_poses", poses, &[][..]),
            ("body_jacobians", jac, &[][..]),
            ("body_convective", conv, qds),
            ("body_angles", angles, &[][..]),
        ] {
            let want = ip.evaluate_named(what, qs, qd_arg);
            let scale = max_abs(&want).max(max_abs(&got));
            compare(what, &got, &want, TOL, scale)?;
        }
        Ok(())
    });
}

// ---------------------------------------------------------------------------
// 2. Jacobians and convective terms of cat7 against finite differences
// ---------------------------------------------------------------------------

type Pos8 = fn(&SVector<f64, 8>) -> Vector2<f64>;
type Jac8 = fn(&SVector<f64, 8>) -> SMatrix<f64, 2, 8>;
type Jdot8 = fn(&SVector<f64, 8>, &SVector<f64, 8>) -> Vector2<f64>;

/// The named points of cat7 and its COM, through the fixed-size free functions.
fn cat7_points() -> [(&'static str, Pos8, Jac8, Jdot8); 8] {
    [
        (
            "rear_tip",
            cat7::rear_tip_position,
            cat7::rear_tip_jacobian,
            cat7::rear_tip_jdot_qd,
        ),
        (
            "front_tip",
            cat7::front_tip_position,
            cat7::front_tip_jacobian,
            cat7::front_tip_jdot_qd,
        ),
        (
            "nose",
            cat7::nose_position,
            cat7::nose_jacobian,
            cat7::nose_jdot_qd,
        ),
        (
            "front_knee",
            cat7::front_knee_position,
            cat7::front_knee_jacobian,
            cat7::front_knee_jdot_qd,
        ),
        (
            "rear_knee",
            cat7::rear_knee_position,
            cat7::rear_knee_jacobian,
            cat7::rear_knee_jdot_qd,
        ),
        (
            "rump",
            cat7::rump_position,
            cat7::rump_jacobian,
            cat7::rump_jdot_qd,
        ),
        (
            "tail_tip",
            cat7::tail_tip_position,
            cat7::tail_tip_jacobian,
            cat7::tail_tip_jdot_qd,
        ),
        (
            "com",
            cat7::com_position,
            cat7::com_jacobian,
            cat7::com_jdot_qd,
        ),
    ]
}

#[test]
fn cat7_point_jacobians_and_convective_terms_match_finite_differences() {
    check_all(48, state_strategy::<8>(), |(q, qd)| {
        let (q, qd) = (vector(q), vector(qd));
        for (name, pos, jac, jdot) in cat7_points() {
            let j = jac(&q);
            compare_mat(
                &format!("{name} jacobian"),
                &j,
                &jacobian_fd(pos, &q, FD_STEP),
                FD_TOL_JACOBIAN,
            )?;
            let want = convective_fd(jac, &q, &qd, FD_STEP);
            compare_mat(
                &format!("{name} jdot_qd"),
                &jdot(&q, &qd),
                &want,
                FD_TOL_CONVECTIVE,
            )?;
            // Velocity is J q̇: the derivative of the position along q̇.
            let v = (pos(&(q + qd * FD_STEP)) - pos(&(q - qd * FD_STEP))) / (2.0 * FD_STEP);
            compare_mat(
                &format!("{name} velocity"),
                &(j * qd),
                &v,
                FD_TOL_CONVECTIVE,
            )?;
            // The trait dispatches by point index to the same free functions.
            let m = cat7::Model;
            if let Some(i) = cat7::INFO.point_index(name) {
                prop_assert_eq!(m.point_position(i, &q), pos(&q));
                prop_assert_eq!(m.point_jacobian(i, &q), j);
                prop_assert_eq!(m.point_jdot_qd(i, &q, &qd), jdot(&q, &qd));
                // The combined function shares the trigonometry, not the values.
                prop_assert_eq!(m.point_kinematics(i, &q, &qd), (pos(&q), j, jdot(&q, &qd)));
            } else {
                prop_assert_eq!(name, "com");
                prop_assert_eq!(m.com_position(&q), pos(&q));
                prop_assert_eq!(m.com_jacobian(&q), j);
                prop_assert_eq!(m.com_jdot_qd(&q, &qd), jdot(&q, &qd));
            }
        }
        Ok(())
    });
}

#[test]
fn cat7_body_jacobians_and_convective_terms_match_finite_differences() {
    check_all(48, state_strategy::<8>(), |(q, qd)| {
        let (q, qd) = (vector(q), vector(qd));
        let jacs = cat7::body_jacobians(&q);
        let conv = cat7::body_convective(&q, &qd);
        for b in 0..cat7::BODIES {
            let name = cat7::INFO.bodies[b].name;
            let want = jacobian_fd(|q| cat7::body_poses(q)[b], &q, FD_STEP);
            compare_mat(&format!("T̄ of {name}"), &jacs[b], &want, FD_TOL_JACOBIAN)?;
            let want = convective_fd(|q| cat7::body_jacobians(q)[b], &q, &qd, FD_STEP);
            compare_mat(&format!("g of {name}"), &conv[b], &want, FD_TOL_CONVECTIVE)?;
        }
        Ok(())
    });
}

/// The same finite-difference checks through the trait, for any model.
fn check_fd_through_trait<M: Model<N>, const N: usize>(
    m: &M,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
) -> Result<(), TestCaseError> {
    let info = m.info();
    for (i, p) in info.points.iter().enumerate() {
        let want = jacobian_fd(|q| m.point_position(i, q), q, FD_STEP);
        compare_mat(
            &format!("{}: {} jacobian", info.name, p.name),
            &m.point_jacobian(i, q),
            &want,
            FD_TOL_JACOBIAN,
        )?;
        let want = convective_fd(|q| m.point_jacobian(i, q), q, qd, FD_STEP);
        compare_mat(
            &format!("{}: {} jdot_qd", info.name, p.name),
            &m.point_jdot_qd(i, q, qd),
            &want,
            FD_TOL_CONVECTIVE,
        )?;
    }
    let want = jacobian_fd(|q| m.com_position(q), q, FD_STEP);
    compare_mat(
        &format!("{}: com jacobian", info.name),
        &m.com_jacobian(q),
        &want,
        FD_TOL_JACOBIAN,
    )?;
    let want = convective_fd(|q| m.com_jacobian(q), q, qd, FD_STEP);
    compare_mat(
        &format!("{}: com jdot_qd", info.name),
        &m.com_jdot_qd(q, qd),
        &want,
        FD_TOL_CONVECTIVE,
    )?;
    let nb = info.bodies.len();
    let poses = |q: &SVector<f64, N>| {
        let mut out = vec![Vector3::zeros(); nb];
        m.body_poses(q, &mut out);
        out
    };
    let jacobians = |q: &SVector<f64, N>| {
        let mut out = vec![SMatrix::<f64, 3, N>::zeros(); nb];
        m.body_jacobians(q, &mut out);
        out
    };
    let mut conv = vec![Vector3::zeros(); nb];
    m.body_convective(q, qd, &mut conv);
    let jacs = jacobians(q);
    for b in 0..nb {
        let name = info.bodies[b].name;
        let want = jacobian_fd(|q| poses(q)[b], q, FD_STEP);
        compare_mat(
            &format!("{}: T̄ of {name}", info.name),
            &jacs[b],
            &want,
            FD_TOL_JACOBIAN,
        )?;
        let want = convective_fd(|q| jacobians(q)[b], q, qd, FD_STEP);
        compare_mat(
            &format!("{}: g of {name}", info.name),
            &conv[b],
            &want,
            FD_TOL_CONVECTIVE,
        )?;
    }
    Ok(())
}

#[test]
fn other_models_jacobians_match_finite_differences() {
    check_all(
        32,
        (state_strategy::<5>(), state_strategy::<2>()),
        |(b, c)| {
            check_fd_through_trait(&models::hopper3::Model, &vector(b.0), &vector(b.1))?;
            check_fd_through_trait(&models::pendulum2::Model, &vector(c.0), &vector(c.1))
        },
    );
}

// ---------------------------------------------------------------------------
// 3. Independent recomputation from T̄ and the model's bodies (every model)
// ---------------------------------------------------------------------------

/// Rebuilds M̄, d_EOM, KE, PE, COM, momenta from T(q), T̄, g and `INFO`, and
/// compares with the generated functions. Also checks the trait's per-body
/// outputs against each other and the static description.
fn check_against_bodies<M: Model<N>, const N: usize>(
    m: &M,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
) -> Result<(), TestCaseError> {
    // Sums of a handful of products of O(1) numbers: rounding ≲ 1e-14.
    const TOL: f64 = 1e-11;
    let info = m.info();
    let nb = info.bodies.len();
    let mut poses = vec![Vector3::zeros(); nb];
    let mut jacs = vec![SMatrix::<f64, 3, N>::zeros(); nb];
    let mut conv = vec![Vector3::zeros(); nb];
    let mut angles = vec![0.0; nb];
    m.body_poses(q, &mut poses);
    m.body_jacobians(q, &mut jacs);
    m.body_convective(q, qd, &mut conv);
    m.body_angles(q, &mut angles);

    let all: f64 = info.bodies.iter().map(|b| b.mass).sum();
    prop_assert!((all - info.total_mass).abs() <= 1e-12 * all);
    // Bodies welded to the world never move and are left out of the COM,
    // momenta and energies (the model's choice, as in rigid-body libraries).
    let moving: Vec<bool> = (0..nb).map(|b| !welded_to_world(info, b)).collect();
    let total: f64 = info
        .bodies
        .iter()
        .zip(&moving)
        .filter(|(_, m)| **m)
        .map(|(b, _)| b.mass)
        .sum();
    prop_assert!(
        (total - info.mobile_mass).abs() <= 1e-12 * total,
        "mobile mass {} vs {}",
        info.mobile_mass,
        total
    );
    prop_assert!((info.weight() - total * info.gravity).abs() <= 1e-12 * total * info.gravity);
    let g = info.gravity;
    let mut mass = SMatrix::<f64, N, N>::zeros();
    let mut d_eom = SVector::<f64, N>::zeros();
    let (mut ke, mut pe) = (0.0, 0.0);
    let mut com = Vector2::zeros();
    let mut com_jac = SMatrix::<f64, 2, N>::zeros();
    let mut com_conv = Vector2::zeros();
    for (b, body) in info.bodies.iter().enumerate() {
        prop_assert_eq!(
            angles[b],
            poses[b][2],
            "body_angles vs body_poses of {}",
            body.name
        );
        if !moving[b] {
            prop_assert!(
                jacs[b].amax() == 0.0 && conv[b].amax() == 0.0,
                "{} is welded to the world",
                body.name
            );
            continue;
        }
        let w = Vector3::new(body.mass, body.mass, body.inertia);
        let wm = SMatrix::<f64, 3, 3>::from_diagonal(&w);
        mass += jacs[b].transpose() * wm * jacs[b];
        let f = Vector3::new(0.0, -body.mass * g, 0.0);
        d_eom += jacs[b].transpose() * (f - wm * conv[b]);
        let v = jacs[b] * qd;
        ke += 0.5 * (body.mass * (v[0] * v[0] + v[1] * v[1]) + body.inertia * v[2] * v[2]);
        pe += body.mass * g * poses[b][1];
        com += poses[b].xy() * (body.mass / total);
        com_jac += jacs[b].fixed_rows::<2>(0) * (body.mass / total);
        com_conv += conv[b].xy() * (body.mass / total);
    }
    let cmp = |what: &str, got: &[f64], want: &[f64]| {
        let scale = max_abs(want).max(max_abs(got)).max(1e-3);
        compare(what, got, want, TOL, scale)
    };
    // Rotor inertia on the joint coordinates (SPEC.md §5).
    for j in info.joints {
        mass[(j.coordinate, j.coordinate)] += j.armature;
        ke += 0.5 * j.armature * qd[j.coordinate] * qd[j.coordinate];
    }
    cmp("mass_matrix", m.mass_matrix(q).as_slice(), mass.as_slice())?;
    cmp("d_eom", m.d_eom(q, qd).as_slice(), d_eom.as_slice())?;
    // The combined call gives the same numbers as the separate ones.
    let (both_m, both_d) = m.mass_matrix_and_d_eom(q, qd);
    cmp(
        "mass_matrix_and_d_eom.0",
        both_m.as_slice(),
        m.mass_matrix(q).as_slice(),
    )?;
    cmp(
        "mass_matrix_and_d_eom.1",
        both_d.as_slice(),
        m.d_eom(q, qd).as_slice(),
    )?;
    cmp("kinetic_energy", &[m.kinetic_energy(q, qd)], &[ke])?;
    let ke_quadratic = 0.5 * (qd.transpose() * m.mass_matrix(q) * qd)[0];
    cmp(
        "kinetic_energy = ½ q̇ᵀ M̄ q̇",
        &[m.kinetic_energy(q, qd)],
        &[ke_quadratic],
    )?;
    cmp("potential_energy", &[m.potential_energy(q)], &[pe])?;
    cmp("com_position", m.com_position(q).as_slice(), com.as_slice())?;
    cmp(
        "com_jacobian",
        m.com_jacobian(q).as_slice(),
        com_jac.as_slice(),
    )?;
    cmp(
        "com_jdot_qd",
        m.com_jdot_qd(q, qd).as_slice(),
        com_conv.as_slice(),
    )?;
    // p = Σ m v = M_total · J_com q̇.
    cmp(
        "linear_momentum_rows",
        m.linear_momentum_rows(q).as_slice(),
        (m.com_jacobian(q) * total).as_slice(),
    )?;
    // L about the COM = Σ (c_b − c) × m_b v_b + I_b ω_b, as a row of q̇.
    let mut row = SMatrix::<f64, 1, N>::zeros();
    for (b, body) in info.bodies.iter().enumerate().filter(|(b, _)| moving[*b]) {
        let (rx, ry) = (poses[b][0] - com[0], poses[b][1] - com[1]);
        let jb = &jacs[b];
        row += (jb.row(1) * rx - jb.row(0) * ry) * body.mass + jb.row(2) * body.inertia;
    }
    cmp(
        "angular_momentum_row",
        m.angular_momentum_row(q).as_slice(),
        row.as_slice(),
    )?;
    // Named points: the body's pose carries the point: r = c_b + R(φ)(p − com_b).
    for (i, p) in info.points.iter().enumerate() {
        let body = &info.bodies[p.body];
        let (s, c) = poses[p.body][2].sin_cos();
        let d = [p.at[0] - body.com[0], p.at[1] - body.com[1]];
        let want = [
            poses[p.body][0] + c * d[0] - s * d[1],
            poses[p.body][1] + s * d[0] + c * d[1],
        ];
        cmp(
            &format!("{} position", p.name),
            m.point_position(i, q).as_slice(),
            &want,
        )?;
    }
    Ok(())
}

/// The root of a fixed-base model, and bodies welded to it by fixed joints.
fn welded_to_world(info: &catland_runtime::ModelInfo, b: usize) -> bool {
    use catland_runtime::model::JointKind;
    match info.bodies[b].joint {
        JointKind::Root => !info.floating_base,
        JointKind::Fixed { .. } => welded_to_world(
            info,
            info.bodies[b].parent.expect("a welded body has a parent"),
        ),
        JointKind::Revolute { .. } => false,
    }
}

fn static_info_is_consistent<M: Model<N>, const N: usize>(m: &M, dof: usize) {
    let info = m.info();
    assert_eq!(dof, N);
    assert_eq!(info.dof(), N);
    let base = if info.floating_base { 3 } else { 0 };
    assert_eq!(info.joints.len() + base, N, "{}", info.name);
    if info.floating_base {
        assert_eq!(&info.coordinates[..3], &["x", "y", "theta"]);
    }
    for (k, j) in info.joints.iter().enumerate() {
        assert_eq!(j.coordinate, base + k, "{}: joint {}", info.name, j.name);
        assert_eq!(info.coordinates[j.coordinate], j.name);
        assert!(j.lower <= j.upper && j.max_speed > 0.0 && j.max_torque > 0.0);
        assert_eq!(info.joint_index(j.name), Some(k));
    }
    for (i, p) in info.points.iter().enumerate() {
        assert_eq!(info.point_index(p.name), Some(i));
        assert!(p.body < info.bodies.len());
    }
    let names: Vec<&str> = info.functions.iter().map(|f| f.name).collect();
    for f in [
        "mass_matrix",
        "d_eom",
        "body_poses",
        "kinetic_energy",
        "potential_energy",
        "com_jacobian",
    ] {
        assert!(
            names.contains(&f),
            "{}: no function info for {f}",
            info.name
        );
    }
}

#[test]
fn generated_quantities_agree_with_recomputation_from_bodies() {
    static_info_is_consistent(&cat7::Model, cat7::DOF);
    static_info_is_consistent(&models::hopper3::Model, models::hopper3::DOF);
    static_info_is_consistent(&models::pendulum2::Model, models::pendulum2::DOF);
    check_all(
        32,
        (
            state_strategy::<8>(),
            state_strategy::<5>(),
            state_strategy::<2>(),
        ),
        |(a, b, c)| {
            check_against_bodies(&cat7::Model, &vector(a.0), &vector(a.1))?;
            check_against_bodies(&models::hopper3::Model, &vector(b.0), &vector(b.1))?;
            check_against_bodies(&models::pendulum2::Model, &vector(c.0), &vector(c.1))
        },
    );
}

#[test]
fn cat7_total_mass_and_coordinates() {
    assert!((cat7::INFO.total_mass - 2.865).abs() < 1e-12);
    assert_eq!(
        cat7::INFO.coordinates,
        &["x", "y", "theta", "qw", "qft", "qfs", "qbt", "qbs"]
    );
    assert!(cat7::INFO.floating_base);
}

// ---------------------------------------------------------------------------
// 4. M̄ symmetric positive definite
// ---------------------------------------------------------------------------

fn check_spd<const N: usize>(what: &str, m: &SMatrix<f64, N, N>) -> Result<(), TestCaseError> {
    let scale = max_abs(m.as_slice());
    for i in 0..N {
        for j in 0..i {
            prop_assert!(
                (m[(i, j)] - m[(j, i)]).abs() <= 1e-15 * scale,
                "{}: M̄[{},{}] = {} but M̄[{},{}] = {}",
                what,
                i,
                j,
                m[(i, j)],
                j,
                i,
                m[(j, i)]
            );
        }
    }
    prop_assert!(
        m.cholesky().is_some(),
        "{}: Cholesky failed, M̄ not positive definite: {}",
        what,
        m
    );
    let eig = DMatrix::from_column_slice(N, N, m.as_slice()).symmetric_eigenvalues();
    let min = eig.min();
    // Rounding in the eigen-solver is ~ε·‖M̄‖; the smallest eigenvalue of
    // these models is ~1e-5 (a shank's inertia) ≫ 1e-13·‖M̄‖.
    prop_assert!(
        min > 1e-13 * scale,
        "{}: smallest eigenvalue {} (‖M̄‖ ≈ {})",
        what,
        min,
        scale
    );
    Ok(())
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    check_all(
        64,
        (
            state_strategy::<8>(),
            state_strategy::<5>(),
            state_strategy::<2>(),
        ),
        |(a, b, c)| {
            check_spd("cat7", &cat7::mass_matrix(&vector(a.0)))?;
            check_spd("hopper3", &models::hopper3::mass_matrix(&vector(b.0)))?;
            check_spd("pendulum2", &models::pendulum2::mass_matrix(&vector(c.0)))
        },
    );
    // And through the size-erased interface, for every registered model.
    for (name, model) in models::registry() {
        let q: Vec<f64> = (0..model.dof()).map(|i| 0.3 * i as f64 - 0.7).collect();
        let m = model.mass_matrix(&q);
        assert_eq!(m.shape(), (model.dof(), model.dof()), "{name}");
        assert!((&m - m.transpose()).amax() <= 1e-15 * m.amax(), "{name}");
        assert!(
            m.clone().cholesky().is_some(),
            "{name}: M̄ not positive definite"
        );
    }
}

// ---------------------------------------------------------------------------
// 5. Energy identity: d/dt (KE + PE) = q̇ᵀ Q
// ---------------------------------------------------------------------------

/// Solves M̄ q̈ = d_EOM + Q.
fn accelerations<M: Model<N>, const N: usize>(
    m: &M,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    forces: &SVector<f64, N>,
) -> SVector<f64, N> {
    let chol = m.mass_matrix(q).cholesky().expect("M̄ positive definite");
    chol.solve(&(m.d_eom(q, qd) + forces))
}

/// Checks dE/dt = q̇ᵀQ at (q, q̇) with joint torques τ (Q = [0, 0, 0, τ] on a
/// floating base, Q = τ on a fixed one).
fn check_energy_rate<M: Model<N>, const N: usize>(
    m: &M,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    tau: &[f64],
) -> Result<(), TestCaseError> {
    let info = m.info();
    let base = if info.floating_base { 3 } else { 0 };
    let mut forces = SVector::<f64, N>::zeros();
    for (j, t) in tau.iter().take(N - base).enumerate() {
        forces[base + j] = *t;
    }
    let qdd = accelerations(m, q, qd, &forces);
    let energy = |t: f64| {
        let qt = q + qd * t + qdd * (0.5 * t * t);
        let qdt = qd + qdd * t;
        m.kinetic_energy(&qt, &qdt) + m.potential_energy(&qt)
    };
    // The motion's fastest rate: ω = max(|q̇|∞, √|q̈|∞) (1/s). The step
    // h = 1e-3/ω keeps the five-point derivative's truncation error
    // (h⁴/30·|E⁽⁵⁾| ≈ (hω)⁴·ω·E/30 ≈ 3e-14·ω·E) far below its rounding error
    // (≈ 1.5·ε·|E|/h ≈ 3.3e-13·ω·|E|). With |E| ≤ KE + |PE| this is ≲ 1e-12 of
    // the power scale ω·(KE + |PE|) (observed: ≤ 1e-12); we allow 1e-10 of that
    // scale. A wrong d_EOM (e.g. a missing or mis-signed convective or gravity
    // term) is off by O(1) of that scale.
    let omega = qd.amax().max(qdd.amax().sqrt()).max(1.0);
    let h = 1e-3 / omega;
    let de_dt =
        (8.0 * (energy(h) - energy(-h)) - (energy(2.0 * h) - energy(-2.0 * h))) / (12.0 * h);
    let power = qd.dot(&forces);
    let e_scale = m.kinetic_energy(q, qd) + m.potential_energy(q).abs() + 1e-3;
    let scale = omega * e_scale;
    prop_assert!(
        (de_dt - power).abs() <= 1e-10 * scale,
        "{}: dE/dt = {} but q̇ᵀQ = {} (|Δ| = {:e}, scale {:e}) at q = {:?}, q̇ = {:?}, τ = {:?}",
        info.name,
        de_dt,
        power,
        (de_dt - power).abs(),
        scale,
        q.as_slice(),
        qd.as_slice(),
        tau
    );
    Ok(())
}

#[test]
fn energy_rate_equals_joint_power() {
    // Torques within the cat's motor limit (±1.67 N·m).
    let tau = proptest::array::uniform::<_, 5>(-1.67..1.67f64);
    check_all(
        64,
        (
            state_strategy::<8>(),
            state_strategy::<5>(),
            state_strategy::<2>(),
            tau,
        ),
        |(a, b, c, t)| {
            check_energy_rate(&cat7::Model, &vector(a.0), &vector(a.1), &t)?;
            check_energy_rate(&models::hopper3::Model, &vector(b.0), &vector(b.1), &t)?;
            check_energy_rate(&models::pendulum2::Model, &vector(c.0), &vector(c.1), &t)
        },
    );
}

#[test]
fn zero_speed_zero_torque_power_is_zero_and_free_fall_is_g() {
    // At rest and without torques a floating body falls: q̈ = (0, −g, 0, 0…).
    let q = vector([0.1, 0.5, 0.2, 0.3, 0.4, 0.5, -0.4, -0.6]);
    let qdd = accelerations(&cat7::Model, &q, &SVector::zeros(), &SVector::zeros());
    let mut want = SVector::<f64, 8>::zeros();
    want[1] = -cat7::INFO.gravity;
    assert!(
        (qdd - want).amax() < 1e-10,
        "free fall from rest: q̈ = {qdd}"
    );
}

// ---------------------------------------------------------------------------
// 6. Free flight of cat7: energy and momenta
// ---------------------------------------------------------------------------

type State8 = (SVector<f64, 8>, SVector<f64, 8>);

fn rk4_step(s: &State8, dt: f64) -> State8 {
    let m = cat7::Model;
    let zero = SVector::<f64, 8>::zeros();
    let f = |q: &SVector<f64, 8>, qd: &SVector<f64, 8>| (*qd, accelerations(&m, q, qd, &zero));
    let (q, qd) = s;
    let k1 = f(q, qd);
    let k2 = f(&(q + k1.0 * (dt / 2.0)), &(qd + k1.1 * (dt / 2.0)));
    let k3 = f(&(q + k2.0 * (dt / 2.0)), &(qd + k2.1 * (dt / 2.0)));
    let k4 = f(&(q + k3.0 * dt), &(qd + k3.1 * dt));
    (
        q + (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) * (dt / 6.0),
        qd + (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) * (dt / 6.0),
    )
}

#[test]
fn cat7_free_flight_conserves_energy_and_momenta() {
    let m = cat7::Model;
    let mass = cat7::INFO.total_mass;
    let g = cat7::INFO.gravity;
    // Mid-air, a twisted posture within the joint limits, base moving and
    // turning, joints at ~2 rad/s.
    let q0 = vector([0.0, 1.0, 0.3, 0.4, 0.6, 1.0, -0.5, -0.8]);
    let qd0 = vector([1.0, 2.0, 1.5, 2.0, -2.0, 2.5, 2.0, -1.8]);
    let energy = |s: &State8| m.kinetic_energy(&s.0, &s.1) + m.potential_energy(&s.0);
    let momentum = |s: &State8| m.linear_momentum_rows(&s.0) * s.1;
    let angular = |s: &State8| (m.angular_momentum_row(&s.0) * s.1)[0];

    // RK4 with a fixed step: its global error is O(dt⁴). The fastest rate of
    // this motion is ω ≈ 10 1/s (joint speeds up to a few rad/s, plus the
    // inertial coupling of light shanks to the heavy chest; checked: |q̈| stays
    // below ~100 rad/s², √100 = 10), so the energy error after T = 0.2 s is of
    // order T·ω⁵·dt⁴·E ≈ 0.2·1e5·1e-16·E = 2e-12·E, and the accumulated
    // rounding of 2000 steps ≈ √2000·ε·E ≈ 1e-14·E. We allow 1e-10·E_scale,
    // E_scale the largest KE + |PE| seen: 50× the truncation estimate (which
    // is pessimistic: the observed drift is ~1e-14·E), while an inconsistent
    // d_EOM drifts by O(KE). The momenta have the same relative error budget:
    // they are linear in the state, whose error is O(dt⁴) likewise.
    let dt = 1e-4;
    let steps = 2000;
    let mut s: State8 = (q0, qd0);
    let (e0, p0, l0) = (energy(&s), momentum(&s), angular(&s));
    let mut e_scale: f64 = 0.0;
    let mut l_scale: f64 = l0.abs();
    let mut max_qdd: f64 = 0.0;
    let mut worst = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for step in 1..=steps {
        s = rk4_step(&s, dt);
        let t = step as f64 * dt;
        let (q, qd) = &s;
        e_scale = e_scale.max(m.kinetic_energy(q, qd) + m.potential_energy(q).abs());
        // Angular momentum scale: the largest single contribution a_i q̇_i.
        let a = m.angular_momentum_row(q);
        l_scale = l_scale.max(
            a.iter()
                .zip(qd.iter())
                .map(|(a, v)| (a * v).abs())
                .fold(0.0, f64::max),
        );
        max_qdd = max_qdd.max(accelerations(&m, q, qd, &SVector::zeros()).amax());
        let p = momentum(&s);
        // Free flight: ṗ = (0, −m g), L̇_com = 0.
        worst.0 = worst.0.max((energy(&s) - e0).abs());
        worst.1 = worst.1.max((p[0] - p0[0]).abs());
        worst.2 = worst.2.max((p[1] - (p0[1] - mass * g * t)).abs());
        worst.3 = worst.3.max((angular(&s) - l0).abs());
    }
    assert!(
        max_qdd < 100.0,
        "the error estimate assumed |q̈| < 100 rad/s², got {max_qdd}"
    );
    assert!(
        worst.0 <= 1e-10 * e_scale,
        "energy drift {:e} (scale {e_scale:e}, E0 = {e0})",
        worst.0
    );
    // Momentum: RK4 integrates p exactly up to the state's error; p ≈ m·|v| ≈ 6.
    let p_scale = p0.amax() + mass * g * (steps as f64 * dt);
    assert!(
        worst.1 <= 1e-10 * p_scale,
        "p_x drift {:e} (scale {p_scale:e})",
        worst.1
    );
    assert!(
        worst.2 <= 1e-10 * p_scale,
        "p_y − (p_y0 − m g t) drift {:e} (scale {p_scale:e})",
        worst.2
    );
    assert!(
        worst.3 <= 1e-10 * l_scale,
        "angular momentum drift {:e} (scale {l_scale:e}, L0 = {l0})",
        worst.3
    );

    // The motion really happened: the joints moved, the body fell and turned.
    let (q, _) = &s;
    assert!((q[1] - (q0[1] + 0.2 * qd0[1])).abs() < 0.5);
    assert!((q - q0).amax() > 0.2, "the state barely moved: {q}");
    // The COM follows the parabola: y_c(T) = y_c0 + v_y0 T − g T²/2.
    let t = steps as f64 * dt;
    let c0 = m.com_position(&q0);
    let v0 = m.com_jacobian(&q0) * qd0;
    let c = m.com_position(q);
    assert!(
        (c[0] - (c0[0] + v0[0] * t)).abs() < 1e-9,
        "COM x: {} vs {}",
        c[0],
        c0[0] + v0[0] * t
    );
    assert!(
        (c[1] - (c0[1] + v0[1] * t - 0.5 * g * t * t)).abs() < 1e-9,
        "COM y"
    );
}

/// The emitter keeps the DAG's evaluation order (precedence-exact
/// parentheses, no reassociation), so generated and interpreted agree to the
/// bit, not only to 1e-12 — as the README states.
#[test]
fn generated_and_interpreted_agree_to_the_bit() {
    use catland_runtime::Model as _;
    let src = catland::generated_source("cat7").unwrap();
    let interp =
        catland_codegen::Interpreter::new(catland_codegen::Model::parse(src, "cat7").unwrap())
            .with_trig(catland::cli::interpreted::RUNTIME_TRIG);
    let model = catland::models::cat7::Model;
    // Deterministic states in [-2, 2].
    let mut next = uniform(0x2545_f491_4f6c_dd1d, 2.0);
    for _ in 0..200 {
        let q: [f64; 8] = std::array::from_fn(|_| next());
        let qd: [f64; 8] = std::array::from_fn(|_| 3.0 * next());
        let (qv, qdv) = (nalgebra::SVector::from(q), nalgebra::SVector::from(qd));
        let (m, d) = model.mass_matrix_and_d_eom(&qv, &qdv);
        let generated: Vec<f64> = m.transpose().iter().chain(d.iter()).copied().collect();
        let interpreted = interp.evaluate_named("mass_matrix_and_d_eom", &q, &qd);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&generated),
            bits(&interpreted),
            "q = {q:?}, qd = {qd:?}"
        );
        let j = model.point_jacobian(0, &qv).transpose();
        let ji = interp.evaluate_named("rear_tip_jacobian", &q, &[]);
        assert_eq!(bits(j.as_slice()), bits(&ji));
        let e = (model.kinetic_energy(&qv, &qdv), model.potential_energy(&qv));
        let ei = (
            interp.evaluate_named("kinetic_energy", &q, &qd)[0],
            interp.evaluate_named("potential_energy", &q, &[])[0],
        );
        assert_eq!(
            (e.0.to_bits(), e.1.to_bits()),
            (ei.0.to_bits(), ei.1.to_bits())
        );
    }
}

// ---------------------------------------------------------------------------
// Rotor inertia (armature, SPEC.md §5), on a test-only model
// ---------------------------------------------------------------------------

/// `tests/models/*.ron`, generated by build.rs into their own file (the
/// library's generated models do not include them).
#[allow(dead_code, clippy::all)]
mod test_models {
    include!(concat!(env!("OUT_DIR"), "/test_models.rs"));
}

use test_models::cat7_armature;

const CAT7_ARMATURE: &str = include_str!("../models/cat7_armature.ron");

/// Armature per coordinate of the test model, from its INFO.
fn cat7_armature_by_coordinate() -> [f64; 8] {
    let mut a = [0.0; 8];
    for j in cat7_armature::INFO.joints {
        a[j.coordinate] = j.armature;
    }
    a
}

#[test]
fn armature_reaches_info_and_the_test_model_is_cat7_otherwise() {
    let info = &cat7_armature::INFO;
    let armature: Vec<f64> = info.joints.iter().map(|j| j.armature).collect();
    assert_eq!(armature, [2e-3, 1e-3, 5e-4, 1.5e-3, 2.5e-4]);
    assert!(cat7::INFO.joints.iter().all(|j| j.armature == 0.0));
    // Apart from the name and the armature, the test model is cat7.
    for (a, b) in info.joints.iter().zip(cat7::INFO.joints) {
        let mut a = *a;
        a.armature = 0.0;
        assert_eq!(&a, b);
    }
    assert_eq!(info.bodies, cat7::INFO.bodies);
    assert_eq!(info.points, cat7::INFO.points);
    assert_eq!(info.coordinates, cat7::INFO.coordinates);
    static_info_is_consistent(&cat7_armature::Model, cat7_armature::DOF);
}

#[test]
fn armature_generated_equals_interpreted() {
    let model = catland_codegen::Model::parse(CAT7_ARMATURE, "cat7_armature.ron").unwrap();
    let interp = InterpretedModel::new(Interpreter::new(model));
    let generated = catland_runtime::Erased::<cat7_armature::Model, 8>(cat7_armature::Model);
    check_generated_equals_interpreted("cat7_armature", &generated, &interp);
}

#[test]
fn armature_generated_agrees_with_recomputation_from_bodies() {
    check_all(32, state_strategy::<8>(), |(q, qd)| {
        check_against_bodies(&cat7_armature::Model, &vector(q), &vector(qd))
    });
}

/// M̄ of the armature model is cat7's plus diag(armature), to the bit; d_EOM,
/// momenta and kinematics are cat7's to the bit; KE = ½ q̇ᵀ M̄ q̇.
#[test]
fn armature_adds_exactly_diag_armature_to_the_generated_mass_matrix() {
    let a = cat7_armature_by_coordinate();
    assert_eq!(a[..3], [0.0; 3], "no armature on the floating base");
    check_all(64, state_strategy::<8>(), |(q, qd)| {
        let (q, qd) = (vector(q), vector(qd));
        let (m0, d0) = cat7::mass_matrix_and_d_eom(&q, &qd);
        let (m1, d1) = cat7_armature::mass_matrix_and_d_eom(&q, &qd);
        for (what, bare, armed) in [
            (
                "mass_matrix",
                cat7::mass_matrix(&q),
                cat7_armature::mass_matrix(&q),
            ),
            ("mass_matrix_and_d_eom", m0, m1),
        ] {
            for i in 0..8 {
                for j in 0..8 {
                    let want = if i == j {
                        bare[(i, j)] + a[i]
                    } else {
                        bare[(i, j)]
                    };
                    prop_assert!(
                        armed[(i, j)].to_bits() == want.to_bits(),
                        "{}[{}, {}]: {:e}, want {:e}",
                        what,
                        i,
                        j,
                        armed[(i, j)],
                        want
                    );
                }
            }
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        prop_assert_eq!(bits(d0.as_slice()), bits(d1.as_slice()));
        prop_assert_eq!(
            bits(cat7::d_eom(&q, &qd).as_slice()),
            bits(cat7_armature::d_eom(&q, &qd).as_slice())
        );
        prop_assert_eq!(
            bits(cat7::linear_momentum_rows(&q).as_slice()),
            bits(cat7_armature::linear_momentum_rows(&q).as_slice())
        );
        prop_assert_eq!(
            bits(cat7::angular_momentum_row(&q).as_slice()),
            bits(cat7_armature::angular_momentum_row(&q).as_slice())
        );
        prop_assert_eq!(
            bits(cat7::rear_tip_jacobian(&q).as_slice()),
            bits(cat7_armature::rear_tip_jacobian(&q).as_slice())
        );
        prop_assert_eq!(
            cat7::potential_energy(&q).to_bits(),
            cat7_armature::potential_energy(&q).to_bits()
        );
        // KE = ½ q̇ᵀ M̄ q̇, and it exceeds the bodies' by ½ Σ a q̇².
        let ke = cat7_armature::kinetic_energy(&q, &qd);
        let quadratic = 0.5 * (qd.transpose() * m1 * qd)[0];
        prop_assert!(
            (ke - quadratic).abs() <= 1e-12 * quadratic,
            "KE {:e} vs ½ q̇ᵀ M̄ q̇ {:e}",
            ke,
            quadratic
        );
        let share: f64 = (0..8).map(|i| 0.5 * a[i] * qd[i] * qd[i]).sum();
        let ke0 = cat7::kinetic_energy(&q, &qd);
        prop_assert!(
            (ke - ke0 - share).abs() <= 1e-12 * ke,
            "KE {:e} − cat7's {:e} vs ½ Σ a q̇² {:e}",
            ke,
            ke0,
            share
        );
        Ok(())
    });
}

// ---------------------------------------------------------------------------
// Shared trigonometry: the `_with` functions against their plain twins
// ---------------------------------------------------------------------------

/// A fixed linear congruential sequence from `seed`, uniform in
/// [−half_width, half_width].
fn uniform(mut seed: u64, half_width: f64) -> impl FnMut() -> f64 {
    move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 * half_width - half_width
    }
}

/// `model.trig(q)` read by the `_with` functions gives the plain
/// functions' bits: M̄ with d_EOM, each point's position and kinematics,
/// at deterministic states in [-3, 3] (speeds in [-9, 9]).
fn shared_trigonometry_gives_the_same_bits<M: Model<N>, const N: usize>(model: &M) {
    let mut next = uniform(0x9e37_79b9_7f4a_7c15, 3.0);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for _ in 0..200 {
        let q = SVector::<f64, N>::from_fn(|_, _| next());
        let qd = SVector::<f64, N>::from_fn(|_, _| 3.0 * next());
        let trig = model.trig(&q);
        let (m, d) = model.mass_matrix_and_d_eom(&q, &qd);
        let (mw, dw) = model.mass_matrix_and_d_eom_with(&trig, &q, &qd);
        assert_eq!(bits(m.as_slice()), bits(mw.as_slice()), "M̄ at {q}");
        assert_eq!(bits(d.as_slice()), bits(dw.as_slice()), "d_EOM at {q} {qd}");
        for p in 0..model.info().points.len() {
            let r = model.point_position(p, &q);
            assert_eq!(
                bits(r.as_slice()),
                bits(model.point_position_with(&trig, p, &q).as_slice())
            );
            let (r, j, jd) = model.point_kinematics(p, &q, &qd);
            let (rw, jw, jdw) = model.point_kinematics_with(&trig, p, &q, &qd);
            assert_eq!(bits(r.as_slice()), bits(rw.as_slice()));
            assert_eq!(bits(j.as_slice()), bits(jw.as_slice()));
            assert_eq!(
                bits(jd.as_slice()),
                bits(jdw.as_slice()),
                "point {p} at {q} {qd}"
            );
        }
    }
}

#[test]
fn shared_trigonometry_gives_every_model_the_same_bits() {
    shared_trigonometry_gives_the_same_bits(&models::cat7::Model);
    shared_trigonometry_gives_the_same_bits(&models::hopper3::Model);
    shared_trigonometry_gives_the_same_bits(&models::pendulum2::Model);
    shared_trigonometry_gives_the_same_bits(&models::block2::Model);
    assert_eq!(
        models::cat7::trig(&SVector::zeros()).len(),
        6,
        "cat7's six absolute angles"
    );
}
