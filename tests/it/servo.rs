//! Servo law and command schedule (SPEC.md §6): saturation, command
//! clamping, zero-order hold, delay, continuity of the reference.

use catland_runtime::control::controller::Command;
use catland_runtime::sim::servo::{CommandSchedule, Servo};

fn servo() -> Servo {
    Servo {
        kp: 1.2,
        kd: 1.2,
        max_torque: 1.67,
        max_speed: 6.2,
        envelope: false,
    }
}

fn command(v: f64) -> Command {
    Command {
        velocity: vec![v],
        feedforward: vec![0.1],
        reference: None,
    }
}

#[test]
fn pd_law_with_feedforward_and_saturation() {
    let s = servo();
    // τ = τ_ff + Kp (q_d − q) + Kd (q̇_d − q̇)
    let t = s.torque(0.1, 0.5, 1.0, 0.2, 0.4);
    assert!((t.demanded - (0.1 + 1.2 * 0.3 + 1.2 * 0.6)).abs() < 1e-15);
    assert_eq!(t.applied, t.demanded);
    let big = s.torque(0.0, 3.0, 0.0, 0.0, 0.0);
    assert!((big.demanded - 3.6).abs() < 1e-15);
    assert_eq!(big.applied, 1.67);
    assert_eq!(s.torque(0.0, -3.0, 0.0, 0.0, 0.0).applied, -1.67);
    // A command beyond the motor's speed limit is clamped before the law.
    let fast = s.torque(0.0, 0.0, 100.0, 0.0, 0.0);
    assert!((fast.demanded - 1.2 * 6.2).abs() < 1e-12);
}

#[test]
fn commands_take_effect_after_the_delay_and_hold() {
    let mut sched = CommandSchedule::holding(&[0.3]);
    assert_eq!(sched.reference(0, 0.5), 0.3);
    assert_eq!(sched.velocity(0), 0.0);
    // Computed at 0.00, effective at 0.01 (delay h = 0.01).
    sched.push(0.01, command(2.0));
    sched.push(0.02, command(-1.0));
    assert_eq!(sched.next_change(), Some(0.01));
    assert!(!sched.advance_to(0.005), "nothing due yet");
    assert_eq!(sched.velocity(0), 0.0);
    assert!(sched.advance_to(0.01));
    assert_eq!(sched.velocity(0), 2.0);
    assert_eq!(sched.feedforward(0), 0.1);
    assert_eq!(sched.next_change(), Some(0.02));
    // q_d integrates the held command: 0.3 + 2 (t − 0.01).
    assert!((sched.reference(0, 0.015) - 0.31).abs() < 1e-15);
    assert!(sched.advance_to(0.02));
    // Continuous across the change, then slope −1.
    assert!((sched.reference(0, 0.02) - 0.32).abs() < 1e-15);
    assert!((sched.reference(0, 0.03) - 0.31).abs() < 1e-15);
    assert_eq!(sched.next_change(), None);
}

#[test]
fn several_due_commands_apply_in_order() {
    let mut sched = CommandSchedule::holding(&[0.0]);
    sched.push(0.01, command(1.0));
    sched.push(0.02, command(3.0));
    assert!(sched.advance_to(0.025));
    assert_eq!(sched.velocity(0), 3.0);
    // 1 rad/s for 0.01 s, then 3 rad/s from 0.02.
    assert!((sched.reference(0, 0.03) - (0.01 + 0.03)).abs() < 1e-15);
}

#[test]
fn a_command_with_its_own_reference_restarts_q_d_there() {
    let mut sched = CommandSchedule::holding(&[0.0]);
    sched.push(0.01, command(1.0));
    sched.push(
        0.02,
        Command {
            reference: Some(vec![0.5]),
            ..command(-2.0)
        },
    );
    assert!(sched.advance_to(0.01));
    assert!((sched.reference(0, 0.02) - 0.01).abs() < 1e-15);
    assert!(sched.advance_to(0.02));
    // Restarted at 0.5 when it took effect, then slope −2.
    assert!((sched.reference(0, 0.02) - 0.5).abs() < 1e-15);
    assert!((sched.reference(0, 0.03) - 0.48).abs() < 1e-15);
}

/// The torque–speed envelope (SPEC.md §5, `speed_limit: Envelope`): the
/// torque available in the direction of motion falls linearly from T_lim at
/// rest to 0 at u_lim and brakes beyond it; against the motion it is T_lim.
#[test]
fn envelope_bounds_fall_linearly_with_speed() {
    let s = Servo {
        envelope: true,
        ..servo()
    };
    let (t, u) = (1.67, 6.2);
    let close =
        |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12;
    assert!(close(s.torque_bounds(0.0), (-t, t)));
    assert!(close(s.torque_bounds(0.5 * u), (-t, 0.5 * t)));
    assert!(close(s.torque_bounds(-0.5 * u), (-0.5 * t, t)));
    assert!(close(s.torque_bounds(u), (-t, 0.0)));
    assert!(close(s.torque_bounds(2.0 * u), (-t, -t)));
    assert!(close(s.torque_bounds(-3.0 * u), (t, t)));
    // The law saturates against the envelope: a large forward demand at
    // 3/4 of the speed limit gets a quarter of T_lim.
    let tau = s.torque(0.0, 10.0, 0.0, 0.0, 0.75 * u);
    assert!((tau.applied - 0.25 * t).abs() < 1e-12, "{tau:?}");
    // Without the envelope the limit is ±T_lim at every speed.
    assert!(close(servo().torque_bounds(2.0 * u), (-t, t)));
}

/// A command equal to the one in effect changes nothing (the hold
/// controllers send the same one every update, and the simulator then
/// does not settle its modes again); a different speed, feed-forward or
/// reference does.
#[test]
fn the_same_command_again_is_no_change() {
    let mut sched = CommandSchedule::holding(&[0.3, -0.2]);
    sched.push(0.01, Command::zero(2));
    assert!(!sched.advance_to(0.01), "zero speed again");
    assert_eq!(sched.reference(0, 0.5), 0.3);
    sched.push(
        0.02,
        Command {
            reference: Some(vec![0.3, -0.2]),
            ..Command::zero(2)
        },
    );
    assert!(!sched.advance_to(0.02), "the reference it already has");
    sched.push(
        0.03,
        Command {
            reference: Some(vec![0.3, -0.1]),
            ..Command::zero(2)
        },
    );
    assert!(sched.advance_to(0.03), "another reference");
    sched.push(
        0.04,
        Command {
            feedforward: vec![0.0, 0.1],
            ..Command::zero(2)
        },
    );
    assert!(sched.advance_to(0.04), "another feed-forward");
    sched.push(0.05, command_2(0.5));
    assert!(sched.advance_to(0.05), "another speed");
    // Moving at 0.5 rad/s: the same speed again, with no reference or with
    // the one q_d has reached (0.3 + 0.5 · 0.01 at 0.06), is no change; the
    // reference it had when the speed took effect is.
    sched.push(0.06, command_2(0.5));
    assert!(!sched.advance_to(0.06), "the same speed");
    let reached = sched.reference(0, 0.07);
    sched.push(
        0.07,
        Command {
            reference: Some(vec![reached, -0.1]),
            ..command_2(0.5)
        },
    );
    assert!(!sched.advance_to(0.07), "the reference q_d reached");
    sched.push(
        0.08,
        Command {
            reference: Some(vec![reached, -0.1]),
            ..command_2(0.5)
        },
    );
    assert!(sched.advance_to(0.08), "a reference q_d has left behind");
}

fn command_2(v: f64) -> Command {
    Command {
        velocity: vec![v, 0.0],
        ..Command::zero(2)
    }
}
