//! Rigid ground (SPEC.md §5): a touching tip is a pivot.
//!
//! Every touchdown is a Newtonian impact (paper Eq. 3) with restitution
//! E = diag(e_t, e_n) on the contact's rows. A tip arriving slower than
//! `bounce_threshold` gets a plastic impact (E = 0) and stays closed, so a
//! sequence of bounces ends after finitely many (no Zeno loop). The pivot
//! holds any tangential force (unlimited friction, as in the paper); the
//! simulator reports the friction ratio |λx|/λy. It is released when its
//! normal force would become negative.
//!
//! Ours: Coulomb friction with μ (`friction`); with a finite μ a contact
//! sticks inside the cone and slides on its edge, decided together with
//! every other contact and limit (see [`crate::dynamics::complementarity`]).
//!
//! Ours: a sliding contact's normal force can grow without bound as the
//! state nears a Painlevé configuration (the friction couples the slip
//! back into the normal direction until the contact's effective normal
//! mass vanishes). Past `jam_force` body weights the contact is jammed:
//! it gets a tangential impact that sticks it (μ = ∞ for that impulse: an
//! impact without collision ending the slip, as the dynamic jam of Génot &
//! Brogliato 1999 does) and the modes are decided again.

use super::{Friction, Surface, Touchdown};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidGround {
    /// y of the surface, m.
    pub level: f64,
    /// Restitution of the normal row e_n (paper: 0.05).
    pub normal_restitution: f64,
    /// Restitution of the tangential row e_t. With e_t ≠ e_n Newton's law
    /// can gain kinetic energy (Kane's paradox); e_t = e_n does not on the
    /// contacts alone. An impact that also stops a joint (a plastic row, e
    /// = 0, beside contacts at e) is no longer one restitution e·I, and can
    /// gain at e near 1: 25.24 → 26.32 J at e = 1 with the front knee's
    /// stop (`land impact`, found by a review; none seen at the
    /// paper's e = 0.05 in ~400 random impacts).
    pub tangential_restitution: f64,
    /// Normal arrival speed below which the impact is plastic, m/s.
    pub bounce_threshold: f64,
    /// Coulomb friction of the contacts (ours, default 0.8); `NoSlip` is
    /// the paper's pivot.
    pub friction: Friction,
    /// Normal force of a sliding contact, in body weights, beyond which it
    /// is jammed (ours, default 50; ∞: never).
    pub jam_force: f64,
}

impl Surface for RigidGround {
    fn kind(&self) -> &'static str {
        "rigid"
    }

    fn level(&self) -> f64 {
        self.level
    }

    fn friction(&self) -> Friction {
        self.friction
    }

    fn resting_speed(&self) -> f64 {
        self.bounce_threshold
    }

    fn jam_force(&self) -> f64 {
        self.jam_force
    }

    fn touchdown(&self, normal_speed: f64) -> Touchdown {
        if normal_speed < self.bounce_threshold {
            Touchdown::Impact {
                tangential: 0.0,
                normal: 0.0,
            }
        } else {
            Touchdown::Impact {
                tangential: self.tangential_restitution,
                normal: self.normal_restitution,
            }
        }
    }
}
