//! Straight-line code for a set of roots: shared nodes bound once, the rest
//! inlined, sin/cos of an angle computed together and first.

use std::collections::HashMap;

use proc_macro2::{Ident, Span};

use super::constants::Consts;
use super::format::section_stmt;
use super::names::node_name;
use super::syntax::{Code, Prec, binary, call_named, int, let_stmt, parse, pat, path, unary_neg};
use crate::expr::{Graph, Id, Node};

/// Angles whose sine and cosine a function reads from its `trig` argument
/// (`trig[i] = (sin, cos)`) instead of computing them: angle node → i.
pub(super) type GivenTrig = HashMap<Id, usize>;

/// Whether a node is a sine or cosine of a `given` angle (read, not
/// computed).
pub(super) fn is_given<'a>(graph: &'a Graph, given: &'a GivenTrig) -> impl Fn(Id) -> bool + 'a {
    move |id| matches!(graph.node(id), Node::Sin(a) | Node::Cos(a) if given.contains_key(&a))
}

/// The body of one function: `let` bindings and the output expressions.
pub(super) struct Body {
    pub(super) lets: Vec<syn::Stmt>,
    pub(super) outputs: Vec<syn::Expr>,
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
fn trig_first(graph: &Graph, order: Vec<Id>, given: impl Fn(Id) -> bool) -> (Vec<Id>, usize) {
    let trig: Vec<Id> = order
        .iter()
        .copied()
        .filter(|&id| matches!(graph.node(id), Node::Sin(_) | Node::Cos(_)))
        .collect();
    let first: std::collections::HashSet<Id> =
        graph.reachable_until(&trig, given).into_iter().collect();
    let (mut head, tail): (Vec<Id>, Vec<Id>) = order.into_iter().partition(|id| first.contains(id));
    let n = head.len();
    head.extend(tail);
    (head, n)
}

/// Straight-line code for `roots`: one `let` per node used twice (and per
/// sin/cos), single-use nodes inlined into their user.
/// `inputs` names q[i] and q̇[i] (2 × dof names); the sines and cosines of
/// the `given` angles are read from `trig` (their angles not computed).
pub(super) fn straight_line(
    graph: &Graph,
    inputs: &[Ident],
    consts: &mut Consts,
    roots: &[Id],
    given: &GivenTrig,
) -> Body {
    let reachable = graph.reachable_until(roots, is_given(graph, given));
    let uses = use_counts(graph, &reachable, roots);
    let pairs = sin_cos_pairs(graph, &reachable);
    let (order, head) = trig_first(graph, reachable, is_given(graph, given));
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
                if let Some(&i) = given.get(&a) {
                    let i = int(i);
                    let is_sin = matches!(graph.node(id), Node::Sin(_));
                    match pairs.get(&a) {
                        // One `let (s, c) = trig[i];` for the pair.
                        Some(&(s, c)) if id == s.min(c) => {
                            let (sn, cn) = (node_name(graph, s), node_name(graph, c));
                            let names = pair_pattern(&sn, &cn);
                            lets.push(let_stmt(names, parse(quote::quote!(trig[#i]))));
                            bound.insert(s, sn);
                            bound.insert(c, cn);
                        }
                        Some(_) => {}
                        None => {
                            let name = node_name(graph, id);
                            let value = if is_sin {
                                quote::quote!(trig[#i].0)
                            } else {
                                quote::quote!(trig[#i].1)
                            };
                            lets.push(let_stmt(pat(name.clone()), parse(value)));
                            bound.insert(id, name);
                        }
                    }
                    continue;
                }
                if let Some(&(s, c)) = pairs.get(&a) {
                    // The first of the pair emits one sin_cos() for both.
                    if id == s.min(c) {
                        let x = call_named("sin_cos", take(&mut pending, &bound, a));
                        let (sn, cn) = (node_name(graph, s), node_name(graph, c));
                        let names = pair_pattern(&sn, &cn);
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
                let code = call_named(name, take(&mut pending, &bound, a));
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
    let lets = with_sections(lets, let_sections);
    let outputs: Vec<syn::Expr> = roots
        .iter()
        .map(|&r| take(&mut pending, &bound, r).expr)
        .collect();
    inputs_used.sort_unstable();
    let mut prelude = input_lets(inputs, &inputs_used);
    prelude.extend(lets);
    Body {
        lets: prelude,
        outputs,
    }
}

/// The pattern `(s, c)` a sine and cosine are bound to.
fn pair_pattern(s: &Ident, c: &Ident) -> syn::Pat {
    syn::Pat::Tuple(syn::PatTuple {
        attrs: vec![],
        paren_token: Default::default(),
        elems: [pat(s.clone()), pat(c.clone())].into_iter().collect(),
    })
}

/// `lets` with a comment before the first let of each section; `sections`
/// gives each let's section.
fn with_sections(lets: Vec<syn::Stmt>, sections: Vec<&str>) -> Vec<syn::Stmt> {
    let mut commented = Vec::with_capacity(lets.len() + 2);
    let mut previous = None;
    for (stmt, text) in lets.into_iter().zip(sections) {
        if previous != Some(text) {
            commented.push(section_stmt(text));
            previous = Some(text);
        }
        commented.push(stmt);
    }
    commented
}

/// `let q_NAME = q[i];` (or `qd[i]`) for each input used, in variable
/// order, after a section comment. `inputs` names q[i] and q̇[i].
fn input_lets(inputs: &[Ident], inputs_used: &[u32]) -> Vec<syn::Stmt> {
    let dof = inputs.len() / 2;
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
    prelude
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::Rate;
    use quote::{ToTokens, format_ident};

    /// The emitted text of one expression over variables q0, q1, q2.
    fn emitted(build: impl Fn(&mut Graph, [Id; 3]) -> Id) -> String {
        let mut g = Graph::new(vec![Rate::Zero; 3]);
        let vars = [g.var(0), g.var(1), g.var(2)];
        let root = build(&mut g, vars);
        let names: Vec<Ident> = ["q0", "q1", "q2", "qd0", "qd1", "qd2"]
            .iter()
            .map(|n| format_ident!("{}", n))
            .collect();
        let body = straight_line(
            &g,
            &names,
            &mut Consts::default(),
            &[root],
            &GivenTrig::new(),
        );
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
