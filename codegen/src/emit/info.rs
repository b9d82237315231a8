//! The model's static description (`INFO`) and its trait impl.

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::syntax::{float, int};
use crate::expr::OperationCount;
use crate::model::{Attachment, Model, PointRole, Root};
use crate::tmt::Tmt;

pub(super) fn info(model: &Model, tmt: &Tmt, counts: &[OperationCount]) -> TokenStream {
    let name = &model.name;
    let floating = model.root == Root::Floating;
    let gravity = float(model.gravity);
    let delay = float(model.control_delay);
    let total = float(model.total_mass());
    let mobile = float(model.mobile_mass());
    let coords = model.coordinate_names();
    let pair = |p: [f64; 2]| {
        let (a, b) = (float(p[0]), float(p[1]));
        quote!([#a, #b])
    };
    let bodies = model.bodies.iter().map(|b| {
        let (bn, m, i, c) = (&b.name, float(b.mass), float(b.inertia), pair(b.com));
        let axis = pair(b.axis);
        let (parent, joint) = match b.attachment {
            Attachment::Root => (quote!(None), quote!(rt::JointKind::Root)),
            Attachment::Revolute {
                parent,
                at,
                coordinate,
            } => {
                let (at, parent, coordinate) = (pair(at), int(parent), int(coordinate));
                (
                    quote!(Some(#parent)),
                    quote!(rt::JointKind::Revolute { coordinate: #coordinate, at: #at }),
                )
            }
            Attachment::Fixed { parent, at, angle } => {
                let (at, angle, parent) = (pair(at), float(angle), int(parent));
                (
                    quote!(Some(#parent)),
                    quote!(rt::JointKind::Fixed { at: #at, angle: #angle }),
                )
            }
        };
        quote!(rt::BodyInfo { name: #bn, mass: #m, inertia: #i, com: #c, parent: #parent, joint: #joint, axis: #axis })
    });
    let base = model.base_dof();
    let joints = model.joints.iter().enumerate().map(|(k, j)| {
        let coordinate = int(base + k);
        let (jn, body) = (&j.name, int(j.body));
        let (lo, hi, sp, tq, kp, kd, arm) = (
            float(j.lower),
            float(j.upper),
            float(j.max_speed),
            float(j.max_torque),
            float(j.kp),
            float(j.kd),
            float(j.armature),
        );
        quote!(rt::JointInfo { name: #jn, coordinate: #coordinate, body: #body, lower: #lo, upper: #hi, max_speed: #sp, max_torque: #tq, kp: #kp, kd: #kd, armature: #arm })
    });
    let points = model.points.iter().map(|p| {
        let (pn, body, at) = (&p.name, int(p.body), pair(p.at));
        let role = match p.role {
            PointRole::Tip => quote!(Tip),
            PointRole::Protected => quote!(Protected),
            PointRole::Marker => quote!(Marker),
        };
        quote!(rt::PointInfo { name: #pn, body: #body, at: #at, role: rt::PointRole::#role })
    });
    let functions = tmt.functions.iter().zip(counts).map(|(f, o)| {
        let (fname, a, m, ng, t) = (&f.name, int(o.adds), int(o.muls), int(o.negs), int(o.trig));
        quote!(rt::FunctionInfo { name: #fname, operations: rt::OperationCount { adds: #a, muls: #m, negs: #ng, trig: #t } })
    });
    quote! {
        /// Static description of the model.
        pub static INFO: rt::ModelInfo = rt::ModelInfo {
            name: #name,
            floating_base: #floating,
            gravity: #gravity,
            control_delay: #delay,
            total_mass: #total,
            mobile_mass: #mobile,
            coordinates: &[#(#coords),*],
            bodies: &[#(#bodies),*],
            joints: &[#(#joints),*],
            points: &[#(#points),*],
            functions: &[#(#functions),*],
        };
    }
}

/// The runtime's model trait for the generated functions; `angles`: the
/// length of `trig(q)`.
pub(super) fn trait_impl(model: &Model, tmt: &Tmt, angles: usize) -> TokenStream {
    let n = int(tmt.dof);
    let v = quote!(SVector<f64, #n>);
    let dispatch = |suffix: &str, args: TokenStream| {
        let arms = model.points.iter().enumerate().map(|(i, p)| {
            let f = format_ident!("{}_{}", p.name, suffix);
            let i = int(i);
            quote!(#i => #f(#args),)
        });
        let count = model.points.len();
        quote! {
            match point {
                #(#arms)*
                _ => panic!("point index {} out of range (model has {} points)", point, #count),
            }
        }
    };
    let pos = dispatch("position", quote!(q));
    let jac = dispatch("jacobian", quote!(q));
    let jdot = dispatch("jdot_qd", quote!(q, qd));
    let kinematics = dispatch("kinematics", quote!(q, qd));
    let pos_with = dispatch("position_with", quote!(q, trig));
    let kinematics_with = dispatch("kinematics_with", quote!(q, qd, trig));
    let k = int(angles);
    quote! {
        /// The generated model, implementing the runtime's model trait.
        #[derive(Clone, Copy, Debug, Default)]
        pub struct Model;

        impl rt::Model<#n> for Model {
            fn info(&self) -> &'static rt::ModelInfo { &INFO }
            fn mass_matrix(&self, q: &#v) -> SMatrix<f64, #n, #n> { mass_matrix(q) }
            fn d_eom(&self, q: &#v, qd: &#v) -> #v { d_eom(q, qd) }
            fn mass_matrix_and_d_eom(&self, q: &#v, qd: &#v) -> (SMatrix<f64, #n, #n>, #v) { mass_matrix_and_d_eom(q, qd) }
            type Trig = [(f64, f64); #k];
            fn trig(&self, q: &#v) -> Self::Trig { trig(q) }
            fn mass_matrix_and_d_eom_with(&self, trig: &Self::Trig, q: &#v, qd: &#v) -> (SMatrix<f64, #n, #n>, #v) { mass_matrix_and_d_eom_with(q, qd, trig) }
            fn point_position_with(&self, trig: &Self::Trig, point: usize, q: &#v) -> Vector2<f64> { #pos_with }
            fn point_kinematics_with(&self, trig: &Self::Trig, point: usize, q: &#v, qd: &#v) -> (Vector2<f64>, SMatrix<f64, 2, #n>, Vector2<f64>) { #kinematics_with }
            fn body_poses(&self, q: &#v, out: &mut [Vector3<f64>]) { out.copy_from_slice(&body_poses(q)) }
            fn body_jacobians(&self, q: &#v, out: &mut [SMatrix<f64, 3, #n>]) { out.copy_from_slice(&body_jacobians(q)) }
            fn body_convective(&self, q: &#v, qd: &#v, out: &mut [Vector3<f64>]) { out.copy_from_slice(&body_convective(q, qd)) }
            fn body_angles(&self, q: &#v, out: &mut [f64]) { out.copy_from_slice(&body_angles(q)) }
            fn point_position(&self, point: usize, q: &#v) -> Vector2<f64> { #pos }
            fn point_jacobian(&self, point: usize, q: &#v) -> SMatrix<f64, 2, #n> { #jac }
            fn point_jdot_qd(&self, point: usize, q: &#v, qd: &#v) -> Vector2<f64> { #jdot }
            fn point_kinematics(&self, point: usize, q: &#v, qd: &#v) -> (Vector2<f64>, SMatrix<f64, 2, #n>, Vector2<f64>) { #kinematics }
            fn com_position(&self, q: &#v) -> Vector2<f64> { com_position(q) }
            fn com_jacobian(&self, q: &#v) -> SMatrix<f64, 2, #n> { com_jacobian(q) }
            fn com_jdot_qd(&self, q: &#v, qd: &#v) -> Vector2<f64> { com_jdot_qd(q, qd) }
            fn linear_momentum_rows(&self, q: &#v) -> SMatrix<f64, 2, #n> { linear_momentum_rows(q) }
            fn angular_momentum_row(&self, q: &#v) -> SMatrix<f64, 1, #n> { angular_momentum_row(q) }
            fn kinetic_energy(&self, q: &#v, qd: &#v) -> f64 { kinetic_energy(q, qd) }
            fn potential_energy(&self, q: &#v) -> f64 { potential_energy(q) }
        }
    }
}
