//! Paper Eq. (3) on cat7: momentum balance, restitution law, no energy gain,
//! release of pulling contacts, plastic joint stops.

use catland::models::cat7;
use catland_runtime::Model as _;
use catland_runtime::dynamics::impact::{ImpactConstraint, solve_impact};
use nalgebra::{DVector, SVector};

type V8 = SVector<f64, 8>;

/// Landing-like states: falling at ~3 m/s with joints moving.
fn state(k: usize) -> (V8, V8) {
    let f = k as f64;
    let q = V8::from([
        0.0,
        0.25,
        0.4 - 0.1 * f,
        1.4,
        -0.05,
        0.1,
        0.05,
        -0.1 - 0.05 * f,
    ]);
    let qd = V8::from([0.3, -3.0, 0.2 * f, 0.0, 2.0, -1.0, -2.0 + f, 1.0]);
    (q, qd)
}

/// A contact with the same restitution on both rows (E = e·I).
fn contact(name: &str, q: &V8, e: f64) -> ImpactConstraint {
    let i = cat7::INFO.point_index(name).unwrap();
    ImpactConstraint::contact(name, &cat7::Model.point_jacobian(i, q), e, e)
}

#[test]
fn momentum_balance_restitution_and_energy() {
    let m = cat7::Model;
    for k in 0..5 {
        for e in [0.0, 0.05, 0.5, 1.0] {
            let (q, qd) = state(k);
            let mm = m.mass_matrix(&q);
            let c = [contact("rear_tip", &q, e)];
            let r = solve_impact(&mm, &qd, &c).unwrap();
            assert!(r.released.is_empty(), "a falling tip pushes");
            let rho = &r.impulses[0].1;
            // Δ(M̄ q̇) = Jᵀ ρ.
            let j = &c[0].jacobian;
            let lhs = DVector::from_column_slice((mm * (r.qd_plus - qd)).as_slice());
            assert!((lhs - j.transpose() * rho).amax() < 1e-10);
            // Restitution on the contact rows: J q̇⁺ = −E J q̇⁻.
            let (vm, vp) = (
                j * DVector::from_column_slice(qd.as_slice()),
                j * DVector::from_column_slice(r.qd_plus.as_slice()),
            );
            assert!((&vp + e * &vm).amax() < 1e-10, "{vp} vs {vm}");
            assert!(rho[1] > 0.0, "normal impulse pushes");
            // With E = e·I, ΔKE = −½ (1 − e²) v⁻ᵀ A⁻¹ v⁻ (A the Delassus
            // matrix J M̄⁻¹ Jᵀ): never a rise for e ≤ 1, no loss at e = 1.
            // (Different coefficients per row can gain energy: Kane's
            // paradox; the runtime issue has to choose E with that in mind.)
            let (ke0, ke1) = (m.kinetic_energy(&q, &qd), m.kinetic_energy(&q, &r.qd_plus));
            assert!(ke1 <= ke0 * (1.0 + 1e-12), "KE {ke0} → {ke1}");
            if e == 1.0 {
                assert!((ke1 - ke0).abs() < 1e-10 * ke0, "elastic: KE {ke0} → {ke1}");
            }
        }
    }
}

#[test]
fn a_pulling_contact_is_released_and_the_impact_solved_again() {
    let m = cat7::Model;
    let (q, qd) = state(0);
    let mm = m.mass_matrix(&q);
    // The front tip moves up relative to the ground (flip its velocity):
    // pinning it would need a pulling impulse.
    let i = cat7::INFO.point_index("front_tip").unwrap();
    let mut qd_up = qd;
    qd_up[1] = 3.0;
    let v = m.point_jacobian(i, &q) * qd_up;
    assert!(v.y > 0.0, "front tip rises: {v}");
    let c = [contact("front_tip", &q, 0.0)];
    let r = solve_impact(&mm, &qd_up, &c).unwrap();
    assert_eq!(r.released, vec!["front_tip".to_string()]);
    assert!(r.impulses.is_empty());
    assert_eq!(r.qd_plus, qd_up, "nothing closed: velocities unchanged");
}

#[test]
fn a_joint_stop_is_a_plastic_row() {
    let m = cat7::Model;
    let (q, qd) = state(1);
    let mm = m.mass_matrix(&q);
    // qft (coordinate 4) runs into its upper stop at +2 rad/s.
    let c = [ImpactConstraint::joint_stop("qft", 4, 8, true)];
    let r = solve_impact(&mm, &qd, &c).unwrap();
    assert!(r.qd_plus[4].abs() < 1e-12, "stopped: {}", r.qd_plus[4]);
    let rho = r.impulses[0].1[0];
    assert!(rho < 0.0, "an upper stop pushes the joint back: {rho}");
    // Linear momentum is unchanged by an internal (joint) impulse.
    let p = |qd: &V8| m.linear_momentum_rows(&q) * qd;
    assert!((p(&r.qd_plus) - p(&qd)).amax() < 1e-12);
    assert!(m.kinetic_energy(&q, &r.qd_plus) <= m.kinetic_energy(&q, &qd));
}

#[test]
fn a_sliding_tip_whose_impulse_would_pull_slips_instead() {
    // Fast tangential, slow normal arrival: Newton's two-row law wants a
    // pulling normal impulse; the contact then takes a normal impulse only.
    let m = cat7::Model;
    let mut found = 0;
    for k in 0..200 {
        let f = k as f64;
        let (q, mut qd) = state(k % 5);
        qd[0] = 3.0 * (0.7 * f).sin();
        qd[1] = -0.2 - 0.3 * (1.3 * f).cos().abs();
        qd[2] = 4.0 * (0.3 * f).cos();
        let i = cat7::INFO.point_index("front_tip").unwrap();
        let jac = m.point_jacobian(i, &q);
        let v = jac * qd;
        if v.y >= 0.0 {
            continue;
        }
        let r = solve_impact(&m.mass_matrix(&q), &qd, &[contact("front_tip", &q, 0.05)]).unwrap();
        if r.slipped.is_empty() {
            continue;
        }
        found += 1;
        assert!(
            r.released.is_empty(),
            "an approaching tip is never released alone"
        );
        let rho = &r.impulses[0].1;
        assert_eq!(rho[0], 0.0, "no tangential impulse when slipping");
        assert!(rho[1] > 0.0, "the normal impulse pushes: {rho}");
        let v_plus = jac * r.qd_plus;
        assert!(
            (v_plus.y + 0.05 * v.y).abs() < 1e-10,
            "normal restitution law {v_plus}"
        );
        let mm = m.mass_matrix(&q);
        let jump = mm * (r.qd_plus - qd) - jac.transpose() * nalgebra::Vector2::new(0.0, rho[1]);
        assert!(jump.amax() < 1e-10, "momentum balance {jump}");
        assert!(m.kinetic_energy(&q, &r.qd_plus) <= m.kinetic_energy(&q, &qd) + 1e-12);
    }
    assert!(found > 0, "no sliding case among the states tried");
}
