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

use crate::expr::{Graph, Id, Node, OperationCount, Rate, Sym};
use crate::model::{Attachment, Model, Root};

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
}

impl Shape {
    pub fn len(self) -> usize {
        match self {
            Shape::Scalar => 1,
            Shape::Vector(r) | Shape::Scalars(r) => r,
            Shape::Matrix(r, c) | Shape::Vectors(r, c) => r * c,
            Shape::Matrices(k, r, c) => k * r * c,
            Shape::MatrixAndVector(n) => n * n + n,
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

/// Per-body kinematics as expressions.
struct BodyKinematics {
    angle: Vec<Id>,
    origin: Vec<[Id; 2]>,
    sin: Vec<Id>,
    cos: Vec<Id>,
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

/// `r + R(φ) a`, with R the rotation by φ (sin, cos given); `a` is the
/// model's offset `OWNER_FIELD_X`, `OWNER_FIELD_Y`.
fn transform(
    g: &mut Graph,
    origin: [Id; 2],
    s: Id,
    c: Id,
    a: [f64; 2],
    (owner, field): (&str, &str),
) -> [Id; 2] {
    let ax = g.named(&const_name(owner, &format!("{field}_X")), a[0]);
    let ay = g.named(&const_name(owner, &format!("{field}_Y")), a[1]);
    let (cax, say) = (g.mul(c, ax), g.mul(s, ay));
    let (sax, cay) = (g.mul(s, ax), g.mul(c, ay));
    let dx = g.sub(cax, say);
    let dy = g.add(sax, cay);
    [g.add(origin[0], dx), g.add(origin[1], dy)]
}

fn kinematics(model: &Model, g: &mut Graph) -> BodyKinematics {
    let n = model.bodies.len();
    let zero = g.constant(0.0);
    let mut k = BodyKinematics {
        angle: vec![zero; n],
        origin: vec![[zero, zero]; n],
        sin: vec![zero; n],
        cos: vec![zero; n],
    };
    for &b in &model.topological_order {
        let (angle, origin) = match model.bodies[b].attachment {
            Attachment::Root => match model.root {
                Root::Floating => (g.var(2), [g.var(0), g.var(1)]),
                Root::Fixed { x, y, angle } => (
                    g.named("ROOT_ANGLE", angle),
                    [g.named("ROOT_X", x), g.named("ROOT_Y", y)],
                ),
            },
            Attachment::Revolute {
                parent,
                at,
                coordinate,
            } => {
                let qi = g.var(coordinate as u32);
                let name = (model.bodies[b].name.as_str(), "JOINT");
                let o = transform(g, k.origin[parent], k.sin[parent], k.cos[parent], at, name);
                (g.add(k.angle[parent], qi), o)
            }
            Attachment::Fixed { parent, at, angle } => {
                let bn = model.bodies[b].name.as_str();
                let a = g.named(&const_name(bn, "JOINT_ANGLE"), angle);
                let o = transform(
                    g,
                    k.origin[parent],
                    k.sin[parent],
                    k.cos[parent],
                    at,
                    (bn, "JOINT"),
                );
                (g.add(k.angle[parent], a), o)
            }
        };
        k.angle[b] = angle;
        k.origin[b] = origin;
        // The sin and cos of each absolute angle: built once, shared by all users.
        k.sin[b] = g.sin(angle);
        k.cos[b] = g.cos(angle);
        let bn = model.bodies[b].name.as_str();
        // The sin and cos of a coordinate are named after it (`s_theta`),
        // of a sum of angles after the body (`c_waist`).
        let angle_name = match g.node(angle) {
            Node::Var(v) => model.coordinate_names()[v as usize].clone(),
            _ => bn.to_string(),
        };
        label(g, angle, &["phi", bn]);
        label(g, origin[0], &["o", bn, "x"]);
        label(g, origin[1], &["o", bn, "y"]);
        label(g, k.sin[b], &["s", &angle_name]);
        label(g, k.cos[b], &["c", &angle_name]);
    }
    k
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

/// T and its derivatives; row r is body r / 3's [x, y, φ][r % 3].
struct Poses {
    /// T(q): [x, y, φ] of each body's centre of mass.
    t: Vec<[Id; 3]>,
    /// T̄ = ∂T/∂q, one row of dof entries per row of T.
    t_bar: Vec<Vec<Id>>,
    /// Ṫ = T̄ q̇.
    t_dot: Vec<Id>,
    /// g = (∂(T̄ q̇)/∂q) q̇.
    conv: Vec<Id>,
}

/// M = diag(m₁, m₁, I₁, …): the inertia on each row of T.
fn inertia_rows(model: &Model) -> Vec<f64> {
    model
        .bodies
        .iter()
        .flat_map(|b| [b.mass, b.mass, b.inertia])
        .collect()
}

/// The model number on row `r` of M: `BODY_MASS` or `BODY_INERTIA`.
fn inertia_name(model: &Model, r: usize) -> String {
    const FIELD: [&str; 3] = ["MASS", "MASS", "INERTIA"];
    const_name(&model.bodies[r / 3].name, FIELD[r % 3])
}

/// T, T̄, the convective term g and the absolute angles, per body.
fn body_functions(
    model: &Model,
    g: &mut Graph,
    k: &BodyKinematics,
    functions: &mut Vec<Function>,
) -> Poses {
    let dof = model.dof();
    let nb = model.bodies.len();
    // T(q): [x, y, φ] of each body's centre of mass.
    let mut t: Vec<[Id; 3]> = Vec::with_capacity(nb);
    for (b, body) in model.bodies.iter().enumerate() {
        let name = (body.name.as_str(), "COM");
        let c = transform(g, k.origin[b], k.sin[b], k.cos[b], body.com, name);
        label(g, c[0], &["p", &body.name, "x"]);
        label(g, c[1], &["p", &body.name, "y"]);
        t.push([c[0], c[1], k.angle[b]]);
    }
    let t_flat: Vec<Id> = t.iter().flatten().copied().collect();
    functions.push(Function {
        name: "body_poses".into(),
        doc: "T(q): per body, the centre of mass [x, y] and the absolute angle φ (paper Eq. 2)."
            .into(),
        inputs: Inputs::Q,
        shape: Shape::Vectors(nb, 3),
        outputs: t_flat.clone(),
    });

    // T̄ = ∂T/∂q.
    let t_bar: Vec<Vec<Id>> = t_flat
        .iter()
        .map(|&e| (0..dof).map(|j| g.partial(e, j as u32)).collect())
        .collect();
    let coords = model.coordinate_names();
    const AXES: [&str; 3] = ["x", "y", "phi"];
    for (r, row) in t_bar.iter().enumerate() {
        let body = &model.bodies[r / 3].name;
        for (j, &e) in row.iter().enumerate() {
            label(g, e, &["j", body, AXES[r % 3], &coords[j]]);
        }
    }
    functions.push(Function {
        name: "body_jacobians".into(),
        doc: "T̄ = ∂T/∂q: per body, the 3 × dof Jacobian of [x, y, φ] (paper Eq. 2).".into(),
        inputs: Inputs::Q,
        shape: Shape::Matrices(nb, 3, dof),
        outputs: t_bar.iter().flatten().copied().collect(),
    });

    // Velocities Ṫ = T̄ q̇ and the convective term g = (∂(T̄ q̇)/∂q) q̇.
    let t_dot: Vec<Id> = t_flat.iter().map(|&e| g.time_derivative(e)).collect();
    let conv: Vec<Id> = t_dot.iter().map(|&e| g.time_derivative(e)).collect();
    for (r, (&v, &a)) in t_dot.iter().zip(&conv).enumerate() {
        let body = &model.bodies[r / 3].name;
        let (vn, an) = [("v", "a"), ("v", "a"), ("w", "alpha")][r % 3];
        let axis = ["x", "y", ""][r % 3];
        label(g, v, &[vn, body, axis]);
        label(g, a, &[an, body, axis]);
    }
    functions.push(Function {
        name: "body_convective".into(),
        doc:
            "g = (∂(T̄ q̇)/∂q) q̇: per body, the accelerations of [x, y, φ] with q̈ = 0 (paper Eq. 2)."
                .into(),
        inputs: Inputs::QAndQd,
        shape: Shape::Vectors(nb, 3),
        outputs: conv.clone(),
    });
    functions.push(Function {
        name: "body_angles".into(),
        doc: "Absolute angle φ of each body, rad.".into(),
        inputs: Inputs::Q,
        shape: Shape::Scalars(nb),
        outputs: k.angle.clone(),
    });
    Poses {
        t,
        t_bar,
        t_dot,
        conv,
    }
}

/// M̄, returned for `mass_matrix_and_d_eom`.
fn mass_matrix(
    model: &Model,
    g: &mut Graph,
    poses: &Poses,
    functions: &mut Vec<Function>,
) -> Vec<Id> {
    let (dof, nb) = (model.dof(), model.bodies.len());
    let coords = model.coordinate_names();
    let t_bar = &poses.t_bar;
    // M̄ = T̄ᵀ M T̄ + diag(armature) with M = diag(m₁, m₁, I₁, …).
    let inertia = inertia_rows(model);
    let armature = armature_by_coordinate(model);
    // Docs mention the armature only where there is one, so that models
    // without it generate exactly the code they always did.
    let has_armature = armature.iter().any(|&a| a != 0.0);
    let mut m_bar = vec![g.constant(0.0); dof * dof];
    for i in 0..dof {
        for j in i..dof {
            let terms: Vec<Id> = (0..3 * nb)
                .map(|r| {
                    let w = g.named(&inertia_name(model, r), inertia[r]);
                    let p = g.mul(t_bar[r][i], t_bar[r][j]);
                    g.mul(w, p)
                })
                .collect();
            let mut e = g.sum(terms);
            if i == j {
                // Folding drops `+ 0.0`: with no armature, M̄ is T̄ᵀ M T̄ node for node.
                let a = g.named(&const_name(&coords[i], "ARMATURE"), armature[i]);
                e = g.add(e, a);
            }
            label(g, e, &["m", &coords[i], &coords[j]]);
            m_bar[i * dof + j] = e;
            m_bar[j * dof + i] = e;
        }
    }
    functions.push(Function {
        name: "mass_matrix".into(),
        doc: if has_armature {
            "M̄ = T̄ᵀ M T̄ + diag(armature), the dof × dof mass matrix (paper Eq. 2; armature: SPEC.md §5).".into()
        } else {
            "M̄ = T̄ᵀ M T̄, the dof × dof mass matrix (paper Eq. 2).".into()
        },
        inputs: Inputs::Q,
        shape: Shape::Matrix(dof, dof),
        outputs: m_bar.clone(),
    });
    m_bar
}

/// d_EOM, and (M̄, d_EOM) together.
fn equations_of_motion(
    model: &Model,
    g: &mut Graph,
    poses: &Poses,
    m_bar: Vec<Id>,
    functions: &mut Vec<Function>,
) {
    let (dof, nb) = (model.dof(), model.bodies.len());
    let coords = model.coordinate_names();
    let inertia = inertia_rows(model);
    let (t_bar, conv) = (&poses.t_bar, &poses.conv);
    // d_EOM = T̄ᵀ (f − M g), f the gravity forces; M̄ q̈ = d_EOM + Q_nc.
    // The armature adds nothing here: it is a constant inertia on a
    // joint coordinate, with no convective or gravity term (SPEC.md §5).
    let mut force = Vec::with_capacity(3 * nb);
    for (r, &c) in conv.iter().enumerate() {
        let w = g.named(&inertia_name(model, r), inertia[r]);
        let mg = g.mul(w, c);
        let f = if r % 3 == 1 {
            let weight = Sym::product(
                Sym::negated(Sym::name(&inertia_name(model, r), inertia[r])),
                Sym::name("GRAVITY", model.gravity),
            );
            debug_assert_eq!(
                weight.value().to_bits(),
                (-inertia[r] * model.gravity).to_bits()
            );
            g.constant_sym(weight)
        } else {
            g.constant(0.0)
        };
        let f = g.sub(f, mg);
        let body = &model.bodies[r / 3].name;
        label(
            g,
            f,
            &[["f", "f", "tau"][r % 3], body, ["x", "y", ""][r % 3]],
        );
        force.push(f);
    }
    let d_eom: Vec<Id> = (0..dof)
        .map(|j| {
            let col: Vec<Id> = t_bar.iter().map(|row| row[j]).collect();
            let d = g.dot(&col, &force);
            label(g, d, &["d", &coords[j]]);
            d
        })
        .collect();
    functions.push(Function {
        name: "d_eom".into(),
        doc: "d_EOM = T̄ᵀ (f − M g), gravity and convective forces: M̄ q̈ = d_EOM + Q_nc (paper Eq. 1, 2).".into(),
        inputs: Inputs::QAndQd,
        shape: Shape::Vector(dof),
        outputs: d_eom.clone(),
    });
    functions.push(Function {
        name: "mass_matrix_and_d_eom".into(),
        doc: "(M̄, d_EOM) together, sharing their sines, cosines and Jacobians: what a simulation step needs (paper Eq. 1).".into(),
        inputs: Inputs::QAndQd,
        shape: Shape::MatrixAndVector(dof),
        outputs: m_bar.into_iter().chain(d_eom).collect(),
    });
}

/// Position, Jacobian and convective term of each named point and of the
/// centre of mass; returns the moving bodies and the COM.
fn points_and_com(
    model: &Model,
    g: &mut Graph,
    k: &BodyKinematics,
    poses: &Poses,
    functions: &mut Vec<Function>,
) -> (Vec<usize>, [Id; 2]) {
    let (dof, nb) = (model.dof(), model.bodies.len());
    let t = &poses.t;
    // Named points and the centre of mass.
    let mut point_exprs: Vec<(String, String, [Id; 2])> = model
        .points
        .iter()
        .map(|p| {
            let b = p.body;
            let r = transform(g, k.origin[b], k.sin[b], k.cos[b], p.at, (&p.name, "AT"));
            label(g, r[0], &["r", &p.name, "x"]);
            label(g, r[1], &["r", &p.name, "y"]);
            let doc = format!("point `{}` on body `{}`", p.name, model.bodies[b].name);
            (p.name.clone(), doc, r)
        })
        .collect();
    // The COM of the moving bodies (SPEC.md §4); bodies welded to the
    // world are part of the world, as in standard rigid-body libraries.
    let mobile: Vec<usize> = (0..nb).filter(|&b| !model.is_welded_to_world(b)).collect();
    let total = model.mobile_mass();
    let com: [Id; 2] = [0, 1].map(|axis| {
        let terms: Vec<Id> = mobile
            .iter()
            .map(|&b| {
                let body = &model.bodies[b];
                let w = g.constant_sym(Sym::quotient(
                    Sym::name(&const_name(&body.name, "MASS"), body.mass),
                    Sym::name("MOBILE_MASS", total),
                ));
                debug_assert_eq!(g.value(w), Some(body.mass / total));
                g.mul(w, t[b][axis])
            })
            .collect();
        g.sum(terms)
    });
    label(g, com[0], &["com", "x"]);
    label(g, com[1], &["com", "y"]);
    point_exprs.push(("com".into(), "the centre of mass".into(), com));
    for (name, what, r) in &point_exprs {
        functions.push(Function {
            name: format!("{name}_position"),
            doc: format!("Position r_p(q) of {what}, [x, y] in m."),
            inputs: Inputs::Q,
            shape: Shape::Vector(2),
            outputs: r.to_vec(),
        });
        let jac: Vec<Id> = r
            .iter()
            .flat_map(|&e| (0..dof).map(move |j| (e, j)))
            .map(|(e, j)| g.partial(e, j as u32))
            .collect();
        functions.push(Function {
            name: format!("{name}_jacobian"),
            doc: format!("Jacobian J_p = ∂r_p/∂q of {what}, 2 × dof."),
            inputs: Inputs::Q,
            shape: Shape::Matrix(2, dof),
            outputs: jac,
        });
        let jdot: Vec<Id> = r
            .iter()
            .map(|&e| {
                let v = g.time_derivative(e);
                g.time_derivative(v)
            })
            .collect();
        functions.push(Function {
            name: format!("{name}_jdot_qd"),
            doc: format!("Convective term J̇_p q̇ = (∂(J_p q̇)/∂q) q̇ of {what}, m/s²."),
            inputs: Inputs::QAndQd,
            shape: Shape::Vector(2),
            outputs: jdot,
        });
    }
    (mobile, com)
}

/// Momentum rows and the energies.
fn momenta_and_energies(
    model: &Model,
    g: &mut Graph,
    poses: &Poses,
    mobile: &[usize],
    com: [Id; 2],
    functions: &mut Vec<Function>,
) {
    let dof = model.dof();
    let coords = model.coordinate_names();
    let armature = armature_by_coordinate(model);
    let has_armature = armature.iter().any(|&a| a != 0.0);
    let (t, t_dot) = (&poses.t, &poses.t_dot);
    // Momenta as rows of q̇. The armature stays out of them (MuJoCo's
    // `armature` convention: inertia on the joint coordinate only, no
    // rotor body): it adds to M̄'s joint diagonal only, so the
    // floating-base rows of M̄ do not change and the momenta, conserved
    // in flight, are those of the bodies.
    let qd_var = |j: usize| (dof + j) as u32;
    let mut p_lin = [g.constant(0.0), g.constant(0.0)];
    let mut l_ang = g.constant(0.0);
    let mut ke = g.constant(0.0);
    let mut pe = g.constant(0.0);
    for &b in mobile {
        let body = &model.bodies[b];
        let m = g.named(&const_name(&body.name, "MASS"), body.mass);
        let i = g.named(&const_name(&body.name, "INERTIA"), body.inertia);
        let (vx, vy, w) = (t_dot[3 * b], t_dot[3 * b + 1], t_dot[3 * b + 2]);
        let (mvx, mvy) = (g.mul(m, vx), g.mul(m, vy));
        p_lin = [g.add(p_lin[0], mvx), g.add(p_lin[1], mvy)];
        // (c_b − c) × m v_b + I ω
        let rx = g.sub(t[b][0], com[0]);
        let ry = g.sub(t[b][1], com[1]);
        let (a1, a2) = (g.mul(rx, mvy), g.mul(ry, mvx));
        let cross = g.sub(a1, a2);
        let iw = g.mul(i, w);
        let lb = g.add(cross, iw);
        l_ang = g.add(l_ang, lb);
        // ½ (m v² + I ω²)
        let (v2x, v2y) = (g.mul(mvx, vx), g.mul(mvy, vy));
        let iw2 = g.mul(iw, w);
        let e = g.sum([v2x, v2y, iw2]);
        let half = g.constant(0.5);
        let e = g.mul(half, e);
        ke = g.add(ke, e);
        let mgy = g.constant_sym(Sym::product(
            Sym::name(&const_name(&body.name, "MASS"), body.mass),
            Sym::name("GRAVITY", model.gravity),
        ));
        let p = g.mul(mgy, t[b][1]);
        pe = g.add(pe, p);
    }
    // ½ armature q̇_j² per joint (SPEC.md §5), so that KE = ½ q̇ᵀ M̄ q̇
    // exactly. Skipped, not folded, for a zero armature: its q̇_j² node
    // would exist, unused, and renumber every later node.
    for (c, &a) in armature.iter().enumerate() {
        if a != 0.0 {
            let qd = g.var(qd_var(c));
            let qd2 = g.mul(qd, qd);
            let w = g.constant_sym(Sym::product(
                Sym::Lit(0.5),
                Sym::name(&const_name(&coords[c], "ARMATURE"), a),
            ));
            let e = g.mul(w, qd2);
            ke = g.add(ke, e);
        }
    }
    let lin_rows: Vec<Id> = p_lin
        .iter()
        .flat_map(|&e| (0..dof).map(move |j| (e, j)))
        .map(|(e, j)| g.partial(e, qd_var(j)))
        .collect();
    functions.push(Function {
        name: "linear_momentum_rows".into(),
        doc: "Total linear momentum as rows of q̇: p = A q̇, A 2 × dof (kg·m/s per unit q̇).".into(),
        inputs: Inputs::Q,
        shape: Shape::Matrix(2, dof),
        outputs: lin_rows,
    });
    let ang_row: Vec<Id> = (0..dof).map(|j| g.partial(l_ang, qd_var(j))).collect();
    functions.push(Function {
        name: "angular_momentum_row".into(),
        doc: "Angular momentum about the centre of mass as a row of q̇: L = a q̇, a 1 × dof.".into(),
        inputs: Inputs::Q,
        shape: Shape::Matrix(1, dof),
        outputs: ang_row,
    });
    functions.push(Function {
        name: "kinetic_energy".into(),
        doc: if has_armature {
            "Kinetic energy ½ q̇ᵀ M̄ q̇ = Σ ½ (m v² + I ω²) + Σ_joints ½ armature q̇_j², J (SPEC.md §5).".into()
        } else {
            "Kinetic energy ½ q̇ᵀ M̄ q̇ = Σ ½ (m v² + I ω²), J.".into()
        },
        inputs: Inputs::QAndQd,
        shape: Shape::Scalar,
        outputs: vec![ke],
    });
    functions.push(Function {
        name: "potential_energy".into(),
        doc: "Potential energy Σ m g y of the moving bodies (zero at y = 0), J.".into(),
        inputs: Inputs::Q,
        shape: Shape::Scalar,
        outputs: vec![pe],
    });
}
