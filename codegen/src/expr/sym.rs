//! How a constant was computed from the model's named numbers.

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
    pub(super) fn weight(&self) -> usize {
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
