//! The interpreter: the same DAG evaluated at run time from a model file,
//! with no rebuild. It cross-checks the generated code and is the speed
//! baseline that code must beat.
//!
//! Each function is compiled once to a tape of three-address instructions
//! over the nodes it reaches; evaluation is one pass over the tape.

use std::path::Path;

use crate::expr::{Graph, Id, Node};
use crate::model::{Model, ModelError};
use crate::tmt::{Function, Shape, Tmt};

#[derive(Clone, Copy, Debug)]
enum Instr {
    Const(f64),
    Load(u32),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Neg(u32),
    Sin(u32),
    Cos(u32),
}

struct Tape {
    instrs: Vec<Instr>,
    outputs: Vec<u32>,
}

/// The sine and cosine an [`Interpreter`] evaluates with: f64's own by
/// default; the functions the generated code calls
/// ([`Config::trig_path`](crate::Config::trig_path)) make the two agree to
/// the bit ([`Interpreter::with_trig`]).
#[derive(Clone, Copy, Debug)]
pub struct Trig {
    pub sin: fn(f64) -> f64,
    pub cos: fn(f64) -> f64,
}

impl Default for Trig {
    fn default() -> Self {
        Trig {
            sin: f64::sin,
            cos: f64::cos,
        }
    }
}

impl Tape {
    fn compile(graph: &Graph, roots: &[Id]) -> Tape {
        let order = graph.reachable(roots);
        let mut slot = vec![u32::MAX; graph.len()];
        let mut instrs = Vec::with_capacity(order.len());
        for (i, &id) in order.iter().enumerate() {
            slot[id.index()] = i as u32;
            let s = |x: Id| slot[x.index()];
            instrs.push(match graph.node(id) {
                Node::Const(b) => Instr::Const(f64::from_bits(b)),
                Node::Var(v) => Instr::Load(v),
                Node::Add(a, b) => Instr::Add(s(a), s(b)),
                Node::Sub(a, b) => Instr::Sub(s(a), s(b)),
                Node::Mul(a, b) => Instr::Mul(s(a), s(b)),
                Node::Neg(a) => Instr::Neg(s(a)),
                Node::Sin(a) => Instr::Sin(s(a)),
                Node::Cos(a) => Instr::Cos(s(a)),
            });
        }
        // Registers 0..2·dof hold the variables; instruction k writes 2·dof + k.
        let base = graph.var_count() as u32;
        for ins in &mut instrs {
            match ins {
                Instr::Add(a, b) | Instr::Sub(a, b) | Instr::Mul(a, b) => {
                    *a += base;
                    *b += base;
                }
                Instr::Neg(a) | Instr::Sin(a) | Instr::Cos(a) => *a += base,
                Instr::Const(_) | Instr::Load(_) => {}
            }
        }
        Tape {
            instrs,
            outputs: roots.iter().map(|r| slot[r.index()]).collect(),
        }
    }

    /// Runs the tape; `regs` holds the 2·dof variables on entry.
    fn run(&self, trig: Trig, regs: &mut Vec<f64>, out: &mut Vec<f64>) {
        let vars = regs.len();
        regs.reserve(self.instrs.len());
        for ins in &self.instrs {
            let r = &regs[..];
            let v = match *ins {
                Instr::Const(c) => c,
                Instr::Load(v) => r[v as usize],
                Instr::Add(a, b) => r[a as usize] + r[b as usize],
                Instr::Sub(a, b) => r[a as usize] - r[b as usize],
                Instr::Mul(a, b) => r[a as usize] * r[b as usize],
                Instr::Neg(a) => -r[a as usize],
                Instr::Sin(a) => (trig.sin)(r[a as usize]),
                Instr::Cos(a) => (trig.cos)(r[a as usize]),
            };
            regs.push(v);
        }
        out.clear();
        out.extend(self.outputs.iter().map(|&o| regs[vars + o as usize]));
    }
}

/// A model evaluated without code generation.
pub struct Interpreter {
    pub model: Model,
    tmt: Tmt,
    tapes: Vec<Tape>,
    trig: Trig,
}

impl Interpreter {
    pub fn new(model: Model) -> Interpreter {
        let tmt = Tmt::build(&model);
        let tapes = tmt
            .functions
            .iter()
            .map(|f| Tape::compile(&tmt.graph, &f.outputs))
            .collect();
        Interpreter {
            model,
            tmt,
            tapes,
            trig: Trig::default(),
        }
    }

    /// The same interpreter evaluating its sines and cosines with `trig`.
    pub fn with_trig(self, trig: Trig) -> Interpreter {
        Interpreter { trig, ..self }
    }

    /// Loads and validates a model file, then builds its expressions.
    pub fn from_file(path: &Path) -> Result<Interpreter, ModelError> {
        Ok(Interpreter::new(Model::load(path)?))
    }

    pub fn dof(&self) -> usize {
        self.tmt.dof
    }

    pub fn functions(&self) -> &[Function] {
        &self.tmt.functions
    }

    pub fn function_index(&self, name: &str) -> Option<usize> {
        self.tmt.functions.iter().position(|f| f.name == name)
    }

    pub fn shape(&self, index: usize) -> Shape {
        self.tmt.functions[index].shape
    }

    /// Evaluates function `index` at (q, q̇); `qd` is ignored by functions of q
    /// alone. Entries are row-major, as [`Function::outputs`].
    pub fn evaluate(&self, index: usize, q: &[f64], qd: &[f64]) -> Vec<f64> {
        let n = self.dof();
        assert_eq!(q.len(), n, "q has {} entries, expected {n}", q.len());
        let mut regs = Vec::new();
        let mut out = Vec::new();
        self.evaluate_into(index, q, qd, &mut regs, &mut out);
        out
    }

    /// As [`Interpreter::evaluate`], reusing `regs` (scratch) and writing the
    /// entries to `out`: no allocation once the buffers have grown.
    ///
    /// Panics if `q` does not have `dof` entries, or `qd` has neither `dof`
    /// nor (for a function of q alone) zero entries.
    pub fn evaluate_into(
        &self,
        index: usize,
        q: &[f64],
        qd: &[f64],
        regs: &mut Vec<f64>,
        out: &mut Vec<f64>,
    ) {
        let n = self.dof();
        assert_eq!(q.len(), n, "q has {} entries, expected {n}", q.len());
        let needs_qd = self.tmt.functions[index].inputs == crate::tmt::Inputs::QAndQd;
        assert!(
            qd.len() == n || (qd.is_empty() && !needs_qd),
            "qd has {} entries, expected {n}",
            qd.len()
        );
        let tape = &self.tapes[index];
        regs.clear();
        regs.extend_from_slice(q);
        regs.extend_from_slice(qd);
        regs.resize(2 * n, 0.0);
        tape.run(self.trig, regs, out);
    }

    /// Evaluates a function by name; panics on an unknown name.
    pub fn evaluate_named(&self, name: &str, q: &[f64], qd: &[f64]) -> Vec<f64> {
        let i = self
            .function_index(name)
            .unwrap_or_else(|| panic!("no generated function `{name}`"));
        self.evaluate(i, q, qd)
    }
}
