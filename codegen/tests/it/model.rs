//! Model-file validation (SPEC.md §3): one test per error class.
//!
//! Every test starts from the real `models/cat7.ron` text, makes one
//! deliberate edit, and checks the `ModelError`: its kind, its field path, its
//! `line:column` (computed from the edited text, so it must point at the
//! offending text), and its Display text (file, line:column, field).

use catland_codegen::Model;
use catland_codegen::model::{ErrorKind, ModelError};
use catland_codegen::span::Position;

const CAT7: &str = include_str!("../../../models/cat7.ron");
const HOPPER3: &str = include_str!("../../../models/hopper3.ron");
const PENDULUM2: &str = include_str!("../../../models/pendulum2.ron");
const FILE: &str = "cat7.ron";

/// An edited copy of cat7 and where the edit starts.
struct Edited {
    src: String,
    /// Byte offset of the replacement text in `src`.
    offset: usize,
}

impl Edited {
    /// The 1-based line and (char) column of `needle`, searched from the edit.
    fn position_of(&self, needle: &str) -> Position {
        let start = self.src[self.offset..]
            .find(needle)
            .map(|i| self.offset + i)
            .unwrap_or_else(|| panic!("`{needle}` not found after the edit"));
        position_at(&self.src, start)
    }

    /// The line on which the edit starts.
    fn line(&self) -> usize {
        position_at(&self.src, self.offset).line
    }
}

fn position_at(src: &str, byte: usize) -> Position {
    let before = &src[..byte];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    Position { line, column }
}

/// Replaces the first `old` after the first `anchor` (the empty anchor is
/// the start of the file) with `new`; `old` must occur there.
fn edit_after(anchor: &str, old: &str, new: &str) -> Edited {
    let a = CAT7
        .find(anchor)
        .unwrap_or_else(|| panic!("anchor `{anchor}` not in cat7.ron"));
    let at = CAT7[a..]
        .find(old)
        .map(|i| a + i)
        .unwrap_or_else(|| panic!("`{old}` not found after `{anchor}`"));
    let mut src = String::with_capacity(CAT7.len() + new.len());
    src.push_str(&CAT7[..at]);
    src.push_str(new);
    src.push_str(&CAT7[at + old.len()..]);
    Edited { src, offset: at }
}

/// Replaces `old`, which must occur exactly once in cat7, with `new`.
fn edit_unique(old: &str, new: &str) -> Edited {
    assert_eq!(
        CAT7.matches(old).count(),
        1,
        "`{old}` must occur exactly once in cat7.ron"
    );
    edit_after("", old, new)
}

fn parse_err(e: &Edited) -> ModelError {
    match Model::parse(&e.src, FILE) {
        Ok(_) => panic!("the edited model parsed, but it should not have"),
        Err(err) => err,
    }
}

/// Checks file, field, position and that Display names all three.
fn check_located(err: &ModelError, field: &str, at: Position) {
    assert_eq!(err.file, FILE, "{err}");
    assert_eq!(err.field, field, "{err}");
    assert_eq!(err.position, Some(at), "{err}");
    let text = err.to_string();
    let prefix = format!("{FILE}:{}:{}: ", at.line, at.column);
    assert!(
        text.starts_with(&prefix),
        "`{text}` should start with `{prefix}`"
    );
    assert!(
        text.contains(&format!("`{field}`")),
        "`{text}` should name the field `{field}`"
    );
}

fn body(model: &Model, name: &str) -> usize {
    model
        .bodies
        .iter()
        .position(|b| b.name == name)
        .unwrap_or_else(|| panic!("no body {name}"))
}

#[test]
fn shipped_models_parse() {
    for (src, file) in [
        (CAT7, "cat7.ron"),
        (HOPPER3, "hopper3.ron"),
        (PENDULUM2, "pendulum2.ron"),
    ] {
        if let Err(e) = Model::parse(src, file) {
            panic!("{file} does not parse: {e}");
        }
    }
    let hopper = Model::parse(HOPPER3, "hopper3.ron").unwrap();
    assert_eq!(
        hopper.coordinate_names(),
        ["x", "y", "theta", "hip", "knee"]
    );
    let pendulum = Model::parse(PENDULUM2, "pendulum2.ron").unwrap();
    assert_eq!(pendulum.coordinate_names(), ["q1", "q2"]);
    assert_eq!(pendulum.dof(), 2);
}

#[test]
fn cat7_matches_the_spec() {
    let m = Model::parse(CAT7, FILE).unwrap();
    assert_eq!(m.name, "cat7");
    assert_eq!(m.bodies.len(), 8);
    assert!(
        (m.total_mass() - 2.865).abs() < 1e-12,
        "total mass {}",
        m.total_mass()
    );
    assert_eq!(
        m.coordinate_names(),
        ["x", "y", "theta", "qw", "qft", "qfs", "qbt", "qbs"]
    );
    assert_eq!(m.dof(), 8);
    assert_eq!(m.root_body(), body(&m, "chest"));
    assert_eq!(m.gravity, 9.81);
    // Degrees are converted to radians.
    let qw = &m.joints[0];
    assert!((qw.lower - (-30f64).to_radians()).abs() < 1e-15);
    assert!((qw.upper - 90f64.to_radians()).abs() < 1e-15);
    assert_eq!(
        (qw.max_speed, qw.max_torque, qw.kp, qw.kd),
        (6.2, 1.67, 1.2, 1.2)
    );
    assert_eq!(m.points.len(), 7);
    let names: Vec<&str> = m.points.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "rear_tip",
            "front_tip",
            "nose",
            "front_knee",
            "rear_knee",
            "rump",
            "tail_tip"
        ]
    );
    // Parents before children.
    let order = &m.topological_order;
    assert_eq!(order.len(), 8);
    let pos = |name: &str| order.iter().position(|&b| b == body(&m, name)).unwrap();
    assert!(pos("waist") < pos("hip"));
    assert!(pos("hip") < pos("tail"));
    assert!(pos("hip") < pos("back_thigh"));
    assert!(pos("back_thigh") < pos("back_shank"));
    assert!(pos("front_thigh") < pos("front_shank"));
}

#[test]
fn ron_syntax_error() {
    // A semicolon where a tuple needs a comma.
    let e = edit_unique("com: (0.137, 0.034)", "com: (0.137; 0.034)");
    let err = parse_err(&e);
    assert!(matches!(err.kind, ErrorKind::Syntax(_)), "{err:?}");
    let at = e.position_of(";");
    assert_eq!(err.position, Some(at), "{err}");
    assert_eq!(err.field, "bodies[0].com", "{err}");
    assert_eq!(err.file, FILE);
    let text = err.to_string();
    assert!(
        text.starts_with(&format!("{FILE}:{}:{}: ", at.line, at.column)),
        "{text}"
    );
}

#[test]
fn ron_syntax_error_unclosed_file() {
    // The last `)` removed: the error is at the end of the text.
    let src = CAT7.trim_end().strip_suffix(')').unwrap().to_string();
    let err = Model::parse(&src, FILE).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::Syntax(_)), "{err:?}");
    let pos = err.position.expect("a syntax error has a position");
    assert!(
        pos.line >= src.lines().count() - 1,
        "{err} should point at the end of the file"
    );
}

#[test]
fn unknown_field() {
    let e = edit_after("name: \"waist\"", "inertia:", "inertja:");
    let err = parse_err(&e);
    let ErrorKind::UnknownField { found, expected } = &err.kind else {
        panic!("{err:?}");
    };
    assert_eq!(found, "inertja");
    // What was expected is listed.
    assert!(expected.contains("`inertia`"), "{expected}");
    // The field path names the body (the waist is bodies[1]).
    assert_eq!(err.field, "bodies[1].inertja", "{err}");
    // ron points at the unknown key itself.
    let pos = err.position.expect("position");
    assert_eq!(pos.line, e.line(), "{err}");
    assert_eq!(pos, e.position_of("inertja"), "{err}");
    let text = err.to_string();
    assert!(
        text.starts_with(&format!("{FILE}:{}:{}: ", pos.line, pos.column)),
        "{text}"
    );
    assert!(text.contains("inertja"), "{text}");
}

#[test]
fn missing_field() {
    // The waist loses its inertia line.
    let e = edit_unique("inertia: 2e-5, // Table 1 (Iwa_x)\n", "");
    let err = parse_err(&e);
    assert_eq!(
        err.kind,
        ErrorKind::MissingField("inertia".into()),
        "{err:?}"
    );
    assert_eq!(err.field, "bodies[1].inertia", "{err}");
    // ron reports it where the struct ends: the `)` closing the waist body.
    let pos = err.position.expect("position");
    let waist = e.src.find("name: \"waist\"").unwrap();
    let close = waist + e.src[waist..].find("\n        ),").unwrap() + "\n        ".len();
    assert_eq!(pos, position_at(&e.src, close), "{err}");
    let text = err.to_string();
    assert!(
        text.starts_with(&format!("{FILE}:{}:{}: ", pos.line, pos.column)),
        "{text}"
    );
    assert!(text.contains("inertia"), "{text}");
}

#[test]
fn unknown_parent() {
    let e = edit_unique("parent: \"front_thigh\"", "parent: \"front_thig\"");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::UnknownBody("front_thig".into()));
    check_located(&err, "bodies[5].joint.parent", e.position_of("parent"));
    assert!(err.to_string().contains("front_thig"));
}

#[test]
fn own_parent() {
    let e = edit_after(
        "name: \"qbs\"",
        "parent: \"back_thigh\"",
        "parent: \"back_shank\"",
    );
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::OwnParent);
    check_located(&err, "bodies[7].joint.parent", e.position_of("parent"));
}

#[test]
fn cycle_of_parents() {
    // front_thigh ↔ front_shank: each the other's parent.
    let e = edit_after(
        "name: \"qft\"",
        "parent: \"chest\"",
        "parent: \"front_shank\"",
    );
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::Cycle("front_thigh".into()));
    check_located(&err, "bodies[4].joint.parent", e.position_of("parent"));
    assert!(err.to_string().contains("cycle"), "{err}");
}

#[test]
fn two_roots() {
    // The hip loses its joint: a second body without a joint.
    let e = edit_unique(
        "joint: Fixed(parent: \"waist\", at: (0.0, 0.0)), // ours: hip frame = waist frame",
        "",
    );
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::TwoRoots("hip".into(), "chest".into()));
    let name = position_at(&e.src, e.src.find("name: \"hip\"").unwrap());
    check_located(&err, "bodies[2].name", name);
    let text = err.to_string();
    assert!(text.contains("hip") && text.contains("chest"), "{text}");
}

#[test]
fn no_root() {
    // The chest, the only root, gets a joint.
    let e = edit_unique(
        "com: (0.137, 0.034),",
        "com: (0.137, 0.034), joint: Fixed(parent: \"hip\", at: (0.0, 0.0)),",
    );
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::NoRoot);
    let bodies = position_at(&e.src, e.src.find("bodies:").unwrap());
    check_located(&err, "bodies", bodies);
}

#[test]
fn duplicate_body_name() {
    let e = edit_unique("name: \"tail\"", "name: \"hip\"");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::Duplicate("hip".into()));
    check_located(&err, "bodies[3].name", e.position_of("name"));
}

#[test]
fn point_name_clashes_with_body_name() {
    // Bodies and points share one namespace (URDF links).
    let e = edit_unique("name: \"nose\"", "name: \"chest\"");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::Duplicate("chest".into()));
    check_located(&err, "points[2].name", e.position_of("name"));
}

#[test]
fn duplicate_joint_name() {
    let e = edit_unique("name: \"qfs\"", "name: \"qft\"");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::Duplicate("qft".into()));
    check_located(&err, "bodies[5].joint.name", e.position_of("name"));
}

#[test]
fn non_positive_mass() {
    for bad in ["0.0", "-0.057"] {
        let e = edit_unique("mass: 0.057", &format!("mass: {bad}"));
        let err = parse_err(&e);
        assert_eq!(err.kind, ErrorKind::NotPositive(bad.parse().unwrap()));
        check_located(&err, "bodies[1].mass", e.position_of("mass"));
        assert!(err.to_string().contains("positive"), "{err}");
    }
}

#[test]
fn non_positive_inertia() {
    for bad in ["0.0", "-2e-5"] {
        let e = edit_unique("inertia: 2e-5", &format!("inertia: {bad}"));
        let err = parse_err(&e);
        assert_eq!(err.kind, ErrorKind::NotPositive(bad.parse().unwrap()));
        check_located(&err, "bodies[1].inertia", e.position_of("inertia"));
    }
}

#[test]
fn non_finite_numbers() {
    // RON accepts `inf`, `-inf` and `NaN` as f64 literals; validation must not.
    for bad in ["inf", "-inf", "NaN"] {
        let e = edit_unique("mass: 1.68", &format!("mass: {bad}"));
        let err = parse_err(&e);
        let ErrorKind::NonFinite(v) = err.kind else {
            panic!("{bad}: {err:?}");
        };
        assert!(!v.is_finite(), "{bad}: {v}");
        assert_eq!(v.is_nan(), bad == "NaN");
        check_located(&err, "bodies[0].mass", e.position_of("mass"));
        assert!(err.to_string().contains("finite"), "{err}");
    }
    // Also in a position pair and in an angle.
    let e = edit_unique("com: (0.137, 0.034)", "com: (0.137, inf)");
    let err = parse_err(&e);
    assert!(matches!(err.kind, ErrorKind::NonFinite(v) if v == f64::INFINITY));
    check_located(&err, "bodies[0].com", e.position_of("com"));
    let e = edit_after("name: \"qbs\"", "upper: Deg(10.0)", "upper: Deg(NaN)");
    let err = parse_err(&e);
    assert!(
        matches!(err.kind, ErrorKind::NonFinite(v) if v.is_nan()),
        "{err:?}"
    );
    check_located(&err, "bodies[7].joint.limits.upper", e.position_of("upper"));
}

#[test]
fn non_finite_gravity() {
    let e = edit_unique("gravity: 9.81", "gravity: -inf");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::NonFinite(f64::NEG_INFINITY));
    check_located(&err, "gravity", e.position_of("gravity"));
}

#[test]
fn lower_limit_above_upper() {
    let e = edit_unique(
        "limits: (lower: Deg(-30.0), upper: Deg(90.0))",
        "limits: (lower: Deg(100.0), upper: Deg(90.0))",
    );
    let err = parse_err(&e);
    assert_eq!(
        err.kind,
        ErrorKind::LimitOrder {
            lower: 100f64.to_radians(),
            upper: 90f64.to_radians()
        }
    );
    check_located(&err, "bodies[1].joint.limits", e.position_of("limits"));
    assert!(err.to_string().contains("lower limit"), "{err}");
}

#[test]
fn equal_limits_are_allowed() {
    let e = edit_unique(
        "limits: (lower: Deg(-30.0), upper: Deg(90.0))",
        "limits: (lower: Rad(0.5), upper: Rad(0.5))",
    );
    let m = Model::parse(&e.src, FILE).unwrap();
    assert_eq!((m.joints[0].lower, m.joints[0].upper), (0.5, 0.5));
}

#[test]
fn point_on_unknown_body() {
    let e = edit_unique("body: \"tail\"", "body: \"tale\"");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::UnknownBody("tale".into()));
    check_located(&err, "points[6].body", e.position_of("body"));
    assert!(err.to_string().contains("tale"));
}

#[test]
fn max_speed_not_positive() {
    for bad in ["0.0", "-6.2"] {
        let e = edit_after(
            "name: \"qfs\"",
            "max_speed: 6.2",
            &format!("max_speed: {bad}"),
        );
        let err = parse_err(&e);
        assert_eq!(err.kind, ErrorKind::NotPositive(bad.parse().unwrap()));
        check_located(
            &err,
            "bodies[5].joint.motor.max_speed",
            e.position_of("max_speed"),
        );
    }
}

#[test]
fn max_torque_not_positive() {
    for bad in ["0.0", "-1.67"] {
        let e = edit_after(
            "name: \"qbs\"",
            "max_torque: 1.67",
            &format!("max_torque: {bad}"),
        );
        let err = parse_err(&e);
        assert_eq!(err.kind, ErrorKind::NotPositive(bad.parse().unwrap()));
        check_located(
            &err,
            "bodies[7].joint.motor.max_torque",
            e.position_of("max_torque"),
        );
    }
}

#[test]
fn reserved_names() {
    // A body named like a URDF base link.
    for reserved in ["world", "base_x", "base_y"] {
        let e = edit_unique("name: \"tail\"", &format!("name: \"{reserved}\""));
        let err = parse_err(&e);
        assert_eq!(err.kind, ErrorKind::Reserved(reserved.into()));
        check_located(&err, "bodies[3].name", e.position_of("name"));
        assert!(err.to_string().contains("reserved"), "{err}");
    }
    // A joint named like a floating-base coordinate.
    for reserved in ["x", "y", "theta"] {
        let e = edit_unique("name: \"qw\"", &format!("name: \"{reserved}\""));
        let err = parse_err(&e);
        assert_eq!(err.kind, ErrorKind::Reserved(reserved.into()));
        check_located(&err, "bodies[1].joint.name", e.position_of("name"));
    }
    // A point named like the centre of mass (its functions would clash).
    let e = edit_unique("name: \"nose\"", "name: \"com\"");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::Reserved("com".into()));
    check_located(&err, "points[2].name", e.position_of("name"));
}

#[test]
fn base_coordinate_names_are_free_on_a_fixed_base() {
    let src = PENDULUM2.replace("name: \"q1\"", "name: \"x\"");
    let m = Model::parse(&src, "pendulum2.ron").unwrap();
    assert_eq!(m.coordinate_names(), ["x", "q2"]);
}

#[test]
fn bad_identifier() {
    let e = edit_unique("name: \"front_shank\"", "name: \"front shank\"");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::BadName("front shank".into()));
    check_located(&err, "bodies[5].name", e.position_of("name"));
}

#[test]
fn load_reports_missing_file() {
    let err = Model::load(std::path::Path::new("/nonexistent/dir/cat9.ron")).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::Io(_)), "{err:?}");
    assert_eq!(err.position, None);
    assert!(
        err.to_string().starts_with("/nonexistent/dir/cat9.ron: "),
        "{err}"
    );
}

#[test]
fn a_body_below_a_cycle_reports_the_cycle_itself() {
    // front_thigh ↔ front_shank form a cycle; the tail hangs below it. The
    // first unplaced body in file order is the tail (bodies[3]), but the
    // error names a body on the cycle.
    let e = edit_after(
        "name: \"qft\"",
        "parent: \"chest\"",
        "parent: \"front_shank\"",
    );
    let src = e.src.replace(
        "joint: Fixed(parent: \"hip\", at: (-0.146, 0.0))",
        "joint: Fixed(parent: \"front_shank\", at: (-0.146, 0.0))",
    );
    let err = Model::parse(&src, FILE).unwrap_err();
    let ErrorKind::Cycle(name) = &err.kind else {
        panic!("{err:?}")
    };
    assert!(name == "front_thigh" || name == "front_shank", "{err}");
}

#[test]
fn numbers_out_of_range() {
    let e = edit_unique("mass: 1.68", "mass: 1e300");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::OutOfRange(1e300));
    check_located(&err, "bodies[0].mass", e.position_of("mass: 1e300"));
}

#[test]
fn negative_gravity() {
    let e = edit_unique("gravity: 9.81", "gravity: -9.81");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::Negative(-9.81));
    check_located(&err, "gravity", e.position_of("gravity"));
}

#[test]
fn names_need_a_letter_and_model_names_lower_case() {
    let e = edit_unique("name: \"tail\"", "name: \"_\"");
    assert_eq!(parse_err(&e).kind, ErrorKind::BadName("_".into()));
    let e = edit_unique("name: \"cat7\"", "name: \"Cat7\"");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::BadModelName("Cat7".into()));
    check_located(&err, "name", e.position_of("name: \"Cat7\""));
}

#[test]
fn joint_names_the_urdf_export_uses_are_reserved() {
    // The tail is welded: the URDF has a joint `tail_weld`.
    let e = edit_unique("name: \"qbs\"", "name: \"tail_weld\"");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::Reserved("tail_weld".into()));
    check_located(
        &err,
        "bodies[7].joint.name",
        e.position_of("name: \"tail_weld\""),
    );
    let e = edit_unique("name: \"qw\"", "name: \"nose_point\"");
    assert_eq!(parse_err(&e).kind, ErrorKind::Reserved("nose_point".into()));
}

#[test]
fn positions_survive_a_ron_attribute() {
    let src = format!(
        "#![enable(implicit_some)]\n{}",
        CAT7.replace("mass: 0.632", "mass: -0.632")
    );
    let err = Model::parse(&src, FILE).unwrap_err();
    assert_eq!(err.field, "bodies[2].mass");
    let line = src
        .lines()
        .position(|l| l.contains("mass: -0.632"))
        .unwrap()
        + 1;
    assert_eq!(err.position.map(|p| p.line), Some(line), "{err}");
}

#[test]
fn link_axes_are_normalised_and_default_to_x() {
    let m = Model::parse(CAT7, FILE).unwrap();
    assert_eq!(m.bodies[body(&m, "chest")].axis, [1.0, 0.0]);
    assert_eq!(m.bodies[body(&m, "tail")].axis, [0.0, 1.0]);
    assert_eq!(m.bodies[body(&m, "back_shank")].axis, [0.0, -1.0]);
    let e = edit_unique("axis: (0.0, 1.0)", "axis: (3.0, 4.0)");
    let m = Model::parse(&e.src, FILE).unwrap();
    assert_eq!(m.bodies[body(&m, "tail")].axis, [0.6, 0.8]);
    // Absent: (1, 0).
    let e = edit_unique("axis: (0.0, 1.0), // ours: along the upright tail", "");
    let m = Model::parse(&e.src, FILE).unwrap();
    assert_eq!(m.bodies[body(&m, "tail")].axis, [1.0, 0.0]);
}

#[test]
fn zero_or_non_finite_axis() {
    let e = edit_unique("axis: (0.0, 1.0)", "axis: (0.0, 0.0)");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::ZeroAxis(0.0, 0.0));
    check_located(&err, "bodies[3].axis", e.position_of("axis"));
    assert!(err.to_string().contains("non-zero direction"), "{err}");
    let e = edit_unique("axis: (0.0, 1.0)", "axis: (NaN, 1.0)");
    let err = parse_err(&e);
    assert!(
        matches!(err.kind, ErrorKind::NonFinite(v) if v.is_nan()),
        "{err:?}"
    );
    check_located(&err, "bodies[3].axis", e.position_of("axis"));
    // Tiny but non-zero is a direction.
    let e = edit_unique("axis: (0.0, 1.0)", "axis: (0.0, 1e-300)");
    let m = Model::parse(&e.src, FILE).unwrap();
    assert_eq!(m.bodies[body(&m, "tail")].axis, [0.0, 1.0]);
}

#[test]
fn control_delay_positive_with_the_paper_default() {
    assert_eq!(Model::parse(CAT7, FILE).unwrap().control_delay, 0.01);
    assert_eq!(
        Model::parse(HOPPER3, "hopper3.ron").unwrap().control_delay,
        0.01
    );
    let e = edit_unique("control_delay: 0.01", "control_delay: 0.02");
    assert_eq!(Model::parse(&e.src, FILE).unwrap().control_delay, 0.02);
    for bad in ["0.0", "-0.01"] {
        let e = edit_unique("control_delay: 0.01", &format!("control_delay: {bad}"));
        let err = parse_err(&e);
        assert_eq!(err.kind, ErrorKind::NotPositive(bad.parse().unwrap()));
        check_located(&err, "control_delay", e.position_of("control_delay"));
    }
    let e = edit_unique("control_delay: 0.01", "control_delay: inf");
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::NonFinite(f64::INFINITY));
    check_located(&err, "control_delay", e.position_of("control_delay"));
}

#[test]
fn armature_defaults_to_zero_and_is_read() {
    let m = Model::parse(CAT7, FILE).unwrap();
    assert!(m.joints.iter().all(|j| j.armature == 0.0));
    let e = edit_after(
        "name: \"qfs\"",
        "servo: (kp: 1.2, kd: 1.2),",
        "servo: (kp: 1.2, kd: 1.2), armature: 4e-4,",
    );
    let m = Model::parse(&e.src, FILE).unwrap();
    let armature: Vec<f64> = m.joints.iter().map(|j| j.armature).collect();
    assert_eq!(armature, [0.0, 0.0, 4e-4, 0.0, 0.0]);
}

#[test]
fn negative_armature() {
    let e = edit_after(
        "name: \"qbt\"",
        "servo: (kp: 1.2, kd: 1.2),",
        "servo: (kp: 1.2, kd: 1.2), armature: -1e-4,",
    );
    let err = parse_err(&e);
    assert_eq!(err.kind, ErrorKind::Negative(-1e-4));
    check_located(&err, "bodies[6].joint.armature", e.position_of("armature"));
    assert!(
        err.to_string()
            .ends_with("expected a number ≥ 0, found -0.0001"),
        "{err}"
    );
}

#[test]
fn armature_must_be_finite_and_in_range() {
    for (bad, want) in [
        ("inf", ErrorKind::NonFinite(f64::INFINITY)),
        ("1e13", ErrorKind::OutOfRange(1e13)),
    ] {
        let e = edit_after(
            "name: \"qw\"",
            "servo: (kp: 1.2, kd: 1.2),",
            &format!("servo: (kp: 1.2, kd: 1.2), armature: {bad},"),
        );
        let err = parse_err(&e);
        assert_eq!(err.kind, want);
        check_located(&err, "bodies[1].joint.armature", e.position_of("armature"));
    }
    // NaN is neither ≥ 0 nor < 0: it must be caught as non-finite.
    let e = edit_after(
        "name: \"qw\"",
        "servo: (kp: 1.2, kd: 1.2),",
        "servo: (kp: 1.2, kd: 1.2), armature: NaN,",
    );
    assert!(matches!(parse_err(&e).kind, ErrorKind::NonFinite(v) if v.is_nan()));
}
