//! `land`: inspect, check and export models; run the landing experiment.

pub mod check;
pub mod contact;
pub mod interpreted;
pub mod report;
pub mod state;

use std::io::{BufRead, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::cli::contact::{
    Constraints, friction, impact_report, joint_indices, restitution, tip_indices,
};
use crate::cli::interpreted::InterpretedModel;
use crate::cli::report::dynamics_report_with;
use crate::cli::state::{State, StateError};
use crate::experiment;
use crate::scenario::run::run_scenario;
use crate::scenario::{Scenario, ScenarioSpec};
use crate::{generated_model, generated_source, models};
use catland_codegen::compile::load_for_module;
use catland_codegen::{Interpreter, Model};
use catland_runtime::DynModel;
use clap::{Args, Parser, Subcommand};

/// Generated equations of motion and multi-impact landing of planar legged
/// robots (the 7-link cat of "Cat Landing on Rigid and Flexible Surfaces").
///
/// With no subcommand, `land` runs the paper's landing experiment (the
/// pre-landing optimisation, then landings on rigid and deformable ground)
/// and writes the time series, events, summaries, figures, an animation and
/// report.html into --out, printing the comparison with the paper.
#[derive(Parser)]
#[command(name = "land", version, about, long_about)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    experiment: ExperimentArgs,
}

/// The landing experiment (no subcommand): the paper's two surfaces, or
/// the scenarios given.
#[derive(Args)]
struct ExperimentArgs {
    /// Landing scenarios to run instead of the paper's two
    /// (scenarios/paper_rigid.ron and scenarios/paper_deformable.ron,
    /// built into the binary). Repeat for several.
    #[arg(long)]
    scenario: Vec<PathBuf>,
    /// Output directory: one sub-directory per scenario (timeseries.csv,
    /// events.jsonl, summary.json), figures/ (PNG and SVG), landing.gif and
    /// report.html.
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a model file and print its summary: bodies, dof, coordinate
    /// names, total mass and the operation counts of each generated function.
    /// Needs no rebuild; exits non-zero on an invalid file.
    Check {
        /// A model file (RON), e.g. models/cat7.ron.
        file: PathBuf,
    },
    /// Print M̄, d_EOM, point and COM kinematics, momenta and energies at a
    /// state, as one JSON object (one per line with --states).
    Dynamics(DynamicsArgs),
    /// Solve a Newtonian impact (paper Eq. 3) at q with q̇⁻, the named tips
    /// closing and the named joints hitting their nearest stop; print q̇⁺,
    /// the contact impulses and the in-joint impulses (paper Eq. 4/8) as JSON.
    Impact(ImpactArgs),
    /// Print the model as URDF (floating base as prismatic x, prismatic y and
    /// continuous theta joints). URDF has no gravity: load it with (0, -g, 0).
    Urdf {
        #[command(flatten)]
        source: ModelSource,
        /// Write to this file instead of standard output.
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
    /// List the models compiled into this binary.
    Models,
    /// Run the landing scenarios over fall heights in parallel and write
    /// sweep.csv, sweep.json and sweep.png/svg: settle time, peak normal
    /// force (BW) and peak in-joint impulse versus height, per surface.
    Sweep {
        /// Fall heights, m, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "0.25,0.5,1,2,3,4,5")]
        heights: Vec<f64>,
        /// Scenarios (with a `Drop` initial state at the contact instant);
        /// default: the paper's two.
        #[arg(long)]
        scenario: Vec<PathBuf>,
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
    },
    /// A seeded random scan of a `Drop` scenario's touchdown posture (every
    /// joint and the inclination within --spread of the scenario's, inside
    /// the joint limits) over fall heights, in parallel; writes scan.csv and
    /// scan.json and prints the outcomes per height and the best postures.
    Scan {
        /// A scenario file with a `Drop` initial state, e.g.
        /// scenarios/paper_deformable.ron.
        #[arg(long)]
        scenario: PathBuf,
        /// Fall heights, m, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        heights: Vec<f64>,
        /// Postures drawn besides the scenario's own.
        #[arg(long, default_value_t = 200)]
        samples: usize,
        /// The generator's seed (the same seed draws the same postures).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Largest change of each joint angle and of the inclination,
        /// degrees, in (0, 180].
        #[arg(long, default_value_t = 30.0)]
        spread: f64,
        /// Output directory for scan.csv and scan.json (created if missing).
        #[arg(long, default_value = "out/scan")]
        out: PathBuf,
    },
    /// The simulator's drop matrix: cat7 from rest over fall heights × both
    /// grounds × {Hold, Passive} × 3 postures × 5 inclinations × 3 friction
    /// coefficients, in parallel; writes drops.txt and drops.json. Exits
    /// non-zero if any run fails (chatter, solver error, non-finite state)
    /// or its energy balance misses 1e-6 of its initial energy, or a joint passes a stop by more than 1e-6 rad.
    Drops {
        /// Only these fall heights, m (default: 0.01,0.02,0.05,0.1,0.3,1,2,5).
        #[arg(long, value_delimiter = ',')]
        heights: Vec<f64>,
        /// The motors' speed limit: the paper's switching constraint, or
        /// the torque–speed envelope.
        #[arg(long, value_enum, default_value = "constraint")]
        speed_limit: SpeedLimitArg,
        /// The integrator's error norm (`integrator.error_norm`): every
        /// speed alike, or the speeds weighed by inertia (README,
        /// *The speeds' error norm*).
        #[arg(long, value_enum, default_value = "uniform")]
        error_norm: ErrorNormArg,
        #[arg(long, default_value = "out/drops")]
        out: PathBuf,
    },
    /// Run a scenario file: writes timeseries.csv, events.jsonl and
    /// summary.json to DIR. A failed run (crash, singular system,
    /// non-finite state) exits non-zero and keeps the files up to the failure.
    Simulate {
        /// A scenario file (RON), e.g. scenarios/drop_rigid.ron.
        #[arg(long)]
        scenario: PathBuf,
        /// Output directory (created if missing).
        #[arg(long, default_value = "out/simulate")]
        out: PathBuf,
    },
}

#[derive(Args)]
struct ModelSource {
    /// A model compiled into this binary (from models/NAME.ron).
    #[arg(long, conflicts_with = "file")]
    model: Option<String>,
    /// A model file, read at run time.
    #[arg(long)]
    file: Option<PathBuf>,
}

/// The model `land dynamics` and `land impact` evaluate.
#[derive(Args)]
struct EvaluatedModel {
    /// Generated model to evaluate (default: cat7).
    #[arg(long, conflicts_with = "file")]
    model: Option<String>,
    /// Model file to evaluate with the interpreter (requires --interpreted).
    #[arg(long, requires = "interpreted")]
    file: Option<PathBuf>,
    /// Evaluate the expression DAG at run time instead of the generated code.
    #[arg(long, requires = "file")]
    interpreted: bool,
}

#[derive(Args)]
struct DynamicsArgs {
    #[command(flatten)]
    source: EvaluatedModel,
    /// Generalized coordinates, comma-separated, in the model's order.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required_unless_present = "states",
        conflicts_with = "states"
    )]
    q: Option<Vec<f64>>,
    /// Generalized velocities, comma-separated (default: zeros).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "states"
    )]
    qd: Option<Vec<f64>>,
    /// JSON-lines file of {"q": [...], "qd": [...]}; prints one object per line.
    #[arg(long)]
    states: Option<PathBuf>,
    /// Tips pinned to the ground (constraint J q̈ = −J̇ q̇), comma-separated;
    /// adds their multipliers [x, y] (N) to `lambda`.
    #[arg(long, value_delimiter = ',')]
    contacts: Vec<String>,
    /// Solve the contacts as unilateral (they may lift off or slide): one
    /// acceleration-level complementarity problem; adds `contact_status`.
    #[arg(long, requires = "contacts")]
    unilateral: bool,
    /// Friction of unilateral contacts: a coefficient μ ≥ 0 or `noslip`
    /// (default 0.8).
    #[arg(long, requires = "unilateral")]
    friction: Option<String>,
    /// Revolute joints held still (q̈_j = 0), comma-separated; adds the
    /// holding torque (N·m) to `lambda`.
    #[arg(long, value_delimiter = ',')]
    hold: Vec<String>,
    /// Joint torques, N·m, one per revolute joint in joint order (default
    /// zeros), added to the equations of motion as Q_nc.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    tau: Option<Vec<f64>>,
}

#[derive(Args)]
struct ImpactArgs {
    #[command(flatten)]
    source: EvaluatedModel,
    /// Generalized coordinates at the impact, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    q: Vec<f64>,
    /// Generalized velocities just before the impact, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    qd_minus: Vec<f64>,
    /// Tips that hit the ground, comma-separated.
    #[arg(long, value_delimiter = ',')]
    contacts: Vec<String>,
    /// Revolute joints hitting a stop (the nearer of their limits; plastic).
    #[arg(long, value_delimiter = ',')]
    stops: Vec<String>,
    /// Restitution: E for both rows, or e_t,e_n (tangential, normal), in
    /// [0, 1] (default: the paper's 0.05).
    #[arg(long, value_delimiter = ',', default_value = "0.05")]
    restitution: Vec<f64>,
    /// Coulomb friction of the contacts: a coefficient μ ≥ 0, or `noslip`
    /// (the paper's pivot, the default).
    #[arg(long, default_value = "noslip")]
    friction: String,
}

/// A failure the user can act on.
#[derive(Debug, thiserror::Error)]
enum CliError {
    #[error("{0}")]
    Model(Box<catland_codegen::ModelError>),
    #[error("unknown model `{0}`; compiled models: {1}")]
    UnknownModel(String, String),
    #[error("{0}")]
    State(#[from] crate::cli::state::StateError),
    #[error("{file}:{line}: {message}")]
    StatesFile {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{0}: {1}")]
    Io(String, std::io::Error),
    #[error("give --model NAME or --file FILE")]
    NoModel,
    #[error("{0}")]
    Scenario(Box<crate::scenario::ScenarioError>),
    #[error("the simulation stopped: {0} (files up to the failure are in {1})")]
    Simulation(String, String),
    #[error("{0}")]
    Products(String),
    #[error("{0}")]
    Product(#[from] crate::experiment::error::ProductError),
    #[error("{0}")]
    Contact(#[from] crate::cli::contact::ContactError),
    #[error("`land impact` needs at least one of --contacts and --stops")]
    NothingHits,
}

impl From<catland_codegen::ModelError> for CliError {
    fn from(e: catland_codegen::ModelError) -> Self {
        CliError::Model(Box::new(e))
    }
}

/// `land`: parses the command line, runs the job, and maps an error to its
/// message and a non-zero exit.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        None => default_job(cli.experiment),
        Some(Command::Check { file }) => {
            let model = load_for_module(&file)?;
            let ok = format!("{}: ok\n", file.display());
            emit_text(&(check::summary(&model) + &ok))
        }
        Some(Command::Dynamics(args)) => dynamics(args),
        Some(Command::Impact(args)) => impact(args),
        Some(Command::Urdf { source, out }) => {
            let model = load_source(&source)?;
            let text = catland_codegen::urdf::to_urdf(&model);
            match out {
                Some(path) => std::fs::write(&path, text)
                    .map_err(|e| CliError::Io(path.display().to_string(), e)),
                None => emit_text(&text),
            }
        }
        Some(Command::Models) => emit_text(&(models::MODEL_NAMES.join("\n") + "\n")),
        Some(Command::Simulate { scenario, out }) => simulate(&scenario, &out),
        Some(Command::Drops {
            heights,
            speed_limit,
            error_norm,
            out,
        }) => drops(&heights, speed_limit, error_norm, &out),
        Some(Command::Sweep {
            heights,
            scenario,
            out,
        }) => sweep(&heights, &scenario, &out),
        Some(Command::Scan {
            scenario,
            heights,
            samples,
            seed,
            spread,
            out,
        }) => scan(&scenario, heights, samples, seed, spread, &out),
    }
}

fn scan(
    path: &Path,
    heights: Vec<f64>,
    samples: usize,
    seed: u64,
    spread: f64,
    out: &Path,
) -> Result<(), CliError> {
    use crate::experiment::posture_scan;
    if let Some(h) = heights.iter().find(|h| !(h.is_finite() && **h >= 0.0)) {
        return Err(CliError::Products(format!(
            "--heights: {h} is not a height ≥ 0"
        )));
    }
    if !(spread.is_finite() && spread > 0.0 && spread <= 180.0) {
        return Err(CliError::Products(format!(
            "--spread: {spread} is not an angle in (0, 180] degrees"
        )));
    }
    // A scenario that cannot be scanned is refused before it is validated
    // (a `PreLanding` would run its search first).
    let written = Scenario::read_spec(path).map_err(|e| CliError::Scenario(Box::new(e)))?;
    posture_scan::scannable(&written)
        .map_err(|why| CliError::Products(format!("{}: {why}", path.display())))?;
    let scenario = Scenario::load(path).map_err(|e| CliError::Scenario(Box::new(e)))?;
    let spec = posture_scan::ScanSpec {
        samples,
        seed,
        spread: spread.to_radians(),
        heights,
    };
    let start = std::time::Instant::now();
    let found = posture_scan::scan(&scenario, &spec, std::io::stderr().is_terminal()).map_err(
        |e| match e {
            crate::experiment::error::ProductError::Nothing(why) => {
                CliError::Products(format!("{}: {why}", path.display()))
            }
            other => CliError::Product(other),
        },
    )?;
    posture_scan::write(&found, out)?;
    let text = posture_scan::summary(&scenario.name, &spec, &found)
        + &format!(
            "\n{} runs in {:.2} s; table in {}\n",
            found.len() * spec.heights.len(),
            start.elapsed().as_secs_f64(),
            out.display()
        );
    emit_text(&text)
}

/// `land drops --speed-limit`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum SpeedLimitArg {
    Constraint,
    Envelope,
}

/// `land drops --error-norm`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum ErrorNormArg {
    Uniform,
    Inertia,
}

fn drops(
    heights: &[f64],
    speed_limit: SpeedLimitArg,
    error_norm: ErrorNormArg,
    out: &Path,
) -> Result<(), CliError> {
    let speed_limit = match speed_limit {
        SpeedLimitArg::Constraint => "Constraint",
        SpeedLimitArg::Envelope => "Envelope",
    };
    let error_norm = match error_norm {
        ErrorNormArg::Uniform => "Uniform",
        ErrorNormArg::Inertia => "Inertia",
    };
    let cases: Vec<_> = crate::experiment::drops::matrix(speed_limit, error_norm)
        .into_iter()
        .filter(|c| heights.is_empty() || heights.contains(&c.height))
        .collect();
    let start = std::time::Instant::now();
    let results = crate::experiment::drops::run_all(&cases);
    crate::experiment::drops::write(&results, out)?;
    let failed: Vec<_> = results.iter().filter(|r| !r.acceptable()).collect();
    let mut text =
        crate::experiment::drops::table(&failed.iter().map(|r| (*r).clone()).collect::<Vec<_>>());
    text += &format!(
        "{}\nin {:.1} s; table and JSON in {}\n",
        crate::experiment::drops::totals(&results),
        start.elapsed().as_secs_f64(),
        out.display()
    );
    emit_text(&text)?;
    if failed.is_empty() {
        Ok(())
    } else {
        Err(CliError::Products(format!(
            "{} of {} drop runs failed or missed the energy balance (listed above)",
            failed.len(),
            results.len()
        )))
    }
}

fn sweep(heights: &[f64], paths: &[PathBuf], out: &Path) -> Result<(), CliError> {
    if let Some(h) = heights.iter().find(|h| !(h.is_finite() && **h >= 0.0)) {
        return Err(CliError::Products(format!(
            "--heights: {h} is not a height ≥ 0"
        )));
    }
    // Each scenario is read and checked (searched at its own height)
    // before anything runs; the sweep reuses that search at that height.
    let scenarios: Vec<Scenario> = if paths.is_empty() {
        experiment::paper_scenarios()
    } else {
        use rayon::prelude::*;
        paths
            .par_iter()
            .map(|p| Scenario::load(p))
            .collect::<Result<_, _>>()
    }
    .map_err(|e| CliError::Scenario(Box::new(e)))?;
    let searched: Vec<_> = scenarios.iter().map(|s| s.prelanding.clone()).collect();
    let specs: Vec<(String, ScenarioSpec)> =
        scenarios.into_iter().map(|s| (s.name, s.spec)).collect();
    let base = paths
        .first()
        .and_then(|p| p.parent())
        .unwrap_or(Path::new("scenarios"));
    let start = std::time::Instant::now();
    let points = crate::experiment::sweep::sweep_reusing(
        &specs,
        &searched,
        heights,
        base,
        std::io::stderr().is_terminal(),
    )?;
    crate::experiment::sweep::write(&points, out)?;
    let mut text = format!(
        "{:<24} {:<11} {:<12} {:>6} {:<12} {:>10} {:>9} {:>10} {:>10}  detail\n",
        "scenario",
        "surface",
        "solve",
        "H (m)",
        "outcome",
        "settle (s)",
        "peak (BW)",
        "harm. N·s",
        "impacts J"
    );
    for p in &points {
        text += &format!(
            "{:<24} {:<11} {:<12} {:>6.2} {:<12} {:>10} {:>9.2} {:>10.3} {:>10.1}  {}\n",
            p.scenario,
            p.surface,
            p.solver,
            p.height,
            p.outcome,
            p.settle_time.map_or("—".into(), |t| format!("{t:.3}")),
            p.peak_normal_force_bw,
            p.peak_harmful_impulse,
            p.impact_dissipated,
            p.failure.as_deref().unwrap_or("")
        );
    }
    text += &format!(
        "\n{} landings in {:.2} s; table and figure in {}\n",
        points.len(),
        start.elapsed().as_secs_f64(),
        out.display()
    );
    emit_text(&text)
}

fn simulate(path: &Path, out: &Path) -> Result<(), CliError> {
    let mut scenario = Scenario::load(path).map_err(|e| CliError::Scenario(Box::new(e)))?;
    let (summary, failure) =
        run_scenario(&mut scenario, out).map_err(|e| CliError::Io(out.display().to_string(), e))?;
    let text = format!(
        "{}: {}; {} s simulated in {:.3} s wall time, {} events; energy {:.6} J -> {:.6} J, \
         dissipated {:.6} J (balance residual {:.2e} J); files in {}\n",
        scenario.name,
        crate::scenario::run::outcome_text(&summary.outcome),
        summary.duration,
        summary.wall_time,
        summary.events.values().sum::<usize>(),
        summary.energy_start,
        summary.energy_end,
        summary.dissipated.total(),
        summary.energy_balance_residual,
        out.display()
    );
    emit_text(&text)?;
    match failure {
        Some(e) => Err(CliError::Simulation(
            e.to_string(),
            out.display().to_string(),
        )),
        None => Ok(()),
    }
}

fn default_job(args: ExperimentArgs) -> Result<(), CliError> {
    let start = std::time::Instant::now();
    let report = if args.scenario.is_empty() {
        // The built-in scenarios are known to build: each runs as soon as
        // its pre-landing is searched.
        experiment::run_loading(experiment::paper_scenario_loads(), &args.out)?
    } else {
        // A user's files are all read first: a mistake in one stops the
        // job before anything runs.
        use rayon::prelude::*;
        let scenarios: Vec<Scenario> = args
            .scenario
            .par_iter()
            .map(|p| Scenario::load(p))
            .collect::<Result<_, _>>()
            .map_err(|e| CliError::Scenario(Box::new(e)))?;
        experiment::run(scenarios, &args.out)?
    };
    let text = format!(
        "{}\nwrote {} figure, animation and report files ({}) in {:.2} s\n",
        report.text,
        report.written.len(),
        args.out.join("report.html").display(),
        start.elapsed().as_secs_f64()
    );
    emit_text(&text)
}

/// Writes to standard output; a reader that went away (`land … | head`) is
/// not an error.
fn emit_text(text: &str) -> Result<(), CliError> {
    std::io::stdout()
        .lock()
        .write_all(text.as_bytes())
        .or_else(closed_pipe_is_fine)
}

fn closed_pipe_is_fine(e: std::io::Error) -> Result<(), CliError> {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        Ok(())
    } else {
        Err(CliError::Io("standard output".into(), e))
    }
}

fn unknown(name: &str) -> impl FnOnce() -> CliError + '_ {
    move || CliError::UnknownModel(name.to_string(), models::MODEL_NAMES.join(", "))
}

fn load_source(source: &ModelSource) -> Result<Model, CliError> {
    match (&source.model, &source.file) {
        (Some(name), _) => {
            let text = generated_source(name).ok_or_else(unknown(name))?;
            Ok(Model::parse(text, &format!("models/{name}.ron"))?)
        }
        (None, Some(file)) => Ok(Model::load(file)?),
        (None, None) => Err(CliError::NoModel),
    }
}

/// The interpreted model of `file`, or the generated one named `name`
/// (default cat7).
fn dyn_model(source: &EvaluatedModel) -> Result<Box<dyn DynModel>, CliError> {
    Ok(match (&source.file, &source.model) {
        (Some(file), _) => Box::new(InterpretedModel::new(Interpreter::from_file(file)?)),
        (None, name) => {
            let name = name.as_deref().unwrap_or("cat7");
            generated_model(name).ok_or_else(unknown(name))?
        }
    })
}

fn dynamics(args: DynamicsArgs) -> Result<(), CliError> {
    let model = dyn_model(&args.source)?;
    let mut constraints = Constraints::resolve(
        model.info(),
        &args.contacts,
        &args.hold,
        args.tau.as_deref(),
    )?;
    if args.unilateral {
        constraints.unilateral = Some(match &args.friction {
            Some(f) => friction(f)?,
            None => catland_runtime::contact::Friction::Coulomb(0.8),
        });
    }
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut emit = |state: &State| -> Result<(), CliError> {
        let report = dynamics_report_with(model.as_ref(), state, &constraints)?;
        let line = serde_json::to_string(&report).expect("reports serialize");
        writeln!(out, "{line}").or_else(closed_pipe_is_fine)
    };
    if let Some(path) = &args.states {
        return for_each_state(path, |s| emit(s));
    }
    let q = args.q.unwrap_or_default();
    let qd = args.qd.unwrap_or_else(|| vec![0.0; q.len()]);
    emit(&State { q, qd })
}

fn impact(args: ImpactArgs) -> Result<(), CliError> {
    let model = dyn_model(&args.source)?;
    let info = model.info();
    let contacts = tip_indices(info, &args.contacts)?;
    let stops = joint_indices(info, &args.stops)?;
    if contacts.is_empty() && stops.is_empty() {
        return Err(CliError::NothingHits);
    }
    let e = restitution(&args.restitution)?;
    let friction = friction(&args.friction)?;
    let state = State {
        q: args.q,
        qd: args.qd_minus,
    };
    state.check(&model.coordinates()).map_err(|mut e| {
        // Name the flags the user typed.
        let (StateError::Length { field, .. } | StateError::NonFinite { field, .. }) = &mut e;
        *field = if *field == "q" { "--q" } else { "--qd-minus" };
        CliError::State(e)
    })?;
    let report = impact_report(model.as_ref(), &state, &contacts, &stops, e, friction)?;
    let line = serde_json::to_string(&report).expect("reports serialize");
    emit_text(&(line + "\n"))
}

fn for_each_state(
    path: &Path,
    mut f: impl FnMut(&State) -> Result<(), CliError>,
) -> Result<(), CliError> {
    let file =
        std::fs::File::open(path).map_err(|e| CliError::Io(path.display().to_string(), e))?;
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|e| CliError::Io(path.display().to_string(), e))?;
        if line.trim().is_empty() {
            continue;
        }
        let fail = |message: String| CliError::StatesFile {
            file: path.display().to_string(),
            line: i + 1,
            message,
        };
        let state: State = serde_json::from_str(&line)
            .map_err(|e| fail(format!("expected {{\"q\": [...], \"qd\": [...]}}: {e}")))?;
        f(&state).map_err(|e| match e {
            CliError::State(s) => fail(s.to_string()),
            CliError::Contact(c) => fail(c.to_string()),
            other => other,
        })?;
    }
    Ok(())
}
