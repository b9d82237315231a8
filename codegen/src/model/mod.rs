//! The model file format (`models/*.ron`) and its validation (SPEC.md §3).
//!
//! A file is first deserialized into the `*Spec` types (serde + ron, unknown
//! fields denied), then [`Model::from_spec`] checks it and resolves names into
//! indices. Every error names the file, the line:column where there is one, the
//! field, and what was expected.

mod check;
mod error;
mod load;
mod spec;
mod tree;
mod validate;

pub use check::MAX_MAGNITUDE;
pub use error::{ErrorKind, ModelError};
pub use load::read_text;
pub use spec::{
    Angle, BodySpec, DEFAULT_AXIS, DEFAULT_CONTROL_DELAY, JointSpec, LimitsSpec, ModelSpec,
    MotorSpec, PointRole, PointSpec, RootSpec, ServoSpec,
};

/// How a body hangs from its parent.
#[derive(Clone, Debug, PartialEq)]
pub enum Attachment {
    /// The root body; its pose is the floating base or fixed in the world.
    Root,
    /// Relative angle `q[coordinate]`.
    Revolute {
        parent: usize,
        at: [f64; 2],
        coordinate: usize,
    },
    Fixed {
        parent: usize,
        at: [f64; 2],
        angle: f64,
    },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    pub name: String,
    pub mass: f64,
    pub inertia: f64,
    pub com: [f64; 2],
    pub attachment: Attachment,
    /// Unit link axis in the body frame (default [`DEFAULT_AXIS`]).
    pub axis: [f64; 2],
}

/// A revolute joint's data, in coordinate order.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub name: String,
    /// The body it moves (the child).
    pub body: usize,
    pub lower: f64,
    pub upper: f64,
    pub max_speed: f64,
    pub max_torque: f64,
    pub kp: f64,
    pub kd: f64,
    /// Rotor inertia reflected to the joint, kg·m² (≥ 0; 0 = the paper):
    /// added to M̄'s diagonal entry of this joint's coordinate (SPEC.md §5).
    pub armature: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub name: String,
    pub body: usize,
    pub at: [f64; 2],
    pub role: PointRole,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Root {
    Floating,
    Fixed { x: f64, y: f64, angle: f64 },
}

/// A validated model: names resolved, bodies in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    pub name: String,
    pub gravity: f64,
    /// Control delay h, s.
    pub control_delay: f64,
    pub root: Root,
    pub bodies: Vec<Body>,
    pub joints: Vec<Joint>,
    pub points: Vec<Point>,
    /// Body indices with every parent before its children.
    pub topological_order: Vec<usize>,
}

/// Names used by the floating base and the URDF export.
pub const BASE_COORDINATES: [&str; 3] = ["x", "y", "theta"];
pub const RESERVED_LINKS: [&str; 3] = ["world", "base_x", "base_y"];

impl Model {
    /// Degrees of freedom.
    pub fn dof(&self) -> usize {
        self.base_dof() + self.joints.len()
    }

    /// 3 for a floating base, 0 for a fixed one.
    pub fn base_dof(&self) -> usize {
        match self.root {
            Root::Floating => 3,
            Root::Fixed { .. } => 0,
        }
    }

    /// Coordinate names in order: `x, y, theta` (floating), then the joints.
    pub fn coordinate_names(&self) -> Vec<String> {
        let base = BASE_COORDINATES.iter().take(self.base_dof());
        base.map(|s| s.to_string())
            .chain(self.joints.iter().map(|j| j.name.clone()))
            .collect()
    }

    /// Mass of all bodies in the file, kg.
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }

    /// Is body `b` part of the world: the root of a fixed-base model, or
    /// welded to it through fixed joints only? Such bodies never move; like
    /// standard rigid-body libraries, the COM, momenta and energies leave
    /// them out.
    pub fn is_welded_to_world(&self, b: usize) -> bool {
        match self.bodies[b].attachment {
            Attachment::Root => matches!(self.root, Root::Fixed { .. }),
            Attachment::Fixed { parent, .. } => self.is_welded_to_world(parent),
            Attachment::Revolute { .. } => false,
        }
    }

    /// Mass of the bodies that move (all of them on a floating base), kg:
    /// the mass behind the COM and the momenta.
    pub fn mobile_mass(&self) -> f64 {
        (0..self.bodies.len())
            .filter(|&b| !self.is_welded_to_world(b))
            .map(|b| self.bodies[b].mass)
            .sum()
    }

    pub fn root_body(&self) -> usize {
        self.topological_order[0]
    }
}
