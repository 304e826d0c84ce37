//! The daemon's runtime: the thread shells of `flockd run` and their wiring. The mocap thread
//! writes a latest-value slot; the control thread runs the pure control core
//! (`flockd_core::station`, Steps 1–5) at 200 Hz on absolute deadlines (optionally woken by a
//! new mocap frame) with period/jitter/deadline-miss statistics; one radio thread per lane (a
//! dongle, or the `udp://` peers) owns its link, acts on the kill switch directly and reports
//! link status; a recorder thread writes the run folder from a bounded, drop-and-count feed.
//! Threads exchange typed messages and latest-value slots only ([`wires`]). Shutdown is a stop
//! flag plus ordered joins; a panicking thread makes the others land (or kill, if it was the
//! control thread). The simulator builds the same daemon and steps the same shells in simulated
//! time ([`lockstep`]).
//!
//! Layout: [`wires`] (slots, doorbells, kill switch, lifecycle, per-thread ports), [`shell`]
//! (the shell trait and the OS-thread driver), [`control`], [`radio`], [`mocap`], [`recorder`]
//! (the shells and thread bodies), [`status`] (the operator's view), [`stats`] (histograms, loop
//! stats), [`services`] + [`toc_cache`] (the Crazyflie services at connect: firmware
//! parameters, the telemetry log block, TOCs cached on disk by CRC), [`daemon`] (build with
//! injected seams, spawn, shutdown; the real seams), [`lockstep`] (the shells stepped in one
//! thread under simulated time), [`vtime`] (the real thread bodies run one step at a time in
//! simulated time), [`emulated`] (emulated dongles and mocap for `--emulated`). The
//! operator side lives in `crate::operator`.

pub mod control;
pub mod daemon;
pub mod emulated;
pub mod fwlog;
pub mod lockstep;
pub mod mocap;
pub mod node_serve;
pub mod nodes;
pub mod priority;
pub mod radio;
pub mod recorder;
pub mod services;
pub mod shell;
pub mod stats;
pub mod status;
pub mod toc_cache;
pub mod vtime;
pub mod wires;

pub use control::{ControlShell, Trigger};
pub use daemon::{
    build_core, mocap_source, open_dongles, Daemon, DaemonHandle, DaemonOptions, DaemonReport,
};
pub use lockstep::LockStep;
pub use status::StatusView;
pub use wires::{ExitReason, OperatorPort};

/// Why the daemon could not be built or started.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// A dongle could not be opened.
    #[error("dongle {0}: {1}{advice}", advice = if .1.is_permission_denied() { format!(" — {}", ::radio::dongle::PERMISSION_ADVICE) } else { String::new() })]
    Dongle(String, ::radio::dongle::Error),
    /// Robots name a radio node, but this daemon has no way to reach nodes.
    #[error("robots on radio node {node}: this daemon cannot reach radio nodes (they need the `zenoh` feature: cargo build --features zenoh, and a `zenoh:` section)")]
    NoNodes {
        /// The node.
        node: String,
    },
    /// A radio node's lane could not be opened.
    #[error("radio node {node}: {why}")]
    NodeTransport {
        /// The node.
        node: String,
        /// Why.
        why: String,
    },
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
    /// A radio lane could not be built.
    #[error("radio: {0}")]
    Radio(String),
    /// The ground-station stages were refused.
    #[error("ground station: {0}")]
    Ground(String),
    /// The mocap source could not be opened.
    #[error("mocap: {0}")]
    Mocap(String),
    /// The run folder cannot be written: nothing may fly unrecorded unless the operator says so.
    #[error("cannot record the flight (fix the folder, recording.out_dir or --record-dir, or pass --no-record to fly unrecorded)")]
    Record(#[source] crate::record::RecordError),
    /// A thread could not be started.
    #[error("cannot start thread {0}: {1}")]
    Spawn(String, std::io::ErrorKind),
    /// A consistency check failed (a bug).
    #[error("internal: {0}")]
    Internal(&'static str),
}
