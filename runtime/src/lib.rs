//! catland runtime: generic over any generated planar model.
//!
//! [`model::Model`] is the trait the generated code implements, and
//! [`dynamic::DynModel`] a size-erased view of it for tools. Generic over any
//! model so far: constrained dynamics (paper Eq. 1, [`constrained`]),
//! Newtonian impacts (paper Eq. 3, [`impact`]) and in-joint impulses (paper
//! Eq. 4/8, [`in_joint`]). Ground models, joint stops as
//! switching constraints, servos and the hybrid simulator are still to come.

pub mod constrained;
pub mod dynamic;
pub mod impact;
pub mod in_joint;
pub mod model;

pub use dynamic::{DynModel, Erased};
pub use model::{Model, ModelInfo};
/// Re-exported so that generated code names one nalgebra.
pub use nalgebra;
