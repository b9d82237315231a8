//! The rigid-body dynamics of one instant: constrained accelerations (paper
//! Eq. 1), Newtonian impacts (Eq. 3) and in-joint impulses (Eq. 4/8), and
//! the statics of a two-foot stance.

pub mod complementarity;
pub mod constrained;
pub mod impact;
pub mod in_joint;
pub mod stance;
