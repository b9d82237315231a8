//! The symbolic engine: a hash-consed expression DAG.
//!
//! Nodes live in an arena and are interned, so building the same expression
//! twice returns the same [`Id`]: `sin(θ + qw)` is one node however many bodies
//! use it. Constants are folded and trivial identities applied as nodes are
//! built. Partial derivatives are cached per (node, variable) and the total
//! time derivative per node. Children always have smaller ids than their
//! parents, so ascending id order is a topological order.

use std::collections::HashMap;

mod arith;
mod derivative;
mod fold;
mod sym;

pub use sym::Sym;

/// A node of the DAG.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Id(u32);

impl Id {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// The bits of an `f64` (never −0.0 or NaN).
    Const(u64),
    /// An input variable, by index.
    Var(u32),
    Add(Id, Id),
    Sub(Id, Id),
    Mul(Id, Id),
    Neg(Id),
    Sin(Id),
    Cos(Id),
}

/// How a variable changes in time, for [`Graph::time_derivative`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rate {
    /// d/dt of this variable is that variable (q → q̇).
    Var(u32),
    /// d/dt is zero (q̇ with q̈ = 0: convective terms).
    Zero,
}

/// The arena, the interning table and the derivative caches.
#[derive(Default)]
pub struct Graph {
    /// How constant nodes were computed from named numbers. Equal values
    /// share one node: if two different computations (or a computation and
    /// a plain literal) meet in one node it is `None`, and the emitter writes
    /// the literal rather than a name that is right for one user only.
    syms: HashMap<Id, Option<Sym>>,
    /// Readable names of nodes (`s_qw`, `v_hip_x`), first one wins, unique.
    labels: HashMap<Id, String>,
    labelled: std::collections::HashSet<String>,
    nodes: Vec<Node>,
    interned: HashMap<Node, Id>,
    /// Variables each node depends on, `words` u64 per node.
    deps: Vec<u64>,
    words: usize,
    partials: HashMap<(Id, u32), Id>,
    rates: Vec<Rate>,
    time_derivatives: HashMap<Id, Id>,
}

impl Graph {
    /// A graph over `vars` input variables; `rates[v]` says how variable v moves.
    pub fn new(rates: Vec<Rate>) -> Self {
        let words = rates.len().div_ceil(64).max(1);
        Graph {
            words,
            rates,
            ..Default::default()
        }
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    pub fn node(&self, id: Id) -> Node {
        self.nodes[id.index()]
    }

    pub fn var_count(&self) -> usize {
        self.rates.len()
    }

    fn intern(&mut self, node: Node) -> Id {
        if let Some(&id) = self.interned.get(&node) {
            return id;
        }
        let id = Id(u32::try_from(self.nodes.len()).expect("expression graph over 2^32 nodes"));
        let words = self.words;
        let start = self.deps.len();
        self.deps.resize(start + words, 0);
        let mark = |child: Id, deps: &mut Vec<u64>| {
            let c = child.index() * words;
            for w in 0..words {
                deps[start + w] |= deps[c + w];
            }
        };
        match node {
            Node::Const(_) => {}
            Node::Var(v) => self.deps[start + v as usize / 64] |= 1 << (v % 64),
            Node::Add(a, b) | Node::Sub(a, b) | Node::Mul(a, b) => {
                mark(a, &mut self.deps);
                mark(b, &mut self.deps);
            }
            Node::Neg(a) | Node::Sin(a) | Node::Cos(a) => mark(a, &mut self.deps),
        }
        self.nodes.push(node);
        self.interned.insert(node, id);
        id
    }

    /// Does `id` depend on variable `v`?
    pub fn depends_on(&self, id: Id, v: u32) -> bool {
        self.deps[id.index() * self.words + v as usize / 64] & (1 << (v % 64)) != 0
    }

    /// Gives `id` a readable name unless it has one or the name is taken.
    /// Inputs and constants are named by the emitter, not here.
    pub fn label(&mut self, id: Id, name: String) {
        if matches!(self.node(id), Node::Const(_) | Node::Var(_))
            || self.labels.contains_key(&id)
            || self.labelled.contains(&name)
        {
            return;
        }
        self.labelled.insert(name.clone());
        self.labels.insert(id, name);
    }

    /// The readable name of a node, if it has one.
    pub fn label_of(&self, id: Id) -> Option<&str> {
        self.labels.get(&id).map(String::as_str)
    }

    pub fn var(&mut self, v: u32) -> Id {
        assert!((v as usize) < self.rates.len(), "variable {v} out of range");
        self.intern(Node::Var(v))
    }

    /// The value of a constant node.
    pub fn value(&self, id: Id) -> Option<f64> {
        match self.node(id) {
            Node::Const(bits) => Some(f64::from_bits(bits)),
            _ => None,
        }
    }

    /// Evaluates `roots` at `vars` by walking the graph (for tests; the
    /// interpreter compiles a tape instead).
    pub fn eval(&self, roots: &[Id], vars: &[f64]) -> Vec<f64> {
        let max = roots.iter().map(|r| r.index()).max().map_or(0, |m| m + 1);
        let mut vals = vec![0.0; max];
        for i in 0..max {
            vals[i] = match self.nodes[i] {
                Node::Const(b) => f64::from_bits(b),
                Node::Var(v) => vars[v as usize],
                Node::Add(a, b) => vals[a.index()] + vals[b.index()],
                Node::Sub(a, b) => vals[a.index()] - vals[b.index()],
                Node::Mul(a, b) => vals[a.index()] * vals[b.index()],
                Node::Neg(a) => -vals[a.index()],
                Node::Sin(a) => vals[a.index()].sin(),
                Node::Cos(a) => vals[a.index()].cos(),
            };
        }
        roots.iter().map(|r| vals[r.index()]).collect()
    }

    /// The nodes reachable from `roots`, in topological (ascending) order.
    pub fn reachable(&self, roots: &[Id]) -> Vec<Id> {
        self.reachable_until(roots, |_| false)
    }

    /// [`Graph::reachable`] not looking past the nodes for which `leaf` is
    /// true (they are included, what they take is not, unless reached
    /// otherwise).
    pub fn reachable_until(&self, roots: &[Id], leaf: impl Fn(Id) -> bool) -> Vec<Id> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack: Vec<Id> = roots.to_vec();
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut seen[id.index()], true) || leaf(id) {
                continue;
            }
            match self.node(id) {
                Node::Add(a, b) | Node::Sub(a, b) | Node::Mul(a, b) => {
                    stack.push(a);
                    stack.push(b);
                }
                Node::Neg(a) | Node::Sin(a) | Node::Cos(a) => stack.push(a),
                Node::Const(_) | Node::Var(_) => {}
            }
        }
        (0..self.nodes.len())
            .filter(|&i| seen[i])
            .map(|i| Id(i as u32))
            .collect()
    }

    /// Operation counts of the straight-line code for `roots`.
    pub fn operation_count(&self, roots: &[Id]) -> OperationCount {
        self.operation_count_until(roots, |_| false)
    }

    /// [`Graph::operation_count`] with the nodes for which `given` is true
    /// read, not computed (they and what only they take count nothing).
    pub fn operation_count_until(
        &self,
        roots: &[Id],
        given: impl Fn(Id) -> bool,
    ) -> OperationCount {
        let mut count = OperationCount::default();
        for id in self.reachable_until(roots, &given) {
            if given(id) {
                continue;
            }
            match self.node(id) {
                Node::Add(..) | Node::Sub(..) => count.adds += 1,
                Node::Mul(..) => count.muls += 1,
                Node::Neg(..) => count.negs += 1,
                Node::Sin(..) | Node::Cos(..) => count.trig += 1,
                Node::Const(_) | Node::Var(_) => {}
            }
        }
        count
    }

    /// The angles of the sines and cosines reachable from `roots`, each
    /// once, in node order.
    pub fn trig_angles(&self, roots: &[Id]) -> Vec<Id> {
        let mut angles: Vec<Id> = self
            .reachable(roots)
            .into_iter()
            .filter_map(|id| match self.node(id) {
                Node::Sin(a) | Node::Cos(a) => Some(a),
                _ => None,
            })
            .collect();
        angles.sort_unstable();
        angles.dedup();
        angles
    }
}

/// Arithmetic in one generated function, after sharing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OperationCount {
    /// Additions and subtractions.
    pub adds: usize,
    pub muls: usize,
    pub negs: usize,
    /// sin and cos calls.
    pub trig: usize,
}

impl OperationCount {
    pub fn total(&self) -> usize {
        self.adds + self.muls + self.negs + self.trig
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn graph() -> Graph {
        Graph::new(vec![Rate::Var(1), Rate::Zero])
    }

    #[test]
    fn interning_shares_equal_expressions() {
        let mut g = graph();
        let x = g.var(0);
        let s1 = g.sin(x);
        let s2 = g.sin(x);
        assert_eq!(s1, s2);
        let two = g.constant(2.0);
        assert_eq!(g.mul(two, x), g.mul(x, two));
        assert_eq!(g.add(s1, x), g.add(x, s1));
    }

    #[test]
    fn constants_fold_and_identities_apply() {
        let mut g = graph();
        let x = g.var(0);
        let (two, three, zero, one) = (
            g.constant(2.0),
            g.constant(3.0),
            g.constant(0.0),
            g.constant(1.0),
        );
        let five = g.add(two, three);
        assert_eq!(g.value(five), Some(5.0));
        assert_eq!(g.mul(x, one), x);
        assert_eq!(g.mul(x, zero), zero);
        assert_eq!(g.add(x, zero), x);
        assert_eq!(g.sub(x, x), zero);
        let nx = g.neg(x);
        assert_eq!(g.neg(nx), x);
        let m = g.mul(two, x);
        let m6 = g.mul(three, m);
        assert_eq!(m6, {
            let six = g.constant(6.0);
            g.mul(six, x)
        });
    }

    #[test]
    fn partial_derivatives_match_calculus() {
        let mut g = graph();
        let x = g.var(0);
        let s = g.sin(x);
        let e = g.mul(x, s); // x sin x
        let d = g.partial(e, 0); // sin x + x cos x
        let v = 0.7;
        let got = g.eval(&[d], &[v, 0.0])[0];
        assert!((got - (v.sin() + v * v.cos())).abs() < 1e-15);
        assert_eq!(g.partial(e, 1), g.constant(0.0));
    }

    #[test]
    fn time_derivative_uses_rates() {
        let mut g = graph();
        let (x, xd) = (g.var(0), g.var(1));
        let c = g.cos(x);
        let dt = g.time_derivative(c); // −sin x · ẋ
        let got = g.eval(&[dt], &[0.3, 2.0])[0];
        assert!((got + 0.3f64.sin() * 2.0).abs() < 1e-15);
        assert_eq!(g.time_derivative(xd), g.constant(0.0));
    }
}
