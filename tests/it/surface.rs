//! Ground models: the rigid surface's bounce threshold, the deformable
//! surface's force law (paper Eq. 11) and its energy.

use catland_runtime::contact::deformable::cubic_step;
use catland_runtime::contact::{DeformableGround, Friction, RigidGround, Surface, Touchdown};
use nalgebra::Vector2;

const PAPER: DeformableGround = DeformableGround {
    level: 0.0,
    stiffness: 2e3,
    exponent: 1.0,
    damping: 20.0,
    damping_depth: 0.01,
    friction: Friction::Coulomb(0.8),
};

#[test]
fn cubic_step_is_smooth_from_zero_to_one() {
    assert_eq!(cubic_step(-0.001, 0.01), 0.0);
    assert_eq!(cubic_step(0.0, 0.01), 0.0);
    assert!((cubic_step(0.005, 0.01) - 0.5).abs() < 1e-15);
    assert!((cubic_step(0.0025, 0.01) - 0.25 * 0.25 * 2.5).abs() < 1e-15);
    assert_eq!(cubic_step(0.01, 0.01), 1.0);
    assert_eq!(cubic_step(1.0, 0.01), 1.0);
    // Zero slope at both ends.
    let h = 1e-7;
    assert!(cubic_step(h, 0.01) / h < 1e-2);
    assert!((1.0 - cubic_step(0.01 - h, 0.01)) / h < 1e-2);
}

#[test]
fn deformable_force_is_spring_plus_depth_scaled_damping() {
    let anchor = Vector2::new(0.1, 0.0);
    // 4 mm down, 1 mm forward, moving down at 0.2 m/s and forward at 0.1.
    let p = Vector2::new(0.101, -0.004);
    let v = Vector2::new(0.1, -0.2);
    let f = PAPER.anchored_force(anchor, p, v);
    let c = 20.0 * (0.4f64 * 0.4 * (3.0 - 0.8));
    assert!(
        (f.force.x - (-2e3 * 0.001 - c * 0.1)).abs() < 1e-12,
        "{}",
        f.force
    );
    assert!(
        (f.force.y - (2e3 * 0.004 + c * 0.2)).abs() < 1e-12,
        "{}",
        f.force
    );
    assert!((f.damper_power + c * (0.01 + 0.04)).abs() < 1e-12);
    assert!((f.stored_energy - 1e3 * (0.001f64.powi(2) + 0.004f64.powi(2))).abs() < 1e-15);
    // Below di the damping is full: Cvs.
    let deep = PAPER.anchored_force(anchor, Vector2::new(0.1, -0.02), Vector2::new(0.0, -1.0));
    assert!((deep.force.y - (40.0 + 20.0)).abs() < 1e-12);
    // At the surface there is no damping, whatever the speed.
    let top = PAPER.anchored_force(anchor, Vector2::new(0.1, 0.0), Vector2::new(0.0, -5.0));
    assert_eq!(top.force, Vector2::zeros());
    assert_eq!(PAPER.touchdown(3.0), Touchdown::Anchor);
}

#[test]
fn nonlinear_spring_exponent_keeps_the_sign_and_its_energy() {
    let g = DeformableGround {
        exponent: 1.5,
        damping: 0.0,
        ..PAPER
    };
    let f = g.anchored_force(
        Vector2::zeros(),
        Vector2::new(-0.01, -0.04),
        Vector2::zeros(),
    );
    assert!((f.force.x - 2e3 * 0.01f64.powf(1.5)).abs() < 1e-12);
    assert!((f.force.y - 2e3 * 0.04f64.powf(1.5)).abs() < 1e-12);
    // The energy is the integral of the force: check by a difference.
    let e = |y: f64| {
        g.anchored_force(Vector2::zeros(), Vector2::new(0.0, y), Vector2::zeros())
            .stored_energy
    };
    let fy = g
        .anchored_force(Vector2::zeros(), Vector2::new(0.0, -0.03), Vector2::zeros())
        .force
        .y;
    let de = (e(-0.03 - 1e-6) - e(-0.03 + 1e-6)) / 2e-6;
    assert!((de - fy).abs() < 1e-6 * fy, "dE/dp {de} vs F {fy}");
}

#[test]
fn rigid_touchdown_is_plastic_below_the_threshold() {
    let g = RigidGround {
        level: 0.0,
        normal_restitution: 0.05,
        tangential_restitution: 0.02,
        bounce_threshold: 0.1,
        friction: Friction::NoSlip,
        jam_force: 50.0,
    };
    assert_eq!(
        g.touchdown(0.5),
        Touchdown::Impact {
            tangential: 0.02,
            normal: 0.05
        }
    );
    assert_eq!(
        g.touchdown(0.09),
        Touchdown::Impact {
            tangential: 0.0,
            normal: 0.0
        }
    );
    assert_eq!(g.kind(), "rigid");
    assert_eq!(g.friction(), Friction::NoSlip);
    assert_eq!(g.resting_speed(), 0.1);
}

/// The deformable ground's spring-damper parts add up to its force, and
/// the tangential spring's energy is its share of the stored energy.
#[test]
fn deformable_force_splits_into_spring_and_damper() {
    let f = PAPER.anchored_force(
        Vector2::new(0.0, 0.0),
        Vector2::new(0.004, -0.02),
        Vector2::new(0.3, -0.5),
    );
    assert!((f.spring + f.damper - f.force).amax() < 1e-12);
    assert!((f.spring - Vector2::new(-2e3 * 0.004, 2e3 * 0.02)).amax() < 1e-12);
    assert!((f.tangential_energy - 0.5 * 2e3 * 0.004 * 0.004).abs() < 1e-15);
    assert!((f.stored_energy - 0.5 * 2e3 * (0.004f64.powi(2) + 0.02f64.powi(2))).abs() < 1e-15);
    assert_eq!(PAPER.friction(), Friction::Coulomb(0.8));
}
