//! The scenario-facing choices of the semi-flat controller: the solve's
//! numbers ([`SemiFlatConfig`], [`Solver`]) and the goal phases as a
//! scenario file writes them ([`PhaseSpec`]).

use serde::{Deserialize, Serialize};

use crate::contact::deformable::DeformableGround;
use crate::control::goals::GoalSpec;
use crate::control::semiflat::constrained::ConstrainedConfig;

/// Numerical choices of the semi-flat solve (all ours).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SemiFlatConfig {
    /// Control delay h of Eq. (12), s; `None` = the model's.
    #[serde(default)]
    pub control_delay: Option<f64>,
    /// Return the solved τ as the servo's feed-forward τ_ff (SPEC.md §6).
    #[serde(default = "yes")]
    pub feedforward: bool,
    /// Singular values below this × the largest count as zero; a goal row
    /// whose part in the remaining null space is below this × its norm is
    /// dependent.
    #[serde(default = "default_rank_tolerance")]
    pub rank_tolerance: f64,
    /// A dependent goal counts as met (redundant) when its residual is below
    /// this × (1 + |rhs| + ‖row‖·‖x‖).
    #[serde(default = "default_consistency_tolerance")]
    pub consistency_tolerance: f64,
    /// Apply the joint-stop clamp of Eq. (12) (the constrained solve: the
    /// position bounds over h and the final stop clamp).
    #[serde(default = "yes")]
    pub joint_stops: bool,
    /// Apply the speed clamp of Eq. (12) (the constrained solve: the speed
    /// bounds over h and the final speed clamp).
    #[serde(default = "yes")]
    pub speed_limits: bool,
    /// Plan from the state predicted for the instant the command takes
    /// effect, t + h, instead of the sampled state **(ours)**. The
    /// prediction holds each joint's acceleration at (q̇_d,prev − q̇)/h,
    /// q̇_d,prev the command last sent (in effect until then), the base
    /// following from the dynamics and closed contacts, for h. With the
    /// literal Eq. (12) (`false`) and a timed goal with ts = h, a joint
    /// error obeys e_{k+1} = −e_{k−1}: an undamped oscillation of period
    /// 4h that the clamps turn into bang-bang commands (README).
    #[serde(default = "yes")]
    pub predict_delay: bool,
    /// Send the joint angles of the state the plan starts from as the
    /// servo's position reference at the instant the command takes effect
    /// **(ours)**; `false`: q_d is the running integral of the commands,
    /// which drifts from q after impacts and clamps (SPEC.md §6).
    #[serde(default = "yes")]
    pub anchor_reference: bool,
    /// Plan an open tip on the rigid ground as closed (a pivot) when the
    /// predicted state at t + h has it within this height of the surface,
    /// m **(ours)**: the command acts after a touchdown the sample has not
    /// seen yet. Default `None` (contacts as sampled).
    #[serde(default)]
    pub predict_touchdown: Option<f64>,
    /// Once the stop signal fires, how far the state may move before the
    /// next update solves again **(ours)**: from an update of a phase at
    /// which the COM is slower than its `stop_below_com_speed` (the stop
    /// signal: zero speed commands), that update's command (zero speed, its
    /// τ_ff and reference) is sent again without a solve while the COM
    /// stays slower, the contacts stay as they were and no coordinate of q
    /// has moved further than this from where it was solved (m for the
    /// base position, rad for the angles); beyond it the update solves and
    /// holds anew. A solve from a state that moved less gives the same
    /// command to within the goals' gains times this distance. `None`:
    /// every update solves its goals and only the speed command is zeroed
    /// (the behaviour before; τ_ff follows the state). Default 3e-5.
    #[serde(default = "default_stop_hold")]
    pub stop_hold: Option<f64>,
    /// Whether an update of a `hold_posture` phase solves (and records)
    /// its goals **(ours)**: its command is the held posture whatever the
    /// solve finds, so the solve is a diagnostic for the update records.
    /// `false`: such an update records only its command and holds, with
    /// no prediction and no solve — the same commands (the robustness
    /// stage's trial runs, which record nothing, run so). Default true.
    #[serde(default = "yes")]
    pub solve_held_posture: bool,
    /// Which solve each update runs **(ours)**: the constrained quadratic
    /// program (default) or the paper's Eq. 9 with clamp-and-drop.
    #[serde(default)]
    pub solver: Solver,
}

/// The solve of one semi-flat update.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
pub enum Solver {
    /// One lexicographic quadratic program per update with the robot's and
    /// the ground's limits as constraints ([`crate::control::constrained`]).
    Constrained(ConstrainedConfig),
    /// Paper Eq. (9) with the clamp-and-drop rule of Eq. (12)
    /// ([`solve_update`](crate::control::semiflat::paper_solve::solve_update)).
    Paper,
}

impl Solver {
    /// The name in the update records: `"constrained"` or `"paper"`.
    pub fn name(&self) -> &'static str {
        match self {
            Solver::Constrained(_) => "constrained",
            Solver::Paper => "paper",
        }
    }
}

impl Default for Solver {
    fn default() -> Self {
        Solver::Constrained(ConstrainedConfig::default())
    }
}

impl SemiFlatConfig {
    /// Checks the numbers: `Err((field path, expectation))`, the path from
    /// this config (`["solver", "friction"]`).
    pub fn check(&self) -> Result<(), (Vec<&'static str>, String)> {
        if let Some(h) = self.control_delay
            && !(h.is_finite() && h > 0.0)
        {
            return Err((
                vec!["control_delay"],
                format!("expected a positive number of seconds, found {h}"),
            ));
        }
        if let Some(d) = self.predict_touchdown
            && !(d.is_finite() && d >= 0.0)
        {
            return Err((
                vec!["predict_touchdown"],
                format!("expected a non-negative height in m, found {d}"),
            ));
        }
        if let Some(d) = self.stop_hold
            && !(d.is_finite() && d > 0.0)
        {
            return Err((
                vec!["stop_hold"],
                format!("expected a positive distance (m, rad) or None, found {d}"),
            ));
        }
        for (name, v) in [
            ("rank_tolerance", self.rank_tolerance),
            ("consistency_tolerance", self.consistency_tolerance),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err((
                    vec![name],
                    format!("expected a number in (0, 1), found {v}"),
                ));
            }
        }
        if let Solver::Constrained(c) = &self.solver {
            c.check().map_err(|(field, message)| {
                let mut path = vec!["solver"];
                path.push(field);
                (path, message)
            })?;
        }
        Ok(())
    }
}

fn yes() -> bool {
    true
}
fn default_stop_hold() -> Option<f64> {
    Some(3e-5)
}
fn default_rank_tolerance() -> f64 {
    1e-9
}
fn default_consistency_tolerance() -> f64 {
    1e-9
}

impl Default for SemiFlatConfig {
    fn default() -> Self {
        SemiFlatConfig {
            control_delay: None,
            feedforward: true,
            rank_tolerance: default_rank_tolerance(),
            consistency_tolerance: default_consistency_tolerance(),
            joint_stops: true,
            speed_limits: true,
            predict_delay: true,
            anchor_reference: true,
            predict_touchdown: None,
            stop_hold: default_stop_hold(),
            solve_held_posture: true,
            solver: Solver::default(),
        }
    }
}

/// When a goal phase begins (phases advance in order and never go back).
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
pub enum PhaseStart {
    /// At the first update (or as soon as the phase before it is left).
    #[default]
    Immediately,
    /// At the first update at or after this time, s.
    AfterTime(f64),
    /// Once every listed tip has been in contact at least once (the paper's
    /// double-contact phase starts when the second leg pair reaches the
    /// ground, even if a tip is in the air again).
    Touched(Vec<String>),
    /// Ours: once the COM has been slower than `speed` (m/s) for `time`
    /// (s) — after the bounces on the deformable ground.
    Calm { speed: f64, time: f64 },
}

/// A joint held with q̈_j = 0 (paper §3.2, double contact: "the rear shank
/// joint considered constrained") while every tip in `while_closed` is a
/// closed rigid contact (always if empty).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoldSpec {
    pub joint: String,
    #[serde(default)]
    pub while_closed: Vec<String>,
}

/// One goal phase as written in a scenario file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSpec {
    pub name: String,
    #[serde(default)]
    pub start: PhaseStart,
    /// Priority order.
    pub goals: Vec<GoalSpec>,
    #[serde(default)]
    pub hold: Vec<HoldSpec>,
    /// The stop signal (SPEC.md §7): zero joint speed commands once the COM
    /// speed falls below this, m/s.
    #[serde(default)]
    pub stop_below_com_speed: Option<f64>,
    /// Ours: while this phase lasts, every command holds the joint angles
    /// the phase started with (zero speed, no feed-forward), so the
    /// servos' own PD carries the robot — compliant and without the
    /// control delay. The goals are still solved and recorded. On the
    /// deformable ground this carries the bounces: the solve's stiff
    /// commands, one delay late, excite the foot-on-spring mode.
    #[serde(default)]
    pub hold_posture: bool,
}

/// The ground the controller plans for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlannedGround {
    Rigid { level: f64 },
    Deformable(DeformableGround),
}

impl PlannedGround {
    pub(crate) fn level(&self) -> f64 {
        match self {
            PlannedGround::Rigid { level } => *level,
            PlannedGround::Deformable(g) => g.level,
        }
    }
}
