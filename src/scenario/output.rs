//! Files of a simulation run: `timeseries.csv`, `events.jsonl`,
//! `summary.json` and, with the semi-flat controller, `controller.jsonl` in
//! one directory; the series and events are written as the run goes so that
//! a failed run leaves everything up to the failure.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use catland_runtime::ModelInfo;
use std::collections::BTreeMap;

use catland_runtime::control::semiflat::{GoalStatus, UpdateRecord};
use catland_runtime::sim::record::{Event, Observer, Sample, Summary};

use crate::scenario::Scenario;

pub const TIMESERIES: &str = "timeseries.csv";
pub const EVENTS: &str = "events.jsonl";
pub const SUMMARY: &str = "summary.json";
/// One JSON line per semi-flat control update (goals, clamps, q̈, λ, τ, command).
pub const UPDATES: &str = "controller.jsonl";

/// Writes samples as CSV rows and events as JSON lines.
pub struct RunFiles {
    csv: BufWriter<File>,
    /// The row being written (kept to reuse its allocation).
    row: String,
    events: BufWriter<File>,
    dir: PathBuf,
}

fn create(path: &Path) -> std::io::Result<BufWriter<File>> {
    create_with(path, 8 << 10)
}

/// [`create`] with a buffer of `capacity` bytes.
fn create_with(path: &Path, capacity: usize) -> std::io::Result<BufWriter<File>> {
    File::create(path)
        .map(|f| BufWriter::with_capacity(capacity, f))
        .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))
}

/// The CSV header: names follow the model's coordinates, joints and tips.
pub fn csv_header(info: &ModelInfo, tips: &[usize]) -> Vec<String> {
    let mut h = vec!["t".to_string()];
    for prefix in ["q", "qd", "qdd"] {
        h.extend(info.coordinates.iter().map(|c| format!("{prefix}_{c}")));
    }
    for prefix in ["tau", "cmd", "ref"] {
        h.extend(info.joints.iter().map(|j| format!("{prefix}_{}", j.name)));
    }
    for &p in tips {
        let n = info.points[p].name;
        for s in ["fx", "fy", "mode", "x", "y", "vx", "vy"] {
            h.push(format!("{n}_{s}"));
        }
    }
    for s in [
        "com_x",
        "com_y",
        "com_vx",
        "com_vy",
        "com_ax",
        "com_ay",
        "kinetic_energy",
        "potential_energy",
        "elastic_energy",
        "work_servo",
        "work_damper",
        "work_speed_limit",
        "work_constraint",
        "work_friction",
        "impact_loss",
        "released_elastic",
        "drift",
        "active",
        "phase",
        "goals_active",
        "goals_dropped",
        "clamped",
        "max_goal_residual",
    ] {
        h.push(s.to_string());
    }
    h
}

/// One CSV row of a sample, appended to `row` (without the line end).
/// Numbers are written in their shortest form that reads back exactly.
fn csv_row(s: &Sample, row: &mut String) {
    let mut digits = zmij::Buffer::new();
    let mut num = |row: &mut String, v: f64| {
        row.push_str(digits.format(v));
        row.push(',');
    };
    num(row, s.t);
    for v in [&s.q, &s.qd, &s.qdd, &s.torque, &s.command, &s.reference] {
        for &x in v.iter() {
            num(row, x);
        }
    }
    for i in 0..s.contact_force.len() {
        let (f, p, v) = (s.contact_force[i], s.tip_position[i], s.tip_velocity[i]);
        num(row, f[0]);
        num(row, f[1]);
        row.push_str(s.contact_mode[i]);
        row.push(',');
        for x in [p[0], p[1], v[0], v[1]] {
            num(row, x);
        }
    }
    let w = s.work;
    for v in [
        s.com_position[0],
        s.com_position[1],
        s.com_velocity[0],
        s.com_velocity[1],
        s.com_acceleration[0],
        s.com_acceleration[1],
        s.kinetic_energy,
        s.potential_energy,
        s.elastic_energy,
        w.servo,
        w.damper,
        w.speed_limit,
        w.constraint,
        w.friction,
        s.impact_loss,
        s.released_elastic,
        s.drift,
    ] {
        num(row, v);
    }
    // Names go in one cell each, joined by `|`: commas would split it.
    let names = |row: &mut String, v: &[String]| {
        for (i, name) in v.iter().enumerate() {
            if i > 0 {
                row.push('|');
            }
            row.extend(name.chars().map(|c| if c == ',' { ';' } else { c }));
        }
        row.push(',');
    };
    names(row, &s.active);
    let c = &s.controller;
    names(row, std::slice::from_ref(&c.phase));
    names(row, &c.active);
    names(row, &c.dropped);
    names(row, &c.clamped);
    row.push_str(digits.format(c.max_residual));
}

impl RunFiles {
    /// Creates the directory and the files, with the CSV header.
    pub fn create(dir: &Path, info: &ModelInfo, tips: &[usize]) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)
            .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", dir.display())))?;
        // Rows of 1–2 kB: a buffer of a few hundred rows writes the file in
        // few system calls (the rows are flushed when the run ends or fails).
        let mut csv = create_with(&dir.join(TIMESERIES), 512 << 10)?;
        writeln!(csv, "{}", csv_header(info, tips).join(","))?;
        let events = create(&dir.join(EVENTS))?;
        Ok(RunFiles {
            csv,
            row: String::new(),
            events,
            dir: dir.to_path_buf(),
        })
    }

    /// Flushes the series and writes the summary and, for a semi-flat
    /// controller, its per-update records ([`UPDATES`]).
    pub fn finish(mut self, scenario: &Scenario, summary: &Summary) -> std::io::Result<()> {
        self.csv.flush()?;
        self.events.flush()?;
        if let Some(records) = &scenario.records {
            let records = records.lock().unwrap_or_else(|e| e.into_inner());
            let mut out = BufWriter::new(File::create(self.dir.join(UPDATES))?);
            for r in records.iter() {
                let line = serde_json::to_string(r).expect("records serialize");
                writeln!(out, "{line}")?;
            }
            out.flush()?;
        }
        let summary = summary_json(scenario, summary);
        let text = serde_json::to_string_pretty(&summary).expect("summaries serialize");
        std::fs::write(self.dir.join(SUMMARY), text + "\n")
    }
}

impl Observer for RunFiles {
    fn sample(&mut self, sample: &Sample) -> std::io::Result<()> {
        self.row.clear();
        csv_row(sample, &mut self.row);
        self.row.push('\n');
        self.csv.write_all(self.row.as_bytes())
    }

    fn event(&mut self, event: &Event) -> std::io::Result<()> {
        let line = serde_json::to_string(event).expect("events serialize");
        writeln!(self.events, "{line}")?;
        self.events.flush()
    }
}

/// The summary file: the runtime's summary plus what the run was.
pub fn summary_json(scenario: &Scenario, summary: &Summary) -> serde_json::Value {
    let mut v = serde_json::to_value(summary).expect("summaries serialize");
    v["scenario"] = serde_json::Value::String(scenario.name.clone());
    v["completed"] = serde_json::Value::Bool(summary.failure.is_none());
    v["dissipated_total"] = summary.dissipated.total().into();
    if let Some(records) = &scenario.records {
        let records = records.lock().unwrap_or_else(|e| e.into_inner());
        v["controller_summary"] = controller_summary(&records);
    }
    v
}

/// The semi-flat controller's updates in brief: the solver, how often each
/// goal was dropped, unmet or met, each joint clamped, the phases, the
/// largest residual of a goal it kept, and the updates whose plan failed
/// in a phase that holds its posture (their command is the held posture).
pub fn controller_summary(records: &[UpdateRecord]) -> serde_json::Value {
    let mut dropped: BTreeMap<&str, usize> = BTreeMap::new();
    let mut active: BTreeMap<&str, usize> = BTreeMap::new();
    let mut clamped: BTreeMap<&str, usize> = BTreeMap::new();
    let mut unmet: BTreeMap<&str, usize> = BTreeMap::new();
    let mut phases: Vec<(f64, &str)> = Vec::new();
    let mut max_residual: f64 = 0.0;
    for r in records {
        for g in &r.dropped {
            *dropped.entry(g).or_default() += 1;
        }
        for g in &r.unmet {
            *unmet.entry(g).or_default() += 1;
        }
        for g in &r.active {
            *active.entry(g).or_default() += 1;
        }
        for c in &r.clamped {
            *clamped.entry(&c.joint).or_default() += 1;
        }
        if phases.last().is_none_or(|(_, p)| *p != r.phase) {
            phases.push((r.t, &r.phase));
        }
        for g in &r.goals {
            if g.status == GoalStatus::Active {
                max_residual = max_residual.max(g.residual.abs());
            }
        }
    }
    serde_json::json!({
        "updates": records.len(),
        "phases": phases.iter().map(|(t, p)| serde_json::json!({"t": t, "phase": p})).collect::<Vec<_>>(),
        "goal_updates_active": active,
        "goal_updates_dropped": dropped,
        "goal_updates_unmet": unmet,
        "solver": records.last().map(|r| r.solver),
        "joint_updates_clamped": clamped,
        "max_active_goal_residual": max_residual,
        "failed_updates": records.iter().filter(|r| r.failure.is_some()).count(),
        "stop_held_updates": records.iter().filter(|r| r.stop_held).count(),
    })
}
