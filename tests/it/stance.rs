//! The stance load (`runtime/src/dynamics/stance.rs`, ours): the least
//! max |τ_j| / T_lim,j that holds cat7 at rest on both feet, against a
//! second computation (an SVD null space and a dense scan of the internal
//! force), and its physics: wider friction cones never need more torque,
//! a COM beyond the feet cannot stand, splayed legs need more than
//! vertical ones.

use catland::models::cat7;
use catland_runtime::Model as _;
use catland_runtime::dynamics::complementarity::Friction;
use catland_runtime::dynamics::stance::stance_load;
use nalgebra::{DMatrix, DVector, SVector};

type V8 = SVector<f64, 8>;

const FEET: (usize, usize) = (0, 1);

/// cat7 with joint angles `joints` (qw, qft, qfs, qbt, qbs), chest level,
/// rotated so that both feet are at the same height, then put down.
fn standing(joints: [f64; 5]) -> V8 {
    let m = cat7::Model;
    let mut q = V8::zeros();
    q.fixed_rows_mut::<5>(3).copy_from(&SVector::from(joints));
    // Level the feet with the chest angle (bisection on a small range).
    let gap = |q: &V8| m.point_position(FEET.0, q).y - m.point_position(FEET.1, q).y;
    let (mut lo, mut hi) = (-0.6, 0.6);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        let mut t = q;
        t[2] = lo;
        let g_lo = gap(&t);
        t[2] = mid;
        if g_lo * gap(&t) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    q[2] = 0.5 * (lo + hi);
    q[1] -= m.point_position(FEET.0, &q).y;
    assert!(gap(&q).abs() < 1e-9);
    q
}

/// The same load by another route: λ = λ_p + α n with n from an SVD,
/// scanned densely over the admissible α.
fn scanned(q: &V8, mu: f64) -> f64 {
    let m = cat7::Model;
    let d = m.d_eom(q, &V8::zeros());
    let ja = m.point_jacobian(FEET.0, q);
    let jb = m.point_jacobian(FEET.1, q);
    let jt = DMatrix::from_fn(8, 4, |r, c| if c < 2 { ja[(c, r)] } else { jb[(c - 2, r)] });
    let base = jt.rows(0, 3).into_owned();
    let svd = base.clone().svd(true, true);
    let rhs = -DVector::from_iterator(3, d.iter().take(3).copied());
    let particular = svd.solve(&rhs, 1e-12).unwrap();
    let v_t = svd.v_t.unwrap();
    // The right singular vector of the zero singular value.
    let full = base.transpose() * &base;
    let eig = full.symmetric_eigen();
    let k = (0..4)
        .min_by(|&a, &b| {
            eig.eigenvalues[a]
                .abs()
                .total_cmp(&eig.eigenvalues[b].abs())
        })
        .unwrap();
    let null = eig.eigenvectors.column(k).into_owned();
    assert!((&base * &null).norm() < 1e-10 && v_t.nrows() == 3);
    let mut best = f64::INFINITY;
    let steps = 400_000;
    for i in 0..=steps {
        let alpha = -200.0 + 400.0 * i as f64 / steps as f64;
        let l = &particular + &null * alpha;
        let ok = [0, 2]
            .iter()
            .all(|&f| l[f + 1] >= 0.0 && l[f].abs() <= mu * l[f + 1]);
        if !ok {
            continue;
        }
        let g = DVector::from_iterator(8, d.iter().copied()) + &jt * &l;
        let load = cat7::INFO
            .joints
            .iter()
            .map(|j| g[j.coordinate].abs() / j.max_torque)
            .fold(0.0, f64::max);
        best = best.min(load);
    }
    best
}

#[test]
fn the_stance_load_matches_a_dense_scan_of_the_internal_force() {
    let m = cat7::Model;
    for joints in [
        [0.0, 0.1, -0.17, -0.1, 0.17],
        [-0.2, 0.35, -0.17, -0.45, 0.17],
        [0.3, 0.2, 0.4, -0.3, -0.3],
    ] {
        let q = standing(joints);
        let load = stance_load(&m, &q, FEET, Friction::Coulomb(0.8));
        let scan = scanned(&q, 0.8);
        assert!(
            load.is_finite() && scan.is_finite(),
            "{joints:?}: {load} {scan}"
        );
        // The scan's grid step (1e-3 N) bounds its error.
        assert!(
            (load - scan).abs() < 1e-4 * scan.max(1.0) && load <= scan + 1e-12,
            "{joints:?}: {load} vs {scan}"
        );
    }
}

#[test]
fn wider_cones_never_need_more_torque_and_splayed_legs_need_more() {
    let m = cat7::Model;
    let upright = standing([0.0, 0.1, -0.17, -0.1, 0.17]);
    let splayed = standing([0.0, 0.8, -0.17, -0.8, 0.17]);
    for q in [upright, splayed] {
        let loads: Vec<f64> = [
            Friction::Coulomb(0.2),
            Friction::Coulomb(0.8),
            Friction::NoSlip,
        ]
        .iter()
        .map(|&f| stance_load(&m, &q, FEET, f))
        .collect();
        assert!(
            loads[0] >= loads[1] - 1e-12 && loads[1] >= loads[2] - 1e-12,
            "{loads:?}"
        );
    }
    let (a, b) = (
        stance_load(&m, &upright, FEET, Friction::Coulomb(0.8)),
        stance_load(&m, &splayed, FEET, Friction::Coulomb(0.8)),
    );
    assert!(a < 0.3 && b > 2.0 * a, "upright {a}, splayed {b}");
}

#[test]
fn a_com_beyond_the_feet_cannot_stand() {
    let m = cat7::Model;
    // Both legs swept far back: the feet are behind the chest's COM.
    let q = standing([0.0, -1.2, -0.17, -1.2, 0.17]);
    let com = m.com_position(&q).x;
    let (xa, xb) = (
        m.point_position(FEET.0, &q).x,
        m.point_position(FEET.1, &q).x,
    );
    assert!(com > xa.max(xb), "the COM is ahead of both feet");
    assert_eq!(stance_load(&m, &q, FEET, Friction::NoSlip), f64::INFINITY);
}
