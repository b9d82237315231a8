//! catland-codegen: model files, the symbolic TMT engine and Rust emission.
//!
//! A plain library with no knowledge of the runtime beyond the trait path it
//! is told ([`emit::Config::runtime_path`]). Data flow:
//! model file → [`model::Model`] → [`tmt::Tmt`] (expression DAG, [`expr`]) →
//! [`emit`] (formatted Rust) or [`interp`] (evaluated at run time).

// A model error carries the file, position, field path and kind so that one
// read tells the user what to fix; it is returned once per file, never in a
// hot path, so its size does not matter.
#![allow(clippy::result_large_err)]

pub mod chain;
pub mod compile;
pub mod emit;
pub mod expr;
pub mod interp;
pub mod model;
pub mod span;
pub mod tmt;
pub mod urdf;

pub use compile::{Generated, compile_dir};
pub use emit::Config;
pub use interp::{Interpreter, Trig};
pub use model::{Model, ModelError};
pub use tmt::Tmt;
