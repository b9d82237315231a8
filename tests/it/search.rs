//! The pre-landing posture search (`runtime/src/plan/search.rs`, ours):
//! the feet it lands on, the joint limits, the energy the impact takes,
//! the horizon it guarantees, against the paper's one-dimensional search.

use catland::models::cat7;
use catland_runtime::Model as _;
use catland_runtime::contact::{Friction, RigidGround};
use catland_runtime::control::controller::HoldPosture;
use catland_runtime::numerics::Angle;
use catland_runtime::plan::prelanding::{PreLandingSpec, Search, optimise};
use catland_runtime::plan::search::{Levelling, PostureSearch, TouchdownOrder};
use catland_runtime::sim::record::Discard;
use catland_runtime::sim::simulate::{SimConfig, simulate};
use nalgebra::SVector;

type V8 = SVector<f64, 8>;

const GROUND: RigidGround = RigidGround {
    level: 0.0,
    normal_restitution: 0.05,
    tangential_restitution: 0.05,
    bounce_threshold: 0.05,
    friction: Friction::Coulomb(0.8),
    jam_force: 50.0,
};

fn config() -> SimConfig {
    let tips = ["rear_tip", "front_tip", "tail_tip"]
        .iter()
        .map(|t| cat7::INFO.point_index(t).unwrap())
        .collect();
    SimConfig {
        tips,
        ..SimConfig::default()
    }
}

fn spec(touchdown: TouchdownOrder) -> PreLandingSpec {
    PreLandingSpec {
        contact_tip: Some("rear_tip".into()),
        search: Search::Posture(Box::new(PostureSearch {
            touchdown,
            feet: Some(("rear_tip".into(), "front_tip".into())),
            ..PostureSearch::default()
        })),
        ..PreLandingSpec::paper_cat7()
    }
}

#[test]
fn both_at_once_lands_level_within_limits_and_takes_the_fall_energy() {
    let m = cat7::Model;
    let r = optimise(
        &m,
        &spec(TouchdownOrder::BothAtOnce),
        Some(&GROUND),
        &config(),
    )
    .unwrap();
    let q = V8::from_column_slice(&r.optimum.q);
    let y = |p: &str| m.point_position(cat7::INFO.point_index(p).unwrap(), &q).y;
    assert!(
        y("rear_tip").abs() < 1e-9 && y("front_tip").abs() < 1e-9,
        "both feet on the ground"
    );
    for p in ["nose", "front_knee", "rear_knee", "rump", "tail_tip"] {
        assert!(y(p) > 0.0, "{p} above the ground at contact");
    }
    for j in cat7::INFO.joints {
        let a = q[j.coordinate];
        assert!(
            a >= j.lower - 1e-12 && a <= j.upper + 1e-12,
            "{} within its limits",
            j.name
        );
    }
    let report = r.search.as_ref().expect("the posture search ran");
    assert_eq!(report.impulses.len(), 2);
    // A 5 m fall brings ~140 J; the impact must leave little of it.
    assert!(report.kinetic_energy_before > 135.0);
    assert!(
        report.dissipated_fraction > 0.95,
        "{}",
        report.dissipated_fraction
    );
    // The fall: COM velocity [0, −√(2 g H)], zero angular momentum.
    let qd = V8::from_column_slice(&r.optimum.qd_minus);
    let v = m.com_jacobian(&q) * qd;
    assert!((v.y + (2.0 * 9.81 * 5.0_f64).sqrt()).abs() < 1e-9 && v.x.abs() < 1e-9);
    assert!((m.angular_momentum_row(&q) * qd)[0].abs() < 1e-9);
    for j in cat7::INFO.joints {
        assert!(qd[j.coordinate].abs() <= j.max_speed + 1e-12);
    }
    // The horizon it promises: servos holding, no protected point on the
    // ground within 50 ms.
    let mut hold = HoldPosture { joints: 5 };
    let horizon = SimConfig {
        duration: 0.05,
        ..config()
    };
    let (summary, error) = simulate(
        &m,
        &q,
        &qd,
        &horizon,
        Some(&GROUND),
        &mut hold,
        &mut Discard,
    );
    assert!(error.is_none(), "{error:?}");
    assert!((summary.duration - 0.05).abs() < 1e-9);
    // The paper's posture and 1-D search leave much more to the servos.
    let paper = PreLandingSpec {
        search: Search::Paper,
        ..spec(TouchdownOrder::FirstFoot)
    };
    let p = optimise(&m, &paper, Some(&GROUND), &config()).unwrap();
    let ke = |qd: &[f64], q: &[f64]| {
        m.kinetic_energy(&V8::from_column_slice(q), &V8::from_column_slice(qd))
    };
    let paper_left = ke(&p.optimum.qd_plus, &p.optimum.q) / ke(&p.optimum.qd_minus, &p.optimum.q);
    assert!(
        1.0 - paper_left < report.dissipated_fraction - 0.2,
        "paper {:.3} vs search {:.3}",
        1.0 - paper_left,
        report.dissipated_fraction
    );
}

#[test]
fn first_foot_touches_only_the_rear_foot() {
    let m = cat7::Model;
    let r = optimise(
        &m,
        &spec(TouchdownOrder::FirstFoot),
        Some(&GROUND),
        &config(),
    )
    .unwrap();
    let q = V8::from_column_slice(&r.optimum.q);
    let y = |p: &str| m.point_position(cat7::INFO.point_index(p).unwrap(), &q).y;
    assert!(y("rear_tip").abs() < 1e-12);
    for p in [
        "front_tip",
        "tail_tip",
        "nose",
        "front_knee",
        "rear_knee",
        "rump",
    ] {
        assert!(y(p) > 0.0, "{p} above the ground");
    }
    let report = r.search.unwrap();
    assert_eq!(report.impulses.len(), 1);
    assert_eq!(report.impulses[0].0, "rear_tip");
    assert!(report.evaluations > 10 && report.simulations > 0);
    assert!(
        report.history.windows(2).all(|w| w[1] < w[0]),
        "accepted moves lower the cost"
    );
}

/// `levelling: ByJoint`: at a given chest inclination 10° off the free
/// search's, a levelling joint puts both feet on the ground; the
/// inclination stays the given one; the cheapest of the joints wins.
#[test]
fn a_levelling_joint_puts_both_feet_down_at_a_given_inclination() {
    let m = cat7::Model;
    let free = optimise(
        &m,
        &spec(TouchdownOrder::BothAtOnce),
        Some(&GROUND),
        &config(),
    )
    .unwrap();
    let with = |joints: &[&str], inclination: f64| {
        let mut s = spec(TouchdownOrder::BothAtOnce);
        let Search::Posture(p) = &mut s.search else {
            unreachable!()
        };
        p.levelling = Levelling::ByJoint {
            joints: joints.iter().map(|j| j.to_string()).collect(),
            inclination: Angle::Rad(inclination),
        };
        optimise(&m, &s, Some(&GROUND), &config())
    };
    for offset in [-10f64, 10.0] {
        let theta = free.optimum.inclination + offset.to_radians();
        let mut costs = Vec::new();
        for joints in [&["qw"][..], &["qbt"], &["qw", "qbt"]] {
            // A single joint may not reach level feet from the starts
            // (at +10° the spine alone cannot, at 5 m).
            let Ok(r) = with(joints, theta) else {
                assert_eq!(joints.len(), 1, "the combined search finds one");
                continue;
            };
            let q = V8::from_column_slice(&r.optimum.q);
            assert!((q[2] - theta).abs() < 1e-12, "the given inclination");
            let y = |p: &str| m.point_position(cat7::INFO.point_index(p).unwrap(), &q).y;
            assert!(y("rear_tip").abs() < 1e-9 && y("front_tip").abs() < 1e-9);
            let cost = *r.search.as_ref().unwrap().history.last().unwrap();
            costs.push((joints.len(), cost));
        }
        let best_single = costs
            .iter()
            .filter(|c| c.0 == 1)
            .map(|c| c.1)
            .fold(f64::INFINITY, f64::min);
        let both = costs.iter().find(|c| c.0 == 2).unwrap().1;
        assert!(
            (both - best_single).abs() <= 1e-12 * best_single,
            "{costs:?}"
        );
    }
    match with(&["tail"], 0.0) {
        Err(e) => assert!(e.to_string().contains("`tail`"), "{e}"),
        Ok(_) => panic!("an unknown levelling joint is an error"),
    }
}

/// The shipped scenario (`scenarios/paper_rigid.ron`, with its
/// robustness stage) from fall height `h`, as `land sweep` sets it.
fn shipped(h: f64) -> catland::scenario::Scenario {
    use catland::scenario::Scenario;
    use std::path::Path;
    let s =
        Scenario::load(Path::new("scenarios/paper_rigid.ron")).unwrap_or_else(|e| panic!("{e}"));
    let spec = catland::experiment::sweep::at_height(&s.spec, h, cat7::INFO.gravity);
    Scenario::from_spec(spec, "paper_rigid", Path::new("scenarios"))
        .unwrap_or_else(|(f, m)| panic!("{f}: {m}"))
}

/// `spec` with its posture search's robustness stage set by `change`.
fn with_robustness(
    spec: &catland::scenario::ScenarioSpec,
    change: impl FnOnce(&mut Option<catland_runtime::plan::search::Robustness>),
) -> catland::scenario::Scenario {
    let mut spec = spec.clone();
    if let catland::scenario::InitialSpec::PreLanding(p) = &mut spec.initial
        && let Search::Posture(search) = &mut p.search
    {
        change(&mut search.robustness);
    } else {
        panic!("a posture search");
    }
    catland::scenario::Scenario::from_spec(spec, "x", std::path::Path::new("scenarios"))
        .unwrap_or_else(|(f, m)| panic!("{f}: {m}"))
}

/// `spec` with its posture search's robustness stage removed.
fn without_robustness(spec: &catland::scenario::ScenarioSpec) -> catland::scenario::Scenario {
    with_robustness(spec, |r| *r = None)
}

/// From 1 m the searched optimum does not land when turned 10° nose down;
/// the robustness stage replaces it with a drawn touchdown that lands
/// from every turned touchdown (−10°, +10°, −5°, +5°, 0°, each run with
/// the scenario's controller; `landing::it_still_lands_…` runs them as a
/// user would). The replacement is another posture, still both feet at
/// once at the fall's momentum.
#[test]
fn a_robust_touchdown_replaces_an_optimum_that_does_not_land_turned() {
    let s = shipped(1.0);
    let report = s.prelanding.as_ref().unwrap().search.as_ref().unwrap();
    let r = report.robustness.as_ref().expect("the stage ran");
    assert!(r.robust, "{r:?}");
    let rank = r
        .chosen_rank
        .expect("a drawn touchdown replaced the optimum");
    assert!(
        rank < r.checked && r.checked <= 100 && r.drawn > 1000,
        "{r:?}"
    );
    assert!(
        r.optimum_failure.starts_with("turned -10.0°"),
        "{}",
        r.optimum_failure
    );
    assert_eq!(r.inclination_errors.len(), 5);
    let optimum = without_robustness(&s.spec);
    let moved =
        s.q0.iter()
            .zip(&optimum.q0)
            .skip(2)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
    assert!(moved > 1e-3, "the chosen touchdown is another posture");
    let m = cat7::Model;
    let (q, qd) = (
        V8::from_column_slice(s.q0.as_slice()),
        V8::from_column_slice(s.qd0.as_slice()),
    );
    let y = |p: &str| m.point_position(cat7::INFO.point_index(p).unwrap(), &q).y;
    assert!(y("rear_tip").abs() < 1e-9 && y("front_tip").abs() < 1e-9);
    let v = m.com_jacobian(&q) * qd;
    assert!((v.y + (2.0 * 9.81_f64).sqrt()).abs() < 1e-9 && v.x.abs() < 1e-9);
    assert!((m.angular_momentum_row(&q) * qd)[0].abs() < 1e-9);
}

/// The robustness stage checks its draws on every core, each taking the
/// cheapest not yet taken and giving up once a cheaper one is robust: the
/// choice, and what the report and the search's counts say, are those of
/// one thread checking in cost order (from 1 m the 4th draw is chosen:
/// with three threads, dearer draws may be taken before it is found,
/// and are left out of the counts).
#[test]
fn the_robust_touchdown_does_not_depend_on_the_thread_count() {
    let search = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool");
        let s = pool.install(|| shipped(1.0));
        let r = s.prelanding.as_ref().unwrap().search.clone().unwrap();
        (s.q0.clone(), s.qd0.clone(), r)
    };
    let (q1, qd1, one) = search(1);
    let (q3, qd3, three) = search(3);
    let r = one.robustness.as_ref().expect("the stage ran");
    let rank = r.chosen_rank.expect("a drawn touchdown");
    assert!(rank > 0, "a draw cheaper than the chosen one was checked");
    assert_eq!(r.checked, rank + 1, "the draws up to the chosen one");
    assert_eq!(one.robustness, three.robustness);
    assert_eq!(
        (one.evaluations, one.simulations),
        (three.evaluations, three.simulations)
    );
    assert_eq!((q1, qd1), (q3, qd3));
}

/// From 5 m no drawn touchdown survives (the impact leaves the joints too
/// fast); the stage, drawing at every height (`draw_up_to: None`), keeps
/// the optimum, the same as without the stage, and says why.
#[test]
fn without_a_robust_touchdown_the_optimum_stays() {
    let with = with_robustness(&shipped(5.0).spec, |r| {
        r.as_mut().expect("the shipped stage").draw_up_to = None
    });
    let r = with.prelanding.as_ref().unwrap().search.as_ref().unwrap();
    let robustness = r.robustness.as_ref().expect("the stage ran");
    assert!(!robustness.robust && robustness.chosen_rank.is_none());
    assert_eq!(robustness.checked, 100, "every check spent");
    assert!(!robustness.optimum_failure.is_empty());
    let without = without_robustness(&with.spec);
    assert_eq!(with.q0, without.q0);
    assert_eq!(with.qd0, without.qd0);
    assert!(
        without
            .prelanding
            .unwrap()
            .search
            .unwrap()
            .robustness
            .is_none()
    );
}

/// The shipped stage draws postures only up to `draw_up_to` (1.5 m): from
/// 5 m it checks the optimum alone, keeps it (the touchdown the stage
/// would have kept after spending every check, above) and says why; from
/// 1.5 m it still draws and finds a robust touchdown.
#[test]
fn above_draw_up_to_no_posture_is_drawn() {
    let high = shipped(5.0);
    let r = high.prelanding.as_ref().unwrap().search.as_ref().unwrap();
    let robustness = r.robustness.as_ref().expect("the stage ran");
    assert_eq!(robustness.draws_skipped_above, Some(1.5));
    assert!(!robustness.robust && robustness.chosen_rank.is_none());
    assert_eq!((robustness.drawn, robustness.checked), (0, 0));
    assert!(
        robustness.optimum_failure.starts_with("turned"),
        "the optimum was checked: {}",
        robustness.optimum_failure
    );
    let without = without_robustness(&high.spec);
    assert_eq!((&high.q0, &high.qd0), (&without.q0, &without.qd0));
    let at_limit = shipped(1.5);
    let r = at_limit
        .prelanding
        .as_ref()
        .unwrap()
        .search
        .as_ref()
        .unwrap();
    let robustness = r.robustness.as_ref().expect("the stage ran");
    assert_eq!(robustness.draws_skipped_above, None);
    assert!(robustness.robust && robustness.chosen_rank.is_some() && robustness.drawn > 1000);
}
