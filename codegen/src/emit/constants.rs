//! The model's named numbers, declared once per module.

use std::collections::{HashMap, HashSet};
use std::sync::Arc;

use proc_macro2::{Ident, Span};
use quote::quote;

use super::syntax::{Code, Prec, binary, float, literal, parse, path, unary_neg};
use crate::expr::{Graph, Id, Sym};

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
    pub(super) fn ident(&mut self, name: &Arc<str>, value: f64) -> Ident {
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
    pub(super) fn items(&self) -> Vec<syn::Item> {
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
    pub(super) fn code(&mut self, sym: &Sym) -> Code {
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
    pub(super) fn constant(&mut self, graph: &Graph, id: Id, c: f64) -> Code {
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
