//! Paper Eq. (3) on cat7 as one complementarity problem (SPEC.md §5):
//! momentum balance, restitution law, no energy gain, separating contacts,
//! plastic joint stops, Coulomb friction (stick inside the cone, slide on
//! its edge against the slip), and the plain Eq. (3) solution when every
//! contact pushes and μ = ∞.

use catland::models::cat7;
use catland_runtime::Model as _;
use catland_runtime::dynamics::complementarity::Friction;
use catland_runtime::dynamics::constrained::solve_dyn;
use catland_runtime::dynamics::impact::{
    ConstraintId, ImpactConstraint, ImpactResult, solve_impact,
};
use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector2};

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

fn tip(name: &str) -> usize {
    cat7::INFO.point_index(name).unwrap()
}

/// A contact with the same restitution on both rows (E = e·I).
fn contact(name: &str, q: &V8, e: f64) -> ImpactConstraint {
    ImpactConstraint::contact(name, &cat7::Model.point_jacobian(tip(name), q), e, e)
        .at_point(tip(name))
}

fn impulse(r: &ImpactResult<8>, name: &str) -> Vector2<f64> {
    r.impulse_of(ConstraintId::Point(tip(name)))
        .map_or(Vector2::zeros(), |p| Vector2::new(p[0], p[1]))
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
            let rho = impulse(&r, "rear_tip");
            let j = m.point_jacobian(tip("rear_tip"), &q);
            // Δ(M̄ q̇) = Jᵀ ρ.
            assert!((mm * (r.qd_plus - qd) - j.transpose() * rho).amax() < 1e-10);
            // Restitution on the contact rows: J q̇⁺ = −E J q̇⁻.
            let (vm, vp) = (j * qd, j * r.qd_plus);
            assert!((vp + e * vm).amax() < 1e-10, "{vp} vs {vm}");
            assert!(rho.y > 0.0, "normal impulse pushes");
            // With E = e·I, ΔKE = −½ (1 − e²) v⁻ᵀ A⁻¹ v⁻: never a rise for
            // e ≤ 1, no loss at e = 1.
            let (ke0, ke1) = (m.kinetic_energy(&q, &qd), m.kinetic_energy(&q, &r.qd_plus));
            assert!(ke1 <= ke0 * (1.0 + 1e-12), "KE {ke0} → {ke1}");
            if e == 1.0 {
                assert!((ke1 - ke0).abs() < 1e-10 * ke0, "elastic: KE {ke0} → {ke1}");
            }
        }
    }
}

#[test]
fn a_separating_contact_takes_no_impulse() {
    let m = cat7::Model;
    let (q, qd) = state(0);
    let mm = m.mass_matrix(&q);
    // The front tip moves up relative to the ground: pinning it would need
    // a pulling impulse.
    let mut qd_up = qd;
    qd_up[1] = 3.0;
    let v = m.point_jacobian(tip("front_tip"), &q) * qd_up;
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
    let c = [ImpactConstraint::joint_stop("qft", 4, true)];
    let r = solve_impact(&mm, &qd, &c).unwrap();
    assert!(r.qd_plus[4].abs() < 1e-12, "stopped: {}", r.qd_plus[4]);
    let rho = r.impulse_of(ConstraintId::Stop(4)).unwrap()[0];
    assert!(rho < 0.0, "an upper stop pushes the joint back: {rho}");
    // Linear momentum is unchanged by an internal (joint) impulse.
    let p = |qd: &V8| m.linear_momentum_rows(&q) * qd;
    assert!((p(&r.qd_plus) - p(&qd)).amax() < 1e-12);
    assert!(m.kinetic_energy(&q, &r.qd_plus) <= m.kinetic_energy(&q, &qd));
    // Moving away from the stop, it takes nothing.
    let c = [ImpactConstraint::joint_stop("qft", 4, false)];
    let r = solve_impact(&mm, &qd, &c).unwrap();
    assert_eq!(r.released, vec!["qft".to_string()]);
    assert_eq!(r.qd_plus, qd);
}

/// A deterministic generator for the property test.
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// One random impact: a state, 1–2 tips and up to 3 stops as candidates,
/// μ and e.
struct Case {
    q: V8,
    qd: V8,
    tips: Vec<&'static str>,
    /// (coordinate, upper)
    stops: Vec<(usize, bool)>,
    friction: Friction,
    e: f64,
}

fn random_case(rng: &mut Lcg, k: usize) -> Case {
    let mut q = V8::zeros();
    let mut qd = V8::zeros();
    q[1] = 0.3;
    for i in 2..8 {
        q[i] = rng.uniform(-1.0, 1.0);
        qd[i] = rng.uniform(-8.0, 8.0);
    }
    qd[0] = rng.uniform(-2.0, 2.0);
    qd[1] = rng.uniform(-6.0, 1.0);
    let tips = match k % 3 {
        0 => vec!["rear_tip"],
        1 => vec!["front_tip"],
        _ => vec!["rear_tip", "front_tip"],
    };
    let stops = (3..8)
        .filter(|c| (k + c).is_multiple_of(3))
        .map(|c| (c, qd[c] > 0.0 || k.is_multiple_of(5)))
        .collect();
    let friction = [
        Friction::Coulomb(0.3),
        Friction::Coulomb(0.8),
        Friction::Coulomb(0.0),
        Friction::NoSlip,
    ][k % 4];
    Case {
        q,
        qd,
        tips,
        stops,
        friction,
        e: [0.0, 0.05, 0.5][k % 3],
    }
}

/// Every output of the impact problem on hundreds of random states and
/// candidate sets satisfies the complementarity conditions and the
/// momentum balance (issue: complementarity simulator).
#[test]
fn random_impacts_satisfy_every_complementarity_condition() {
    let m = cat7::Model;
    let mut rng = Lcg(17);
    let (mut sliding, mut sticking, mut separated, mut stops_idle) = (0, 0, 0, 0);
    for k in 0..600 {
        let c = random_case(&mut rng, k);
        let mut constraints: Vec<ImpactConstraint> = c
            .tips
            .iter()
            .map(|t| contact(t, &c.q, c.e).with_friction(c.friction))
            .collect();
        for &(coordinate, upper) in &c.stops {
            let name = cat7::INFO.coordinates[coordinate];
            constraints.push(ImpactConstraint::joint_stop(name, coordinate, upper));
        }
        let mm = m.mass_matrix(&c.q);
        let r = solve_impact(&mm, &c.qd, &constraints).unwrap_or_else(|e| panic!("case {k}: {e}"));
        let mut generalized = V8::zeros();
        for t in &c.tips {
            let j = m.point_jacobian(tip(t), &c.q);
            let p = impulse(&r, t);
            let (vm, vp) = (j * c.qd, j * r.qd_plus);
            let w_n = vp.y + c.e * vm.y;
            let scale = 1.0 + vm.amax();
            // P_n ≥ 0, v_n⁺ + e v_n⁻ ≥ 0 and their product vanishes.
            assert!(p.y >= -1e-10, "case {k} {t}: P_n = {}", p.y);
            assert!(w_n >= -1e-10 * scale, "case {k} {t}: w_n = {w_n}");
            assert!(
                (p.y * w_n).abs() <= 1e-10 * scale * (1.0 + p.amax()),
                "case {k} {t}"
            );
            let mu = match c.friction {
                Friction::Coulomb(mu) => mu,
                // μ = ∞: the tip sticks, or slips freely where sticking
                // would pull (the frictionless fallback).
                Friction::NoSlip => f64::INFINITY,
            };
            let sliding_here = r.sliding().contains(&t.to_string());
            let w_t = vp.x + c.e * vm.x;
            if sliding_here {
                sliding += 1;
                let mu_used = if mu.is_finite() { mu } else { 0.0 };
                // On the cone's edge, against the slip.
                assert!(
                    (p.x.abs() - mu_used * p.y).abs() <= 1e-9 * (1.0 + p.amax()),
                    "case {k}"
                );
                assert!(
                    p.x * w_t <= 1e-10 * scale * (1.0 + p.amax()),
                    "case {k}: {p} {w_t}"
                );
            } else if p.y > 1e-12 {
                sticking += 1;
                assert!(
                    p.x.abs() <= mu * p.y + 1e-9 * (1.0 + p.amax()),
                    "case {k}: cone"
                );
                assert!(w_t.abs() <= 1e-9 * scale, "case {k}: sticks, w_t = {w_t}");
            } else {
                separated += 1;
                assert!(
                    p.amax() <= 1e-10,
                    "case {k}: a separated tip takes no impulse"
                );
            }
            generalized += j.transpose() * p;
        }
        for &(coordinate, upper) in &c.stops {
            let name = cat7::INFO.coordinates[coordinate];
            let p = r
                .impulse_of(ConstraintId::Stop(coordinate))
                .map_or(0.0, |p| p[0]);
            let outward = if upper { 1.0 } else { -1.0 };
            // P_s ≥ 0 ⟂ q̇⁺ ≥ 0 in the stop's direction (plastic).
            assert!(-outward * p >= -1e-10, "case {k} {name}: pulls {p}");
            let v = outward * r.qd_plus[coordinate];
            assert!(
                v <= 1e-10 * (1.0 + c.qd.amax()),
                "case {k} {name}: still moving out {v}"
            );
            assert!((p * v).abs() <= 1e-10 * (1.0 + c.qd.amax()) * (1.0 + p.abs()));
            stops_idle += usize::from(p == 0.0);
            generalized[coordinate] += p;
        }
        // M̄ Δq̇ = Jᵀ P.
        let balance = mm * (r.qd_plus - c.qd) - generalized;
        assert!(balance.amax() < 1e-10, "case {k}: momentum {balance}");
        assert!(r.residual < 1e-9, "case {k}: residual {}", r.residual);
    }
    // The cases cover every branch.
    assert!(sliding > 20 && sticking > 20 && separated > 5 && stops_idle > 5);
}

/// Without friction limits (NoSlip) and with every contact pushing, the
/// complementarity solution is exactly paper Eq. (3): both rows of every
/// contact and every stop closed.
#[test]
fn no_slip_with_pushing_contacts_is_plain_equation_3() {
    let m = cat7::Model;
    let mut compared = 0;
    for k in 0..40 {
        let (q, mut qd) = state(k % 5);
        qd[1] = -3.0 - 0.1 * k as f64;
        qd[0] = 0.2 * (k as f64).sin();
        let e = 0.05;
        let c = [contact("rear_tip", &q, e), contact("front_tip", &q, e)];
        let mm = m.mass_matrix(&q);
        let r = solve_impact(&mm, &qd, &c).unwrap();
        // Plain Eq. (3): M̄ Δq̇ = Tᵀ ρ, T q̇⁺ = −E T q̇⁻ with all four rows.
        let mut t = DMatrix::zeros(4, 8);
        for (k, name) in ["rear_tip", "front_tip"].iter().enumerate() {
            let j: SMatrix<f64, 2, 8> = m.point_jacobian(tip(name), &q);
            t.rows_mut(2 * k, 2).copy_from(&j);
        }
        let qd_d = DVector::from_column_slice(qd.as_slice());
        let rhs = -(1.0 + e) * (&t * &qd_d);
        let mm_d = DMatrix::from_column_slice(8, 8, mm.as_slice());
        let (delta, rho) = solve_dyn(&mm_d, &DVector::zeros(8), &t, &rhs).unwrap();
        if rho[1] <= 0.0 || rho[3] <= 0.0 {
            continue;
        }
        compared += 1;
        assert!(r.released.is_empty() && r.sliding().is_empty());
        let plus = qd_d + delta;
        assert!((DVector::from_column_slice(r.qd_plus.as_slice()) - plus).amax() < 1e-10);
        for (k, name) in ["rear_tip", "front_tip"].iter().enumerate() {
            let p = impulse(&r, name);
            assert!((p - Vector2::new(rho[2 * k], rho[2 * k + 1])).amax() < 1e-10);
        }
    }
    assert!(
        compared > 10,
        "only {compared} states had both contacts pushing"
    );
}

/// A fast-sliding tip with Coulomb friction: the impulse lies on the
/// cone's edge, against the tangential velocity after the impact, and the
/// normal restitution law holds.
#[test]
fn a_sliding_arrival_takes_an_impulse_on_the_cone_edge() {
    let m = cat7::Model;
    let mut found = 0;
    for k in 0..200 {
        let f = k as f64;
        let (q, mut qd) = state(k % 5);
        qd[0] = 3.0 * (0.7 * f).sin();
        qd[1] = -0.2 - 0.3 * (1.3 * f).cos().abs();
        qd[2] = 4.0 * (0.3 * f).cos();
        let jac = m.point_jacobian(tip("front_tip"), &q);
        let v = jac * qd;
        if v.y >= 0.0 {
            continue;
        }
        let mu = 0.3;
        let c = [contact("front_tip", &q, 0.05).with_friction(Friction::Coulomb(mu))];
        let r = solve_impact(&m.mass_matrix(&q), &qd, &c).unwrap();
        if r.sliding().is_empty() {
            continue;
        }
        found += 1;
        let rho = impulse(&r, "front_tip");
        assert!(rho.y > 0.0, "the normal impulse pushes: {rho}");
        assert!(
            (rho.x.abs() - mu * rho.y).abs() < 1e-10,
            "on the edge: {rho}"
        );
        let v_plus = jac * r.qd_plus;
        assert!(rho.x * (v_plus.x + 0.05 * v.x) <= 1e-12, "against the slip");
        assert!(
            (v_plus.y + 0.05 * v.y).abs() < 1e-10,
            "normal restitution law {v_plus}"
        );
        assert!(m.kinetic_energy(&q, &r.qd_plus) <= m.kinetic_energy(&q, &qd) + 1e-12);
    }
    assert!(found > 0, "no sliding case among the states tried");
}
