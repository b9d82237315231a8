//! catland runtime: generic over any generated planar model.
//!
//! Layers, bottom to top (a module imports only from the layers below it):
//!
//! 1. [`model`]: the trait the generated code implements and its static
//!    [`ModelInfo`].
//! 2. [`dynamics`]: one instant of rigid-body dynamics — constrained
//!    accelerations (paper Eq. 1), Newtonian impacts (Eq. 3), in-joint
//!    impulses (Eq. 4/8). [`contact`]: the ground models behind one trait.
//! 3. [`sim`]: the event-located hybrid simulator — flow between events,
//!    event functions, servo and control delay, records.
//! 4. [`control`]: controllers — hold, passive, replay, and the semi-flat
//!    input generation (Eq. 5/6, 9, 11, 12). [`plan`]: the pre-landing
//!    solve (Eq. 7).
//! 5. [`dynamic`]: the size-erased [`DynModel`] view for tools, on top of
//!    everything.

pub mod contact;
pub mod control;
pub mod dynamic;
pub mod dynamics;
pub mod model;
pub mod numerics;
pub mod plan;
pub mod sim;

pub use dynamic::{DynModel, Erased};
pub use model::{Model, ModelInfo};
/// Re-exported so that generated code names one nalgebra.
pub use nalgebra;
