//! The constrained solve's choices (all ours) and their checks.

use serde::{Deserialize, Serialize};

/// The constrained solve's choices (all ours). RON:
/// `solver: Constrained((friction: 0.8, barrier_kp: 1111.0, …))`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ConstrainedConfig {
    /// Coulomb μ of the planned rigid ground; `None`: no friction limit (the
    /// paper's pivot). Default 0.8 (rubber on a hard floor, SPEC.md §5).
    #[serde(default = "default_friction")]
    pub friction: Option<f64>,
    /// Bound τ by the motor's torque–speed envelope instead of ±T_lim.
    /// Default false (the simulator's default speed limit is a constraint).
    #[serde(default)]
    pub torque_speed_envelope: bool,
    /// The barrier on every protected point. Default true.
    #[serde(default = "yes")]
    pub barrier: bool,
    /// k_p of the barrier, 1/s². Default 1111 = 1/T², k_d = 66.7 1/s = 2/T:
    /// critically damped with T = 0.03 s = 3h. A point approaching the
    /// ground is planned to stop over a few control periods: faster than
    /// the delay h cannot be tracked, slower wastes the height that remains.
    #[serde(default = "default_barrier_kp")]
    pub barrier_kp: f64,
    /// k_d of the barrier, 1/s. Default 66.7 (see `barrier_kp`).
    #[serde(default = "default_barrier_kd")]
    pub barrier_kd: f64,
    /// The height above the ground the barrier steers toward, m: `y − level`
    /// in the barrier is measured from `level + barrier_clearance`. Default
    /// 0.01 (a point approaching exactly the ground level would touch it
    /// with the first tracking error).
    #[serde(default = "default_barrier_clearance")]
    pub barrier_clearance: f64,
    /// Regularisation weight of q̈/g (every coordinate). Default 1: what the
    /// goals leave free is held still rather than let go (a tie-break on
    /// torque alone lets the free directions fall under gravity).
    #[serde(default = "one")]
    pub acceleration_weight: f64,
    /// Regularisation weight of τ/T_lim. Default 0.1.
    #[serde(default = "default_torque_weight")]
    pub torque_weight: f64,
    /// Regularisation weight of λ/BW. Default 0.01 (keeps internal
    /// squeezes between two closed tips small).
    #[serde(default = "default_force_weight")]
    pub force_weight: f64,
    /// Regularisation weight of λ_stop/T_lim. Default 0.01.
    #[serde(default = "default_force_weight")]
    pub stop_weight: f64,
    /// A goal counts as met (`Active`) when its residual is below this, in
    /// g for accelerations, BW for forces, BW/h for force rates. Default 1e-6.
    #[serde(default = "default_goal_tolerance")]
    pub goal_tolerance: f64,
    /// The interior-point gap and feasibility tolerances. Default 1e-8
    /// (1e-9 doubles the iterations; polishing gives the exact solution).
    #[serde(default = "default_qp_tolerance")]
    pub qp_tolerance: f64,
    /// How far a level may move a row of a level above from its optimum,
    /// normalised units. Default 1e-8.
    #[serde(default = "default_band")]
    pub band: f64,
    /// Distance to a bound below which an inequality is active, normalised
    /// units. Default 1e-6.
    #[serde(default = "default_active_tolerance")]
    pub active_tolerance: f64,
    /// Replace the interior-point solution by the exact one on its active
    /// set when that is admissible. Default true.
    #[serde(default = "yes")]
    pub polish: bool,
    /// How much worse than the interior-point optimum a level of the
    /// polished solution may be, as a fraction of it (plus `band`): the
    /// interior-point optimum uses the `band` of the levels above, and
    /// where torque limits make the problem stiff that buys it slightly
    /// more than the exact optimum gets. Default 1e-4.
    #[serde(default = "default_polish_tolerance")]
    pub polish_tolerance: f64,
    /// Interior-point iterations per solve. Default 200, clarabel's own (at
    /// 100, a deformable touchdown's first update, 0.25 m, converged only
    /// after 150–200 and failed the run).
    #[serde(default = "default_max_iterations")]
    pub max_iterations: u32,
}

fn default_friction() -> Option<f64> {
    Some(0.8)
}
fn yes() -> bool {
    true
}
fn one() -> f64 {
    1.0
}
fn default_barrier_kp() -> f64 {
    1.0 / (0.03 * 0.03)
}
fn default_barrier_kd() -> f64 {
    2.0 / 0.03
}
fn default_barrier_clearance() -> f64 {
    0.01
}
fn default_torque_weight() -> f64 {
    0.1
}
fn default_force_weight() -> f64 {
    0.01
}
fn default_goal_tolerance() -> f64 {
    1e-6
}
fn default_qp_tolerance() -> f64 {
    1e-8
}
fn default_band() -> f64 {
    1e-8
}
fn default_active_tolerance() -> f64 {
    1e-6
}
fn default_polish_tolerance() -> f64 {
    1e-4
}
fn default_max_iterations() -> u32 {
    200
}

impl Default for ConstrainedConfig {
    fn default() -> Self {
        ConstrainedConfig {
            friction: default_friction(),
            torque_speed_envelope: false,
            barrier: true,
            barrier_kp: default_barrier_kp(),
            barrier_kd: default_barrier_kd(),
            barrier_clearance: default_barrier_clearance(),
            acceleration_weight: 1.0,
            torque_weight: default_torque_weight(),
            force_weight: default_force_weight(),
            stop_weight: default_force_weight(),
            goal_tolerance: default_goal_tolerance(),
            qp_tolerance: default_qp_tolerance(),
            band: default_band(),
            active_tolerance: default_active_tolerance(),
            polish: true,
            polish_tolerance: default_polish_tolerance(),
            max_iterations: default_max_iterations(),
        }
    }
}

impl ConstrainedConfig {
    /// `Err((field, expectation))` for a bad number.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if let Some(mu) = self.friction
            && !(mu.is_finite() && mu >= 0.0)
        {
            return Err(("friction", format!("expected μ ≥ 0 or None, found {mu}")));
        }
        for (name, v) in [
            ("barrier_kp", self.barrier_kp),
            ("barrier_kd", self.barrier_kd),
            ("barrier_clearance", self.barrier_clearance),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((name, format!("expected a number ≥ 0, found {v}")));
            }
        }
        for (name, v) in [
            ("acceleration_weight", self.acceleration_weight),
            ("torque_weight", self.torque_weight),
            ("force_weight", self.force_weight),
            ("stop_weight", self.stop_weight),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((name, format!("expected a positive weight, found {v}")));
            }
        }
        for (name, v) in [
            ("goal_tolerance", self.goal_tolerance),
            ("qp_tolerance", self.qp_tolerance),
            ("band", self.band),
            ("active_tolerance", self.active_tolerance),
            ("polish_tolerance", self.polish_tolerance),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err((name, format!("expected a tolerance in (0, 1), found {v}")));
            }
        }
        if self.max_iterations == 0 {
            return Err(("max_iterations", "expected at least 1".into()));
        }
        Ok(())
    }
}
