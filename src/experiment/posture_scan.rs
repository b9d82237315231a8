//! `land scan`: a seeded random scan of a `Drop` scenario's touchdown
//! posture over fall heights, in parallel (rayon) with a progress bar, so
//! that a finding like "no held posture lands from 1 m on the springs"
//! rests on a search anyone can run again, not on a scratch script.
//!
//! Sample 0 is the scenario's own posture. Every other sample draws each
//! joint uniformly within `spread` of the scenario's angle, inside the
//! joint's limits, and the chest inclination within `spread` of the
//! scenario's; a joint the scenario puts against a stop stays there with
//! probability ½ (a knee against its stop is what keeps a loaded leg
//! stiff, and a uniform draw would almost never land exactly on it). The
//! rest of the scenario (ground, controller, duration) is the file's; each
//! height sets the contact speed √(2 g H), as `land sweep` does.

use std::collections::BTreeMap;
use std::path::Path;

use catland_codegen::model::Angle;
use catland_runtime::sim::outcome::Outcome;
use catland_runtime::sim::record::Discard;
use indicatif::{ProgressBar, ProgressStyle};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::experiment::error::{ProductError, file};
use crate::experiment::sweep::at_height;
use crate::scenario::{InitialSpec, Scenario, ScenarioSpec};

/// What to scan.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanSpec {
    /// Postures drawn besides the scenario's own (sample 0).
    pub samples: usize,
    /// The generator's seed (ChaCha8): the same seed draws the same
    /// postures.
    pub seed: u64,
    /// Largest change of a joint angle or of the inclination, rad, in
    /// (0, π].
    pub spread: f64,
    /// Fall heights, m.
    pub heights: Vec<f64>,
}

/// One touchdown posture and what became of it at each height.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ScanSample {
    /// 0 for the scenario's own posture, then 1, 2, … in drawing order.
    pub id: usize,
    /// Joint name → angle, rad.
    pub posture: BTreeMap<String, f64>,
    /// The chest inclination at contact, rad.
    pub inclination: f64,
    /// One per height, in the order of [`ScanSpec::heights`].
    pub runs: Vec<ScanRun>,
}

/// One run of a sample.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ScanRun {
    /// Fall height H, m.
    pub height: f64,
    /// `landed`, `crashed`, `tipped_over`, `not_settled` or `failed`.
    pub outcome: String,
    /// The protected point that hit (crashes).
    pub point: Option<String>,
    /// When the run ended: the crash, the failure, or its duration, s.
    pub end: f64,
    /// Settle time from the first touchdown (landings), s.
    pub settle_time: Option<f64>,
    /// Why a run tipped over or failed.
    pub reason: Option<String>,
}

impl ScanSample {
    /// Heights landed.
    pub fn landed(&self) -> usize {
        self.runs.iter().filter(|r| r.outcome == "landed").count()
    }
}

/// Whether `land scan` can scan `spec` (its `initial` a `Drop`), or why
/// not: checked before the scenario is validated and its work done.
pub fn scannable(spec: &ScenarioSpec) -> Result<(), &'static str> {
    drop_posture(spec).map(|_| ())
}

/// The scenario's `Drop` posture and inclination, or why it has none.
fn drop_posture(spec: &ScenarioSpec) -> Result<(BTreeMap<String, f64>, f64), &'static str> {
    match &spec.initial {
        InitialSpec::Drop {
            posture,
            inclination,
            ..
        } => Ok((
            posture
                .iter()
                .map(|(k, a)| (k.clone(), a.radians()))
                .collect(),
            inclination.radians(),
        )),
        _ => Err("`land scan` needs a scenario whose `initial` is a `Drop`"),
    }
}

/// The postures to run: the scenario's, then `what.samples` drawn ones.
fn draw(scenario: &Scenario, what: &ScanSpec) -> Result<Vec<ScanSample>, ProductError> {
    let (posture, inclination) = drop_posture(&scenario.spec).map_err(ProductError::Nothing)?;
    let info = scenario.model.info();
    let mut rng = ChaCha8Rng::seed_from_u64(what.seed);
    let mut samples = vec![ScanSample {
        id: 0,
        posture: posture.clone(),
        inclination,
        runs: Vec::new(),
    }];
    for id in 1..=what.samples {
        let mut drawn = BTreeMap::new();
        for (name, &angle) in &posture {
            let (lower, upper) = info
                .joints
                .iter()
                .find(|j| j.name == *name)
                .map_or((f64::NEG_INFINITY, f64::INFINITY), |j| (j.lower, j.upper));
            let at_stop = (angle - lower).abs() < 1e-9 || (angle - upper).abs() < 1e-9;
            let lo = lower.max(angle - what.spread);
            let hi = upper.min(angle + what.spread);
            let value = if (at_stop && rng.random_bool(0.5)) || lo >= hi {
                angle
            } else {
                rng.random_range(lo..hi)
            };
            drawn.insert(name.clone(), value);
        }
        let theta = inclination + rng.random_range(-what.spread..what.spread);
        samples.push(ScanSample {
            id,
            posture: drawn,
            inclination: theta,
            runs: Vec::new(),
        });
    }
    Ok(samples)
}

/// `spec` with the sample's posture and inclination.
fn with_posture(spec: &ScenarioSpec, sample: &ScanSample) -> ScenarioSpec {
    let mut spec = spec.clone();
    if let InitialSpec::Drop {
        posture,
        inclination,
        ..
    } = &mut spec.initial
    {
        *posture = sample
            .posture
            .iter()
            .map(|(k, v)| (k.clone(), Angle::Rad(*v)))
            .collect();
        *inclination = Angle::Rad(sample.inclination);
    }
    spec
}

/// Runs one built scenario to its outcome.
fn run_one(scenario: &mut Scenario, height: f64) -> ScanRun {
    let (summary, _error) = scenario.run(&mut Discard);
    let (mut point, mut settle_time, mut reason) = (None, None, None);
    let end = match &summary.outcome {
        Outcome::Crashed { point: p, t, .. } => {
            point = Some(p.clone());
            *t
        }
        Outcome::Landed { settle_time: s, .. } => {
            settle_time = Some(*s);
            summary.duration
        }
        Outcome::TippedOver { reason: r, .. } | Outcome::Failed { reason: r } => {
            reason = Some(r.clone());
            summary.duration
        }
        Outcome::NotSettled => summary.duration,
    };
    ScanRun {
        height,
        outcome: summary.outcome.name().to_string(),
        point,
        end,
        settle_time,
        reason,
    }
}

/// Why `what` cannot be scanned, if it cannot.
fn check(what: &ScanSpec) -> Result<(), String> {
    if !(what.spread.is_finite() && what.spread > 0.0 && what.spread <= std::f64::consts::PI) {
        return Err(format!(
            "the spread must be an angle in (0°, 180°], found {}°",
            what.spread.to_degrees()
        ));
    }
    if let Some(h) = what.heights.iter().find(|h| !(h.is_finite() && **h >= 0.0)) {
        return Err(format!("the heights must be ≥ 0 m, found {h}"));
    }
    Ok(())
}

/// Runs every (sample, height) pair of `scenario` in parallel.
pub fn scan(
    scenario: &Scenario,
    what: &ScanSpec,
    progress: bool,
) -> Result<Vec<ScanSample>, ProductError> {
    check(what).map_err(|message| ProductError::Scenario {
        name: scenario.name.clone(),
        field: "scan".into(),
        message,
    })?;
    let mut samples = draw(scenario, what)?;
    let gravity = scenario.model.info().gravity;
    let (spec, name, base) = (&scenario.spec, &scenario.name, &scenario.base);
    let jobs: Vec<(usize, f64)> = (0..samples.len())
        .flat_map(|i| what.heights.iter().map(move |&h| (i, h)))
        .collect();
    let bar = if progress {
        ProgressBar::new(jobs.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs {elapsed}")
            .expect("a valid template"),
    );
    let runs: Result<Vec<(usize, ScanRun)>, ProductError> = jobs
        .into_par_iter()
        .map(|(i, h)| {
            let changed = at_height(&with_posture(spec, &samples[i]), h, gravity);
            let mut built =
                Scenario::from_spec(changed, name, base).map_err(|(field, message)| {
                    ProductError::Scenario {
                        name: format!("{name} (scan sample {i}) at H = {h} m"),
                        field,
                        message,
                    }
                })?;
            let run = run_one(&mut built, h);
            bar.inc(1);
            Ok((i, run))
        })
        .collect();
    bar.finish_and_clear();
    // In the jobs' order (rayon's collect keeps it): each sample's runs in
    // the order of the heights.
    for (i, run) in runs? {
        samples[i].runs.push(run);
    }
    Ok(samples)
}

/// The samples ranked best first: most heights landed, then the longest
/// total time before a crash or failure.
pub fn ranked(samples: &[ScanSample]) -> Vec<&ScanSample> {
    let mut order: Vec<&ScanSample> = samples.iter().collect();
    let survival = |s: &ScanSample| s.runs.iter().map(|r| r.end).sum::<f64>();
    order.sort_by(|a, b| {
        (b.landed(), survival(b))
            .partial_cmp(&(a.landed(), survival(a)))
            .expect("finite times")
            .then(a.id.cmp(&b.id))
    });
    order
}

fn degrees(s: &ScanSample) -> String {
    let joints: Vec<String> = s
        .posture
        .iter()
        .map(|(k, v)| format!("{k} {:.1}°", v.to_degrees()))
        .collect();
    format!(
        "{}, inclination {:.1}°",
        joints.join(", "),
        s.inclination.to_degrees()
    )
}

/// Where or when a run ended, without commas (a CSV field as it is).
fn run_text(r: &ScanRun) -> String {
    match (&r.point, r.settle_time, &r.reason) {
        (Some(p), _, _) => format!("{p} at {:.3} s", r.end),
        (None, Some(t), _) => format!("settled {t:.3} s"),
        (None, None, Some(why)) => format!("at {:.3} s: {}", r.end, why.replace(',', ";")),
        (None, None, None) => format!("at {:.3} s", r.end),
    }
}

/// The printed summary: outcomes per height, the best postures, the
/// scenario's own.
pub fn summary(name: &str, what: &ScanSpec, samples: &[ScanSample]) -> String {
    let mut text = format!(
        "{name}: {} posture{} (the scenario's and {} drawn, seed {}, ±{:.1}° within the joint limits) × {} height{}\n",
        samples.len(),
        if samples.len() == 1 { "" } else { "s" },
        what.samples,
        what.seed,
        what.spread.to_degrees(),
        what.heights.len(),
        if what.heights.len() == 1 { "" } else { "s" }
    );
    for (k, h) in what.heights.iter().enumerate() {
        let mut counts: BTreeMap<String, usize> = BTreeMap::new();
        for s in samples {
            if let Some(r) = s.runs.get(k) {
                let key = match &r.point {
                    Some(p) => format!("crashed ({p})"),
                    None => r.outcome.clone(),
                };
                *counts.entry(key).or_default() += 1;
            }
        }
        let parts: Vec<String> = counts.iter().map(|(k, n)| format!("{k} {n}")).collect();
        text += &format!("H = {h} m: {}\n", parts.join(", "));
    }
    let show = |s: &ScanSample| {
        let runs: Vec<String> = s
            .runs
            .iter()
            .map(|r| format!("{} m: {} {}", r.height, r.outcome, run_text(r)))
            .collect();
        format!(
            "  sample {} ({} of {} landed): {}\n    {}\n",
            s.id,
            s.landed(),
            s.runs.len(),
            degrees(s),
            runs.join("; ")
        )
    };
    text += "best:\n";
    for s in ranked(samples).into_iter().take(5) {
        text += &show(s);
    }
    if let Some(own) = samples.first() {
        text += "the scenario's own posture:\n";
        text += &show(own);
    }
    text
}

/// The table as CSV: one row per sample, angles in degrees, then per
/// height the outcome and where or when it ended.
pub fn csv(samples: &[ScanSample]) -> String {
    let Some(first) = samples.first() else {
        return String::new();
    };
    let mut header: Vec<String> = vec!["sample".into()];
    header.extend(first.posture.keys().map(|k| format!("{k}_deg")));
    header.push("inclination_deg".into());
    for r in &first.runs {
        header.push(format!("outcome_{}m", r.height));
        header.push(format!("detail_{}m", r.height));
    }
    let mut text = header.join(",") + "\n";
    for s in samples {
        let mut row: Vec<String> = vec![s.id.to_string()];
        row.extend(s.posture.values().map(|v| format!("{:.4}", v.to_degrees())));
        row.push(format!("{:.4}", s.inclination.to_degrees()));
        for r in &s.runs {
            row.push(r.outcome.clone());
            row.push(run_text(r));
        }
        text += &(row.join(",") + "\n");
    }
    text
}

/// Writes `scan.csv` and `scan.json` to `dir`.
pub fn write(samples: &[ScanSample], dir: &Path) -> Result<(), ProductError> {
    std::fs::create_dir_all(dir).map_err(file(dir))?;
    let path = dir.join("scan.csv");
    std::fs::write(&path, csv(samples)).map_err(file(&path))?;
    let path = dir.join("scan.json");
    let json = serde_json::to_string_pretty(samples).expect("samples serialise");
    std::fs::write(&path, json).map_err(file(&path))?;
    Ok(())
}
