//! The TMT quantities (SPEC.md §4, paper §2.2) checked numerically, through
//! the interpreter, at random states of cat7, hopper3, pendulum2, a 5-link
//! chain and cat7 with armature (`tests/models/cat7_armature.ron`):
//!
//! - every Jacobian against central finite differences of its position;
//! - every convective term against finite differences of J(q) q̇ along q̇;
//! - M̄ symmetric, positive definite, and equal to Σ T̄ᵀ M T̄;
//! - kinetic energy, linear and angular momentum against M̄ and T̄;
//! - the equations of motion: energy balance d(KE + PE)/dt = q̇ᵀ Q, and for a
//!   floating base the centre of mass falling at g and the angular momentum
//!   about the centre of mass conserved, whatever the joint torques.
//!
//! Random states are drawn by proptest from a fixed seed, so runs repeat.
//!
//! Step sizes and tolerances (unit-scale quantities: lengths ≤ 0.6 m,
//! |q| ≤ 2, |q̇| ≤ 3, so absolute angular rates ω ≤ 3 · 5 = 15 rad/s):
//!
//! - Jacobians: central difference with h = 1e-5. Truncation h²/6 · |r'''|
//!   ≈ 2e-11 · 0.6 ≈ 1e-11; rounding ≈ ε |r| / h ≈ 2e-16 · 3 / 1e-5 ≈ 6e-11.
//!   Tolerance 1e-8 (1 + max |J|): two orders above both, while a wrong term
//!   (a length ≥ 1e-3 m times a sine) is 1e-3 or more. Observed: at most
//!   3e-3 of the tolerance.
//! - Convective terms: central difference of G(ε) = J(q + ε q̇) q̇, h = 1e-5.
//!   |G'''| ≤ L ω³ ≈ 0.6 · 15³ ≈ 2e3, truncation ≈ 7e-8, against values
//!   |G'| ~ L ω² ≈ 1e2; rounding ≈ ε · |J q̇| / h ≈ 2e-10. Tolerance
//!   1e-7 (1 + max |G'|). Observed: at most 1.2e-2 of the tolerance.
//! - Identities between exactly computed quantities (M̄ vs Σ T̄ᵀ M T̄, KE,
//!   momenta): only summation order differs, so 1e-12 relative.
//! - Energy balance: see `energy_balance`.

use std::sync::LazyLock;

use catland_codegen::model::{Attachment, Root};
use catland_codegen::{Interpreter, Model, chain};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

// ---------------------------------------------------------------------------
// Models

static CAT7: LazyLock<Interpreter> = LazyLock::new(|| {
    let m = Model::parse(include_str!("../../../models/cat7.ron"), "cat7.ron").unwrap();
    Interpreter::new(m)
});
static HOPPER3: LazyLock<Interpreter> = LazyLock::new(|| {
    let m = Model::parse(include_str!("../../../models/hopper3.ron"), "hopper3.ron").unwrap();
    Interpreter::new(m)
});
static PENDULUM2: LazyLock<Interpreter> = LazyLock::new(|| {
    let m = Model::parse(
        include_str!("../../../models/pendulum2.ron"),
        "pendulum2.ron",
    )
    .unwrap();
    Interpreter::new(m)
});
/// cat7 with a rotor inertia on every joint (SPEC.md §5): energy balance and,
/// in flight, the momenta of the bodies hold with the armature in M̄.
static CAT7_ARMATURE: LazyLock<Interpreter> = LazyLock::new(|| {
    let src = include_str!("../../../tests/models/cat7_armature.ron");
    let m = Model::parse(src, "cat7_armature.ron").unwrap();
    assert!(m.joints.iter().all(|j| j.armature > 0.0));
    Interpreter::new(m)
});
static CHAIN5: LazyLock<Interpreter> = LazyLock::new(|| Interpreter::new(chain::chain(5)));

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 32,
        rng_seed: RngSeed::Fixed(0x00ca_71a4d),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------------------
// Numerical helpers

fn eval(ip: &Interpreter, name: &str, q: &[f64], qd: &[f64]) -> Vec<f64> {
    ip.evaluate_named(name, q, qd)
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// `got ≈ want` entry by entry within `tol · (1 + max |want|)`.
fn assert_close(got: &[f64], want: &[f64], tol: f64, what: &str) -> Result<(), TestCaseError> {
    prop_assert_eq!(got.len(), want.len(), "{}: lengths", what);
    let bound = tol * (1.0 + max_abs(want));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        prop_assert!(
            (g - w).abs() <= bound,
            "{}[{}]: got {:e}, expected {:e} (difference {:e} > {:e})",
            what,
            i,
            g,
            w,
            (g - w).abs(),
            bound
        );
    }
    Ok(())
}

fn axpy(q: &[f64], a: f64, d: &[f64]) -> Vec<f64> {
    q.iter().zip(d).map(|(x, y)| x + a * y).collect()
}

fn unit(n: usize, j: usize) -> Vec<f64> {
    let mut e = vec![0.0; n];
    e[j] = 1.0;
    e
}

/// Central differences of a function of q: rows × dof, row-major.
fn fd_jacobian(ip: &Interpreter, name: &str, q: &[f64], h: f64) -> Vec<f64> {
    let n = q.len();
    let rows = eval(ip, name, q, &[]).len();
    let mut jac = vec![0.0; rows * n];
    for j in 0..n {
        let e = unit(n, j);
        let plus = eval(ip, name, &axpy(q, h, &e), &[]);
        let minus = eval(ip, name, &axpy(q, -h, &e), &[]);
        for r in 0..rows {
            jac[r * n + j] = (plus[r] - minus[r]) / (2.0 * h);
        }
    }
    jac
}

/// A (rows × n, row-major) times a vector.
fn mat_vec(a: &[f64], x: &[f64]) -> Vec<f64> {
    let n = x.len();
    assert_eq!(a.len() % n, 0);
    a.chunks(n)
        .map(|row| row.iter().zip(x).map(|(p, q)| p * q).sum())
        .collect()
}

/// d/dε [J(q + ε q̇) q̇] at ε = 0, by central differences.
fn fd_convective(ip: &Interpreter, jacobian: &str, q: &[f64], qd: &[f64], h: f64) -> Vec<f64> {
    let plus = mat_vec(&eval(ip, jacobian, &axpy(q, h, qd), &[]), qd);
    let minus = mat_vec(&eval(ip, jacobian, &axpy(q, -h, qd), &[]), qd);
    plus.iter()
        .zip(&minus)
        .map(|(p, m)| (p - m) / (2.0 * h))
        .collect()
}

/// Lower-triangular Cholesky factor of a symmetric n × n matrix (row-major),
/// or `None` if a pivot is not positive.
fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            if i == j {
                let d = a[i * n + i] - s;
                if d <= 0.0 || !d.is_finite() {
                    return None;
                }
                l[i * n + i] = d.sqrt();
            } else {
                l[i * n + j] = (a[i * n + j] - s) / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// Solves L Lᵀ x = b.
fn cholesky_solve(l: &[f64], b: &[f64]) -> Vec<f64> {
    let n = b.len();
    let mut y = vec![0.0; n];
    for i in 0..n {
        let s: f64 = (0..i).map(|k| l[i * n + k] * y[k]).sum();
        y[i] = (b[i] - s) / l[i * n + i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| l[k * n + i] * x[k]).sum();
        x[i] = (y[i] - s) / l[i * n + i];
    }
    x
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Names of the position functions whose Jacobian and convective term are
/// generated: `(position, jacobian, convective)`.
fn kinematic_triples(ip: &Interpreter) -> Vec<(String, String, String)> {
    let mut v = vec![(
        "body_poses".to_string(),
        "body_jacobians".to_string(),
        "body_convective".to_string(),
    )];
    let names = ip
        .model
        .points
        .iter()
        .map(|p| p.name.clone())
        .chain(["com".to_string()]);
    for p in names {
        v.push((
            format!("{p}_position"),
            format!("{p}_jacobian"),
            format!("{p}_jdot_qd"),
        ));
    }
    v
}

/// Bodies that never move: the root of a fixed-base model and what is welded
/// to it. The centre of mass and the momenta are those of the other bodies.
fn moves(model: &Model, b: usize) -> bool {
    match model.bodies[b].attachment {
        Attachment::Root => model.root == Root::Floating,
        Attachment::Fixed { parent, .. } => moves(model, parent),
        Attachment::Revolute { .. } => true,
    }
}

/// Mass of the moving bodies.
fn moving_mass(model: &Model) -> f64 {
    (0..model.bodies.len())
        .filter(|&b| moves(model, b))
        .map(|b| model.bodies[b].mass)
        .sum()
}

/// Q = [0, 0, 0, τ…] on a floating base, [τ…] on a fixed one.
fn generalized_forces(ip: &Interpreter, tau: &[f64]) -> Vec<f64> {
    let base = ip.model.base_dof();
    let mut q = vec![0.0; ip.dof()];
    q[base..].copy_from_slice(tau);
    q
}

/// q̈ from M̄ q̈ = d_EOM + Q.
fn accelerations(ip: &Interpreter, q: &[f64], qd: &[f64], forces: &[f64]) -> Vec<f64> {
    let n = ip.dof();
    let m = eval(ip, "mass_matrix", q, &[]);
    let d = eval(ip, "d_eom", q, qd);
    let rhs: Vec<f64> = d.iter().zip(forces).map(|(a, b)| a + b).collect();
    let l = cholesky(&m, n).expect("mass matrix is positive definite");
    cholesky_solve(&l, &rhs)
}

// ---------------------------------------------------------------------------
// Properties, for any model

fn shapes_are_consistent(ip: &Interpreter) {
    let n = ip.dof();
    let nb = ip.model.bodies.len();
    let (q, qd) = (vec![0.1; n], vec![0.2; n]);
    let len = |name: &str| eval(ip, name, &q, &qd).len();
    assert_eq!(len("body_poses"), 3 * nb);
    assert_eq!(len("body_jacobians"), 3 * nb * n);
    assert_eq!(len("body_convective"), 3 * nb);
    assert_eq!(len("body_angles"), nb);
    assert_eq!(len("mass_matrix"), n * n);
    assert_eq!(len("d_eom"), n);
    assert_eq!(len("linear_momentum_rows"), 2 * n);
    assert_eq!(len("angular_momentum_row"), n);
    assert_eq!(len("kinetic_energy"), 1);
    assert_eq!(len("potential_energy"), 1);
    for (p, j, c) in kinematic_triples(ip) {
        if p != "body_poses" {
            assert_eq!((len(&p), len(&j), len(&c)), (2, 2 * n, 2), "{p}");
        }
    }
    for (i, f) in ip.functions().iter().enumerate() {
        assert_eq!(ip.shape(i).len(), f.outputs.len(), "{}", f.name);
        assert_eq!(
            eval(ip, &f.name, &q, &qd).len(),
            f.outputs.len(),
            "{}",
            f.name
        );
    }
    // The combined function is exactly M̄ followed by d_EOM.
    let both = eval(ip, "mass_matrix_and_d_eom", &q, &qd);
    let (m, d) = (eval(ip, "mass_matrix", &q, &qd), eval(ip, "d_eom", &q, &qd));
    assert_eq!(both.len(), n * n + n);
    assert_eq!(&both[..n * n], &m[..]);
    assert_eq!(&both[n * n..], &d[..]);
    // Each point's combined function is exactly r_p, J_p and J̇_p q̇.
    for point in &ip.model.points {
        let name = &point.name;
        let both = eval(ip, &format!("{name}_kinematics"), &q, &qd);
        let parts = [
            eval(ip, &format!("{name}_position"), &q, &qd),
            eval(ip, &format!("{name}_jacobian"), &q, &qd),
            eval(ip, &format!("{name}_jdot_qd"), &q, &qd),
        ]
        .concat();
        assert_eq!(both, parts, "{name}");
    }
    // 11 body-level functions plus four per point and three for the COM.
    assert_eq!(ip.functions().len(), 11 + 4 * ip.model.points.len() + 3);
}

fn jacobians_match_differences(ip: &Interpreter, q: &[f64]) -> Result<(), TestCaseError> {
    // h and tolerance: see the file header.
    for (pos, jac, _) in kinematic_triples(ip) {
        let fd = fd_jacobian(ip, &pos, q, 1e-5);
        let got = eval(ip, &jac, q, &[]);
        assert_close(&got, &fd, 1e-8, &jac)?;
    }
    Ok(())
}

fn convective_terms_match_differences(
    ip: &Interpreter,
    q: &[f64],
    qd: &[f64],
) -> Result<(), TestCaseError> {
    for (_, jac, conv) in kinematic_triples(ip) {
        let fd = fd_convective(ip, &jac, q, qd, 1e-5);
        let got = eval(ip, &conv, q, qd);
        assert_close(&got, &fd, 1e-7, &conv)?;
    }
    // The angle rows of the body convective term are exactly 0 (φ is linear in q).
    let g = eval(ip, "body_convective", q, qd);
    for b in 0..ip.model.bodies.len() {
        prop_assert_eq!(g[3 * b + 2], 0.0);
    }
    Ok(())
}

fn mass_matrix_is_tmt(ip: &Interpreter, q: &[f64], qd: &[f64]) -> Result<(), TestCaseError> {
    let n = ip.dof();
    let m = eval(ip, "mass_matrix", q, &[]);
    // Symmetric: the same expression in both triangles, so bit for bit.
    for i in 0..n {
        for j in 0..i {
            prop_assert_eq!(
                m[i * n + j].to_bits(),
                m[j * n + i].to_bits(),
                "M[{}][{}]",
                i,
                j
            );
        }
    }
    // Positive definite: Cholesky succeeds with pivots well above rounding.
    let l = cholesky(&m, n);
    prop_assert!(
        l.is_some(),
        "mass matrix not positive definite at q = {:?}",
        q
    );
    let l = l.unwrap();
    let max_diag = (0..n).map(|i| m[i * n + i]).fold(0.0, f64::max);
    for i in 0..n {
        let pivot = l[i * n + i] * l[i * n + i];
        prop_assert!(pivot > 1e-10 * max_diag, "pivot {} = {:e}", i, pivot);
    }
    // M̄ = Σ_b T̄_bᵀ diag(m_b, m_b, I_b) T̄_b from the body Jacobians.
    let tbar = eval(ip, "body_jacobians", q, &[]);
    let mut want = vec![0.0; n * n];
    for (b, body) in ip.model.bodies.iter().enumerate() {
        let w = [body.mass, body.mass, body.inertia];
        for (r, &wr) in w.iter().enumerate() {
            let row = &tbar[(3 * b + r) * n..(3 * b + r + 1) * n];
            for i in 0..n {
                for j in 0..n {
                    want[i * n + j] += wr * row[i] * row[j];
                }
            }
        }
    }
    // + diag(armature) on the joint coordinates (SPEC.md §5).
    for (k, j) in ip.model.joints.iter().enumerate() {
        let c = ip.model.base_dof() + k;
        want[c * n + c] += j.armature;
    }
    assert_close(&m, &want, 1e-12, "mass_matrix")?;
    // KE = ½ q̇ᵀ M̄ q̇ (built independently, from body velocities).
    let ke = eval(ip, "kinetic_energy", q, qd)[0];
    let want_ke = 0.5 * dot(qd, &mat_vec(&m, qd));
    assert_close(&[ke], &[want_ke], 1e-12, "kinetic_energy")?;
    prop_assert!(ke >= 0.0);
    Ok(())
}

fn momenta_are_consistent(ip: &Interpreter, q: &[f64], qd: &[f64]) -> Result<(), TestCaseError> {
    let n = ip.dof();
    let total = moving_mass(&ip.model);
    let lin = eval(ip, "linear_momentum_rows", q, &[]);
    let jc = eval(ip, "com_jacobian", q, &[]);
    let want: Vec<f64> = jc.iter().map(|x| total * x).collect();
    assert_close(&lin, &want, 1e-12, "linear_momentum_rows")?;

    // Angular momentum about the COM: Σ (c_b − c) × m_b v_b + I_b ω_b, with
    // the velocities from T̄ q̇.
    let poses = eval(ip, "body_poses", q, &[]);
    let vel = mat_vec(&eval(ip, "body_jacobians", q, &[]), qd);
    let c = eval(ip, "com_position", q, &[]);
    let mut want_l = 0.0;
    let mut com = [0.0, 0.0];
    for (b, body) in ip.model.bodies.iter().enumerate() {
        let (rx, ry) = (poses[3 * b] - c[0], poses[3 * b + 1] - c[1]);
        let (vx, vy, w) = (vel[3 * b], vel[3 * b + 1], vel[3 * b + 2]);
        want_l += body.mass * (rx * vy - ry * vx) + body.inertia * w;
        if moves(&ip.model, b) {
            com[0] += body.mass * poses[3 * b] / total;
            com[1] += body.mass * poses[3 * b + 1] / total;
        } else {
            // A body of the world: no velocity at all.
            prop_assert!(max_abs(&vel[3 * b..3 * b + 3]) == 0.0);
        }
    }
    assert_close(&c, &com, 1e-12, "com_position")?;
    // p = Σ m_b v_b.
    let p_want: Vec<f64> = [0, 1]
        .map(|axis| {
            (0..ip.model.bodies.len())
                .map(|b| ip.model.bodies[b].mass * vel[3 * b + axis])
                .sum::<f64>()
        })
        .to_vec();
    assert_close(&mat_vec(&lin, qd), &p_want, 1e-12, "linear momentum")?;
    let row = eval(ip, "angular_momentum_row", q, &[]);
    prop_assert_eq!(row.len(), n);
    assert_close(&[dot(&row, qd)], &[want_l], 1e-12, "angular momentum")?;
    if ip.model.root == Root::Floating {
        // Translating the whole body adds no momentum about its own COM.
        let scale = 1.0 + max_abs(&row);
        prop_assert!(row[0].abs() <= 1e-12 * scale && row[1].abs() <= 1e-12 * scale);
    }
    Ok(())
}

/// d(KE + PE)/dt = q̇ᵀ Q along the motion M̄ q̈ = d_EOM + Q.
///
/// By the chain rule dE/dt = (∂E/∂q) q̇ + (∂KE/∂q̇) q̈:
/// - the first term by a central difference of E along q̇ in q, h = 1e-5
///   (relative truncation (h ω)² / 6 ≤ 4e-9; rounding ε |E| / h ≤ 2e-16 ·
///   60 J / 1e-5 ≈ 1e-9 J/s);
/// - the second by a central difference along q̈ in q̇: KE is quadratic in q̇,
///   so it is exact up to rounding whatever the step (h = 1e-3).
///
/// Tolerance 1e-7 of the size of the terms plus 1e-8 W absolute: over an
/// order above the estimates (observed: below 2e-11 relative); a missing
/// force term (gravity on one body, a wrong convective sign) changes the
/// balance by 1e-2 of the terms or more.
fn energy_balance(
    ip: &Interpreter,
    q: &[f64],
    qd: &[f64],
    tau_unit: &[f64],
) -> Result<(), TestCaseError> {
    let tau: Vec<f64> = ip
        .model
        .joints
        .iter()
        .zip(tau_unit)
        .map(|(j, u)| u * j.max_torque)
        .collect();
    let forces = generalized_forces(ip, &tau);
    let qdd = accelerations(ip, q, qd, &forces);
    let energy = |q: &[f64], qd: &[f64]| {
        eval(ip, "kinetic_energy", q, qd)[0] + eval(ip, "potential_energy", q, &[])[0]
    };
    let h = 1e-5;
    let d1 = (energy(&axpy(q, h, qd), qd) - energy(&axpy(q, -h, qd), qd)) / (2.0 * h);
    let h2 = 1e-3;
    let ke = |v: &[f64]| eval(ip, "kinetic_energy", q, v)[0];
    let d2 = (ke(&axpy(qd, h2, &qdd)) - ke(&axpy(qd, -h2, &qdd))) / (2.0 * h2);
    let power = dot(qd, &forces);
    let bound = 1e-7 * (d1.abs() + d2.abs() + power.abs()) + 1e-8;
    prop_assert!(
        (d1 + d2 - power).abs() <= bound,
        "dE/dt = {:e} + {:e} = {:e}, q̇ᵀQ = {:e} (difference {:e} > {:e})",
        d1,
        d2,
        d1 + d2,
        power,
        (d1 + d2 - power).abs(),
        bound
    );
    Ok(())
}

/// A floating body under gravity and internal torques: the COM accelerates
/// at (0, −g) and the angular momentum about the COM is constant.
///
/// COM acceleration J_c q̈ + J̇_c q̇ is exact arithmetic (1e-9 relative to the
/// size of its terms, for the solve). dL/dt = a q̈ + (d a/dt) q̇ with d a/dt by
/// a central difference along q̇ (h = 1e-5, as for the Jacobians): relative
/// truncation (h ω)² / 6 ≤ 4e-9 on each of the two terms, which cancel; the
/// tolerance is 1e-6 of their size (observed: below 1e-8).
fn floating_base_balances(
    ip: &Interpreter,
    q: &[f64],
    qd: &[f64],
    tau_unit: &[f64],
) -> Result<(), TestCaseError> {
    let tau: Vec<f64> = ip
        .model
        .joints
        .iter()
        .zip(tau_unit)
        .map(|(j, u)| u * j.max_torque)
        .collect();
    let forces = generalized_forces(ip, &tau);
    let qdd = accelerations(ip, q, qd, &forces);
    let g = ip.model.gravity;

    let jc = eval(ip, "com_jacobian", q, &[]);
    let jdot = eval(ip, "com_jdot_qd", q, qd);
    let a_terms = mat_vec(&jc, &qdd);
    let acc: Vec<f64> = a_terms.iter().zip(&jdot).map(|(a, b)| a + b).collect();
    let scale = max_abs(&a_terms) + max_abs(&jdot) + g;
    prop_assert!(
        acc[0].abs() <= 1e-9 * scale && (acc[1] + g).abs() <= 1e-9 * scale,
        "COM acceleration {:?}, expected [0, {}]",
        acc,
        -g
    );

    let h = 1e-5;
    let row = eval(ip, "angular_momentum_row", q, &[]);
    let plus = eval(ip, "angular_momentum_row", &axpy(q, h, qd), &[]);
    let minus = eval(ip, "angular_momentum_row", &axpy(q, -h, qd), &[]);
    let row_dot: Vec<f64> = plus
        .iter()
        .zip(&minus)
        .map(|(p, m)| (p - m) / (2.0 * h))
        .collect();
    let (t1, t2) = (dot(&row, &qdd), dot(&row_dot, qd));
    let bound = 1e-6 * (t1.abs() + t2.abs()) + 1e-9;
    prop_assert!(
        (t1 + t2).abs() <= bound,
        "dL/dt = {:e} + {:e} = {:e}, expected 0",
        t1,
        t2,
        t1 + t2
    );
    Ok(())
}

// ---------------------------------------------------------------------------
// The tests, per model

fn state(dof: usize, joints: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>)> {
    (
        prop::collection::vec(-2.0..2.0f64, dof),
        prop::collection::vec(-3.0..3.0f64, dof),
        prop::collection::vec(-1.0..1.0f64, joints),
    )
}

macro_rules! model_tests {
    ($module:ident, $model:expr, floating: $floating:literal) => {
        mod $module {
            use super::*;

            fn ip() -> &'static Interpreter {
                &$model
            }

            #[test]
            fn shapes() {
                assert_eq!(ip().model.root == Root::Floating, $floating);
                shapes_are_consistent(ip());
            }

            proptest! {
                #![proptest_config(config())]

                #[test]
                fn jacobians((q, _, _) in state(ip().dof(), ip().model.joints.len())) {
                    jacobians_match_differences(ip(), &q)?;
                }

                #[test]
                fn convective_terms((q, qd, _) in state(ip().dof(), ip().model.joints.len())) {
                    convective_terms_match_differences(ip(), &q, &qd)?;
                }

                #[test]
                fn mass_matrix((q, qd, _) in state(ip().dof(), ip().model.joints.len())) {
                    mass_matrix_is_tmt(ip(), &q, &qd)?;
                }

                #[test]
                fn momenta((q, qd, _) in state(ip().dof(), ip().model.joints.len())) {
                    momenta_are_consistent(ip(), &q, &qd)?;
                }

                #[test]
                fn energy((q, qd, tau) in state(ip().dof(), ip().model.joints.len())) {
                    energy_balance(ip(), &q, &qd, &tau)?;
                }

                #[test]
                fn floating_balances((q, qd, tau) in state(ip().dof(), ip().model.joints.len())) {
                    if $floating {
                        floating_base_balances(ip(), &q, &qd, &tau)?;
                    }
                }
            }
        }
    };
}

model_tests!(cat7, CAT7, floating: true);
model_tests!(hopper3, HOPPER3, floating: true);
model_tests!(pendulum2, PENDULUM2, floating: false);
model_tests!(chain5, CHAIN5, floating: true);
model_tests!(cat7_armature, CAT7_ARMATURE, floating: true);

/// The checks above can fail: a Jacobian compared with the differences of
/// another point's position is rejected.
#[test]
fn negative_control_mismatched_jacobian() {
    let ip = &*CAT7;
    let q = [0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 0.7, -0.8];
    let fd = fd_jacobian(ip, "front_tip_position", &q, 1e-5);
    let right = eval(ip, "front_tip_jacobian", &q, &[]);
    let wrong = eval(ip, "front_knee_jacobian", &q, &[]);
    assert!(assert_close(&right, &fd, 1e-8, "right").is_ok());
    assert!(assert_close(&wrong, &fd, 1e-8, "wrong").is_err());
    // And a convective term of the wrong sign.
    let qd = [1.0, -1.0, 2.0, -2.0, 1.5, -0.5, 0.3, 2.5];
    let fd = fd_convective(ip, "front_tip_jacobian", &q, &qd, 1e-5);
    let neg: Vec<f64> = eval(ip, "front_tip_jdot_qd", &q, &qd)
        .iter()
        .map(|x| -x)
        .collect();
    assert!(assert_close(&neg, &fd, 1e-7, "negated").is_err());
}

// ---------------------------------------------------------------------------
// Hand-checked values

/// A fixed-base pendulum at rest: d_EOM is the gravity torque.
#[test]
fn pendulum2_gravity_torque_by_hand() {
    let ip = &*PENDULUM2;
    // q1 = 0.3, q2 = 0: both links straight, swung by 0.3 rad.
    let q = [0.3, 0.0];
    let d = eval(ip, "d_eom", &q, &[0.0, 0.0]);
    let g = 9.81;
    // Upper: 1 kg at 0.15 m; lower: 0.5 kg at 0.45 m from the pivot.
    let arm = 1.0 * 0.15 + 0.5 * 0.45;
    let want0 = -g * arm * 0.3f64.sin();
    let want1 = -g * 0.5 * 0.15 * 0.3f64.sin();
    assert!((d[0] - want0).abs() < 1e-12, "{} vs {}", d[0], want0);
    assert!((d[1] - want1).abs() < 1e-12, "{} vs {}", d[1], want1);
    // Potential energy: Σ m g y (the stand's COM is at the origin).
    let pe = eval(ip, "potential_energy", &q, &[])[0];
    let want_pe = -g * arm * 0.3f64.cos();
    assert!((pe - want_pe).abs() < 1e-12, "{pe} vs {want_pe}");
    // The COM is that of the moving links (the stand is part of the world):
    // 1.5 kg, 0.375 kg·m from the pivot.
    let com = eval(ip, "com_position", &q, &[]);
    assert!((com[0] - 0.25 * 0.3f64.sin()).abs() < 1e-15, "{com:?}");
    assert!((com[1] + 0.25 * 0.3f64.cos()).abs() < 1e-15, "{com:?}");
    // The tip: 0.6 m from the pivot along the links.
    let tip = eval(ip, "tip_position", &q, &[]);
    assert!((tip[0] - 0.6 * 0.3f64.sin()).abs() < 1e-15);
    assert!((tip[1] + 0.6 * 0.3f64.cos()).abs() < 1e-15);
}

/// cat7 in the zero configuration: the points are where SPEC.md §3 puts them.
#[test]
fn cat7_zero_configuration() {
    let ip = &*CAT7;
    let q = [0.0; 8];
    let at = |name: &str| eval(ip, &format!("{name}_position"), &q, &[]);
    let close =
        |a: Vec<f64>, b: [f64; 2]| (a[0] - b[0]).abs() < 1e-15 && (a[1] - b[1]).abs() < 1e-15;
    assert!(close(at("nose"), [0.22, 0.0]));
    assert!(close(at("front_knee"), [0.106, -0.10]));
    assert!(close(at("front_tip"), [0.106, -0.20]));
    assert!(close(at("rump"), [-0.146, 0.0]));
    assert!(close(at("rear_knee"), [-0.146, -0.11]));
    assert!(close(at("rear_tip"), [-0.146, -0.23]));
    assert!(close(at("tail_tip"), [-0.146, 0.27]));
    // The angles of all bodies are zero; a waist bend turns hip, tail and
    // back leg together.
    let mut q = [0.0; 8];
    q[2] = 0.1; // theta
    q[3] = 0.5; // qw
    let angles = eval(ip, "body_angles", &q, &[]);
    let want = [0.1, 0.6, 0.6, 0.6, 0.1, 0.1, 0.6, 0.6];
    for (a, w) in angles.iter().zip(want) {
        assert!((a - w).abs() < 1e-15, "{angles:?}");
    }
}
