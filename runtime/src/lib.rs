//! catland runtime: generic over any generated planar model.
//!
//! Layers, bottom to top (a module imports only from the layers below it;
//! `layers.rs`, a unit test, fails when a `crate::` path runs upward):
//!
//! 1. [`model`]: the trait the generated code implements and its static
//!    [`ModelInfo`].
//! 2. [`numerics`]: the planar `Axis` and `Angle`, orthonormal complements
//!    and the prioritized least-squares solves of Eq. 7 and 9.
//! 3. [`dynamics`]: one instant of rigid-body dynamics — constrained
//!    accelerations (paper Eq. 1), Newtonian impacts (Eq. 3), in-joint
//!    impulses (Eq. 4/8).
//! 4. [`contact`]: the ground models behind one trait ([`contact::Surface`];
//!    [`contact::Compliant`] for what a planner needs of a deformable one).
//! 5. [`control`]: the [`control::controller::Controller`] trait the
//!    simulator calls, hold, passive, replay, and the semi-flat input
//!    generation (Eq. 5/6, 9, 11, 12).
//! 6. [`sim`]: the event-located hybrid simulator — flow between events,
//!    event functions, servo and control delay, records.
//! 7. [`plan`]: the pre-landing solve (Eq. 7) and posture search (which
//!    simulates a horizon).
//! 8. [`dynamic`]: the size-erased [`DynModel`] view for tools, on top of
//!    everything.

pub mod contact;
pub mod control;
pub mod dynamic;
pub mod dynamics;
#[cfg(test)]
mod layers;
pub mod model;
pub mod numerics;
pub mod plan;
pub mod sim;

pub use dynamic::{DynModel, Erased};
pub use model::{Model, ModelInfo};
/// Re-exported so that generated code names one nalgebra.
pub use nalgebra;
