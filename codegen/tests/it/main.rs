//! The generator's integration tests, one binary with a module per source
//! file: `cargo test -p catland-codegen --test it MODULE::`.

mod armature;
mod chain;
mod compile;
mod emit;
mod interp;
mod model;
mod tmt;
