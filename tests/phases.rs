//! Phase transitions on scripted observations.

use catland_runtime::phases::{Phase, PhaseInput, PhaseMachine, PhaseRules};

const RULES: PhaseRules = PhaseRules {
    stop_speed: 0.08,
    settle_speed: 0.05,
    settle_acceleration: 0.1,
    stop_after: 0.05,
};

fn at(t: f64, closed: usize, speed: f64, acc: f64) -> PhaseInput {
    PhaseInput {
        t,
        closed,
        com_speed: speed,
        com_acceleration: acc,
    }
}

#[test]
fn a_landing_goes_through_every_phase_in_order() {
    let mut m = PhaseMachine::new(RULES, 0.0);
    let script = [
        (at(0.00, 0, 9.9, 9.81), None),
        (at(0.01, 1, 9.0, 50.0), Some(Phase::SingleContact)),
        (at(0.02, 1, 5.0, 50.0), None),
        // A bounce of the rear tip: back in the air.
        (at(0.03, 0, 3.0, 9.81), Some(Phase::Flight)),
        (at(0.04, 1, 2.0, 20.0), Some(Phase::SingleContact)),
        (at(0.13, 2, 1.0, 10.0), Some(Phase::DoubleContact)),
        (at(0.20, 2, 0.2, 2.0), None),
        (at(0.30, 2, 0.07, 1.0), Some(Phase::Stop)),
        // Stopped: contacts changing no longer matter until it settles.
        (at(0.40, 1, 0.06, 0.5), None),
        (at(0.50, 2, 0.04, 0.5), None),
        (at(0.60, 2, 0.04, 0.05), Some(Phase::Settled)),
        (at(0.70, 1, 0.5, 5.0), None),
    ];
    for (input, expected) in script {
        assert_eq!(m.update(&input), expected, "at t = {}", input.t);
    }
    assert_eq!(m.first_contact(), Some(0.01));
    let phases: Vec<Phase> = m.history.iter().map(|(_, p)| *p).collect();
    assert_eq!(
        phases,
        [
            Phase::PreLanding,
            Phase::SingleContact,
            Phase::Flight,
            Phase::SingleContact,
            Phase::DoubleContact,
            Phase::Stop,
            Phase::Settled
        ]
    );
}

#[test]
fn no_stop_signal_while_falling_or_right_after_touchdown() {
    let mut m = PhaseMachine::new(RULES, 0.0);
    // Slow while still falling (released at rest): not a stop.
    assert_eq!(m.update(&at(0.0, 0, 0.0, 9.81)), None);
    assert_eq!(
        m.update(&at(0.10, 2, 0.01, 30.0)),
        Some(Phase::DoubleContact)
    );
    // Slow, but within stop_after of the first touchdown.
    assert_eq!(m.update(&at(0.14, 2, 0.01, 30.0)), None);
    assert_eq!(m.update(&at(0.16, 2, 0.01, 30.0)), Some(Phase::Stop));
    // Slow but still accelerating: stopped, not settled.
    assert_eq!(m.update(&at(0.17, 2, 0.01, 0.2)), None);
    assert_eq!(m.phase(), Phase::Stop);
}
