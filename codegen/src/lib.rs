//! catland-codegen: model files, the symbolic TMT engine and Rust emission.
//!
//! A plain library with no knowledge of the runtime beyond the trait path it
//! is told ([`emit::Config::runtime_path`]). Data flow:
//! model file → [`model::Model`] → [`tmt::Tmt`] (expression DAG, [`expr`]) →
//! [`emit`] (formatted Rust) or [`interp`] (evaluated at run time).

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
pub use interp::Interpreter;
pub use model::{Model, ModelError};
pub use tmt::Tmt;
