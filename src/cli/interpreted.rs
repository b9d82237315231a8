//! The codegen interpreter behind the runtime's size-erased model interface,
//! so `land dynamics --file … --interpreted` and the cross-check tests use
//! the same report code as the generated models.

use catland_codegen::model::{Attachment, PointRole, Root};
use catland_codegen::{Interpreter, Trig};
use catland_runtime::model::{BodyInfo, JointInfo, JointKind, PointInfo, PointRole as Role};
use catland_runtime::{DynModel, ModelInfo};
use nalgebra::{DMatrix, DVector, Vector2, Vector3};

/// The sines and cosines the generated code calls (`build.rs`'s
/// `trig_path`), for an interpreter.
pub const RUNTIME_TRIG: Trig = Trig {
    sin: catland_runtime::numerics::trig::sin,
    cos: catland_runtime::numerics::trig::cos,
};

/// A model file evaluated at run time, without a rebuild.
pub struct InterpretedModel {
    interpreter: Interpreter,
    info: &'static ModelInfo,
}

impl InterpretedModel {
    /// Builds the model's [`ModelInfo`] as well. Its names must be
    /// `'static` like a generated model's, so this leaks a few hundred bytes
    /// per model: meant for tools that load a handful of models, not for a
    /// loop. `functions` (operation counts) is left empty: `land check` has
    /// them. It evaluates sines and cosines as the generated code does
    /// ([`RUNTIME_TRIG`]), so that the two agree to the bit.
    pub fn new(interpreter: Interpreter) -> Self {
        let info = Box::leak(Box::new(model_info(&interpreter.model)));
        InterpretedModel {
            interpreter: interpreter.with_trig(RUNTIME_TRIG),
            info,
        }
    }

    pub fn interpreter(&self) -> &Interpreter {
        &self.interpreter
    }

    fn eval(&self, name: &str, q: &[f64], qd: &[f64]) -> Vec<f64> {
        self.interpreter.evaluate_named(name, q, qd)
    }

    fn point_name(&self, point: usize) -> &str {
        &self.interpreter.model.points[point].name
    }

    fn matrix(&self, name: &str, rows: usize, q: &[f64]) -> DMatrix<f64> {
        let v = self.eval(name, q, &[]);
        DMatrix::from_row_slice(rows, v.len() / rows, &v)
    }

    fn vector2(&self, name: &str, q: &[f64], qd: &[f64]) -> Vector2<f64> {
        let v = self.eval(name, q, qd);
        Vector2::new(v[0], v[1])
    }
}

fn leak(s: &str) -> &'static str {
    Box::leak(s.to_string().into_boxed_str())
}

/// The same description the generator writes into a model's `INFO`.
pub fn model_info(model: &catland_codegen::Model) -> ModelInfo {
    let coordinates: Vec<&'static str> = model.coordinate_names().iter().map(|c| leak(c)).collect();
    let bodies: Vec<BodyInfo> = model
        .bodies
        .iter()
        .map(|b| {
            let (parent, joint) = match b.attachment {
                Attachment::Root => (None, JointKind::Root),
                Attachment::Revolute {
                    parent,
                    at,
                    coordinate,
                } => (Some(parent), JointKind::Revolute { coordinate, at }),
                Attachment::Fixed { parent, at, angle } => {
                    (Some(parent), JointKind::Fixed { at, angle })
                }
            };
            BodyInfo {
                name: leak(&b.name),
                mass: b.mass,
                inertia: b.inertia,
                com: b.com,
                parent,
                joint,
                axis: b.axis,
            }
        })
        .collect();
    let joints: Vec<JointInfo> = model
        .joints
        .iter()
        .enumerate()
        .map(|(k, j)| JointInfo {
            name: leak(&j.name),
            coordinate: model.base_dof() + k,
            body: j.body,
            lower: j.lower,
            upper: j.upper,
            max_speed: j.max_speed,
            max_torque: j.max_torque,
            kp: j.kp,
            kd: j.kd,
            armature: j.armature,
        })
        .collect();
    let points: Vec<PointInfo> = model
        .points
        .iter()
        .map(|p| PointInfo {
            name: leak(&p.name),
            body: p.body,
            at: p.at,
            role: match p.role {
                PointRole::Tip => Role::Tip,
                PointRole::Protected => Role::Protected,
                PointRole::Marker => Role::Marker,
            },
        })
        .collect();
    ModelInfo {
        name: leak(&model.name),
        floating_base: model.root == Root::Floating,
        gravity: model.gravity,
        control_delay: model.control_delay,
        total_mass: model.total_mass(),
        mobile_mass: model.mobile_mass(),
        coordinates: Box::leak(coordinates.into_boxed_slice()),
        bodies: Box::leak(bodies.into_boxed_slice()),
        joints: Box::leak(joints.into_boxed_slice()),
        points: Box::leak(points.into_boxed_slice()),
        functions: &[],
    }
}

impl DynModel for InterpretedModel {
    fn info(&self) -> &ModelInfo {
        self.info
    }
    fn body_poses(&self, q: &[f64]) -> Vec<Vector3<f64>> {
        self.eval("body_poses", q, &[])
            .chunks(3)
            .map(Vector3::from_column_slice)
            .collect()
    }
    fn body_jacobians(&self, q: &[f64]) -> Vec<DMatrix<f64>> {
        let n = q.len();
        self.eval("body_jacobians", q, &[])
            .chunks(3 * n)
            .map(|c| DMatrix::from_row_slice(3, n, c))
            .collect()
    }
    fn name(&self) -> String {
        self.interpreter.model.name.clone()
    }
    fn coordinates(&self) -> Vec<String> {
        self.interpreter.model.coordinate_names()
    }
    fn point_names(&self) -> Vec<String> {
        self.interpreter
            .model
            .points
            .iter()
            .map(|p| p.name.clone())
            .collect()
    }
    fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        self.matrix("mass_matrix", q.len(), q)
    }
    fn d_eom(&self, q: &[f64], qd: &[f64]) -> DVector<f64> {
        DVector::from_vec(self.eval("d_eom", q, qd))
    }
    fn point_position(&self, point: usize, q: &[f64]) -> Vector2<f64> {
        self.vector2(&format!("{}_position", self.point_name(point)), q, &[])
    }
    fn point_jacobian(&self, point: usize, q: &[f64]) -> DMatrix<f64> {
        self.matrix(&format!("{}_jacobian", self.point_name(point)), 2, q)
    }
    fn point_jdot_qd(&self, point: usize, q: &[f64], qd: &[f64]) -> Vector2<f64> {
        self.vector2(&format!("{}_jdot_qd", self.point_name(point)), q, qd)
    }
    fn com_position(&self, q: &[f64]) -> Vector2<f64> {
        self.vector2("com_position", q, &[])
    }
    fn com_jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        self.matrix("com_jacobian", 2, q)
    }
    fn com_jdot_qd(&self, q: &[f64], qd: &[f64]) -> Vector2<f64> {
        self.vector2("com_jdot_qd", q, qd)
    }
    fn linear_momentum_rows(&self, q: &[f64]) -> DMatrix<f64> {
        self.matrix("linear_momentum_rows", 2, q)
    }
    fn angular_momentum_row(&self, q: &[f64]) -> DMatrix<f64> {
        self.matrix("angular_momentum_row", 1, q)
    }
    fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        self.eval("kinetic_energy", q, qd)[0]
    }
    fn potential_energy(&self, q: &[f64]) -> f64 {
        self.eval("potential_energy", q, &[])[0]
    }
}
