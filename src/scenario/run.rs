//! Runs a scenario and writes its files (`land simulate`).

use std::path::Path;

use catland_runtime::sim::record::Summary;
use catland_runtime::sim::simulate::SimError;

use crate::scenario::Scenario;
use crate::scenario::output::RunFiles;

/// Simulates `scenario` into `dir`. The files are complete up to the end
/// or the failure; the failure is returned beside the summary.
pub fn run_scenario(
    scenario: &mut Scenario,
    dir: &Path,
) -> std::io::Result<(Summary, Option<SimError>)> {
    let mut files = RunFiles::create(dir, scenario.model.info(), &scenario.config.tips)?;
    let (summary, error) = scenario.run(&mut files);
    files.finish(scenario, &summary)?;
    Ok((summary, error))
}

/// One line for a run's outcome: `landed (settled 0.62 s after touchdown)`,
/// `crashed: nose at 0.185 s, 1.6 m/s`, …
pub fn outcome_text(outcome: &catland_runtime::sim::outcome::Outcome) -> String {
    use catland_runtime::sim::outcome::Outcome;
    match outcome {
        Outcome::Landed { settle_time, .. } => {
            format!("landed (settled {settle_time:.3} s after the first touchdown)")
        }
        Outcome::Crashed { point, t, speed } => {
            format!("crashed: `{point}` reached the ground at {t:.3} s, {speed:.2} m/s")
        }
        Outcome::TippedOver { settled_at, reason } => {
            format!("tipped over (at rest from {settled_at:.3} s; {reason})")
        }
        Outcome::NotSettled => "not settled".into(),
        Outcome::Failed { reason } => format!("failed: {reason}"),
    }
}
