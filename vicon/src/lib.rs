//! flockd's mocap crate: wire codecs for the Vicon Tracker UDP object stream and the DataStream
//! protocol, mocap sources, the fake Vicon and pose quality. Control decisions belong to the daemon.
//!
//! Layout: [`body`] (data model), [`rot`] (rotation conversions), [`udp`] (object stream codec and
//! receiver), [`ds`] (DataStream codec, session state, back-off, TCP client), [`source`] (the
//! [`MocapSource`] seam, receive counters), [`quality`] (pose quality and velocity),
//! [`capture`] (capture file format, recorder, replay), [`fake`] (fake Vicon sender/server),
//! [`fuzz`] (fuzz bodies run by stable tests). The crate [`Error`] (with [`ErrorKind`]) is defined
//! here, above the modules: it wraps the codec errors of `udp`, `ds` and `capture`, and the
//! sources in those modules return it.
#![deny(missing_docs)]

pub mod body;
pub mod capture;
pub mod ds;
pub mod fake;
pub mod fuzz;
pub mod integrity;
pub mod quality;
pub mod rot;
pub mod source;
pub mod udp;

pub use body::{Bodies, Body, BodyName, MocapFrame, Quat, MAX_BODIES, MAX_NAME_LEN};
pub use quality::{BodyEstimate, BodyStatus, PoseQuality, QualityConfig};
pub use source::{MocapSource, RxStats};

use capture::CaptureError;
use ds::wire::DsError;
use udp::wire::UdpError;

/// Errors of this crate's sources and tools.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A socket or file operation failed.
    #[error("I/O: {0}")]
    Io(#[from] std::io::Error),
    /// A UDP object-stream datagram was malformed (emit side; receivers count instead).
    #[error("UDP object stream: {0}")]
    Udp(#[from] UdpError),
    /// A DataStream packet was malformed or the session broke the protocol.
    #[error("DataStream: {0}")]
    Ds(#[from] DsError),
    /// The DataStream server declares Y-up axes (ApplicationInfo); flockd refuses to remap.
    #[error("the DataStream server streams Y-up axes; configure the Vicon system for Z-up")]
    YUpServer,
    /// A capture file is malformed.
    #[error("capture file: {0}")]
    Capture(#[from] CaptureError),
    /// The source has ended (replay exhausted) or the peer went away for good.
    #[error("source closed")]
    Closed,
    /// A setting is out of range (the text names it).
    #[error("invalid setting: {0}")]
    Config(&'static str),
}

/// Coarse class of an [`Error`], for retry decisions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// Socket/file trouble; usually worth a retry.
    Io,
    /// The peer sent something invalid; a reconnect may help.
    Protocol,
    /// The peer is configured in a way we refuse (Y-up); retrying will not help.
    Refused,
    /// The source has ended.
    Closed,
    /// Our own settings are wrong.
    Config,
}

impl Error {
    /// The class of this error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::Io(_) => ErrorKind::Io,
            Error::Udp(_) | Error::Ds(_) | Error::Capture(_) => ErrorKind::Protocol,
            Error::YUpServer => ErrorKind::Refused,
            Error::Closed => ErrorKind::Closed,
            Error::Config(_) => ErrorKind::Config,
        }
    }

    /// True when retrying (reconnecting) may succeed.
    pub fn is_transient(&self) -> bool {
        matches!(self.kind(), ErrorKind::Io | ErrorKind::Protocol)
    }
}
