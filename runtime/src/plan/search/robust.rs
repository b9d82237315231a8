//! Robustness of the searched touchdown to an error of its inclination
//! (ours; issue 10): the landing must also land from the same touchdown
//! turned about its COM by each of the given errors — the posture and the
//! joint speeds as planned, the base velocity that keeps the fall's
//! momentum (COM velocity and zero angular momentum), the body tilted as a
//! misjudged inclination would tilt it, one pair of feet touching first.
//!
//! A turned touchdown is a trial run of `horizon` s: with the landing's
//! controller (the scenario's semi-flat controller, rebuilt for each
//! trial, and the run's own integrator and output settings) it must land —
//! settle on its feet by the run's outcome criterion — within the horizon
//! (the trial ends once it has been settled for `settled_for` s); without
//! one, with the servos holding the posture (at the search horizon's
//! integrator settings), no protected point may reach the ground in it. (Servos holding alone predict the controlled landing
//! poorly: over 0.5 s they pass touchdowns that then crash, over 1.5 s
//! they fail low falls that land; README, "How the cat lands".)
//!
//! The search's optimum is kept when every trial lands; otherwise
//! postures are drawn around it (seeded, each joint within `spread`, a
//! joint against a stop kept there half the time, the joint speeds the
//! optimum's), ranked by the search's cost, and the cheapest `checks` of
//! them are tried in that order: the cheapest whose every trial lands
//! (and that passes the search's own horizon) is the touchdown. None
//! landing, the optimum stays and the report says why. Every core checks
//! the cheapest draw not yet taken; a check stops at its first failing
//! run, or once a cheaper draw is robust.
//!
//! The chosen touchdown is not refined further: a compass descent that
//! kept every move robust ended on the edge of the robust set, where a
//! turned touchdown between the checked errors, or a rounding change,
//! tipped it over (measured, README).

use nalgebra::SVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::model::{Model, PointRole};
use crate::numerics::Angle;
use crate::plan::search::{Best, Candidate, Point, Searcher, TouchdownOrder};
use crate::sim::outcome::Outcome;
use crate::sim::record::Discard;
use crate::sim::simulate::{SimConfig, simulate};

/// The robustness a touchdown must have (scenario: the posture search's
/// `robustness: Some((..))`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Robustness {
    /// The inclination errors the touchdown must survive, each a turn of
    /// the whole touchdown state about its COM (positive nose up; 0 runs
    /// the plan itself over the longer horizon). A check screens every
    /// error first, then tries each with the controller, in this order; a
    /// failure ends it, so the likeliest failure goes first.
    pub inclination_errors: Vec<Angle>,
    /// How long each trial runs, s: it must land within it (with the
    /// landing's controller; without one, no protected point may reach
    /// the ground in it).
    #[serde(default = "default_horizon")]
    pub horizon: f64,
    /// With the landing's controller a trial ends, landed, once it has
    /// been settled (calm by the run's outcome thresholds, on every foot
    /// and upright, at each of its output samples) for this long, s
    /// ([`SimConfig::stop_when_settled`]): a touchdown that rests that long
    /// counts as landing although the rest of the horizon is not run.
    /// `None`: each trial runs its whole horizon and must be landed at its
    /// end. In `land sweep`'s searches (cat7, 0.05–5 m) 20 of the 24
    /// trials that landed had settled 0.07–0.53 s after touchdown, the
    /// others by 1.38 s (README).
    #[serde(default = "default_settled_for")]
    pub settled_for: Option<f64>,
    /// With the landing's controller: each turned touchdown is first
    /// screened with the servos holding the posture for this long, s, and
    /// tried with the controller only if no protected point reaches the
    /// ground in it (`None`: no screen). At 1 m the screen of 0.5 s let
    /// through 163 of the 166 turned touchdowns that land (README).
    #[serde(default = "default_screen")]
    pub screen: Option<f64>,
    /// Postures drawn around the optimum when it is not robust (0: only
    /// the optimum is checked).
    #[serde(default = "default_samples")]
    pub samples: usize,
    /// The drawn postures checked at most, cheapest first: where a robust
    /// touchdown exists it is found among the cheap ones (cat7 from
    /// 0.05–1 m: the 2nd–39th of 1 500 draws, README), and where none
    /// does (above 1 m) every check is spent.
    #[serde(default = "default_checks")]
    pub checks: usize,
    /// Largest change of a joint angle in a draw.
    #[serde(default = "default_spread")]
    pub spread: Angle,
    /// The draws' seed (ChaCha8): the same seed draws the same postures.
    #[serde(default)]
    pub seed: u64,
    /// The highest fall, m, for which postures are drawn: above it (the
    /// fall's height from the COM's vertical speed at contact, v² / 2g)
    /// an optimum that is not robust is kept without drawing, and the
    /// report says so. `None`: draws at every height. (cat7 on rigid
    /// ground: robust draws found from 0.05–1.5 m; from 1.75, 2, 3 and 5 m
    /// none of the 100 cheapest lands from every error, and checking them
    /// was a quarter of `land`'s time; README.)
    #[serde(default)]
    pub draw_up_to: Option<f64>,
}

fn default_horizon() -> f64 {
    1.5
}
fn default_settled_for() -> Option<f64> {
    Some(0.5)
}
fn default_screen() -> Option<f64> {
    Some(0.5)
}
fn default_samples() -> usize {
    1500
}
fn default_checks() -> usize {
    100
}
fn default_spread() -> Angle {
    Angle::Deg(25.0)
}

/// What the robustness stage found (`prelanding.json`, `search.robustness`).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RobustnessReport {
    /// The checked errors, rad.
    pub inclination_errors: Vec<f64>,
    /// Whether the chosen touchdown survives every error.
    pub robust: bool,
    /// Why the search's optimum did not (empty when it did).
    pub optimum_failure: String,
    /// Postures drawn that are feasible at contact (their feet can touch
    /// and nothing else does), and how many of them were decided, cheapest
    /// first: every one up to the chosen (all of the `checks` cheapest
    /// when none is chosen). Dearer ones, finished or abandoned, are not
    /// counted, nor are their simulations.
    pub drawn: usize,
    pub checked: usize,
    /// The chosen draw's rank by cost among the drawn (0 = cheapest);
    /// `None` when the optimum itself is kept.
    pub chosen_rank: Option<usize>,
    /// The cost of the search's optimum, and of the chosen touchdown.
    pub optimum_cost: f64,
    pub chosen_cost: f64,
    /// `Some(limit)` when the optimum is not robust and no posture was
    /// drawn, the fall being higher than [`Robustness::draw_up_to`].
    pub draws_skipped_above: Option<f64>,
}

/// Why a check stopped: a cheaper draw is already robust.
const ABANDONED: &str = "abandoned: a cheaper draw lands from every error";

impl<M: Model<N>, const N: usize> Searcher<'_, M, N> {
    /// The search's optimum when it survives every error of `robustness`,
    /// else the cheapest drawn touchdown around it that does, else the
    /// optimum; with the report.
    pub(super) fn robust(
        &mut self,
        best: Best,
        robustness: &Robustness,
    ) -> (Best, RobustnessReport) {
        let errors: Vec<f64> = robustness
            .inclination_errors
            .iter()
            .map(|a| a.radians())
            .collect();
        let survived = self.survival(&best.0, robustness, &|| false);
        let mut report = RobustnessReport {
            inclination_errors: errors,
            robust: survived.is_ok(),
            optimum_failure: survived.err().unwrap_or_default(),
            drawn: 0,
            checked: 0,
            chosen_rank: None,
            optimum_cost: best.1.cost,
            chosen_cost: best.1.cost,
            draws_skipped_above: None,
        };
        if report.robust {
            return (best, report);
        }
        if let Some(limit) = robustness.draw_up_to
            && self.fall_height() > limit * (1.0 + 1e-9)
        {
            report.draws_skipped_above = Some(limit);
            return (best, report);
        }
        let mut drawn: Vec<(Point, Candidate)> = self
            .draw(&best.0, robustness)
            .into_iter()
            .filter_map(|p| {
                let c = self.evaluate(&p)?;
                c.cost.is_finite().then_some((p, c))
            })
            .collect();
        report.drawn = drawn.len();
        drawn.sort_by(|a, b| a.1.cost.total_cmp(&b.1.cost));
        drawn.truncate(robustness.checks);
        let checks = self.check_in_cost_order(&drawn, robustness);
        // Every draw up to the chosen one (every draw when none is chosen)
        // was decided; those past it may have been abandoned.
        let chosen = checks.iter().position(|c| c.0.is_some());
        let decided = chosen.map_or(checks.len(), |i| i + 1);
        report.checked = decided;
        self.simulations += checks[..decided].iter().map(|c| c.1).sum::<usize>();
        if let Some(i) = chosen {
            let c = checks[i].0.clone().expect("a survivor");
            report.robust = true;
            report.chosen_rank = Some(i);
            report.chosen_cost = c.cost;
            let mut history = best.2;
            history.push(c.cost);
            return ((drawn[i].0.clone(), c, history), report);
        }
        (best, report)
    }

    /// The checks of `drawn` (cheapest first), each the draw's candidate
    /// when it is robust and passes the search's horizon, with the
    /// simulations it ran. Every core takes the cheapest draw not yet
    /// taken; once a draw is robust no dearer one is taken, and those
    /// under way are abandoned at their next run. Every draw cheaper than
    /// the cheapest robust one is checked to its end, so that one is the
    /// choice a single thread checking in cost order would make (the
    /// choice does not depend on the thread count or timing); a draw
    /// dearer than it may be left unchecked (`None`).
    fn check_in_cost_order(
        &self,
        drawn: &[(Point, Candidate)],
        robustness: &Robustness,
    ) -> Vec<(Option<Candidate>, usize)> {
        use std::sync::Mutex;
        use std::sync::atomic::{AtomicUsize, Ordering::SeqCst};
        let next = AtomicUsize::new(0);
        let robust = AtomicUsize::new(usize::MAX);
        let checks = Mutex::new(vec![(None, 0); drawn.len()]);
        let workers = rayon::current_num_threads().clamp(1, drawn.len().max(1));
        rayon::scope(|scope| {
            for _ in 0..workers {
                scope.spawn(|_| {
                    loop {
                        let rank = next.fetch_add(1, SeqCst);
                        if rank >= drawn.len() || rank > robust.load(SeqCst) {
                            break;
                        }
                        let (p, c) = &drawn[rank];
                        let mut own = Searcher {
                            evaluations: 0,
                            simulations: 0,
                            reference: self.reference.clone(),
                            ..*self
                        };
                        let abandoned = || robust.load(SeqCst) < rank;
                        // The turned runs first: most draws fail there, early.
                        let survived = own.survival(p, robustness, &abandoned).is_ok();
                        let c = (survived && !abandoned()).then(|| own.feasible(c.clone()));
                        let c = c.filter(|c| c.infeasible.is_empty());
                        if c.is_some() {
                            robust.fetch_min(rank, SeqCst);
                        }
                        checks.lock().expect("no check panics")[rank] = (c, own.simulations);
                    }
                });
            }
        });
        checks.into_inner().expect("no check panics")
    }

    /// The height of the fall, m, from the COM's vertical speed at
    /// contact: v² / 2g.
    fn fall_height(&self) -> f64 {
        let v = self.fall.com_velocity[1];
        v * v / (2.0 * self.model.info().gravity)
    }

    /// Whether the touchdown at `x` lands from every turned touchdown of
    /// `robustness`, or why the first that fails does. With the landing's
    /// controller every turned touchdown is screened first (servos holding
    /// for `screen` s, cheap: most failing draws crash there early), then
    /// tried with the controller, in the errors' order. Once `abandoned`
    /// says so, no further run starts (and the touchdown counts as failed).
    fn survival(
        &mut self,
        x: &Point,
        robustness: &Robustness,
        abandoned: &dyn Fn() -> bool,
    ) -> Result<(), String> {
        let q = self
            .configuration(x)
            .ok_or_else(|| "the feet cannot touch".to_string())?;
        let mut turned = Vec::new();
        for a in &robustness.inclination_errors {
            let label = format!("turned {:+.1}°", a.radians().to_degrees());
            let t = self
                .turned(&q, a.radians())
                .ok_or_else(|| format!("{label}: a protected point touches first"))?;
            let qd = self
                .fall_velocity(x, &t)
                .ok_or_else(|| format!("{label}: no base velocity for the fall"))?;
            turned.push((label, t, qd));
        }
        if self.landing.is_some()
            && let Some(screen) = robustness.screen
        {
            for (label, t, qd) in &turned {
                if abandoned() {
                    return Err(ABANDONED.into());
                }
                self.simulations += 1;
                if let Some(e) = self.hold(t, qd, screen) {
                    return Err(format!("{label}, servos holding: {e}"));
                }
            }
        }
        for (label, t, qd) in &turned {
            if abandoned() {
                return Err(ABANDONED.into());
            }
            self.simulations += 1;
            if let Some(e) = self.trial(t, qd, robustness) {
                return Err(format!("{label}: {e}"));
            }
        }
        Ok(())
    }

    /// Why the run from (q, q̇) for `horizon` does not land: with the
    /// landing's controller it must land (settle on its feet by the
    /// run's outcome criterion) within the horizon; without one, with the
    /// servos holding the posture, no protected point may reach the
    /// ground in it. `None` when it lands (survives).
    fn trial(
        &mut self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        robustness: &Robustness,
    ) -> Option<String> {
        let horizon = robustness.horizon;
        let Some(make) = self.landing else {
            return self.hold(q, qd, horizon);
        };
        // The run's own integrator and output settings: the trial is the
        // landing a user would run from that touchdown (its outcome
        // observed at the run's samples), up to its settling.
        let config = SimConfig {
            duration: horizon,
            stop_when_settled: robustness.settled_for,
            ..self.config.clone()
        };
        let mut controller = make();
        let (summary, error) = simulate(
            self.model,
            q,
            qd,
            &config,
            self.surface,
            controller.as_mut(),
            &mut Discard,
        );
        match (error, summary.outcome) {
            (Some(e), _) => Some(e.to_string()),
            (None, Outcome::Landed { .. }) => None,
            (None, outcome) => Some(format!(
                "{} at {:.3} s (horizon {horizon} s)",
                outcome.name(),
                summary.duration
            )),
        }
    }

    /// `q` turned by `angle` about its COM and lowered onto the ground
    /// (its lowest point at height 0); `None` when that point is a
    /// protected one.
    fn turned(&self, q: &SVector<f64, N>, angle: f64) -> Option<SVector<f64, N>> {
        let model = self.model;
        let com = model.com_position(q);
        let (s, c) = angle.sin_cos();
        let (x, y) = (q[0] - com.x, q[1] - com.y);
        let mut turned = *q;
        turned[0] = com.x + c * x - s * y;
        turned[1] = com.y + s * x + c * y;
        turned[2] += angle;
        let (lowest, height) = model
            .info()
            .points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.role != PointRole::Marker)
            .map(|(i, p)| (p.role, model.point_position(i, &turned).y))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        turned[1] -= height;
        (lowest != PointRole::Protected).then_some(turned)
    }

    /// `robustness.samples` postures around `x`: each joint uniformly
    /// within the spread and its limits (a joint against a stop kept there
    /// with probability ½), the inclination too for a first-foot
    /// touchdown; the joint speeds `x`'s.
    fn draw(&self, x: &Point, robustness: &Robustness) -> Vec<Point> {
        let info = self.model.info();
        let spread = robustness.spread.radians();
        let m = self.spec.limit_margin.radians();
        let mut rng = ChaCha8Rng::seed_from_u64(robustness.seed);
        (0..robustness.samples)
            .map(|_| {
                let mut p = x.clone();
                let levelled = self.levelling.map(|(j, _)| j);
                for (j, joint) in info.joints.iter().enumerate() {
                    if Some(j) == levelled {
                        // Set by the levelling, not a coordinate.
                        continue;
                    }
                    let (lower, upper) = (joint.lower + m, (joint.upper - m).max(joint.lower + m));
                    let a = x.joints[j];
                    let at_stop = (a - lower).abs() < 1e-9 || (a - upper).abs() < 1e-9;
                    let (lo, hi) = (lower.max(a - spread), upper.min(a + spread));
                    if !(at_stop && rng.random_bool(0.5)) && lo < hi {
                        p.joints[j] = rng.random_range(lo..hi);
                    }
                }
                if self.spec.touchdown == TouchdownOrder::FirstFoot {
                    let (lo, hi) = self.fall.inclination;
                    let (lo, hi) = (
                        lo.max(x.inclination - spread),
                        hi.min(x.inclination + spread),
                    );
                    if lo < hi {
                        p.inclination = rng.random_range(lo..hi);
                    }
                }
                p
            })
            .collect()
    }
}
