//! The hybrid simulator's drop matrix (`land drops`): every run completes
//! or ends in a crash — no chatter stop, no solver error, no non-finite
//! state — and closes its energy balance to 1e-6 of its initial energy.
//!
//! The whole matrix (1440 runs per speed-limit model) runs in release from
//! `.ci/run` (`cargo test --release --test it drops:: -- --ignored`); the
//! default test run takes two heights of it.

use catland::experiment::drops::{DropResult, matrix, run_all, table};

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
        assert!(r.max_complementarity_residual < 1e-8, "{r:?}");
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
