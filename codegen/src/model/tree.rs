//! The body tree's order, and cycles of parents.

use super::check::Fail;
use super::{Attachment, Body, ErrorKind};
use crate::span::Step;

/// Parents before children; a body that never reaches the root hangs from a
/// cycle of parents.
pub(super) fn topological_order(bodies: &[Body], root: usize) -> Result<Vec<usize>, Fail> {
    let parent = |b: &Body| match b.attachment {
        Attachment::Root => None,
        Attachment::Revolute { parent, .. } | Attachment::Fixed { parent, .. } => Some(parent),
    };
    let mut order = vec![root];
    let mut placed = vec![false; bodies.len()];
    placed[root] = true;
    let mut changed = true;
    while changed {
        changed = false;
        for (i, b) in bodies.iter().enumerate() {
            if !placed[i] && parent(b).is_some_and(|p| placed[p]) {
                placed[i] = true;
                order.push(i);
                changed = true;
            }
        }
    }
    if let Some(start) = placed.iter().position(|p| !p) {
        // Follow parents from an unplaced body until one repeats: that
        // body is on the cycle itself.
        let mut seen = vec![false; bodies.len()];
        let mut i = start;
        while !seen[i] {
            seen[i] = true;
            i = parent(&bodies[i]).expect("an unplaced body has a parent");
        }
        let path = vec![
            Step::Field("bodies"),
            Step::Index(i),
            Step::Field("joint"),
            Step::Field("parent"),
        ];
        return Err((path, ErrorKind::Cycle(bodies[i].name.clone())));
    }
    Ok(order)
}
