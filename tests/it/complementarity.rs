//! The acceleration-level complementarity problem
//! (`runtime/src/dynamics/complementarity/`) on Painlevé's sliding rod,
//! small enough to solve by hand: y = q̈ of a body with M̄ = I₃, one tip
//! sliding forward (s = +1) with rows n = (0, 1, 1), t = (1, 0, 1), and
//! the free motion pressing it into the ground (n·y_free = −1). Then
//! `A_nn = n·n = 2`, `A_nt = n·t = 1`, and a slide gives
//! `w_n = −1 + (A_nn − μ A_nt) λ_n`.

use catland_runtime::dynamics::complementarity::{
    ContactRows, ContactStatus, Friction, Guess, Problem, Tangential,
};
use nalgebra::{DMatrix, DVector};

fn rod(mu: f64) -> (Problem, Guess) {
    let problem = Problem {
        mass: DMatrix::identity(3, 3),
        free: DVector::from_vec(vec![0.0, -1.0, 0.0]),
        contacts: vec![ContactRows {
            normal: DVector::from_vec(vec![0.0, 1.0, 1.0]),
            tangent: DVector::from_vec(vec![1.0, 0.0, 1.0]),
            normal_offset: 0.0,
            tangent_offset: 0.0,
            friction: Friction::Coulomb(mu),
            tangential: Tangential::Sliding(1.0),
            held: false,
        }],
        limits: Vec::new(),
        bilateral: Vec::new(),
    };
    let guess = Guess {
        contacts: vec![ContactStatus::Slide(1.0)],
        limits: Vec::new(),
    };
    (problem, guess)
}

/// μ = 0.5: A_nn − μ A_nt = 1.5 > 0, the slide holds with λ_n = 2/3 and
/// λ_t = −1/3; the releasing solve finds the same (it only adds options).
#[test]
fn a_consistent_slide_is_the_same_with_release_allowed() {
    let (problem, guess) = rod(0.5);
    let strict = problem.solve(&guess).expect("consistent");
    let c = strict.contacts[0];
    assert_eq!(c.status, ContactStatus::Slide(1.0));
    assert!((c.normal - 2.0 / 3.0).abs() < 1e-12, "{c:?}");
    assert!((c.tangent + 1.0 / 3.0).abs() < 1e-12, "{c:?}");
    assert!(c.normal_value.abs() < 1e-12);
    let released = problem.solve_releasing(&guess).expect("consistent");
    assert_eq!(released.contacts, strict.contacts);
}

/// μ = 3 (Painlevé): A_nn − μ A_nt = −1, so the slide needs λ_n = −1 and
/// the separated tip accelerates into the ground at w_n = −1: no
/// assignment fits. The releasing solve takes the separated one, its
/// w_n = −1 left for the tip's arrival (an impact) to resolve.
#[test]
fn painleves_rod_has_no_assignment_and_is_released() {
    let (problem, guess) = rod(3.0);
    let e = problem.solve(&guess).expect_err("Painlevé: inconsistent");
    assert!(e.violation > 0.1, "{e:?}");
    let released = problem.solve_releasing(&guess).expect("a release");
    let c = released.contacts[0];
    assert_eq!(c.status, ContactStatus::Separated);
    assert_eq!((c.normal, c.tangent), (0.0, 0.0));
    assert!((c.normal_value + 1.0).abs() < 1e-12, "{c:?}");
    assert!(
        (released.y - problem.free).amax() < 1e-15,
        "no force: y = y_free"
    );
}
