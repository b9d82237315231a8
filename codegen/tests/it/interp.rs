//! The interpreter's tapes against direct evaluation of the expression graph
//! (`Graph::eval`), for every function of cat7.
//!
//! Both walk the same nodes in the same (ascending id) order with the same
//! f64 operations, so the results must agree bit for bit.

use std::sync::LazyLock;

use catland_codegen::tmt::Inputs;
use catland_codegen::{Interpreter, Model, Tmt};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

const CAT7: &str = include_str!("../../../models/cat7.ron");

struct Both {
    interp: Interpreter,
    tmt: Tmt,
}

static BOTH: LazyLock<Both> = LazyLock::new(|| {
    let model = Model::parse(CAT7, "cat7.ron").unwrap();
    Both {
        tmt: Tmt::build(&model),
        interp: Interpreter::new(model),
    }
});

fn check_state(q: &[f64], qd: &[f64]) -> Result<(), TestCaseError> {
    let Both { interp, tmt } = &*BOTH;
    let vars: Vec<f64> = q.iter().chain(qd).copied().collect();
    for (i, f) in tmt.functions.iter().enumerate() {
        let direct = tmt.graph.eval(&f.outputs, &vars);
        let taped = interp.evaluate(i, q, qd);
        prop_assert_eq!(direct.len(), taped.len(), "{}", &f.name);
        for (k, (a, b)) in direct.iter().zip(&taped).enumerate() {
            prop_assert!(
                a.to_bits() == b.to_bits(),
                "{}[{}]: graph {:e}, interpreter {:e}",
                &f.name,
                k,
                a,
                b
            );
        }
        let named = interp.evaluate_named(&f.name, q, qd);
        prop_assert_eq!(named.len(), taped.len());
        prop_assert!(
            named
                .iter()
                .zip(&taped)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        // Functions of q alone ignore q̇: passing none gives the same bits.
        if f.inputs == Inputs::Q {
            let without = interp.evaluate(i, q, &[]);
            prop_assert!(
                without
                    .iter()
                    .zip(&taped)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{} depends on q̇",
                &f.name
            );
        }
    }
    Ok(())
}

#[test]
fn same_functions_in_the_same_order() {
    let Both { interp, tmt } = &*BOTH;
    assert_eq!(interp.dof(), tmt.dof);
    assert_eq!(interp.functions().len(), tmt.functions.len());
    for (i, (a, b)) in interp.functions().iter().zip(&tmt.functions).enumerate() {
        assert_eq!(a.name, b.name);
        assert_eq!(a.shape, b.shape);
        assert_eq!(a.inputs, b.inputs);
        assert_eq!(interp.shape(i), b.shape);
        assert_eq!(interp.function_index(&a.name), Some(i));
    }
    assert_eq!(interp.function_index("no_such_function"), None);
}

#[test]
fn zero_state_and_special_states() {
    let n = BOTH.tmt.dof;
    check_state(&vec![0.0; n], &vec![0.0; n]).unwrap();
    // Large angles, negative zero and tiny values.
    let q = [1e3, -0.0, -1e3, 3.0, -1e-300, 7.0, -7.0, 100.0];
    let qd = [-0.0, 1e-10, 50.0, -50.0, 0.0, 1.0, -1.0, 1e5];
    check_state(&q, &qd).unwrap();
}

#[test]
#[should_panic(expected = "no generated function")]
fn unknown_function_name_panics() {
    let n = BOTH.tmt.dof;
    BOTH.interp
        .evaluate_named("nose_velocity", &vec![0.0; n], &[]);
}

#[test]
fn from_file_loads_and_reports_errors() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/cat7.ron");
    let ip = Interpreter::from_file(&path).unwrap();
    assert_eq!(ip.dof(), 8);
    let err = Interpreter::from_file(std::path::Path::new("/nonexistent/cat.ron"))
        .err()
        .expect("a missing file is an error");
    assert!(err.to_string().contains("/nonexistent/cat.ron"), "{err}");
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 64,
        rng_seed: RngSeed::Fixed(0x1e7e),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn interpreter_matches_graph_bitwise(
        q in prop::collection::vec(-4.0..4.0f64, 8),
        qd in prop::collection::vec(-10.0..10.0f64, 8),
    ) {
        check_state(&q, &qd)?;
    }
}
