//! Runs a scenario and writes its files (`land simulate`).

use std::path::Path;

use catland_runtime::sim::record::Summary;
use catland_runtime::sim::simulate::SimError;

use crate::output::RunFiles;
use crate::scenario::Scenario;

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
