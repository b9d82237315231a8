//! `land drops`: the hybrid simulator's drop matrix. cat7 dropped from rest
//! over fall heights × both grounds × {Hold, Passive} × three postures ×
//! chest inclinations × friction coefficients, each run for its fall time
//! plus 2 s, in parallel. Every run must complete or end in a crash (a
//! protected point on the ground): no chatter stop, no solver error, no
//! non-finite state, and an energy balance that closes to 1e-6 of the
//! run's initial energy.

use std::path::Path;

use catland_runtime::sim::record::{Event, Observer, Sample};
use rayon::prelude::*;

use crate::experiment::error::{ProductError, file};
use crate::scenario::Scenario;

/// One run of the matrix.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DropCase {
    /// Lowest point's clearance at release, m (from rest).
    pub height: f64,
    /// `rigid` or `deformable` (the paper's parameters).
    pub ground: &'static str,
    /// `hold` or `passive`.
    pub controller: &'static str,
    /// `straight`, `drop_rigid` or `paper`.
    pub posture: &'static str,
    /// Chest absolute angle, degrees.
    pub inclination: f64,
    /// `Coulomb(μ)` or `NoSlip`, as in a scenario file.
    pub friction: &'static str,
    /// `Constraint` (the paper's switching constraint) or `Envelope`.
    pub speed_limit: &'static str,
    /// `Uniform` or `Inertia` (`integrator.error_norm`).
    pub error_norm: &'static str,
}

/// What became of it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DropResult {
    #[serde(flatten)]
    pub case: DropCase,
    /// `completed`, `crashed` or `failed`.
    pub outcome: &'static str,
    /// The crash point, or why the run failed.
    pub detail: Option<String>,
    /// Simulated time reached, s.
    pub duration: f64,
    pub events: usize,
    pub impacts: usize,
    pub max_complementarity_residual: f64,
    /// |energy balance residual| / initial energy.
    pub energy_residual: f64,
    /// Largest angle a joint was past a stop, rad.
    pub max_stop_violation: f64,
    /// Painlevé cases resolved by a release (`painleve_release` events).
    pub painleve_releases: usize,
    pub wall_time: f64,
}

impl DropResult {
    /// Completed or crashed, with a closed energy balance and stops that
    /// held (≤ 1e-6 rad).
    pub fn acceptable(&self) -> bool {
        self.outcome != "failed" && self.energy_residual <= 1e-6 && self.max_stop_violation <= 1e-6
    }
}

/// Fall heights, m.
pub const HEIGHTS: [f64; 8] = [0.01, 0.02, 0.05, 0.1, 0.3, 1.0, 2.0, 5.0];
/// Chest inclinations, degrees.
pub const INCLINATIONS: [f64; 5] = [-60.0, -30.0, 0.0, 30.0, 60.0];
/// Friction, as written in a scenario file.
pub const FRICTIONS: [&str; 3] = ["Coulomb(0.3)", "Coulomb(0.8)", "NoSlip"];

/// The whole matrix, in a fixed order, with one speed-limit model and one
/// error norm of the integrator.
pub fn matrix(speed_limit: &'static str, error_norm: &'static str) -> Vec<DropCase> {
    let mut cases = Vec::new();
    for &height in &HEIGHTS {
        for ground in ["rigid", "deformable"] {
            for controller in ["hold", "passive"] {
                for posture in ["straight", "drop_rigid", "paper"] {
                    for &inclination in &INCLINATIONS {
                        for friction in FRICTIONS {
                            cases.push(DropCase {
                                height,
                                ground,
                                controller,
                                posture,
                                inclination,
                                friction,
                                speed_limit,
                                error_norm,
                            });
                        }
                    }
                }
            }
        }
    }
    cases
}

/// cat7's joint angles of a posture at a chest inclination, degrees,
/// within the joint limits.
fn posture(name: &str, inclination: f64) -> [(&'static str, f64); 5] {
    match name {
        "straight" => [
            ("qw", 0.0),
            ("qft", 0.0),
            ("qfs", 0.0),
            ("qbt", 0.0),
            ("qbs", 0.0),
        ],
        // scenarios/drop_rigid.ron: knees against their stops.
        "drop_rigid" => [
            ("qw", 0.0),
            ("qft", 20.0),
            ("qfs", -10.0),
            ("qbt", -10.0),
            ("qbs", 10.0),
        ],
        // The paper's pre-landing posture (SPEC.md §7): waist 84°, leg
        // segments 3° from vertical (absolute), clamped to the limits.
        _ => {
            let qw: f64 = 84.0;
            [
                ("qw", qw),
                ("qft", (-3.0 - inclination).clamp(-120.0, 120.0)),
                ("qfs", 6.0),
                ("qbt", (3.0 - inclination - qw).clamp(-120.0, 120.0)),
                ("qbs", -6.0),
            ]
        }
    }
}

/// The scenario file of one case.
pub fn scenario_text(case: &DropCase) -> String {
    let posture: Vec<String> = posture(case.posture, case.inclination)
        .iter()
        .map(|(j, a)| format!("\"{j}\": Deg({a:?})"))
        .collect();
    let ground = match case.ground {
        "rigid" => format!(
            "Rigid(restitution: 0.05, bounce_threshold: 0.05, friction: {})",
            case.friction
        ),
        _ => format!(
            "Deformable(stiffness: 2000.0, exponent: 1.0, damping: 20.0, damping_depth: 0.01, friction: {})",
            case.friction
        ),
    };
    let controller = if case.controller == "hold" {
        "Hold"
    } else {
        "Passive"
    };
    let duration = (2.0 * case.height / 9.81).sqrt() + 2.0;
    format!(
        "Scenario(model: \"cat7\", initial: Drop(clearance: {h:?}, posture: {{ {p} }}, inclination: Deg({i:?})), \
         ground: {ground}, controller: {controller}, motors: (speed_limit: {s}), duration: {duration:?}, output: (interval: {duration:?}), \
         integrator: (error_norm: {e}))",
        h = case.height,
        p = posture.join(", "),
        i = case.inclination,
        s = case.speed_limit,
        e = case.error_norm,
    )
}

/// Counts events; keeps no samples.
#[derive(Default)]
struct Counter {
    events: usize,
    impacts: usize,
}

impl Observer for Counter {
    fn sample(&mut self, _: &Sample) -> std::io::Result<()> {
        Ok(())
    }
    fn event(&mut self, event: &Event) -> std::io::Result<()> {
        self.events += 1;
        self.impacts += usize::from(event.kind == "impact");
        Ok(())
    }
}

/// Runs one case.
pub fn run(case: &DropCase) -> DropResult {
    let text = scenario_text(case);
    let mut scenario = match Scenario::parse(&text, "drop matrix", "drop", Path::new(".")) {
        Ok(s) => s,
        Err(e) => {
            return DropResult {
                case: case.clone(),
                outcome: "failed",
                detail: Some(e.to_string()),
                duration: 0.0,
                events: 0,
                impacts: 0,
                max_complementarity_residual: 0.0,
                energy_residual: 0.0,
                max_stop_violation: 0.0,
                painleve_releases: 0,
                wall_time: 0.0,
            };
        }
    };
    let mut counter = Counter::default();
    let (summary, error) = scenario.run(&mut counter);
    let energy = summary.energy_balance_residual.abs() / summary.energy_start.abs().max(1e-12);
    let (outcome, detail) = match (&error, summary.crashed) {
        (None, _) => ("completed", None),
        (Some(e), true) => ("crashed", Some(e.to_string())),
        (Some(e), false) => ("failed", Some(e.to_string())),
    };
    let finite = summary.energy_end.is_finite() && energy.is_finite();
    DropResult {
        case: case.clone(),
        outcome: if finite { outcome } else { "failed" },
        detail,
        duration: summary.duration,
        events: counter.events,
        impacts: counter.impacts,
        max_complementarity_residual: summary.max_complementarity_residual,
        energy_residual: if finite { energy } else { f64::INFINITY },
        max_stop_violation: summary.max_stop_violation,
        painleve_releases: summary.painleve_releases,
        wall_time: summary.wall_time,
    }
}

/// Runs every case in parallel.
pub fn run_all(cases: &[DropCase]) -> Vec<DropResult> {
    cases.par_iter().map(run).collect()
}

/// The table a terminal shows: one line per run.
pub fn table(results: &[DropResult]) -> String {
    let mut text = format!(
        "{:>5} {:<10} {:<7} {:<10} {:>5} {:<12} {:<9} {:>6} {:>8} {:>10} {:>10} {:>10}  detail\n",
        "H (m)",
        "ground",
        "ctrl",
        "posture",
        "incl",
        "friction",
        "outcome",
        "events",
        "t (s)",
        "compl.",
        "energy",
        "stop (rad)"
    );
    for r in results {
        let c = &r.case;
        text += &format!(
            "{:>5} {:<10} {:<7} {:<10} {:>5} {:<12} {:<9} {:>6} {:>8.3} {:>10.1e} {:>10.1e} {:>10.1e}  {}\n",
            c.height,
            c.ground,
            c.controller,
            c.posture,
            c.inclination,
            c.friction,
            r.outcome,
            r.events,
            r.duration,
            r.max_complementarity_residual,
            r.energy_residual,
            r.max_stop_violation,
            r.detail.as_deref().unwrap_or("")
        );
    }
    text
}

/// Counts by outcome, and the worst figures.
pub fn totals(results: &[DropResult]) -> String {
    let count = |o: &str| results.iter().filter(|r| r.outcome == o).count();
    let worst = |f: &dyn Fn(&DropResult) -> f64| results.iter().map(f).fold(0.0, f64::max);
    format!(
        "{} runs: {} completed, {} crashed, {} failed; largest complementarity residual {:.1e}, largest relative energy residual {:.1e}, largest stop violation {:.1e} rad, Painlevé releases {} (in {} runs), most events {}",
        results.len(),
        count("completed"),
        count("crashed"),
        count("failed"),
        worst(&|r| r.max_complementarity_residual),
        worst(&|r| r.energy_residual),
        worst(&|r| r.max_stop_violation),
        results.iter().map(|r| r.painleve_releases).sum::<usize>(),
        results.iter().filter(|r| r.painleve_releases > 0).count(),
        results.iter().map(|r| r.events).max().unwrap_or(0)
    )
}

/// Writes `drops.txt` (the table and totals) and `drops.json` into `dir`.
pub fn write(results: &[DropResult], dir: &Path) -> Result<(), ProductError> {
    std::fs::create_dir_all(dir).map_err(file(dir))?;
    let w = |name: &str, text: String| {
        std::fs::write(dir.join(name), text).map_err(file(&dir.join(name)))
    };
    w("drops.txt", table(results) + "\n" + &totals(results) + "\n")?;
    w(
        "drops.json",
        serde_json::to_string_pretty(results).expect("serializes"),
    )
}
