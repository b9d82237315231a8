//! Semi-flat input generation (paper §2.3–3.2, Eqs. 5, 9, 11, 12; SPEC.md §7).
//!
//! The controller ([`SemiFlatController`]: phases, held joints, the stop
//! signal, delay prediction) runs one solve per update, chosen by
//! [`SemiFlatConfig::solver`]: the constrained program of
//! [`crate::control::constrained`] (the default, ours) or the paper's
//! literal solve below (`solver: Paper`, [`solve_update`]). Both share the
//! rows built here (the equations of motion, closed contacts, goal rows).
//!
//! At one control update, one linear system in `x = [q̈ (N), λ, τ]` — λ two
//! per closed rigid contact (one for a sliding tip), τ one per revolute
//! joint — is solved (paper Eq. 9; Eq. 11 on the deformable ground):
//!
//! ```text
//! M̄ q̈ − T_cᵀ λ − B τ = d_EOM + Σ J_iᵀ F_i     (deformable contact forces known)
//! T_c q̈              = −J̇ q̇                   (closed rigid contacts)
//! q̈_j                = 0                       (held joints)
//! T_d q̈              = a_d − J̇_d q̇            (one row per goal, paper Eq. 6)
//! λ_i                = F_d                     (a rigid contact force goal)
//! ```
//!
//! **Solve (ours): lexicographic priorities by sequential null-space
//! projection.** The dynamics and constraint rows (the "hard" rows) are
//! solved first by SVD (rank-revealing: dependent rows, as in the paper's
//! double contact on the rigid surface, are handled by the pseudo-inverse);
//! their null space Z is kept. Then each row in priority order — the
//! accelerations fixed by clamping, then the goals as listed — is applied
//! inside the current null space: if its projection `r Z` is independent
//! (‖r Z‖ > `rank_tolerance`·‖r‖) the minimum-norm step in span(Z) satisfies
//! it exactly and Z shrinks by one dimension; otherwise the goal is
//! *redundant* (already satisfied to `consistency_tolerance`) or
//! *conflicting* (skipped: it cannot be met without violating a
//! higher-priority row). So the dynamics and constraints hold exactly, each
//! goal is met exactly unless it conflicts with goals above it, and freedom
//! left after the last goal is resolved by the minimum-norm x.
//!
//! **Commands, paper Eq. (12).** `q̇_d = q̇ + q̈ h`; if `q + q̇_d h` would pass
//! a joint stop, `q̇_d = (q_lim − q)/h`; then `|q̇_d| ≤ u_lim`. For each
//! joint whose command was clamped, the lowest-priority goal still applied
//! (one that took a degree of freedom) is dropped and that joint's
//! acceleration is fixed to `(q̇_d,clamped − q̇)/h`; the system is solved
//! again until no new joint clamps (at most one round per joint).
//!
//! **Delay compensation (ours, [`SemiFlatConfig::predict_delay`]).** The
//! controller solves at the state predicted for t + h, when its command
//! takes effect ([`predict_state`]), and restarts the servo's reference
//! there ([`SemiFlatConfig::anchor_reference`]). Nothing
//! here divides by a pivot that can vanish, so singular systems give finite
//! numbers and the record says which goals were dropped or skipped.
//!
//! Files, by stage: [`spec`] (the scenario-facing types), [`rows`] (the
//! rows both solves share), [`paper_solve`] (the paper's solve and the
//! delay prediction), [`constrained`] (the constrained solve, the default),
//! [`record`] (what an update records), [`phases`] (the controller).

pub mod constrained;
pub mod paper_solve;
pub mod phases;
pub mod record;
pub mod rows;
pub mod spec;

pub use paper_solve::{predict_state, solve_update};
pub use phases::{SemiFlatController, tip_contact};
pub(crate) use record::goal_outcome;
pub use record::{Clamp, GoalOutcome, GoalStatus, QpRecord, Records, UpdateRecord};
pub(crate) use rows::{
    ContactColumns, Layout, as_x_row, closure_rows, dynamics_rows, solution_record,
};
pub use rows::{Problem, SemiFlatError, Solution};
pub use spec::{HoldSpec, PhaseSpec, PhaseStart, PlannedGround, SemiFlatConfig, Solver};
