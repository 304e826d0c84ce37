//! The operator side of the live daemon: keys ([`keys`], a pure key → command map), the status
//! text ([`view`], pure), the terminal ([`term`], the only module that touches the terminal:
//! crossterm raw mode, restored on exit and on panic), the local control socket ([`socket`]:
//! Unix, mode 0600, connections from another user refused; and the `flockd ctl` client), and
//! [`run`]: the tokio side (socket server, Ctrl-C / SIGTERM: first lands then exits, second kills,
//! counted by [`interrupt`], which the terminal's Ctrl-C shares) around a running
//! `runtime::DaemonHandle`, plus the `flockd run` entry point; [`foxglove`]: the live Foxglove
//! WebSocket view.

pub mod api;
pub mod foxglove;
pub mod interrupt;
pub mod keys;
pub mod run;
pub mod socket;
pub mod term;
pub mod view;
#[cfg(feature = "zenoh")]
pub mod zenoh_bridge;
#[cfg(feature = "zenoh")]
pub mod zenoh_node;

pub use run::{run_live, supervise, OperatorOptions};

/// Errors of the operator side.
#[derive(Debug, thiserror::Error)]
pub enum OperatorError {
    /// The config could not be loaded.
    #[error("config {path}: {source}")]
    Config {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: crate::config::ConfigError,
    },
    /// The daemon could not be built or started.
    #[error(transparent)]
    Runtime(#[from] crate::runtime::RuntimeError),
    /// Nothing listens on the control socket.
    #[error("no flockd daemon is listening on {}: start `flockd run CONFIG` (or pass the daemon's --socket)", .0.display())]
    NoDaemon(std::path::PathBuf),
    /// The control socket failed.
    #[error("control socket {}", path.display())]
    Socket {
        /// The socket path.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The terminal could not be set up.
    #[error("terminal: {0}")]
    Terminal(std::io::Error),
    /// The tokio runtime could not be built.
    #[error("async runtime: {0}")]
    Tokio(std::io::Error),
    /// The daemon replied with an error.
    #[error("daemon refused: {0}")]
    Refused(String),
    /// The live view cannot start.
    #[error(transparent)]
    Live(#[from] foxglove::LiveError),
    /// The live view asked for on a flight that is not recorded.
    #[error("--foxglove needs the flight recorded (the live view is fed by the recorder thread): drop --no-record, or set recording.enabled: true")]
    LiveNeedsRecording,
    /// A `zenoh:` section in a flockd built without Zenoh.
    #[error("the config has a `zenoh:` section but this flockd was built without Zenoh: install it with `cargo install --path . --features zenoh` (or remove the section)")]
    ZenohNotBuilt,
    /// The Zenoh session could not start.
    #[cfg(feature = "zenoh")]
    #[error(transparent)]
    Zenoh(#[from] self::zenoh_bridge::ZenohError),
}
