//! The flockd daemon library: config loading, the controller, the mission state machine, the
//! simulator, the runtime wiring that both `main.rs` and the integration tests use, and the body
//! of every subcommand (`cmd`, one module per command).

pub use flockd_core::{control, mission};

pub mod check;
pub mod cmd;
pub mod config;
pub mod ground;
pub mod operator;
pub mod plan;
pub mod record;
pub mod replay;
pub mod runtime;
pub mod scan;
pub mod sim;
