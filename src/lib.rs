//! The flockd daemon library: config loading, the controller, the mission state machine, the
//! simulator and the runtime wiring that both `main.rs` and the integration tests use.

pub use flockd_core::{control, mission};

pub mod check;
pub mod config;
pub mod ground;
pub mod operator;
pub mod record;
pub mod replay;
pub mod runtime;
pub mod scan;
pub mod sim;
