//! Constants: interning, folding, and the named expression each constant
//! node was computed by (for the emitter).

use super::{Graph, Id, Node, Sym};

/// Constant expressions with more names than this are emitted as literals.
const MAX_SYM_NAMES: usize = 3;

impl Graph {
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
    pub(super) fn fold(
        &mut self,
        a: Id,
        b: Id,
        value: f64,
        op: fn(Box<Sym>, Box<Sym>) -> Sym,
    ) -> Id {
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
    pub(super) fn fold_neg(&mut self, a: Id) -> Id {
        let id = self.constant_raw(-self.value(a).expect("a constant"));
        let sym = Sym::negated(self.sym_or_lit(a));
        self.describe(id, sym);
        id
    }
}
