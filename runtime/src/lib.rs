//! catland runtime: generic over any generated planar model.
//!
//! [`model::Model`] is the trait the generated code implements, and
//! [`dynamic::DynModel`] a size-erased view of it for tools. The hybrid
//! dynamics (constraints, impacts, ground models, servos) are the next issue
//! and will be generic over [`model::Model`].

pub mod dynamic;
pub mod model;

pub use dynamic::{DynModel, Erased};
pub use model::{Model, ModelInfo};
/// Re-exported so that generated code names one nalgebra.
pub use nalgebra;
