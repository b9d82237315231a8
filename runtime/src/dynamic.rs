//! A size-erased view of a model, for tools that pick a model at run time
//! (the CLI, cross-checks against the interpreter). Per-step algorithms use
//! the fixed-size [`Model`] trait instead.

use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector2, Vector3};

use crate::contact::Surface;
use crate::control::controller::Controller;
use crate::control::goals::GoalError;
use crate::control::semiflat::{
    PhaseSpec, PlannedGround, Records, SemiFlatConfig, SemiFlatController,
};
use crate::dynamics::in_joint::{InJointError, InJointImpulses, from_body_jumps, with_rotors};
use crate::model::{Model, ModelInfo};
use crate::plan::prelanding::{
    PreLandingError, PreLandingResult, PreLandingSpec, optimise_landing,
};
use crate::sim::record::{Observer, Summary};
use crate::sim::simulate::{SimConfig, SimError, simulate};

/// Model quantities with run-time sizes. `q` and `qd` have `dof()` entries.
pub trait DynModel: Send + Sync {
    fn name(&self) -> String;
    fn coordinates(&self) -> Vec<String>;
    fn point_names(&self) -> Vec<String>;
    fn dof(&self) -> usize {
        self.coordinates().len()
    }
    /// The model's static description (bodies, joints, points, limits).
    fn info(&self) -> &ModelInfo;
    /// T(q): per body [x, y, φ] of the centre of mass.
    fn body_poses(&self, q: &[f64]) -> Vec<Vector3<f64>>;
    /// T̄(q) per body, each 3 × dof.
    fn body_jacobians(&self, q: &[f64]) -> Vec<DMatrix<f64>>;
    fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64>;
    fn d_eom(&self, q: &[f64], qd: &[f64]) -> DVector<f64>;
    fn point_position(&self, point: usize, q: &[f64]) -> Vector2<f64>;
    fn point_jacobian(&self, point: usize, q: &[f64]) -> DMatrix<f64>;
    fn point_jdot_qd(&self, point: usize, q: &[f64], qd: &[f64]) -> Vector2<f64>;
    fn com_position(&self, q: &[f64]) -> Vector2<f64>;
    fn com_jacobian(&self, q: &[f64]) -> DMatrix<f64>;
    fn com_jdot_qd(&self, q: &[f64], qd: &[f64]) -> Vector2<f64>;
    fn linear_momentum_rows(&self, q: &[f64]) -> DMatrix<f64>;
    fn angular_momentum_row(&self, q: &[f64]) -> DMatrix<f64>;
    fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64;
    fn potential_energy(&self, q: &[f64]) -> f64;
    /// Runs the hybrid simulator ([`simulate`]) from (q0, q̇0). Only
    /// generated models can be simulated: the default reports that.
    fn simulate(
        &self,
        q0: &[f64],
        qd0: &[f64],
        config: &SimConfig,
        surface: Option<&dyn Surface>,
        controller: &mut dyn Controller,
        observer: &mut dyn Observer,
    ) -> (Summary, Option<SimError>) {
        let _ = (q0, qd0, config, surface, controller, observer);
        let e = SimError::Unsupported(self.name());
        let summary = Summary {
            model: self.name(),
            failure: Some(e.to_string()),
            ..Summary::default()
        };
        (summary, Some(e))
    }
    /// The semi-flat controller (paper §2.3) for this model with these
    /// phases, and the handle of its per-update records. Only generated
    /// models have one.
    fn semiflat_controller(
        &self,
        phases: &[PhaseSpec],
        ground: PlannedGround,
        config: SemiFlatConfig,
    ) -> Result<(Box<dyn Controller>, Records), GoalError> {
        let _ = (phases, ground, config);
        Err(GoalError::Unsupported(self.name()))
    }
    /// The pre-landing optimisation (paper Eq. 7, or the posture search)
    /// for this model; the posture search simulates a short horizon on
    /// `surface` with `config`, and its robustness stage runs the
    /// landing's own semi-flat controller (`landing`) when there is one.
    fn prelanding(
        &self,
        spec: &PreLandingSpec,
        surface: Option<&dyn Surface>,
        config: &SimConfig,
        landing: Option<&LandingController>,
    ) -> Result<PreLandingResult, PreLandingError> {
        let _ = (spec, surface, config, landing);
        Err(PreLandingError::Unsupported(self.name()))
    }
}

/// The semi-flat controller a landing runs, as the pre-landing search's
/// robustness stage rebuilds it for each of its trial runs.
#[derive(Clone, Debug)]
pub struct LandingController {
    pub phases: Vec<PhaseSpec>,
    pub ground: PlannedGround,
    pub config: SemiFlatConfig,
}

/// Wraps a generated `Model<N>` as a [`DynModel`].
pub struct Erased<M, const N: usize>(pub M);

fn fixed<const N: usize>(v: &[f64]) -> SVector<f64, N> {
    assert_eq!(v.len(), N, "expected {N} values, got {}", v.len());
    SVector::from_column_slice(v)
}

fn dynamic<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_column_slice(R, C, m.as_slice())
}

impl<M: Model<N> + Clone + 'static, const N: usize> DynModel for Erased<M, N> {
    fn name(&self) -> String {
        self.0.info().name.to_string()
    }
    fn coordinates(&self) -> Vec<String> {
        self.0
            .info()
            .coordinates
            .iter()
            .map(|s| s.to_string())
            .collect()
    }
    fn point_names(&self) -> Vec<String> {
        self.0
            .info()
            .points
            .iter()
            .map(|p| p.name.to_string())
            .collect()
    }
    fn info(&self) -> &ModelInfo {
        self.0.info()
    }
    fn body_poses(&self, q: &[f64]) -> Vec<Vector3<f64>> {
        let mut out = vec![Vector3::zeros(); self.0.info().bodies.len()];
        self.0.body_poses(&fixed(q), &mut out);
        out
    }
    fn body_jacobians(&self, q: &[f64]) -> Vec<DMatrix<f64>> {
        let mut out = vec![SMatrix::<f64, 3, N>::zeros(); self.0.info().bodies.len()];
        self.0.body_jacobians(&fixed(q), &mut out);
        out.iter().map(dynamic).collect()
    }
    fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        dynamic(&self.0.mass_matrix(&fixed(q)))
    }
    fn d_eom(&self, q: &[f64], qd: &[f64]) -> DVector<f64> {
        DVector::from_column_slice(self.0.d_eom(&fixed(q), &fixed(qd)).as_slice())
    }
    fn point_position(&self, point: usize, q: &[f64]) -> Vector2<f64> {
        self.0.point_position(point, &fixed(q))
    }
    fn point_jacobian(&self, point: usize, q: &[f64]) -> DMatrix<f64> {
        dynamic(&self.0.point_jacobian(point, &fixed(q)))
    }
    fn point_jdot_qd(&self, point: usize, q: &[f64], qd: &[f64]) -> Vector2<f64> {
        self.0.point_jdot_qd(point, &fixed(q), &fixed(qd))
    }
    fn com_position(&self, q: &[f64]) -> Vector2<f64> {
        self.0.com_position(&fixed(q))
    }
    fn com_jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        dynamic(&self.0.com_jacobian(&fixed(q)))
    }
    fn com_jdot_qd(&self, q: &[f64], qd: &[f64]) -> Vector2<f64> {
        self.0.com_jdot_qd(&fixed(q), &fixed(qd))
    }
    fn linear_momentum_rows(&self, q: &[f64]) -> DMatrix<f64> {
        dynamic(&self.0.linear_momentum_rows(&fixed(q)))
    }
    fn angular_momentum_row(&self, q: &[f64]) -> DMatrix<f64> {
        dynamic(&self.0.angular_momentum_row(&fixed(q)))
    }
    fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        self.0.kinetic_energy(&fixed(q), &fixed(qd))
    }
    fn potential_energy(&self, q: &[f64]) -> f64 {
        self.0.potential_energy(&fixed(q))
    }
    fn simulate(
        &self,
        q0: &[f64],
        qd0: &[f64],
        config: &SimConfig,
        surface: Option<&dyn Surface>,
        controller: &mut dyn Controller,
        observer: &mut dyn Observer,
    ) -> (Summary, Option<SimError>) {
        simulate(
            &self.0,
            &fixed(q0),
            &fixed(qd0),
            config,
            surface,
            controller,
            observer,
        )
    }
    fn semiflat_controller(
        &self,
        phases: &[PhaseSpec],
        ground: PlannedGround,
        config: SemiFlatConfig,
    ) -> Result<(Box<dyn Controller>, Records), GoalError> {
        let c = SemiFlatController::new(self.0.clone(), phases, ground, config)?;
        let records = c.records();
        Ok((Box::new(c), records))
    }
    fn prelanding(
        &self,
        spec: &PreLandingSpec,
        surface: Option<&dyn Surface>,
        config: &SimConfig,
        landing: Option<&LandingController>,
    ) -> Result<PreLandingResult, PreLandingError> {
        if let Some(l) = landing {
            // Built once here so that a bad controller is an error, not a
            // panic in a trial: every later build has the same inputs.
            SemiFlatController::new(self.0.clone(), &l.phases, l.ground, l.config)
                .map_err(|e| PreLandingError::Parameter("controller", e.to_string()))?;
        }
        let make = landing.map(|l| {
            // A trial records nothing: a held posture's diagnostic solve
            // changes no command, so the trials skip it.
            let config = SemiFlatConfig {
                solve_held_posture: false,
                ..l.config
            };
            move || -> Box<dyn Controller> {
                Box::new(
                    SemiFlatController::new(self.0.clone(), &l.phases, l.ground, config)
                        .expect("the same inputs built one above"),
                )
            }
        });
        let make = make
            .as_ref()
            .map(|f| f as &(dyn Fn() -> Box<dyn Controller> + Sync));
        optimise_landing(&self.0, spec, surface, config, make)
    }
}

/// [`crate::dynamics::in_joint::in_joint_impulses`] (paper Eq. 4/8) for a size-erased model (`q`, `delta_qd`: dof
/// entries each).
pub fn in_joint_impulses_dyn(
    model: &dyn DynModel,
    q: &[f64],
    delta_qd: &[f64],
    contacts: &[(usize, Vector2<f64>)],
    stops: &[(usize, f64)],
) -> Result<InJointImpulses, InJointError> {
    let dof = model.dof();
    for (what, got) in [("q entries", q.len()), ("Δq̇ entries", delta_qd.len())] {
        if got != dof {
            return Err(InJointError::Length {
                what,
                expected: dof,
                got,
            });
        }
    }
    let poses = model.body_poses(q);
    let dq = DVector::from_column_slice(delta_qd);
    let jumps: Vec<Vector3<f64>> = model
        .body_jacobians(q)
        .iter()
        .map(|t: &DMatrix<f64>| {
            let v = t * &dq;
            Vector3::new(v[0], v[1], v[2])
        })
        .collect();
    let stops = with_rotors(model.info(), delta_qd, stops);
    from_body_jumps(model.info(), &poses, &jumps, contacts, &stops)
}
