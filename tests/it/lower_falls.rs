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
