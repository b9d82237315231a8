//! The `land` binary, driven as a user would (SPEC.md §3, §4, §9).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Output;

use super::common::{MANIFEST_DIR, csv, land};
use catland::cli::report::dynamics_report;
use catland::cli::state::State;
use catland::models::{self, cat7};
use serde_json::Value;

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).expect("stdout is UTF-8")
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).expect("stderr is UTF-8")
}

/// Exit 0, nothing alarming on stderr; returns stdout.
fn ok(args: &[&str]) -> String {
    let o = land(args);
    assert!(
        o.status.success(),
        "land {args:?} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        o.status,
        stdout(&o),
        stderr(&o)
    );
    stdout(&o)
}

/// Non-zero exit, a user-facing error and no panic; returns stderr.
fn fails(args: &[&str]) -> String {
    let o = land(args);
    let err = stderr(&o);
    assert!(
        !o.status.success(),
        "land {args:?} should fail but exited 0:\nstdout:\n{}\nstderr:\n{err}",
        stdout(&o)
    );
    assert!(
        o.status.code().is_some(),
        "land {args:?} died from a signal"
    );
    assert!(!err.contains("panicked"), "land {args:?} panicked:\n{err}");
    assert!(
        !err.contains("backtrace"),
        "land {args:?} printed a backtrace:\n{err}"
    );
    assert!(
        err.contains("error"),
        "land {args:?}: no error message:\n{err}"
    );
    err
}

/// A scratch directory removed on drop (std only; no temp-dir crate).
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("catland-cli-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create scratch dir");
        Scratch(dir)
    }

    fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).expect("write scratch file");
        p
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("UTF-8 temp path")
}

fn cat7_source() -> String {
    std::fs::read_to_string(Path::new(MANIFEST_DIR).join("models/cat7.ron"))
        .expect("read models/cat7.ron")
}

/// Replaces the first occurrence of `from` by `to`; returns the text and the
/// 1-based line of the change.
fn break_once(src: &str, from: &str, to: &str) -> (String, usize) {
    let at = src
        .find(from)
        .unwrap_or_else(|| panic!("`{from}` not in models/cat7.ron"));
    let line = src[..at].matches('\n').count() + 1;
    (src.replacen(from, to, 1), line)
}

/// `FILE:LINE:COL` positions in an error message.
fn positions(err: &str, file: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut rest = err;
    while let Some(i) = rest.find(file) {
        rest = &rest[i + file.len()..];
        let mut parts = rest.splitn(3, ':');
        let _ = parts.next(); // "" before the first ':'
        let line = parts.next().and_then(|s| s.parse().ok());
        let col = parts.next().and_then(|s| {
            let digits: String = s.chars().take_while(|c| c.is_ascii_digit()).collect();
            digits.parse().ok()
        });
        if let (true, Some(l), Some(c)) = (rest.starts_with(':'), line, col) {
            out.push((l, c));
        }
    }
    out
}

/// The largest magnitude of the numbers in `v`.
fn max_abs(v: &Value) -> f64 {
    match v {
        Value::Number(n) => n.as_f64().unwrap().abs(),
        Value::Array(a) => a.iter().map(max_abs).fold(0.0, f64::max),
        Value::Object(o) => o.values().map(max_abs).fold(0.0, f64::max),
        _ => 0.0,
    }
}

/// Numbers within 1e-12 relative, everything else equal, object keys
/// identical. Entries of an array (a vector or matrix) are compared relative
/// to the array's largest entry, so that an entry that is zero up to
/// cancellation is not held to 1e-12 of itself.
fn assert_json_close(path: &str, a: &Value, b: &Value) {
    close_within(path, a, b, 0.0)
}

fn close_within(path: &str, a: &Value, b: &Value, scale: f64) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(scale),
                "{path}: {x} vs {y} (|Δ| = {:e}, scale {scale:e})",
                (x - y).abs()
            );
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}: lengths");
            let scale = scale.max(max_abs(a)).max(max_abs(b));
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                close_within(&format!("{path}[{i}]"), u, v, scale);
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            let kx: Vec<&String> = x.keys().collect();
            let ky: Vec<&String> = y.keys().collect();
            assert_eq!(kx, ky, "{path}: keys");
            for (k, u) in x {
                close_within(&format!("{path}.{k}"), u, &y[k], scale);
            }
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

fn keys(v: &Value) -> BTreeSet<&str> {
    v.as_object()
        .expect("a JSON object")
        .keys()
        .map(|k| k.as_str())
        .collect()
}

fn parse_line(line: &str) -> Value {
    serde_json::from_str(line).unwrap_or_else(|e| panic!("not JSON ({e}): {line}"))
}

/// A cat7 state with every coordinate nonzero (negative ones included).
const Q: [f64; 8] = [0.05, 0.4, 0.3, 0.2, 0.5, 0.9, -0.4, -0.7];
const QD: [f64; 8] = [1.0, -0.5, 0.7, 2.0, -1.5, 1.8, 1.2, -2.2];

// ---------------------------------------------------------------------------
// check
// ---------------------------------------------------------------------------

#[test]
fn check_prints_the_summary() {
    let out = ok(&["check", "models/cat7.ron"]);
    for needle in [
        "cat7",
        "8 bodies",
        "8 dof",
        "coordinates: x, y, theta, qw, qft, qfs, qbt, qbs",
        "total mass 2.8650 kg",
        "models/cat7.ron: ok",
    ] {
        assert!(out.contains(needle), "`{needle}` missing from:\n{out}");
    }
    for body in cat7::INFO.bodies {
        assert!(out.contains(body.name), "body `{}` missing", body.name);
    }
    // Operation counts: one row per generated function, matching the counts
    // the generated code records in INFO.
    for f in cat7::INFO.functions {
        let o = f.operations;
        let want = [o.adds, o.muls, o.negs, o.trig];
        let row = out
            .lines()
            .find(|l| l.split_whitespace().next() == Some(f.name))
            .unwrap_or_else(|| panic!("no operation-count row for `{}`:\n{out}", f.name));
        let got: Vec<usize> = row
            .split_whitespace()
            .skip(1)
            .map(|n| n.parse().expect("a count"))
            .collect();
        assert_eq!(got, want, "operation counts of `{}`", f.name);
    }
}

#[test]
fn check_rejects_an_unknown_parent_with_its_position_and_field() {
    let dir = Scratch::new("parent");
    let (text, line) = break_once(
        &cat7_source(),
        "parent: \"front_thigh\"",
        "parent: \"front_thing\"",
    );
    let file = dir.write("cat7.ron", &text);
    let err = fails(&["check", path_str(&file)]);
    let col = text.lines().nth(line - 1).unwrap().find("parent").unwrap() + 1;
    assert!(
        positions(&err, path_str(&file)).contains(&(line, col)),
        "expected {}:{line}:{col} in:\n{err}",
        file.display()
    );
    assert!(
        err.contains(".joint.parent"),
        "the field is not named:\n{err}"
    );
    assert!(
        err.contains("front_thing"),
        "the bad value is not named:\n{err}"
    );
}

#[test]
fn check_rejects_a_ron_syntax_error_with_its_position() {
    let dir = Scratch::new("syntax");
    // Drop the comma after the chest's mass.
    let (text, line) = break_once(&cat7_source(), "mass: 1.68,", "mass: 1.68");
    let file = dir.write("cat7.ron", &text);
    let err = fails(&["check", path_str(&file)]);
    let found = positions(&err, path_str(&file));
    // The parser notices at the next token: the same or the following line.
    assert!(
        found
            .iter()
            .any(|&(l, c)| (l == line || l == line + 1) && c >= 1),
        "expected {}:{line}|{}:COL in:\n{err}",
        file.display(),
        line + 1
    );
}

#[test]
fn check_rejects_missing_unknown_and_invalid_fields() {
    let src = cat7_source();
    let dir = Scratch::new("fields");
    // (what, from, to, words the message must contain)
    let cases: &[(&str, &str, &str, &[&str])] = &[
        (
            "unknown field",
            "inertia: 8.4e-3,",
            "inertial: 8.4e-3,",
            &["inertial"],
        ),
        ("missing field", "inertia: 8.4e-3,", "", &["inertia"]),
        (
            "negative mass",
            "mass: 0.632,",
            "mass: -0.632,",
            &[".mass", "positive"],
        ),
        (
            "limits reversed",
            "lower: Deg(-30.0), upper: Deg(90.0)",
            "lower: Deg(90.0), upper: Deg(-30.0)",
            &["limits"],
        ),
        (
            "unknown point body",
            "body: \"back_shank\"",
            "body: \"back_shin\"",
            &["points[", ".body", "back_shin"],
        ),
        (
            "zero speed",
            "max_speed: 6.2,",
            "max_speed: 0.0,",
            &["max_speed"],
        ),
    ];
    for (i, (what, from, to, words)) in cases.iter().enumerate() {
        let (text, _) = break_once(&src, from, to);
        let file = dir.write(&format!("case{i}/cat7.ron").replace('/', "_"), &text);
        // The file stem must be the model name only after validation passes;
        // these files never get that far.
        let err = fails(&["check", path_str(&file)]);
        assert!(
            err.contains(path_str(&file)),
            "{what}: the file is not named:\n{err}"
        );
        assert!(
            !positions(&err, path_str(&file)).is_empty(),
            "{what}: no line:col in:\n{err}"
        );
        for w in *words {
            assert!(err.contains(w), "{what}: `{w}` missing from:\n{err}");
        }
    }
}

#[test]
fn check_rejects_a_missing_file_and_a_misnamed_one() {
    let err = fails(&["check", "models/no_such_model.ron"]);
    assert!(err.contains("no_such_model.ron"), "{err}");
    let dir = Scratch::new("misnamed");
    let file = dir.write("kitten.ron", &cat7_source());
    let err = fails(&["check", path_str(&file)]);
    assert!(err.contains("name") && err.contains("kitten"), "{err}");
}

// ---------------------------------------------------------------------------
// dynamics
// ---------------------------------------------------------------------------

const REPORT_KEYS: [&str; 13] = [
    "coordinates",
    "q",
    "qd",
    "mass_matrix",
    "d_eom",
    "points",
    "com",
    "linear_momentum_rows",
    "angular_momentum_row",
    "kinetic_energy",
    "potential_energy",
    "qdd",
    "lambda",
];

fn dynamics_json(args: &[&str]) -> Value {
    let out = ok(args);
    let lines: Vec<&str> = out.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one JSON object expected, got:\n{out}");
    parse_line(lines[0])
}

fn check_report_shape(v: &Value, coordinates: &[&str], points: &[&str]) {
    let n = coordinates.len();
    assert_eq!(keys(v), REPORT_KEYS.into_iter().collect(), "top-level keys");
    let names: Vec<&str> = v["coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert_eq!(names, coordinates);
    let rows = |key: &Value, r: usize| {
        let a = key.as_array().expect("rows");
        assert_eq!(a.len(), r);
        for row in a {
            assert_eq!(row.as_array().expect("a row").len(), n);
        }
    };
    rows(&v["mass_matrix"], n);
    rows(&v["linear_momentum_rows"], 2);
    assert_eq!(v["q"].as_array().unwrap().len(), n);
    assert_eq!(v["qd"].as_array().unwrap().len(), n);
    assert_eq!(v["d_eom"].as_array().unwrap().len(), n);
    assert_eq!(v["qdd"].as_array().unwrap().len(), n);
    assert!(v["lambda"].is_object());
    assert_eq!(v["angular_momentum_row"].as_array().unwrap().len(), n);
    assert!(v["kinetic_energy"].is_number() && v["potential_energy"].is_number());
    assert_eq!(
        keys(&v["points"]),
        points.iter().copied().collect(),
        "point names"
    );
    let point_keys: BTreeSet<&str> = ["position", "jacobian", "jdot_qd"].into_iter().collect();
    for p in v["points"].as_object().unwrap().values().chain([&v["com"]]) {
        assert_eq!(keys(p), point_keys);
        assert_eq!(p["position"].as_array().unwrap().len(), 2);
        assert_eq!(p["jdot_qd"].as_array().unwrap().len(), 2);
        rows(&p["jacobian"], 2);
    }
}

fn cat7_points() -> Vec<&'static str> {
    cat7::INFO.points.iter().map(|p| p.name).collect()
}

#[test]
fn dynamics_prints_the_report_as_json_with_exactly_the_documented_keys() {
    let (q, qd) = (csv(&Q), csv(&QD));
    let v = dynamics_json(&[
        "dynamics",
        "--model",
        "cat7",
        &format!("--q={q}"),
        &format!("--qd={qd}"),
    ]);
    check_report_shape(&v, cat7::INFO.coordinates, &cat7_points());
    // The numbers are those of the library's report for the generated model.
    let model = catland::generated_model("cat7").unwrap();
    let state = State {
        q: Q.to_vec(),
        qd: QD.to_vec(),
    };
    let want = serde_json::to_value(dynamics_report(model.as_ref(), &state).unwrap()).unwrap();
    assert_json_close("report", &v, &want);
    // The default model is cat7, and --qd defaults to zeros.
    let d = dynamics_json(&["dynamics", &format!("--q={q}")]);
    assert_eq!(d["qd"], serde_json::json!(vec![0.0; 8]));
    assert_json_close("mass_matrix", &d["mass_matrix"], &v["mass_matrix"]);
    assert_eq!(d["kinetic_energy"].as_f64(), Some(0.0));
}

#[test]
fn dynamics_generated_and_interpreted_agree() {
    let (q, qd) = (csv(&Q), csv(&QD));
    let generated = dynamics_json(&[
        "dynamics",
        "--model",
        "cat7",
        &format!("--q={q}"),
        &format!("--qd={qd}"),
    ]);
    let interpreted = dynamics_json(&[
        "dynamics",
        "--file",
        "models/cat7.ron",
        "--interpreted",
        &format!("--q={q}"),
        &format!("--qd={qd}"),
    ]);
    check_report_shape(&interpreted, cat7::INFO.coordinates, &cat7_points());
    assert_json_close("report", &interpreted, &generated);
}

#[test]
fn dynamics_file_needs_interpreted() {
    let err = fails(&[
        "dynamics",
        "--file",
        "models/cat7.ron",
        "--q=0,0,0,0,0,0,0,0",
    ]);
    assert!(err.contains("--interpreted"), "{err}");
}

#[test]
fn dynamics_batch_prints_one_line_per_state() {
    let dir = Scratch::new("states");
    let states: Vec<(Vec<f64>, Vec<f64>)> = (0..4)
        .map(|k| {
            let k = k as f64;
            (
                Q.iter().map(|x| x * (1.0 - 0.3 * k)).collect(),
                QD.iter().map(|x| x + 0.25 * k).collect(),
            )
        })
        .collect();
    let mut text = String::new();
    for (i, (q, qd)) in states.iter().enumerate() {
        text.push_str(&serde_json::json!({"q": q, "qd": qd}).to_string());
        text.push('\n');
        if i == 1 {
            text.push('\n'); // blank lines are skipped
        }
    }
    let file = dir.write("states.jsonl", &text);
    let out = ok(&["dynamics", "--model", "cat7", "--states", path_str(&file)]);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), states.len(), "one line per state:\n{out}");
    let model = catland::generated_model("cat7").unwrap();
    for (line, (q, qd)) in lines.iter().zip(&states) {
        let v = parse_line(line);
        check_report_shape(&v, cat7::INFO.coordinates, &cat7_points());
        let state = State {
            q: q.clone(),
            qd: qd.clone(),
        };
        let want = serde_json::to_value(dynamics_report(model.as_ref(), &state).unwrap()).unwrap();
        assert_json_close("batch report", &v, &want);
    }
    // The interpreter takes the same batch and agrees.
    let interp = ok(&[
        "dynamics",
        "--file",
        "models/cat7.ron",
        "--interpreted",
        "--states",
        path_str(&file),
    ]);
    let ilines: Vec<&str> = interp.lines().collect();
    assert_eq!(ilines.len(), lines.len());
    for (a, b) in ilines.iter().zip(&lines) {
        assert_json_close("batch interpreted", &parse_line(a), &parse_line(b));
    }
}

#[test]
fn dynamics_batch_errors_name_the_file_and_line() {
    let dir = Scratch::new("bad-states");
    let good = serde_json::json!({"q": Q, "qd": QD}).to_string();
    let short = serde_json::json!({"q": [0.0, 1.0], "qd": [0.0, 0.0]}).to_string();
    let file = dir.write("states.jsonl", &format!("{good}\n{short}\n{good}\n"));
    let err = fails(&["dynamics", "--states", path_str(&file)]);
    assert!(err.contains(&format!("{}:2", path_str(&file))), "{err}");
    assert!(err.contains("expected 8"), "{err}");
    let file = dir.write("garbage.jsonl", &format!("{good}\nnot json\n"));
    let err = fails(&["dynamics", "--states", path_str(&file)]);
    assert!(err.contains(&format!("{}:2", path_str(&file))), "{err}");
    let err = fails(&["dynamics", "--states", "no/such/states.jsonl"]);
    assert!(err.contains("no/such/states.jsonl"), "{err}");
}

#[test]
fn dynamics_rejects_a_wrong_length_and_non_finite_values() {
    let err = fails(&["dynamics", "--model", "cat7", "--q=0,0,0"]);
    assert!(
        err.contains("3 values") && err.contains("expected 8"),
        "{err}"
    );
    assert!(
        err.contains("x, y, theta, qw, qft, qfs, qbt, qbs"),
        "the coordinates are not listed:\n{err}"
    );
    let err = fails(&[
        "dynamics",
        "--model",
        "cat7",
        "--q=0,0,0,0,0,0,0,0",
        "--qd=1,2",
    ]);
    assert!(err.contains("qd") && err.contains("expected 8"), "{err}");
    let err = fails(&["dynamics", "--model", "cat7", "--q=0,0,0,0,0,0,0,inf"]);
    assert!(err.contains("finite") && err.contains("qbs"), "{err}");
    let err = fails(&[
        "dynamics",
        "--model",
        "cat7",
        "--q=0,0,0,0,0,0,0,0",
        "--qd=0,NaN,0,0,0,0,0,0",
    ]);
    assert!(err.contains("finite") && err.contains("qd[1]"), "{err}");
    let err = fails(&["dynamics", "--model", "cat7", "--q=0,zero,0,0,0,0,0,0"]);
    assert!(err.contains("zero"), "{err}");
}

#[test]
fn dynamics_accepts_negative_values_after_an_equals_sign() {
    let v = dynamics_json(&[
        "dynamics",
        "--q=-0.1,0.2,0.3,0.1,0.2,0.3,-0.2,-0.3",
        "--qd=-1,0,0,0,0,0,0,0",
    ]);
    assert_eq!(v["q"][0].as_f64(), Some(-0.1));
    assert_eq!(v["qd"][0].as_f64(), Some(-1.0));
}

#[test]
fn dynamics_accepts_negative_values_after_a_space() {
    let v = dynamics_json(&[
        "dynamics",
        "--q",
        "-0.1,0.2,0.3,0.1,0.2,0.3,-0.2,-0.3",
        "--qd",
        "-1,0,0,0,0,0,0,0",
    ]);
    assert_eq!(v["q"][0].as_f64(), Some(-0.1));
    assert_eq!(v["qd"][0].as_f64(), Some(-1.0));
}

// ---------------------------------------------------------------------------
// urdf
// ---------------------------------------------------------------------------

/// (name, type) of every `<joint …>` element, in document order.
fn urdf_joints(urdf: &str) -> Vec<(String, String)> {
    let attr = |tag: &str, name: &str| -> String {
        let key = format!("{name}=\"");
        let start = tag
            .find(&key)
            .unwrap_or_else(|| panic!("no {name} in {tag}"))
            + key.len();
        tag[start..start + tag[start..].find('"').unwrap()].to_string()
    };
    urdf.match_indices("<joint ")
        .map(|(i, _)| {
            let tag = &urdf[i..i + urdf[i..].find('>').unwrap()];
            (attr(tag, "name"), attr(tag, "type"))
        })
        .collect()
}

fn urdf_masses(urdf: &str) -> Vec<f64> {
    urdf.match_indices("<mass value=\"")
        .map(|(i, m)| {
            let s = &urdf[i + m.len()..];
            s[..s.find('"').unwrap()].parse().expect("a mass")
        })
        .collect()
}

#[test]
fn urdf_lists_joints_in_coordinate_order_with_the_cat_mass() {
    let urdf = ok(&["urdf", "--model", "cat7"]);
    assert!(urdf.trim_start().starts_with("<?xml"), "not XML:\n{urdf}");
    assert!(urdf.contains("<robot name=\"cat7\">") && urdf.trim_end().ends_with("</robot>"));
    let moving: Vec<String> = urdf_joints(&urdf)
        .into_iter()
        .filter(|(_, kind)| kind != "fixed")
        .map(|(name, _)| name)
        .collect();
    assert_eq!(
        moving,
        ["x", "y", "theta", "qw", "qft", "qfs", "qbt", "qbs"]
    );
    let total: f64 = urdf_masses(&urdf).iter().sum();
    assert!((total - 2.865).abs() < 1e-9, "link masses sum to {total}");
    // Every joint element is closed; every body is a link with its mass.
    assert_eq!(
        urdf.matches("<joint ").count(),
        urdf.matches("</joint>").count()
    );
    assert_eq!(urdf_masses(&urdf).len(), cat7::INFO.bodies.len());
    for b in cat7::INFO.bodies {
        assert!(
            urdf.contains(&format!("<link name=\"{}\">", b.name)),
            "no link for `{}`",
            b.name
        );
    }
}

#[test]
fn urdf_from_file_and_to_file_match_stdout() {
    let from_model = ok(&["urdf", "--model", "cat7"]);
    let from_file = ok(&["urdf", "--file", "models/cat7.ron"]);
    assert_eq!(from_file, from_model);
    let dir = Scratch::new("urdf");
    let out = dir.0.join("cat7.urdf");
    let printed = ok(&["urdf", "--model", "cat7", "--out", path_str(&out)]);
    assert!(
        printed.is_empty(),
        "--out should print nothing, printed:\n{printed}"
    );
    assert_eq!(
        std::fs::read_to_string(&out).expect("urdf written"),
        from_model
    );
}

// ---------------------------------------------------------------------------
// Unknown models, help, the default job
// ---------------------------------------------------------------------------

#[test]
fn unknown_model_errors_list_the_available_models() {
    for args in [
        &["dynamics", "--model", "kitten", "--q=0"][..],
        &["urdf", "--model", "kitten"][..],
    ] {
        let err = fails(args);
        assert!(err.contains("kitten"), "{err}");
        for name in models::MODEL_NAMES {
            assert!(err.contains(name), "`{name}` not listed in:\n{err}");
        }
    }
    let err = fails(&["urdf"]);
    assert!(err.contains("--model") && err.contains("--file"), "{err}");
}

#[test]
fn models_lists_the_compiled_models() {
    let out = ok(&["models"]);
    let names: Vec<&str> = out.lines().collect();
    assert_eq!(names, models::MODEL_NAMES);
}

/// The subcommands `land --help` lists (besides `help`).
fn subcommands() -> Vec<String> {
    let help = ok(&["--help"]);
    let section = help.split("Commands:").nth(1).expect("a Commands: section");
    section
        .lines()
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

#[test]
fn help_succeeds_for_land_and_every_subcommand() {
    let help = ok(&["--help"]);
    assert!(help.contains("Usage: land"), "{help}");
    let short = ok(&["-h"]);
    assert!(short.contains("Usage: land"));
    let subs = subcommands();
    for expected in ["check", "dynamics", "urdf", "models"] {
        assert!(
            subs.iter().any(|s| s == expected),
            "`{expected}` not in land --help: {subs:?}"
        );
    }
    for sub in &subs {
        let h = ok(&[sub, "--help"]);
        assert!(h.contains("Usage: land"), "land {sub} --help:\n{h}");
        let h2 = ok(&["help", sub]);
        assert!(h2.contains("Usage: land"), "land help {sub}:\n{h2}");
    }
    let version = ok(&["--version"]);
    assert!(version.contains(env!("CARGO_PKG_VERSION")), "{version}");
    let err = fails(&["no-such-subcommand"]);
    assert!(err.contains("no-such-subcommand"), "{err}");
}
