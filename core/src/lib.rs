//! flockd's pure core: the paper's controller ([`control`]: consensus, trust, gains, the bound,
//! the per-tick stage), the mission state machine and scripts ([`mission`]), the Steps 1–4
//! pipeline from mocap frames to commands ([`pipeline`]). Nothing here reads a clock, opens a
//! socket, spawns a thread or knows the YAML config: time is an argument and configuration
//! arrives as typed values. The simulator, the live daemon and replay all drive this code.
#![deny(missing_docs)]

pub mod control;
pub mod mission;
pub mod pipeline;
