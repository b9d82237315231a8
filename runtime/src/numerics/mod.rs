//! Shared numerics, below every layer that solves something: the planar
//! [`Axis`] and the scenario-file [`Angle`], the orthonormal complements
//! ([`complement`]) and the two prioritized (lexicographic) least-squares
//! solves of paper Eq. 7 and 9 ([`priority`]), golden-section search
//! ([`golden`]), the fixed-size Cholesky factor of the per-step solves
//! ([`cholesky`]), least squares by QR where the rank is certified full
//! ([`full_rank`]), the sines and cosines of the generated code
//! ([`trig`]). The controller
//! ([`crate::control`]) and the pre-landing ([`crate::plan`]) both use them.

pub mod cholesky;
pub mod complement;
pub mod full_rank;
pub mod golden;
pub mod priority;
pub mod trig;

use serde::{Deserialize, Serialize};

/// A component of a planar vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
pub enum Axis {
    /// Horizontal (forward).
    X,
    /// Vertical (up).
    Y,
}

impl Axis {
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
        }
    }

    pub(crate) fn name(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
        }
    }
}

/// An angle in a scenario file: `Rad(1.2)` or `Deg(30.0)`.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
pub enum Angle {
    Rad(f64),
    Deg(f64),
}

impl Angle {
    pub fn radians(self) -> f64 {
        match self {
            Angle::Rad(r) => r,
            Angle::Deg(d) => d.to_radians(),
        }
    }
}
