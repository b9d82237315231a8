//! The equations of motion: M̄ and d_EOM (paper Eq. 1, 2).

use super::kinematics::Poses;
use super::{Function, Inputs, Shape, armature_by_coordinate, const_name, label};
use crate::expr::{Graph, Id, Sym};
use crate::model::Model;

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

/// M̄, returned for `mass_matrix_and_d_eom`.
pub(super) fn mass_matrix(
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
pub(super) fn equations_of_motion(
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
