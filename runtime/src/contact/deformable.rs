//! Deformable ground, paper Eq. (11) and SPEC.md §5.
//!
//! At each touching tip a spring-damper anchored at the touchdown point acts
//! on both axes: `F = −Ks d^ei − C(p) v`, with d the tip's displacement from
//! the anchor (d^ei read as sign(d)|d|^ei), v its velocity, p the
//! penetration below the surface and `C(p) = Cvs · s²(3 − 2s)`,
//! `s = clamp(p / di, 0, 1)` (damping rising smoothly from zero at the
//! surface to Cvs at depth di). The force acts only while the tip is below
//! the surface and the normal force is positive (no pulling); the simulator
//! enforces that rule and locates the instants where it switches.

use nalgebra::Vector2;

use super::{AnchoredForce, Compliant, Friction, Surface, Touchdown};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeformableGround {
    /// y of the undeformed surface, m.
    pub level: f64,
    /// Ks, N/m^ei (paper: 2e3).
    pub stiffness: f64,
    /// ei (paper: 1).
    pub exponent: f64,
    /// Cvs, N·s/m (paper: 20).
    pub damping: f64,
    /// di, the depth at which damping reaches Cvs, m (paper: 0.01).
    pub damping_depth: f64,
    /// Caps the tangential force at μ·F_n (ours; the paper's anchor holds
    /// any tangential force: `NoSlip`). A tip whose tangential force
    /// reaches the cap slides with F_t = −μ F_n sign(v_t) and re-anchors
    /// where its tangential velocity vanishes; the tangential spring's
    /// energy when it starts sliding is booked as released.
    pub friction: Friction,
}

/// The cubic step s²(3 − 2s) of s = x / width clamped to [0, 1].
pub fn cubic_step(x: f64, width: f64) -> f64 {
    let s = (x / width).clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

impl DeformableGround {
    /// The force the ground applies with its rules: the normal force never
    /// pulls (max(0, F_y)) and the tangential force is capped at μ F_n —
    /// what a planner should expect of the anchored spring-damper.
    pub fn applied_force(
        &self,
        anchor: Vector2<f64>,
        position: Vector2<f64>,
        velocity: Vector2<f64>,
    ) -> Vector2<f64> {
        let f = self.anchored_force(anchor, position, velocity).force;
        let normal = f.y.max(0.0);
        let cap = self.friction.coefficient() * normal;
        Vector2::new(f.x.clamp(-cap, cap), normal)
    }

    /// Spring force −Ks sign(d)|d|^ei on one axis.
    fn spring(&self, d: f64) -> f64 {
        -self.stiffness * d.signum() * power(d.abs(), self.exponent)
    }

    /// Energy Ks |d|^(ei+1) / (ei + 1) on one axis.
    fn spring_energy(&self, d: f64) -> f64 {
        self.stiffness * power(d.abs(), self.exponent + 1.0) / (self.exponent + 1.0)
    }
}

impl Surface for DeformableGround {
    fn kind(&self) -> &'static str {
        "deformable"
    }

    fn level(&self) -> f64 {
        self.level
    }

    fn touchdown(&self, _normal_speed: f64) -> Touchdown {
        Touchdown::Anchor
    }

    fn friction(&self) -> Friction {
        self.friction
    }

    fn anchored_slopes(&self, anchor: Vector2<f64>, position: Vector2<f64>) -> (Vector2<f64>, f64) {
        let d = position - anchor;
        let slopes = Vector2::new(
            Compliant::spring_slope(self, d.x),
            Compliant::spring_slope(self, d.y),
        );
        (
            slopes,
            self.damping * cubic_step(self.level - position.y, self.damping_depth),
        )
    }

    fn anchored_force(
        &self,
        anchor: Vector2<f64>,
        position: Vector2<f64>,
        velocity: Vector2<f64>,
    ) -> AnchoredForce {
        let d = position - anchor;
        let c = self.damping * cubic_step(self.level - position.y, self.damping_depth);
        let damper = -c * velocity;
        let spring = Vector2::new(self.spring(d.x), self.spring(d.y));
        let tangential_energy = self.spring_energy(d.x);
        AnchoredForce {
            force: spring + damper,
            spring,
            damper,
            damper_power: damper.dot(&velocity),
            stored_energy: tangential_energy + self.spring_energy(d.y),
            tangential_energy,
        }
    }
}

impl Compliant for DeformableGround {
    fn applied_force(
        &self,
        anchor: Vector2<f64>,
        position: Vector2<f64>,
        velocity: Vector2<f64>,
    ) -> Vector2<f64> {
        DeformableGround::applied_force(self, anchor, position, velocity)
    }

    fn damping(&self, penetration: f64) -> (f64, f64) {
        let c = self.damping * cubic_step(penetration, self.damping_depth);
        let s = (penetration / self.damping_depth).clamp(0.0, 1.0);
        let dc_dp = if s > 0.0 && s < 1.0 {
            self.damping * 6.0 * s * (1.0 - s) / self.damping_depth
        } else {
            0.0
        };
        (c, dc_dp)
    }

    fn spring_slope(&self, d: f64) -> f64 {
        let ei = self.exponent;
        let spring_slope = self.stiffness * ei * power(d.abs(), ei - 1.0);
        if spring_slope.is_finite() {
            spring_slope
        } else {
            0.0
        }
    }
}

/// `x^e` for x ≥ 0, with the paper's linear spring (ei = 1: e = 0, 1, 2)
/// exact and without `powf`, which the flow calls per tip and axis.
fn power(x: f64, e: f64) -> f64 {
    if e == 1.0 {
        x
    } else if e == 2.0 {
        x * x
    } else if e == 0.0 {
        1.0
    } else {
        x.powf(e)
    }
}
