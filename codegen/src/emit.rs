//! Emission of straight-line Rust from the expression DAG (SPEC.md §4).
//!
//! One function per quantity. Within a function every node used more than
//! once gets one `let`; nodes used once are inlined with the parentheses their
//! precedence needs (so the evaluation order, and the floating-point result,
//! is exactly the DAG's); `sin`/`cos` of the same angle become one
//! `sin_cos()`. Model numbers are literals. The output is formatted with
//! prettyplease.

use std::collections::HashMap;

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use crate::expr::{Graph, Id, Node};
use crate::model::{Attachment, Model, PointRole, Root};
use crate::tmt::{Function, Inputs, Shape, Tmt};

/// Options of the emitted code, like prost-build's `Config`.
#[derive(Clone, Debug)]
pub struct Config {
    /// Path of the crate that defines the model trait (`Model`, `ModelInfo`,
    /// and a re-export of `nalgebra`).
    pub runtime_path: String,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            runtime_path: "::catland_runtime".into(),
        }
    }
}

impl Config {
    fn runtime(&self) -> TokenStream {
        self.runtime_path
            .parse()
            .expect("runtime_path must be a Rust path")
    }
}

/// Precedence of an inlined expression, loosest first.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    Sum,
    Product,
    Unary,
    Atom,
}

struct Expr {
    tokens: TokenStream,
    prec: Prec,
}

fn wrap(e: &Expr, min: Prec) -> TokenStream {
    let t = &e.tokens;
    if e.prec < min { quote!((#t)) } else { t.clone() }
}

/// A float literal that reads back to the same bits.
pub fn float(c: f64) -> TokenStream {
    let lit = Literal::f64_unsuffixed(c.abs());
    if c.is_sign_negative() && c != 0.0 {
        quote!(-#lit)
    } else {
        quote!(#lit)
    }
}

/// The body of one function: `let` bindings and the output expressions.
struct Body {
    lets: Vec<TokenStream>,
    outputs: Vec<TokenStream>,
}

fn bind(lets: &mut Vec<TokenStream>, id: Id, e: Expr) -> Expr {
    let name = format_ident!("v{}", id.index());
    let t = e.tokens;
    lets.push(quote!(let #name = #t;));
    Expr {
        tokens: quote!(#name),
        prec: Prec::Atom,
    }
}

fn input_name(dof: usize, v: u32) -> Ident {
    let v = v as usize;
    if v < dof {
        format_ident!("q{}", v)
    } else {
        format_ident!("qd{}", v - dof)
    }
}

fn straight_line(graph: &Graph, dof: usize, roots: &[Id]) -> Body {
    let order = graph.reachable(roots);
    let mut uses: HashMap<Id, usize> = HashMap::new();
    for &id in &order {
        match graph.node(id) {
            Node::Add(a, b) | Node::Sub(a, b) | Node::Mul(a, b) => {
                *uses.entry(a).or_default() += 1;
                *uses.entry(b).or_default() += 1;
            }
            Node::Neg(a) | Node::Sin(a) | Node::Cos(a) => *uses.entry(a).or_default() += 1,
            Node::Const(_) | Node::Var(_) => {}
        }
    }
    for r in roots {
        *uses.entry(*r).or_default() += 1;
    }
    // Arguments whose sin and cos are both needed: one sin_cos() call.
    let mut sin_of: HashMap<Id, Id> = HashMap::new();
    let mut cos_of: HashMap<Id, Id> = HashMap::new();
    for &id in &order {
        match graph.node(id) {
            Node::Sin(a) => {
                sin_of.insert(a, id);
            }
            Node::Cos(a) => {
                cos_of.insert(a, id);
            }
            _ => {}
        }
    }

    let mut exprs: HashMap<Id, Expr> = HashMap::new();
    let mut lets = Vec::new();
    let mut inputs_used = Vec::new();
    for &id in &order {
        let e = match graph.node(id) {
            Node::Const(bits) => {
                let c = f64::from_bits(bits);
                Expr {
                    tokens: float(c),
                    prec: if c < 0.0 { Prec::Unary } else { Prec::Atom },
                }
            }
            Node::Var(v) => {
                inputs_used.push(v);
                let name = input_name(dof, v);
                Expr {
                    tokens: quote!(#name),
                    prec: Prec::Atom,
                }
            }
            Node::Add(a, b) | Node::Sub(a, b) => {
                let l = wrap(&exprs[&a], Prec::Sum);
                let r = wrap(&exprs[&b], Prec::Product);
                let tokens = if matches!(graph.node(id), Node::Add(..)) {
                    quote!(#l + #r)
                } else {
                    quote!(#l - #r)
                };
                Expr {
                    tokens,
                    prec: Prec::Sum,
                }
            }
            Node::Mul(a, b) => {
                let l = wrap(&exprs[&a], Prec::Product);
                let r = wrap(&exprs[&b], Prec::Unary);
                Expr {
                    tokens: quote!(#l * #r),
                    prec: Prec::Product,
                }
            }
            Node::Neg(a) => {
                let x = wrap(&exprs[&a], Prec::Unary);
                Expr {
                    tokens: quote!(-#x),
                    prec: Prec::Unary,
                }
            }
            Node::Sin(a) | Node::Cos(a) => {
                let is_sin = matches!(graph.node(id), Node::Sin(_));
                if let (Some(&s), Some(&c)) = (sin_of.get(&a), cos_of.get(&a)) {
                    // The first of the pair emits sin_cos for both.
                    if id == s.min(c) {
                        let x = wrap(&exprs[&a], Prec::Atom);
                        let (sn, cn) = (format_ident!("v{}", s.index()), format_ident!("v{}", c.index()));
                        lets.push(quote!(let (#sn, #cn) = #x.sin_cos();));
                        for (n, i) in [(sn, s), (cn, c)] {
                            exprs.insert(
                                i,
                                Expr {
                                    tokens: quote!(#n),
                                    prec: Prec::Atom,
                                },
                            );
                        }
                    }
                    continue;
                }
                let x = wrap(&exprs[&a], Prec::Atom);
                let tokens = if is_sin {
                    quote!(#x.sin())
                } else {
                    quote!(#x.cos())
                };
                bind(
                    &mut lets,
                    id,
                    Expr {
                        tokens,
                        prec: Prec::Atom,
                    },
                )
            }
        };
        let shared = uses.get(&id).copied().unwrap_or(0) > 1;
        let leaf = matches!(graph.node(id), Node::Const(_) | Node::Var(_));
        let e = if shared && !leaf && e.prec != Prec::Atom {
            bind(&mut lets, id, e)
        } else {
            e
        };
        exprs.insert(id, e);
    }
    inputs_used.sort_unstable();
    let mut prelude: Vec<TokenStream> = inputs_used
        .iter()
        .map(|&v| {
            let name = input_name(dof, v);
            let (src, i) = if (v as usize) < dof {
                (quote!(q), int(v as usize))
            } else {
                (quote!(qd), int(v as usize - dof))
            };
            quote!(let #name = #src[#i];)
        })
        .collect();
    prelude.extend(lets);
    Body {
        lets: prelude,
        outputs: roots.iter().map(|r| exprs[r].tokens.clone()).collect(),
    }
}

/// An unsuffixed integer literal (`8`, not `8usize`).
fn int(n: usize) -> Literal {
    Literal::usize_unsuffixed(n)
}

fn return_type(na: &TokenStream, shape: Shape) -> TokenStream {
    match shape {
        Shape::Scalar => quote!(f64),
        Shape::Vector(r) => {
            let r = int(r);
            quote!(#na::SVector<f64, #r>)
        }
        Shape::Matrix(r, c) => {
            let (r, c) = (int(r), int(c));
            quote!(#na::SMatrix<f64, #r, #c>)
        }
        Shape::Scalars(k) => {
            let k = int(k);
            quote!([f64; #k])
        }
        Shape::Vectors(k, r) => {
            let (k, r) = (int(k), int(r));
            quote!([#na::SVector<f64, #r>; #k])
        }
        Shape::Matrices(k, r, c) => {
            let (k, r, c) = (int(k), int(r), int(c));
            quote!([#na::SMatrix<f64, #r, #c>; #k])
        }
    }
}

fn build_value(na: &TokenStream, shape: Shape, out: &[TokenStream]) -> TokenStream {
    let vector = |r: usize, items: &[TokenStream]| {
        let r = int(r);
        quote!(#na::SVector::<f64, #r>::from_column_slice(&[#(#items),*]))
    };
    let matrix = |r: usize, c: usize, items: &[TokenStream]| {
        let (r, c) = (int(r), int(c));
        quote!(#na::SMatrix::<f64, #r, #c>::from_row_slice(&[#(#items),*]))
    };
    match shape {
        Shape::Scalar => out[0].clone(),
        Shape::Vector(r) => vector(r, out),
        Shape::Matrix(r, c) => matrix(r, c, out),
        Shape::Scalars(_) => quote!([#(#out),*]),
        Shape::Vectors(_, r) => {
            let items: Vec<TokenStream> = out.chunks(r.max(1)).map(|ch| vector(r, ch)).collect();
            quote!([#(#items),*])
        }
        Shape::Matrices(_, r, c) => {
            let items: Vec<TokenStream> = out
                .chunks((r * c).max(1))
                .map(|ch| matrix(r, c, ch))
                .collect();
            quote!([#(#items),*])
        }
    }
}

fn function(tmt: &Tmt, na: &TokenStream, f: &Function) -> TokenStream {
    let n = int(tmt.dof);
    let name = format_ident!("{}", f.name);
    let doc = &f.doc;
    let ops = tmt.operation_count(f);
    let ops_doc = format!(
        "Operations: {} add, {} mul, {} neg, {} trig.",
        ops.adds, ops.muls, ops.negs, ops.trig
    );
    let body = straight_line(&tmt.graph, tmt.dof, &f.outputs);
    let lets = &body.lets;
    let value = build_value(na, f.shape, &body.outputs);
    let ret = return_type(na, f.shape);
    let args = match f.inputs {
        Inputs::Q => quote!(q: &#na::SVector<f64, #n>),
        Inputs::QAndQd => quote!(q: &#na::SVector<f64, #n>, qd: &#na::SVector<f64, #n>),
    };
    quote! {
        #[doc = #doc]
        #[doc = ""]
        #[doc = #ops_doc]
        pub fn #name(#args) -> #ret {
            #(#lets)*
            #value
        }
    }
}

fn info(model: &Model, tmt: &Tmt, rt: &TokenStream) -> TokenStream {
    let name = &model.name;
    let floating = model.root == Root::Floating;
    let gravity = float(model.gravity);
    let total = float(model.total_mass());
    let coords = model.coordinate_names();
    let pair = |p: [f64; 2]| {
        let (a, b) = (float(p[0]), float(p[1]));
        quote!([#a, #b])
    };
    let bodies = model.bodies.iter().map(|b| {
        let (bn, m, i, c) = (&b.name, float(b.mass), float(b.inertia), pair(b.com));
        let (parent, joint) = match b.attachment {
            Attachment::Root => (quote!(None), quote!(#rt::model::JointKind::Root)),
            Attachment::Revolute {
                parent,
                at,
                coordinate,
            } => {
                let (at, parent, coordinate) = (pair(at), int(parent), int(coordinate));
                (
                    quote!(Some(#parent)),
                    quote!(#rt::model::JointKind::Revolute { coordinate: #coordinate, at: #at }),
                )
            }
            Attachment::Fixed { parent, at, angle } => {
                let (at, angle, parent) = (pair(at), float(angle), int(parent));
                (
                    quote!(Some(#parent)),
                    quote!(#rt::model::JointKind::Fixed { at: #at, angle: #angle }),
                )
            }
        };
        quote!(#rt::model::BodyInfo { name: #bn, mass: #m, inertia: #i, com: #c, parent: #parent, joint: #joint })
    });
    let base = model.base_dof();
    let joints = model.joints.iter().enumerate().map(|(k, j)| {
        let coordinate = int(base + k);
        let (jn, body) = (&j.name, int(j.body));
        let (lo, hi, sp, tq, kp, kd) = (
            float(j.lower),
            float(j.upper),
            float(j.max_speed),
            float(j.max_torque),
            float(j.kp),
            float(j.kd),
        );
        quote!(#rt::model::JointInfo { name: #jn, coordinate: #coordinate, body: #body, lower: #lo, upper: #hi, max_speed: #sp, max_torque: #tq, kp: #kp, kd: #kd })
    });
    let points = model.points.iter().map(|p| {
        let (pn, body, at) = (&p.name, int(p.body), pair(p.at));
        let role = match p.role {
            PointRole::Tip => quote!(Tip),
            PointRole::Protected => quote!(Protected),
            PointRole::Marker => quote!(Marker),
        };
        quote!(#rt::model::PointInfo { name: #pn, body: #body, at: #at, role: #rt::model::PointRole::#role })
    });
    let functions = tmt.functions.iter().map(|f| {
        let o = tmt.operation_count(f);
        let (fname, a, m, ng, t) = (&f.name, int(o.adds), int(o.muls), int(o.negs), int(o.trig));
        quote!(#rt::model::FunctionInfo { name: #fname, operations: #rt::model::OperationCount { adds: #a, muls: #m, negs: #ng, trig: #t } })
    });
    quote! {
        /// Static description of the model.
        pub static INFO: #rt::model::ModelInfo = #rt::model::ModelInfo {
            name: #name,
            floating_base: #floating,
            gravity: #gravity,
            total_mass: #total,
            coordinates: &[#(#coords),*],
            bodies: &[#(#bodies),*],
            joints: &[#(#joints),*],
            points: &[#(#points),*],
            functions: &[#(#functions),*],
        };
    }
}

fn trait_impl(model: &Model, tmt: &Tmt, rt: &TokenStream, na: &TokenStream) -> TokenStream {
    let n = int(tmt.dof);
    let v = quote!(#na::SVector<f64, #n>);
    let dispatch = |suffix: &str, args: TokenStream| {
        let arms = model.points.iter().enumerate().map(|(i, p)| {
            let f = format_ident!("{}_{}", p.name, suffix);
            let i = int(i);
            quote!(#i => #f(#args),)
        });
        let count = model.points.len();
        quote! {
            match point {
                #(#arms)*
                _ => panic!("point index {} out of range (model has {} points)", point, #count),
            }
        }
    };
    let pos = dispatch("position", quote!(q));
    let jac = dispatch("jacobian", quote!(q));
    let jdot = dispatch("jdot_qd", quote!(q, qd));
    quote! {
        /// The generated model, implementing the runtime's model trait.
        #[derive(Clone, Copy, Debug, Default)]
        pub struct Model;

        impl #rt::Model<#n> for Model {
            fn info(&self) -> &'static #rt::ModelInfo { &INFO }
            fn mass_matrix(&self, q: &#v) -> #na::SMatrix<f64, #n, #n> { mass_matrix(q) }
            fn d_eom(&self, q: &#v, qd: &#v) -> #v { d_eom(q, qd) }
            fn body_poses(&self, q: &#v, out: &mut [#na::Vector3<f64>]) { out.copy_from_slice(&body_poses(q)) }
            fn body_jacobians(&self, q: &#v, out: &mut [#na::SMatrix<f64, 3, #n>]) { out.copy_from_slice(&body_jacobians(q)) }
            fn body_convective(&self, q: &#v, qd: &#v, out: &mut [#na::Vector3<f64>]) { out.copy_from_slice(&body_convective(q, qd)) }
            fn body_angles(&self, q: &#v, out: &mut [f64]) { out.copy_from_slice(&body_angles(q)) }
            fn point_position(&self, point: usize, q: &#v) -> #na::Vector2<f64> { #pos }
            fn point_jacobian(&self, point: usize, q: &#v) -> #na::SMatrix<f64, 2, #n> { #jac }
            fn point_jdot_qd(&self, point: usize, q: &#v, qd: &#v) -> #na::Vector2<f64> { #jdot }
            fn com_position(&self, q: &#v) -> #na::Vector2<f64> { com_position(q) }
            fn com_jacobian(&self, q: &#v) -> #na::SMatrix<f64, 2, #n> { com_jacobian(q) }
            fn com_jdot_qd(&self, q: &#v, qd: &#v) -> #na::Vector2<f64> { com_jdot_qd(q, qd) }
            fn linear_momentum_rows(&self, q: &#v) -> #na::SMatrix<f64, 2, #n> { linear_momentum_rows(q) }
            fn angular_momentum_row(&self, q: &#v) -> #na::SMatrix<f64, 1, #n> { angular_momentum_row(q) }
            fn kinetic_energy(&self, q: &#v, qd: &#v) -> f64 { kinetic_energy(q, qd) }
            fn potential_energy(&self, q: &#v) -> f64 { potential_energy(q) }
        }
    }
}

/// The module items of one model (without the `mod` wrapper).
pub fn model_items(model: &Model, tmt: &Tmt, config: &Config) -> TokenStream {
    let rt = config.runtime();
    let na = quote!(#rt::nalgebra);
    let n = int(tmt.dof);
    let nb = int(tmt.bodies);
    let functions = tmt.functions.iter().map(|f| function(tmt, &na, f));
    let info = info(model, tmt, &rt);
    let imp = trait_impl(model, tmt, &rt, &na);
    quote! {
        /// Number of generalized coordinates.
        pub const DOF: usize = #n;
        /// Number of bodies (welded ones included).
        pub const BODIES: usize = #nb;
        #info
        #imp
        #(#functions)*
    }
}

/// Formats tokens of a whole file.
pub fn format(tokens: TokenStream) -> String {
    let file: syn::File = syn::parse2(tokens).expect("generated code must parse");
    prettyplease::unparse(&file)
}

/// One model as a complete formatted file (its items at top level).
pub fn model_file(model: &Model, tmt: &Tmt, config: &Config) -> String {
    format(model_items(model, tmt, config))
}

/// Wraps model items into `pub mod NAME { … }` with the lints generated code needs.
pub fn model_module(model: &Model, tmt: &Tmt, config: &Config) -> TokenStream {
    let name = Ident::new(&model.name, Span::call_site());
    let items = model_items(model, tmt, config);
    let doc = format!("Generated from the model `{}`. Do not edit.", model.name);
    quote! {
        #[doc = #doc]
        #[allow(clippy::all, clippy::pedantic, unused_variables, unused_parens)]
        pub mod #name {
            #items
        }
    }
}
