//! The paper's experiment end to end (`land` with no subcommand): run the
//! landing scenarios, write each surface's files, the figures, the
//! animation and the report, and compare with the paper (SPEC.md §8).

pub mod animation;
pub mod drops;
pub mod error;
pub mod figures;
pub mod lower_falls;
pub mod lzw;
pub mod posture_scan;
pub mod report_html;
pub mod sweep;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use catland_runtime::sim::outcome::Outcome;
use catland_runtime::sim::record::{Event, Observer, Recorder, Sample, Summary};

use crate::experiment::animation::{Clip, write_gif};
use crate::experiment::error::{ProductError, file};
use crate::experiment::figures::{
    Figure, Line, LineKind, Panel, Run, landing_figures, write_figure,
};
use crate::experiment::lower_falls::{DeformableBound, highest_landing};
use crate::experiment::report_html::{Row, write_report};
use crate::scenario::Scenario;
use crate::scenario::output::RunFiles;

/// The paper's scenarios, built in so that `land` runs from anywhere: the
/// landing on rigid ground (ours: both pairs at once), the same fall in the
/// paper's order (rear pair first, its pre-landing search and goal sets)
/// beside it, and the deformable ground.
pub const PAPER_SCENARIOS: [(&str, &str); 3] = [
    (
        "paper_rigid",
        include_str!("../../scenarios/paper_rigid.ron"),
    ),
    (
        "paper_rigid_rear_first",
        include_str!("../../scenarios/paper_rigid_rear_first.ron"),
    ),
    (
        "paper_deformable",
        include_str!("../../scenarios/paper_deformable.ron"),
    ),
];

/// The built-in paper scenarios, validated (their pre-landing searches
/// at once).
pub fn paper_scenarios() -> Result<Vec<Scenario>, crate::scenario::ScenarioError> {
    use rayon::prelude::*;
    paper_scenario_loads()
        .into_par_iter()
        .map(|load| (load.build)())
        .collect()
}

/// A scenario to run, built (its pre-landing searched) as the run's first
/// step: [`run_loading`] runs each as soon as it is built.
pub struct Load {
    /// Whether building it searches a pre-landing (the slow part of a
    /// build): the loads that do not are started first. Only an order:
    /// a wrong hint costs time, not results.
    pub searches: bool,
    pub build: Box<dyn FnOnce() -> Result<Scenario, crate::scenario::ScenarioError> + Send>,
}

impl Load {
    /// A scenario already built.
    pub fn built(scenario: Scenario) -> Self {
        Load {
            searches: false,
            build: Box::new(move || Ok(scenario)),
        }
    }
}

/// The built-in paper scenarios, to be built by [`run_loading`].
pub fn paper_scenario_loads() -> Vec<Load> {
    PAPER_SCENARIOS
        .iter()
        .map(|&(name, text)| Load {
            // The built-in files start from a search exactly when their
            // `initial` is a `PreLanding(..)`.
            searches: text.contains("PreLanding("),
            build: Box::new(move || {
                Scenario::parse(
                    text,
                    &format!("scenarios/{name}.ron"),
                    name,
                    Path::new("scenarios"),
                )
            }),
        })
        .collect()
}

/// Writes the files and keeps everything in memory for the figures.
struct Tee<'a> {
    files: &'a mut RunFiles,
    recorder: &'a mut Recorder,
}

impl Observer for Tee<'_> {
    fn sample(&mut self, s: &Sample) -> std::io::Result<()> {
        self.recorder.sample(s)?;
        self.files.sample(s)
    }
    fn event(&mut self, e: &Event) -> std::io::Result<()> {
        self.recorder.event(e)?;
        self.files.event(e)
    }
}

/// One landing, simulated.
pub struct Landing {
    pub scenario: Scenario,
    pub summary: Summary,
    pub failure: Option<String>,
    pub samples: Vec<Sample>,
    pub events: Vec<Event>,
    pub dir: PathBuf,
}

impl Landing {
    pub fn surface(&self) -> &str {
        &self.summary.surface
    }
}

/// Simulates `scenario`, writing its files into `dir`.
pub fn land(mut scenario: Scenario, dir: &Path) -> std::io::Result<Landing> {
    let mut files = RunFiles::create(dir, scenario.model.info(), &scenario.config.tips)?;
    let mut recorder = Recorder::default();
    let (summary, error) = scenario.run(&mut Tee {
        files: &mut files,
        recorder: &mut recorder,
    });
    files.finish(&scenario, &summary)?;
    if let Some(p) = &scenario.prelanding {
        let text = serde_json::to_string_pretty(p).expect("serializes");
        std::fs::write(dir.join("prelanding.json"), text + "\n")?;
    }
    Ok(Landing {
        scenario,
        failure: error.map(|e| e.to_string()),
        summary,
        samples: recorder.samples,
        events: recorder.events,
        dir: dir.to_path_buf(),
    })
}

/// Figures a landing yields, in our terms, for the comparison table.
#[derive(Clone, Debug, Default)]
pub struct Measured {
    /// Tip velocity at the first touchdown [vx, vy], m/s.
    pub touchdown_velocity: Option<[f64; 2]>,
    /// The first impact's contact impulse [x, y], N·s.
    pub first_impulse: Option<[f64; 2]>,
    /// Largest in-joint impulses of the first impact: (joint, |P|), two.
    pub largest_joint_impulses: Vec<(String, f64)>,
    /// From the first touchdown to the second tip's touchdown, s.
    pub single_contact: Option<f64>,
    /// First time after which the COM stays slower than 0.05 m/s and
    /// accelerates less than 0.1 m/s², measured from the first touchdown, s.
    pub settling: Option<f64>,
    /// Peak normal force per tip, BW.
    pub peak_normal: Vec<(String, f64)>,
}

/// Reads the comparison figures off a landing's events and samples.
pub fn measure(landing: &Landing, tips: &[&str], weight: f64) -> Measured {
    let touchdowns: Vec<&Event> = landing
        .events
        .iter()
        .filter(|e| e.kind == "touchdown")
        .collect();
    let first = touchdowns.first();
    let mut m = Measured {
        touchdown_velocity: first.map(|e| {
            [
                e.values.get("tangential_speed").copied().unwrap_or(0.0),
                -e.values.get("normal_speed").copied().unwrap_or(0.0),
            ]
        }),
        ..Measured::default()
    };
    if let Some(impact) = landing.events.iter().find_map(|e| e.impact.as_ref()) {
        m.first_impulse = impact.contact_impulses.first().map(|(_, r)| *r);
        let mut joints: Vec<(String, f64)> = impact
            .joint_impulses
            .iter()
            .map(|j| (j.joint.clone(), j.x.hypot(j.y)))
            .collect();
        joints.sort_by(|a, b| b.1.total_cmp(&a.1));
        joints.truncate(2);
        m.largest_joint_impulses = joints;
    }
    if let Some(first) = first {
        m.single_contact = touchdowns
            .iter()
            .find(|e| e.subject != first.subject)
            .map(|e| e.t - first.t);
        let calm = |s: &Sample| {
            s.com_velocity[0].hypot(s.com_velocity[1]) < 0.05
                && s.com_acceleration[0].hypot(s.com_acceleration[1]) < 0.1
        };
        let last_restless = landing.samples.iter().rposition(|s| !calm(s));
        m.settling = match last_restless {
            Some(i) if i + 1 < landing.samples.len() => Some(landing.samples[i + 1].t - first.t),
            Some(_) => None,
            None => Some(0.0),
        };
    }
    m.peak_normal = tips
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let peak = landing
                .samples
                .iter()
                .map(|s| s.contact_force[i][1])
                .fold(0.0, f64::max);
            (t.to_string(), peak / weight)
        })
        .collect();
    m
}

fn fmt_opt(v: Option<f64>, unit: &str) -> String {
    v.map_or("—".into(), |v| format!("{v:.4} {unit}"))
}

fn ratio(ours: Option<f64>, paper: f64) -> String {
    ours.map_or("—".into(), |o| format!("{:.2}", o / paper))
}

/// Rows of SPEC.md §8 beside ours, for each landing.
pub fn comparison(landings: &[(&Landing, Measured)]) -> Vec<Row> {
    let mut rows = Vec::new();
    for (landing, m) in landings {
        let surface = landing.surface();
        let run = format!("{} ({surface})", landing.scenario.name);
        let (paper_single, paper_settle) = if surface == "rigid" {
            (0.1216, 0.8)
        } else {
            (0.1280, 1.05)
        };
        rows.push(Row {
            quantity: format!("single-contact duration, {run}"),
            paper: format!("{paper_single} s"),
            ours: fmt_opt(m.single_contact, "s"),
            ratio: ratio(m.single_contact, paper_single),
        });
        rows.push(Row {
            quantity: format!("settling time, {run}"),
            paper: format!("{paper_settle} s"),
            ours: fmt_opt(m.settling, "s"),
            ratio: ratio(m.settling, paper_settle),
        });
        for (tip, peak) in &m.peak_normal {
            let paper = match (surface, tip.as_str()) {
                ("rigid", "rear_tip") => Some(10.0),
                ("rigid", "front_tip") => Some(2.0),
                ("deformable", "rear_tip" | "front_tip") => Some(1.01),
                _ => None,
            };
            rows.push(Row {
                quantity: format!("peak normal force, {tip}, {run}"),
                paper: paper.map_or("—".into(), |p| format!("{p} BW")),
                ours: format!("{peak:.3} BW"),
                ratio: paper.map_or("—".into(), |p| format!("{:.2}", peak / p)),
            });
        }
        if let (Some(p), "rigid") = (&landing.scenario.prelanding, surface) {
            let o = &p.optimum;
            rows.push(Row {
                quantity: format!("front-body inclination at contact, {run}"),
                paper: "46.9°".into(),
                ours: format!("{:.2}°", o.inclination.to_degrees()),
                ratio: format!("{:.2}", o.inclination.to_degrees() / 46.9),
            });
            let info = landing.scenario.model.info();
            let speeds: Vec<String> = info
                .joints
                .iter()
                .map(|j| format!("{:.2}", o.qd_minus[j.coordinate]))
                .collect();
            rows.push(Row {
                quantity: format!("pre-impact joint speeds, {run}"),
                paper: "[6.2, 6.2, 6.2, −6.2, 6.2] rad/s".into(),
                ours: format!("[{}] rad/s", speeds.join(", ")),
                ratio: "—".into(),
            });
            rows.push(Row {
                quantity: format!("dropped pre-landing goals, {run}"),
                paper: "—".into(),
                ours: if o.dropped_goals.is_empty() {
                    "none".into()
                } else {
                    o.dropped_goals.join(", ")
                },
                ratio: "—".into(),
            });
        }
        if surface == "rigid" {
            if let Some(v) = m.touchdown_velocity {
                rows.push(Row {
                    quantity: format!("tip velocity at contact, {run}"),
                    paper: "[0.63, −9.84] m/s".into(),
                    ours: format!("[{:.3}, {:.3}] m/s", v[0], v[1]),
                    ratio: format!("{:.2}", v[1] / -9.84),
                });
            }
            if let Some(r) = m.first_impulse {
                rows.push(Row {
                    quantity: format!("contact impulse, {run}"),
                    paper: "[2.47e-2, 3.39e-1] N·s".into(),
                    ours: format!("[{:.3e}, {:.3e}] N·s", r[0], r[1]),
                    ratio: format!("{:.2}", r[1] / 0.339),
                });
            }
            let largest: Vec<String> = m
                .largest_joint_impulses
                .iter()
                .map(|(j, p)| format!("{j} {p:.3}"))
                .collect();
            rows.push(Row {
                quantity: format!("largest in-joint impulses, {run}"),
                paper: "hip–rear thigh 0.353, chest–hip 0.342 N·s".into(),
                ours: format!("{} N·s", largest.join(", ")),
                ratio: m
                    .largest_joint_impulses
                    .first()
                    .map_or("—".into(), |(_, p)| format!("{:.2}", p / 0.353)),
            });
        }
    }
    rows
}

/// The table as text for the terminal.
pub fn table_text(rows: &[Row]) -> String {
    let w = |f: &dyn Fn(&Row) -> &str, h: &str| {
        rows.iter()
            .map(|r| f(r).chars().count())
            .chain([h.chars().count()])
            .max()
            .unwrap_or(0)
    };
    let (a, b, c) = (
        w(&|r| &r.quantity, "quantity"),
        w(&|r| &r.paper, "paper"),
        w(&|r| &r.ours, "ours"),
    );
    let line = |q: &str, p: &str, o: &str, r: &str| format!("{q:<a$}  {p:<b$}  {o:<c$}  {r}\n");
    let mut s = line("quantity", "paper", "ours", "ours/paper");
    for r in rows {
        s += &line(&r.quantity, &r.paper, &r.ours, &r.ratio);
    }
    s
}

/// How a landing is drawn: rigid red, deformable blue (light blue when it
/// does not land: the 5 m fall beside the highest that lands), the rigid
/// run in the paper's touchdown order (its pre-landing touches with one
/// foot) orange.
pub fn line_kind(l: &Landing) -> LineKind {
    let rear_first = l
        .scenario
        .prelanding
        .as_ref()
        .is_some_and(|p| p.search.as_ref().is_none_or(|s| s.impulses.len() == 1));
    match (l.surface() == "rigid", rear_first) {
        (true, true) => LineKind::RigidRearFirst,
        (true, false) => LineKind::Rigid,
        _ if l.summary.outcome.is_landed() => LineKind::Deformable,
        _ => LineKind::DeformableNotLanded,
    }
}

/// Figures, animation and report of the landings, into `out`.
pub fn write_products(
    out: &Path,
    landings: &[&Landing],
    rows: &[Row],
    notes: &[(String, String)],
) -> Result<Vec<PathBuf>, ProductError> {
    let first = landings
        .first()
        .ok_or(ProductError::Nothing("no landing to report"))?;
    let info = first.scenario.model.info();
    let tips = first.scenario.tip_names();
    let kind = |l: &Landing| line_kind(l);
    let runs: Vec<Run> = landings
        .iter()
        .map(|l| Run {
            kind: kind(l),
            label: format!("{}: {}", l.scenario.name, l.summary.outcome.name()),
            samples: &l.samples,
        })
        .collect();
    let figures_dir = out.join("figures");
    std::fs::create_dir_all(&figures_dir).map_err(file(&figures_dir))?;
    let mut written = Vec::new();
    let mut pngs = Vec::new();
    let mut figures = landing_figures(info, &tips, info.weight(), &runs);
    figures.extend(prelanding_figure(landings));
    // The figures and the animation are independent: drawn at once.
    let gif = out.join("landing.gif");
    let clips = clips(landings);
    let model = first.scenario.model.as_ref();
    let force_scale = 0.2 / info.weight();
    let (drawn, animated) = rayon::join(
        || {
            use rayon::prelude::*;
            figures
                .par_iter()
                .map(|f| write_figure(f, &figures_dir).map(|files| (f.title.clone(), files)))
                .collect::<Result<Vec<_>, ProductError>>()
        },
        || write_gif(&gif, model, &clips, 0.02, 40, force_scale),
    );
    for (title, [png, svg]) in drawn? {
        pngs.push((title, png.clone()));
        written.extend([png, svg]);
    }
    animated?;
    written.push(gif.clone());
    let report = out.join("report.html");
    let figures: Vec<(String, &Path)> =
        pngs.iter().map(|(c, p)| (c.clone(), p.as_path())).collect();
    write_report(
        &report,
        "catland: the cat landing experiment",
        rows,
        notes,
        &figures,
        Some(&gif),
    )?;
    written.push(report);
    Ok(written)
}

/// The pre-landing's cost curve over the inclinations it tried (the
/// first landing whose search scanned them), as a figure.
fn prelanding_figure(landings: &[&Landing]) -> Option<Figure> {
    let p = landings
        .iter()
        .filter_map(|l| l.scenario.prelanding.as_ref())
        .find(|p| !p.cost_curve.is_empty())?;
    let feasible: Vec<_> = p.cost_curve.iter().filter(|c| c.feasible).collect();
    let line = |f: &dyn Fn(&catland_runtime::plan::prelanding::CostTerms) -> f64| Line {
        label: "pre-landing".into(),
        kind: LineKind::Rigid,
        points: feasible
            .iter()
            .map(|c| (c.inclination.to_degrees(), f(&c.terms)))
            .collect(),
    };
    let panel =
        |title: &str,
         unit: &str,
         f: &dyn Fn(&catland_runtime::plan::prelanding::CostTerms) -> f64| Panel {
            title: title.into(),
            y_label: unit.into(),
            lines: vec![line(f)],
        };
    Some(Figure {
        name: "prelanding_cost".into(),
        title: format!(
            "Pre-landing cost (feasible inclinations; optimum {:.2}°)",
            p.optimum.inclination.to_degrees()
        ),
        x_label: "front-body inclination (deg)".into(),
        panels: vec![
            panel("weighted cost", "", &|t| t.cost),
            panel("stability index", "", &|t| t.stability_index),
            panel("tip speed", "m/s", &|t| t.tip_speed),
            panel("harmful in-joint impulse", "N·s", &|t| t.harmful_impulse),
        ],
    })
}

/// How long the animation goes on showing a landing after it settled, s
/// (the figures show the whole run).
pub const ANIMATED_AFTER_SETTLING: f64 = 0.3;

/// The animation's clips, longest first, each until
/// [`ANIMATED_AFTER_SETTLING`] after it settled: the panels still moving in a
/// frame are then side by side, and the frame's changed rectangle
/// ([`crate::experiment::animation::write_gif`]) covers only them.
fn clips<'a>(landings: &[&'a Landing]) -> Vec<Clip<'a>> {
    let shown = |l: &'a Landing| -> &'a [Sample] {
        match l.summary.outcome {
            Outcome::Landed { settled_at, .. } | Outcome::TippedOver { settled_at, .. } => {
                let end = settled_at + ANIMATED_AFTER_SETTLING;
                &l.samples[..l.samples.partition_point(|s| s.t <= end + 1e-12)]
            }
            _ => &l.samples,
        }
    };
    let end = |l: &'a Landing| shown(l).last().map_or(0.0, |s| s.t);
    let mut by_length = landings.to_vec();
    by_length.sort_by(|a, b| end(b).total_cmp(&end(a)));
    by_length
        .iter()
        .map(|l| Clip {
            title: format!("{} ({})", l.scenario.name, l.surface()),
            samples: shown(l),
            level: l.scenario.surface.as_ref().map_or(0.0, |s| s.level()),
            color: match line_kind(l) {
                LineKind::Rigid => plotters::style::RED,
                LineKind::Deformable => plotters::style::BLUE,
                LineKind::DeformableNotLanded => crate::experiment::figures::LIGHT_BLUE,
                LineKind::RigidRearFirst => plotters::style::RGBColor(230, 120, 0),
            },
        })
        .collect()
}

/// Which limits acted: saturation, speed-limit and stop events, and the
/// controller's clamps and dropped goals.
pub fn limits_text(l: &Landing) -> String {
    let count = |kind: &str| l.summary.events.get(kind).copied().unwrap_or(0);
    let mut saturated: BTreeMap<&str, usize> = BTreeMap::new();
    for e in l.events.iter().filter(|e| e.kind == "saturation") {
        *saturated.entry(&e.subject).or_default() += 1;
    }
    let mut s = format!(
        "torque saturation events {} ({}), speed limit reached {}, stops reached {}",
        count("saturation"),
        saturated
            .iter()
            .map(|(j, n)| format!("{j} {n}"))
            .collect::<Vec<_>>()
            .join(", "),
        count("speed_limit_reached"),
        count("stop_reached"),
    );
    if let Some(records) = &l.scenario.records {
        let records = records.lock().unwrap_or_else(|e| e.into_inner());
        let dropping = records.iter().filter(|r| !r.dropped.is_empty()).count();
        let clamping = records.iter().filter(|r| !r.clamped.is_empty()).count();
        let unmet = records.iter().filter(|r| !r.unmet.is_empty()).count();
        let failed = records.iter().filter(|r| r.failure.is_some()).count();
        let solver = records.last().map_or("", |r| r.solver);
        s += &format!(
            "; controller ({solver} solve): {} updates, commands clamped in {clamping}, goals dropped in {dropping}, goals unmet in {unmet}",
            records.len()
        );
        if failed > 0 {
            s += &format!(", plans failed in {failed} (the posture held)");
        }
        let held = records.iter().filter(|r| r.stop_held).count();
        if held > 0 {
            s += &format!(", {held} held by the stop signal without a solve");
        }
    }
    s
}

/// What the posture search's robustness stage found, when it ran
/// (`robustness` in the search spec).
pub fn robustness_text(l: &Landing) -> Option<String> {
    let r = l
        .scenario
        .prelanding
        .as_ref()?
        .search
        .as_ref()?
        .robustness
        .as_ref()?;
    let errors = r
        .inclination_errors
        .iter()
        .map(|e| {
            if *e == 0.0 {
                "0°".to_string()
            } else {
                format!("{:+.0}°", e.to_degrees())
            }
        })
        .collect::<Vec<_>>()
        .join(", ");
    Some(match (r.robust, r.chosen_rank) {
        (true, None) => {
            format!("robust to inclination errors of {errors}: the searched optimum survives each")
        }
        (true, Some(rank)) => format!(
            "robust to inclination errors of {errors}: the {} cheapest of {} postures drawn around the optimum (cost {:.0} against the optimum's {:.0}, which fails: {})",
            ordinal(rank + 1),
            r.drawn,
            r.chosen_cost,
            r.optimum_cost,
            r.optimum_failure
        ),
        (false, _) => match r.draws_skipped_above {
            Some(limit) => format!(
                "not robust to inclination errors of {errors}: the optimum fails ({}); no postures drawn around it, the fall being above {limit} m (`draw_up_to`); the optimum kept",
                r.optimum_failure
            ),
            None => format!(
                "not robust to inclination errors of {errors}: the optimum fails ({}) and no touchdown among the {} cheapest of {} postures drawn around it lands from each; the optimum kept",
                r.optimum_failure, r.checked, r.drawn
            ),
        },
    })
}

fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (1, 11) | (2, 12) | (3, 13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

/// One scenario of [`run_loading`]: built, run into `out/<scenario>/`
/// and, when it does not land, run from its lower heights.
fn run_one(load: Load, out: &Path) -> Result<(Landing, Option<(Landing, String)>), ProductError> {
    let scenario = (load.build)().map_err(|e| ProductError::Load(Box::new(e)))?;
    let dir = out.join(&scenario.name);
    let landing = land(scenario, &dir).map_err(file(&dir))?;
    let lower = if landing.summary.outcome.is_landed() {
        None
    } else {
        highest_landing(&landing.scenario, &landing.summary.outcome, out)?
    };
    Ok((landing, lower))
}

/// What [`run`] did.
pub struct Experiment {
    pub landings: Vec<Landing>,
    pub rows: Vec<Row>,
    /// The run's outcome per scenario and the comparison table, for the terminal.
    pub text: String,
    /// Figures, animation and report.
    pub written: Vec<PathBuf>,
}

/// Runs the landing scenarios into `out/<scenario>/` and writes the
/// figures, the animation and the report into `out`.
pub fn run(scenarios: Vec<Scenario>, out: &Path) -> Result<Experiment, ProductError> {
    run_loading(scenarios.into_iter().map(Load::built).collect(), out)
}

/// [`run`] of scenarios still to be built: each is built, run and, when
/// it does not land, run from its lower heights, as one task, so that a
/// scenario without a pre-landing search runs while the others search
/// (those are started first).
pub fn run_loading(scenarios: Vec<Load>, out: &Path) -> Result<Experiment, ProductError> {
    use rayon::prelude::*;
    // The scenarios are independent: all at once (each into its own
    // directory), in their order afterwards.
    let mut order: Vec<(usize, Load)> = scenarios.into_iter().enumerate().collect();
    order.sort_by_key(|(_, load)| load.searches);
    let mut ran: Vec<(usize, Result<_, ProductError>)> = order
        .into_par_iter()
        .with_max_len(1)
        .map(|(i, load)| (i, run_one(load, out)))
        .collect();
    ran.sort_by_key(|(i, _)| *i);
    let ran = ran.into_iter().map(|(_, r)| r);

    let mut landings = Vec::new();
    let mut tried = Vec::new();
    for result in ran {
        let (landing, lower) = result?;
        landings.push(landing);
        if let Some((found, attempts)) = lower {
            tried.push((found.scenario.name.clone(), attempts));
            landings.push(found);
        }
    }
    let first = landings
        .first()
        .ok_or(ProductError::Nothing("no scenario to run"))?;
    let info = first.scenario.model.info();
    let tips = first.scenario.tip_names();
    let weight = info.weight();
    let measured: Vec<_> = landings
        .iter()
        .map(|l| (l, measure(l, &tips, weight)))
        .collect();
    let rows = comparison(&measured);
    let mut notes = Vec::new();
    let mut text = String::new();
    for l in &landings {
        let status = crate::scenario::run::outcome_text(&l.summary.outcome);
        text += &format!(
            "{} ({}): {status}; files in {}\n",
            l.scenario.name,
            l.surface(),
            l.dir.display()
        );
        let limits = limits_text(l);
        text += &format!("  {limits}\n");
        let bound = DeformableBound::of(&l.scenario).map(|b| b.to_string());
        if let Some(b) = &bound {
            text += &format!("  bound: {b}\n");
        }
        let robustness = robustness_text(l);
        if let Some(r) = &robustness {
            text += &format!("  touchdown {r}\n");
        }
        notes.push((
            format!("{} ({})", l.scenario.name, l.surface()),
            format!(
                "{status}. {limits}.{}{}",
                bound.map_or(String::new(), |b| format!(" Bound: {b}.")),
                robustness.map_or(String::new(), |r| format!(" Touchdown {r}."))
            ),
        ));
    }
    for (name, attempts) in &tried {
        text += &format!("{name}: the highest fall that lands; higher: {attempts}\n");
    }
    text += "\n";
    text += &table_text(&rows);
    let written = write_products(out, &landings.iter().collect::<Vec<_>>(), &rows, &notes)?;
    Ok(Experiment {
        landings,
        rows,
        text,
        written,
    })
}
