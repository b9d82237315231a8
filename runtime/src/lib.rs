//! catland runtime: generic over any generated planar model.
//!
//! [`model::Model`] is the trait the generated code implements; the hybrid
//! dynamics (constraints, impacts, ground models, servos) build on it.

pub mod dynamic;
pub mod model;

pub use dynamic::{DynModel, Erased};
pub use model::{Model, ModelInfo};
/// Re-exported so that generated code names one nalgebra.
pub use nalgebra;
