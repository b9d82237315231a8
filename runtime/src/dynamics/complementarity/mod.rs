//! One complementarity problem per instant (SPEC.md §5): every candidate
//! contact and limit row of an impact (paper Eq. 3) or of an acceleration
//! solve (paper Eq. 1) is decided together.
//!
//! With y the unknown (Δq̇ of an impact, q̈ of a continuous phase) and
//! y_free its value without constraint forces,
//!
//! ```text
//! M̄ (y − y_free) = Σ_contacts (n λ_n + t λ_t) + Σ_limits a λ_a
//! contact, normal row:      w_n = n·y + b_n ≥ 0  ⟂  λ_n ≥ 0
//! contact, tangential row:  w_t = t·y + b_t;  |λ_t| ≤ μ λ_n;
//!                           stick: w_t = 0;  slide: λ_t = −μ s λ_n, s·w_t ≥ 0
//! limit row (stop, speed):  w_a = a·y + b_a ≥ 0  ⟂  λ_a ≥ 0
//! ```
//!
//! For an impact, w_n = v_n⁺ + e v_n⁻ (Newton's restitution on the normal
//! row), w_t = v_t⁺ + e_t v_t⁻ and a stop's w = −(outward q̇⁺); for a
//! continuous phase the w are the accelerations of the closed rows (with
//! their drift correction). A limit row is written so that its force pushes
//! the joint back inside (a ≥ 0 side is the allowed one).
//!
//! **Solved exactly by enumeration of active sets** (ours, SPEC.md §5):
//! each contact is separated, sticking, or sliding one way or the other;
//! each limit row is active or not. For one assignment the closed rows give
//! a square linear system `C M̄⁻¹ Fᵀ λ = −(C y_free + b)` (F = C except that
//! a sliding contact's force direction is n − μ s t, so the system is not
//! symmetric then); its solution is accepted when every condition above
//! holds to a relative tolerance. Assignments are tried in order of their
//! Hamming distance from a guess (the modes before the event), so the
//! first consistent one is the one closest to the past: continuity where
//! friction makes the problem non-unique. An assignment whose rows are
//! dependent is skipped (a consistent assignment with independent rows
//! exists when a frictionless solution exists). With μ = ∞ (`NoSlip`) and
//! every contact pushing this is exactly paper Eq. (3) or Eq. (1).
//! No assignment consistent (Painlevé-type inconsistency at the
//! acceleration level) is an error that reports the least-violating one.
//! μ = ∞ (`NoSlip`, the paper's pivot) can be inconsistent (sticking would
//! need a pulling normal force); those contacts then slip freely
//! ([`NO_SLIP_FALLBACK`]), as the paper's pivot is released when it pulls.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

mod enumerate;

/// Coulomb friction of a contact.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Friction {
    /// |λ_t| ≤ μ λ_n.
    Coulomb(f64),
    /// Unlimited friction: the paper's pivot (μ = ∞).
    NoSlip,
}

impl Friction {
    /// μ, infinite for [`Friction::NoSlip`].
    pub fn coefficient(self) -> f64 {
        match self {
            Friction::Coulomb(mu) => mu,
            Friction::NoSlip => f64::INFINITY,
        }
    }
}

/// The tangential freedom of a contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Tangential {
    /// Stick (w_t = 0 inside the cone) or slide on the cone's edge.
    Free,
    /// Already sliding with tangential velocity of sign `s` (±1): the
    /// friction force is −μ s λ_n and there is no stick row.
    Sliding(f64),
}

/// The two rows of a contact.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactRows {
    /// n (1 × N as a vector): w_n = n·y + b_n.
    pub normal: DVector<f64>,
    /// t: w_t = t·y + b_t.
    pub tangent: DVector<f64>,
    pub normal_offset: f64,
    pub tangent_offset: f64,
    pub friction: Friction,
    pub tangential: Tangential,
    /// Both rows stay closed whatever λ (a pin: ours, how a simulation
    /// ends a Zeno sequence — a resting contact that a neighbour's plastic
    /// impact would lift slower than the bounce threshold stays put).
    pub held: bool,
}

/// A unilateral scalar row: w = a·y + b ≥ 0 ⟂ λ ≥ 0, force aᵀλ.
#[derive(Clone, Debug, PartialEq)]
pub struct LimitRow {
    pub row: DVector<f64>,
    pub offset: f64,
}

/// What a contact does in a solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactStatus {
    /// λ = 0, w_n ≥ 0.
    Separated,
    /// w_n = 0, w_t = 0, |λ_t| ≤ μ λ_n.
    Stick,
    /// w_n = 0, λ_t = −μ s λ_n, s·w_t ≥ 0 (s = ±1).
    Slide(f64),
}

/// The problem of one instant.
#[derive(Clone, Debug)]
pub struct Problem {
    /// M̄ (N × N), symmetric positive definite.
    pub mass: DMatrix<f64>,
    /// y without constraint forces.
    pub free: DVector<f64>,
    pub contacts: Vec<ContactRows>,
    pub limits: Vec<LimitRow>,
    /// Bilateral rows `a·y + b = 0` (held joints), always closed, λ free.
    pub bilateral: Vec<LimitRow>,
}

/// The assignment to try first: one status per contact and one flag per limit.
#[derive(Clone, Debug, PartialEq)]
pub struct Guess {
    pub contacts: Vec<ContactStatus>,
    pub limits: Vec<bool>,
}

impl Guess {
    /// Every contact sticking (or sliding, when it must) and every limit active.
    pub fn all_engaged(problem: &Problem) -> Self {
        Guess {
            contacts: problem
                .contacts
                .iter()
                .map(|c| match c.tangential {
                    Tangential::Sliding(s) => ContactStatus::Slide(s),
                    Tangential::Free if c.friction.coefficient() == 0.0 => {
                        ContactStatus::Slide(1.0)
                    }
                    Tangential::Free => ContactStatus::Stick,
                })
                .collect(),
            limits: vec![true; problem.limits.len()],
        }
    }
}

/// A contact's outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactOutcome {
    pub status: ContactStatus,
    /// λ_n, λ_t (impulses or forces on the robot along n and t).
    pub normal: f64,
    pub tangent: f64,
    /// w_n, w_t at the solution.
    pub normal_value: f64,
    pub tangent_value: f64,
}

/// A limit row's outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimitOutcome {
    pub active: bool,
    pub force: f64,
    pub value: f64,
}

/// A consistent solution.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    pub y: DVector<f64>,
    pub contacts: Vec<ContactOutcome>,
    pub limits: Vec<LimitOutcome>,
    /// The multipliers of the bilateral rows.
    pub bilateral: Vec<f64>,
    /// The largest violation of any condition, relative to the problem's
    /// force and row-value scales (λ against max |λ|, w against the free
    /// row values), or of a complementarity product |λ w| relative to their
    /// product: 0 up to rounding.
    pub residual: f64,
    /// Assignments tried before this one was accepted.
    pub tried: usize,
}

/// Which row of the problem a violation is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Row {
    ContactNormal(usize),
    ContactTangent(usize),
    Limit(usize),
}

/// No assignment satisfies every condition.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "no consistent contact and limit set after {tried} assignments; the least violating one fails on {rows:?} by {violation:.3e} (relative)"
)]
pub struct Inconsistent {
    pub tried: usize,
    /// The rows the least-violating assignment fails on.
    pub rows: Vec<Row>,
    /// Its largest relative violation.
    pub violation: f64,
    /// The least-violating assignment.
    pub best: Option<Box<Solution>>,
}

/// The friction coefficient a `NoSlip` contact slides with when μ = ∞ has
/// no consistent solution (sticking would need a pulling normal force or
/// impulse): the tip slips freely, as the paper's pivot does when its
/// constraint would pull (ours). Frictionless problems always have a
/// solution (their matrix is symmetric positive semi-definite).
pub const NO_SLIP_FALLBACK: f64 = 0.0;

/// Relative tolerance of the consistency check.
pub const TOLERANCE: f64 = 1e-9;
/// Assignments tried at most.
const MAX_TRIES: usize = 200_000;
