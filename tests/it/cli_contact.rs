//! `land dynamics --contacts/--hold/--tau` (paper Eq. 1) and `land impact`
//! (paper Eq. 3 with the in-joint impulses of Eq. 4/8), driven as a user
//! would: the printed numbers are checked against the equations they claim
//! to solve, using the generated model's own functions.

use super::common::{csv, land};
use catland::models::cat7;
use catland_runtime::Model as _;
use nalgebra::{DMatrix, DVector, SVector};
use serde_json::Value;

fn json(args: &[&str]) -> Value {
    let o = land(args);
    let (out, err) = (
        String::from_utf8(o.stdout).unwrap(),
        String::from_utf8(o.stderr).unwrap(),
    );
    assert!(o.status.success(), "land {args:?} failed:\n{err}");
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {out}"))
}

/// Exit status 1 with a one-line `error:` and no panic; returns stderr.
fn fails(args: &[&str]) -> String {
    let o = land(args);
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(1), "land {args:?}:\n{err}");
    assert!(
        err.starts_with("error: ") && !err.contains("panicked"),
        "{err}"
    );
    assert!(o.stdout.is_empty(), "nothing on stdout after an error");
    err
}

fn vector(v: &Value) -> DVector<f64> {
    DVector::from_iterator(
        v.as_array().unwrap().len(),
        v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()),
    )
}

fn matrix(v: &Value) -> DMatrix<f64> {
    let rows: Vec<DVector<f64>> = v.as_array().unwrap().iter().map(vector).collect();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

/// A landing-like cat7 state: both tips low, falling.
const Q: [f64; 8] = [0.0, 0.25, 0.4, 1.4, -0.05, 0.1, 0.05, -0.1];
const QD: [f64; 8] = [0.3, -3.0, 0.2, 0.0, 2.0, -1.0, -2.0, 1.0];

fn s8(v: &[f64]) -> SVector<f64, 8> {
    SVector::from_column_slice(v)
}

// ---------------------------------------------------------------------------
// dynamics
// ---------------------------------------------------------------------------

#[test]
fn dynamics_with_contacts_holds_and_torques_solves_eq1() {
    let tau = [0.3, -0.2, 0.1, 0.5, -0.4];
    let v = json(&[
        "dynamics",
        &format!("--q={}", csv(&Q)),
        &format!("--qd={}", csv(&QD)),
        "--contacts",
        "rear_tip,front_tip",
        "--hold",
        "qw",
        &format!("--tau={}", csv(&tau)),
    ]);
    let (m, d, qdd) = (
        matrix(&v["mass_matrix"]),
        vector(&v["d_eom"]),
        vector(&v["qdd"]),
    );
    let lambda = v["lambda"].as_object().unwrap();
    let names: Vec<&str> = lambda.keys().map(|k| k.as_str()).collect();
    assert_eq!(names, ["front_tip", "qw", "rear_tip"]);
    // M̄ q̈ = d_EOM + Q_nc + Tᵀ λ.
    let mut rhs = d.clone();
    for (k, t) in tau.iter().enumerate() {
        rhs[3 + k] += t;
    }
    for tip in ["rear_tip", "front_tip"] {
        let p = &v["points"][tip];
        let (j, l) = (matrix(&p["jacobian"]), vector(&lambda[tip]));
        assert_eq!(l.len(), 2);
        rhs += j.transpose() * &l;
        // J q̈ = −J̇ q̇: the tip does not accelerate.
        let a = &j * &qdd + vector(&p["jdot_qd"]);
        assert!(a.amax() < 1e-9, "{tip} accelerates: {a}");
    }
    rhs[3] += lambda["qw"]
        .as_f64()
        .expect("a held joint has one multiplier");
    assert!((&m * &qdd - &rhs).amax() < 1e-9 * rhs.amax());
    assert!(qdd[3].abs() < 1e-9, "qw is held: {}", qdd[3]);

    // The interpreter gives the same.
    let i = json(&[
        "dynamics",
        "--file",
        "models/cat7.ron",
        "--interpreted",
        &format!("--q={}", csv(&Q)),
        &format!("--qd={}", csv(&QD)),
        "--contacts=rear_tip,front_tip",
        "--hold=qw",
        &format!("--tau={}", csv(&tau)),
    ]);
    assert!((vector(&i["qdd"]) - &qdd).amax() < 1e-9 * qdd.amax());
    assert_eq!(i["lambda"].as_object().unwrap().len(), 3);
}

#[test]
fn dynamics_without_constraints_is_free_flight() {
    let v = json(&[
        "dynamics",
        &format!("--q={}", csv(&Q)),
        &format!("--qd={}", csv(&QD)),
    ]);
    assert_eq!(v["lambda"], serde_json::json!({}));
    let (m, d, qdd) = (
        matrix(&v["mass_matrix"]),
        vector(&v["d_eom"]),
        vector(&v["qdd"]),
    );
    assert!((&m * &qdd - &d).amax() < 1e-10 * d.amax());
    // Free fall: the COM accelerates at −g.
    let a = cat7::Model.com_jacobian(&s8(&Q)) * s8(qdd.as_slice())
        + cat7::Model.com_jdot_qd(&s8(&Q), &s8(&QD));
    assert!((a.x).abs() < 1e-9 && (a.y + 9.81).abs() < 1e-9, "{a}");
    // A torque changes q̈; a hold of every joint makes the cat rigid.
    let t = json(&["dynamics", &format!("--q={}", csv(&Q)), "--tau=1,0,0,0,0"]);
    assert!((vector(&t["qdd"]) - &qdd).amax() > 1.0);
    let h = json(&[
        "dynamics",
        &format!("--q={}", csv(&Q)),
        "--hold=qw,qft,qfs,qbt,qbs",
    ]);
    let hq = vector(&h["qdd"]);
    assert!(hq.rows(3, 5).amax() < 1e-9, "{hq}");
}

#[test]
fn dynamics_constraint_errors_are_clear() {
    let q = format!("--q={}", csv(&Q));
    let err = fails(&["dynamics", &q, "--contacts", "rear_toe"]);
    assert!(
        err.contains("unknown point `rear_toe`") && err.contains("rear_tip, front_tip"),
        "{err}"
    );
    let err = fails(&["dynamics", &q, "--contacts", "nose"]);
    assert!(err.contains("`nose` is not a tip"), "{err}");
    let err = fails(&["dynamics", &q, "--hold", "knee"]);
    assert!(
        err.contains("unknown joint `knee`") && err.contains("qw, qft, qfs, qbt, qbs"),
        "{err}"
    );
    let err = fails(&["dynamics", &q, "--tau=1,2"]);
    assert!(
        err.contains("2 values") && err.contains("expected 5"),
        "{err}"
    );
    let err = fails(&["dynamics", &q, "--tau=1,2,3,4,inf"]);
    assert!(err.contains("finite"), "{err}");
    let err = fails(&["dynamics", &q, "--contacts=rear_tip,rear_tip"]);
    assert!(err.contains("twice"), "{err}");
    let err = fails(&[
        "dynamics",
        "--model",
        "hopper3",
        "--q=0,1,0,0.2,0.4",
        "--contacts=rear_tip",
    ]);
    assert!(
        err.contains("foot"),
        "the model's own tips are listed: {err}"
    );
}

// ---------------------------------------------------------------------------
// impact
// ---------------------------------------------------------------------------

const IMPACT_KEYS: [&str; 14] = [
    "coordinates",
    "complementarity_residual",
    "contact_impulses",
    "joint_impulses",
    "kinetic_energy_after",
    "kinetic_energy_before",
    "normal_impulses",
    "qd_plus",
    "released",
    "root_residual",
    "rotational_residual",
    "sliding",
    "stop_impulses",
    "tangential_impulses",
];

fn impact(extra: &[&str]) -> Value {
    let mut args = vec![
        "impact".to_string(),
        format!("--q={}", csv(&Q)),
        format!("--qd-minus={}", csv(&QD)),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let args: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    json(&args)
}

#[test]
fn impact_double_contact_obeys_eq3_and_reports_joint_impulses() {
    let v = impact(&["--contacts", "rear_tip,front_tip", "--restitution", "0.05"]);
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    let mut want = IMPACT_KEYS.to_vec();
    want.sort();
    assert_eq!(keys, want);
    let m = cat7::Model;
    let (q, qd) = (s8(&Q), s8(&QD));
    let qd_plus = s8(vector(&v["qd_plus"]).as_slice());
    // Restitution on both rows of both tips.
    let mut sum = nalgebra::Vector2::zeros();
    let mut gen_imp = SVector::<f64, 8>::zeros();
    for tip in ["rear_tip", "front_tip"] {
        let i = cat7::INFO.point_index(tip).unwrap();
        let j = m.point_jacobian(i, &q);
        assert!((j * qd_plus + 0.05 * j * qd).amax() < 1e-10, "{tip}");
        let rho = vector(&v["contact_impulses"][tip]);
        let rho = nalgebra::Vector2::new(rho[0], rho[1]);
        assert!(rho.y > 0.0, "{tip} pushes");
        sum += rho;
        gen_imp += j.transpose() * rho;
    }
    // M̄ Δq̇ = Σ Jᵀ ρ; the momentum change is the sum of the impulses.
    assert!((m.mass_matrix(&q) * (qd_plus - qd) - gen_imp).amax() < 1e-10);
    let dp = m.linear_momentum_rows(&q) * (qd_plus - qd);
    assert!((dp - sum).amax() < 1e-10);
    let (ke0, ke1) = (
        v["kinetic_energy_before"].as_f64().unwrap(),
        v["kinetic_energy_after"].as_f64().unwrap(),
    );
    assert!(
        (ke0 - m.kinetic_energy(&q, &qd)).abs() < 1e-12 && ke1 < ke0,
        "{ke0} → {ke1}"
    );
    // Every joint, with both adjoining links; ideal pins carry no moment.
    let joints = v["joint_impulses"].as_object().unwrap();
    let names: Vec<&str> = joints.keys().map(|k| k.as_str()).collect();
    assert_eq!(
        names,
        ["hip_weld", "qbs", "qbt", "qfs", "qft", "qw", "tail_weld"]
    );
    let qbs = &joints["qbs"];
    assert_eq!(qbs["child"]["link"], "back_shank");
    assert_eq!(qbs["parent"]["link"], "back_thigh");
    for (name, j) in joints {
        let (x, y) = (j["x"].as_f64().unwrap(), j["y"].as_f64().unwrap());
        for side in ["child", "parent"] {
            let (a, b) = (
                j[side]["parallel"].as_f64().unwrap(),
                j[side]["perpendicular"].as_f64().unwrap(),
            );
            assert!(
                (a * a + b * b - x * x - y * y).abs() < 1e-12,
                "{name} {side}"
            );
        }
        if name.starts_with('q') {
            assert!(j["moment"].as_f64().unwrap().abs() < 1e-10, "{name}");
        }
    }
    assert!(v["rotational_residual"].as_f64().unwrap() < 1e-10);
    assert!(vector(&v["root_residual"]).amax() < 1e-10);
    assert_eq!(v["released"], serde_json::json!([]));

    // The interpreter and e_t,e_n = 0.05,0.05 give the same.
    let mut args = vec![
        "impact".to_string(),
        "--file=models/cat7.ron".into(),
        "--interpreted".into(),
        format!("--q={}", csv(&Q)),
        format!("--qd-minus={}", csv(&QD)),
        "--contacts=rear_tip,front_tip".into(),
        "--restitution=0.05,0.05".into(),
    ];
    let i = json(&args.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert!((vector(&i["qd_plus"]) - vector(&v["qd_plus"])).amax() < 1e-10);
    // Different e_t and e_n: each row gets its own.
    args.pop();
    args.push("--restitution=0,0.5".into());
    let d = json(&args.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    let qd_plus = s8(vector(&d["qd_plus"]).as_slice());
    for tip in ["rear_tip", "front_tip"] {
        let j = m.point_jacobian(cat7::INFO.point_index(tip).unwrap(), &q);
        let (before, after) = (j * qd, j * qd_plus);
        assert!(
            after.x.abs() < 1e-10 && (after.y + 0.5 * before.y).abs() < 1e-10,
            "{tip}"
        );
    }
}

#[test]
fn impact_with_a_stop_and_a_released_contact() {
    // qbs at its lower stop (−150°) moving down, the rear tip hitting.
    let mut q = Q;
    q[7] = -150f64.to_radians();
    let mut qd = QD;
    qd[7] = -1.0;
    let v = json(&[
        "impact",
        &format!("--q={}", csv(&q)),
        &format!("--qd-minus={}", csv(&qd)),
        "--contacts=rear_tip",
        "--stops=qbs",
        "--restitution=0",
    ]);
    let qd_plus = vector(&v["qd_plus"]);
    assert!(qd_plus[7].abs() < 1e-12, "stopped: {}", qd_plus[7]);
    let stop = v["stop_impulses"]["qbs"].as_f64().unwrap();
    assert!(stop > 0.0, "a lower stop pushes up: {stop}");
    let qbs = &v["joint_impulses"]["qbs"];
    assert!(
        (qbs["moment"].as_f64().unwrap() - stop).abs() < 1e-10,
        "the stop's moment crosses the joint"
    );
    assert!(qbs["rotational_residual"].as_f64().unwrap().abs() < 1e-10);
    assert!(v["rotational_residual"].as_f64().unwrap() < 1e-10);

    // A tip moving up would be pulled down: released, nothing changes.
    let mut up = QD;
    up[1] = 3.0;
    let v = json(&[
        "impact",
        &format!("--q={}", csv(&Q)),
        &format!("--qd-minus={}", csv(&up)),
        "--contacts=front_tip",
    ]);
    assert_eq!(v["released"], serde_json::json!(["front_tip"]));
    assert_eq!(v["contact_impulses"], serde_json::json!({}));
    assert!((vector(&v["qd_plus"]) - DVector::from_column_slice(&up)).amax() == 0.0);
}

#[test]
fn impact_tells_a_stop_from_a_tip_of_the_same_name() {
    // Points and joints are named apart (a model may call a tip `qbs`
    // beside the joint `qbs`): the stop's one impulse was once read as a
    // contact's two, and `land impact` panicked.
    let dir = std::env::temp_dir().join(format!("catland-clash-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = std::fs::read_to_string("models/cat7.ron")
        .unwrap()
        .replace("name: \"rear_tip\"", "name: \"qbs\"")
        .replace("name: \"cat7\"", "name: \"clash\"");
    let file = dir.join("clash.ron");
    std::fs::write(&file, model).unwrap();
    let impact = |q: &[f64], qd: &[f64], closing: &str| {
        json(&[
            "impact",
            "--interpreted",
            &format!("--file={}", file.display()),
            &format!("--q={}", csv(q)),
            &format!("--qd-minus={}", csv(qd)),
            closing,
        ])
    };
    let mut q = Q;
    q[7] = 10f64.to_radians();
    let mut qd = QD;
    qd[7] = 2.5;
    let v = impact(&q, &qd, "--stops=qbs");
    assert_eq!(v["contact_impulses"], serde_json::json!({}));
    let stop = v["stop_impulses"]["qbs"].as_f64().unwrap();
    assert!(stop < 0.0, "the upper stop pushes down: {stop}");
    assert!(vector(&v["qd_plus"])[7].abs() < 1e-12);
    // And the tip called `qbs` is a contact when asked for as one.
    let v = impact(&Q, &QD, "--contacts=qbs");
    assert_eq!(v["stop_impulses"], serde_json::json!({}));
    assert!(
        v["contact_impulses"]["qbs"].is_array(),
        "{}",
        v["contact_impulses"]
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_impact_with_no_finite_solution_is_an_error() {
    // Speeds of 1e308 overflow every product: once every value came back
    // null with exit status 0.
    let mut qd = [0.0; 8];
    qd[0] = 1e308;
    qd[1] = -1e308;
    qd[2] = 1e308;
    fails(&[
        "impact",
        &format!("--q={}", csv(&Q)),
        &format!("--qd-minus={}", csv(&qd)),
        "--contacts=rear_tip,front_tip",
        "--stops=qbs",
    ]);
}

#[test]
fn impact_on_a_fixed_base_reports_the_world_reaction() {
    let v = json(&[
        "impact",
        "--model=pendulum2",
        "--q=0.3,0.6",
        "--qd-minus=1,2",
        "--contacts=tip",
        "--restitution=0",
    ]);
    assert_eq!(v["root_residual"], Value::Null);
    let root = &v["joint_impulses"]["root"];
    assert_eq!(root["parent"]["link"], "world");
    assert_eq!(root["child"]["link"], "stand");
    assert!(v["rotational_residual"].as_f64().unwrap() < 1e-10);
}

#[test]
fn impact_errors_are_clear() {
    let (q, qd) = (
        format!("--q={}", csv(&Q)),
        format!("--qd-minus={}", csv(&QD)),
    );
    let err = fails(&["impact", &q, &qd]);
    assert!(
        err.contains("--contacts") && err.contains("--stops"),
        "{err}"
    );
    let err = fails(&["impact", &q, &qd, "--contacts=nose"]);
    assert!(err.contains("not a tip"), "{err}");
    let err = fails(&["impact", &q, &qd, "--stops=qq"]);
    assert!(err.contains("unknown joint `qq`"), "{err}");
    for bad in ["1.5", "-0.1", "0.1,0.2,0.3", "NaN"] {
        let err = fails(&[
            "impact",
            &q,
            &qd,
            "--contacts=rear_tip",
            &format!("--restitution={bad}"),
        ]);
        assert!(
            err.contains("restitution") && err.contains("[0, 1]"),
            "{bad}: {err}"
        );
    }
    let err = fails(&["impact", &q, "--qd-minus=1,2", "--contacts=rear_tip"]);
    assert!(
        err.contains("--qd-minus") && err.contains("expected 8"),
        "{err}"
    );
    let err = fails(&[
        "impact",
        "--q=0,0,0,0,0,0,0,inf",
        &qd,
        "--contacts=rear_tip",
    ]);
    assert!(err.contains("--q") && err.contains("finite"), "{err}");
    let err = fails(&["impact", "--model=nope", &q, &qd, "--contacts=rear_tip"]);
    assert!(err.contains("unknown model `nope`"), "{err}");
    // A missing required flag is a usage error (status 2).
    let o = land(&["impact", &q, "--contacts=rear_tip"]);
    assert_eq!(o.status.code(), Some(2));
}

// ---------------------------------------------------------------------------
// complementarity: --unilateral and --friction
// ---------------------------------------------------------------------------

/// cat7 standing on both tips, legs slightly bent, at rest.
const STAND: [f64; 8] = [0.0, 0.2, 0.0, 0.0, 0.3, -0.6, -0.3, 0.6];

fn com_balance(v: &Value, q: &SVector<f64, 8>, qd: &SVector<f64, 8>) -> nalgebra::Vector2<f64> {
    let m = cat7::Model;
    let qdd = s8(vector(&v["qdd"]).as_slice());
    let a = m.com_jacobian(q) * qdd + m.com_jdot_qd(q, qd);
    let mut f = nalgebra::Vector2::new(0.0, -cat7::INFO.total_mass * 9.81);
    for tip in ["rear_tip", "front_tip"] {
        let l = vector(&v["lambda"][tip]);
        f += nalgebra::Vector2::new(l[0], l[1]);
    }
    cat7::INFO.total_mass * a - f
}

#[test]
fn unilateral_contacts_stick_slide_or_lift_off_as_the_problem_says() {
    let q = s8(&STAND);
    let zero = SVector::<f64, 8>::zeros();
    let at_rest = json(&[
        "dynamics",
        &format!("--q={}", csv(&STAND)),
        "--contacts",
        "rear_tip,front_tip",
        "--unilateral",
    ]);
    // Standing at rest with μ = 0.8 (the default): both stick, both push,
    // inside the cone, and Newton's law holds for the COM.
    for tip in ["rear_tip", "front_tip"] {
        assert_eq!(at_rest["contact_status"][tip], "stick");
        let l = vector(&at_rest["lambda"][tip]);
        assert!(l[1] > 0.0 && l[0].abs() <= 0.8 * l[1], "{tip}: {l}");
    }
    assert!(com_balance(&at_rest, &q, &zero).amax() < 1e-9);
    assert!(at_rest["complementarity_residual"].as_f64().unwrap() < 1e-12);
    // Frictionless: the tips slide, with no tangential force.
    let slip = json(&[
        "dynamics",
        &format!("--q={}", csv(&STAND)),
        "--contacts",
        "rear_tip,front_tip",
        "--unilateral",
        "--friction",
        "0",
    ]);
    for tip in ["rear_tip", "front_tip"] {
        assert_eq!(slip["contact_status"][tip], "slide");
        assert_eq!(vector(&slip["lambda"][tip])[0], 0.0);
    }
    assert!(com_balance(&slip, &q, &zero).amax() < 1e-9);
    // Spinning nose-down fast: both tips lift off, q̈ is free flight.
    let qd = [0.0, 0.0, -20.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let spin = json(&[
        "dynamics",
        &format!("--q={}", csv(&STAND)),
        &format!("--qd={}", csv(&qd)),
        "--contacts",
        "rear_tip,front_tip",
        "--unilateral",
        "--friction",
        "0.3",
    ]);
    let free = json(&[
        "dynamics",
        &format!("--q={}", csv(&STAND)),
        &format!("--qd={}", csv(&qd)),
    ]);
    for tip in ["rear_tip", "front_tip"] {
        assert_eq!(spin["contact_status"][tip], "lift_off");
    }
    assert!((vector(&spin["qdd"]) - vector(&free["qdd"])).amax() < 1e-9);
    // Bilateral pivots (no --unilateral) report no status.
    let pinned = json(&[
        "dynamics",
        &format!("--q={}", csv(&STAND)),
        &format!("--qd={}", csv(&qd)),
        "--contacts",
        "rear_tip,front_tip",
    ]);
    assert!(pinned.get("contact_status").is_none());
}

#[test]
fn impact_with_friction_slides_on_the_cone_edge() {
    // Fast forward, slow down: with μ = 0.1 the rear tip cannot stick.
    let qd = [2.3, -3.0, 0.2, 0.0, 2.0, -1.0, -2.0, 1.0];
    let v = json(&[
        "impact",
        &format!("--q={}", csv(&Q)),
        &format!("--qd-minus={}", csv(&qd)),
        "--contacts",
        "rear_tip",
        "--friction",
        "0.1",
    ]);
    assert_eq!(v["sliding"], serde_json::json!(["rear_tip"]));
    let (pn, pt) = (
        v["normal_impulses"]["rear_tip"].as_f64().unwrap(),
        v["tangential_impulses"]["rear_tip"].as_f64().unwrap(),
    );
    assert!(pn > 0.0 && (pt.abs() - 0.1 * pn).abs() < 1e-12, "{pn} {pt}");
    assert_eq!(
        vector(&v["contact_impulses"]["rear_tip"]),
        DVector::from_vec(vec![pt, pn])
    );
    assert!(v["complementarity_residual"].as_f64().unwrap() < 1e-12);
    // The default is the paper's pivot: it sticks.
    let pivot = impact(&["--contacts", "rear_tip"]);
    assert_eq!(pivot["sliding"], serde_json::json!([]));
    let err = fails(&[
        "impact",
        &format!("--q={}", csv(&Q)),
        &format!("--qd-minus={}", csv(&qd)),
        "--contacts",
        "rear_tip",
        "--friction=-1",
    ]);
    assert!(
        err.contains("--friction") && err.contains("noslip"),
        "{err}"
    );
}
