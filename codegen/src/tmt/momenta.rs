//! Momenta as rows of q̇, and the kinetic and potential energies.

use super::kinematics::Poses;
use super::{Function, Inputs, Shape, armature_by_coordinate, const_name};
use crate::expr::{Graph, Id, Sym};
use crate::model::Model;

/// Momentum rows and the energies.
pub(super) fn momenta_and_energies(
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
