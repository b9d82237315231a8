//! catland: generated equations of motion for planar legged robots.
//!
//! The generated models live in [`models`] (one module per `models/*.ron`,
//! built by `build.rs`). By job, each layer using only those before it:
//! [`scenario`] (scenario files, a run and its files), [`experiment`] (the
//! paper's experiment, sweeps, drop matrices, figures and report), [`cli`]
//! (the `land` command and the model inspection it offers).

pub mod cli;
pub mod experiment;
pub mod scenario;

pub mod models {
    //! The generated models, one module per `models/*.ron`.
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}

use catland_runtime::DynModel;

/// The generated model named `name`, behind the size-erased interface.
pub fn generated_model(name: &str) -> Option<Box<dyn DynModel>> {
    models::registry()
        .into_iter()
        .find(|(n, _)| *n == name)
        .map(|(_, m)| m)
}

/// The RON text a generated model was built from.
pub fn generated_source(name: &str) -> Option<&'static str> {
    models::MODEL_SOURCES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| *s)
}
