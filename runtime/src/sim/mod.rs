//! The event-located hybrid simulator (SPEC.md §5–§6): the continuous flow
//! between events, the event functions, the servo and its command schedule,
//! and what a run reports.

mod active_set;
mod adaptive;
pub mod config;
pub mod dense;
pub mod dip;
pub mod events;
pub mod flow;
mod impact;
pub mod integrator;
pub mod outcome;
pub mod record;
mod sample;
pub mod servo;
pub mod simulate;

pub use simulate::{ErrorNorm, SimConfig, SimError, SpeedLimit, simulate};
