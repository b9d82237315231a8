//! The emitted Rust (SPEC.md §4): a snapshot of a tiny model's file, and
//! structural checks of cat7's: it parses, has one function per quantity,
//! each straight-line, with the sin and cos of each absolute angle computed
//! once per function.

use std::collections::{BTreeSet, HashSet};

use catland_codegen::emit::{self, Config};
use catland_codegen::expr::{Id, Node};
use catland_codegen::{Model, Tmt};
use proc_macro2::{TokenStream, TokenTree};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use quote::ToTokens;

/// A one-link pendulum hanging from a fixed stand, with a tip point.
const PENDULUM1: &str = r#"
Model(
    name: "pendulum1",
    root: Fixed(x: 0.0, y: 1.0),
    bodies: [
        (name: "stand", mass: 1.0, inertia: 0.01, com: (0.0, 0.0)),
        (
            name: "rod",
            mass: 0.5,
            inertia: 3.75e-3,
            com: (0.0, -0.15),
            joint: Revolute(
                name: "q1",
                parent: "stand",
                at: (0.0, 0.0),
                limits: (lower: Deg(-90.0), upper: Deg(90.0)),
                motor: (max_speed: 5.0, max_torque: 2.0),
                servo: (kp: 1.0, kd: 0.1),
            ),
        ),
    ],
    points: [
        (name: "tip", body: "rod", at: (0.0, -0.3), role: Tip),
    ],
)
"#;

fn cat7() -> (Model, Tmt) {
    let m = Model::parse(include_str!("../../../models/cat7.ron"), "cat7.ron").unwrap();
    let t = Tmt::build(&m);
    (m, t)
}

#[test]
fn pendulum1_snapshot() {
    let model = Model::parse(PENDULUM1, "pendulum1.ron").unwrap();
    let tmt = Tmt::build(&model);
    let text = emit::model_file(&model, &tmt, &Config::default());
    insta::assert_snapshot!("pendulum1_model_file", text);
}

#[test]
fn runtime_path_is_configurable() {
    let model = Model::parse(PENDULUM1, "pendulum1.ron").unwrap();
    let tmt = Tmt::build(&model);
    let config = Config {
        runtime_path: "crate::rt".into(),
        ..Config::default()
    };
    let text = emit::model_file(&model, &tmt, &config);
    assert!(text.contains("use crate::rt::nalgebra::{"), "{text}");
    assert!(text.contains("use crate::rt::model as rt;"), "{text}");
    assert!(!text.contains("catland_runtime"), "{text}");
}

/// Top-level functions of a generated file, by name.
fn functions(file: &syn::File) -> Vec<&syn::ItemFn> {
    file.items
        .iter()
        .filter_map(|item| match item {
            // The public ones: the private `sin_cos`, `sin` and `cos` are
            // the module's trigonometry, not quantities.
            syn::Item::Fn(f) if matches!(f.vis, syn::Visibility::Public(_)) => Some(f),
            _ => None,
        })
        .collect()
}

/// Every identifier in a token stream, groups included.
fn idents(tokens: TokenStream, out: &mut Vec<String>) {
    for tt in tokens {
        match tt {
            TokenTree::Ident(i) => out.push(i.to_string()),
            TokenTree::Group(g) => idents(g.stream(), out),
            _ => {}
        }
    }
}

/// The trig `let`s of a function: (function called, its argument).
fn trig_lets(f: &syn::ItemFn) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for stmt in &f.block.stmts {
        if let syn::Stmt::Local(local) = stmt
            && let Some(init) = &local.init
            && let syn::Expr::Call(call) = &*init.expr
            && let syn::Expr::Path(func) = &*call.func
        {
            let name = func.path.to_token_stream().to_string();
            if ["sin", "cos", "sin_cos"].contains(&name.as_str()) {
                out.push((name, call.args.to_token_stream().to_string()));
            }
        }
    }
    out
}

/// The distinct arguments of sin and cos nodes that a function reaches.
fn trig_arguments(tmt: &Tmt, outputs: &[Id]) -> BTreeSet<Id> {
    tmt.graph
        .reachable(outputs)
        .into_iter()
        .filter_map(|id| match tmt.graph.node(id) {
            Node::Sin(a) | Node::Cos(a) => Some(a),
            _ => None,
        })
        .collect()
}

#[test]
fn cat7_file_parses_with_one_fn_per_function() {
    let (model, tmt) = cat7();
    let text = emit::model_file(&model, &tmt, &Config::default());
    let file = syn::parse_file(&text).expect("the generated file parses");
    let fns = functions(&file);
    let names: Vec<String> = fns.iter().map(|f| f.sig.ident.to_string()).collect();
    let unique: HashSet<&String> = names.iter().collect();
    assert_eq!(unique.len(), names.len(), "duplicate functions: {names:?}");
    let mut want: Vec<String> = tmt.functions.iter().map(|f| f.name.clone()).collect();
    // Then `trig` and the `_with` twins of M̄ with d_EOM and of each
    // point's position and kinematics, in the same order.
    let shared: Vec<String> = want
        .iter()
        .filter(|n| {
            *n == "mass_matrix_and_d_eom"
                || (n.ends_with("_position") || n.ends_with("_kinematics"))
                    && !n.starts_with("com_")
        })
        .map(|n| format!("{n}_with"))
        .collect();
    want.push("trig".into());
    want.extend(shared);
    assert_eq!(
        names, want,
        "one fn per entry of tmt.functions, in order, then the shared trigonometry's"
    );
    // 11 body-level quantities, 4 per point (7) and 3 for the COM; `trig`,
    // M̄ with d_EOM and 2 per point again.
    assert_eq!(fns.len(), 11 + 4 * 7 + 3 + 1 + 1 + 2 * 7);
    // Each function has its doc and operation count.
    for (f, spec) in fns.iter().zip(&tmt.functions) {
        let docs: Vec<String> = f
            .attrs
            .iter()
            .filter(|a| a.path().is_ident("doc"))
            .map(|a| a.to_token_stream().to_string())
            .collect();
        assert!(
            docs.iter().any(|d| d.contains("Operations:")),
            "{}: {docs:?}",
            spec.name
        );
    }
}

#[test]
fn cat7_functions_are_straight_line() {
    let (model, tmt) = cat7();
    let text = emit::model_file(&model, &tmt, &Config::default());
    let file = syn::parse_file(&text).unwrap();
    for f in functions(&file) {
        let name = f.sig.ident.to_string();
        let stmts = &f.block.stmts;
        let (last, lets) = stmts.split_last().expect("a body");
        assert!(
            matches!(last, syn::Stmt::Expr(_, None)),
            "{name}: ends in its value"
        );
        let mut bound = HashSet::new();
        for s in lets {
            let syn::Stmt::Local(local) = s else {
                panic!(
                    "{name}: only `let`s before the value, found {}",
                    s.to_token_stream()
                );
            };
            // Every binding is new: no shadowing, one `let` per node.
            let mut names = Vec::new();
            idents(local.pat.to_token_stream(), &mut names);
            for n in names {
                assert!(bound.insert(n.clone()), "{name}: `{n}` bound twice");
            }
        }
        let mut words = Vec::new();
        idents(f.block.to_token_stream(), &mut words);
        for w in ["for", "while", "loop", "if", "match", "unsafe", "return"] {
            assert!(!words.iter().any(|x| x == w), "{name}: contains `{w}`");
        }
    }
}

#[test]
fn cat7_sin_cos_once_per_angle_and_function() {
    let (model, tmt) = cat7();
    let text = emit::model_file(&model, &tmt, &Config::default());
    let file = syn::parse_file(&text).unwrap();
    for (f, spec) in functions(&file).into_iter().zip(&tmt.functions) {
        let name = &spec.name;
        if f.block.stmts.len() == 1 {
            // A function whose sines and cosines are all of `trig(q)`'s
            // (M̄ with d_EOM) calls its `_with` twin on it.
            let body = f.block.to_token_stream().to_string();
            assert!(
                body.contains(&format!("{name}_with")) && body.contains("trig (q)"),
                "{name}: {body}"
            );
            continue;
        }
        let lets = trig_lets(f);
        // No trig call hides inside another expression.
        let mut words = Vec::new();
        idents(f.block.to_token_stream(), &mut words);
        let calls = words
            .iter()
            .filter(|w| ["sin", "cos", "sin_cos"].contains(&w.as_str()))
            .count();
        assert_eq!(calls, lets.len(), "{name}: trig calls outside `let`s");
        // One call per angle: no receiver twice.
        let receivers: HashSet<&String> = lets.iter().map(|(_, r)| r).collect();
        assert_eq!(receivers.len(), lets.len(), "{name}: {lets:?}");
        // As many as the distinct angles the function's expressions use.
        let angles = trig_arguments(&tmt, &spec.outputs);
        assert_eq!(lets.len(), angles.len(), "{name}: {lets:?}");
    }
    // cat7 has 6 distinct absolute angles (hip and tail are welded to the
    // waist): θ, θ+qw, θ+qft, θ+qft+qfs, θ+qw+qbt, θ+qw+qbt+qbs. The mass
    // matrix needs both sin and cos of each.
    let mm = functions(&file)
        .into_iter()
        .find(|f| f.sig.ident == "mass_matrix")
        .unwrap();
    let lets = trig_lets(mm);
    assert_eq!(lets.len(), 6, "{lets:?}");
    assert!(lets.iter().all(|(m, _)| m == "sin_cos"), "{lets:?}");
    let body = mm.block.to_token_stream().to_string();
    assert_eq!(body.matches("sin_cos").count(), 6);
    // Functions of the angles alone need no trig at all.
    let angles = functions(&file)
        .into_iter()
        .find(|f| f.sig.ident == "body_angles")
        .unwrap();
    assert!(trig_lets(angles).is_empty());
}

#[test]
fn model_module_wraps_items() {
    let (model, tmt) = cat7();
    let syn::Item::Mod(m) = emit::model_module(&model, &tmt, &Config::default()) else {
        panic!("expected a module");
    };
    assert_eq!(m.ident, "cat7");
    let items = &m.content.as_ref().unwrap().1;
    let fns = items
        .iter()
        .filter(|i| matches!(i, syn::Item::Fn(f) if matches!(f.vis, syn::Visibility::Public(_))))
        .count();
    // Each function, `trig`, and the `_with` twins of M̄ with d_EOM and of
    // the 7 points' positions and kinematics.
    assert_eq!(fns, tmt.functions.len() + 1 + 1 + 2 * 7);
}

#[test]
fn model_numbers_are_literals() {
    let (model, tmt) = cat7();
    let text = emit::model_file(&model, &tmt, &Config::default());
    // The masses, limits and the gravity appear in INFO.
    for lit in ["1.68", "0.057", "0.632", "9.81", "6.2", "1.67"] {
        assert!(text.contains(lit), "missing literal {lit}");
    }
    for name in ["\"qw\"", "\"front_tip\"", "\"back_shank\""] {
        assert!(text.contains(name), "missing {name}");
    }
    // The total mass is a literal that reads back to the model's sum.
    let at = text.find("total_mass: ").expect("total_mass in INFO") + "total_mass: ".len();
    let lit: String = text[at..]
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.' || *c == 'e' || *c == '-')
        .collect();
    assert_eq!(lit.parse::<f64>().unwrap(), model.total_mass(), "{lit}");
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 256,
        rng_seed: RngSeed::Fixed(7),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// A literal reads back to the same bits.
    #[test]
    fn float_literals_round_trip(bits in any::<u64>()) {
        let c = f64::from_bits(bits);
        prop_assume!(c.is_finite());
        let text = emit::float(c).to_string().replace(' ', "");
        let back: f64 = text.parse().unwrap();
        prop_assert_eq!(back.to_bits(), if c == 0.0 { 0 } else { c.to_bits() }, "{}", text);
    }
}

/// The emitted functions call the module's `sin_cos`, `sin` and `cos`,
/// which are f64's own by default and the configured module's otherwise
/// (`Config::trig_path`; `build.rs` sets the runtime's).
#[test]
fn trigonometry_is_configurable() {
    let model = Model::parse(PENDULUM1, "pendulum1.ron").unwrap();
    let tmt = Tmt::build(&model);
    let own = emit::model_file(&model, &tmt, &Config::default());
    assert!(own.contains("let (s_q1, c_q1) = sin_cos(q_q1);"), "{own}");
    assert!(
        own.contains("x.sin_cos()") && !own.contains("::trig"),
        "{own}"
    );
    let config = Config {
        trig_path: Some("crate::fast::trig".into()),
        ..Config::default()
    };
    let text = emit::model_file(&model, &tmt, &config);
    assert!(text.contains("crate::fast::trig::sin_cos(x)"), "{text}");
    assert!(
        text.contains("crate::fast::trig::sin(x)") && text.contains("crate::fast::trig::cos(x)")
    );
    assert!(!text.contains("x.sin_cos()"), "{text}");
}
