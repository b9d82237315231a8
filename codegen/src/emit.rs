//! Emission of straight-line Rust from the expression DAG (SPEC.md §4).
//!
//! One function per quantity. Within a function every node used more than
//! once gets one `let`; nodes used once are inlined with the parentheses their
//! precedence needs (so the evaluation order, and the floating-point result,
//! is exactly the DAG's); `sin`/`cos` of the same angle become one
//! `sin_cos()`. The output is formatted with prettyplease and meant to be
//! read (in the style of Robotran's symbolic output):
//!
//! - nodes are named after what they are where the TMT build knows it
//!   (`s_theta`, `c_waist`, `v_hip_x`, `j_chest_x_qw`, [`Graph::label`]),
//!   otherwise `v{id}` (the node's id: stable, and the same node has the same
//!   name in every function); inputs after their coordinates (`q_qw`, `qd_x`);
//! - the model's numbers are named constants (`CHEST_MASS`), and a constant
//!   the graph folded from them is written as the same f64 operations in the
//!   same order (`(CHEST_MASS * GRAVITY)`), which Rust evaluates exactly as
//!   the fold did: the results are bit-identical to the literal's;
//! - a `//` comment opens each section of the file and of each function.

use std::collections::{HashMap, HashSet};
use std::sync::Arc;

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use crate::expr::{Graph, Id, Node, OperationCount, Sym};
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

/// An expression of the function body with its precedence. Bodies are built
/// as syn trees directly (no token round trip), which keeps generation of
/// large models fast.
struct Code {
    expr: syn::Expr,
    prec: Prec,
}

impl Code {
    fn atom(expr: syn::Expr) -> Code {
        Code {
            expr,
            prec: Prec::Atom,
        }
    }

    /// The expression, parenthesized if it binds looser than `min`.
    fn at_least(self, min: Prec) -> syn::Expr {
        if self.prec < min {
            syn::Expr::Paren(syn::ExprParen {
                attrs: vec![],
                paren_token: Default::default(),
                expr: Box::new(self.expr),
            })
        } else {
            self.expr
        }
    }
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

fn path(name: Ident) -> syn::Expr {
    syn::Expr::Path(syn::ExprPath {
        attrs: vec![],
        qself: None,
        path: name.into(),
    })
}

fn literal(c: f64) -> Code {
    let lit = syn::Expr::Lit(syn::ExprLit {
        attrs: vec![],
        lit: syn::Lit::Float(syn::LitFloat::new(
            &Literal::f64_unsuffixed(c.abs()).to_string(),
            Span::call_site(),
        )),
    });
    if c < 0.0 {
        unary_neg(Code::atom(lit))
    } else {
        Code::atom(lit)
    }
}

fn unary_neg(x: Code) -> Code {
    Code {
        expr: syn::Expr::Unary(syn::ExprUnary {
            attrs: vec![],
            op: syn::UnOp::Neg(Default::default()),
            expr: Box::new(x.at_least(Prec::Unary)),
        }),
        prec: Prec::Unary,
    }
}

/// `l op r` for a left-associative operator of precedence `prec`.
fn binary(l: Code, op: syn::BinOp, r: Code, prec: Prec) -> Code {
    let right_min = if prec == Prec::Sum {
        Prec::Product
    } else {
        Prec::Unary
    };
    Code {
        expr: syn::Expr::Binary(syn::ExprBinary {
            attrs: vec![],
            left: Box::new(l.at_least(prec)),
            op,
            right: Box::new(r.at_least(right_min)),
        }),
        prec,
    }
}

fn method(receiver: Code, name: &str) -> Code {
    Code::atom(syn::Expr::MethodCall(syn::ExprMethodCall {
        attrs: vec![],
        receiver: Box::new(receiver.at_least(Prec::Atom)),
        dot_token: Default::default(),
        method: Ident::new(name, Span::call_site()),
        turbofish: None,
        paren_token: Default::default(),
        args: Default::default(),
    }))
}

fn pat(name: Ident) -> syn::Pat {
    syn::Pat::Ident(syn::PatIdent {
        attrs: vec![],
        by_ref: None,
        mutability: None,
        ident: name,
        subpat: None,
    })
}

fn let_stmt(pattern: syn::Pat, value: syn::Expr) -> syn::Stmt {
    syn::Stmt::Local(syn::Local {
        attrs: vec![],
        let_token: Default::default(),
        modifiers: Default::default(),
        pat: pattern,
        init: Some(syn::LocalInit {
            eq_token: Default::default(),
            expr: Box::new(value),
            diverge: None,
        }),
        semi_token: Default::default(),
    })
}

fn node_name(graph: &Graph, id: Id) -> Ident {
    match graph.label_of(id) {
        Some(label) => Ident::new(label, Span::call_site()),
        None => format_ident!("v{}", id.index()),
    }
}

/// Marks a `// text` comment line; [`format`] turns the marker into it.
const SECTION: &str = "__catland_section";

fn section_stmt(text: &str) -> syn::Stmt {
    let mac = format_ident!("{}", SECTION);
    parse(quote!(#mac!(#text);))
}

fn section_item(text: &str) -> syn::Item {
    let mac = format_ident!("{}", SECTION);
    parse(quote!(#mac!(#text);))
}

/// The named numbers a module's functions use, declared once per module as
/// `const NAME: f64 = value;`. A name that would stand
/// for two values (two model names that upper-case alike) gets a suffix.
#[derive(Default)]
pub struct Consts {
    idents: HashMap<(Arc<str>, u64), Ident>,
    taken: HashSet<String>,
    order: Vec<(Ident, f64)>,
}

impl Consts {
    fn ident(&mut self, name: &Arc<str>, value: f64) -> Ident {
        let key = (name.clone(), value.to_bits());
        if let Some(i) = self.idents.get(&key) {
            return i.clone();
        }
        let mut text = name.to_string();
        let mut k = 2;
        while self.taken.contains(&text) {
            text = format!("{name}_{k}");
            k += 1;
        }
        self.taken.insert(text.clone());
        let ident = Ident::new(&text, Span::call_site());
        self.idents.insert(key, ident.clone());
        self.order.push((ident.clone(), value));
        ident
    }

    /// The `const` items, by name (so grouped by body).
    fn items(&self) -> Vec<syn::Item> {
        let mut order: Vec<&(Ident, f64)> = self.order.iter().collect();
        order.sort_by_key(|(name, _)| name.to_string());
        order
            .into_iter()
            .map(|(name, value)| {
                let v = float(*value);
                parse(quote!(const #name: f64 = #v;))
            })
            .collect()
    }

    /// The code of a constant expression, evaluated left to right exactly
    /// as the graph folded it.
    fn code(&mut self, sym: &Sym) -> Code {
        match sym {
            Sym::Name(n, v) => Code::atom(path(self.ident(n, *v))),
            Sym::Lit(c) => literal(*c),
            Sym::Neg(a) => unary_neg(self.code(a)),
            Sym::Add(a, b) | Sym::Sub(a, b) | Sym::Mul(a, b) | Sym::Div(a, b) => {
                let (l, r) = (self.code(a), self.code(b));
                let (op, prec) = match sym {
                    Sym::Add(..) => (syn::BinOp::Add(Default::default()), Prec::Sum),
                    Sym::Sub(..) => (syn::BinOp::Sub(Default::default()), Prec::Sum),
                    Sym::Mul(..) => (syn::BinOp::Mul(Default::default()), Prec::Product),
                    _ => (syn::BinOp::Div(Default::default()), Prec::Product),
                };
                binary(l, op, r, prec)
            }
        }
    }

    /// A constant node: its named expression in parentheses (it is one
    /// number), or the literal.
    fn constant(&mut self, graph: &Graph, id: Id, c: f64) -> Code {
        match graph.sym(id) {
            Some(sym) => {
                let code = self.code(sym);
                match code.prec {
                    Prec::Atom => code,
                    _ => Code::atom(syn::Expr::Paren(syn::ExprParen {
                        attrs: vec![],
                        paren_token: Default::default(),
                        expr: Box::new(code.expr),
                    })),
                }
            }
            None => literal(c),
        }
    }
}

/// The body of one function: `let` bindings and the output expressions.
struct Body {
    lets: Vec<syn::Stmt>,
    outputs: Vec<syn::Expr>,
}

/// Names of the inputs: `q_NAME` for q[i], then `qd_NAME` for q̇[i].
fn input_names(coordinates: &[String]) -> Vec<Ident> {
    let q = coordinates
        .iter()
        .map(|c| format_ident!("q_{}", c.to_lowercase()));
    let qd = coordinates
        .iter()
        .map(|c| format_ident!("qd_{}", c.to_lowercase()));
    q.chain(qd).collect()
}

/// How often each node is used by the nodes of `order` and by the outputs.
fn use_counts(graph: &Graph, order: &[Id], roots: &[Id]) -> HashMap<Id, usize> {
    let mut uses: HashMap<Id, usize> = HashMap::new();
    for &id in order {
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
    uses
}

/// Arguments whose sin and cos are both needed, with (sin, cos) nodes.
fn sin_cos_pairs(graph: &Graph, order: &[Id]) -> HashMap<Id, (Id, Id)> {
    let mut sin_of: HashMap<Id, Id> = HashMap::new();
    let mut cos_of: HashMap<Id, Id> = HashMap::new();
    for &id in order {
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
    sin_of
        .into_iter()
        .filter_map(|(a, s)| cos_of.get(&a).map(|&c| (a, (s, c))))
        .collect()
}

/// `order` rearranged so that every sin/cos (and the angle it takes) comes
/// first: the calls then run back to back, before the arithmetic, and no
/// intermediate value has to survive a call in a spilled register.
fn trig_first(graph: &Graph, order: Vec<Id>) -> (Vec<Id>, usize) {
    let trig: Vec<Id> = order
        .iter()
        .copied()
        .filter(|&id| matches!(graph.node(id), Node::Sin(_) | Node::Cos(_)))
        .collect();
    let first: std::collections::HashSet<Id> = graph.reachable(&trig).into_iter().collect();
    let (mut head, tail): (Vec<Id>, Vec<Id>) = order.into_iter().partition(|id| first.contains(id));
    let n = head.len();
    head.extend(tail);
    (head, n)
}

/// Straight-line code for `roots`: one `let` per node used twice (and per
/// sin/cos), single-use nodes inlined into their user.
/// `inputs` names q[i] and q̇[i] (2 × dof names).
fn straight_line(graph: &Graph, inputs: &[Ident], consts: &mut Consts, roots: &[Id]) -> Body {
    let dof = inputs.len() / 2;
    let reachable = graph.reachable(roots);
    let uses = use_counts(graph, &reachable, roots);
    let pairs = sin_cos_pairs(graph, &reachable);
    let (order, head) = trig_first(graph, reachable);
    // The section a let opens, and the last one opened.
    let section = |k: usize| {
        if k < head {
            "Absolute angles, their sines and cosines"
        } else {
            "Intermediate quantities, each used more than once"
        }
    };
    // The section of each let, filled in at the next iteration (the loop
    // body `continue`s).
    let mut let_sections: Vec<&str> = Vec::new();
    let mut last = 0;
    // An inlined node's code is moved into its single user; a bound node is
    // referred to by name.
    let mut pending: HashMap<Id, Code> = HashMap::new();
    let mut bound: HashMap<Id, Ident> = HashMap::new();
    let mut lets = Vec::new();
    let mut inputs_used = Vec::new();
    let mut take = |pending: &mut HashMap<Id, Code>, bound: &HashMap<Id, Ident>, id: Id| -> Code {
        match graph.node(id) {
            Node::Const(bits) => consts.constant(graph, id, f64::from_bits(bits)),
            Node::Var(v) => Code::atom(path(inputs[v as usize].clone())),
            _ => match bound.get(&id) {
                Some(name) => Code::atom(path(name.clone())),
                None => pending.remove(&id).expect("inlined node used once"),
            },
        }
    };
    for (k, &id) in order.iter().enumerate() {
        let_sections.resize(lets.len(), section(last));
        last = k;
        let code = match graph.node(id) {
            Node::Const(_) => continue,
            Node::Var(v) => {
                inputs_used.push(v);
                continue;
            }
            Node::Add(a, b) | Node::Sub(a, b) => {
                let (l, r) = (take(&mut pending, &bound, a), take(&mut pending, &bound, b));
                let op = if matches!(graph.node(id), Node::Add(..)) {
                    syn::BinOp::Add(Default::default())
                } else {
                    syn::BinOp::Sub(Default::default())
                };
                binary(l, op, r, Prec::Sum)
            }
            Node::Mul(a, b) => {
                let (l, r) = (take(&mut pending, &bound, a), take(&mut pending, &bound, b));
                binary(l, syn::BinOp::Mul(Default::default()), r, Prec::Product)
            }
            Node::Neg(a) => unary_neg(take(&mut pending, &bound, a)),
            Node::Sin(a) | Node::Cos(a) => {
                if let Some(&(s, c)) = pairs.get(&a) {
                    // The first of the pair emits one sin_cos() for both.
                    if id == s.min(c) {
                        let x = method(take(&mut pending, &bound, a), "sin_cos");
                        let (sn, cn) = (node_name(graph, s), node_name(graph, c));
                        let names = syn::Pat::Tuple(syn::PatTuple {
                            attrs: vec![],
                            paren_token: Default::default(),
                            elems: [pat(sn.clone()), pat(cn.clone())].into_iter().collect(),
                        });
                        lets.push(let_stmt(names, x.expr));
                        bound.insert(s, sn);
                        bound.insert(c, cn);
                    }
                    continue;
                }
                let name = if matches!(graph.node(id), Node::Sin(_)) {
                    "sin"
                } else {
                    "cos"
                };
                let code = method(take(&mut pending, &bound, a), name);
                lets.push(let_stmt(pat(node_name(graph, id)), code.expr));
                bound.insert(id, node_name(graph, id));
                continue;
            }
        };
        if uses.get(&id).copied().unwrap_or(0) > 1 {
            lets.push(let_stmt(pat(node_name(graph, id)), code.expr));
            bound.insert(id, node_name(graph, id));
        } else {
            pending.insert(id, code);
        }
    }
    let_sections.resize(lets.len(), section(last));
    // A comment before the first let of each section.
    let mut commented = Vec::with_capacity(lets.len() + 2);
    let mut previous = None;
    for (stmt, text) in lets.into_iter().zip(let_sections) {
        if previous != Some(text) {
            commented.push(section_stmt(text));
            previous = Some(text);
        }
        commented.push(stmt);
    }
    let lets = commented;
    let outputs: Vec<syn::Expr> = roots
        .iter()
        .map(|&r| take(&mut pending, &bound, r).expr)
        .collect();
    inputs_used.sort_unstable();
    let mut prelude: Vec<syn::Stmt> = inputs_used
        .iter()
        .map(|&v| {
            let (src, i) = if (v as usize) < dof {
                ("q", v as usize)
            } else {
                ("qd", v as usize - dof)
            };
            let index = syn::Expr::Index(syn::ExprIndex {
                attrs: vec![],
                expr: Box::new(path(Ident::new(src, Span::call_site()))),
                bracket_token: Default::default(),
                index: Box::new(syn::Expr::Lit(syn::ExprLit {
                    attrs: vec![],
                    lit: syn::Lit::Int(syn::LitInt::new(&i.to_string(), Span::call_site())),
                })),
            });
            let_stmt(pat(inputs[v as usize].clone()), index)
        })
        .collect();
    if !prelude.is_empty() {
        let what = if inputs_used.iter().any(|&v| v as usize >= dof) {
            "Coordinates q and velocities qd"
        } else {
            "Coordinates q"
        };
        prelude.insert(0, section_stmt(what));
    }
    prelude.extend(lets);
    Body {
        lets: prelude,
        outputs,
    }
}

/// An unsuffixed integer literal (`8`, not `8usize`).
fn int(n: usize) -> Literal {
    Literal::usize_unsuffixed(n)
}

fn return_type(shape: Shape) -> TokenStream {
    match shape {
        Shape::Scalar => quote!(f64),
        Shape::Vector(r) => {
            let r = int(r);
            quote!(SVector<f64, #r>)
        }
        Shape::Matrix(r, c) => {
            let (r, c) = (int(r), int(c));
            quote!(SMatrix<f64, #r, #c>)
        }
        Shape::Scalars(k) => {
            let k = int(k);
            quote!([f64; #k])
        }
        Shape::Vectors(k, r) => {
            let (k, r) = (int(k), int(r));
            quote!([SVector<f64, #r>; #k])
        }
        Shape::Matrices(k, r, c) => {
            let (k, r, c) = (int(k), int(r), int(c));
            quote!([SMatrix<f64, #r, #c>; #k])
        }
        Shape::MatrixAndVector(n) => {
            let n = int(n);
            quote!((SMatrix<f64, #n, #n>, SVector<f64, #n>))
        }
    }
}

/// Parses a small generated fragment (signatures, constructors).
fn parse<T: syn::parse::Parse>(tokens: TokenStream) -> T {
    syn::parse2(tokens).expect("generated fragment must parse")
}

fn array(items: Vec<syn::Expr>) -> syn::Expr {
    syn::Expr::Array(syn::ExprArray {
        attrs: vec![],
        bracket_token: Default::default(),
        elems: items.into_iter().collect(),
    })
}

/// `SMatrix::from_array_storage(ArrayStorage([[column 0], …]))` from
/// row-major entries: the matrix is built in place, with no copy loop.
fn matrix_value(rows: usize, cols: usize, entries: Vec<syn::Expr>) -> syn::Expr {
    let mut columns: Vec<Vec<syn::Expr>> = (0..cols).map(|_| Vec::with_capacity(rows)).collect();
    for (k, e) in entries.into_iter().enumerate() {
        columns[k % cols.max(1)].push(e);
    }
    let storage = array(columns.into_iter().map(array).collect());
    // The dimensions follow from the nested array and the return type.
    let storage = call(parse(quote!(ArrayStorage)), storage);
    call(parse(quote!(SMatrix::from_array_storage)), storage)
}

/// `func(arg)`.
fn call(func: syn::Expr, arg: syn::Expr) -> syn::Expr {
    syn::Expr::Call(syn::ExprCall {
        attrs: vec![],
        func: Box::new(func),
        paren_token: Default::default(),
        args: [arg].into_iter().collect(),
    })
}

/// The returned value of `shape` from its entries (row-major).
fn build_value(shape: Shape, out: Vec<syn::Expr>) -> syn::Expr {
    let groups = |out: Vec<syn::Expr>, rows: usize, cols: usize| {
        let mut items = Vec::new();
        let mut it = out.into_iter().peekable();
        while it.peek().is_some() {
            items.push(matrix_value(
                rows,
                cols,
                it.by_ref().take(rows * cols).collect(),
            ));
        }
        array(items)
    };
    match shape {
        Shape::Scalar => out.into_iter().next().expect("a scalar output"),
        Shape::Vector(r) => matrix_value(r, 1, out),
        Shape::Matrix(r, c) => matrix_value(r, c, out),
        Shape::Scalars(_) => array(out),
        Shape::Vectors(_, r) => groups(out, r, 1),
        Shape::Matrices(_, r, c) => groups(out, r, c),
        Shape::MatrixAndVector(n) => {
            let mut out = out;
            let vector_part = out.split_off(n * n);
            let elems = [matrix_value(n, n, out), matrix_value(n, 1, vector_part)];
            syn::Expr::Tuple(syn::ExprTuple {
                attrs: vec![],
                paren_token: Default::default(),
                elems: elems.into_iter().collect(),
            })
        }
    }
}

fn function(
    tmt: &Tmt,
    inputs: &[Ident],
    consts: &mut Consts,
    f: &Function,
    ops: OperationCount,
) -> syn::Item {
    let n = int(tmt.dof);
    let name = format_ident!("{}", f.name);
    let doc = format!(" {}", f.doc);
    let ops_doc = format!(
        " Operations: {} add, {} mul, {} neg, {} trig.",
        ops.adds, ops.muls, ops.negs, ops.trig
    );
    let ret = return_type(f.shape);
    let args = match f.inputs {
        Inputs::Q => quote!(q: &SVector<f64, #n>),
        Inputs::QAndQd => quote!(q: &SVector<f64, #n>, qd: &SVector<f64, #n>),
    };
    let mut item: syn::ItemFn = parse(quote! {
        #[doc = #doc]
        #[doc = ""]
        #[doc = #ops_doc]
        pub fn #name(#args) -> #ret {}
    });
    let body = straight_line(&tmt.graph, inputs, consts, &f.outputs);
    let value = build_value(f.shape, body.outputs);
    item.block.stmts = body.lets;
    item.block.stmts.push(section_stmt("The result"));
    item.block.stmts.push(syn::Stmt::Expr(value, None));
    syn::Item::Fn(item)
}

fn info(model: &Model, tmt: &Tmt, counts: &[OperationCount]) -> TokenStream {
    let name = &model.name;
    let floating = model.root == Root::Floating;
    let gravity = float(model.gravity);
    let delay = float(model.control_delay);
    let total = float(model.total_mass());
    let mobile = float(model.mobile_mass());
    let coords = model.coordinate_names();
    let pair = |p: [f64; 2]| {
        let (a, b) = (float(p[0]), float(p[1]));
        quote!([#a, #b])
    };
    let bodies = model.bodies.iter().map(|b| {
        let (bn, m, i, c) = (&b.name, float(b.mass), float(b.inertia), pair(b.com));
        let axis = pair(b.axis);
        let (parent, joint) = match b.attachment {
            Attachment::Root => (quote!(None), quote!(rt::JointKind::Root)),
            Attachment::Revolute {
                parent,
                at,
                coordinate,
            } => {
                let (at, parent, coordinate) = (pair(at), int(parent), int(coordinate));
                (
                    quote!(Some(#parent)),
                    quote!(rt::JointKind::Revolute { coordinate: #coordinate, at: #at }),
                )
            }
            Attachment::Fixed { parent, at, angle } => {
                let (at, angle, parent) = (pair(at), float(angle), int(parent));
                (
                    quote!(Some(#parent)),
                    quote!(rt::JointKind::Fixed { at: #at, angle: #angle }),
                )
            }
        };
        quote!(rt::BodyInfo { name: #bn, mass: #m, inertia: #i, com: #c, parent: #parent, joint: #joint, axis: #axis })
    });
    let base = model.base_dof();
    let joints = model.joints.iter().enumerate().map(|(k, j)| {
        let coordinate = int(base + k);
        let (jn, body) = (&j.name, int(j.body));
        let (lo, hi, sp, tq, kp, kd, arm) = (
            float(j.lower),
            float(j.upper),
            float(j.max_speed),
            float(j.max_torque),
            float(j.kp),
            float(j.kd),
            float(j.armature),
        );
        quote!(rt::JointInfo { name: #jn, coordinate: #coordinate, body: #body, lower: #lo, upper: #hi, max_speed: #sp, max_torque: #tq, kp: #kp, kd: #kd, armature: #arm })
    });
    let points = model.points.iter().map(|p| {
        let (pn, body, at) = (&p.name, int(p.body), pair(p.at));
        let role = match p.role {
            PointRole::Tip => quote!(Tip),
            PointRole::Protected => quote!(Protected),
            PointRole::Marker => quote!(Marker),
        };
        quote!(rt::PointInfo { name: #pn, body: #body, at: #at, role: rt::PointRole::#role })
    });
    let functions = tmt.functions.iter().zip(counts).map(|(f, o)| {
        let (fname, a, m, ng, t) = (&f.name, int(o.adds), int(o.muls), int(o.negs), int(o.trig));
        quote!(rt::FunctionInfo { name: #fname, operations: rt::OperationCount { adds: #a, muls: #m, negs: #ng, trig: #t } })
    });
    quote! {
        /// Static description of the model.
        pub static INFO: rt::ModelInfo = rt::ModelInfo {
            name: #name,
            floating_base: #floating,
            gravity: #gravity,
            control_delay: #delay,
            total_mass: #total,
            mobile_mass: #mobile,
            coordinates: &[#(#coords),*],
            bodies: &[#(#bodies),*],
            joints: &[#(#joints),*],
            points: &[#(#points),*],
            functions: &[#(#functions),*],
        };
    }
}

fn trait_impl(model: &Model, tmt: &Tmt) -> TokenStream {
    let n = int(tmt.dof);
    let v = quote!(SVector<f64, #n>);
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

        impl rt::Model<#n> for Model {
            fn info(&self) -> &'static rt::ModelInfo { &INFO }
            fn mass_matrix(&self, q: &#v) -> SMatrix<f64, #n, #n> { mass_matrix(q) }
            fn d_eom(&self, q: &#v, qd: &#v) -> #v { d_eom(q, qd) }
            fn mass_matrix_and_d_eom(&self, q: &#v, qd: &#v) -> (SMatrix<f64, #n, #n>, #v) { mass_matrix_and_d_eom(q, qd) }
            fn body_poses(&self, q: &#v, out: &mut [Vector3<f64>]) { out.copy_from_slice(&body_poses(q)) }
            fn body_jacobians(&self, q: &#v, out: &mut [SMatrix<f64, 3, #n>]) { out.copy_from_slice(&body_jacobians(q)) }
            fn body_convective(&self, q: &#v, qd: &#v, out: &mut [Vector3<f64>]) { out.copy_from_slice(&body_convective(q, qd)) }
            fn body_angles(&self, q: &#v, out: &mut [f64]) { out.copy_from_slice(&body_angles(q)) }
            fn point_position(&self, point: usize, q: &#v) -> Vector2<f64> { #pos }
            fn point_jacobian(&self, point: usize, q: &#v) -> SMatrix<f64, 2, #n> { #jac }
            fn point_jdot_qd(&self, point: usize, q: &#v, qd: &#v) -> Vector2<f64> { #jdot }
            fn com_position(&self, q: &#v) -> Vector2<f64> { com_position(q) }
            fn com_jacobian(&self, q: &#v) -> SMatrix<f64, 2, #n> { com_jacobian(q) }
            fn com_jdot_qd(&self, q: &#v, qd: &#v) -> Vector2<f64> { com_jdot_qd(q, qd) }
            fn linear_momentum_rows(&self, q: &#v) -> SMatrix<f64, 2, #n> { linear_momentum_rows(q) }
            fn angular_momentum_row(&self, q: &#v) -> SMatrix<f64, 1, #n> { angular_momentum_row(q) }
            fn kinetic_energy(&self, q: &#v, qd: &#v) -> f64 { kinetic_energy(q, qd) }
            fn potential_energy(&self, q: &#v) -> f64 { potential_energy(q) }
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
    let imp = trait_impl(model, tmt);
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
        functions.push(function(tmt, &inputs, &mut consts, f, ops));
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

/// The file section a generated function belongs to.
fn function_group(name: &str) -> String {
    if name.starts_with("body_") {
        "Per-body kinematics: T, its Jacobian and convective terms (paper Eq. 2)".into()
    } else if matches!(name, "mass_matrix" | "d_eom" | "mass_matrix_and_d_eom") {
        "Equations of motion: mass matrix and d_EOM (paper Eq. 1, 2)".into()
    } else if let Some(point) = ["_position", "_jacobian", "_jdot_qd"]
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

/// The first line of every generated file.
pub const HEADER: &str = "// This file is @generated by catland-codegen. Do not edit.";

/// Formats items as a whole file, with the header, and section markers
/// turned into `//` comments.
pub fn format(items: Vec<syn::Item>) -> String {
    let text = prettyplease::unparse(&syn::File {
        shebang: None,
        frontmatter: None,
        attrs: vec![],
        items,
    });
    // A marker may be broken over lines: `__catland_section!(\n "text"\n);`.
    let marker = format!("{SECTION}!(");
    let mut out = String::with_capacity(text.len() + HEADER.len() + 2);
    out.push_str(HEADER);
    out.push_str("\n\n");
    let mut rest = text.as_str();
    while let Some(at) = rest.find(&marker) {
        out.push_str(&rest[..at]);
        let after = &rest[at + marker.len()..];
        let end = after.find(");").expect("a section marker ends with );");
        let literal = after[..end].trim();
        let comment = literal
            .strip_prefix('"')
            .and_then(|l| l.strip_suffix('"'))
            .expect("a section marker holds one string");
        out.push_str("// ");
        out.push_str(&comment.replace("\\\"", "\"").replace("\\\\", "\\"));
        rest = &after[end + 2..];
    }
    out.push_str(rest);
    out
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::Rate;
    use quote::ToTokens;

    /// The emitted text of one expression over variables q0, q1, q2.
    fn emitted(build: impl Fn(&mut Graph, [Id; 3]) -> Id) -> String {
        let mut g = Graph::new(vec![Rate::Zero; 3]);
        let vars = [g.var(0), g.var(1), g.var(2)];
        let root = build(&mut g, vars);
        let names: Vec<Ident> = ["q0", "q1", "q2", "qd0", "qd1", "qd2"]
            .iter()
            .map(|n| format_ident!("{}", n))
            .collect();
        let body = straight_line(&g, &names, &mut Consts::default(), &[root]);
        body.outputs[0].to_token_stream().to_string()
    }

    #[test]
    fn parentheses_follow_the_dag() {
        assert_eq!(
            emitted(|g, [a, b, c]| {
                let s = g.sub(b, c);
                g.sub(a, s)
            }),
            "q0 - (q1 - q2)"
        );
        assert_eq!(
            emitted(|g, [a, b, c]| {
                let s = g.sub(a, b);
                g.sub(s, c)
            }),
            "q0 - q1 - q2"
        );
        assert_eq!(
            emitted(|g, [a, b, c]| {
                let m = g.mul(b, c);
                g.mul(a, m)
            }),
            "q0 * (q1 * q2)"
        );
        assert_eq!(
            emitted(|g, [a, b, c]| {
                let s = g.add(b, c);
                g.mul(a, s)
            }),
            "q0 * (q1 + q2)"
        );
        assert_eq!(
            emitted(|g, [a, b, _]| {
                let m = g.mul(a, b);
                g.neg(m)
            }),
            "- (q0 * q1)"
        );
        assert_eq!(
            emitted(|g, [a, _, _]| {
                let c = g.constant(-1.5);
                g.add(a, c)
            }),
            "q0 + - 1.5"
        );
        assert_eq!(
            emitted(|g, [a, b, c]| {
                let m = g.mul(b, c);
                g.add(a, m)
            }),
            "q0 + q1 * q2"
        );
    }
}
