//! Ground models (SPEC.md §5), behind one trait.
//!
//! The surface is the horizontal line `y = level`. A tip that reaches it is
//! handed to the surface: a [`RigidGround`] answers with a Newtonian impact
//! after which the tip pivots; a [`DeformableGround`] anchors a
//! spring-damper at the touch point (paper Eq. 11) and never impulses.

pub mod deformable;
pub mod rigid;

pub use deformable::DeformableGround;
use nalgebra::Vector2;

pub use crate::dynamics::complementarity::Friction;
pub use rigid::RigidGround;

/// What happens when a tip reaches the surface moving down.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Touchdown {
    /// Newtonian impact (paper Eq. 3) with these restitution coefficients on
    /// the contact's tangential and normal rows; the tip then pivots unless
    /// it leaves the surface.
    Impact { tangential: f64, normal: f64 },
    /// A spring-damper is anchored at the touch point; no impulse.
    Anchor,
}

/// The force of an anchored spring-damper on a tip, before the
/// no-pulling rule and the friction limit are applied.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnchoredForce {
    /// Force on the robot at the tip [Fx, Fy], N: `spring + damper`.
    pub force: Vector2<f64>,
    /// The spring's part, per axis, N.
    pub spring: Vector2<f64>,
    /// The damper's part, per axis, N.
    pub damper: Vector2<f64>,
    /// Power of the damping part on the robot (≤ 0), W.
    pub damper_power: f64,
    /// Energy stored in the spring, J.
    pub stored_energy: f64,
    /// The part of `stored_energy` in the tangential (x) spring, J.
    pub tangential_energy: f64,
}

/// A flat ground at `y = level()`.
pub trait Surface: Send + Sync {
    /// `"rigid"` or `"deformable"`, as in outputs.
    fn kind(&self) -> &'static str;
    /// Height of the surface, m.
    fn level(&self) -> f64;
    /// How a tip arriving with downward normal speed `normal_speed` (> 0,
    /// m/s) is received.
    fn touchdown(&self, normal_speed: f64) -> Touchdown;
    /// Coulomb friction between a tip and the surface: the rigid ground's
    /// contacts and the deformable ground's tangential force (capped at
    /// μ·F_n) obey it.
    fn friction(&self) -> Friction;
    /// Normal speed below which a contact is at rest: an arrival slower is
    /// plastic, and a resting contact that a neighbour's impact would lift
    /// slower stays closed (no Zeno sequence). 0 for surfaces that do not
    /// impulse.
    fn resting_speed(&self) -> f64 {
        0.0
    }
    /// The normal force, in body weights, beyond which a sliding rigid
    /// contact counts as jammed (see [`crate::contact::rigid`]); ∞ for
    /// surfaces that do not impulse.
    fn jam_force(&self) -> f64 {
        f64::INFINITY
    }
    /// What an implicit integrator linearises [`Surface::anchored_force`]
    /// with at `position`: the springs' stiffness per axis, −∂F_spring/∂d
    /// (N/m), and the damping coefficient there, C(p) (N·s/m). The
    /// damping's growth with depth (C′(p) v) is not in them: it stays in
    /// the explicit part. Zero for surfaces that do not anchor tips.
    fn anchored_slopes(&self, anchor: Vector2<f64>, position: Vector2<f64>) -> (Vector2<f64>, f64) {
        let _ = (anchor, position);
        (Vector2::zeros(), 0.0)
    }
    /// The spring-damper force on a tip anchored at `anchor`, at `position`
    /// moving with `velocity`. Only deformable surfaces anchor tips; the
    /// default is no force.
    fn anchored_force(
        &self,
        anchor: Vector2<f64>,
        position: Vector2<f64>,
        velocity: Vector2<f64>,
    ) -> AnchoredForce {
        let _ = (anchor, position, velocity);
        AnchoredForce {
            force: Vector2::zeros(),
            spring: Vector2::zeros(),
            damper: Vector2::zeros(),
            damper_power: 0.0,
            stored_energy: 0.0,
            tangential_energy: 0.0,
        }
    }
}

/// A ground that deforms under a tip (paper Eq. 11): its force on an
/// anchored tip is a function of the state. What a planner needs of it —
/// the force it applies and the slopes of its spring and damping — without
/// naming the concrete ground.
pub trait Compliant: Surface + std::fmt::Debug {
    /// The force the ground applies with its rules (no pulling, the
    /// friction cap).
    fn applied_force(
        &self,
        anchor: Vector2<f64>,
        position: Vector2<f64>,
        velocity: Vector2<f64>,
    ) -> Vector2<f64>;
    /// The damping coefficient C(p) at penetration p (≤ 0 above the
    /// surface) and its slope dC/dp.
    fn damping(&self, penetration: f64) -> (f64, f64);
    /// The slope of the spring force on one axis at displacement d,
    /// Ks ei |d|^(ei−1) (0 where that is not finite).
    fn spring_slope(&self, d: f64) -> f64;
}
