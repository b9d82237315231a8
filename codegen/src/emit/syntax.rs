//! Building blocks of the syn trees the bodies are made of: expressions
//! with their precedence, literals, `let` statements.

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;

/// Precedence of an inlined expression, loosest first.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum Prec {
    Sum,
    Product,
    Unary,
    Atom,
}

/// An expression of the function body with its precedence. Bodies are built
/// as syn trees directly (no token round trip), which keeps generation of
/// large models fast.
pub(super) struct Code {
    pub(super) expr: syn::Expr,
    pub(super) prec: Prec,
}

impl Code {
    pub(super) fn atom(expr: syn::Expr) -> Code {
        Code {
            expr,
            prec: Prec::Atom,
        }
    }

    /// The expression, parenthesized if it binds looser than `min`.
    pub(super) fn at_least(self, min: Prec) -> syn::Expr {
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

pub(super) fn path(name: Ident) -> syn::Expr {
    syn::Expr::Path(syn::ExprPath {
        attrs: vec![],
        qself: None,
        path: name.into(),
    })
}

pub(super) fn literal(c: f64) -> Code {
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

pub(super) fn unary_neg(x: Code) -> Code {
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
pub(super) fn binary(l: Code, op: syn::BinOp, r: Code, prec: Prec) -> Code {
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

/// `name(arg)`: a call of a function in scope, as an atom.
pub(super) fn call_named(name: &str, arg: Code) -> Code {
    Code::atom(call(path(Ident::new(name, Span::call_site())), arg.expr))
}

pub(super) fn pat(name: Ident) -> syn::Pat {
    syn::Pat::Ident(syn::PatIdent {
        attrs: vec![],
        by_ref: None,
        mutability: None,
        ident: name,
        subpat: None,
    })
}

pub(super) fn let_stmt(pattern: syn::Pat, value: syn::Expr) -> syn::Stmt {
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

/// An unsuffixed integer literal (`8`, not `8usize`).
pub(super) fn int(n: usize) -> Literal {
    Literal::usize_unsuffixed(n)
}

/// Parses a small generated fragment (signatures, constructors).
pub(super) fn parse<T: syn::parse::Parse>(tokens: TokenStream) -> T {
    syn::parse2(tokens).expect("generated fragment must parse")
}

pub(super) fn array(items: Vec<syn::Expr>) -> syn::Expr {
    syn::Expr::Array(syn::ExprArray {
        attrs: vec![],
        bracket_token: Default::default(),
        elems: items.into_iter().collect(),
    })
}

/// `func(arg)`.
pub(super) fn call(func: syn::Expr, arg: syn::Expr) -> syn::Expr {
    syn::Expr::Call(syn::ExprCall {
        attrs: vec![],
        func: Box::new(func),
        paren_token: Default::default(),
        args: [arg].into_iter().collect(),
    })
}
