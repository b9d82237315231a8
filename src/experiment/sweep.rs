//! `land sweep`: the landing scenarios over a range of fall heights, in
//! parallel (rayon) with a progress bar, so a user sees where landing
//! succeeds: settle time, peak normal force (BW) and peak in-joint impulse
//! versus height, as a CSV table and a figure.

use std::path::Path;

use catland_runtime::plan::prelanding::PreLandingResult;
use catland_runtime::sim::record::Recorder;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::experiment::error::{ProductError, file};
use crate::experiment::figures::{Figure, Line, LineKind, Panel, write_figure};
use crate::experiment::{Landing, measure};
use crate::scenario::{InitialSpec, Scenario, ScenarioSpec};

/// One point of the sweep.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SweepPoint {
    pub scenario: String,
    pub surface: String,
    /// The semi-flat solve: `constrained` or `paper` (`—` for other controllers).
    pub solver: String,
    /// `landed`, `crashed`, `tipped_over`, `not_settled` or `failed`.
    pub outcome: String,
    /// Fall height H, m (contact speed √(2 g H)).
    pub height: f64,
    pub completed: bool,
    /// Why it stopped early (crash point and time, chattering, …).
    pub failure: Option<String>,
    /// From the first touchdown, s; `None` if it never settled.
    pub settle_time: Option<f64>,
    pub peak_normal_force_bw: f64,
    /// Largest |P| of an in-joint impulse over all impacts, N·s.
    pub peak_joint_impulse: f64,
    /// Its joint.
    pub peak_joint: String,
    /// Largest harmful (perpendicular to the child link) in-joint impulse
    /// over all impacts, N·s.
    pub peak_harmful_impulse: f64,
    /// Kinetic energy the impacts took, J.
    pub impact_dissipated: f64,
}

/// Which semi-flat solve a spec uses, for the table.
fn solver_name(spec: &ScenarioSpec) -> String {
    use catland_runtime::control::semiflat::Solver;
    match &spec.controller {
        crate::scenario::ControllerSpec::SemiFlat { config, .. } => match config.solver {
            Solver::Constrained(_) => "constrained".into(),
            Solver::Paper => "paper".into(),
        },
        _ => "—".into(),
    }
}

/// The spec with the paper's semi-flat solve instead of the constrained one
/// (`None` when it has no semi-flat controller or already uses the paper's).
pub fn with_paper_solver(spec: &ScenarioSpec) -> Option<ScenarioSpec> {
    use catland_runtime::control::semiflat::Solver;
    let mut spec = spec.clone();
    match &mut spec.controller {
        crate::scenario::ControllerSpec::SemiFlat { config, .. }
            if config.solver != Solver::Paper =>
        {
            config.solver = Solver::Paper;
            Some(spec)
        }
        _ => None,
    }
}

/// The spec with the fall height changed: the contact speed of a `Drop`,
/// the height of a `PreLanding`.
pub fn at_height(spec: &ScenarioSpec, height: f64, gravity: f64) -> ScenarioSpec {
    let mut spec = spec.clone();
    match &mut spec.initial {
        InitialSpec::Drop { velocity, .. } => velocity.1 = -(2.0 * gravity * height).sqrt(),
        InitialSpec::PreLanding(p) => p.height = height,
        InitialSpec::State { .. } => {}
    }
    spec
}

fn simulate(mut scenario: Scenario, height: f64, solver: String) -> SweepPoint {
    let mut rec = Recorder::default();
    let (summary, error) = scenario.run(&mut rec);
    let info = scenario.model.info();
    let tips = scenario.tip_names();
    let weight = info.weight();
    let name = scenario.name.clone();
    let landing = Landing {
        failure: error.map(|e| e.to_string()),
        summary,
        samples: rec.samples,
        events: rec.events,
        dir: Default::default(),
        scenario,
    };
    let m = measure(&landing, &tips, weight);
    let (peak_joint, peak_joint_impulse) = landing
        .events
        .iter()
        .filter_map(|e| e.impact.as_ref())
        .flat_map(|i| i.joint_impulses.iter())
        .map(|j| (j.joint.clone(), j.x.hypot(j.y)))
        .fold((String::new(), 0.0), |a, b| if b.1 > a.1 { b } else { a });
    let impacts = landing.events.iter().filter_map(|e| e.impact.as_ref());
    let peak_harmful_impulse = impacts
        .clone()
        .flat_map(|i| i.joint_impulses.iter())
        .map(|j| j.perpendicular.abs())
        .fold(0.0, f64::max);
    let impact_dissipated = impacts
        .map(|i| i.kinetic_energy_before - i.kinetic_energy_after)
        .sum();
    SweepPoint {
        scenario: name,
        surface: landing.surface().to_string(),
        solver,
        outcome: landing.summary.outcome.name().to_string(),
        peak_harmful_impulse,
        impact_dissipated,
        height,
        completed: landing.failure.is_none(),
        settle_time: if landing.failure.is_none() {
            m.settling
        } else {
            None
        },
        failure: landing.failure,
        peak_normal_force_bw: m.peak_normal.iter().map(|(_, f)| *f).fold(0.0, f64::max),
        peak_joint_impulse,
        peak_joint,
    }
}

/// Runs every (scenario, height) pair in parallel; `specs` are (name, spec).
/// Both semi-flat solves run side by side from the same pre-landing: it is
/// searched once per (scenario, height), since the solve is not one of its
/// inputs.
pub fn sweep(
    specs: &[(String, ScenarioSpec)],
    heights: &[f64],
    base: &Path,
    progress: bool,
) -> Result<Vec<SweepPoint>, ProductError> {
    sweep_reusing(specs, &[], heights, base, progress)
}

/// [`sweep`], given the pre-landing already searched for some specs at
/// their own height (`searched[i]` for `specs[i]`; missing or `None`: not
/// searched): a sweep height equal to that height takes it instead of
/// searching again (`land sweep` has searched each scenario it loaded).
pub fn sweep_reusing(
    specs: &[(String, ScenarioSpec)],
    searched: &[Option<PreLandingResult>],
    heights: &[f64],
    base: &Path,
    progress: bool,
) -> Result<Vec<SweepPoint>, ProductError> {
    let mut jobs = Vec::new();
    for (i, (name, spec)) in specs.iter().enumerate() {
        let own = match &spec.initial {
            InitialSpec::PreLanding(p) => Some(p.height),
            _ => None,
        };
        let gravity = crate::generated_model(&spec.model)
            .ok_or_else(|| ProductError::Scenario {
                name: name.clone(),
                field: "model".into(),
                message: format!(
                    "unknown model `{}`; compiled models: {}",
                    spec.model,
                    crate::models::MODEL_NAMES.join(", ")
                ),
            })?
            .info()
            .gravity;
        for &h in heights {
            let variants: Vec<ScenarioSpec> = std::iter::once(spec.clone())
                .chain(with_paper_solver(spec))
                .map(|s| at_height(&s, h, gravity))
                .collect();
            let known = match searched.get(i) {
                Some(Some(result)) if own == Some(h) => Some(result.clone()),
                _ => None,
            };
            jobs.push((name.clone(), variants, h, known));
        }
    }
    let landings: usize = jobs.iter().map(|(_, v, _, _)| v.len()).sum();
    let bar = if progress {
        ProgressBar::new(landings as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} landings {elapsed}")
            .expect("a valid template"),
    );
    let points: Result<Vec<Vec<SweepPoint>>, ProductError> = jobs
        .into_par_iter()
        .map(|(name, variants, h, mut known)| {
            let mut points = Vec::new();
            for spec in variants {
                let solver = solver_name(&spec);
                let scenario = Scenario::from_spec_with_prelanding(spec, &name, base, known.take())
                    .map_err(|(field, message)| ProductError::Scenario {
                        name: format!("{name} at H = {h} m"),
                        field,
                        message,
                    })?;
                known = scenario.prelanding.clone();
                points.push(simulate(scenario, h, solver));
                bar.inc(1);
            }
            Ok(points)
        })
        .collect();
    bar.finish_and_clear();
    let mut points: Vec<SweepPoint> = points?.into_iter().flatten().collect();
    points.sort_by(|a, b| {
        (&a.scenario, &a.solver, a.height)
            .partial_cmp(&(&b.scenario, &b.solver, b.height))
            .expect("finite")
    });
    Ok(points)
}

/// The table as CSV.
pub fn csv(points: &[SweepPoint]) -> String {
    let mut s = String::from(
        "scenario,surface,solver,height_m,outcome,completed,settle_time_s,peak_normal_force_bw,peak_joint_impulse_ns,peak_joint,peak_harmful_impulse_ns,impact_dissipated_j,failure\n",
    );
    for p in points {
        s += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},\"{}\"\n",
            p.scenario,
            p.surface,
            p.solver,
            p.height,
            p.outcome,
            p.completed,
            p.settle_time.map_or(String::new(), |t| t.to_string()),
            p.peak_normal_force_bw,
            p.peak_joint_impulse,
            p.peak_joint,
            p.peak_harmful_impulse,
            p.impact_dissipated,
            p.failure.clone().unwrap_or_default().replace('"', "'")
        );
    }
    s
}

/// The figure: settle time, peak normal force and peak in-joint impulse
/// versus height, one line per surface (x axis: height in m).
pub fn figure(points: &[SweepPoint]) -> Figure {
    // One line per (scenario, solve): the constrained solve red (rigid) or
    // blue (deformable), the paper's orange.
    let mut series: Vec<(String, String, String)> = Vec::new();
    for p in points {
        let key = (p.scenario.clone(), p.solver.clone(), p.surface.clone());
        if !series.contains(&key) {
            series.push(key);
        }
    }
    let line = |(scenario, solver, surface): &(String, String, String),
                f: &dyn Fn(&SweepPoint) -> f64| Line {
        label: format!("{scenario}, {solver}"),
        kind: match (surface.as_str(), solver.as_str()) {
            (_, "paper") => LineKind::RigidRearFirst,
            ("rigid", _) => LineKind::Rigid,
            _ => LineKind::Deformable,
        },
        points: points
            .iter()
            .filter(|p| &p.scenario == scenario && &p.solver == solver)
            .map(|p| (p.height, f(p)))
            .collect(),
    };
    let panel = |title: &str, unit: &str, f: &dyn Fn(&SweepPoint) -> f64| Panel {
        title: title.to_string(),
        y_label: unit.to_string(),
        lines: series.iter().map(|s| line(s, f)).collect(),
    };
    Figure {
        name: "sweep".into(),
        title: "Landing versus fall height".into(),
        x_label: "fall height H (m)".into(),
        panels: vec![
            panel("landed (1) or not (0)", "", &|p| {
                if p.outcome == "landed" { 1.0 } else { 0.0 }
            }),
            panel("settle time (NaN: did not settle)", "s", &|p| {
                p.settle_time.unwrap_or(f64::NAN)
            }),
            panel("peak normal force", "BW", &|p| p.peak_normal_force_bw),
            panel("peak harmful in-joint impulse", "N·s", &|p| {
                p.peak_harmful_impulse
            }),
            panel("kinetic energy the impacts took", "J", &|p| {
                p.impact_dissipated
            }),
        ],
    }
}

/// Writes `sweep.csv`, `sweep.json`, `sweep.png` and `sweep.svg` into `dir`.
pub fn write(points: &[SweepPoint], dir: &Path) -> Result<(), ProductError> {
    std::fs::create_dir_all(dir).map_err(file(dir))?;
    let w = |name: &str, text: String| {
        std::fs::write(dir.join(name), text).map_err(file(&dir.join(name)))
    };
    w("sweep.csv", csv(points))?;
    w(
        "sweep.json",
        serde_json::to_string_pretty(points).expect("serializes"),
    )?;
    write_figure(&figure(points), dir)?;
    Ok(())
}
