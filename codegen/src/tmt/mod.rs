//! The TMT quantities of a model as expressions (paper §2.2, Eq. 2; SPEC.md §4).
//!
//! Variables: `q[i]` is variable `i`, `q̇[i]` is variable `dof + i`. Every
//! quantity is a [`Function`] of `q` (and `q̇`), evaluated by the emitter
//! ([`crate::emit`]) and by the interpreter ([`crate::interp`]) alike.
//!
//! Rotor inertia (`armature`, SPEC.md §5, MuJoCo's convention): each
//! revolute joint's armature is added to M̄'s diagonal entry of its
//! coordinate, M̄ = T̄ᵀ M T̄ + diag(armature), in every function that holds
//! M̄ (`mass_matrix`, `mass_matrix_and_d_eom`), and ½ armature q̇_j² to the
//! kinetic energy, so that KE = ½ q̇ᵀ M̄ q̇. d_EOM does not change (a constant
//! inertia on a coordinate has no convective term), nor do the momentum
//! rows. With every armature 0 the graph, and so the emitted code, is the
//! same node for node as without the feature.

mod eom;
mod kinematics;
mod momenta;
mod points;

use eom::{equations_of_motion, mass_matrix};
use kinematics::{body_functions, kinematics};
use momenta::momenta_and_energies;
use points::points_and_com;

use crate::expr::{Graph, Id, OperationCount, Rate};
use crate::model::Model;

/// Which inputs a function takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Inputs {
    Q,
    QAndQd,
}

/// The shape of one returned value; entries are stored row-major.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    Scalar,
    /// A column vector of this length.
    Vector(usize),
    /// Rows × columns.
    Matrix(usize, usize),
    /// `[f64; k]`, one per body.
    Scalars(usize),
    /// `[SVector<f64, r>; k]`.
    Vectors(usize, usize),
    /// `[SMatrix<f64, r, c>; k]`.
    Matrices(usize, usize, usize),
    /// `(SMatrix<f64, n, n>, SVector<f64, n>)`: n² entries, then n.
    MatrixAndVector(usize),
    /// `(Vector2<f64>, SMatrix<f64, 2, n>, Vector2<f64>)`: a point's
    /// position, Jacobian and J̇ q̇, 2 + 2n + 2 entries.
    PointKinematics(usize),
}

impl Shape {
    pub fn len(self) -> usize {
        match self {
            Shape::Scalar => 1,
            Shape::Vector(r) | Shape::Scalars(r) => r,
            Shape::Matrix(r, c) | Shape::Vectors(r, c) => r * c,
            Shape::Matrices(k, r, c) => k * r * c,
            Shape::MatrixAndVector(n) => n * n + n,
            Shape::PointKinematics(n) => 2 * n + 4,
        }
    }

    pub fn is_empty(self) -> bool {
        self.len() == 0
    }
}

/// One generated function: a name, its inputs, and the expressions it returns.
#[derive(Clone, Debug)]
pub struct Function {
    pub name: String,
    /// Doc comment, citing the paper where it applies.
    pub doc: String,
    pub inputs: Inputs,
    pub shape: Shape,
    /// `shape.len()` expressions, row-major (body-major for per-body lists).
    pub outputs: Vec<Id>,
}

/// All quantities of a model.
pub struct Tmt {
    pub graph: Graph,
    pub dof: usize,
    pub bodies: usize,
    pub functions: Vec<Function>,
}

impl Tmt {
    pub fn function(&self, name: &str) -> Option<&Function> {
        self.functions.iter().find(|f| f.name == name)
    }

    pub fn operation_count(&self, f: &Function) -> OperationCount {
        self.graph.operation_count(&f.outputs)
    }
}

/// The name of a model number in the generated code: `FRONT_SHANK_MASS`.
fn const_name(owner: &str, field: &str) -> String {
    format!("{}_{}", owner.to_uppercase(), field)
}

/// A readable node name: lower case, the non-empty parts `_`-joined (`v_hip_x`).
fn label(g: &mut Graph, id: Id, parts: &[&str]) {
    let parts: Vec<&str> = parts.iter().copied().filter(|p| !p.is_empty()).collect();
    g.label(id, parts.join("_").to_lowercase());
}

/// The armature (rotor inertia reflected to the joint, kg·m², SPEC.md §5)
/// on each coordinate: the joint's value on a joint coordinate, 0 on the
/// floating base.
pub fn armature_by_coordinate(model: &Model) -> Vec<f64> {
    let mut a = vec![0.0; model.dof()];
    for (k, j) in model.joints.iter().enumerate() {
        a[model.base_dof() + k] = j.armature;
    }
    a
}

impl Tmt {
    /// Builds every quantity of `model`, stage by stage (the order of the
    /// stages is the order of the graph's nodes, and so of the emitted code).
    pub fn build(model: &Model) -> Tmt {
        let dof = model.dof();
        let rates = (0..dof)
            .map(|i| Rate::Var((dof + i) as u32))
            .chain((0..dof).map(|_| Rate::Zero))
            .collect();
        let mut g = Graph::new(rates);
        let k = kinematics(model, &mut g);
        let nb = model.bodies.len();
        let mut functions = Vec::new();
        let poses = body_functions(model, &mut g, &k, &mut functions);
        let m_bar = mass_matrix(model, &mut g, &poses, &mut functions);
        equations_of_motion(model, &mut g, &poses, m_bar, &mut functions);
        let (mobile, com) = points_and_com(model, &mut g, &k, &poses, &mut functions);
        momenta_and_energies(model, &mut g, &poses, &mobile, com, &mut functions);
        Tmt {
            graph: g,
            dof,
            bodies: nb,
            functions,
        }
    }
}
