//! The live daemon's runtime: the threads of `flockd run` and their wiring. The mocap thread
//! writes a latest-value slot; the control thread runs the ground-station pipeline at 200 Hz on
//! absolute deadlines (optionally woken by a new mocap frame) with period/jitter/deadline-miss
//! statistics; one radio thread per dongle (plus one for `udp://` robots) owns the radio, acts on
//! the shared kill epoch directly and reports link health; a recorder thread writes the run
//! folder from a bounded, drop-and-count feed. Shutdown is a stop flag plus ordered joins; a
//! panicking thread makes the others land (or kill, if it was the control thread).
//!
//! Layout: [`shared`] (slots, doorbells, shared state), [`stats`] (histograms, loop stats),
//! [`control`], [`radio`], [`udp`], [`mocap`], [`recorder`] (thread cores and bodies),
//! [`services`] + [`toc_cache`] (the Crazyflie services at connect: firmware parameters,
//! the telemetry log block, TOCs cached on disk by CRC), [`daemon`] (build with injected seams, spawn, shutdown; the real seams), [`lockstep`] (the same
//! cores stepped deterministically under a `SimClock`). The operator side lives in
//! `crate::operator`.

pub mod control;
pub mod daemon;
pub mod emulated;
pub mod lockstep;
pub mod mocap;
pub mod priority;
pub mod radio;
pub mod recorder;
pub mod services;
pub mod shared;
pub mod stats;
pub mod toc_cache;
pub mod udp;

pub use control::{ControlCore, Trigger};
pub use daemon::{mocap_source, open_dongles, Daemon, DaemonHandle, DaemonOptions, DaemonReport};
pub use lockstep::LockStep;
pub use shared::{ExitReason, Shared, StatusView, UavLink};

/// Why the daemon could not be built or started.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// A dongle could not be opened.
    #[error("dongle {0}: {1}")]
    Dongle(String, ::radio::dongle::Error),
    /// A robot's URI names a dongle that was not opened.
    #[error("robot {robot}: no open dongle {dongle}")]
    NoDongleFor {
        /// Robot name.
        robot: String,
        /// The selector.
        dongle: String,
    },
    /// A robot's URI kind cannot be flown.
    #[error("robot {robot}: URI {uri} cannot be flown by flockd run (use radio:// or udp://)")]
    UnsupportedUri {
        /// Robot name.
        robot: String,
        /// The URI.
        uri: String,
    },
    /// A UDP link could not be opened.
    #[error("robot {0}: {1}")]
    Udp(String, ::radio::link::udp::UdpError),
    /// A radio core could not be built.
    #[error("{0}")]
    Radio(self::radio::RuntimeRadioError),
    /// The ground-station stages were refused.
    #[error("ground station: {0}")]
    Ground(String),
    /// The mocap source could not be opened.
    #[error("mocap: {0}")]
    Mocap(String),
    /// A thread could not be started.
    #[error("cannot start thread {0}: {1:?}")]
    Spawn(String, std::io::ErrorKind),
    /// A consistency check failed (a bug).
    #[error("internal: {0}")]
    Internal(&'static str),
}
