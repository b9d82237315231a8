//! A hand-solved golden check of the generated code: `models/pendulum2.ron`
//! is the textbook double pendulum.
//!
//! From the file: the root `stand` is welded to the world at the origin
//! (it never moves, so it adds nothing to M̄ or d_EOM); link `upper` hangs
//! from the origin on joint `q1`, mass m1 = 1.0, inertia I1 = 0.0075 about its
//! COM, COM lc1 = 0.15 below the joint, length l1 = 0.3 (joint `q2` at
//! (0, −0.3)); link `lower` hangs on `q2` (angle relative to `upper`), mass
//! m2 = 0.5, I2 = 0.00375, COM lc2 = 0.15 below its joint; point `tip` at
//! (0, −0.3) on `lower`, `elbow` at (0, −0.3) on `upper`. Gravity g = 9.81
//! along −y; angles counter-clockwise positive; q = 0 hangs straight down.
//!
//! With s1 = sin q1, c2 = cos q2, s12 = sin(q1 + q2), …, the link COMs are
//! (lc1 s1, −lc1 c1) and (l1 s1 + lc2 s12, −l1 c1 − lc2 c12), and
//!
//!   M̄11 = m1 lc1² + I1 + m2 (l1² + lc2² + 2 l1 lc2 c2) + I2
//!       = 0.0225 + 0.0075 + 0.5 (0.09 + 0.0225 + 0.09 c2) + 0.00375
//!       = 0.09 + 0.045 c2
//!   M̄12 = m2 (lc2² + l1 lc2 c2) + I2 = 0.01125 + 0.0225 c2 + 0.00375
//!       = 0.015 + 0.0225 c2
//!   M̄22 = m2 lc2² + I2 = 0.01125 + 0.00375 = 0.015
//!
//! h = m2 l1 lc2 s2 = 0.0225 s2; gravity torques g (m1 lc1 + m2 l1) s1 +
//! g m2 lc2 s12 = 9.81·0.3 s1 + 9.81·0.075 s12 = 2.943 s1 + 0.73575 s12 on q1
//! and 0.73575 s12 on q2. M̄ q̈ + C q̇ + G = τ, so d_EOM = −C q̇ − G:
//!
//!   d1 =  0.0225 s2 (2 q̇1 q̇2 + q̇2²) − 2.943 s1 − 0.73575 s12
//!   d2 = −0.0225 s2 q̇1²              − 0.73575 s12
//!
//! Potential energy Σ m g y = −(9.81·0.15 + 9.81·0.5·0.3) c1 − 9.81·0.5·0.15 c12
//! = −2.943 c1 − 0.73575 c12; at q = 0: −3.67875 J.

use catland::models::pendulum2;
use catland_runtime::Model;
use nalgebra::{Matrix2, Vector2};

fn mass_matrix_by_hand(q1: f64, q2: f64) -> Matrix2<f64> {
    let _ = q1; // M̄ depends on the relative angle only
    let c2 = q2.cos();
    let m11 = 0.09 + 0.045 * c2;
    let m12 = 0.015 + 0.0225 * c2;
    let m22 = 0.015;
    Matrix2::new(m11, m12, m12, m22)
}

fn d_eom_by_hand(q1: f64, q2: f64, qd1: f64, qd2: f64) -> Vector2<f64> {
    let (s1, s2, s12) = (q1.sin(), q2.sin(), (q1 + q2).sin());
    let d1 = 0.0225 * s2 * (2.0 * qd1 * qd2 + qd2 * qd2) - 2.943 * s1 - 0.73575 * s12;
    let d2 = -0.0225 * s2 * qd1 * qd1 - 0.73575 * s12;
    Vector2::new(d1, d2)
}

fn tip_by_hand(q1: f64, q2: f64) -> Vector2<f64> {
    let (s1, c1, s12, c12) = (q1.sin(), q1.cos(), (q1 + q2).sin(), (q1 + q2).cos());
    Vector2::new(0.3 * s1 + 0.3 * s12, -0.3 * c1 - 0.3 * c12)
}

fn tip_jacobian_by_hand(q1: f64, q2: f64) -> nalgebra::Matrix2<f64> {
    let (s1, c1, s12, c12) = (q1.sin(), q1.cos(), (q1 + q2).sin(), (q1 + q2).cos());
    Matrix2::new(
        0.3 * c1 + 0.3 * c12,
        0.3 * c12,
        0.3 * s1 + 0.3 * s12,
        0.3 * s12,
    )
}

fn tip_jdot_qd_by_hand(q1: f64, q2: f64, qd1: f64, qd2: f64) -> Vector2<f64> {
    let (s1, c1, s12, c12) = (q1.sin(), q1.cos(), (q1 + q2).sin(), (q1 + q2).cos());
    let w12 = qd1 + qd2;
    Vector2::new(
        -0.3 * s1 * qd1 * qd1 - 0.3 * s12 * w12 * w12,
        0.3 * c1 * qd1 * qd1 + 0.3 * c12 * w12 * w12,
    )
}

fn potential_by_hand(q1: f64, q2: f64) -> f64 {
    -2.943 * q1.cos() - 0.73575 * (q1 + q2).cos()
}

/// The states checked: rest, the inverted equilibrium, and a spread of
/// angles (both signs, beyond ±π/2) and speeds.
const STATES: &[[f64; 4]] = &[
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, -1.0],
    [std::f64::consts::PI, 0.0, 0.0, 0.0],
    [0.3, 0.5, 0.0, 0.0],
    [0.3, 0.5, 1.2, -0.7],
    [-1.1, 2.0, -2.5, 3.0],
    [2.5, -1.3, 4.0, 0.5],
    [-2.9, 0.1, 0.0, 5.0],
    [1.0, std::f64::consts::FRAC_PI_2, -1.0, -1.0],
];

/// `|got − want| ≤ 1e-12 · max(1, |want|)`: the hand formulas and the
/// generated code differ only in the order of a few roundings (≲ 1e-16).
fn assert_close(what: &str, state: &[f64; 4], got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= 1e-12 * w.abs().max(1.0),
            "{what}[{i}] at (q, q̇) = {state:?}: generated {g}, by hand {w} (|Δ| = {:e})",
            (g - w).abs()
        );
    }
}

#[test]
fn coordinates_are_the_two_joint_angles() {
    assert_eq!(pendulum2::DOF, 2);
    assert!(!pendulum2::INFO.floating_base);
    assert_eq!(pendulum2::INFO.coordinates, &["q1", "q2"]);
    assert_eq!(pendulum2::INFO.gravity, 9.81);
}

#[test]
fn mass_matrix_matches_the_hand_solution() {
    for s in STATES {
        let q = Vector2::new(s[0], s[1]);
        let got = pendulum2::mass_matrix(&q);
        let want = mass_matrix_by_hand(s[0], s[1]);
        assert_close("M̄", s, got.as_slice(), want.as_slice());
        assert_close(
            "M̄ (trait)",
            s,
            pendulum2::Model.mass_matrix(&q).as_slice(),
            want.as_slice(),
        );
    }
}

#[test]
fn d_eom_matches_the_hand_solution() {
    for s in STATES {
        let (q, qd) = (Vector2::new(s[0], s[1]), Vector2::new(s[2], s[3]));
        let want = d_eom_by_hand(s[0], s[1], s[2], s[3]);
        assert_close(
            "d_EOM",
            s,
            pendulum2::d_eom(&q, &qd).as_slice(),
            want.as_slice(),
        );
        assert_close(
            "d_EOM (trait)",
            s,
            pendulum2::Model.d_eom(&q, &qd).as_slice(),
            want.as_slice(),
        );
    }
}

#[test]
fn hanging_and_inverted_rest_are_equilibria() {
    let zero = Vector2::zeros();
    assert_eq!(pendulum2::d_eom(&zero, &zero), Vector2::zeros());
    let up = pendulum2::d_eom(&Vector2::new(std::f64::consts::PI, 0.0), &zero);
    assert!(up.amax() < 1e-14, "inverted rest: d_EOM = {up}");
    // Displaced to q1 > 0 (counter-clockwise), gravity pulls back (negative).
    let d = pendulum2::d_eom(&Vector2::new(0.2, 0.0), &zero);
    assert!(
        d[0] < 0.0 && d[1] < 0.0,
        "restoring torques expected, got {d}"
    );
}

#[test]
fn tip_kinematics_match_the_hand_solution() {
    for s in STATES {
        let (q, qd) = (Vector2::new(s[0], s[1]), Vector2::new(s[2], s[3]));
        assert_close(
            "tip position",
            s,
            pendulum2::tip_position(&q).as_slice(),
            tip_by_hand(s[0], s[1]).as_slice(),
        );
        assert_close(
            "tip Jacobian",
            s,
            pendulum2::tip_jacobian(&q).as_slice(),
            tip_jacobian_by_hand(s[0], s[1]).as_slice(),
        );
        assert_close(
            "tip J̇q̇",
            s,
            pendulum2::tip_jdot_qd(&q, &qd).as_slice(),
            tip_jdot_qd_by_hand(s[0], s[1], s[2], s[3]).as_slice(),
        );
        let elbow = Vector2::new(0.3 * s[0].sin(), -0.3 * s[0].cos());
        assert_close(
            "elbow position",
            s,
            pendulum2::elbow_position(&q).as_slice(),
            elbow.as_slice(),
        );
    }
}

#[test]
fn energies_match_the_hand_solution() {
    for s in STATES {
        let (q, qd) = (Vector2::new(s[0], s[1]), Vector2::new(s[2], s[3]));
        let pe = potential_by_hand(s[0], s[1]);
        assert_close(
            "potential energy",
            s,
            &[pendulum2::potential_energy(&q)],
            &[pe],
        );
        let ke = 0.5 * (qd.transpose() * mass_matrix_by_hand(s[0], s[1]) * qd)[0];
        assert_close(
            "kinetic energy",
            s,
            &[pendulum2::kinetic_energy(&q, &qd)],
            &[ke],
        );
    }
}

#[test]
fn at_zero_the_tip_is_at_0_minus_0_6_and_the_potential_energy_is_known() {
    let q = Vector2::zeros();
    let tip = pendulum2::tip_position(&q);
    assert!(
        (tip - Vector2::new(0.0, -0.6)).amax() < 1e-15,
        "tip at q = 0: {tip}"
    );
    let elbow = pendulum2::elbow_position(&q);
    assert!(
        (elbow - Vector2::new(0.0, -0.3)).amax() < 1e-15,
        "elbow at q = 0: {elbow}"
    );
    // −(1.0·9.81·0.15 + 0.5·9.81·0.45) = −(1.4715 + 2.20725); the stand sits at y = 0.
    let pe = pendulum2::potential_energy(&q);
    assert!((pe - (-3.67875)).abs() < 1e-12, "PE at q = 0: {pe}");
    // The hand-written M̄ at q = 0.
    let m = pendulum2::mass_matrix(&q);
    let want = Matrix2::new(0.135, 0.0375, 0.0375, 0.015);
    assert!((m - want).amax() < 1e-15, "M̄(0) = {m}");
}
