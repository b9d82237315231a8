//! The model file format (`models/*.ron`) and its validation (SPEC.md §3).
//!
//! A file is first deserialized into the `*Spec` types (serde + ron, unknown
//! fields denied), then [`Model::from_spec`] checks it and resolves names into
//! indices. Every error names the file, the line:column where there is one, the
//! field, and what was expected.

use std::collections::{HashMap, HashSet};
use std::fmt;
use std::path::Path;

use serde::Deserialize;

use crate::span::{Position, SpanTree, Step, path_string};

/// An angle in a model file: `Rad(1.2)` or `Deg(30.0)`; stored in radians.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub enum Angle {
    Rad(f64),
    Deg(f64),
}

impl Angle {
    pub fn radians(self) -> f64 {
        match self {
            Angle::Rad(r) => r,
            Angle::Deg(d) => d.to_radians(),
        }
    }
}

impl Default for Angle {
    fn default() -> Self {
        Angle::Rad(0.0)
    }
}

/// The root of the tree: a floating planar base (`q = [x, y, θ, …]`) or a
/// body welded to the world at a pose (`q = [q1, …]`).
#[derive(Clone, Debug, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum RootSpec {
    #[default]
    Floating,
    Fixed {
        x: f64,
        y: f64,
        #[serde(default)]
        angle: Angle,
    },
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LimitsSpec {
    pub lower: Angle,
    pub upper: Angle,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MotorSpec {
    /// Speed limit, rad/s (symmetric).
    pub max_speed: f64,
    /// Torque limit, N·m (symmetric).
    pub max_torque: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ServoSpec {
    /// Position gain Kp, N·m/rad.
    pub kp: f64,
    /// Velocity gain Kd, N·m·s/rad.
    pub kd: f64,
}

/// The joint that attaches a body to its parent.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum JointSpec {
    Revolute {
        /// Coordinate name of the relative angle.
        name: String,
        parent: String,
        /// Joint position in the parent's frame, m.
        at: (f64, f64),
        limits: LimitsSpec,
        motor: MotorSpec,
        servo: ServoSpec,
        /// Rotor inertia reflected to the joint (a geared servo's rotor
        /// times the gear ratio squared), kg·m², ≥ 0. Default 0 (the
        /// paper). Added to M̄'s diagonal on the joint's coordinate
        /// (SPEC.md §5; MuJoCo's `armature`, Pinocchio's `model.armature`).
        #[serde(default)]
        armature: f64,
    },
    Fixed {
        parent: String,
        at: (f64, f64),
        /// Angle of the child frame relative to the parent frame.
        #[serde(default)]
        angle: Angle,
    },
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    pub name: String,
    /// kg
    pub mass: f64,
    /// Planar inertia about the centre of mass, kg·m².
    pub inertia: f64,
    /// Centre of mass in the body's frame, m.
    pub com: (f64, f64),
    /// Absent for the root body.
    #[serde(default)]
    pub joint: Option<JointSpec>,
    /// Link axis in the body's frame (non-zero; normalised on load), used to
    /// split in-joint impulses into parallel and perpendicular components.
    /// Default (1, 0).
    #[serde(default)]
    pub axis: Option<(f64, f64)>,
}

/// What a named point is for.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
pub enum PointRole {
    /// A leg tip: may touch the ground.
    Tip,
    /// Must never go below the ground (a crash if it does).
    Protected,
    /// Only reported.
    Marker,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    pub name: String,
    pub body: String,
    /// Position in the body's frame, m.
    pub at: (f64, f64),
    pub role: PointRole,
}

/// A model file as written.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, rename = "Model")]
pub struct ModelSpec {
    pub name: String,
    /// Gravity along −y, m/s².
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    #[serde(default)]
    pub root: RootSpec,
    pub bodies: Vec<BodySpec>,
    #[serde(default)]
    pub points: Vec<PointSpec>,
    /// Control delay h, s (> 0). Default 0.01 (the paper's value).
    #[serde(default = "default_control_delay")]
    pub control_delay: f64,
}

fn default_gravity() -> f64 {
    9.81
}

/// The paper's control delay h, s (§2.4: Dynamixel RX-64).
pub const DEFAULT_CONTROL_DELAY: f64 = 0.01;

fn default_control_delay() -> f64 {
    DEFAULT_CONTROL_DELAY
}

/// A body's link axis when the file gives none.
pub const DEFAULT_AXIS: [f64; 2] = [1.0, 0.0];

/// What went wrong in a model file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ErrorKind {
    #[error("{0}")]
    Syntax(String),
    #[error("missing field `{0}`")]
    MissingField(String),
    #[error("unknown field `{found}`; expected one of: {expected}")]
    UnknownField { found: String, expected: String },
    #[error("field `{0}` given twice")]
    DuplicateField(String),
    #[error("cannot read the file: {0}")]
    Io(String),
    #[error("expected a finite number, found {0}")]
    NonFinite(f64),
    #[error("expected a positive number, found {0}")]
    NotPositive(f64),
    #[error("expected a number of magnitude at most 1e12, found {0}")]
    OutOfRange(f64),
    #[error("expected a number ≥ 0, found {0}")]
    Negative(f64),
    #[error("expected a non-zero direction (x, y), found ({0}, {1})")]
    ZeroAxis(f64, f64),
    #[error("the lower limit {lower} rad is above the upper limit {upper} rad")]
    LimitOrder { lower: f64, upper: f64 },
    #[error("unknown body `{0}`; expected the name of a body in `bodies`")]
    UnknownBody(String),
    #[error("duplicate name `{0}`; names of bodies and points, and of joints, must be unique")]
    Duplicate(String),
    #[error("`{0}` is reserved; choose another name")]
    Reserved(String),
    #[error("no root body; expected exactly one body without `joint`")]
    NoRoot,
    #[error("second root body `{0}`; expected exactly one body without `joint` (first: `{1}`)")]
    TwoRoots(String, String),
    #[error("body `{0}` is on a cycle of parents and never reaches the root")]
    Cycle(String),
    #[error("a body cannot be its own parent")]
    OwnParent,
    #[error(
        "the model name `{name}` must equal the file name `{stem}` (it names the generated module)"
    )]
    FileName { name: String, stem: String },
    #[error("the model has no coordinates; a fixed-base model needs at least one revolute joint")]
    NoCoordinates,
    #[error("expected a name made of letters, digits and `_`, starting with a letter, found `{0}`")]
    BadName(String),
    #[error(
        "expected a model name in lower case (letters, digits, `_`), found `{0}`: it names a Rust module"
    )]
    BadModelName(String),
}

/// A model-file error, with where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelError {
    pub file: String,
    pub position: Option<Position>,
    /// The field, as a path such as `bodies[3].mass`.
    pub field: String,
    pub kind: ErrorKind,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(p) = self.position {
            write!(f, ":{}:{}", p.line, p.column)?;
        }
        if self.field.is_empty() {
            write!(f, ": {}", self.kind)
        } else {
            write!(f, ": `{}`: {}", self.field, self.kind)
        }
    }
}

impl std::error::Error for ModelError {}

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

    /// Reads, parses and validates a model file.
    pub fn load(path: &Path) -> Result<Model, ModelError> {
        Model::parse(&read_text(path)?, &path.display().to_string())
    }

    /// Parses and validates model text; `file` names it in errors.
    pub fn parse(src: &str, file: &str) -> Result<Model, ModelError> {
        let options = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        let spec: ModelSpec = options
            .from_str(src)
            .map_err(|e| syntax_error(src, file, e))?;
        Model::from_spec(&spec).map_err(|(path, kind)| {
            let position = SpanTree::scan(src).locate(&path);
            ModelError {
                file: file.to_string(),
                position,
                field: path_string(&path),
                kind,
            }
        })
    }

    /// Validates a spec; an error carries the path of the offending field.
    pub fn from_spec(spec: &ModelSpec) -> Result<Model, (Vec<Step>, ErrorKind)> {
        validate(spec)
    }
}

/// A deserialization error, with the path of the struct it is about.
fn syntax_error(src: &str, file: &str, e: ron::error::SpannedError) -> ModelError {
    let position = Position {
        line: e.span.start.line,
        column: e.span.start.col,
    };
    let within = SpanTree::scan(src).path_at(position);
    let join = |name: &str| {
        if within.is_empty() {
            name.to_string()
        } else {
            format!("{within}.{name}")
        }
    };
    let (field, kind) = match e.code {
        ron::Error::MissingStructField { field, .. } => {
            (join(field), ErrorKind::MissingField(field.to_string()))
        }
        ron::Error::NoSuchStructField {
            expected, found, ..
        } => {
            let expected = expected
                .iter()
                .map(|f| format!("`{f}`"))
                .collect::<Vec<_>>()
                .join(", ");
            (join(&found), ErrorKind::UnknownField { found, expected })
        }
        ron::Error::DuplicateStructField { field, .. } => {
            (join(field), ErrorKind::DuplicateField(field.to_string()))
        }
        other => (within, ErrorKind::Syntax(other.to_string())),
    };
    ModelError {
        file: file.to_string(),
        position: Some(position),
        field,
        kind,
    }
}

/// The text of a model file, or an error naming it.
pub fn read_text(path: &Path) -> Result<String, ModelError> {
    std::fs::read_to_string(path).map_err(|e| ModelError {
        file: path.display().to_string(),
        position: None,
        field: String::new(),
        kind: ErrorKind::Io(e.to_string()),
    })
}

type Fail = (Vec<Step>, ErrorKind);

fn at(path: &[Step], more: &[Step]) -> Vec<Step> {
    path.iter().chain(more).cloned().collect()
}

/// Largest magnitude accepted for any number in a model file: far beyond
/// any physical robot in SI units, small enough that the products the
/// generator folds (m·g, m·L², Σm) stay finite.
pub const MAX_MAGNITUDE: f64 = 1e12;

fn finite(path: Vec<Step>, v: f64) -> Result<f64, Fail> {
    if !v.is_finite() {
        Err((path, ErrorKind::NonFinite(v)))
    } else if v.abs() > MAX_MAGNITUDE {
        Err((path, ErrorKind::OutOfRange(v)))
    } else {
        Ok(v)
    }
}

fn positive(path: Vec<Step>, v: f64) -> Result<f64, Fail> {
    let v = finite(path.clone(), v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err((path, ErrorKind::NotPositive(v)))
    }
}

fn non_negative(path: Vec<Step>, v: f64) -> Result<f64, Fail> {
    let v = finite(path.clone(), v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err((path, ErrorKind::Negative(v)))
    }
}

fn pair(path: Vec<Step>, v: (f64, f64)) -> Result<[f64; 2], Fail> {
    Ok([finite(path.clone(), v.0)?, finite(path, v.1)?])
}

/// A direction: finite, non-zero, returned normalised.
fn unit(path: Vec<Step>, v: (f64, f64)) -> Result<[f64; 2], Fail> {
    let [x, y] = pair(path.clone(), v)?;
    let norm = x.hypot(y);
    if norm > 0.0 && norm.is_finite() {
        Ok([x / norm, y / norm])
    } else {
        Err((path, ErrorKind::ZeroAxis(x, y)))
    }
}

fn identifier(path: Vec<Step>, name: &str) -> Result<(), Fail> {
    let ok = name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && name.starts_with(|c: char| c.is_ascii_alphabetic());
    if ok {
        Ok(())
    } else {
        Err((path, ErrorKind::BadName(name.to_string())))
    }
}

/// The checks of SPEC.md §3: names, bodies, the tree, points.
fn validate(spec: &ModelSpec) -> Result<Model, Fail> {
    let gravity = finite(vec![Step::Field("gravity")], spec.gravity)?;
    if gravity < 0.0 {
        return Err((vec![Step::Field("gravity")], ErrorKind::Negative(gravity)));
    }
    let root = match &spec.root {
        RootSpec::Floating => Root::Floating,
        RootSpec::Fixed { x, y, angle } => {
            let p = vec![Step::Field("root")];
            Root::Fixed {
                x: finite(at(&p, &[Step::Field("x")]), *x)?,
                y: finite(at(&p, &[Step::Field("y")]), *y)?,
                angle: finite(at(&p, &[Step::Field("angle")]), angle.radians())?,
            }
        }
    };
    let control_delay = positive(vec![Step::Field("control_delay")], spec.control_delay)?;
    identifier(vec![Step::Field("name")], &spec.name)?;
    if spec.name.chars().any(|c| c.is_ascii_uppercase()) {
        return Err((
            vec![Step::Field("name")],
            ErrorKind::BadModelName(spec.name.clone()),
        ));
    }

    // Names: bodies and points share the URDF link namespace.
    let mut link_names: HashSet<&str> = HashSet::new();
    let mut body_index: HashMap<&str, usize> = HashMap::new();
    for (i, b) in spec.bodies.iter().enumerate() {
        let p = vec![Step::Field("bodies"), Step::Index(i), Step::Field("name")];
        identifier(p.clone(), &b.name)?;
        if RESERVED_LINKS.contains(&b.name.as_str()) {
            return Err((p, ErrorKind::Reserved(b.name.clone())));
        }
        if !link_names.insert(&b.name) {
            return Err((p, ErrorKind::Duplicate(b.name.clone())));
        }
        body_index.insert(&b.name, i);
    }

    let base_dof = if root == Root::Floating { 3 } else { 0 };
    let mut bodies = Vec::new();
    let mut joints = Vec::new();
    let mut joint_names: HashSet<&str> = HashSet::new();
    let mut root_body: Option<usize> = None;
    for (i, b) in spec.bodies.iter().enumerate() {
        let p = vec![Step::Field("bodies"), Step::Index(i)];
        let mass = positive(at(&p, &[Step::Field("mass")]), b.mass)?;
        let inertia = positive(at(&p, &[Step::Field("inertia")]), b.inertia)?;
        let com = pair(at(&p, &[Step::Field("com")]), b.com)?;
        let jp = at(&p, &[Step::Field("joint")]);
        let parent_of = |parent: &str| -> Result<usize, Fail> {
            let pp = at(&jp, &[Step::Field("parent")]);
            let idx = *body_index
                .get(parent)
                .ok_or_else(|| (pp.clone(), ErrorKind::UnknownBody(parent.to_string())))?;
            if idx == i {
                return Err((pp, ErrorKind::OwnParent));
            }
            Ok(idx)
        };
        let attachment = match &b.joint {
            None => {
                if let Some(r) = root_body {
                    return Err((
                        at(&p, &[Step::Field("name")]),
                        ErrorKind::TwoRoots(b.name.clone(), spec.bodies[r].name.clone()),
                    ));
                }
                root_body = Some(i);
                Attachment::Root
            }
            Some(JointSpec::Fixed {
                parent,
                at: pos,
                angle,
            }) => Attachment::Fixed {
                parent: parent_of(parent)?,
                at: pair(at(&jp, &[Step::Field("at")]), *pos)?,
                angle: finite(at(&jp, &[Step::Field("angle")]), angle.radians())?,
            },
            Some(JointSpec::Revolute {
                name,
                parent,
                at: pos,
                limits,
                motor,
                servo,
                armature,
            }) => {
                let np = at(&jp, &[Step::Field("name")]);
                identifier(np.clone(), name)?;
                if BASE_COORDINATES.contains(&name.as_str()) && base_dof == 3 {
                    return Err((np, ErrorKind::Reserved(name.clone())));
                }
                if !joint_names.insert(name) {
                    return Err((np, ErrorKind::Duplicate(name.clone())));
                }
                let parent = parent_of(parent)?;
                let at_xy = pair(at(&jp, &[Step::Field("at")]), *pos)?;
                let lp = at(&jp, &[Step::Field("limits")]);
                let lower = finite(at(&lp, &[Step::Field("lower")]), limits.lower.radians())?;
                let upper = finite(at(&lp, &[Step::Field("upper")]), limits.upper.radians())?;
                if lower > upper {
                    return Err((lp, ErrorKind::LimitOrder { lower, upper }));
                }
                let mp = at(&jp, &[Step::Field("motor")]);
                let sp = at(&jp, &[Step::Field("servo")]);
                joints.push(Joint {
                    name: name.clone(),
                    body: i,
                    lower,
                    upper,
                    max_speed: positive(at(&mp, &[Step::Field("max_speed")]), motor.max_speed)?,
                    max_torque: positive(at(&mp, &[Step::Field("max_torque")]), motor.max_torque)?,
                    kp: positive(at(&sp, &[Step::Field("kp")]), servo.kp)?,
                    kd: positive(at(&sp, &[Step::Field("kd")]), servo.kd)?,
                    armature: non_negative(at(&jp, &[Step::Field("armature")]), *armature)?,
                });
                Attachment::Revolute {
                    parent,
                    at: at_xy,
                    coordinate: base_dof + joints.len() - 1,
                }
            }
        };
        let axis = match b.axis {
            None => DEFAULT_AXIS,
            Some(v) => unit(at(&p, &[Step::Field("axis")]), v)?,
        };
        bodies.push(Body {
            name: b.name.clone(),
            mass,
            inertia,
            com,
            attachment,
            axis,
        });
    }
    let Some(root_body) = root_body else {
        return Err((vec![Step::Field("bodies")], ErrorKind::NoRoot));
    };
    let topological_order = topological_order(&bodies, root_body)?;
    if base_dof == 0 && joints.is_empty() {
        return Err((vec![Step::Field("bodies")], ErrorKind::NoCoordinates));
    }

    let mut points = Vec::new();
    for (i, pt) in spec.points.iter().enumerate() {
        let p = vec![Step::Field("points"), Step::Index(i)];
        let np = at(&p, &[Step::Field("name")]);
        identifier(np.clone(), &pt.name)?;
        if RESERVED_LINKS.contains(&pt.name.as_str()) {
            return Err((np, ErrorKind::Reserved(pt.name.clone())));
        }
        if pt.name == "com" {
            return Err((np, ErrorKind::Reserved(pt.name.clone())));
        }
        if !link_names.insert(&pt.name) {
            return Err((np, ErrorKind::Duplicate(pt.name.clone())));
        }
        let body = *body_index.get(pt.body.as_str()).ok_or_else(|| {
            (
                at(&p, &[Step::Field("body")]),
                ErrorKind::UnknownBody(pt.body.clone()),
            )
        })?;
        points.push(Point {
            name: pt.name.clone(),
            body,
            at: pair(at(&p, &[Step::Field("at")]), pt.at)?,
            role: pt.role,
        });
    }

    urdf_joint_names_are_free(&bodies, &joints, &points, root)?;

    Ok(Model {
        name: spec.name.clone(),
        gravity,
        control_delay,
        root,
        bodies,
        joints,
        points,
        topological_order,
    })
}

/// The URDF export names its own joints `root`, `<body>_weld` and
/// `<point>_point`; a revolute joint may not take one of those names.
fn urdf_joint_names_are_free(
    bodies: &[Body],
    joints: &[Joint],
    points: &[Point],
    root: Root,
) -> Result<(), Fail> {
    let mut taken: HashSet<String> = bodies
        .iter()
        .filter(|b| matches!(b.attachment, Attachment::Fixed { .. }))
        .map(|b| format!("{}_weld", b.name))
        .chain(points.iter().map(|p| format!("{}_point", p.name)))
        .collect();
    if matches!(root, Root::Fixed { .. }) {
        taken.insert("root".into());
    }
    match joints.iter().find(|j| taken.contains(&j.name)) {
        Some(j) => Err((
            vec![
                Step::Field("bodies"),
                Step::Index(j.body),
                Step::Field("joint"),
                Step::Field("name"),
            ],
            ErrorKind::Reserved(j.name.clone()),
        )),
        None => Ok(()),
    }
}

/// Parents before children; a body that never reaches the root hangs from a
/// cycle of parents.
fn topological_order(bodies: &[Body], root: usize) -> Result<Vec<usize>, Fail> {
    let parent = |b: &Body| match b.attachment {
        Attachment::Root => None,
        Attachment::Revolute { parent, .. } | Attachment::Fixed { parent, .. } => Some(parent),
    };
    let mut order = vec![root];
    let mut placed = vec![false; bodies.len()];
    placed[root] = true;
    let mut changed = true;
    while changed {
        changed = false;
        for (i, b) in bodies.iter().enumerate() {
            if !placed[i] && parent(b).is_some_and(|p| placed[p]) {
                placed[i] = true;
                order.push(i);
                changed = true;
            }
        }
    }
    if let Some(start) = placed.iter().position(|p| !p) {
        // Follow parents from an unplaced body until one repeats: that
        // body is on the cycle itself.
        let mut seen = vec![false; bodies.len()];
        let mut i = start;
        while !seen[i] {
            seen[i] = true;
            i = parent(&bodies[i]).expect("an unplaced body has a parent");
        }
        let path = vec![
            Step::Field("bodies"),
            Step::Index(i),
            Step::Field("joint"),
            Step::Field("parent"),
        ];
        return Err((path, ErrorKind::Cycle(bodies[i].name.clone())));
    }
    Ok(order)
}
