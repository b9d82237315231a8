//! An evolution strategy over a `Drop` scenario's touchdown — every joint
//! of its posture and the chest inclination — that maximises how many of
//! its landings land: the scenario's own run at each fall height, and with
//! `--perturbed` also the inclination 10° nose up and nose down, 0.5 m/s
//! forward and μ = 0.5, as the issue's robustness asks (README, *How the
//! cat lands*: the finding that no held posture lands the springs from
//! 1 m, nor every perturbation below it, rests on this search and on
//! `land scan`).
//!
//! ```sh
//! cargo run --release --example touchdown_search -- scenarios/paper_deformable.ron \
//!     --heights 1 --generations 40 --seed 1
//! cargo run --release --example touchdown_search -- scenarios/paper_deformable.ron \
//!     --heights 0.05,0.1,0.25,0.5 --perturbed --generations 25 --seed 1
//! ```
//!
//! The strategy: 16 touchdowns a generation drawn about the mean with a
//! step per coordinate (a coordinate the scenario puts at a bound, a knee
//! against its stop, put back there with probability 0.3), clamped to the joint limits and to a
//! chest inclination within [−35°, 45°]; the mean moves to the best 4, each
//! step to the spread of the best 4 about the old mean (smoothed, at least
//! 0.3°). A touchdown scores, summed over its runs, 10 − 0.1 t_settle for
//! a landing, 5 for one still moving at its end, 2 for one settled off
//! its feet and 4 t/T for a crash at t of a run of T (so that surviving
//! longer counts), −5 for a failed run. Seeded (ChaCha8): the same seed
//! searches the same touchdowns.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use catland::experiment::sweep::at_height;
use catland::scenario::{GroundSpec, InitialSpec, Scenario, ScenarioSpec};
use catland_codegen::model::Angle;
use catland_runtime::contact::Friction;
use catland_runtime::sim::outcome::Outcome;
use catland_runtime::sim::record::Discard;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// One landing of a touchdown: its fall height and perturbation.
#[derive(Clone, Copy, Debug)]
struct Case {
    height: f64,
    /// Added to the chest inclination, degrees.
    turn: f64,
    /// Forward speed at contact, m/s.
    forward: f64,
    /// Friction coefficient, if not the scenario's.
    friction: Option<f64>,
}

/// A touchdown's score summed over its cases, how many landed, and each
/// case's outcome.
#[derive(Clone, Debug)]
struct Score {
    total: f64,
    landed: usize,
    outcomes: Vec<String>,
}

/// The outcome text of a run that landed.
const LANDED: &str = "landed";

const POPULATION: usize = 16;
const PARENTS: usize = 4;

struct Search {
    spec: ScenarioSpec,
    /// The scenario's name and the directory its relative files are read
    /// from.
    name: String,
    base: PathBuf,
    joints: Vec<(String, f64, f64)>,
    gravity: f64,
    cases: Vec<Case>,
}

impl Search {
    /// `spec` with touchdown `x` (joint angles, then the inclination, rad).
    fn touchdown(&self, x: &[f64]) -> ScenarioSpec {
        let mut spec = self.spec.clone();
        if let InitialSpec::Drop {
            posture,
            inclination,
            ..
        } = &mut spec.initial
        {
            for ((name, ..), v) in self.joints.iter().zip(x) {
                posture.insert(name.clone(), Angle::Rad(*v));
            }
            *inclination = Angle::Rad(x[self.joints.len()]);
        }
        spec
    }

    /// The run of `spec` in `case`: its score and a short outcome.
    fn run(&self, spec: &ScenarioSpec, case: Case) -> (f64, String) {
        let mut spec = at_height(spec, case.height, self.gravity);
        if let InitialSpec::Drop {
            inclination,
            velocity,
            ..
        } = &mut spec.initial
        {
            *inclination = Angle::Rad(inclination.radians() + case.turn.to_radians());
            velocity.0 = case.forward;
        }
        if let Some(mu) = case.friction {
            match &mut spec.ground {
                GroundSpec::Deformable { friction, .. } | GroundSpec::Rigid { friction, .. } => {
                    *friction = Friction::Coulomb(mu)
                }
                // Refused in `main`: nothing to land on.
                GroundSpec::None => {}
            }
        }
        let mut scenario = match Scenario::from_spec(spec, &self.name, &self.base) {
            Ok(s) => s,
            // Not the touchdown's fault (it stays within the limits): stop.
            Err((field, message)) => {
                eprintln!("{}: `{field}`: {message}", self.name);
                std::process::exit(1)
            }
        };
        let duration = scenario.config.duration;
        let (summary, _) = scenario.run(&mut Discard);
        match &summary.outcome {
            Outcome::Landed { settle_time, .. } => (10.0 - 0.1 * settle_time, LANDED.into()),
            Outcome::NotSettled => (5.0, "not settled".into()),
            Outcome::TippedOver { .. } => (2.0, "tipped over".into()),
            Outcome::Crashed { point, t, .. } => (4.0 * t / duration, format!("{point} {t:.2} s")),
            Outcome::Failed { reason } => (-5.0, format!("failed: {reason}")),
        }
    }

    /// Each touchdown's score, landings and outcomes, case by case: every
    /// (touchdown, case) run in parallel.
    fn scores(&self, xs: &[Vec<f64>]) -> Vec<Score> {
        let specs: Vec<ScenarioSpec> = xs.iter().map(|x| self.touchdown(x)).collect();
        let runs: Vec<(f64, String)> = (0..specs.len() * self.cases.len())
            .into_par_iter()
            .map(|k| {
                let (i, c) = (k / self.cases.len(), k % self.cases.len());
                self.run(&specs[i], self.cases[c])
            })
            .collect();
        runs.chunks(self.cases.len())
            .map(|runs| Score {
                total: runs.iter().map(|r| r.0).sum(),
                landed: runs.iter().filter(|r| r.1 == LANDED).count(),
                outcomes: runs.iter().map(|r| r.1.clone()).collect(),
            })
            .collect()
    }
}

const USAGE: &str = "usage: touchdown_search SCENARIO --heights H1,H2,… [--perturbed] \
                     [--generations G] [--seed S] [--spread DEG]";

/// Stops with `message` and the usage line (exit code 2).
fn refuse(message: &str) -> ! {
    eprintln!("{message}\n{USAGE}");
    std::process::exit(2)
}

/// The value of option `name`, parsed, or `default` when it is absent.
fn option<T: FromStr>(args: &[String], name: &str, default: T) -> T {
    match args.iter().position(|a| a == name) {
        None => default,
        Some(i) => match args.get(i + 1).map(|v| v.parse()) {
            Some(Ok(v)) => v,
            _ => refuse(&format!("{name}: expected a number after it")),
        },
    }
}

/// The command line: the scenario file, then options; an unknown option,
/// a value that does not parse, a height below 0 or a spread outside
/// (0, 180] degrees is refused.
fn arguments() -> (String, Vec<f64>, bool, usize, u64, f64) {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(file) = args.first().filter(|a| !a.starts_with("--")) else {
        refuse("a scenario file first")
    };
    let mut i = 1;
    while i < args.len() {
        match args[i].as_str() {
            "--perturbed" => i += 1,
            "--heights" | "--generations" | "--seed" | "--spread" => i += 2,
            other => refuse(&format!("unknown argument `{other}`")),
        }
    }
    if !args.iter().any(|a| a == "--heights") {
        refuse("--heights is needed")
    }
    let heights: String = option(&args, "--heights", String::new());
    let heights: Vec<f64> = heights
        .split(',')
        .map(|h| match h.parse::<f64>() {
            Ok(h) if h.is_finite() && h >= 0.0 => h,
            _ => refuse(&format!("--heights: `{h}` is not a height ≥ 0 (m)")),
        })
        .collect();
    let spread: f64 = option(&args, "--spread", 8.0);
    if !(spread.is_finite() && spread > 0.0 && spread <= 180.0) {
        refuse(&format!(
            "--spread: {spread} is not an angle in (0, 180] degrees"
        ));
    }
    (
        file.clone(),
        heights,
        args.iter().any(|a| a == "--perturbed"),
        option(&args, "--generations", 25),
        option(&args, "--seed", 1),
        spread.to_radians(),
    )
}

fn main() {
    let (file, heights, perturbed, generations, seed, spread) = arguments();
    // Refused before it is built: a `PreLanding` would run its search first.
    let written = Scenario::read_spec(Path::new(&file)).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    if !matches!(written.initial, InitialSpec::Drop { .. }) {
        eprintln!("{file}: the search needs a `Drop` touchdown");
        std::process::exit(1)
    }
    if matches!(written.ground, GroundSpec::None) {
        eprintln!("{file}: the search needs a `ground` to land on");
        std::process::exit(1)
    }
    let scenario = Scenario::load(Path::new(&file)).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    let InitialSpec::Drop {
        posture,
        inclination,
        ..
    } = &scenario.spec.initial
    else {
        eprintln!("{file}: the search needs a `Drop` touchdown");
        std::process::exit(1)
    };
    let info = scenario.model.info();
    let joints: Vec<(String, f64, f64)> = posture
        .keys()
        .map(|name| {
            let j = info
                .joints
                .iter()
                .find(|j| j.name == *name)
                .expect("a joint");
            (name.clone(), j.lower, j.upper)
        })
        .collect();
    let mut mean: Vec<f64> = posture.values().map(|a| a.radians()).collect();
    mean.push(inclination.radians());
    let mut bounds: Vec<(f64, f64)> = joints.iter().map(|j| (j.1, j.2)).collect();
    bounds.push(((-35f64).to_radians(), 45f64.to_radians()));
    // A joint the scenario puts against a stop: (index, stop).
    let at_stop: Vec<(usize, f64)> = mean
        .iter()
        .zip(&bounds)
        .enumerate()
        .filter_map(|(i, (&v, &(lo, hi)))| {
            [lo, hi]
                .into_iter()
                .find(|s| (v - s).abs() < 1e-9)
                .map(|s| (i, s))
        })
        .collect();
    let perturbations: &[(f64, f64, Option<f64>)] = if perturbed {
        &[
            (0.0, 0.0, None),
            (10.0, 0.0, None),
            (-10.0, 0.0, None),
            (0.0, 0.5, None),
            (0.0, 0.0, Some(0.5)),
        ]
    } else {
        &[(0.0, 0.0, None)]
    };
    let cases = heights
        .iter()
        .flat_map(|&height| {
            perturbations
                .iter()
                .map(move |&(turn, forward, friction)| Case {
                    height,
                    turn,
                    forward,
                    friction,
                })
        })
        .collect();
    let search = Search {
        spec: scenario.spec.clone(),
        name: scenario.name.clone(),
        base: scenario.base.clone(),
        joints,
        gravity: info.gravity,
        cases,
    };
    let names: Vec<&str> = search
        .joints
        .iter()
        .map(|j| j.0.as_str())
        .chain(["chest"])
        .collect();
    let degrees = |x: &[f64]| {
        let parts: Vec<String> = names
            .iter()
            .zip(x)
            .map(|(n, v)| format!("{n} {:.1}°", v.to_degrees()))
            .collect();
        parts.join(", ")
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut step = vec![spread; mean.len()];
    let first = search.scores(std::slice::from_ref(&mean)).remove(0);
    let mut best = (mean.clone(), first);
    println!(
        "scenario's touchdown [{}]: {} of {} land, {:?}",
        degrees(&mean),
        best.1.landed,
        search.cases.len(),
        best.1.outcomes
    );
    for generation in 0..generations {
        let drawn: Vec<Vec<f64>> = (0..POPULATION)
            .map(|_| {
                let mut x: Vec<f64> = mean
                    .iter()
                    .zip(&step)
                    .zip(&bounds)
                    .map(|((&m, &s), &(lo, hi))| (m + s * normal(&mut rng)).clamp(lo, hi))
                    .collect();
                for &(i, stop) in &at_stop {
                    if rng.random_bool(0.3) {
                        x[i] = stop;
                    }
                }
                x
            })
            .collect();
        let scores = search.scores(&drawn);
        let mut scored: Vec<(Vec<f64>, Score)> = drawn.into_iter().zip(scores).collect();
        scored.sort_by(|a, b| b.1.total.total_cmp(&a.1.total));
        let parents = &scored[..PARENTS];
        for i in 0..mean.len() {
            let spread = parents
                .iter()
                .map(|p| (p.0[i] - mean[i]).powi(2))
                .sum::<f64>()
                / PARENTS as f64;
            step[i] = (0.7 * step[i] * step[i] + 0.3 * spread)
                .sqrt()
                .max(0.3f64.to_radians());
            mean[i] = parents.iter().map(|p| p.0[i]).sum::<f64>() / PARENTS as f64;
        }
        if scored[0].1.total > best.1.total {
            best = scored[0].clone();
        }
        println!(
            "generation {generation}: its best {} of {} land; the best so far {} at [{}]",
            scored[0].1.landed,
            search.cases.len(),
            best.1.landed,
            degrees(&best.0)
        );
    }
    println!(
        "best touchdown [{}]: {} of {} land",
        degrees(&best.0),
        best.1.landed,
        search.cases.len()
    );
    for (case, outcome) in search.cases.iter().zip(&best.1.outcomes) {
        println!("  {case:?}: {outcome}");
    }
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let v: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}
