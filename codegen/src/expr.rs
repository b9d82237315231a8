//! The symbolic engine: a hash-consed expression DAG.
//!
//! Nodes live in an arena and are interned, so building the same expression
//! twice returns the same [`Id`]: `sin(θ + qw)` is one node however many bodies
//! use it. Constants are folded and trivial identities applied as nodes are
//! built. Partial derivatives are cached per (node, variable) and the total
//! time derivative per node. Children always have smaller ids than their
//! parents, so ascending id order is a topological order.

use std::collections::HashMap;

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

/// How a constant was computed from the model's named numbers, so that the
/// emitter can write `CHEST_MASS * GRAVITY` instead of the folded literal.
/// Evaluating it with f64 operations in this order gives the constant's
/// bits exactly (checked when it is recorded).
#[derive(Clone, Debug, PartialEq)]
pub enum Sym {
    /// A named number of the model (`FRONT_SHANK_MASS`) and its value.
    Name(std::sync::Arc<str>, f64),
    Lit(f64),
    Neg(Box<Sym>),
    Add(Box<Sym>, Box<Sym>),
    Sub(Box<Sym>, Box<Sym>),
    Mul(Box<Sym>, Box<Sym>),
    Div(Box<Sym>, Box<Sym>),
}

impl Sym {
    pub fn name(name: &str, value: f64) -> Sym {
        Sym::Name(name.into(), value)
    }

    pub fn product(a: Sym, b: Sym) -> Sym {
        Sym::Mul(Box::new(a), Box::new(b))
    }

    pub fn quotient(a: Sym, b: Sym) -> Sym {
        Sym::Div(Box::new(a), Box::new(b))
    }

    /// −a; −(−x) is x (negation is exact).
    pub fn negated(a: Sym) -> Sym {
        match a {
            Sym::Neg(x) => *x,
            Sym::Lit(c) => Sym::Lit(-c),
            a => Sym::Neg(Box::new(a)),
        }
    }

    /// The value, by the same f64 operations a Rust constant expression does.
    pub fn value(&self) -> f64 {
        match self {
            Sym::Name(_, v) | Sym::Lit(v) => *v,
            Sym::Neg(a) => -a.value(),
            Sym::Add(a, b) => a.value() + b.value(),
            Sym::Sub(a, b) => a.value() - b.value(),
            Sym::Mul(a, b) => a.value() * b.value(),
            Sym::Div(a, b) => a.value() / b.value(),
        }
    }

    /// The names it uses, in order of appearance.
    pub fn names(&self, out: &mut Vec<(std::sync::Arc<str>, f64)>) {
        match self {
            Sym::Name(n, v) => out.push((n.clone(), *v)),
            Sym::Lit(_) => {}
            Sym::Neg(a) => a.names(out),
            Sym::Add(a, b) | Sym::Sub(a, b) | Sym::Mul(a, b) | Sym::Div(a, b) => {
                a.names(out);
                b.names(out);
            }
        }
    }

    /// Number of names (a size bound for readable constant expressions).
    fn weight(&self) -> usize {
        match self {
            Sym::Name(..) => 1,
            Sym::Lit(_) => 0,
            Sym::Neg(a) => a.weight(),
            Sym::Add(a, b) | Sym::Sub(a, b) | Sym::Mul(a, b) | Sym::Div(a, b) => {
                a.weight() + b.weight()
            }
        }
    }
}

/// Constant expressions with more names than this are emitted as literals.
const MAX_SYM_NAMES: usize = 3;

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

    /// A literal constant (not a named number of the model).
    pub fn constant(&mut self, c: f64) -> Id {
        let id = self.constant_raw(c);
        self.describe(id, Sym::Lit(c));
        id
    }

    fn constant_raw(&mut self, c: f64) -> Id {
        assert!(c.is_finite(), "non-finite constant {c} in a model");
        let c = if c == 0.0 { 0.0 } else { c };
        self.intern(Node::Const(c.to_bits()))
    }

    /// A constant computed as `sym` (its value is `sym.value()`), recorded
    /// for the emitter if the node has no description yet.
    pub fn constant_sym(&mut self, sym: Sym) -> Id {
        let id = self.constant_raw(sym.value());
        self.describe(id, sym);
        id
    }

    /// A named number of the model.
    pub fn named(&mut self, name: &str, value: f64) -> Id {
        self.constant_sym(Sym::name(name, value))
    }

    fn describe(&mut self, id: Id, sym: Sym) {
        let value = self.value(id).expect("a constant");
        if value == 0.0 {
            return;
        }
        let sym = if sym.weight() == 0 || sym.weight() > MAX_SYM_NAMES {
            Sym::Lit(value)
        } else {
            assert_eq!(
                sym.value().to_bits(),
                value.to_bits(),
                "constant expression {sym:?} must evaluate to {value}"
            );
            sym
        };
        match self.syms.entry(id) {
            std::collections::hash_map::Entry::Vacant(e) => {
                e.insert(Some(sym));
            }
            std::collections::hash_map::Entry::Occupied(mut e) => {
                if e.get().as_ref() != Some(&sym) {
                    e.insert(None);
                }
            }
        }
    }

    /// The named expression a constant node was computed by, if it is the
    /// only way the node was built (otherwise the emitter writes the literal).
    pub fn sym(&self, id: Id) -> Option<&Sym> {
        match self.syms.get(&id) {
            Some(Some(Sym::Lit(_))) | Some(None) | None => None,
            Some(Some(s)) => Some(s),
        }
    }

    /// A constant node's description for folding: its expression if it has
    /// one, else its literal.
    fn sym_or_lit(&self, id: Id) -> Sym {
        match self.sym(id) {
            Some(s) => s.clone(),
            None => Sym::Lit(self.value(id).expect("a constant")),
        }
    }

    /// Folds `x op y` of two constant nodes, recording how.
    fn fold(&mut self, a: Id, b: Id, value: f64, op: fn(Box<Sym>, Box<Sym>) -> Sym) -> Id {
        let id = self.constant_raw(value);
        let (x, y) = (self.sym_or_lit(a), self.sym_or_lit(b));
        // The exact identities first, so that `A * 1` is described as `A`.
        let sym = match (op(Box::new(Sym::Lit(0.0)), Box::new(Sym::Lit(0.0))), &x, &y) {
            (Sym::Mul(..), Sym::Lit(c), _) if *c == 1.0 => y,
            (Sym::Mul(..), _, Sym::Lit(c)) if *c == 1.0 => x,
            (Sym::Mul(..), Sym::Lit(c), _) if *c == -1.0 => Sym::negated(y),
            (Sym::Mul(..), _, Sym::Lit(c)) if *c == -1.0 => Sym::negated(x),
            (Sym::Add(..) | Sym::Sub(..), _, Sym::Lit(c)) if *c == 0.0 => x,
            (Sym::Add(..), Sym::Lit(c), _) if *c == 0.0 => y,
            (Sym::Sub(..), Sym::Lit(c), _) if *c == 0.0 => Sym::negated(y),
            _ => op(Box::new(x), Box::new(y)),
        };
        self.describe(id, sym);
        id
    }

    /// −x of a constant node, recording how.
    fn fold_neg(&mut self, a: Id) -> Id {
        let id = self.constant_raw(-self.value(a).expect("a constant"));
        let sym = Sym::negated(self.sym_or_lit(a));
        self.describe(id, sym);
        id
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
        let mut seen = vec![false; self.nodes.len()];
        let mut stack: Vec<Id> = roots.to_vec();
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut seen[id.index()], true) {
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
        let mut count = OperationCount::default();
        for id in self.reachable(roots) {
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
