//! When a landing does not land: the bound a deformable ground sets on the
//! fall height (from the model's numbers), and the scenario again from each
//! of its lower `highest_landing` heights until one lands.

use std::path::Path;

use catland_runtime::contact::deformable::cubic_step;
use catland_runtime::sim::outcome::Outcome;

use crate::experiment::error::{ProductError, file};
use crate::experiment::{Landing, land};
use crate::scenario::Scenario;

/// On deformable ground, the sinking a fall needs against what the landing
/// posture allows, from the model's numbers (ours), the servos not giving:
/// the robot as one rigid mass on its feet's springs, the load shared
/// equally — with the springs alone a robot of weight m g falling from H
/// sinks `d = (m g + √((m g)² + 2 k m g H)) / k` (k the feet's stiffness
/// together), with the damper too as [`SpringFall::sinking`] integrates
/// it — and the foot under the lowest protected point carrying its share
/// of the weight as the posture rests on its feet (the lever rule over the
/// COM between two feet), on its own spring and damper. The protected
/// point, c above the ground at contact, reaches the surface once its
/// foot sinks further than c: the highest fall the posture allows is
/// `H_max = k c² / (2 m g) − c` with the springs alone, and
/// [`SpringFall::highest_fall`] with the damper.
#[derive(Clone, Debug, PartialEq)]
pub struct DeformableBound {
    /// The fall, m.
    pub height: f64,
    /// The feet sharing the load, Ks and Cvs per foot.
    pub feet: usize,
    pub stiffness: f64,
    pub damping: f64,
    /// Sinking from `height`, the load shared equally: the springs alone,
    /// and with the damper too, m.
    pub springs_alone: f64,
    pub with_damper: f64,
    /// The lowest protected point at contact and its height above the
    /// ground, m.
    pub point: String,
    pub clearance: f64,
    /// The foot nearest the point (in x), its share of the weight as the
    /// posture rests on the feet, and its sinking from `height` under that
    /// share with the damper, m.
    pub foot: String,
    pub share: f64,
    pub resting: f64,
    /// The highest falls the clearance allows, m: with the springs alone
    /// and with the damper (equal shares), and with the damper under the
    /// resting share (`None` when the foot carries less than [`CARRIES`]
    /// of the weight).
    pub highest_springs_alone: f64,
    pub highest_with_damper: f64,
    pub highest_resting: Option<f64>,
}

/// The least share of the weight a foot carries for the resting bound.
pub const CARRIES: f64 = 1e-3;

impl DeformableBound {
    /// The bound of a scenario on deformable ground with a linear spring
    /// (`ei = 1`), a known fall height, a protected point and feet;
    /// `None` otherwise.
    pub fn of(scenario: &Scenario) -> Option<Self> {
        let crate::scenario::GroundSpec::Deformable {
            stiffness,
            exponent,
            damping,
            damping_depth,
            ..
        } = scenario.spec.ground
        else {
            return None;
        };
        let height = fall_height(scenario)?;
        if exponent != 1.0 {
            return None;
        }
        let model = scenario.model.as_ref();
        let info = model.info();
        let q = &scenario.q0;
        let level = scenario.surface.as_ref().map_or(0.0, |s| s.level());
        let (point, at) = info
            .points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.role == catland_runtime::model::PointRole::Protected)
            .map(|(i, p)| (p.name, model.point_position(i, q)))
            .min_by(|a, b| a.1.y.total_cmp(&b.1.y))?;
        let clearance = at.y - level;
        // The outcome's feet index the run's tips.
        let feet: Vec<(&str, f64)> = scenario
            .config
            .outcome
            .feet
            .iter()
            .filter_map(|&f| {
                let i = *scenario.config.tips.get(f)?;
                Some((info.points[i].name, model.point_position(i, q).x))
            })
            .collect();
        let shares = resting_shares(&feet, model.com_position(q).x);
        let (foot, share) = feet
            .iter()
            .zip(&shares)
            .min_by(|a, b| (a.0.1 - at.x).abs().total_cmp(&(b.0.1 - at.x).abs()))
            .map(|(f, &s)| (f.0.to_string(), s))?;
        let n = feet.len().max(1);
        let mg = info.weight();
        let k = stiffness * n as f64;
        let fall = |share: f64, tips: usize| SpringFall {
            mass: share * mg / info.gravity,
            gravity: info.gravity,
            feet: tips as f64,
            stiffness,
            exponent,
            damping,
            damping_depth,
        };
        let shared = fall(1.0, n);
        let resting = fall(share, 1);
        let carries = share >= CARRIES;
        Some(DeformableBound {
            height,
            feet: n,
            stiffness,
            damping,
            springs_alone: (mg + (mg * mg + 2.0 * k * mg * height).sqrt()) / k,
            with_damper: shared.sinking(height),
            point: point.to_string(),
            clearance,
            foot,
            share,
            resting: if carries {
                resting.sinking(height)
            } else {
                0.0
            },
            highest_springs_alone: (k * clearance * clearance / (2.0 * mg) - clearance).max(0.0),
            highest_with_damper: shared.highest_fall(clearance),
            highest_resting: carries.then(|| resting.highest_fall(clearance)),
        })
    }
}

/// Each foot's share of the weight as a rigid body resting on them: with
/// two, the lever rule over the COM's x `com` (clamped to [0, 1]); one
/// carries it all; more than two, or two at the same x, share equally.
pub fn resting_shares(feet: &[(&str, f64)], com: f64) -> Vec<f64> {
    match feet {
        [a, b] if a.1 != b.1 => {
            let to_a = ((b.1 - com) / (b.1 - a.1)).clamp(0.0, 1.0);
            vec![to_a, 1.0 - to_a]
        }
        _ => vec![1.0 / feet.len().max(1) as f64; feet.len()],
    }
}

impl std::fmt::Display for DeformableBound {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "a fall from {} m on this ground needs {:.3} m of sinking with the springs alone and {:.3} m with the damper too ({} feet of {} N/m and {} N·s/m, the load shared equally, the servos not giving), {:.3} m at `{}` with the load as the posture rests on its feet ({:.0} % there); `{}` sits {:.3} m above the ground at contact, so the posture allows falls up to {:.2} m with the springs alone, {:.2} m with the damper",
            metres(self.height),
            self.springs_alone,
            self.with_damper,
            self.feet,
            self.stiffness,
            self.damping,
            self.resting,
            self.foot,
            100.0 * self.share,
            self.point,
            self.clearance,
            self.highest_springs_alone,
            self.highest_with_damper,
        )?;
        match self.highest_resting {
            Some(h) => write!(f, ", {h:.2} m with the resting load"),
            None => write!(f, " (its foot carries almost nothing at rest)"),
        }
    }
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

/// The 1-D fall's longest time step, s (RK4: cat7's sinking from 5 m to
/// 1.4e-8 m of the same fall at 1e-5 s, its highest fall to 6e-8 m, in a
/// tenth of the time); a lighter or stiffer foot takes a fiftieth of its
/// period and of its damping time.
const FALL_STEP: f64 = 1e-4;
/// No fall takes longer than this to turn, s.
const FALL_LIMIT: f64 = 10.0;
/// Nor more steps than these.
const FALL_STEPS: usize = 10_000_000;

impl SpringFall {
    /// The acceleration downward at sinking x and speed v (downward).
    fn acceleration(&self, x: f64, v: f64) -> f64 {
        let c = self.damping * cubic_step(x, self.damping_depth);
        let x = x.max(0.0);
        // ei = 1 (the paper's ground) without a power.
        let spring = if self.exponent == 1.0 {
            x
        } else {
            x.powf(self.exponent)
        };
        let push = self.stiffness * spring + c * v;
        self.gravity - self.feet * push.max(0.0) / self.mass
    }

    /// The deepest sinking after a fall from `height`, m: the motion from
    /// the first contact (speed √(2 g H)) to where it turns, by RK4.
    pub fn sinking(&self, height: f64) -> f64 {
        let (mut x, mut v) = (0.0, (2.0 * self.gravity * height.max(0.0)).sqrt());
        let (k, c) = (self.feet * self.stiffness, self.feet * self.damping);
        let h = FALL_STEP
            .min(0.02 * (self.mass / k).sqrt())
            .min(0.02 * self.mass / c);
        let f = |x: f64, v: f64| (v, self.acceleration(x, v));
        for _ in 0..((FALL_LIMIT / h) as usize).min(FALL_STEPS) {
            let k1 = f(x, v);
            let k2 = f(x + 0.5 * h * k1.0, v + 0.5 * h * k1.1);
            let k3 = f(x + 0.5 * h * k2.0, v + 0.5 * h * k2.1);
            let k4 = f(x + h * k3.0, v + h * k3.1);
            let (x1, v1) = (
                x + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
                v + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
            );
            if v1 <= 0.0 {
                // Turned within the step: under the step's mean
                // deceleration (v − v1)/h the deepest point is v²/2a on.
                return x + v * v * h / (2.0 * (v - v1));
            }
            (x, v) = (x1, v1);
        }
        x
    }

    /// The highest fall whose sinking stays within `clearance`, m (0 when
    /// even a fall from rest sinks further), within [`FALL_HEIGHT_TOLERANCE`]:
    /// the sinking grows with the height, so the root of `sinking(H) −
    /// clearance` is bracketed (doubling from 1 m) and closed by the
    /// Illinois variant of regula falsi (the sinking is smooth and concave
    /// in H: cat7's three bounds take 7 falls each, the bracket's
    /// included, where bisection took 16–17).
    pub fn highest_fall(&self, clearance: f64) -> f64 {
        let excess = |h: f64| self.sinking(h) - clearance;
        let (mut low, mut g_low) = (0.0, excess(0.0));
        if g_low >= 0.0 {
            return 0.0;
        }
        let (mut high, mut g_high) = (1.0, excess(1.0));
        while g_high < 0.0 {
            (low, g_low) = (high, g_high);
            high *= 2.0;
            if high > 1e4 {
                return high;
            }
            g_high = excess(high);
        }
        // The end kept twice in a row has its value halved (Illinois):
        // `replaced` is the end the last trial replaced (−1 low, 1 high).
        let mut replaced = 0i8;
        while high - low > FALL_HEIGHT_TOLERANCE {
            let secant = high - g_high * (high - low) / (g_high - g_low);
            // Never closer to an end than a tenth of the tolerance.
            let margin = 0.1 * FALL_HEIGHT_TOLERANCE;
            let mid = secant.clamp(low + margin, high - margin);
            let g = excess(mid);
            if g < 0.0 {
                (low, g_low) = (mid, g);
                if replaced == -1 {
                    g_high *= 0.5;
                }
                replaced = -1;
            } else {
                (high, g_high) = (mid, g);
                if replaced == 1 {
                    g_low *= 0.5;
                }
                replaced = 1;
            }
            // A sinking within 1e-6 of the clearance: H is found to far
            // better than the tolerance (dx/dH ≈ 0.1 for cat7).
            if g.abs() < 1e-6 * clearance {
                return mid;
            }
        }
        low
    }
}

/// How closely [`SpringFall::highest_fall`] finds the height, m.
pub const FALL_HEIGHT_TOLERANCE: f64 = 1e-4;

/// The scenario again from each of its `highest_landing` heights, highest
/// first, until one lands: that landing (in `out/<name>_<H>m/`) and what
/// the higher ones did. `None` when none lands (or none is listed).
pub fn highest_landing(
    scenario: &Scenario,
    outcome: &Outcome,
    out: &Path,
) -> Result<Option<(Landing, String)>, ProductError> {
    remove_earlier_attempts(&scenario.name, out)?;
    let own =
        fall_height(scenario).map_or("its own fall".to_string(), |h| format!("{} m", metres(h)));
    let mut attempts = vec![format!(
        "{own} {}",
        crate::scenario::run::outcome_text(outcome)
    )];
    for &h in &scenario.spec.highest_landing {
        let name = lower_name(&scenario.name, h);
        let attempt =
            from_height(scenario, h).map_err(|(field, message)| ProductError::Scenario {
                name: name.clone(),
                field,
                message,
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

/// `scenario` from `height` m, named `<name>_<H>m` as [`highest_landing`]
/// names its runs; the error is the scenario's (field, message).
pub fn from_height(scenario: &Scenario, height: f64) -> Result<Scenario, (String, String)> {
    let gravity = scenario.model.info().gravity;
    let spec = crate::experiment::sweep::at_height(&scenario.spec, height, gravity);
    Scenario::from_spec(spec, &lower_name(&scenario.name, height), &scenario.base)
}

/// The scenario file `dir/<name>.ron`, or, for a name `<base>_<H>m` (a run
/// of [`highest_landing`], e.g. `paper_deformable_0.5m`), `dir/<base>.ron`
/// from H m: what the step study, the simulate benchmark and the tests
/// run by name.
pub fn load_named(dir: &Path, name: &str) -> Result<Scenario, String> {
    let lower = name
        .rsplit_once('_')
        .and_then(|(base, h)| Some((base, h.strip_suffix('m')?.parse::<f64>().ok()?)));
    match lower {
        Some((base, h)) if !dir.join(format!("{name}.ron")).exists() => {
            let s = Scenario::load(&dir.join(format!("{base}.ron"))).map_err(|e| e.to_string())?;
            from_height(&s, h).map_err(|(field, message)| format!("{name}: {field}: {message}"))
        }
        _ => Scenario::load(&dir.join(format!("{name}.ron"))).map_err(|e| e.to_string()),
    }
}

fn lower_name(name: &str, h: f64) -> String {
    format!("{name}_{}m", metres(h))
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
