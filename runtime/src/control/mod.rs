//! Where the servos' commands come from: the controller trait and the simple
//! controllers, the semi-flat goals (paper Eq. 5/6, 11) and the semi-flat
//! solve with its phases (Eq. 9, 12).

pub mod constrained;
pub mod controller;
pub mod goals;
pub mod qp;
pub mod semiflat;
