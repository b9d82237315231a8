//! The codegen interpreter behind the runtime's size-erased model interface,
//! so `land dynamics --file … --interpreted` and the cross-check tests use
//! the same report code as the generated models.

use catland_codegen::Interpreter;
use catland_runtime::DynModel;
use nalgebra::{DMatrix, DVector, Vector2};

/// A model file evaluated at run time, without a rebuild.
pub struct InterpretedModel {
    interpreter: Interpreter,
}

impl InterpretedModel {
    pub fn new(interpreter: Interpreter) -> Self {
        InterpretedModel { interpreter }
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

impl DynModel for InterpretedModel {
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
