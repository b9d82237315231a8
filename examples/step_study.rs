//! The step study of the README (*Integrator and step study*): each
//! scenario with each integrator setting against a reference run (RK4 at
//! a tenth of the shipped step, 5e-6 s): energy-balance residual relative
//! to E₀, outcome, largest event-time difference and its event, events without a
//! counterpart (run/reference), wall time (median of 3).
//!
//! ```sh
//! cargo run --release --example step_study -- [SCENARIO…] [--with METHOD:VALUE…]
//! ```
//!
//! `rk4:STEP` sets RK4's step; `ark436:TOL`, `ark324:TOL`, `imex_euler:TOL`
//! an adaptive method's tolerance (largest step 1e-2 s); a third field
//! `:explicit_ground` keeps the deformable ground out of the adaptive
//! methods' implicit part (`integrator.implicit_ground: false`), `:inertia`
//! weighs the speeds' error estimates by inertia (`integrator.error_norm:
//! Inertia`). Scenario `NAME_0.5m` is NAME from 0.5 m, as `land` runs its
//! lower falls. Defaults:
//! every shipped landing and stand, `rk4:5e-5` and `ark436:1e-8`.

use std::path::Path;
use std::time::Instant;

use catland::experiment::lower_falls::load_named;
use catland::scenario::Scenario;
use catland_runtime::sim::record::{Discard, Recorder, event_difference, farthest_event};
use catland_runtime::sim::simulate::{ErrorNorm, Method};
use rayon::prelude::*;

const SHIPPED: [&str; 10] = [
    "drop_rigid",
    "drop_deformable",
    "paper_rigid",
    "paper_rigid_rear_first",
    "paper_deformable",
    "paper_deformable_rear_first",
    "stand_rigid_hold",
    "stand_rigid_nose_down",
    "stand_rigid_paper_goals",
    "stand_rigid_semiflat",
];

/// A run's integrator: method, largest step, tolerance, implicit ground,
/// the speeds' error norm.
#[derive(Clone, Copy)]
struct Setting {
    method: Method,
    step: f64,
    tolerance: Option<f64>,
    implicit_ground: bool,
    error_norm: ErrorNorm,
}

fn load(name: &str, setting: Setting) -> Scenario {
    // `NAME_0.5m`: NAME from 0.5 m, as `land` runs its lower falls.
    let mut s = load_named(Path::new("scenarios"), name).unwrap();
    s.config.method = setting.method;
    s.config.step = setting.step;
    s.config.implicit_ground = setting.implicit_ground;
    s.config.error_norm = setting.error_norm;
    if let Some(t) = setting.tolerance {
        s.config.tolerance = t;
    }
    s
}

/// `METHOD:VALUE[:explicit_ground][:inertia]`.
fn parse(setting: &str) -> (Setting, String) {
    let mut rest = setting;
    let mut implicit_ground = true;
    let mut error_norm = ErrorNorm::Uniform;
    let mut notes = String::new();
    loop {
        if let Some(s) = rest.strip_suffix(":explicit_ground") {
            (rest, implicit_ground) = (s, false);
            notes.insert_str(0, ", explicit ground");
        } else if let Some(s) = rest.strip_suffix(":inertia") {
            (rest, error_norm) = (s, ErrorNorm::Inertia);
            notes.insert_str(0, ", inertia norm");
        } else {
            break;
        }
    }
    let (method, step, tolerance, label) = parse_method(rest);
    let setting = Setting {
        method,
        step,
        tolerance,
        implicit_ground,
        error_norm,
    };
    (setting, format!("{label}{notes}"))
}

fn parse_method(setting: &str) -> (Method, f64, Option<f64>, String) {
    let (m, v) = setting.split_once(':').expect("METHOD:VALUE");
    let v: f64 = v.parse().expect("a number");
    match m {
        "rk4" => (Method::Rk4, v, None, format!("rk4 h={v:e}")),
        "ark436" => (Method::Ark436, 1e-2, Some(v), format!("ark436 tol={v:e}")),
        "ark324" => (Method::Ark324, 1e-2, Some(v), format!("ark324 tol={v:e}")),
        "imex_euler" => (
            Method::ImexEuler,
            1e-2,
            Some(v),
            format!("imex_euler tol={v:e}"),
        ),
        _ => panic!("unknown method {m}"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let split = args
        .iter()
        .position(|a| a == "--with")
        .unwrap_or(args.len());
    let mut names: Vec<&str> = args[..split].iter().map(String::as_str).collect();
    if names.is_empty() {
        names = SHIPPED.to_vec();
    }
    let mut settings: Vec<&str> = args[(split + 1).min(args.len())..]
        .iter()
        .map(String::as_str)
        .collect();
    if settings.is_empty() {
        settings = vec!["rk4:5e-5", "ark436:1e-8"];
    }
    let references: Vec<(Recorder, String)> = names
        .par_iter()
        .map(|name| {
            let mut rec = Recorder::default();
            let (summary, error) = load(
                name,
                Setting {
                    method: Method::Rk4,
                    step: 5e-6,
                    tolerance: None,
                    implicit_ground: true,
                    error_norm: ErrorNorm::Uniform,
                },
            )
            .run(&mut rec);
            let outcome = match error {
                Some(e) => format!("failed: {e}"),
                None => summary.outcome.name().to_string(),
            };
            (rec, outcome)
        })
        .collect();
    println!(
        "| scenario | integrator | residual / E₀ | outcome | max event Δt (s) | its event | unmatched | steps | wall (ms) | real-time factor |"
    );
    println!("|---|---|---:|---|---:|---|---:|---:|---:|---:|");
    for (name, (reference, reference_outcome)) in names.iter().zip(&references) {
        for setting in &settings {
            let (run, label) = parse(setting);
            let mut rec = Recorder::default();
            let (summary, error) = load(name, run).run(&mut rec);
            let mut walls: Vec<f64> = (0..3)
                .map(|_| {
                    let mut s = load(name, run);
                    let clock = Instant::now();
                    s.run(&mut Discard);
                    clock.elapsed().as_secs_f64()
                })
                .collect();
            walls.sort_by(f64::total_cmp);
            let wall = walls[1];
            let (dt, unmatched, missing) = event_difference(&rec.events, &reference.events);
            let farthest = match farthest_event(&rec.events, &reference.events) {
                Some((_, e)) => format!("{} {} at {:.3} s", e.kind, e.subject, e.t),
                None => String::new(),
            };
            let mut outcome = match &error {
                Some(e) => format!("failed: {e}"),
                None => summary.outcome.name().to_string(),
            };
            if outcome != *reference_outcome {
                outcome += &format!(" (reference: {reference_outcome})");
            }
            println!(
                "| {name} | {label} | {:.1e} | {outcome} | {dt:.1e} | {farthest} | {unmatched}/{missing} | {} | {:.1} | {:.0} |",
                summary.energy_balance_residual / summary.energy_start,
                summary.steps,
                1e3 * wall,
                summary.duration / wall,
            );
        }
    }
}
