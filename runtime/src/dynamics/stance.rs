//! The least joint torque a two-foot stance needs (ours, SPEC.md §7): can
//! the servos hold the robot at rest in posture q on two feet?
//!
//! At rest (q̇ = q̈ = 0) paper Eq. (1) leaves the statics
//!
//! ```text
//! d_EOM(q, 0) + Sᵀ τ + J_aᵀ λ_a + J_bᵀ λ_b = 0
//! ```
//!
//! The floating base's three rows fix the four foot-force components up to
//! one internal force (the feet squeezing or pulling along the line
//! between them): λ = λ_p + α n, with n spanning the null space of the
//! base rows. The joint rows then give τ(α) = τ_p + α τ_n. Over the α that
//! keep both feet pressing (λ_y ≥ 0) inside their friction cones
//! (|λ_x| ≤ μ λ_y), the load `max_j |τ_j(α)| / T_lim,j` is convex and
//! piecewise linear in α; its minimum (golden-section search) is the stance load: below 1 the
//! servos can hold the posture, above 1 no choice of foot forces lets
//! them (the robot sinks at its torque limits, however it is controlled).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector4};

use crate::dynamics::complementarity::Friction;
use crate::model::Model;
use crate::numerics::golden::golden_section;

/// The stance load of posture `q` on feet `a` and `b` (point indices) on
/// level ground with `friction`; infinite when no foot forces hold the
/// robot at rest (its COM beyond the feet, or the cones too narrow).
pub fn stance_load<M: Model<N>, const N: usize>(
    model: &M,
    q: &SVector<f64, N>,
    (a, b): (usize, usize),
    friction: Friction,
) -> f64 {
    let d = model.d_eom(q, &SVector::zeros());
    let ja: SMatrix<f64, 2, N> = model.point_jacobian(a, q);
    let jb: SMatrix<f64, 2, N> = model.point_jacobian(b, q);
    // Jᵀ with the four force components as columns: [λa_x, λa_y, λb_x, λb_y].
    let mut jt = SMatrix::<f64, N, 4>::zeros();
    jt.fixed_columns_mut::<2>(0).copy_from(&ja.transpose());
    jt.fixed_columns_mut::<2>(2).copy_from(&jb.transpose());
    let base = jt.fixed_rows::<3>(0).into_owned();
    let Some((particular, null)) = split(&base, &(-d.fixed_rows::<3>(0))) else {
        return f64::INFINITY;
    };
    let Some((lo, hi)) = admissible(&particular, &null, friction.coefficient()) else {
        return f64::INFINITY;
    };
    let info = model.info();
    let load = |alpha: f64| {
        let lambda = particular + null * alpha;
        let generalized = d + jt * lambda;
        info.joints
            .iter()
            .map(|j| generalized[j.coordinate].abs() / j.max_torque)
            .fold(0.0, f64::max)
    };
    let [(_, a), (_, b)] = golden_section((lo, hi), 0.0, 80, &load, |v| *v);
    a.min(b).min(load(lo)).min(load(hi))
}

/// λ_p = Aᵀ (A Aᵀ)⁻¹ b and the unit null vector of A (3 × 4): its
/// components are A's signed 3 × 3 minors.
fn split(a: &SMatrix<f64, 3, 4>, b: &Vector3<f64>) -> Option<(Vector4<f64>, Vector4<f64>)> {
    let gram: Matrix3<f64> = a * a.transpose();
    let particular = a.transpose() * gram.lu().solve(b)?;
    let mut null = Vector4::zeros();
    for i in 0..4 {
        let cols: Vec<usize> = (0..4).filter(|&c| c != i).collect();
        let minor = Matrix3::from_fn(|r, c| a[(r, cols[c])]);
        null[i] = if i % 2 == 0 { 1.0 } else { -1.0 } * minor.determinant();
    }
    let norm = null.norm();
    (norm > 1e-12).then(|| (particular, null / norm))
}

/// The α interval where both feet press (λ_y ≥ 0) inside their cones.
fn admissible(p: &Vector4<f64>, n: &Vector4<f64>, mu: f64) -> Option<(f64, f64)> {
    // Bounded even with unlimited friction: beyond ±1e4 N the squeeze is
    // no stance.
    let (mut lo, mut hi) = (-1e4, 1e4);
    let mut require = |c0: f64, c1: f64| {
        // c0 + c1 α ≥ 0
        if c1.abs() < 1e-15 {
            c0 >= -1e-12
        } else {
            let at = -c0 / c1;
            if c1 > 0.0 {
                lo = f64::max(lo, at);
            } else {
                hi = f64::min(hi, at);
            }
            true
        }
    };
    let mut ok = true;
    for foot in [0, 2] {
        let (x, y) = (foot, foot + 1);
        ok &= require(p[y], n[y]);
        if mu.is_finite() {
            ok &= require(mu * p[y] - p[x], mu * n[y] - n[x]);
            ok &= require(mu * p[y] + p[x], mu * n[y] + n[x]);
        }
    }
    (ok && lo <= hi).then_some((lo, hi))
}
