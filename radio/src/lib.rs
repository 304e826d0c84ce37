//! flockd's radio crate: the CRTP codec, the Crazyradio driver over a USB seam, the emulated dongle,
//! the per-Crazyflie link layer and the radio scheduler. Connection policy (what to fly, when to
//! land) belongs to the daemon, not here.
#![deny(missing_docs)]

pub mod crtp;
pub mod dongle;
pub mod link;
pub mod uri;
