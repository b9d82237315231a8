//! The model trait that generated code implements (SPEC.md §4).
//!
//! The runtime knows nothing about cats: everything it needs about a robot
//! comes through [`Model`] and its static [`ModelInfo`]. `N` is the number of
//! generalized coordinates, `q = [x, y, θ, q1 … qk]` for a floating base.

use nalgebra::{SMatrix, SVector, Vector2, Vector3};

/// What a named point is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointRole {
    /// A leg tip: may touch the ground.
    Tip,
    /// Must never go below the ground (a crash if it does).
    Protected,
    /// Only reported.
    Marker,
}

/// How a body hangs from its parent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointKind {
    Root,
    /// Revolute joint at `at` (parent frame), relative angle `q[coordinate]`.
    Revolute {
        coordinate: usize,
        at: [f64; 2],
    },
    /// Welded at `at` (parent frame), child frame rotated by `angle`.
    Fixed {
        at: [f64; 2],
        angle: f64,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyInfo {
    pub name: &'static str,
    /// kg
    pub mass: f64,
    /// Planar inertia about the centre of mass, kg·m².
    pub inertia: f64,
    /// Centre of mass in the body frame, m.
    pub com: [f64; 2],
    pub parent: Option<usize>,
    pub joint: JointKind,
    /// Unit link axis in the body frame: in-joint impulses are split into
    /// components parallel and perpendicular to it (rotated by the body's
    /// absolute angle). Default (1, 0).
    pub axis: [f64; 2],
}

/// A revolute joint, in coordinate order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointInfo {
    pub name: &'static str,
    /// Index in q.
    pub coordinate: usize,
    /// The body it moves.
    pub body: usize,
    /// Angle limits, rad.
    pub lower: f64,
    pub upper: f64,
    /// Motor speed limit, rad/s.
    pub max_speed: f64,
    /// Motor torque limit, N·m.
    pub max_torque: f64,
    /// Servo gains Kp (N·m/rad) and Kd (N·m·s/rad).
    pub kp: f64,
    pub kd: f64,
    /// Rotor inertia reflected to the joint, kg·m² (0 = the paper): already
    /// on M̄'s diagonal entry of `coordinate` (SPEC.md §5).
    pub armature: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointInfo {
    pub name: &'static str,
    pub body: usize,
    /// Position in the body frame, m.
    pub at: [f64; 2],
    pub role: PointRole,
}

/// Arithmetic in one generated function, after sharing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OperationCount {
    /// Additions and subtractions.
    pub adds: usize,
    pub muls: usize,
    pub negs: usize,
    /// sin and cos evaluations.
    pub trig: usize,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FunctionInfo {
    pub name: &'static str,
    pub operations: OperationCount,
}

/// Static description of a generated model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelInfo {
    pub name: &'static str,
    /// `q = [x, y, θ, …]` when true, `q = [q1, …]` when the root is fixed.
    pub floating_base: bool,
    /// m/s², along −y.
    pub gravity: f64,
    /// Control delay h, s (paper §2.4: 0.01 s): a command computed from the
    /// state at t_k takes effect at t_k + h (SPEC.md §6).
    pub control_delay: f64,
    /// Mass of every body in the file, kg.
    pub total_mass: f64,
    /// Mass of the bodies that move (bodies welded to the world excluded;
    /// equal to `total_mass` on a floating base), kg.
    pub mobile_mass: f64,
    pub coordinates: &'static [&'static str],
    pub bodies: &'static [BodyInfo],
    pub joints: &'static [JointInfo],
    pub points: &'static [PointInfo],
    pub functions: &'static [FunctionInfo],
}

impl ModelInfo {
    pub fn dof(&self) -> usize {
        self.coordinates.len()
    }

    pub fn point_index(&self, name: &str) -> Option<usize> {
        self.points.iter().position(|p| p.name == name)
    }

    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Weight of the moving bodies m·g, N (the body weight, BW, of a floating robot).
    pub fn weight(&self) -> f64 {
        self.mobile_mass * self.gravity
    }
}

/// The equations of motion of one model with `N` coordinates, as generated.
///
/// Point functions take the point's index in [`ModelInfo::points`] and panic
/// on an index out of range (a programming error, not a user one).
pub trait Model<const N: usize>: Send + Sync {
    fn info(&self) -> &'static ModelInfo;
    /// M̄(q) = T̄ᵀ M T̄ (paper Eq. 2).
    fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N>;
    /// d_EOM(q, q̇) = T̄ᵀ (f − M g): M̄ q̈ = d_EOM + Q_nc (paper Eq. 1, 2).
    fn d_eom(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SVector<f64, N>;
    /// (M̄, d_EOM) in one call sharing trigonometry: what a simulation step needs.
    fn mass_matrix_and_d_eom(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) -> (SMatrix<f64, N, N>, SVector<f64, N>);
    /// The sines and cosines of the absolute angles the `_with` functions
    /// take (the generated `trig(q)`), computed once per state.
    type Trig: Copy + Send + Sync;
    fn trig(&self, q: &SVector<f64, N>) -> Self::Trig;
    /// [`Model::mass_matrix_and_d_eom`] reading `trig` (= `self.trig(q)`),
    /// the same bits: a flow evaluation's M̄, d_EOM and tip kinematics
    /// share one set of sines and cosines.
    fn mass_matrix_and_d_eom_with(
        &self,
        trig: &Self::Trig,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) -> (SMatrix<f64, N, N>, SVector<f64, N>);
    /// [`Model::point_position`] reading `trig`, the same bits.
    fn point_position_with(
        &self,
        trig: &Self::Trig,
        point: usize,
        q: &SVector<f64, N>,
    ) -> Vector2<f64>;
    /// [`Model::point_kinematics`] reading `trig`, the same bits.
    fn point_kinematics_with(
        &self,
        trig: &Self::Trig,
        point: usize,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) -> (Vector2<f64>, SMatrix<f64, 2, N>, Vector2<f64>);
    /// T(q): per body [x, y, φ] of the centre of mass; `out` has one entry per body.
    fn body_poses(&self, q: &SVector<f64, N>, out: &mut [Vector3<f64>]);
    /// T̄(q) = ∂T/∂q per body.
    fn body_jacobians(&self, q: &SVector<f64, N>, out: &mut [SMatrix<f64, 3, N>]);
    /// g(q, q̇) = (∂(T̄ q̇)/∂q) q̇ per body.
    fn body_convective(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>, out: &mut [Vector3<f64>]);
    /// Absolute angle of each body.
    fn body_angles(&self, q: &SVector<f64, N>, out: &mut [f64]);
    fn point_position(&self, point: usize, q: &SVector<f64, N>) -> Vector2<f64>;
    /// J_p = ∂r_p/∂q.
    fn point_jacobian(&self, point: usize, q: &SVector<f64, N>) -> SMatrix<f64, 2, N>;
    /// J̇_p q̇.
    fn point_jdot_qd(
        &self,
        point: usize,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) -> Vector2<f64>;
    /// (r_p, J_p, J̇_p q̇) in one call sharing trigonometry: what a closed
    /// contact's row needs.
    fn point_kinematics(
        &self,
        point: usize,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) -> (Vector2<f64>, SMatrix<f64, 2, N>, Vector2<f64>) {
        (
            self.point_position(point, q),
            self.point_jacobian(point, q),
            self.point_jdot_qd(point, q, qd),
        )
    }
    fn com_position(&self, q: &SVector<f64, N>) -> Vector2<f64>;
    fn com_jacobian(&self, q: &SVector<f64, N>) -> SMatrix<f64, 2, N>;
    fn com_jdot_qd(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> Vector2<f64>;
    /// Total linear momentum p = A q̇.
    fn linear_momentum_rows(&self, q: &SVector<f64, N>) -> SMatrix<f64, 2, N>;
    /// Angular momentum about the centre of mass L = a q̇.
    fn angular_momentum_row(&self, q: &SVector<f64, N>) -> SMatrix<f64, 1, N>;
    fn kinetic_energy(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> f64;
    /// Σ m g y, zero at y = 0.
    fn potential_energy(&self, q: &SVector<f64, N>) -> f64;
}
