//! Named points and the centre of mass: position, Jacobian, convective term.

use super::kinematics::{BodyKinematics, Poses, transform};
use super::{Function, Inputs, Shape, const_name, label};
use crate::expr::{Graph, Id, Sym};
use crate::model::Model;

/// Position, Jacobian and convective term of each named point and of the
/// centre of mass; returns the moving bodies and the COM.
pub(super) fn points_and_com(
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
            outputs: jac.clone(),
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
            outputs: jdot.clone(),
        });
        if name != "com" {
            functions.push(Function {
                name: format!("{name}_kinematics"),
                doc: format!(
                    "(r_p, J_p, J̇_p q̇) of {what} together, sharing their sines and cosines: what a closed contact's row needs."
                ),
                inputs: Inputs::QAndQd,
                shape: Shape::PointKinematics(dof),
                outputs: r.iter().copied().chain(jac).chain(jdot).collect(),
            });
        }
    }
    (mobile, com)
}
