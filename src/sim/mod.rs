//! The built-in simulator: the world that flies N emulated Crazyflies (crate `flockd-cfsim`,
//! re-exported as [`cf`], [`firmware`], [`plant`], [`udp_server`]) under scripted noise, faults
//! and disturbances, in lock-step simulated time or paced to the wall clock.

pub mod realtime;
pub mod run;
pub mod serve;
pub mod session;
pub mod world;

pub use cfsim as cf;
pub use cfsim::{firmware, plant, udp_server};
