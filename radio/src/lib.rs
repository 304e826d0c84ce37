//! flockd's radio crate: the Crazyradio driver over a USB seam, the emulated dongle, the
//! per-Crazyflie link layer and the radio scheduler, and URIs. The CRTP codec is its own crate
//! (`flockd-crtp`), re-exported here as [`crtp`]. Connection policy (what to fly, when to land)
//! belongs to the daemon, not here.
#![deny(missing_docs)]

pub use crtp;
pub mod dongle;
pub mod link;
pub mod uri;
