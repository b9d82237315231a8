//! Per-body kinematics: origins, absolute angles and their sines and
//! cosines, then T, T̄ and the convective term (paper Eq. 2).

use super::{Function, Inputs, Shape, const_name, label};
use crate::expr::{Graph, Id, Node};
use crate::model::{Attachment, Model, Root};

/// Per-body kinematics as expressions.
pub(super) struct BodyKinematics {
    pub(super) angle: Vec<Id>,
    pub(super) origin: Vec<[Id; 2]>,
    pub(super) sin: Vec<Id>,
    pub(super) cos: Vec<Id>,
}

/// `r + R(φ) a`, with R the rotation by φ (sin, cos given); `a` is the
/// model's offset `OWNER_FIELD_X`, `OWNER_FIELD_Y`.
pub(super) fn transform(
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

pub(super) fn kinematics(model: &Model, g: &mut Graph) -> BodyKinematics {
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

/// T and its derivatives; row r is body r / 3's [x, y, φ][r % 3].
pub(super) struct Poses {
    /// T(q): [x, y, φ] of each body's centre of mass.
    pub(super) t: Vec<[Id; 3]>,
    /// T̄ = ∂T/∂q, one row of dof entries per row of T.
    pub(super) t_bar: Vec<Vec<Id>>,
    /// Ṫ = T̄ q̇.
    pub(super) t_dot: Vec<Id>,
    /// g = (∂(T̄ q̇)/∂q) q̇.
    pub(super) conv: Vec<Id>,
}

/// T, T̄, the convective term g and the absolute angles, per body.
pub(super) fn body_functions(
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
