//! The hybrid simulator's drop matrix (`land drops`): every run completes
//! or ends in a crash — no chatter stop, no solver error, no non-finite
//! state — and closes its energy balance to 1e-6 of its initial energy.
//!
//! The whole matrix (1440 runs per speed-limit model, and once more under
//! the inertia error norm) runs in release from `.ci/run` (`cargo test
//! --release --test it drops:: -- --ignored`); the default test run takes
//! two heights of it, and one under the inertia norm.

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
        let cases: Vec<_> = matrix(speed_limit, "Uniform")
            .into_iter()
            .filter(|c| c.height == height)
            .collect();
        assert_eq!(cases.len(), 180);
        results.extend(run_all(&cases));
    }
    check(&results);
}

/// The same checks with the integrator's speeds weighed by inertia
/// (`land drops --error-norm inertia`; README, *The speeds' error norm*):
/// the 0.3 m drops, rigid and deformable, complete or crash with their
/// balance closed and their stops held. (The whole matrix under it,
/// measured: 1440 of 1440 acceptable, every outcome the uniform norm's,
/// in 2.8× less time.)
#[test]
fn drops_under_the_inertia_norm_complete_or_crash() {
    let cases: Vec<_> = matrix("Constraint", "Inertia")
        .into_iter()
        .filter(|c| c.height == 0.3)
        .collect();
    assert_eq!(cases.len(), 180);
    assert!(
        catland::experiment::drops::scenario_text(&cases[0]).contains("error_norm: Inertia"),
        "the case's scenario asks for the norm"
    );
    check(&run_all(&cases));
}

/// `land drops --error-norm inertia` runs the matrix under that norm and
/// says so in `drops.json`; an unknown norm is a usage error.
#[test]
fn land_drops_takes_the_error_norm() {
    let out = std::env::temp_dir().join(format!("catland_drops_norm_{}", std::process::id()));
    let out_arg = out.to_str().unwrap();
    let run = crate::common::land(&[
        "drops",
        "--heights",
        "0.01",
        "--error-norm",
        "inertia",
        "--out",
        out_arg,
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json = std::fs::read_to_string(out.join("drops.json")).unwrap();
    assert!(
        json.contains("\"error_norm\": \"Inertia\"") || json.contains("\"error_norm\":\"Inertia\"")
    );
    assert!(!json.contains("Uniform"));
    let bad = crate::common::land(&["drops", "--error-norm", "energy", "--out", out_arg]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("inertia"));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
#[ignore = "the whole matrix: run in release (`.ci/run`)"]
fn the_whole_drop_matrix_completes_or_crashes() {
    for (speed_limit, error_norm) in [
        ("Constraint", "Uniform"),
        ("Envelope", "Uniform"),
        ("Constraint", "Inertia"),
    ] {
        let cases = matrix(speed_limit, error_norm);
        assert_eq!(cases.len(), 8 * 2 * 2 * 3 * 5 * 3);
        check(&run_all(&cases));
    }
}

/// A contact set that is consistent only to rounding is taken, not a
/// failure: the 0.1 m drop from rest, servos holding the paper posture,
/// chest at 60°, μ = 0.8, reaches an instant where every assignment of the
/// contact and limit problem misses the strict consistency tolerance
/// (1e-9) in every round. The last round takes the least violating
/// assignment within 1e-6, the run completes with its balance closed, and
/// the summary's complementarity residual shows it (2.4e-8). (First found
/// on a re-levelled 1 m landing, 2–7e-8, then on the 0.3 m drop until the
/// servos' saturation became a frozen mode; these runs are chaotic:
/// should this one stop reaching such an instant, the test needs another
/// case — the whole matrix, scanned, has one such run per speed-limit
/// model under the uniform norm.)
#[test]
fn a_contact_set_consistent_to_rounding_is_taken() {
    let case = DropCase {
        height: 0.1,
        ground: "rigid",
        controller: "hold",
        posture: "paper",
        inclination: 60.0,
        friction: "Coulomb(0.8)",
        speed_limit: "Constraint",
        error_norm: "Uniform",
    };
    assert!(
        matrix("Constraint", "Uniform").contains(&case),
        "a case of the matrix"
    );
    let r = run(&case);
    assert!(r.acceptable() && r.outcome == "completed", "{r:?}");
    let residual = r.max_complementarity_residual;
    assert!(
        residual > 1e-9 && residual <= 1e-6,
        "no rounding-only contact set taken ({residual:e}): the case no longer reaches it"
    );
}
