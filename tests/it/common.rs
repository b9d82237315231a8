//! Helpers the test modules share: running the `land` binary from the
//! package root and formatting its arguments.

use std::process::{Command, Output};

/// The package root: `models/`, `scenarios/` and `tests/models/` resolve
/// from here.
pub const MANIFEST_DIR: &str = env!("CARGO_MANIFEST_DIR");

/// `land` as a command (no arguments yet), without a backtrace setting
/// inherited from the environment.
pub fn land_command() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_land"));
    c.env_remove("RUST_BACKTRACE");
    c
}

/// Runs `land ARGS` from the package root.
pub fn land(args: &[&str]) -> Output {
    land_command()
        .args(args)
        .current_dir(MANIFEST_DIR)
        .output()
        .expect("run land")
}

/// Numbers as a `--q`-style comma-separated list, exactly (`{:?}`).
pub fn csv(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:?}"))
        .collect::<Vec<_>>()
        .join(",")
}
