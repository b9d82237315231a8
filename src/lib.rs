//! catland: generated equations of motion for planar legged robots.

pub mod models {
    //! The generated models, one module per `models/*.ron`.
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}
