//! In-joint impulses of an impact, paper Eq. (4) and its matrix form Eq. (8).
//!
//! Integrating each link's Newton–Euler equations over the impact (paper
//! Eq. 4) gives, for body j with centre of mass c_j, parent joint at o_j
//! (the body frame origin) and children c:
//!
//! ```text
//! m_j Δv_j = P_j − Σ_c P_c + Σ_k ρ_k
//! I_j Δω_j = τ_j − Σ_c τ_c + (o_j − c_j) × P_j − Σ_c (o_c − c_j) × P_c
//!            + Σ_k (r_k − c_j) × ρ_k
//! ```
//!
//! where P_j, τ_j are the force and moment impulses the parent transmits to
//! body j through their joint (world frame), ρ_k the contact impulses on
//! body j at points r_k, and Δv_j, Δω_j = T̄_j Δq̇ the jumps of the body's
//! COM velocity and angular rate (paper: M⁺T⁺q̇⁺ − M⁻T⁻q̇⁻ with the
//! configuration unchanged; Eq. 8 stacks these rows with the ±1 matrix
//! B_ii). Free ends carry no impulse, so the balances are solved from the
//! leaves to the root, one body at a time.
//!
//! Checks that come for free: at a revolute joint the moment impulse must
//! equal the joint-stop impulse on its coordinate less its rotor's momentum
//! change `armature · Δq̇_j` (zero without a stop or rotor: an ideal pin
//! transmits no moment); the difference is the joint's *rotational
//! residual*. On a floating base nothing holds the root, so
//! its own balance (what the world would have to supply) is a residual too;
//! on a fixed base it is the world's reaction, reported as the joint `root`
//! between `world` and the root body.
//!
//! Each force impulse is also given in components parallel and
//! perpendicular to the link axis ([`BodyInfo::axis`](crate::model::BodyInfo),
//! rotated by the body's absolute angle) of the child and of the parent
//! (paper Eq. 8, ρ_pp = R ρ: the perpendicular one is the "harmful" one).

use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector2, Vector3};

use crate::model::{JointKind, Model, ModelInfo};

/// A force impulse split along a link axis a and its normal ẑ × a.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisComponents {
    /// P · a, N·s.
    pub parallel: f64,
    /// P · (ẑ × a) = a_x P_y − a_y P_x, N·s (signed).
    pub perpendicular: f64,
}

impl AxisComponents {
    /// Splits `p` along the world-frame unit axis `axis`.
    pub fn of(p: &Vector2<f64>, axis: &Vector2<f64>) -> Self {
        AxisComponents {
            parallel: p.dot(axis),
            perpendicular: axis.x * p.y - axis.y * p.x,
        }
    }
}

/// What kind of joint an impulse crosses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// Revolute joint on coordinate `coordinate`.
    Revolute { coordinate: usize },
    /// A weld between two bodies.
    Fixed,
    /// The root of a fixed-base model welded to the world.
    WorldRoot,
}

/// The impulse one joint transmits during an impact.
#[derive(Clone, Debug, PartialEq)]
pub struct JointImpulse {
    /// The revolute joint's name; `<child>_weld` for a weld (as in the URDF
    /// export); `root` for a fixed root's attachment to the world.
    pub name: String,
    pub joint: JointType,
    /// Parent body index; `None` for the world.
    pub parent: Option<usize>,
    /// Child body index.
    pub child: usize,
    /// Force impulse of the parent on the child, world frame, N·s.
    pub force: Vector2<f64>,
    /// `force` along the child's link axis.
    pub child_axis: AxisComponents,
    /// `force` along the parent's link axis (the world's x axis for `root`).
    pub parent_axis: AxisComponents,
    /// Moment impulse of the parent on the child, N·m·s.
    pub moment: f64,
    /// Joint-stop impulse on the joint's coordinate (revolute only, else 0).
    pub stop_impulse: f64,
    /// `moment − stop_impulse` for a revolute joint (ideally 0); 0 for a
    /// weld or the root, whose moment is a reaction.
    pub rotational_residual: f64,
}

/// In-joint impulses of one impact.
#[derive(Clone, Debug, PartialEq)]
pub struct InJointImpulses {
    /// One per joint, in body (file) order of the child; `root` first for a
    /// fixed base.
    pub joints: Vec<JointImpulse>,
    /// Floating base only: the impulse [x, y] and moment the world would
    /// have to apply to the root for the balances to close (ideally 0).
    pub root_residual: Option<Vector3<f64>>,
    /// max |rotational residual| over the revolute joints and, on a
    /// floating base, the root's angular balance, N·m·s.
    pub rotational_residual: f64,
}

impl InJointImpulses {
    pub fn joint(&self, name: &str) -> Option<&JointImpulse> {
        self.joints.iter().find(|j| j.name == name)
    }
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InJointError {
    #[error("point index {0} out of range ({1} points)")]
    Point(usize, usize),
    #[error("coordinate {0} is not a revolute joint's (joint stops act on joint coordinates)")]
    NotAJoint(usize),
    #[error("expected {expected} {what}, got {got}")]
    Length {
        what: &'static str,
        expected: usize,
        got: usize,
    },
}

fn rotation(angle: f64, v: [f64; 2]) -> Vector2<f64> {
    let (s, c) = angle.sin_cos();
    Vector2::new(c * v[0] - s * v[1], s * v[0] + c * v[1])
}

fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Paper Eq. (4) from the bodies' poses T(q) and velocity jumps T̄ Δq̇ (one
/// [Δx, Δy, Δφ] per body), the contact impulses on the robot (point index,
/// [x, y] world) and the joint-stop impulses (coordinate, generalized
/// impulse; the ρ of a stop row of paper Eq. 3).
pub fn from_body_jumps(
    info: &ModelInfo,
    poses: &[Vector3<f64>],
    jumps: &[Vector3<f64>],
    contacts: &[(usize, Vector2<f64>)],
    stops: &[(usize, f64)],
) -> Result<InJointImpulses, InJointError> {
    let nb = info.bodies.len();
    for (what, got) in [("body poses", poses.len()), ("body jumps", jumps.len())] {
        if got != nb {
            return Err(InJointError::Length {
                what,
                expected: nb,
                got,
            });
        }
    }
    let mut stop_on_body = vec![0.0; nb];
    for &(coordinate, rho) in stops {
        let j = info
            .joints
            .iter()
            .find(|j| j.coordinate == coordinate)
            .ok_or(InJointError::NotAJoint(coordinate))?;
        stop_on_body[j.body] += rho;
    }
    let com = |b: usize| Vector2::new(poses[b].x, poses[b].y);
    // Body frame origin = the parent joint's position, world frame.
    let origin = |b: usize| com(b) - rotation(poses[b].z, info.bodies[b].com);
    // Contact impulses per body: (application point, impulse).
    let mut on_body: Vec<Vec<(Vector2<f64>, Vector2<f64>)>> = vec![Vec::new(); nb];
    for &(point, rho) in contacts {
        let p = info
            .points
            .get(point)
            .ok_or(InJointError::Point(point, info.points.len()))?;
        let r = origin(p.body) + rotation(poses[p.body].z, p.at);
        on_body[p.body].push((r, rho));
    }
    // Leaves first: deeper bodies before their parents.
    let depth = |mut b: usize| {
        let mut d = 0;
        while let Some(p) = info.bodies[b].parent {
            b = p;
            d += 1;
        }
        d
    };
    let mut order: Vec<usize> = (0..nb).collect();
    order.sort_by_key(|&b| std::cmp::Reverse(depth(b)));
    let mut force = vec![Vector2::zeros(); nb];
    let mut moment = vec![0.0; nb];
    for &j in &order {
        let body = &info.bodies[j];
        let (cj, oj) = (com(j), origin(j));
        let dv = Vector2::new(jumps[j].x, jumps[j].y);
        let mut p = body.mass * dv;
        let mut tau = body.inertia * jumps[j].z;
        for (r, rho) in &on_body[j] {
            p -= rho;
            tau -= cross(&(r - cj), rho);
        }
        for c in (0..nb).filter(|&c| info.bodies[c].parent == Some(j)) {
            p += force[c];
            tau += moment[c] + cross(&(origin(c) - cj), &force[c]);
        }
        tau -= cross(&(oj - cj), &p);
        force[j] = p;
        moment[j] = tau;
    }
    let axis = |b: usize| rotation(poses[b].z, info.bodies[b].axis);
    let mut joints = Vec::with_capacity(nb);
    let mut rotational_residual: f64 = 0.0;
    let mut root_residual = None;
    for j in 0..nb {
        let body = &info.bodies[j];
        let p = force[j];
        let (name, joint, parent_axis) = match body.joint {
            JointKind::Root if info.floating_base => {
                root_residual = Some(Vector3::new(p.x, p.y, moment[j]));
                rotational_residual = rotational_residual.max(moment[j].abs());
                continue;
            }
            JointKind::Root => ("root".to_string(), JointType::WorldRoot, Vector2::x()),
            JointKind::Revolute { coordinate, .. } => {
                let name = info
                    .joints
                    .iter()
                    .find(|jt| jt.coordinate == coordinate)
                    .map_or_else(|| format!("q{coordinate}"), |jt| jt.name.to_string());
                let parent = body.parent.expect("a revolute joint has a parent");
                (name, JointType::Revolute { coordinate }, axis(parent))
            }
            JointKind::Fixed { .. } => {
                let parent = body.parent.expect("a weld has a parent");
                (
                    format!("{}_weld", body.name),
                    JointType::Fixed,
                    axis(parent),
                )
            }
        };
        let (stop_impulse, residual) = match joint {
            JointType::Revolute { .. } => (stop_on_body[j], moment[j] - stop_on_body[j]),
            _ => (0.0, 0.0),
        };
        rotational_residual = rotational_residual.max(residual.abs());
        joints.push(JointImpulse {
            name,
            joint,
            parent: body.parent,
            child: j,
            force: p,
            child_axis: AxisComponents::of(&p, &axis(j)),
            parent_axis: AxisComponents::of(&p, &parent_axis),
            moment: moment[j],
            stop_impulse,
            rotational_residual: residual,
        });
    }
    // The world root first.
    joints.sort_by_key(|j| j.joint != JointType::WorldRoot);
    Ok(InJointImpulses {
        joints,
        root_residual,
        rotational_residual,
    })
}

/// Paper Eq. (4) for a generated model at q, with Δq̇ = q̇⁺ − q̇⁻ of an
/// impact (paper Eq. 3), the contact impulses on the robot (point index →
/// [x, y] world) and the joint-stop impulses (coordinate → generalized
/// impulse).
pub fn in_joint_impulses<M: Model<N>, const N: usize>(
    model: &M,
    q: &SVector<f64, N>,
    delta_qd: &SVector<f64, N>,
    contacts: &[(usize, Vector2<f64>)],
    stops: &[(usize, f64)],
) -> Result<InJointImpulses, InJointError> {
    let info = model.info();
    let nb = info.bodies.len();
    let mut poses = vec![Vector3::zeros(); nb];
    let mut jacobians = vec![SMatrix::<f64, 3, N>::zeros(); nb];
    model.body_poses(q, &mut poses);
    model.body_jacobians(q, &mut jacobians);
    let jumps: Vec<Vector3<f64>> = jacobians.iter().map(|t| t * delta_qd).collect();
    let stops = with_rotors(info, delta_qd.as_slice(), stops);
    from_body_jumps(info, &poses, &jumps, contacts, &stops)
}

/// The stop impulses less each joint's rotor momentum change
/// `armature · Δq̇_j`: a geared servo's rotor (SPEC.md §5) takes that part
/// of its coordinate's impulse, so an ideal joint transmits the rest.
fn with_rotors(info: &ModelInfo, delta_qd: &[f64], stops: &[(usize, f64)]) -> Vec<(usize, f64)> {
    let mut all = stops.to_vec();
    all.extend(
        info.joints
            .iter()
            .filter(|j| j.armature != 0.0)
            .map(|j| (j.coordinate, -j.armature * delta_qd[j.coordinate])),
    );
    all
}

/// What [`in_joint_impulses_dyn`] needs of a size-erased model. Every
/// `DynModel` has it (implemented in `crate::dynamic`, the layer above, so
/// that this one does not import it).
pub trait ErasedBodies {
    fn info(&self) -> &ModelInfo;
    fn dof(&self) -> usize;
    /// T(q): per body [x, y, φ] of the centre of mass.
    fn body_poses(&self, q: &[f64]) -> Vec<Vector3<f64>>;
    /// T̄(q) per body, each 3 × dof.
    fn body_jacobians(&self, q: &[f64]) -> Vec<DMatrix<f64>>;
}

/// [`in_joint_impulses`] for a size-erased model (`q`, `delta_qd`: dof
/// entries each).
pub fn in_joint_impulses_dyn(
    model: &(impl ErasedBodies + ?Sized),
    q: &[f64],
    delta_qd: &[f64],
    contacts: &[(usize, Vector2<f64>)],
    stops: &[(usize, f64)],
) -> Result<InJointImpulses, InJointError> {
    let dof = model.dof();
    for (what, got) in [("q entries", q.len()), ("Δq̇ entries", delta_qd.len())] {
        if got != dof {
            return Err(InJointError::Length {
                what,
                expected: dof,
                got,
            });
        }
    }
    let poses = model.body_poses(q);
    let dq = DVector::from_column_slice(delta_qd);
    let jumps: Vec<Vector3<f64>> = model
        .body_jacobians(q)
        .iter()
        .map(|t: &DMatrix<f64>| {
            let v = t * &dq;
            Vector3::new(v[0], v[1], v[2])
        })
        .collect();
    let stops = with_rotors(model.info(), delta_qd, stops);
    from_body_jumps(model.info(), &poses, &jumps, contacts, &stops)
}
