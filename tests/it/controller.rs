//! Controllers: hold, passive, and the replay table with its file errors.

use catland_runtime::control::controller::{
    Controller, HoldPosture, Observation, Passive, ReplayTable,
};

fn at(t: f64) -> Observation<'static> {
    Observation {
        t,
        q: &[],
        qd: &[],
        qdd: &[],
        contacts: &[],
        joints: &[],
    }
}

const JOINTS: [&str; 2] = ["qa", "qb"];

#[test]
fn replay_is_a_zero_order_hold_of_the_table() {
    let text = "# commands\nt,qb,qa\n0.0,1.0,-1.0\n0.05,2.0,-2.0\n\n0.1,0.0,0.5\n";
    let mut table = ReplayTable::parse_csv(text, &JOINTS).unwrap();
    assert_eq!(table.times, vec![0.0, 0.05, 0.1]);
    // Columns are matched by name, not by position.
    assert_eq!(table.command(&at(0.0)).unwrap().velocity, vec![-1.0, 1.0]);
    assert_eq!(table.command(&at(0.049)).unwrap().velocity, vec![-1.0, 1.0]);
    assert_eq!(table.command(&at(0.05)).unwrap().velocity, vec![-2.0, 2.0]);
    assert_eq!(table.command(&at(7.0)).unwrap().velocity, vec![0.5, 0.0]);
    let late = ReplayTable::parse_csv("t,qa,qb\n0.5,1,1\n", &JOINTS).unwrap();
    let mut late = late;
    assert_eq!(
        late.command(&at(0.1)).unwrap().velocity,
        vec![0.0, 0.0],
        "zero before the first row"
    );
}

#[test]
fn replay_table_errors_name_the_line() {
    let cases = [
        ("", "empty command table"),
        ("time,qa,qb\n", "the first column must be `t`"),
        ("t,qa\n0,1\n", "no column for joint `qb`"),
        ("t,qa,qb,qc\n0,1,2,3\n", "unknown column `qc`"),
        ("t,qa,qb\n0,1\n", "line 2: 2 values; expected 3"),
        ("t,qa,qb\n0,1,x\n", "line 2:"),
        ("t,qa,qb\n0,1,2\n0,1,2\n", "line 3: times must increase"),
        ("t,qa,qb\n0,1,inf\n", "line 2: inf is not a finite number"),
        ("t,qa,qb\n", "no rows"),
    ];
    for (text, expected) in cases {
        let e = ReplayTable::parse_csv(text, &JOINTS).unwrap_err();
        assert!(e.contains(expected), "`{e}` lacks `{expected}`");
    }
}

#[test]
fn hold_commands_zero_and_passive_turns_motors_off() {
    let mut hold = HoldPosture { joints: 3 };
    assert!(hold.powered());
    let c = hold.command(&at(1.0)).unwrap();
    assert_eq!(c.velocity, vec![0.0; 3]);
    assert_eq!(c.feedforward, vec![0.0; 3]);
    assert!(!Passive { joints: 3 }.powered());
}
