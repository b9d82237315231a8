//! Rotor inertia (`armature`, SPEC.md §5): the same model with and without
//! it, through the interpreter and the emitter.
//!
//! - M̄ (in `mass_matrix` and `mass_matrix_and_d_eom`) differs exactly by
//!   diag(armature) on the joint coordinates: every other entry has the same
//!   bits, and a joint's diagonal entry is the bits of (entry without) + a;
//! - the kinetic energy is ½ q̇ᵀ M̄ q̇ (1e-12 relative) and exceeds the
//!   bodies' by ½ Σ a q̇_j²;
//! - every other function (d_EOM, momenta, kinematics, potential energy)
//!   gives the same bits;
//! - the interpreter and direct evaluation of the graph agree to the bit;
//! - an explicit armature of 0 emits exactly the code of no armature, and a
//!   non-zero one reaches the emitted code, `INFO` and the URDF.

use std::sync::LazyLock;

use catland_codegen::{Config, Interpreter, Model, Tmt, emit, urdf};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

const CAT7: &str = include_str!("../../../models/cat7.ron");
/// models/cat7.ron with a different armature on each revolute joint.
const CAT7_ARMATURE: &str = include_str!("../../../tests/models/cat7_armature.ron");
const PENDULUM2: &str = include_str!("../../../models/pendulum2.ron");

/// `src` with `armature: VALUE` after the servo gains of each revolute
/// joint, in file order.
fn with_armature(src: &str, values: &[&str]) -> String {
    let mut out = String::new();
    let mut rest = src;
    for v in values {
        let at = rest.find("servo: (").expect("one servo per value");
        let end = at + rest[at..].find("),").expect("servo closes") + 2;
        out.push_str(&rest[..end]);
        out.push_str(&format!(" armature: {v},"));
        rest = &rest[end..];
    }
    assert!(!rest.contains("servo: ("), "more joints than values");
    out.push_str(rest);
    out
}

/// The same model without (`bare`) and with armature.
struct Pair {
    bare: Interpreter,
    armed: Interpreter,
    /// Armature per coordinate.
    armature: Vec<f64>,
}

impl Pair {
    fn new(bare: &str, armed: &str, file: &str) -> Pair {
        let bare = Model::parse(bare, file).unwrap();
        let armed = Model::parse(armed, file).unwrap();
        let armature = catland_codegen::tmt::armature_by_coordinate(&armed);
        assert!(armature.iter().any(|&a| a > 0.0));
        Pair {
            bare: Interpreter::new(bare),
            armed: Interpreter::new(armed),
            armature,
        }
    }
}

static CAT7_PAIR: LazyLock<Pair> = LazyLock::new(|| Pair::new(CAT7, CAT7_ARMATURE, "cat7.ron"));
static PENDULUM2_PAIR: LazyLock<Pair> = LazyLock::new(|| {
    let armed = with_armature(PENDULUM2, &["3e-3", "1.25e-3"]);
    Pair::new(PENDULUM2, &armed, "pendulum2.ron")
});

#[test]
fn the_test_model_is_cat7_with_armature() {
    let cat7 = Model::parse(CAT7, "cat7.ron").unwrap();
    let mut armed = Model::parse(CAT7_ARMATURE, "cat7_armature.ron").unwrap();
    let armature: Vec<f64> = armed.joints.iter().map(|j| j.armature).collect();
    assert_eq!(armature, [2e-3, 1e-3, 5e-4, 1.5e-3, 2.5e-4]);
    armed.name = cat7.name.clone();
    for j in &mut armed.joints {
        j.armature = 0.0;
    }
    assert_eq!(armed, cat7, "everything but the name and the armature");
}

/// Functions that hold M̄ or the kinetic energy: the only ones that change.
const CHANGED: [&str; 3] = ["mass_matrix", "mass_matrix_and_d_eom", "kinetic_energy"];

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn check_pair(p: &Pair, q: &[f64], qd: &[f64]) -> Result<(), TestCaseError> {
    let n = p.bare.dof();
    prop_assert_eq!(p.armed.dof(), n);
    // M̄ alone and M̄ beside d_EOM.
    for name in ["mass_matrix", "mass_matrix_and_d_eom"] {
        let bare = p.bare.evaluate_named(name, q, qd);
        let armed = p.armed.evaluate_named(name, q, qd);
        prop_assert_eq!(bare.len(), armed.len());
        for i in 0..n {
            for j in 0..n {
                let (b, a) = (bare[i * n + j], armed[i * n + j]);
                let want = if i == j { b + p.armature[i] } else { b };
                prop_assert!(
                    a.to_bits() == want.to_bits(),
                    "{}[{}, {}]: {:e} with armature, {:e} without (armature {:e})",
                    name,
                    i,
                    j,
                    a,
                    b,
                    p.armature[i]
                );
            }
        }
        // d_EOM, after M̄ in the combined function: unchanged.
        prop_assert_eq!(
            bits(&bare[n * n..]),
            bits(&armed[n * n..]),
            "{} d_eom",
            name
        );
    }
    // KE = ½ q̇ᵀ M̄ q̇, and the armature's share is ½ Σ a q̇².
    let m = p.armed.evaluate_named("mass_matrix", q, &[]);
    let quadratic: f64 = 0.5
        * (0..n)
            .map(|i| qd[i] * (0..n).map(|j| m[i * n + j] * qd[j]).sum::<f64>())
            .sum::<f64>();
    let ke = p.armed.evaluate_named("kinetic_energy", q, qd)[0];
    let ke_bare = p.bare.evaluate_named("kinetic_energy", q, qd)[0];
    prop_assert!(
        (ke - quadratic).abs() <= 1e-12 * quadratic.abs().max(1e-300),
        "KE {:e} vs ½ q̇ᵀ M̄ q̇ {:e}",
        ke,
        quadratic
    );
    let share: f64 = (0..n).map(|i| 0.5 * p.armature[i] * qd[i] * qd[i]).sum();
    prop_assert!(
        (ke - ke_bare - share).abs() <= 1e-12 * ke.abs(),
        "KE {:e} − bodies' {:e} ≠ ½ Σ a q̇² {:e}",
        ke,
        ke_bare,
        share
    );
    // Everything else: the same bits.
    for f in p.bare.functions() {
        if CHANGED.contains(&f.name.as_str()) {
            continue;
        }
        let bare = p.bare.evaluate_named(&f.name, q, qd);
        let armed = p.armed.evaluate_named(&f.name, q, qd);
        prop_assert_eq!(bits(&bare), bits(&armed), "{} changed", &f.name);
    }
    Ok(())
}

/// The interpreter's tapes against direct evaluation of the armature graph.
fn check_tapes(ip: &Interpreter, tmt: &Tmt, q: &[f64], qd: &[f64]) -> Result<(), TestCaseError> {
    let vars: Vec<f64> = q.iter().chain(qd).copied().collect();
    for (i, f) in tmt.functions.iter().enumerate() {
        let direct = tmt.graph.eval(&f.outputs, &vars);
        prop_assert_eq!(bits(&direct), bits(&ip.evaluate(i, q, qd)), "{}", &f.name);
    }
    Ok(())
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 32,
        rng_seed: RngSeed::Fixed(0xa2a7),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn state(n: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (
        prop::collection::vec(-3.0..3.0f64, n),
        prop::collection::vec(-4.0..4.0f64, n),
    )
}

static CAT7_TMT: LazyLock<Tmt> = LazyLock::new(|| Tmt::build(&CAT7_PAIR.armed.model));

proptest! {
    #![proptest_config(config())]

    #[test]
    fn cat7_mass_matrix_gains_exactly_the_armature((q, qd) in state(8)) {
        check_pair(&CAT7_PAIR, &q, &qd)?;
    }

    #[test]
    fn pendulum2_mass_matrix_gains_exactly_the_armature((q, qd) in state(2)) {
        check_pair(&PENDULUM2_PAIR, &q, &qd)?;
    }

    #[test]
    fn interpreter_matches_the_armature_graph_bitwise((q, qd) in state(8)) {
        check_tapes(&CAT7_PAIR.armed, &CAT7_TMT, &q, &qd)?;
    }
}

#[test]
fn the_check_fails_without_the_armature_term() {
    // Negative control: a pair whose "armed" model has none must fail.
    let p = Pair {
        bare: Interpreter::new(Model::parse(CAT7, "cat7.ron").unwrap()),
        armed: Interpreter::new(Model::parse(CAT7, "cat7.ron").unwrap()),
        armature: CAT7_PAIR.armature.clone(),
    };
    let (q, qd) = ([0.1; 8], [0.5; 8]);
    assert!(check_pair(&p, &q, &qd).is_err());
    assert!(check_pair(&CAT7_PAIR, &q, &qd).is_ok());
}

fn emitted(src: &str, file: &str) -> String {
    let model = Model::parse(src, file).unwrap();
    emit::model_file(&model, &Tmt::build(&model), &Config::default())
}

#[test]
fn zero_armature_emits_the_code_of_none() {
    let zeros = with_armature(CAT7, &["0.0"; 5]);
    assert_eq!(emitted(&zeros, "cat7.ron"), emitted(CAT7, "cat7.ron"));
    let zeros = with_armature(PENDULUM2, &["0.0", "-0.0"]);
    assert_eq!(
        emitted(&zeros, "pendulum2.ron"),
        emitted(PENDULUM2, "pendulum2.ron")
    );
    // And the graph is the same size: no unused nodes either.
    let a = Tmt::build(&Model::parse(&zeros, "pendulum2.ron").unwrap());
    let b = Tmt::build(&Model::parse(PENDULUM2, "pendulum2.ron").unwrap());
    assert_eq!(a.graph.len(), b.graph.len());
}

/// The text of one emitted `pub fn`, up to the next.
fn function_text<'a>(file: &'a str, name: &str) -> &'a str {
    let start = file
        .find(&format!("pub fn {name}("))
        .unwrap_or_else(|| panic!("no fn {name}"));
    let end = file[start + 1..]
        .find("pub fn ")
        .map_or(file.len(), |i| start + 1 + i);
    &file[start..end]
}

#[test]
fn armature_reaches_the_emitted_code_and_info() {
    let text = emitted(CAT7_ARMATURE, "cat7_armature.ron");
    // The armature is added to M̄'s diagonal, and ½ a q̇² to the kinetic
    // energy (½ a folded by Rust at compile time, as the graph folded it).
    let ke = function_text(&text, "kinetic_energy");
    for (joint, a, half) in [
        ("qw", "0.002", "0.001"),
        ("qft", "0.001", "0.0005"),
        ("qfs", "0.0005", "0.00025"),
        ("qbt", "0.0015", "0.00075"),
        ("qbs", "0.00025", "0.000125"),
    ] {
        assert!(
            text.contains(&format!("armature: {a},")),
            "INFO lacks armature {a}"
        );
        // Named where the node is the armature only; a value that is also
        // another joint's ½ a is written as the literal.
        let name = format!("{}_ARMATURE", joint.to_uppercase());
        let added = |f: &str| f.contains(&format!("+ {name}")) || f.contains(&format!("+ {a}"));
        let mm = function_text(&text, "mass_matrix");
        assert!(added(mm), "mass_matrix lacks + {name}");
        let both = function_text(&text, "mass_matrix_and_d_eom_with");
        assert!(added(both), "mass_matrix_and_d_eom lacks + {name}");
        // A ½ a equal to another joint's armature is one node with it, and
        // is then written as the literal, not under a misleading name.
        let term = format!("(0.5 * {name}) * (qd_{joint} * qd_{joint})");
        let literal = format!("{half} * (qd_{joint} * qd_{joint})");
        assert!(
            ke.contains(&term) || ke.contains(&literal),
            "kinetic_energy lacks ½ {name} q̇²:\n{ke}"
        );
    }
    assert!(text.contains("M̄ = T̄ᵀ M T̄ + diag(armature)"));
    let plain = emitted(CAT7, "cat7.ron");
    assert!(!plain.contains("diag(armature)"));
    assert!(plain.contains("armature: 0.0,"));
}

#[test]
fn urdf_carries_the_armature_only_where_there_is_one() {
    let plain = urdf::to_urdf(&Model::parse(CAT7, "cat7.ron").unwrap());
    assert!(plain.contains("<robot name=\"cat7\">"));
    assert!(!plain.contains("armature") && !plain.contains("transmission"));
    assert!(!plain.contains("drake"));

    let text = urdf::to_urdf(&Model::parse(CAT7_ARMATURE, "cat7_armature.ron").unwrap());
    assert!(text.contains(&format!(
        "<robot name=\"cat7_armature\" xmlns:drake=\"{}\">",
        urdf::DRAKE_NAMESPACE
    )));
    for (joint, a) in [
        ("qw", "0.002"),
        ("qft", "0.001"),
        ("qfs", "0.0005"),
        ("qbt", "0.0015"),
        ("qbs", "0.00025"),
    ] {
        // The comment sits inside the joint element.
        let start = text
            .find(&format!("<joint name=\"{joint}\" type=\"revolute\">"))
            .unwrap();
        let end = start + text[start..].find("</joint>").unwrap();
        assert!(
            text[start..end].contains(&format!("<!-- armature {a} kg m^2")),
            "{joint}"
        );
        let t = text
            .find(&format!("<transmission name=\"{joint}_transmission\">"))
            .unwrap_or_else(|| panic!("no transmission for {joint}"));
        let t_end = t + text[t..].find("</transmission>").unwrap();
        let block = &text[t..t_end];
        assert!(
            block.contains(&format!("<joint name=\"{joint}\">")),
            "{block}"
        );
        assert!(
            block.contains(&format!("<drake:rotor_inertia value=\"{a}\"/>")),
            "{block}"
        );
        assert!(block.contains("<drake:gear_ratio value=\"1\"/>"), "{block}");
    }
    // Comments stay well-formed: no `--` inside them.
    for c in text.split("<!--").skip(1) {
        let body = &c[..c.find("-->").unwrap()];
        assert!(!body.contains("--"), "{body}");
    }
    // The rest of the document is the URDF of cat7 (up to the name).
    let armed_body = text[..text.find("  <transmission").unwrap()]
        .replace("cat7_armature", "cat7")
        .replace(&format!(" xmlns:drake=\"{}\"", urdf::DRAKE_NAMESPACE), "")
        .lines()
        .filter(|l| !l.contains("<!-- armature "))
        .collect::<Vec<_>>()
        .join("\n");
    let plain_body = plain[..plain.find("</robot>").unwrap()]
        .lines()
        .collect::<Vec<_>>()
        .join("\n");
    assert_eq!(armed_body, plain_body);
}
