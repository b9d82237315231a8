//! When a landing does not land: the bound a deformable ground sets on the
//! fall height (from the model's numbers), and the scenario again from each
//! of its lower `highest_landing` heights until one lands.

use std::path::Path;

use catland_runtime::sim::outcome::Outcome;

use crate::experiment::error::{ProductError, file};
use crate::experiment::{Landing, land};
use crate::scenario::Scenario;

/// On deformable ground, the sinking a fall needs against what the landing
/// posture allows, from the model's numbers (ours): with the springs alone
/// (no damper, no servo work) the feet of a robot of weight m g falling
/// from H sink `d = (m g + √((m g)² + 2 k m g H)) / k` (k the feet's
/// stiffness together), and a protected point that starts c above the
/// feet reaches the surface once d > c; the highest fall the posture allows
/// is `H_max = k c² / (2 m g) − c`.
pub fn deformable_bound(l: &Landing) -> Option<String> {
    let crate::scenario::GroundSpec::Deformable {
        stiffness,
        exponent,
        ..
    } = l.scenario.spec.ground
    else {
        return None;
    };
    let height = fall_height(&l.scenario)?;
    if exponent != 1.0 {
        return None;
    }
    let info = l.scenario.model.info();
    let feet = l.scenario.config.outcome.feet.len().max(1) as f64;
    let k = stiffness * feet;
    let mg = info.weight();
    let d = (mg + (mg * mg + 2.0 * k * mg * height).sqrt()) / k;
    let q = &l.scenario.q0;
    let level = l.scenario.surface.as_ref().map_or(0.0, |s| s.level());
    let (point, c) = info
        .points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.role == catland_runtime::model::PointRole::Protected)
        .map(|(i, p)| (p.name, l.scenario.model.point_position(i, q).y - level))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let h_max = k * c * c / (2.0 * mg) - c;
    Some(format!(
        "a fall from {} m on this ground needs {d:.3} m of sinking with the springs alone ({feet} feet of {stiffness} N/m); `{point}` sits {c:.3} m above the ground at contact, so the posture allows falls up to {:.2} m",
        metres(height),
        h_max.max(0.0)
    ))
}

/// The scenario again from each of its `highest_landing` heights, highest
/// first, until one lands: that landing (in `out/<name>_<H>m/`) and what
/// the higher ones did. `None` when none lands (or none is listed).
pub fn highest_landing(
    scenario: &Scenario,
    outcome: &Outcome,
    out: &Path,
) -> Result<Option<(Landing, String)>, ProductError> {
    let gravity = scenario.model.info().gravity;
    remove_earlier_attempts(&scenario.name, out)?;
    let own =
        fall_height(scenario).map_or("its own fall".to_string(), |h| format!("{} m", metres(h)));
    let mut attempts = vec![format!(
        "{own} {}",
        crate::scenario::run::outcome_text(outcome)
    )];
    for &h in &scenario.spec.highest_landing {
        let name = format!("{}_{}m", scenario.name, metres(h));
        let spec = crate::experiment::sweep::at_height(&scenario.spec, h, gravity);
        let attempt =
            Scenario::from_spec(spec, &name, &scenario.base).map_err(|(field, message)| {
                ProductError::Scenario {
                    name: name.clone(),
                    field,
                    message,
                }
            })?;
        let dir = out.join(&name);
        let landing = land(attempt, &dir).map_err(file(&dir))?;
        if landing.summary.outcome.is_landed() {
            return Ok(Some((landing, attempts.join(", "))));
        }
        attempts.push(format!(
            "{} m {}",
            metres(h),
            crate::scenario::run::outcome_text(&landing.summary.outcome)
        ));
        std::fs::remove_dir_all(&dir).map_err(file(&dir))?;
    }
    Ok(None)
}

/// The fall height H of a scenario: the pre-landing's, or from a drop's
/// vertical velocity at contact, H = v_y²/2g (`None` for a given state).
fn fall_height(scenario: &Scenario) -> Option<f64> {
    let gravity = scenario.model.info().gravity;
    match &scenario.spec.initial {
        crate::scenario::InitialSpec::PreLanding(p) => Some(p.height),
        crate::scenario::InitialSpec::Drop { velocity, .. } => {
            Some(velocity.1 * velocity.1 / (2.0 * gravity))
        }
        crate::scenario::InitialSpec::State { .. } => None,
    }
}

/// A height in metres as a user writes it: `0.75`, `5`.
fn metres(h: f64) -> String {
    let s = format!("{h:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Removes `out/<name>_<H>m/` folders an earlier `land` left (another
/// height may land this time).
fn remove_earlier_attempts(name: &str, out: &Path) -> Result<(), ProductError> {
    let Ok(entries) = std::fs::read_dir(out) else {
        return Ok(());
    };
    let prefix = format!("{name}_");
    for entry in entries.flatten() {
        let entry_name = entry.file_name().to_string_lossy().into_owned();
        let earlier = entry_name
            .strip_prefix(&prefix)
            .and_then(|rest| rest.strip_suffix('m'))
            .is_some_and(|h| h.parse::<f64>().is_ok());
        if earlier && entry.path().is_dir() {
            std::fs::remove_dir_all(entry.path()).map_err(file(&entry.path()))?;
        }
    }
    Ok(())
}
