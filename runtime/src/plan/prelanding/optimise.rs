//! The searches over the contact instant: paper Eq. (7)'s one-dimensional
//! inclination search ([`optimise`] with `search: Paper`: grid, then golden
//! section) and the posture search ([`crate::plan::search`], the default)
//! reported as a [`PreLandingResult`].

use nalgebra::{SVector, Vector2};

use crate::contact::{Friction, Surface};
use crate::dynamics::in_joint::in_joint_impulses;
use crate::model::Model;
use crate::numerics::golden::golden_section;
use crate::plan::prelanding::cost::revolute_summaries;
use crate::plan::prelanding::eq7::solve_resolved;
use crate::plan::prelanding::resolve::{Resolved, configuration, resolve};
use crate::plan::prelanding::{
    ContactSolution, CostTerms, CurvePoint, PostureReport, PreLandingError, PreLandingResult,
    PreLandingSpec, Search,
};
use crate::plan::search::{self, Fall, LandingControllerFactory, Levelling, PostureSearch};
use crate::sim::simulate::SimConfig;

/// The 1-D search over the inclination: grid scan, then golden-section
/// refinement between the best feasible grid point's neighbours.
pub fn optimise<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    surface: Option<&dyn Surface>,
    config: &SimConfig,
) -> Result<PreLandingResult, PreLandingError> {
    optimise_landing(model, spec, surface, config, None)
}

/// [`optimise`], the posture search's robustness stage running the
/// landing's own controller (`landing` builds a fresh one per run; servos
/// holding the posture without it).
pub fn optimise_landing<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    surface: Option<&dyn Surface>,
    config: &SimConfig,
    landing: Option<LandingControllerFactory>,
) -> Result<PreLandingResult, PreLandingError> {
    let r = resolve(model.info(), spec)?;
    if let Search::Posture(search) = &spec.search {
        return posture(model, spec, search, &r, surface, config, landing);
    }
    let (lo, hi) = (
        spec.inclination_range.0.radians(),
        spec.inclination_range.1.radians(),
    );
    let n = spec.grid_points;
    let mut curve = Vec::new();
    let eval = |theta: f64, refinement: bool, curve: &mut Vec<CurvePoint>| {
        let s = solve_resolved(model, spec, &r, theta);
        curve.push(CurvePoint {
            inclination: theta,
            feasible: s.feasible,
            refinement,
            terms: s.terms,
        });
        s
    };
    let grid: Vec<f64> = (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect();
    let mut best: Option<(usize, ContactSolution)> = None;
    for (i, &theta) in grid.iter().enumerate() {
        let s = eval(theta, false, &mut curve);
        if s.feasible
            && best
                .as_ref()
                .is_none_or(|(_, b)| s.terms.cost < b.terms.cost)
        {
            best = Some((i, s));
        }
    }
    let Some((i, mut best)) = best else {
        let reason = curve_reason(model, &r, &grid);
        return Err(PreLandingError::NoFeasibleInclination(reason));
    };
    // Golden section on [θ_{i−1}, θ_{i+1}].
    let [(_, s1), (_, s2)] = golden_section(
        (grid[i.saturating_sub(1)], grid[(i + 1).min(n - 1)]),
        spec.refine_tolerance,
        200,
        |theta| eval(theta, true, &mut curve),
        |s| s.terms.cost,
    );
    for s in [s1, s2] {
        if s.feasible && s.terms.cost < best.terms.cost {
            best = s;
        }
    }
    curve.sort_by(|p, q| p.inclination.total_cmp(&q.inclination));
    Ok(PreLandingResult {
        optimum: best,
        cost_curve: curve,
        search: None,
    })
}

/// The posture search ([`crate::plan::search`]) from the spec's posture and
/// from straight joints, as a [`PreLandingResult`].
fn posture<M: Model<N>, const N: usize>(
    model: &M,
    spec: &PreLandingSpec,
    search: &PostureSearch,
    r: &Resolved,
    surface: Option<&dyn Surface>,
    config: &SimConfig,
    landing: Option<LandingControllerFactory>,
) -> Result<PreLandingResult, PreLandingError> {
    let info = model.info();
    let (lo, hi) = (
        spec.inclination_range.0.radians(),
        spec.inclination_range.1.radians(),
    );
    // The starts' absolute angles at the given inclination when one is.
    let theta = match &search.levelling {
        Levelling::ByJoint { inclination, .. } => inclination.radians(),
        Levelling::ByInclination => 0.0_f64.clamp(lo, hi),
    };
    let (q, _, _) = configuration(model, r, theta);
    let joints = |q: &SVector<f64, N>| info.joints.iter().map(|j| q[j.coordinate]).collect();
    let starts = vec![(theta, joints(&q)), (theta, vec![0.0; info.joints.len()])];
    let (e_t, e_n) = (spec.restitution.tangential, spec.restitution.normal);
    let fall = Fall {
        com_velocity: [
            spec.horizontal_speed,
            -(2.0 * info.gravity * spec.height).sqrt(),
        ],
        inclination: (lo, hi),
        restitution: (e_t, e_n),
        friction: surface.map_or(Friction::NoSlip, |s| s.friction()),
    };
    let found = search::search_landing(model, search, fall, &starts, surface, config, landing)?;
    let c = &found.best;
    let q = SVector::<f64, N>::from_column_slice(&c.q);
    let (qd_minus, qd_plus) = (
        SVector::<f64, N>::from_column_slice(&c.qd_minus),
        SVector::<f64, N>::from_column_slice(&c.qd_plus),
    );
    let (tip_name, impulse) = c.impulses[0].clone();
    let tip = info.point_index(&tip_name).expect("a foot");
    let on_points: Vec<(usize, Vector2<f64>)> = c
        .impulses
        .iter()
        .map(|(n, p)| {
            (
                info.point_index(n).expect("a foot"),
                Vector2::new(p[0], p[1]),
            )
        })
        .collect();
    let joint_impulses = in_joint_impulses(model, &q, &(qd_plus - qd_minus), &on_points, &[]).ok();
    let jac = model.point_jacobian(tip, &q);
    let (before, com_v) = (jac * qd_minus, model.com_jacobian(&q) * qd_minus);
    let com = model.com_position(&q);
    let optimum = ContactSolution {
        inclination: q[2],
        coordinates: info.coordinates.iter().map(|c| c.to_string()).collect(),
        q: c.q.clone(),
        qd_minus: c.qd_minus.clone(),
        qd_plus: c.qd_plus.clone(),
        contact_tip: tip_name,
        contact_impulse: impulse,
        tip_velocity_before: [before.x, before.y],
        tip_velocity_after: c.tip_velocity_after,
        com_position: [com.x, com.y],
        com_velocity_before: [com_v.x, com_v.y],
        angular_momentum_before: (model.angular_momentum_row(&q) * qd_minus)[0],
        joint_impulses: joint_impulses
            .as_ref()
            .map(revolute_summaries)
            .unwrap_or_default(),
        rotational_residual: joint_impulses.map_or(0.0, |j| j.rotational_residual),
        goals: Vec::new(),
        dropped_goals: Vec::new(),
        clamped_joints: Vec::new(),
        feasible: c.infeasible.is_empty(),
        infeasible_reasons: c.infeasible.clone(),
        terms: CostTerms {
            stability_index: c.stability_index,
            tip_speed: c.tip_speed,
            harmful_impulse: c.harmful_impulse,
            cost: c.cost,
        },
    };
    Ok(PreLandingResult {
        optimum,
        cost_curve: Vec::new(),
        search: Some(PostureReport {
            touchdown: search.touchdown,
            impulses: c.impulses.clone(),
            kinetic_energy_before: c.kinetic_energy_before,
            kinetic_energy_after: c.kinetic_energy_after,
            dissipated_fraction: 1.0 - c.kinetic_energy_after / c.kinetic_energy_before.max(1e-300),
            stance_load: c.stance_load,
            evaluations: found.evaluations,
            simulations: found.simulations,
            history: found.history,
            robustness: found.robustness,
        }),
    })
}

fn curve_reason<M: Model<N>, const N: usize>(model: &M, r: &Resolved, grid: &[f64]) -> String {
    let (_, _, reasons) = configuration(model, r, grid[grid.len() / 2]);
    format!(
        "e.g. at {:.1}°: {}",
        grid[grid.len() / 2].to_degrees(),
        reasons.join("; ")
    )
}
