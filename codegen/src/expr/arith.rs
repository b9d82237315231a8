//! The arithmetic builders: each folds constants and applies the trivial
//! identities before interning the node.

use super::{Graph, Id, Node, Sym};

impl Graph {
    pub fn add(&mut self, a: Id, b: Id) -> Id {
        match (self.value(a), self.value(b)) {
            (Some(x), Some(y)) => return self.fold(a, b, x + y, Sym::Add),
            (Some(0.0), _) => return b,
            (_, Some(0.0)) => return a,
            _ => {}
        }
        if let Node::Neg(nb) = self.node(b) {
            return self.sub(a, nb);
        }
        if let Node::Neg(na) = self.node(a) {
            return self.sub(b, na);
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.intern(Node::Add(a, b))
    }

    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        match (self.value(a), self.value(b)) {
            (Some(x), Some(y)) => return self.fold(a, b, x - y, Sym::Sub),
            (Some(0.0), _) => return self.neg(b),
            (_, Some(0.0)) => return a,
            _ => {}
        }
        if a == b {
            return self.constant(0.0);
        }
        if let Node::Neg(nb) = self.node(b) {
            return self.add(a, nb);
        }
        if let Node::Neg(na) = self.node(a) {
            // −x − b = −(x + b)
            let s = self.add(na, b);
            return self.neg(s);
        }
        self.intern(Node::Sub(a, b))
    }

    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        let (a, b) = if self.value(b).is_some() && self.value(a).is_none() {
            (b, a)
        } else {
            (a, b)
        };
        match (self.value(a), self.value(b)) {
            (Some(x), Some(y)) => return self.fold(a, b, x * y, Sym::Mul),
            (Some(0.0), _) => return self.constant(0.0),
            (Some(1.0), _) => return b,
            (Some(-1.0), _) => return self.neg(b),
            _ => {}
        }
        // Pull negations out so that they meet and cancel.
        if let Node::Neg(na) = self.node(a) {
            let m = self.mul(na, b);
            return self.neg(m);
        }
        if let Node::Neg(nb) = self.node(b) {
            let m = self.mul(a, nb);
            return self.neg(m);
        }
        if let Some(x) = self.value(a) {
            if x < 0.0 {
                let c = self.fold_neg(a);
                let m = self.mul(c, b);
                return self.neg(m);
            }
            // c1 · (c2 · e) = (c1 c2) · e
            if let Node::Mul(ba, bb) = self.node(b)
                && let Some(y) = self.value(ba)
            {
                let c = self.fold(a, ba, x * y, Sym::Mul);
                return self.mul(c, bb);
            }
            return self.intern(Node::Mul(a, b));
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.intern(Node::Mul(a, b))
    }

    pub fn neg(&mut self, a: Id) -> Id {
        if self.value(a).is_some() {
            return self.fold_neg(a);
        }
        match self.node(a) {
            Node::Neg(x) => x,
            Node::Sub(x, y) => self.sub(y, x),
            _ => self.intern(Node::Neg(a)),
        }
    }

    pub fn sin(&mut self, a: Id) -> Id {
        if let Some(x) = self.value(a) {
            return self.constant(x.sin());
        }
        if let Node::Neg(x) = self.node(a) {
            let s = self.sin(x);
            return self.neg(s);
        }
        self.intern(Node::Sin(a))
    }

    pub fn cos(&mut self, a: Id) -> Id {
        if let Some(x) = self.value(a) {
            return self.constant(x.cos());
        }
        if let Node::Neg(x) = self.node(a) {
            return self.cos(x);
        }
        self.intern(Node::Cos(a))
    }

    /// Σ terms (0 for none).
    pub fn sum(&mut self, terms: impl IntoIterator<Item = Id>) -> Id {
        let mut acc = self.constant(0.0);
        for t in terms {
            acc = self.add(acc, t);
        }
        acc
    }

    /// Σ aᵢ bᵢ.
    pub fn dot(&mut self, a: &[Id], b: &[Id]) -> Id {
        let terms: Vec<Id> = a.iter().zip(b).map(|(&x, &y)| self.mul(x, y)).collect();
        self.sum(terms)
    }
}
