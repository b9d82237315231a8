//! The JSON object `land dynamics` prints for one state.

use std::collections::BTreeMap;

use catland_runtime::DynModel;

use crate::cli::contact::{
    Constraints, ContactError, ContactOutcomeName, constrained_acceleration,
    unilateral_acceleration,
};
use crate::cli::state::State;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Position, Jacobian and convective term of a point (or of the COM).
#[derive(Debug, Serialize, Deserialize, PartialEq)]
pub struct PointReport {
    /// [x, y], m.
    pub position: [f64; 2],
    /// ∂r/∂q, 2 rows of dof.
    pub jacobian: Vec<Vec<f64>>,
    /// J̇ q̇, m/s².
    pub jdot_qd: [f64; 2],
}

/// Everything the generated functions give at one (q, q̇).
#[derive(Debug, Serialize, Deserialize, PartialEq)]
pub struct DynamicsReport {
    pub coordinates: Vec<String>,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    /// M̄(q), list of rows.
    pub mass_matrix: Vec<Vec<f64>>,
    /// d_EOM(q, q̇), so that M̄ q̈ = d_EOM + Q_nc.
    pub d_eom: Vec<f64>,
    pub points: BTreeMap<String, PointReport>,
    pub com: PointReport,
    pub linear_momentum_rows: Vec<Vec<f64>>,
    /// About the centre of mass.
    pub angular_momentum_row: Vec<f64>,
    pub kinetic_energy: f64,
    /// Zero at y = 0.
    pub potential_energy: f64,
    /// q̈ of paper Eq. (1) with the active constraints and torques (free
    /// flight, zero torques by default).
    pub qdd: Vec<f64>,
    /// Constraint name → multipliers ([x, y] for a contact, one number for a
    /// held joint); `{}` without constraints.
    pub lambda: BTreeMap<String, crate::cli::contact::Multiplier>,
    /// With `--unilateral`: per contact `stick`, `slide` or `lift_off`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_status: Option<BTreeMap<String, ContactOutcomeName>>,
    /// With `--unilateral`: the largest violation of a complementarity
    /// condition, or |λ·a|.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub complementarity_residual: Option<f64>,
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// Evaluates every quantity of `model` at a checked state, with q̈ in free
/// flight and zero torques.
pub fn dynamics_report(
    model: &dyn DynModel,
    state: &State,
) -> Result<DynamicsReport, ContactError> {
    dynamics_report_with(model, state, &Constraints::default())
}

/// [`dynamics_report`] with contacts, held joints and torques (paper Eq. 1).
pub fn dynamics_report_with(
    model: &dyn DynModel,
    state: &State,
    constraints: &Constraints,
) -> Result<DynamicsReport, ContactError> {
    let coordinates = model.coordinates();
    state.check(&coordinates)?;
    let (qdd, lambda, contact_status, complementarity_residual) = match constraints.unilateral {
        None => {
            let (qdd, lambda) = constrained_acceleration(model, state, constraints)?;
            (qdd, lambda, None, None)
        }
        Some(friction) => {
            let u = unilateral_acceleration(model, state, constraints, friction)?;
            (u.qdd, u.lambda, Some(u.status), Some(u.residual))
        }
    };
    let (q, qd) = (&state.q[..], &state.qd[..]);
    let points = model
        .point_names()
        .into_iter()
        .enumerate()
        .map(|(i, name)| {
            let p = model.point_position(i, q);
            let v = model.point_jdot_qd(i, q, qd);
            let report = PointReport {
                position: [p.x, p.y],
                jacobian: rows(&model.point_jacobian(i, q)),
                jdot_qd: [v.x, v.y],
            };
            (name, report)
        })
        .collect();
    let (c, cv) = (model.com_position(q), model.com_jdot_qd(q, qd));
    Ok(DynamicsReport {
        coordinates,
        q: q.to_vec(),
        qd: qd.to_vec(),
        mass_matrix: rows(&model.mass_matrix(q)),
        d_eom: model.d_eom(q, qd).iter().copied().collect(),
        points,
        com: PointReport {
            position: [c.x, c.y],
            jacobian: rows(&model.com_jacobian(q)),
            jdot_qd: [cv.x, cv.y],
        },
        linear_momentum_rows: rows(&model.linear_momentum_rows(q)),
        angular_momentum_row: model.angular_momentum_row(q).iter().copied().collect(),
        kinetic_energy: model.kinetic_energy(q, qd),
        potential_energy: model.potential_energy(q),
        qdd,
        lambda,
        contact_status,
        complementarity_residual,
    })
}
