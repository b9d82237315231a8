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
        Tape {
            instrs,
            outputs: roots.iter().map(|r| slot[r.index()]).collect(),
        }
    }

    fn run(&self, vars: &[f64], regs: &mut Vec<f64>) -> Vec<f64> {
        regs.clear();
        regs.reserve(self.instrs.len());
        for ins in &self.instrs {
            let r = &regs[..];
            let v = match *ins {
                Instr::Const(c) => c,
                Instr::Load(v) => vars[v as usize],
                Instr::Add(a, b) => r[a as usize] + r[b as usize],
                Instr::Sub(a, b) => r[a as usize] - r[b as usize],
                Instr::Mul(a, b) => r[a as usize] * r[b as usize],
                Instr::Neg(a) => -r[a as usize],
                Instr::Sin(a) => r[a as usize].sin(),
                Instr::Cos(a) => r[a as usize].cos(),
            };
            regs.push(v);
        }
        self.outputs.iter().map(|&o| regs[o as usize]).collect()
    }
}

/// A model evaluated without code generation.
pub struct Interpreter {
    pub model: Model,
    tmt: Tmt,
    tapes: Vec<Tape>,
}

impl Interpreter {
    pub fn new(model: Model) -> Interpreter {
        let tmt = Tmt::build(&model);
        let tapes = tmt
            .functions
            .iter()
            .map(|f| Tape::compile(&tmt.graph, &f.outputs))
            .collect();
        Interpreter { model, tmt, tapes }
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
        let mut vars = Vec::with_capacity(2 * n);
        vars.extend_from_slice(q);
        if qd.len() == n {
            vars.extend_from_slice(qd);
        } else {
            vars.resize(2 * n, 0.0);
        }
        let mut regs = Vec::new();
        self.tapes[index].run(&vars, &mut regs)
    }

    /// Evaluates a function by name; panics on an unknown name.
    pub fn evaluate_named(&self, name: &str, q: &[f64], qd: &[f64]) -> Vec<f64> {
        let i = self
            .function_index(name)
            .unwrap_or_else(|| panic!("no generated function `{name}`"));
        self.evaluate(i, q, qd)
    }
}
