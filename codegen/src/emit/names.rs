//! Names in the emitted code: of nodes, and of the inputs.

use proc_macro2::{Ident, Span};
use quote::format_ident;

use crate::expr::{Graph, Id};

pub(super) fn node_name(graph: &Graph, id: Id) -> Ident {
    match graph.label_of(id) {
        Some(label) => Ident::new(label, Span::call_site()),
        None => format_ident!("v{}", id.index()),
    }
}

/// Names of the inputs: `q_NAME` for q[i], then `qd_NAME` for q̇[i].
pub(super) fn input_names(coordinates: &[String]) -> Vec<Ident> {
    let q = coordinates
        .iter()
        .map(|c| format_ident!("q_{}", c.to_lowercase()));
    let qd = coordinates
        .iter()
        .map(|c| format_ident!("qd_{}", c.to_lowercase()));
    q.chain(qd).collect()
}
