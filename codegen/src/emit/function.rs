//! One generated function: signature, doc, body and returned value.

use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};

use super::constants::Consts;
use super::format::section_stmt;
use super::straight_line::{GivenTrig, straight_line};
use super::syntax::{array, call, int, parse};
use crate::expr::{Id, OperationCount};
use crate::tmt::{Function, Inputs, Shape, Tmt};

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
        Shape::PointKinematics(n) => {
            let n = int(n);
            quote!((Vector2<f64>, SMatrix<f64, 2, #n>, Vector2<f64>))
        }
    }
}

fn tuple<const K: usize>(elems: [syn::Expr; K]) -> syn::Expr {
    syn::Expr::Tuple(syn::ExprTuple {
        attrs: vec![],
        paren_token: Default::default(),
        elems: elems.into_iter().collect(),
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
            tuple([matrix_value(n, n, out), matrix_value(n, 1, vector_part)])
        }
        Shape::PointKinematics(n) => {
            let mut position = out;
            let mut jacobian = position.split_off(2);
            let jdot = jacobian.split_off(2 * n);
            tuple([
                matrix_value(2, 1, position),
                matrix_value(2, n, jacobian),
                matrix_value(2, 1, jdot),
            ])
        }
    }
}

/// The function `f`; with `given`, its `_with` twin, which reads the
/// sines and cosines of those angles from `trig` (what [`trig_function`]
/// returns) instead of computing them.
pub(super) fn function(
    tmt: &Tmt,
    inputs: &[Ident],
    consts: &mut Consts,
    f: &Function,
    ops: OperationCount,
    given: Option<&GivenTrig>,
) -> syn::Item {
    let n = int(tmt.dof);
    let (name, doc) = match given {
        None => (format_ident!("{}", f.name), format!(" {}", f.doc)),
        Some(_) => (
            format_ident!("{}_with", f.name),
            format!(
                " `{}` with the sines and cosines read from `trig` (= `trig(q)`), the same bits: {}",
                f.name, f.doc
            ),
        ),
    };
    let ops_doc = format!(
        " Operations: {} add, {} mul, {} neg, {} trig.",
        ops.adds, ops.muls, ops.negs, ops.trig
    );
    let ret = return_type(f.shape);
    let mut args = match f.inputs {
        Inputs::Q => quote!(q: &SVector<f64, #n>),
        Inputs::QAndQd => quote!(q: &SVector<f64, #n>, qd: &SVector<f64, #n>),
    };
    if let Some(given) = given {
        let k = int(given.len());
        args.extend(quote!(, trig: &[(f64, f64); #k]));
    }
    let mut item: syn::ItemFn = parse(quote! {
        #[doc = #doc]
        #[doc = ""]
        #[doc = #ops_doc]
        pub fn #name(#args) -> #ret {}
    });
    let none = GivenTrig::new();
    let body = straight_line(
        &tmt.graph,
        inputs,
        consts,
        &f.outputs,
        given.unwrap_or(&none),
    );
    let value = build_value(f.shape, body.outputs);
    item.block.stmts = body.lets;
    item.block.stmts.push(section_stmt("The result"));
    item.block.stmts.push(syn::Stmt::Expr(value, None));
    syn::Item::Fn(item)
}

/// `trig(q)`: the sine and cosine of each of `angles`, one `sin_cos` each,
/// for the `_with` functions (the angles computed as every function
/// computes them, so each pair has the bits the function's own call gives).
pub(super) fn trig_function(
    tmt: &Tmt,
    inputs: &[Ident],
    consts: &mut Consts,
    angles: &[Id],
) -> syn::Item {
    let n = int(tmt.dof);
    let k = int(angles.len());
    let body = straight_line(&tmt.graph, inputs, consts, angles, &GivenTrig::new());
    let pairs: Vec<syn::Expr> = body
        .outputs
        .into_iter()
        .map(|angle| parse(quote!(sin_cos(#angle))))
        .collect();
    let mut item: syn::ItemFn = parse(quote! {
        /// The sine and cosine of each absolute angle the `_with` functions
        /// take: computed once per state and shared by them.
        pub fn trig(q: &SVector<f64, #n>) -> [(f64, f64); #k] {}
    });
    item.block.stmts = body.lets;
    item.block.stmts.push(section_stmt("The result"));
    item.block.stmts.push(syn::Stmt::Expr(array(pairs), None));
    syn::Item::Fn(item)
}

/// `f` as a call of its `_with` twin on `trig(q)`: for a function whose
/// sines and cosines are exactly those `trig` computes (M̄ with d_EOM),
/// the same operations and bits without a second copy of its body.
pub(super) fn through_trig(tmt: &Tmt, f: &Function, ops: OperationCount) -> syn::Item {
    let n = int(tmt.dof);
    let name = format_ident!("{}", f.name);
    let with = format_ident!("{}_with", f.name);
    let doc = format!(" {}", f.doc);
    let ops_doc = format!(
        " Operations: {} add, {} mul, {} neg, {} trig (`{}_with` on `trig(q)`).",
        ops.adds, ops.muls, ops.negs, ops.trig, f.name
    );
    let ret = return_type(f.shape);
    let (args, call_args) = match f.inputs {
        Inputs::Q => (quote!(q: &SVector<f64, #n>), quote!(q)),
        Inputs::QAndQd => (
            quote!(q: &SVector<f64, #n>, qd: &SVector<f64, #n>),
            quote!(q, qd),
        ),
    };
    parse(quote! {
        #[doc = #doc]
        #[doc = ""]
        #[doc = #ops_doc]
        pub fn #name(#args) -> #ret {
            #with(#call_args, &trig(q))
        }
    })
}
