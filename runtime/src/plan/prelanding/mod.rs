//! The pre-landing phase, paper §3.1 and §4.1, Eq. (7): the optimal
//! front-body inclination at the first contact and the joint speeds the
//! motors should have when the tips hit the ground.
//!
//! Generic over any floating-base [`Model`](crate::model::Model)
//! (`q = [x, y, θ, joints…]`).
//!
//! # The contact instant
//!
//! For an inclination θ (the root body's absolute angle; for cat7 the chest,
//! negative = nose down) the posture fixes every joint angle
//! ([`JointTarget`]: a relative joint angle, or a body's absolute angle,
//! converted with the angles of the bodies above it). The robot is then
//! translated so that its lowest tip (a point with role `Tip`) is at the
//! origin, on the ground y = 0: that tip makes the contact.
//!
//! # Paper Eq. (7): one linear system for q̇⁻, q̇⁺ and ρ
//!
//! Unknowns `z = [q̇⁻ (N), q̇⁺ (N), ρ (2)]`. Hard rows, always kept:
//!
//! ```text
//! M̄ (q̇⁺ − q̇⁻) − J_cᵀ ρ = 0                 impact law, Eq. (3) row 1   (N rows)
//! J_c q̇⁺ + E J_c q̇⁻ = 0                    restitution law, Eq. (3) row 2 (2 rows)
//! A q̇⁻ = m_total [0, −√(2 g H)]            COM velocity of the fall     (2 rows)
//! a q̇⁻ = 0                                 zero angular momentum about the COM (1 row)
//! q̇⁻_j = ±u_lim,j                          every clamped joint          (1 row each)
//! ```
//!
//! (A, a: the generated `linear_momentum_rows`, `angular_momentum_row`; they
//! play the part of the paper's `H_eqhc` and of its COM-velocity rows. Given
//! the joint speeds they fix ẋ, ẏ, θ̇.) Both rows of Eq. (3) are hard: the
//! outcome of the impact is physics, not a goal, so whatever goals are
//! dropped, q̇⁺ and ρ are those of a Newtonian impact from q̇⁻.
//!
//! Goals, in priority order ([`PreGoal`], a list in the spec; the paper's
//! five by default): 1, 2 contact-point velocity = 0 (x, y); 3, 4 contact
//! impulse = "the body weight" (see [`ImpulseTarget`]); 5 waist speed = 0.
//! The paper writes goals 1, 2 on the approach velocity `J_c q̇⁻` (its row
//! `[0 0 T_cp]`); with the restitution law that is the same as the SPEC's
//! "post-impact tip velocity = 0" (`J_c q̇⁺ = −E J_c q̇⁻`), and it stays
//! meaningful for a plastic impact (E = 0). Goals 1, 2 and 3, 4 conflict
//! (a tip that does not approach receives no impulse): the solve is a
//! lexicographic (priority) least-squares solve, so a lower goal is met as
//! nearly as the higher ones allow. Remaining freedom is spent on the
//! smallest pre-impact joint speeds (a last, unnamed level), and then on
//! the minimum-norm z.
//!
//! Motor limits, the clamp-and-drop rule (paper §3.1, SPEC.md §7): while a
//! pre-impact joint speed exceeds its limit, the joint with the largest
//! |q̇⁻_j| / u_lim,j is clamped to the limit (a hard row), the
//! lowest-priority goal still active is dropped, and the system is solved
//! again. At most one clamp per joint, so the loop ends.
//!
//! The solve ([`priority_solve`]) is a null-space cascade of SVDs with a
//! relative rank tolerance: rank-revealing, never NaN for finite input.
//!
//! # In-joint impulses (paper Eq. 4/8)
//!
//! [`in_joint_impulses`](crate::dynamics::in_joint::in_joint_impulses)
//! with Δq̇ = q̇⁺ − q̇⁻ and the contact impulse ρ on the
//! touching tip. The harmful impulse of a revolute joint is |perpendicular
//! component| of its force impulse along the **child** link's axis
//! (`BodyInfo::axis`, e.g. the thigh's axis for the hip–thigh joint); the
//! cost sums these over the revolute joints.
//!
//! # The cost and the search (paper §3.1, §4.1)
//!
//! `cost(θ) = w_s · stability index + w_v · |tip velocity| + w_i · Σ harmful`
//! (paper: 500, 1000, 500; [`CostWeights`]). The paper's stability index
//! is "COM position divided by the mean leg pairs tips horizontal
//! position"; our reading ([`StabilityIndex`], default
//! [`StabilityIndex::TipMeanRatio`]): horizontal positions measured from the
//! touching tip, `|x_com − x_c| / max(|x̄_tips − x_c|, d_min)` with x̄_tips
//! the mean x of all tips: 0 with the COM over the touching tip, 1 with it
//! over the middle of the tips. The tip velocity term is, by default, the
//! post-impact one (SPEC.md §7, paper §4.1 "after impact velocity vector of
//! contact point"); [`TipVelocityInstant::Approach`] uses the approach
//! velocity instead (the paper's reported [0.63, −9.84] is clearly that one).
//!
//! θ is scanned on a grid over the range and the best feasible grid point is
//! refined by golden-section search between its neighbours. Infeasible
//! inclinations (a joint of the posture outside its limits, a protected
//! point below the ground, the wrong tip touching when
//! [`PreLandingSpec::contact_tip`] is set) get `infeasible_cost` added and
//! are never chosen.

//!
//! Files, by stage: [`spec`] (the scenario-facing problem), [`resolve`]
//! (against a model; the contact configuration), [`eq7`] (the linear
//! system and its clamp-and-drop solve), [`cost`], [`optimise`](mod@optimise) (the
//! inclination search and the posture search's report), [`result`].

pub mod cost;
pub mod eq7;
pub mod optimise;
pub mod resolve;
pub mod result;
pub mod spec;

pub use crate::numerics::priority::priority_solve;
pub use crate::numerics::{Angle, Axis};
pub use eq7::solve_contact;
pub use optimise::{optimise, optimise_landing};
pub use resolve::contact_configuration;
pub use result::{
    ClampedJoint, ContactSolution, CostTerms, CurvePoint, JointImpulseSummary, PostureReport,
    PreGoalOutcome, PreLandingResult,
};
pub use spec::{
    CostWeights, ImpulseTarget, JointTarget, PreGoal, PreLandingError, PreLandingSpec, Restitution,
    Search, StabilityIndex, TipVelocityInstant,
};
