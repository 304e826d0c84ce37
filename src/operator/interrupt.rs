//! The interrupt counter (Ctrl-C, SIGTERM): the first interrupt lands then exits, the next kills.
//! Shared by the signal handler in [`super::run`] and the terminal's Ctrl-C in [`super::term`];
//! what a command does is the mission's business, this only counts and sends.

use std::sync::atomic::{AtomicU32, Ordering};

use crate::mission::OperatorCommand;
use crate::runtime::OperatorPort;

/// Counts interrupts (Ctrl-C, SIGTERM): the first lands then exits, the next kills.
#[derive(Debug, Default)]
pub struct Interrupts {
    n: AtomicU32,
}

impl Interrupts {
    /// Handle one interrupt; returns what it did.
    pub fn interrupt(&self, shared: &OperatorPort) -> &'static str {
        if self.n.fetch_add(1, Ordering::SeqCst) == 0 {
            shared.command(OperatorCommand::Quit);
            tracing::warn!("interrupt: landing, then exit (again to kill)");
            "interrupt: landing, then exit (again to KILL)"
        } else {
            shared.command(OperatorCommand::Kill);
            shared.command(OperatorCommand::Quit);
            tracing::error!("second interrupt: kill");
            "second interrupt: KILL"
        }
    }
}
