//! The event-located hybrid simulator (SPEC.md §5–§6): the continuous flow
//! between events, the event functions, the servo and its command schedule,
//! and what a run reports.

pub mod events;
pub mod flow;
pub mod record;
pub mod servo;
pub mod simulate;

pub use simulate::{SimConfig, SimError, SpeedLimit, simulate};
