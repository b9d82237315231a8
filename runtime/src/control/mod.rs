//! Where the servos' commands come from: the controller trait and the simple
//! controllers, the semi-flat goals (paper Eq. 5/6, 11) and the semi-flat
//! solve with its phases (Eq. 9, 12).
//!
//! Inside the layer, bottom to top: [`controller`] (the trait the
//! simulator calls), [`goals`], [`qp`] (the lexicographic program),
//! [`semiflat`] (the rows, both solves, the controller over the phases).

pub mod controller;
pub mod goals;
pub mod qp;
pub mod semiflat;

/// The constrained semi-flat solve, at its old path.
pub use semiflat::constrained;
