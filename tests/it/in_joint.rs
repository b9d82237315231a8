//! In-joint impulses, paper Eq. (4)/(8), on the generated cat7, hopper3 and
//! pendulum2: ideal pins transmit no moment (the rotational residual
//! vanishes) after impacts from paper Eq. (3), external impulses add up to
//! the momentum change, a hand-computed pendulum case, and the size-erased
//! paths agree with the generic ones.

use catland::cli::interpreted::InterpretedModel;
use catland::models::{cat7, hopper3, pendulum2};
use catland_codegen::Interpreter;
use catland_runtime::dynamic::in_joint_impulses_dyn;
use catland_runtime::dynamics::impact::{ImpactConstraint, solve_impact, solve_impact_dyn};
use catland_runtime::dynamics::in_joint::{InJointImpulses, JointType, in_joint_impulses};
use catland_runtime::{DynModel, Erased, Model};
use nalgebra::{DMatrix, DVector, SVector, Vector2};

/// A small deterministic generator (no dependency, reproducible states).
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// A random state: joints inside their limits, base anywhere, velocities
/// falling (ẏ < 0 on a floating base) so that tips hit the ground.
fn random_state<const N: usize>(
    m: &impl Model<N>,
    rng: &mut Lcg,
) -> (SVector<f64, N>, SVector<f64, N>) {
    let info = m.info();
    let mut q = SVector::<f64, N>::zeros();
    let mut qd = SVector::<f64, N>::zeros();
    for i in 0..N {
        qd[i] = rng.uniform(-3.0, 3.0);
    }
    if info.floating_base {
        q[0] = rng.uniform(-1.0, 1.0);
        q[1] = rng.uniform(0.2, 1.0);
        q[2] = rng.uniform(-0.6, 0.6);
        qd[1] = rng.uniform(-5.0, -2.0);
    }
    for j in info.joints {
        q[j.coordinate] = rng.uniform(j.lower, j.upper);
    }
    (q, qd)
}

/// Δq̇, contact impulses, stop impulses and the in-joint impulses.
type Outcome<const N: usize> = (
    SVector<f64, N>,
    Vec<(usize, Vector2<f64>)>,
    Vec<(usize, f64)>,
    InJointImpulses,
);

/// Impact at `tips` (with a stop on `stop` if given), then the in-joint
/// impulses from its Δq̇, contact and stop impulses.
fn impact_and_joints<const N: usize>(
    m: &impl Model<N>,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    tips: &[&str],
    stop: Option<usize>,
    e: f64,
) -> Outcome<N> {
    let info = m.info();
    let mut c: Vec<ImpactConstraint> = tips
        .iter()
        .map(|t| {
            let i = info.point_index(t).unwrap();
            ImpactConstraint::contact(t, &m.point_jacobian(i, q), e, e)
        })
        .collect();
    if let Some(coordinate) = stop {
        // The stop the joint is moving into.
        c.push(ImpactConstraint::joint_stop(
            "stop",
            coordinate,
            qd[coordinate] > 0.0,
        ));
    }
    let r = solve_impact(&m.mass_matrix(q), qd, &c).unwrap();
    let mut contacts = Vec::new();
    let mut stops = Vec::new();
    for c in &r.impulses {
        let (name, rho) = (&c.name, &c.impulse);
        match info.point_index(name) {
            Some(i) => contacts.push((i, Vector2::new(rho[0], rho[1]))),
            None => stops.push((stop.unwrap(), rho[0])),
        }
    }
    let delta = r.qd_plus - qd;
    let joints = in_joint_impulses(m, q, &delta, &contacts, &stops).unwrap();
    (delta, contacts, stops, joints)
}

/// Every property the tests check, for one impact.
fn check<const N: usize>(
    m: &impl Model<N>,
    q: &SVector<f64, N>,
    delta: &SVector<f64, N>,
    contacts: &[(usize, Vector2<f64>)],
    r: &InJointImpulses,
) -> f64 {
    let info = m.info();
    assert!(
        r.rotational_residual <= 1e-10,
        "{}: residual {}",
        info.name,
        r.rotational_residual
    );
    for j in &r.joints {
        assert!(j.rotational_residual.abs() <= 1e-10, "{}: {j:?}", info.name);
        let p2 = j.force.norm_squared();
        for a in [j.child_axis, j.parent_axis] {
            let s = a.parallel.powi(2) + a.perpendicular.powi(2);
            assert!(
                (s - p2).abs() <= 1e-12 * p2.max(1e-300),
                "{}: {j:?}",
                info.name
            );
        }
        if matches!(j.joint, JointType::Revolute { .. }) {
            assert_eq!(j.rotational_residual, j.moment - j.stop_impulse);
        } else {
            assert_eq!(j.rotational_residual, 0.0, "a weld's moment is a reaction");
        }
    }
    // Σ external impulses = total momentum change (m Δv_COM).
    let dp = m.linear_momentum_rows(q) * delta;
    let mut external: Vector2<f64> = contacts.iter().map(|c| c.1).sum();
    match r.root_residual {
        Some(res) => assert!(res.amax() <= 1e-10, "{}: root residual {res}", info.name),
        None => external += r.joint("root").unwrap().force,
    }
    assert!(
        (external - dp).amax() <= 1e-10 * dp.amax().max(1.0),
        "{}: {external} vs {dp}",
        info.name
    );
    r.rotational_residual
}

#[test]
fn ideal_joints_transmit_no_moment_in_single_and_double_contact_impacts() {
    let mut rng = Lcg(7);
    let mut worst: f64 = 0.0;
    let mut cases = 0;
    let mut stopped = 0;
    for k in 0..40 {
        let (q, qd) = random_state(&cat7::Model, &mut rng);
        let tips: &[&str] = match k % 3 {
            0 => &["rear_tip"],
            1 => &["front_tip"],
            _ => &["rear_tip", "front_tip"],
        };
        for stop in [None, Some(3 + k % 5)] {
            let (delta, contacts, stops, r) =
                impact_and_joints(&cat7::Model, &q, &qd, tips, stop, 0.05);
            if stop.is_some() && !stops.is_empty() {
                stopped += 1;
                let j = r.joints.iter().find(|j| j.stop_impulse != 0.0).unwrap();
                assert!(
                    (j.moment - stops[0].1).abs() <= 1e-10,
                    "the stop's moment: {j:?}"
                );
            }
            worst = worst.max(check(&cat7::Model, &q, &delta, &contacts, &r));
            cases += 1;
        }
    }
    for _ in 0..20 {
        let (q, qd) = random_state(&hopper3::Model, &mut rng);
        for stop in [None, Some(4)] {
            let (delta, contacts, _, r) =
                impact_and_joints(&hopper3::Model, &q, &qd, &["foot"], stop, 0.0);
            worst = worst.max(check(&hopper3::Model, &q, &delta, &contacts, &r));
            cases += 1;
        }
        let (q, qd) = random_state(&pendulum2::Model, &mut rng);
        // Two coordinates: the tip alone, or the elbow stop alone.
        for (tips, stop) in [(&["tip"][..], None), (&[][..], Some(1))] {
            let (delta, contacts, _, r) =
                impact_and_joints(&pendulum2::Model, &q, &qd, tips, stop, 0.5);
            worst = worst.max(check(&pendulum2::Model, &q, &delta, &contacts, &r));
            cases += 1;
        }
    }
    assert!(
        stopped >= 20,
        "only {stopped} of 40 cat7 impacts kept their stop"
    );
    assert!(
        cases >= 100 && worst <= 1e-10,
        "{cases} impacts, residual {worst:e} N·m·s"
    );
}

#[test]
fn cat7_reports_every_joint_with_its_links() {
    let mut rng = Lcg(3);
    let (q, qd) = random_state(&cat7::Model, &mut rng);
    let (_, _, _, r) = impact_and_joints(
        &cat7::Model,
        &q,
        &qd,
        &["rear_tip", "front_tip"],
        None,
        0.05,
    );
    let names: Vec<&str> = r.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        ["qw", "hip_weld", "tail_weld", "qft", "qfs", "qbt", "qbs"]
    );
    assert!(
        r.root_residual.is_some(),
        "floating base: the root balance is a residual"
    );
    // The welds carry a moment (they are rigid), the pins do not.
    assert!(r.joint("hip_weld").unwrap().moment.abs() > 1e-6);
    let qbs = r.joint("qbs").unwrap();
    let info = cat7::Model.info();
    assert_eq!(info.bodies[qbs.child].name, "back_shank");
    assert_eq!(info.bodies[qbs.parent.unwrap()].name, "back_thigh");
    assert!(qbs.force.norm() > 1e-3, "the rear shank is loaded: {qbs:?}");
}

/// A wrong Δq̇ (or a forgotten stop impulse) shows up in the residual: the
/// check can fail.
#[test]
fn inconsistent_inputs_give_a_residual() {
    let m = cat7::Model;
    let mut rng = Lcg(11);
    // A state whose impact needs the qbs stop (the contact's impulse alone
    // does not stop the joint moving into it).
    let (q, delta, contacts, stops) = (0..50)
        .find_map(|_| {
            let (q, qd) = random_state(&m, &mut rng);
            let (delta, contacts, stops, _) =
                impact_and_joints(&m, &q, &qd, &["rear_tip"], Some(7), 0.0);
            (stops.len() == 1).then_some((q, delta, contacts, stops))
        })
        .expect("a state where qbs is stopped");
    let forgot = in_joint_impulses(&m, &q, &delta, &contacts, &[]).unwrap();
    assert!((forgot.rotational_residual - stops[0].1.abs()).abs() < 1e-10);
    let mut wrong = delta;
    wrong[4] += 0.1;
    let r = in_joint_impulses(&m, &q, &wrong, &contacts, &stops).unwrap();
    assert!(r.rotational_residual > 1e-6, "{}", r.rotational_residual);
    // A stop on a base coordinate is refused.
    assert!(in_joint_impulses(&m, &q, &delta, &contacts, &[(2, 1.0)]).is_err());
    assert!(in_joint_impulses(&m, &q, &delta, &[(99, Vector2::zeros())], &[]).is_err());
}

/// pendulum2 hanging straight down (q = 0), a horizontal impulse of 1 N·s
/// at the tip. By hand (upper: m 1, I 0.0075, COM 0.15 below the pivot;
/// lower: m 0.5, I 0.00375, COM 0.15 below the elbow at 0.3; tip at 0.6):
/// M̄ = [0.135 0.0375; 0.0375 0.015], Jᵀρ = (0.6, 0.3), so
/// Δq̇ = (−40/11, 320/11). The lower link's Newton equation gives the elbow
/// impulse 0.5 (0.45 Δq̇1 + 0.15 Δq̇2) − 1 = 4/11 (x); the upper's, the
/// pivot's 1·0.15·Δq̇1 + 4/11 = −2/11; the world holds the stand with the
/// same −2/11; 1 − 2/11 = 9/11 = m Δv_COM.
#[test]
fn pendulum2_golden_case() {
    let m = pendulum2::Model;
    let q = SVector::<f64, 2>::zeros();
    let mm = m.mass_matrix(&q);
    assert!((mm - nalgebra::matrix![0.135, 0.0375; 0.0375, 0.015]).amax() < 1e-15);
    let delta = SVector::<f64, 2>::new(-40.0 / 11.0, 320.0 / 11.0);
    let tip = m.info().point_index("tip").unwrap();
    let rho = Vector2::new(1.0, 0.0);
    // Δq̇ is the impact's: M̄ Δq̇ = Jᵀ ρ.
    assert!((mm * delta - m.point_jacobian(tip, &q).transpose() * rho).amax() < 1e-14);
    let r = in_joint_impulses(&m, &q, &delta, &[(tip, rho)], &[]).unwrap();
    let names: Vec<&str> = r.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["root", "q1", "q2"]);
    let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-13, "{a} vs {b}");
    let q2 = r.joint("q2").unwrap();
    close(q2.force.x, 4.0 / 11.0);
    close(q2.force.y, 0.0);
    close(q2.moment, 0.0);
    // Links hang along −y: the impulse is all perpendicular to both.
    close(q2.child_axis.parallel, 0.0);
    close(q2.child_axis.perpendicular, 4.0 / 11.0);
    close(q2.parent_axis.perpendicular, 4.0 / 11.0);
    let q1 = r.joint("q1").unwrap();
    close(q1.force.x, -2.0 / 11.0);
    close(q1.moment, 0.0);
    let root = r.joint("root").unwrap();
    assert_eq!(root.parent, None);
    close(root.force.x, -2.0 / 11.0);
    close(root.force.y, 0.0);
    close(root.moment, 0.0);
    // World axis x: parallel = x, perpendicular = y.
    close(root.parent_axis.parallel, -2.0 / 11.0);
    close(r.rotational_residual, 0.0);
}

/// The size-erased impact and in-joint paths (the CLI's) equal the generic
/// ones, for the generated model and for the interpreter.
#[test]
fn size_erased_paths_agree() {
    let m = cat7::Model;
    let erased = Erased(cat7::Model);
    let interp = InterpretedModel::new(
        Interpreter::from_file(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/models/cat7.ron"
        )))
        .unwrap(),
    );
    assert_eq!(interp.info().bodies, cat7::INFO.bodies);
    assert_eq!(interp.info().joints, cat7::INFO.joints);
    assert_eq!(interp.info().points, cat7::INFO.points);
    assert_eq!(interp.info().control_delay, 0.01);
    let mut rng = Lcg(5);
    for _ in 0..5 {
        let (q, qd) = random_state(&m, &mut rng);
        let (delta, contacts, stops, r) =
            impact_and_joints(&m, &q, &qd, &["rear_tip", "front_tip"], Some(6), 0.05);
        for dm in [&erased as &dyn DynModel, &interp] {
            let c: Vec<ImpactConstraint> = ["rear_tip", "front_tip"]
                .iter()
                .map(|t| {
                    let i = cat7::INFO.point_index(t).unwrap();
                    ImpactConstraint::contact_dyn(
                        t,
                        &dm.point_jacobian(i, q.as_slice()),
                        0.05,
                        0.05,
                    )
                })
                .chain([ImpactConstraint::joint_stop("stop", 6, qd[6] > 0.0)])
                .collect();
            let mm = dm.mass_matrix(q.as_slice());
            let rd = solve_impact_dyn(&mm, &DVector::from_column_slice(qd.as_slice()), &c).unwrap();
            let dd = &rd.qd_plus - DVector::from_column_slice(qd.as_slice());
            assert!((dd - DVector::from_column_slice(delta.as_slice())).amax() < 1e-12);
            let rj = in_joint_impulses_dyn(dm, q.as_slice(), delta.as_slice(), &contacts, &stops)
                .unwrap();
            assert_eq!(rj.joints.len(), r.joints.len());
            for (a, b) in rj.joints.iter().zip(&r.joints) {
                assert_eq!(a.name, b.name);
                assert!((a.force - b.force).amax() < 1e-12 && (a.moment - b.moment).abs() < 1e-12);
            }
        }
    }
    // The body Jacobians of the interpreter match the generated ones.
    let (q, _) = random_state(&m, &mut rng);
    let a = interp.body_jacobians(q.as_slice());
    let b = erased.body_jacobians(q.as_slice());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).amax() < 1e-12);
        assert_eq!(x.shape(), (3, 8));
    }
    let _: &DMatrix<f64> = &a[0];
}
