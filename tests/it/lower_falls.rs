//! The deformable ground's bound on the fall height
//! (`src/experiment/lower_falls.rs`): the 1-D fall of a rigid mass onto its
//! feet's springs and dampers, against the closed form with the springs
//! alone and against an independent fine integration with the damper.

use catland::experiment::lower_falls::SpringFall;
use catland_runtime::model::Model;

/// cat7 on the paper's deformable ground (Ks 2e3 N/m, ei 1, Cvs 20 N·s/m,
/// di 0.01 m), two feet.
fn paper_ground(damping: f64) -> SpringFall {
    let info = catland::models::cat7::Model.info();
    SpringFall {
        mass: info.total_mass,
        gravity: info.gravity,
        feet: 2.0,
        stiffness: 2e3,
        exponent: 1.0,
        damping,
        damping_depth: 0.01,
    }
}

/// `d = (m g + √((m g)² + 2 k m g H)) / k`, k the feet together.
fn springs_alone(f: &SpringFall, height: f64) -> f64 {
    let (k, mg) = (f.feet * f.stiffness, f.mass * f.gravity);
    (mg + (mg * mg + 2.0 * k * mg * height).sqrt()) / k
}

#[test]
fn with_the_springs_alone_the_sinking_is_the_closed_form() {
    let f = paper_ground(0.0);
    for height in [0.0, 0.05, 0.5, 1.0, 5.0] {
        let d = f.sinking(height);
        let exact = springs_alone(&f, height);
        assert!((d - exact).abs() < 1e-7, "H {height}: {d} against {exact}");
    }
    // The highest fall for a clearance c: H = k c² / (2 m g) − c.
    let (k, mg) = (f.feet * f.stiffness, f.mass * f.gravity);
    for c in [0.05, 0.101, 0.12] {
        let exact = k * c * c / (2.0 * mg) - c;
        let h = f.highest_fall(c);
        assert!((h - exact).abs() < 2e-4, "c {c}: {h} against {exact}");
    }
}

/// The same fall by semi-implicit Euler at a hundredth of the step.
fn fine_sinking(f: &SpringFall, height: f64) -> f64 {
    let (mut x, mut v) = (0.0f64, (2.0 * f.gravity * height).sqrt());
    let dt = 1e-7;
    loop {
        let s = (x / f.damping_depth).clamp(0.0, 1.0);
        let push = f.stiffness * x.powf(f.exponent) + f.damping * s * s * (3.0 - 2.0 * s) * v;
        v += (f.gravity - f.feet * push.max(0.0) / f.mass) * dt;
        if v <= 0.0 {
            return x;
        }
        x += v * dt;
    }
}

#[test]
fn the_damper_shortens_the_sinking_as_a_fine_integration_does() {
    let f = paper_ground(20.0);
    for height in [0.1, 1.0, 5.0] {
        let d = f.sinking(height);
        let fine = fine_sinking(&f, height);
        assert!((d - fine).abs() < 1e-5, "H {height}: {d} against {fine}");
        assert!(d < springs_alone(&f, height) - 1e-3, "H {height}: {d}");
    }
    // The figures: a 5 m fall sinks two feet about 0.2 m with the
    // damper, 0.26–0.27 m without.
    let d = f.sinking(5.0);
    assert!((0.20..0.22).contains(&d), "{d}");
    assert!((0.26..0.28).contains(&springs_alone(&f, 5.0)));
    // The highest fall inverts the sinking, and the damper raises it.
    let h = f.highest_fall(0.101);
    assert!((f.sinking(h) - 0.101).abs() < 1e-5, "{h}");
    assert!(h > paper_ground(0.0).highest_fall(0.101) + 0.2, "{h}");
}

#[test]
fn a_clearance_below_the_sinking_from_rest_allows_no_fall() {
    let f = paper_ground(20.0);
    // From rest the springs alone would sink 2 m g / k; the damper, which
    // only acts once the tip is below the surface, hardly changes that.
    let rest = f.sinking(0.0);
    assert!(rest > 0.0 && rest <= springs_alone(&paper_ground(0.0), 0.0) + 1e-9);
    assert_eq!(f.highest_fall(0.5 * rest), 0.0);
}

#[test]
fn the_resting_shares_follow_the_lever_rule_over_the_com() {
    use catland::experiment::lower_falls::resting_shares;
    let two = [("rear", -1.0), ("front", 1.0)];
    assert_eq!(resting_shares(&two, 0.0), vec![0.5, 0.5]);
    assert_eq!(resting_shares(&two, 0.5), vec![0.25, 0.75]);
    // A COM beyond a foot puts the whole weight on it.
    assert_eq!(resting_shares(&two, 2.0), vec![0.0, 1.0]);
    assert_eq!(resting_shares(&[("one", 0.3)], 5.0), vec![1.0]);
    let three = resting_shares(&[("a", 0.0), ("b", 1.0), ("c", 2.0)], 0.0);
    assert!(three.iter().all(|s| (s - 1.0 / 3.0).abs() < 1e-15));
}

/// The shipped deformable touchdown lands from 0.5 m and crashes the front
/// knee from 0.6 m (`landing::on_the_springs_…`, README, "How the cat
/// lands"): the bound under the resting load lies between, where the
/// equal shares allow far more.
#[test]
fn the_resting_load_bound_lies_between_the_falls_that_land_and_crash() {
    let s =
        catland::scenario::Scenario::load(std::path::Path::new("scenarios/paper_deformable.ron"))
            .unwrap();
    let b = catland::experiment::lower_falls::DeformableBound::of(&s).unwrap();
    assert!((b.height - 5.0).abs() < 1e-9, "{b:?}");
    assert_eq!(
        (b.point.as_str(), b.foot.as_str()),
        ("front_knee", "front_tip")
    );
    assert!((0.7..0.85).contains(&b.share), "{b:?}");
    let resting = b.highest_resting.unwrap();
    assert!((0.5..0.6).contains(&resting), "{b:?}");
    assert!(b.highest_springs_alone < b.highest_with_damper, "{b:?}");
    assert!(resting < b.highest_with_damper - 0.3, "{b:?}");
    // Each figure as SpringFall gives it.
    let f = paper_ground(20.0);
    assert!((b.with_damper - f.sinking(5.0)).abs() < 1e-12);
    let text = b.to_string();
    assert!(
        text.starts_with("a fall from 5 m on this ground needs 0.272 m"),
        "{text}"
    );
}

/// A foot carrying a hundredth of a gram on the paper's spring and damper
/// (a period of 0.44 ms, a damping time of 0.5 µs, which a 1e-5 s RK4 step
/// would blow up on): the step follows, the closed form still holds.
#[test]
fn a_light_foot_is_integrated_at_its_own_time_scale() {
    let light = SpringFall {
        mass: 1e-5,
        ..paper_ground(0.0)
    };
    let (k, mg) = (light.feet * light.stiffness, light.mass * light.gravity);
    let exact = (mg + (mg * mg + 2.0 * k * mg * 0.5).sqrt()) / k;
    assert!((light.sinking(0.5) - exact).abs() < 1e-9 + 1e-7 * exact);
    let damped = SpringFall {
        mass: 1e-5,
        ..paper_ground(20.0)
    };
    let d = damped.sinking(0.5);
    assert!(d.is_finite() && d > 0.0 && d < exact, "{d} against {exact}");
}

/// A lower fall loads by the name `land` gives it (`<scenario>_<H>m`):
/// the shipped scenario from H m, so named; a shipped name loads as it is;
/// a name that is neither is an error that names the file.
#[test]
fn a_lower_fall_loads_by_its_name() {
    use catland::experiment::lower_falls::load_named;
    use catland::scenario::InitialSpec;
    let dir = std::path::Path::new("scenarios");
    let lower = load_named(dir, "paper_deformable_0.5m").unwrap();
    assert_eq!(lower.name, "paper_deformable_0.5m");
    let gravity = lower.model.info().gravity;
    match &lower.spec.initial {
        InitialSpec::Drop { velocity, .. } => {
            assert!(
                (velocity.1 + (2.0 * gravity * 0.5).sqrt()).abs() < 1e-12,
                "{velocity:?}"
            )
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(load_named(dir, "drop_rigid").unwrap().name, "drop_rigid");
    let Err(missing) = load_named(dir, "no_such_scenario_0.5m") else {
        panic!("loaded a scenario that is not there")
    };
    assert!(missing.contains("no_such_scenario"), "{missing}");
}
