//! Emission of straight-line Rust from the expression DAG (SPEC.md §4).
//!
//! One function per quantity. Within a function every node used more than
//! once gets one `let`; nodes used once are inlined with the parentheses their
//! precedence needs (so the evaluation order, and the floating-point result,
//! is exactly the DAG's); `sin`/`cos` of the same angle become one
//! `sin_cos(x)` call, of f64's own or of the module [`Config::trig_path`]
//! names. The output is formatted with prettyplease and meant to be
//! read (in the style of Robotran's symbolic output):
//!
//! - nodes are named after what they are where the TMT build knows it
//!   (`s_theta`, `c_waist`, `v_hip_x`, `j_chest_x_qw`, [`Graph::label`](crate::expr::Graph::label)),
//!   otherwise `v{id}` (the node's id: stable, and the same node has the same
//!   name in every function); inputs after their coordinates (`q_qw`, `qd_x`);
//! - the model's numbers are named constants (`CHEST_MASS`), and a constant
//!   the graph folded from them is written as the same f64 operations in the
//!   same order (`(CHEST_MASS * GRAVITY)`), which Rust evaluates exactly as
//!   the fold did: the results are bit-identical to the literal's;
//! - a `//` comment opens each section of the file and of each function.

mod constants;
mod format;
mod function;
mod info;
mod names;
mod straight_line;
mod syntax;

use proc_macro2::{Ident, Span, TokenStream};
use quote::quote;

use crate::expr::{Id, OperationCount};
use crate::model::Model;
use crate::tmt::Tmt;

pub use constants::Consts;
pub use format::{HEADER, format};
pub use syntax::float;

use format::section_item;
use function::{function, through_trig, trig_function};
use info::{info, trait_impl};
use names::input_names;
use straight_line::{GivenTrig, is_given};
use syntax::{int, parse};

/// Options of the emitted code, like prost-build's `Config`.
#[derive(Clone, Debug)]
pub struct Config {
    /// Path of the crate that defines the model trait (`Model`, `ModelInfo`,
    /// and a re-export of `nalgebra`).
    pub runtime_path: String,
    /// Path of a module with `sin_cos(f64) -> (f64, f64)`, `sin(f64) -> f64`
    /// and `cos(f64) -> f64` that the emitted code calls for its sines and
    /// cosines (a faster implementation than the platform's); `None`: f64's
    /// own methods.
    pub trig_path: Option<String>,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            runtime_path: "::catland_runtime".into(),
            trig_path: None,
        }
    }
}

impl Config {
    fn runtime(&self) -> TokenStream {
        self.runtime_path
            .parse()
            .expect("runtime_path must be a Rust path")
    }

    /// The module's `sin_cos`, `sin` and `cos`, which the functions call.
    fn trig(&self) -> TokenStream {
        let (sin_cos, sin, cos) = match &self.trig_path {
            Some(path) => {
                let path: TokenStream = path.parse().expect("trig_path must be a Rust path");
                (
                    quote! { #path::sin_cos(x) },
                    quote! { #path::sin(x) },
                    quote! { #path::cos(x) },
                )
            }
            None => (
                quote! { x.sin_cos() },
                quote! { x.sin() },
                quote! { x.cos() },
            ),
        };
        quote! {
            /// Sine and cosine of one angle.
            #[inline(always)]
            #[allow(dead_code)]
            fn sin_cos(x: f64) -> (f64, f64) { #sin_cos }
            #[inline(always)]
            #[allow(dead_code)]
            fn sin(x: f64) -> f64 { #sin }
            #[inline(always)]
            #[allow(dead_code)]
            fn cos(x: f64) -> f64 { #cos }
        }
    }
}

/// The module items of one model (without the `mod` wrapper).
pub fn model_items(model: &Model, tmt: &Tmt, config: &Config) -> Vec<syn::Item> {
    let rt = config.runtime();
    let n = int(tmt.dof);
    let nb = int(tmt.bodies);
    // Counted once: they go into each function's doc and into INFO.
    let counts: Vec<OperationCount> = tmt
        .functions
        .iter()
        .map(|f| tmt.operation_count(f))
        .collect();
    let info = info(model, tmt, &counts);
    // The functions a flow evaluation calls at one state, sharing one
    // `trig(q)`: their angles, each once.
    let shared: Vec<&crate::tmt::Function> = tmt
        .functions
        .iter()
        .filter(|f| shares_trig(model, &f.name))
        .collect();
    let roots: Vec<Id> = shared
        .iter()
        .flat_map(|f| f.outputs.iter().copied())
        .collect();
    let angles = tmt.graph.trig_angles(&roots);
    let given: GivenTrig = angles.iter().enumerate().map(|(i, &a)| (a, i)).collect();
    let imp = trait_impl(model, tmt, angles.len());
    let trig = config.trig();
    let head: syn::File = parse(quote! {
        use #rt::model as rt;
        use #rt::nalgebra::{ArrayStorage, SMatrix, SVector, Vector2, Vector3};
        /// Number of generalized coordinates.
        pub const DOF: usize = #n;
        /// Number of bodies (welded ones included).
        pub const BODIES: usize = #nb;
        #info
        #imp
    });
    let mut items = head.items;
    items.push(section_item(
        "Sines and cosines, of f64 or of the configured module",
    ));
    items.extend(parse::<syn::File>(trig).items);
    let inputs = input_names(&model.coordinate_names());
    let mut consts = Consts::default();
    let mut functions = Vec::new();
    let mut group = String::new();
    for (f, &ops) in tmt.functions.iter().zip(&counts) {
        let g = function_group(&f.name);
        if g != group {
            functions.push(section_item(&g));
            group = g;
        }
        if shares_trig(model, &f.name) && tmt.graph.trig_angles(&f.outputs) == angles {
            functions.push(through_trig(tmt, f, ops));
        } else {
            functions.push(function(tmt, &inputs, &mut consts, f, ops, None));
        }
    }
    functions.push(section_item(
        "Shared trigonometry: `trig(q)` once per state, and the functions a step evaluates at that state reading it",
    ));
    functions.push(trig_function(tmt, &inputs, &mut consts, &angles));
    for f in shared {
        let ops = tmt
            .graph
            .operation_count_until(&f.outputs, is_given(&tmt.graph, &given));
        functions.push(function(tmt, &inputs, &mut consts, f, ops, Some(&given)));
    }
    let declared = consts.items();
    if !declared.is_empty() {
        // After DOF and BODIES, before INFO.
        let at = items
            .iter()
            .position(|i| matches!(i, syn::Item::Static(_)))
            .unwrap_or(items.len());
        let mut numbers = vec![section_item(
            "The model's numbers (SI units), as in the model file",
        )];
        numbers.extend(declared);
        items.splice(at..at, numbers);
    }
    items.extend(functions);
    items
}

/// Whether the function `name` has a `_with` twin reading `trig(q)`:
/// M̄ with d_EOM, and each point's position and kinematics.
fn shares_trig(model: &Model, name: &str) -> bool {
    name == "mass_matrix_and_d_eom"
        || model.points.iter().any(|p| {
            name.strip_prefix(p.name.as_str())
                .is_some_and(|rest| rest == "_position" || rest == "_kinematics")
        })
}

/// The file section a generated function belongs to.
fn function_group(name: &str) -> String {
    if name.starts_with("body_") {
        "Per-body kinematics: T, its Jacobian and convective terms (paper Eq. 2)".into()
    } else if matches!(name, "mass_matrix" | "d_eom" | "mass_matrix_and_d_eom") {
        "Equations of motion: mass matrix and d_EOM (paper Eq. 1, 2)".into()
    } else if let Some(point) = ["_position", "_jacobian", "_jdot_qd", "_kinematics"]
        .iter()
        .find_map(|s| name.strip_suffix(s))
    {
        if point == "com" {
            "The centre of mass: position, Jacobian, convective term".into()
        } else {
            format!("Point `{point}`: position, Jacobian, convective term")
        }
    } else {
        "Momenta and energies".into()
    }
}

/// One model as a complete formatted file (its items at top level).
pub fn model_file(model: &Model, tmt: &Tmt, config: &Config) -> String {
    format(model_items(model, tmt, config))
}

/// Wraps model items into `pub mod NAME { … }` with the lints generated code needs.
pub fn model_module(model: &Model, tmt: &Tmt, config: &Config) -> syn::Item {
    let name = Ident::new(&model.name, Span::call_site());
    let doc = format!(" Generated from the model `{}`. Do not edit.", model.name);
    let mut module: syn::ItemMod = parse(quote! {
        #[doc = #doc]
        #[allow(clippy::all, clippy::pedantic, unused_variables, unused_parens)]
        pub mod #name {}
    });
    if let Some((_, content)) = module.content.as_mut() {
        *content = model_items(model, tmt, config);
    }
    syn::Item::Mod(module)
}
