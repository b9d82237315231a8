//! The pre-landing phase (paper §3.1, Eq. 7) on cat7: the posture and the
//! contact placement, the hard rows of Eq. (7) (impact law, restitution law,
//! COM velocity of the fall, zero angular momentum) to 1e-10, hand-checkable
//! cases, the clamp-and-drop order, the optimiser against a fine scan, no
//! NaN anywhere in the range, and a scenario-file spec.

use catland::models::cat7;
use catland_runtime::Model as _;
use catland_runtime::dynamics::impact::{ImpactConstraint, solve_impact};
use catland_runtime::plan::prelanding::{
    Angle, Axis, ContactSolution, JointTarget, PreGoal, PreLandingSpec, Restitution,
    contact_configuration, optimise, solve_contact,
};
use catland_runtime::sim::simulate::SimConfig;
use nalgebra::{SVector, Vector2};

type V8 = SVector<f64, 8>;

fn v8(v: &[f64]) -> V8 {
    V8::from_column_slice(v)
}

/// Checks the hard rows of Eq. (7) on a solution and returns the largest
/// violation.
fn hard_rows(s: &ContactSolution, spec: &PreLandingSpec) -> f64 {
    let m = cat7::Model;
    let q = v8(&s.q);
    let (qm, qp) = (v8(&s.qd_minus), v8(&s.qd_plus));
    let c = cat7::INFO.point_index(&s.contact_tip).unwrap();
    let j = m.point_jacobian(c, &q);
    let rho = Vector2::from(s.contact_impulse);
    let impact = (m.mass_matrix(&q) * (qp - qm) - j.transpose() * rho).amax();
    let (vm, vp) = (j * qm, j * qp);
    let restitution = (vp.x + spec.restitution.tangential * vm.x)
        .abs()
        .max((vp.y + spec.restitution.normal * vm.y).abs());
    let mass = cat7::INFO.total_mass;
    let v = (2.0 * 9.81 * spec.height).sqrt();
    let p = m.linear_momentum_rows(&q) * qm;
    let momentum = (p.x / mass)
        .abs()
        .max((p.y / mass + v).abs())
        .max((m.angular_momentum_row(&q) * qm)[0].abs());
    impact.max(restitution).max(momentum)
}

fn deg(d: f64) -> f64 {
    d.to_radians()
}

#[test]
fn posture_converts_absolute_segment_angles() {
    let spec = PreLandingSpec::paper_cat7();
    let theta = deg(20.0);
    let (q, c, reasons) = contact_configuration(&cat7::Model, &spec, theta).unwrap();
    assert!(reasons.is_empty(), "{reasons:?}");
    // SPEC §7: qw = 84°; absolute segment angles −3, +3, +3, −3 degrees.
    assert!((q[2] - theta).abs() < 1e-14);
    assert!((q[3] - deg(84.0)).abs() < 1e-14);
    assert!((q[4] - (deg(-3.0) - theta)).abs() < 1e-14);
    assert!((q[5] - deg(6.0)).abs() < 1e-14);
    assert!((q[6] - (deg(3.0) - theta - deg(84.0))).abs() < 1e-14);
    assert!((q[7] - deg(-6.0)).abs() < 1e-14);
    let mut angles = [0.0; 8];
    cat7::Model.body_angles(&q, &mut angles);
    let body = |n: &str| cat7::INFO.bodies.iter().position(|b| b.name == n).unwrap();
    for (name, a) in [
        ("front_thigh", -3.0),
        ("front_shank", 3.0),
        ("back_thigh", 3.0),
        ("back_shank", -3.0),
    ] {
        assert!((angles[body(name)] - deg(a)).abs() < 1e-13, "{name}");
    }
    // The lowest tip is on the ground at the origin, the other above.
    let m = cat7::Model;
    let p = m.point_position(c, &q);
    assert!(p.norm() < 1e-14);
    for t in ["rear_tip", "front_tip"] {
        let y = m.point_position(cat7::INFO.point_index(t).unwrap(), &q).y;
        assert!(y >= -1e-14, "{t}: {y}");
    }
    assert_eq!(cat7::INFO.points[c].name, "rear_tip");
}

/// Hand case: no goal at all, plastic impact. The last level (smallest
/// joint speeds) gives q̇⁻ = 0 for the joints, so the robot falls as one
/// rigid body: q̇⁻ = [0, −√(2gH), 0, 0…] exactly; q̇⁺ is then the plastic
/// impact of Eq. (3), checked against the independent `solve_impact`.
#[test]
fn hand_case_rigid_fall_plastic_impact() {
    let mut spec = PreLandingSpec::paper_cat7();
    spec.goals.clear();
    spec.restitution = Restitution {
        tangential: 0.0,
        normal: 0.0,
    };
    spec.height = 1.0;
    let s = solve_contact(&cat7::Model, &spec, deg(10.0)).unwrap();
    let v = (2.0 * 9.81f64).sqrt();
    let expected = [0.0, -v, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    for (a, b) in s.qd_minus.iter().zip(expected) {
        assert!((a - b).abs() < 1e-10, "{:?}", s.qd_minus);
    }
    assert!(s.clamped_joints.is_empty());
    assert!(hard_rows(&s, &spec) < 1e-10);
    // J q̇⁺ = 0 (plastic), Δ(M̄ q̇) = Jᵀρ inside hard_rows.
    assert!(s.tip_velocity_after[0].abs() < 1e-10 && s.tip_velocity_after[1].abs() < 1e-10);
    let q = v8(&s.q);
    let c = cat7::INFO.point_index("rear_tip").unwrap();
    let contact =
        ImpactConstraint::contact("rear_tip", &cat7::Model.point_jacobian(c, &q), 0.0, 0.0);
    let r = solve_impact(&cat7::Model.mass_matrix(&q), &v8(&s.qd_minus), &[contact]).unwrap();
    assert!(r.released.is_empty() && r.sliding().is_empty());
    assert!((r.qd_plus - v8(&s.qd_plus)).amax() < 1e-10);
    assert!((r.impulses[0].impulse[0] - s.contact_impulse[0]).abs() < 1e-10);
    assert!((r.impulses[0].impulse[1] - s.contact_impulse[1]).abs() < 1e-10);
    // Pushing, and the tip's approach velocity is the fall speed.
    assert!(s.contact_impulse[1] > 0.0);
    assert!((s.tip_velocity_before[1] + v).abs() < 1e-10);
}

/// Hand case: unlimited motors, the paper's goals. The tip can be stopped
/// before contact (goals 1, 2) with the waist still (goal 5); then the tip
/// does not approach, so the impulse is 0 and q̇⁺ = q̇⁻ — goals 3, 4 (which
/// conflict with 1, 2) are left unmet by exactly their target.
#[test]
fn hand_case_unlimited_motors_stop_the_tip() {
    let mut spec = PreLandingSpec::paper_cat7();
    spec.speed_limit = Some(f64::INFINITY);
    let s = solve_contact(&cat7::Model, &spec, deg(10.0)).unwrap();
    assert!(s.clamped_joints.is_empty() && s.dropped_goals.is_empty());
    let scale = s.qd_minus.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    assert!(hard_rows(&s, &spec) < 1e-10 * scale);
    for k in 0..2 {
        assert!(s.tip_velocity_before[k].abs() < 1e-10);
        assert!(s.tip_velocity_after[k].abs() < 1e-10);
        assert!(s.contact_impulse[k].abs() < 1e-10);
    }
    // The joint speeds are large (a straight leg is a poor lever), so
    // compare relative to them.
    for (a, b) in s.qd_minus.iter().zip(&s.qd_plus) {
        assert!((a - b).abs() < 1e-10 * scale, "{a} {b}");
    }
    assert!(s.qd_minus[3].abs() < 1e-10, "waist speed goal");
    let bw_h = cat7::INFO.weight() * 0.01;
    let g = &s.goals;
    assert!(g[0].residual.abs() < 1e-10 && g[1].residual.abs() < 1e-10);
    assert!(g[2].residual.abs() < 1e-10, "target x is 0");
    assert!((g[3].residual + bw_h).abs() < 1e-10, "{}", g[3].residual);
    assert!(g[4].residual.abs() < 1e-10);
    // The joint speeds this needs are far beyond the motors' 6.2 rad/s.
    let fastest = s.qd_minus[3..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(fastest > 6.2, "{fastest}");
}

/// Hand case: only the impulse goals, unlimited motors: ρ = BW·[0, h]
/// exactly, with the restitution law holding.
#[test]
fn impulse_goals_are_met_when_alone() {
    let mut spec = PreLandingSpec::paper_cat7();
    spec.speed_limit = Some(f64::INFINITY);
    spec.goals = vec![PreGoal::Impulse(Axis::X), PreGoal::Impulse(Axis::Y)];
    let s = solve_contact(&cat7::Model, &spec, deg(-20.0)).unwrap();
    assert!(hard_rows(&s, &spec) < 1e-10);
    let bw = cat7::INFO.weight();
    assert!(s.contact_impulse[0].abs() < 1e-10);
    assert!((s.contact_impulse[1] - 0.01 * bw).abs() < 1e-10);
    assert!(s.rotational_residual < 1e-10);
}

/// Clamp-and-drop (paper §3.1): each clamp drops the lowest-priority goal
/// still active, so the dropped goals are always the last k of the list,
/// in reverse order, k = number of clamped joints (at most the goals).
#[test]
fn clamp_and_drop_order() {
    let base = PreLandingSpec::paper_cat7();
    let names: Vec<String> = solve_contact(&cat7::Model, &base, 0.0)
        .unwrap()
        .goals
        .iter()
        .map(|g| g.name.clone())
        .collect();
    let mut partial = 0;
    for h in [
        1e-6, 1e-4, 0.001, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 5.0,
    ] {
        for theta in [-40.0, -10.0, 0.0, 20.0] {
            let mut spec = base.clone();
            spec.height = h;
            let s = solve_contact(&cat7::Model, &spec, deg(theta)).unwrap();
            assert!(hard_rows(&s, &spec) < 1e-10, "H {h} θ {theta}");
            let k = s.clamped_joints.len();
            let expect: Vec<String> = names.iter().rev().take(k).cloned().collect();
            assert_eq!(s.dropped_goals, expect, "H {h} θ {theta}");
            for (g, name) in s.goals.iter().zip(&names) {
                assert_eq!(g.active, !s.dropped_goals.contains(name));
                if g.active && g.priority <= 2 {
                    // Active tip goals are met (they never conflict with the hard rows).
                    assert!(g.residual.abs() < 1e-9, "H {h} θ {theta}: {g:?}");
                }
            }
            for c in &s.clamped_joints {
                assert!((c.speed.abs() - 6.2).abs() < 1e-12);
                let j = cat7::INFO.joint_index(&c.name).unwrap();
                let coord = cat7::INFO.joints[j].coordinate;
                assert!((s.qd_minus[coord] - c.speed).abs() < 1e-10);
            }
            for j in cat7::INFO.joints {
                assert!(s.qd_minus[j.coordinate].abs() <= 6.2 + 1e-9, "H {h}");
            }
            if k > 0 && k < 5 {
                partial += 1;
            }
            if h >= 5.0 {
                // A 5 m fall saturates (nearly) every motor (paper: all five).
                assert!(k >= 4, "θ {theta}: {k}");
            }
            if h <= 1e-6 {
                assert_eq!(k, 0);
            }
        }
    }
    assert!(partial > 0, "no case with some but not all joints clamped");
}

fn finite(s: &ContactSolution) -> bool {
    s.q.iter()
        .chain(&s.qd_minus)
        .chain(&s.qd_plus)
        .chain(&s.contact_impulse)
        .chain(&s.tip_velocity_after)
        .chain(&s.tip_velocity_before)
        .all(|v| v.is_finite())
        && s.joint_impulses
            .iter()
            .all(|j| j.parallel.is_finite() && j.perpendicular.is_finite())
        && s.terms.cost.is_finite()
        && s.terms.stability_index.is_finite()
        && s.goals.iter().all(|g| g.residual.is_finite())
}

#[test]
fn no_nan_anywhere_in_the_range() {
    let spec = PreLandingSpec::paper_cat7();
    let mut feasible = 0;
    for i in 0..=320 {
        let theta = deg(-80.0 + 0.5 * i as f64);
        let s = solve_contact(&cat7::Model, &spec, theta).unwrap();
        assert!(finite(&s), "θ = {theta}");
        assert!(hard_rows(&s, &spec) < 1e-9, "θ = {theta}");
        assert!(s.rotational_residual < 1e-9);
        feasible += usize::from(s.feasible);
        if !s.feasible {
            assert!(!s.infeasible_reasons.is_empty());
            assert!(s.terms.cost >= spec.infeasible_cost);
        }
    }
    assert!(feasible > 0);
}

#[test]
fn optimiser_finds_the_minimum_of_its_cost_curve() {
    let spec = PreLandingSpec::paper_cat7();
    let r = optimise(&cat7::Model, &spec, None, &SimConfig::default()).unwrap();
    let best = &r.optimum;
    assert!(best.feasible);
    // The optimum is no worse than any point the search evaluated.
    for p in &r.cost_curve {
        if p.feasible {
            assert!(best.terms.cost <= p.terms.cost + 1e-12);
        }
    }
    assert!(
        r.cost_curve
            .windows(2)
            .all(|w| w[0].inclination <= w[1].inclination)
    );
    assert_eq!(r.cost_curve.iter().filter(|p| !p.refinement).count(), 41);
    // A fine independent scan finds nothing better (beyond its own spacing).
    let (lo, hi) = (-80.0, 80.0);
    let n = 3201;
    let mut fine_best = (f64::INFINITY, 0.0);
    for i in 0..n {
        let theta = deg(lo + (hi - lo) * i as f64 / (n - 1) as f64);
        let s = solve_contact(&cat7::Model, &spec, theta).unwrap();
        if s.feasible && s.terms.cost < fine_best.0 {
            fine_best = (s.terms.cost, theta);
        }
    }
    assert!(
        best.terms.cost <= fine_best.0 + 1e-6 * fine_best.0.abs().max(1.0),
        "optimiser {} at {:.3}°, fine scan {} at {:.3}°",
        best.terms.cost,
        best.inclination.to_degrees(),
        fine_best.0,
        fine_best.1.to_degrees()
    );
    assert!((best.inclination - fine_best.1).abs() < deg(0.1));
}

/// A spec as a scenario file holds it.
#[test]
fn spec_from_ron() {
    let text = r#"(
        posture: {
            "qw": Relative(Deg(84.0)),
            "qft": Absolute(Deg(-3.0)), "qfs": Absolute(Deg(3.0)),
            "qbt": Absolute(Deg(3.0)), "qbs": Absolute(Deg(-3.0)),
        },
        height: 5.0,
        inclination_range: (Deg(-80.0), Deg(80.0)),
        weights: (stability: 500.0, tip_velocity: 1000.0, harmful_impulse: 500.0),
        grid_points: 41,
        search: Paper,
    )"#;
    let spec: PreLandingSpec = ron::from_str(text).unwrap();
    assert_eq!(spec, PreLandingSpec::paper_cat7());
    // Without `search`, the posture search (ours) is the default.
    let ours: PreLandingSpec = ron::from_str(&text.replace("search: Paper,", "")).unwrap();
    assert!(matches!(
        ours.search,
        catland_runtime::plan::prelanding::Search::Posture(_)
    ));
    let bad = text.replace("\"qbs\"", "\"qbx\"");
    let spec: PreLandingSpec = ron::from_str(&bad).unwrap();
    let e = solve_contact(&cat7::Model, &spec, 0.0).unwrap_err();
    assert!(e.to_string().contains("qbx"), "{e}");
    assert!(matches!(
        spec.posture.get("qbx"),
        Some(JointTarget::Absolute(Angle::Deg(_)))
    ));
    assert!(ron::from_str::<PreLandingSpec>(&text.replace("height", "heigth")).is_err());
}

/// The figures set beside the paper's (SPEC.md §8), pinned: the optimum
/// inclination of our reading (33.99°; the paper reports 46.9°), four
/// joints clamped at the 6.2 rad/s limit with the goals they dropped, and
/// the laws a hand check confirms: the tip's normal velocity reversed by
/// e = 0.05 and its tangential one stopped (Eq. 3), the harmful impulse the
/// sum of the perpendicular in-joint impulses, and the cost the paper's
/// weighted sum (Eq. 7).
#[test]
fn cat7_paper_optimum_for_5_m() {
    let spec = PreLandingSpec::paper_cat7();
    let r = optimise(&cat7::Model, &spec, None, &SimConfig::default()).unwrap();
    let s = &r.optimum;
    assert!(finite(s));
    assert!(
        (s.inclination.to_degrees() - 33.99).abs() < 0.05,
        "{}",
        s.inclination.to_degrees()
    );
    assert_eq!(s.contact_tip, "rear_tip");
    let clamped: Vec<(&str, f64)> = s
        .clamped_joints
        .iter()
        .map(|c| (c.name.as_str(), c.speed))
        .collect();
    assert_eq!(
        clamped,
        [("qbs", -6.2), ("qw", 6.2), ("qft", 6.2), ("qfs", -6.2)]
    );
    assert_eq!(
        s.dropped_goals,
        [
            "qw speed = 0",
            "contact impulse Y = target",
            "contact impulse X = target",
            "contact velocity Y = 0"
        ]
    );
    let (before, after) = (s.tip_velocity_before, s.tip_velocity_after);
    assert!(before[1] < -9.0, "{before:?}");
    assert!((after[1] + 0.05 * before[1]).abs() < 1e-9, "{after:?}");
    assert!(after[0].abs() < 1e-9, "{after:?}");
    // Our figures beside the paper's [0.63, −9.84] m/s and
    // [2.47e-2, 3.39e-1] N·s (SPEC.md §8 explains the difference).
    assert!((before[1] + 9.479).abs() < 1e-3, "{before:?}");
    let p = s.contact_impulse;
    assert!(
        (p[0] - 0.431).abs() < 1e-3 && (p[1] - 7.189).abs() < 1e-3,
        "{p:?}"
    );
    let harmful: f64 = s.joint_impulses.iter().map(|j| j.perpendicular.abs()).sum();
    assert!((harmful - s.terms.harmful_impulse).abs() < 1e-12);
    let t = &s.terms;
    let w = &spec.weights;
    let cost = w.stability * t.stability_index
        + w.tip_velocity * t.tip_speed
        + w.harmful_impulse * t.harmful_impulse;
    assert!((cost - t.cost).abs() < 1e-9 * cost, "{cost} vs {}", t.cost);
    assert!((t.cost - 1211.14).abs() < 0.5, "{}", t.cost);
    // The cost curve's grid (41 points) is feasible somewhere and has its
    // minimum at the optimum.
    let grid: Vec<_> = r.cost_curve.iter().filter(|p| !p.refinement).collect();
    assert_eq!(grid.len(), 41);
    let best = grid
        .iter()
        .filter(|p| p.feasible)
        .map(|p| p.terms.cost)
        .fold(f64::INFINITY, f64::min);
    assert!(best.is_finite(), "no feasible grid point");
    assert!(t.cost <= best + 1e-9, "{} > {best}", t.cost);
}
