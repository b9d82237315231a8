//! The checks of SPEC.md §3 over a whole spec: names, bodies, the tree,
//! points; names resolved into indices.

use std::collections::{HashMap, HashSet};

use super::check::{Fail, at, finite, identifier, non_negative, pair, positive, unit};
use super::spec::{JointSpec, ModelSpec, RootSpec};
use super::tree::topological_order;
use super::{
    Attachment, BASE_COORDINATES, Body, DEFAULT_AXIS, ErrorKind, Joint, Model, Point,
    RESERVED_LINKS, Root,
};
use crate::span::Step;

impl Model {
    /// Validates a spec; an error carries the path of the offending field.
    pub fn from_spec(spec: &ModelSpec) -> Result<Model, (Vec<Step>, ErrorKind)> {
        validate(spec)
    }
}

/// The link names taken (bodies and points share the URDF link namespace)
/// and each body's index by name.
type Names<'s> = (HashSet<&'s str>, HashMap<&'s str, usize>);

/// The checked bodies, the joints in coordinate order, and the root body.
type Tree = (Vec<Body>, Vec<Joint>, Option<usize>);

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

    let (mut link_names, body_index) = body_names(spec)?;
    let base_dof = if root == Root::Floating { 3 } else { 0 };
    let (bodies, joints, root_body) = bodies(spec, &body_index, base_dof)?;
    let Some(root_body) = root_body else {
        return Err((vec![Step::Field("bodies")], ErrorKind::NoRoot));
    };
    let topological_order = topological_order(&bodies, root_body)?;
    if base_dof == 0 && joints.is_empty() {
        return Err((vec![Step::Field("bodies")], ErrorKind::NoCoordinates));
    }

    let points = points(spec, &mut link_names, &body_index)?;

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

/// Names: bodies and points share the URDF link namespace.
fn body_names(spec: &ModelSpec) -> Result<Names<'_>, Fail> {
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
    Ok((link_names, body_index))
}

/// The bodies in file order, with their attachments; the revolute joints
/// in coordinate order; the root body, if there is one.
fn bodies(
    spec: &ModelSpec,
    body_index: &HashMap<&str, usize>,
    base_dof: usize,
) -> Result<Tree, Fail> {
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
    Ok((bodies, joints, root_body))
}

/// The named points: names checked against the links, bodies resolved.
fn points<'s>(
    spec: &'s ModelSpec,
    link_names: &mut HashSet<&'s str>,
    body_index: &HashMap<&str, usize>,
) -> Result<Vec<Point>, Fail> {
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
    Ok(points)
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
