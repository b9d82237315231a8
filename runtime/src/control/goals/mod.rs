//! Goals of the semi-flat input generation (paper §2.4 "Goal functions",
//! Eq. 5/6; SPEC.md §7).
//!
//! A goal is a function g(q) of the configuration (or a contact force) with
//! a target g_d and an approach law. Differentiating `g(q) = g_d` twice
//! gives the goal's row in the accelerations (paper Eq. 6):
//!
//! ```text
//! T_d q̈ = a_d − J̇_d q̇        T_d = ∂g/∂q, J̇_d q̇ = (∂(T_d q̇)/∂q) q̇
//! ```
//!
//! with a_d from the approach law. T_d and J̇_d q̇ come from the generated
//! Jacobians and convective terms (no finite differences). A goal list is
//! ordered by priority: first = most important.
//!
//! Force goals (paper §3.2, Eq. 9 and 11): on a rigid closed contact the
//! force is a multiplier λ of the solve, and the goal is the row
//! `λ_axis = F_d`. On the deformable ground the force
//! `F = −Ks d^ei − C(p) v` of an anchored tip is a function of the state; its
//! time derivative is linear in q̈ through the damping term,
//!
//! ```text
//! Ḟ = −Ks ei |d|^(ei−1) v − C'(p) ṗ v − C(p) (J q̈ + J̇ q̇),   ṗ = −v_y,
//! ```
//!
//! so the goal is the row
//!
//! ```text
//! −C J_axis q̈ = Ḟ_d + Ks ei |d|^(ei−1) v_axis + C'(p) ṗ v_axis + C (J̇ q̇)_axis
//! ```
//!
//! with the target rate Ḟ_d = (F_d − F)/ts **(ours)**, ts the law's time
//! constant (see [`Law::force_time`]). Where the
//! tip is off the surface (open, unloaded, or at zero penetration where C = 0
//! and the row vanishes) a force goal becomes "reach the surface": tip height
//! → surface level, smooth (paper §3.2: "goal constraints on contact force
//! vector will force the leg tip to reach the surface if it detaches").
//!
//! Files: [`spec`] (a goal as a scenario file writes it, its law, and the
//! goal resolved against a model), [`rows`] (a goal's row at one state).

pub mod rows;
pub mod spec;

pub use crate::numerics::Axis;
pub use rows::{
    ForceRateRow, GoalContext, GoalRow, Kinematics, TipContact, force_rate_row, kinematics,
};
pub use spec::{
    Applies, Goal, GoalError, GoalSpec, Law, LawUsed, Quantity, Resolved, When, resolve_all,
};
