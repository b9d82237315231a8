//! The hybrid simulator's drop matrix (`land drops`): every run completes
//! or ends in a crash — no chatter stop, no solver error, no non-finite
//! state — and closes its energy balance to 1e-6 of its initial energy.
//!
//! The whole matrix (1440 runs per speed-limit model) runs in release from
//! `.ci/run` (`cargo test --release --test it drops:: -- --ignored`); the
//! default test run takes two heights of it.

use catland::experiment::drops::{DropCase, DropResult, matrix, run, run_all, table};

fn check(results: &[DropResult]) {
    let failed: Vec<DropResult> = results
        .iter()
        .filter(|r| !r.acceptable())
        .cloned()
        .collect();
    assert!(failed.is_empty(), "failed runs:\n{}", table(&failed));
    // Crashes are outcomes, not errors; both kinds occur.
    assert!(results.iter().any(|r| r.outcome == "completed"));
    assert!(results.iter().any(|r| r.outcome == "crashed"));
    for r in results {
        // The simulator takes an assignment consistent to rounding (within
        // 1e-6, `active_set.rs`) when none meets the strict 1e-9.
        assert!(r.max_complementarity_residual <= 1e-6, "{r:?}");
        assert!(r.events > 0, "{r:?}");
    }
}

#[test]
fn drops_from_two_heights_complete_or_crash() {
    let mut results = Vec::new();
    for (speed_limit, height) in [("Constraint", 0.02), ("Envelope", 1.0)] {
        let cases: Vec<_> = matrix(speed_limit)
            .into_iter()
            .filter(|c| c.height == height)
            .collect();
        assert_eq!(cases.len(), 180);
        results.extend(run_all(&cases));
    }
    check(&results);
}

#[test]
#[ignore = "the whole matrix: run in release (`.ci/run`)"]
fn the_whole_drop_matrix_completes_or_crashes() {
    for speed_limit in ["Constraint", "Envelope"] {
        let cases = matrix(speed_limit);
        assert_eq!(cases.len(), 8 * 2 * 2 * 3 * 5 * 3);
        check(&run_all(&cases));
    }
}

/// A contact set that is consistent only to rounding is taken, not a
/// failure: the 0.3 m drop from rest, servos holding the paper posture,
/// chest at 60°, μ = 0.8, reaches an instant where every assignment of the
/// contact and limit problem misses the strict consistency tolerance
/// (1e-9) in every round. The last round takes the least violating
/// assignment within 1e-6, the run completes with its balance closed, and
/// the summary's complementarity residual shows it. (First found on a
/// re-levelled 1 m landing, 2–7e-8; these runs are chaotic: should this
/// one stop reaching such an instant, the test needs another case.)
#[test]
fn a_contact_set_consistent_to_rounding_is_taken() {
    let case = DropCase {
        height: 0.3,
        ground: "rigid",
        controller: "hold",
        posture: "paper",
        inclination: 60.0,
        friction: "Coulomb(0.8)",
        speed_limit: "Constraint",
    };
    assert!(matrix("Constraint").contains(&case), "a case of the matrix");
    let r = run(&case);
    assert!(r.acceptable() && r.outcome == "completed", "{r:?}");
    let residual = r.max_complementarity_residual;
    assert!(
        residual > 1e-9 && residual <= 1e-6,
        "no rounding-only contact set taken ({residual:e}): the case no longer reaches it"
    );
}
