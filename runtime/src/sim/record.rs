//! What a simulation reports: samples, events and the summary, and the
//! [`Observer`] that receives them as they happen (so that a failed run
//! still leaves everything up to the failure).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::sim::flow::Work;

/// The state and everything derived from it at one instant.
#[derive(Clone, Debug, Serialize)]
pub struct Sample {
    /// s
    pub t: f64,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    /// Applied servo torque per joint, N·m.
    pub torque: Vec<f64>,
    /// Effective velocity command q̇_d per joint, rad/s.
    pub command: Vec<f64>,
    /// Servo reference q_d per joint, rad.
    pub reference: Vec<f64>,
    /// Per tip: ground force on the robot [Fx, Fy], N.
    pub contact_force: Vec<[f64; 2]>,
    /// Per tip: `open`, `pivot`, `slide`, `anchored` or `anchored_sliding`.
    pub contact_mode: Vec<&'static str>,
    pub tip_position: Vec<[f64; 2]>,
    pub tip_velocity: Vec<[f64; 2]>,
    pub com_position: [f64; 2],
    pub com_velocity: [f64; 2],
    pub com_acceleration: [f64; 2],
    /// J
    pub kinetic_energy: f64,
    pub potential_energy: f64,
    /// In the deformable ground's loaded springs.
    pub elastic_energy: f64,
    /// Work done on the robot so far, by source, J.
    pub work: Work,
    /// Kinetic energy lost in impacts so far, J.
    pub impact_loss: f64,
    /// Spring energy lost when anchored tips left the surface or started to slide, J.
    pub released_elastic: f64,
    /// Largest distance of a pivot from its anchor now, m.
    pub drift: f64,
    /// Names of the closed constraints (`rear_tip`, `qbs_stop`, `qw_speed`).
    pub active: Vec<String>,
    /// The controller's phase, goals and clamps at its last update.
    pub controller: crate::control::controller::ControllerStatus,
}

/// An impact's impulses and energies.
#[derive(Clone, Debug, Serialize)]
pub struct ImpactRecord {
    /// (contact, [ρx, ρy]) on the robot, N·s.
    pub contact_impulses: Vec<(String, [f64; 2])>,
    /// (joint, generalized impulse) of joint stops, N·m·s.
    pub stop_impulses: Vec<(String, f64)>,
    /// Constraints released because their impulse would pull.
    pub released: Vec<String>,
    /// Contacts on the friction cone's edge: sliding after the impact.
    pub sliding: Vec<String>,
    /// Contacts that left the surface after the impact (bounced).
    pub bounced: Vec<String>,
    /// (contact, [e_t, e_n]) used.
    pub restitution: Vec<(String, [f64; 2])>,
    pub kinetic_energy_before: f64,
    pub kinetic_energy_after: f64,
    pub qd_minus: Vec<f64>,
    pub qd_plus: Vec<f64>,
    /// Per joint (revolute and welded), paper Eq. (4)/(8).
    pub joint_impulses: Vec<JointImpulseRecord>,
    /// Largest rotational residual of a revolute joint, N·m·s (0 for ideal joints).
    pub rotational_residual: f64,
    /// Largest violation of a complementarity condition of the impact
    /// problem, or |P·w| (≈ 1e-15).
    pub complementarity_residual: f64,
    /// Resting contacts this impact would have lifted slower than the
    /// surface's resting speed, held closed instead (no Zeno sequence).
    pub held: Vec<String>,
}

/// The force impulse a joint transmits in an impact (parent on child), N·s.
#[derive(Clone, Debug, Serialize)]
pub struct JointImpulseRecord {
    pub joint: String,
    /// World frame.
    pub x: f64,
    pub y: f64,
    /// Along and across the child link's axis ("harmful" = perpendicular).
    pub parallel: f64,
    pub perpendicular: f64,
    /// Along and across the parent link's axis.
    pub parent_parallel: f64,
    pub parent_perpendicular: f64,
    /// Moment impulse, N·m·s (the stop's impulse, or the weld's).
    pub moment: f64,
}

/// One event.
#[derive(Clone, Debug, Serialize)]
pub struct Event {
    pub t: f64,
    /// `touchdown`, `liftoff`, `impact`, `stop_reached`, `crash`, …
    pub kind: &'static str,
    /// The tip, joint or point it is about (empty for impacts).
    pub subject: String,
    /// Numbers that describe it (normal speed, force, …).
    pub values: BTreeMap<&'static str, f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub impact: Option<ImpactRecord>,
}

/// Energy taken out of the robot, J, by cause (positive = removed).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Dissipation {
    pub impacts: f64,
    pub dampers: f64,
    pub released_elastic: f64,
    /// −∫ τ·q̇: the servos' net absorbed work (negative if they added energy).
    pub servos: f64,
    pub speed_limits: f64,
    /// −∫ λ·(T q̇) of contacts and stops: the drift correction's share.
    pub constraints: f64,
    /// −∫ F_t v_t of sliding friction (rigid and deformable ground).
    pub friction: f64,
}

impl Dissipation {
    pub fn total(&self) -> f64 {
        self.impacts
            + self.dampers
            + self.released_elastic
            + self.servos
            + self.speed_limits
            + self.constraints
            + self.friction
    }
}

/// Where the wall time went, s.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct TimeSplit {
    /// Runge–Kutta steps (dynamics and constrained solves).
    pub integration: f64,
    /// Bisection of steps with a sign change.
    pub event_location: f64,
    /// Impacts and active-set updates.
    pub event_handling: f64,
    /// Building samples and passing them to the observer.
    pub output: f64,
    /// The controller's updates (the semi-flat solve, its QP).
    pub control: f64,
}

/// What a simulation did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Summary {
    pub model: String,
    pub surface: String,
    pub controller: String,
    /// Simulated time reached, s.
    pub duration: f64,
    pub steps: usize,
    /// Steps taken again with half the step for the energy tolerance.
    pub rejected_steps: usize,
    pub flow_evaluations: usize,
    pub events: BTreeMap<String, usize>,
    /// KE + PE + elastic energy, J.
    pub energy_start: f64,
    pub energy_end: f64,
    pub dissipated: Dissipation,
    /// energy_start − energy_end − dissipated.total(), J.
    pub energy_balance_residual: f64,
    /// Largest distance of a pivot from its anchor, m.
    pub max_drift: f64,
    /// Largest depth of a tip below the surface, m (deformation on the
    /// deformable ground).
    pub max_penetration: f64,
    /// Painlevé cases the active set resolved by releasing rows into their
    /// impact (`painleve_release` events; README, *Events as
    /// complementarity problems*).
    pub painleve_releases: usize,
    /// Largest angle a joint is past one of its stops at a step's end, rad
    /// (0 up to rounding when the stops hold; joint stops on).
    pub max_stop_violation: f64,
    /// Largest |λx|/λy of a pivot carrying load.
    pub max_friction_ratio: f64,
    /// Largest normal force of a tip, N.
    pub max_normal_force: f64,
    /// Largest violation of a complementarity condition (or |λ·w|) over
    /// every impact and acceleration-level solve of the run.
    pub max_complementarity_residual: f64,
    pub crashed: bool,
    /// `landed`, `crashed`, `tipped_over`, `not_settled` or `failed`
    /// ([`crate::sim::outcome`]).
    pub outcome: crate::sim::outcome::Outcome,
    /// Why the run stopped early, if it did.
    pub failure: Option<String>,
    pub wall_time: f64,
    pub time_split: TimeSplit,
}

/// Receives samples and events as they are produced.
pub trait Observer {
    fn sample(&mut self, sample: &Sample) -> std::io::Result<()>;
    fn event(&mut self, event: &Event) -> std::io::Result<()>;
    /// Whether [`Observer::sample`] is to be called (building a sample
    /// allocates; the outcome is tracked either way).
    fn wants_samples(&self) -> bool {
        true
    }
}

/// Keeps everything in memory (tests, benchmarks, the planner).
#[derive(Default)]
pub struct Recorder {
    pub samples: Vec<Sample>,
    pub events: Vec<Event>,
}

impl Observer for Recorder {
    fn sample(&mut self, sample: &Sample) -> std::io::Result<()> {
        self.samples.push(sample.clone());
        Ok(())
    }
    fn event(&mut self, event: &Event) -> std::io::Result<()> {
        self.events.push(event.clone());
        Ok(())
    }
}

/// Discards everything (benchmarks of the simulation alone).
pub struct Discard;

impl Observer for Discard {
    fn sample(&mut self, _: &Sample) -> std::io::Result<()> {
        Ok(())
    }
    fn wants_samples(&self) -> bool {
        false
    }
    fn event(&mut self, _: &Event) -> std::io::Result<()> {
        Ok(())
    }
}

/// Matches each event of `run` to the nearest unused event of `reference`
/// of the same kind and subject within 1 ms: (largest time difference,
/// events of `run` without a counterpart, events of `reference` without
/// one). The step study and the simulate benchmark compare runs with it.
pub fn event_difference(run: &[Event], reference: &[Event]) -> (f64, usize, usize) {
    let (pairs, missing) = matched_events(run, reference);
    let largest = pairs.iter().flatten().fold(0.0, |m: f64, (d, _)| m.max(*d));
    let unmatched = pairs.iter().filter(|p| p.is_none()).count();
    (largest, unmatched, missing)
}

/// The event of `run` farthest in time from its counterpart in
/// `reference` (matched as [`event_difference`] does), with the difference.
pub fn farthest_event<'a>(run: &'a [Event], reference: &[Event]) -> Option<(f64, &'a Event)> {
    let (pairs, _) = matched_events(run, reference);
    run.iter()
        .zip(pairs)
        .filter_map(|(e, p)| p.map(|(d, _)| (d, e)))
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// Per event of `run`: (time difference, index) of its counterpart in
/// `reference`, if any; and how many of `reference` were left over.
fn matched_events(run: &[Event], reference: &[Event]) -> (Vec<Option<(f64, usize)>>, usize) {
    let mut used = vec![false; reference.len()];
    let pairs = run
        .iter()
        .map(|e| {
            let nearest = reference
                .iter()
                .enumerate()
                .filter(|(i, r)| !used[*i] && r.kind == e.kind && r.subject == e.subject)
                .map(|(i, r)| ((r.t - e.t).abs(), i))
                .filter(|(d, _)| *d < 1e-3)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, i)) = nearest {
                used[i] = true;
            }
            nearest
        })
        .collect();
    (pairs, used.iter().filter(|u| !**u).count())
}
