//! Planar chains of n links on a floating base: the scaling benchmark's models.

use crate::model::{
    Angle, BodySpec, JointSpec, LimitsSpec, Model, ModelSpec, MotorSpec, PointRole, PointSpec,
    RootSpec, ServoSpec,
};

/// A spec of a floating chain of `links` uniform rods (0.1 m, 0.1 kg), each
/// hanging from the previous one's end, with a tip point on the last.
pub fn chain_spec(links: usize) -> ModelSpec {
    assert!(links >= 1, "a chain needs at least one link");
    let (length, mass) = (0.1, 0.1);
    let inertia = mass * length * length / 12.0;
    let bodies = (0..links)
        .map(|i| BodySpec {
            name: format!("link{i}"),
            mass,
            inertia,
            com: (0.0, -length / 2.0),
            joint: (i > 0).then(|| JointSpec::Revolute {
                name: format!("q{i}"),
                parent: format!("link{}", i - 1),
                at: (0.0, -length),
                limits: LimitsSpec {
                    lower: Angle::Deg(-150.0),
                    upper: Angle::Deg(150.0),
                },
                motor: MotorSpec {
                    max_speed: 10.0,
                    max_torque: 5.0,
                },
                servo: ServoSpec { kp: 1.0, kd: 0.1 },
                armature: 0.0,
            }),
            axis: Some((0.0, -1.0)),
        })
        .collect();
    ModelSpec {
        name: format!("chain{links}"),
        gravity: 9.81,
        control_delay: crate::model::DEFAULT_CONTROL_DELAY,
        root: RootSpec::Floating,
        bodies,
        points: vec![PointSpec {
            name: "tip".into(),
            body: format!("link{}", links - 1),
            at: (0.0, -length),
            role: PointRole::Tip,
        }],
    }
}

/// The validated chain model.
pub fn chain(links: usize) -> Model {
    Model::from_spec(&chain_spec(links)).expect("chain models are valid")
}
