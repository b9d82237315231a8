//! Partial and total time derivatives, cached per node.

use super::{Graph, Id, Node, Rate};

impl Graph {
    /// ∂e/∂v, cached per (node, variable).
    pub fn partial(&mut self, e: Id, v: u32) -> Id {
        if !self.depends_on(e, v) {
            return self.constant(0.0);
        }
        if let Some(&d) = self.partials.get(&(e, v)) {
            return d;
        }
        let d = match self.node(e) {
            Node::Const(_) => self.constant(0.0),
            Node::Var(w) => self.constant(if w == v { 1.0 } else { 0.0 }),
            Node::Add(a, b) => {
                let (da, db) = (self.partial(a, v), self.partial(b, v));
                self.add(da, db)
            }
            Node::Sub(a, b) => {
                let (da, db) = (self.partial(a, v), self.partial(b, v));
                self.sub(da, db)
            }
            Node::Mul(a, b) => {
                let (da, db) = (self.partial(a, v), self.partial(b, v));
                let (l, r) = (self.mul(da, b), self.mul(a, db));
                self.add(l, r)
            }
            Node::Neg(a) => {
                let da = self.partial(a, v);
                self.neg(da)
            }
            Node::Sin(a) => {
                let (c, da) = (self.cos(a), self.partial(a, v));
                self.mul(c, da)
            }
            Node::Cos(a) => {
                let (s, da) = (self.sin(a), self.partial(a, v));
                let m = self.mul(s, da);
                self.neg(m)
            }
        };
        self.partials.insert((e, v), d);
        d
    }

    /// de/dt = Σ_v ∂e/∂v · rate(v), cached per node. Built directly by the
    /// chain rule, so that shared angular rates stay shared.
    pub fn time_derivative(&mut self, e: Id) -> Id {
        if let Some(&d) = self.time_derivatives.get(&e) {
            return d;
        }
        let d = match self.node(e) {
            Node::Const(_) => self.constant(0.0),
            Node::Var(w) => match self.rates[w as usize] {
                Rate::Var(r) => self.var(r),
                Rate::Zero => self.constant(0.0),
            },
            Node::Add(a, b) => {
                let (da, db) = (self.time_derivative(a), self.time_derivative(b));
                self.add(da, db)
            }
            Node::Sub(a, b) => {
                let (da, db) = (self.time_derivative(a), self.time_derivative(b));
                self.sub(da, db)
            }
            Node::Mul(a, b) => {
                let (da, db) = (self.time_derivative(a), self.time_derivative(b));
                let (l, r) = (self.mul(da, b), self.mul(a, db));
                self.add(l, r)
            }
            Node::Neg(a) => {
                let da = self.time_derivative(a);
                self.neg(da)
            }
            Node::Sin(a) => {
                let (c, da) = (self.cos(a), self.time_derivative(a));
                self.mul(c, da)
            }
            Node::Cos(a) => {
                let (s, da) = (self.sin(a), self.time_derivative(a));
                let m = self.mul(s, da);
                self.neg(m)
            }
        };
        self.time_derivatives.insert(e, d);
        d
    }
}
