//! catland runtime: generic over any generated planar model.
//!
//! [`model::Model`] is the trait the generated code implements, and
//! [`dynamic::DynModel`] a size-erased view of it for tools. On top of it:
//! constrained dynamics (paper Eq. 1, [`constrained`]), Newtonian impacts
//! (paper Eq. 3, [`impact`]), in-joint impulses (paper Eq. 4/8,
//! [`in_joint`]), ground models ([`surface`]), the servo and control delay
//! ([`servo`], [`controller`]), and the event-located hybrid simulator
//! ([`flow`], [`events`], [`simulate`], [`record`]). Semi-flat input
//! generation (paper Eq. 5/6, 9, 11, 12): goals in [`goals`], the solve and
//! its controller in [`semiflat`]; the pre-landing solve (paper Eq. 7) and
//! the inclination optimisation in [`prelanding`].

pub mod constrained;
pub mod controller;
pub mod dynamic;
pub mod events;
pub mod flow;
pub mod goals;
pub mod impact;
pub mod in_joint;
pub mod model;
pub mod prelanding;
pub mod record;
pub mod semiflat;
pub mod servo;
pub mod simulate;
pub mod surface;

pub use dynamic::{DynModel, Erased};
pub use model::{Model, ModelInfo};
/// Re-exported so that generated code names one nalgebra.
pub use nalgebra;
