//! flockd's pure core: the paper's controller ([`control`]: consensus, trust, gains, the bound,
//! the per-tick stage), the mission state machine and scripts ([`mission`]), the Steps 1–4
//! pipeline from mocap frames to commands ([`pipeline`]) and the control core that adds the link
//! gate and Step 5, the uplink ([`station`]). Nothing here reads a clock, opens a
//! socket, spawns a thread or knows the YAML config: time is an argument and configuration
//! arrives as typed values. The simulator, the live daemon and replay all drive this code.
#![deny(missing_docs)]

pub mod control;
pub mod mission;
pub mod pipeline;
pub mod station;
