//! catland: generated equations of motion for planar legged robots.
//!
//! The generated models live in [`models`] (one module per `models/*.ron`,
//! built by `build.rs`); [`report`] and [`summary`] serve the `land` CLI.

pub mod animation;
pub mod contact;
pub mod drops;
pub mod experiment;
pub mod figures;
pub mod interpreted;
pub mod output;
pub mod report;
pub mod report_html;
pub mod run;
pub mod scenario;
pub mod summary;
pub mod sweep;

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
