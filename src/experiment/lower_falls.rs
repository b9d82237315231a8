//! When a landing does not land: the bound a deformable ground sets on the
//! fall height (from the model's numbers), and the scenario again from each
//! of its lower `highest_landing` heights until one lands.

use std::path::Path;

use catland_runtime::sim::outcome::Outcome;

use crate::experiment::error::{ProductError, file};
use crate::experiment::{Landing, land};
use crate::scenario::Scenario;

/// On deformable ground, the sinking a fall needs against what the landing
/// posture allows, from the model's numbers (ours): the robot as one rigid
/// mass on its feet's springs, the load shared equally, the servos not
/// giving. With the springs alone a robot of weight m g falling from H
/// sinks `d = (m g + √((m g)² + 2 k m g H)) / k` (k the feet's stiffness
/// together); with the damper too, as [`SpringFall::sinking`] integrates
/// it. A protected point that starts c above the feet reaches the surface
/// once the sinking exceeds c: the highest fall the posture allows is
/// `H_max = k c² / (2 m g) − c` with the springs alone, and
/// [`SpringFall::highest_fall`] with the damper.
pub fn deformable_bound(l: &Landing) -> Option<String> {
    let crate::scenario::GroundSpec::Deformable {
        stiffness,
        exponent,
        damping,
        damping_depth,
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
    let fall = SpringFall {
        mass: mg / info.gravity,
        gravity: info.gravity,
        feet,
        stiffness,
        exponent,
        damping,
        damping_depth,
    };
    Some(format!(
        "a fall from {} m on this ground needs {d:.3} m of sinking with the springs alone and {:.3} m with the damper too ({feet} feet of {stiffness} N/m and {damping} N·s/m, the load shared equally, the servos not giving); `{point}` sits {c:.3} m above the ground at contact, so the posture allows falls up to {:.2} m with the springs alone, {:.2} m with the damper",
        metres(height),
        fall.sinking(height),
        h_max.max(0.0),
        fall.highest_fall(c),
    ))
}

/// A rigid mass falling onto `feet` equal tips of the deformable ground
/// (paper Eq. 11, SPEC.md §5): each pushes `Ks x^ei + C(x) ẋ`, no pull,
/// `C = Cvs · s²(3 − 2s)` with `s = x / di` clamped to [0, 1]; x the
/// sinking.
#[derive(Clone, Copy, Debug)]
pub struct SpringFall {
    /// kg.
    pub mass: f64,
    /// m/s².
    pub gravity: f64,
    /// The tips sharing the load.
    pub feet: f64,
    /// Ks per tip, N/m^ei.
    pub stiffness: f64,
    /// ei.
    pub exponent: f64,
    /// Cvs per tip, N·s/m.
    pub damping: f64,
    /// di, m.
    pub damping_depth: f64,
}

/// The 1-D fall's time step, s (RK4: the sinking to about 1e-9 m).
const FALL_STEP: f64 = 1e-5;
/// No fall takes longer than this to turn, s.
const FALL_LIMIT: f64 = 10.0;

impl SpringFall {
    /// The acceleration downward at sinking x and speed v (downward).
    fn acceleration(&self, x: f64, v: f64) -> f64 {
        let s = (x / self.damping_depth).clamp(0.0, 1.0);
        let c = self.damping * s * s * (3.0 - 2.0 * s);
        let push = self.stiffness * x.max(0.0).powf(self.exponent) + c * v;
        self.gravity - self.feet * push.max(0.0) / self.mass
    }

    /// The deepest sinking after a fall from `height`, m: the motion from
    /// the first contact (speed √(2 g H)) to where it turns, by RK4.
    pub fn sinking(&self, height: f64) -> f64 {
        let (mut x, mut v) = (0.0, (2.0 * self.gravity * height.max(0.0)).sqrt());
        let h = FALL_STEP;
        let f = |x: f64, v: f64| (v, self.acceleration(x, v));
        for _ in 0..(FALL_LIMIT / h) as usize {
            let k1 = f(x, v);
            let k2 = f(x + 0.5 * h * k1.0, v + 0.5 * h * k1.1);
            let k3 = f(x + 0.5 * h * k2.0, v + 0.5 * h * k2.1);
            let k4 = f(x + h * k3.0, v + h * k3.1);
            let (x1, v1) = (
                x + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
                v + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
            );
            if v1 <= 0.0 {
                // Turned within the step: the deepest point is within
                // a·h²/2 (below 1e-8 m) of its ends.
                return x.max(x1);
            }
            (x, v) = (x1, v1);
        }
        x
    }

    /// The highest fall whose sinking stays within `clearance`, m (0 when
    /// even a fall from rest sinks further), by bisection: the sinking
    /// grows with the height.
    pub fn highest_fall(&self, clearance: f64) -> f64 {
        if self.sinking(0.0) >= clearance {
            return 0.0;
        }
        let mut high = 1.0;
        while self.sinking(high) < clearance {
            high *= 2.0;
            if high > 1e4 {
                return high;
            }
        }
        let mut low = 0.0;
        while high - low > 1e-4 {
            let mid = 0.5 * (low + high);
            if self.sinking(mid) < clearance {
                low = mid;
            } else {
                high = mid;
            }
        }
        low
    }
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
