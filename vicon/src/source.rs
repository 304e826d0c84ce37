//! The [`MocapSource`] seam (a small sync trait every mocap input implements), the crate
//! [`Error`] with its [`ErrorKind`], and [`RxStats`], the counters every source keeps, one per
//! rejection reason. Sources: [`crate::udp::source::UdpObjectSource`],
//! [`crate::ds::client::DataStreamSource`], [`crate::capture::ReplaySource`].

use crate::body::MocapFrame;
use crate::capture::CaptureError;
use crate::ds::wire::DsError;
use crate::udp::wire::UdpError;
use flocktime::Duration;

/// A mocap input. One thread owns it and calls [`MocapSource::recv_timeout`] in a loop.
pub trait MocapSource {
    /// Wait at most about `timeout` for the next decoded frame. `Ok(None)`: nothing valid arrived
    /// (rejected input is counted in [`MocapSource::stats`], never returned as an error).
    /// The frame is a buffer the source reuses; copy what you keep.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<&MocapFrame>, Error>;

    /// The counters so far.
    fn stats(&self) -> RxStats;
}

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

/// Receive counters of a source; every rejection reason has its own counter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RxStats {
    /// Datagrams (UDP) or packets (DataStream, replay records) received.
    pub received: u64,
    /// Bytes received.
    pub bytes: u64,
    /// Frames decoded and handed on.
    pub frames: u64,
    /// UDP: datagrams from an address other than the configured sender.
    pub bad_sender: u64,
    /// Datagram/packet larger than the protocol allows.
    pub oversize: u64,
    /// UDP: shorter than the header.
    pub truncated: u64,
    /// UDP: item count does not fit the length.
    pub item_count: u64,
    /// UDP: unknown item id.
    pub item_id: u64,
    /// UDP: object data size ≠ 72.
    pub item_size: u64,
    /// Name not terminated, empty, too long or not printable ASCII.
    pub bad_name: u64,
    /// NaN or infinite value.
    pub non_finite: u64,
    /// More bodies than a frame holds.
    pub too_many_bodies: u64,
    /// DataStream: packet tag is not "Objects".
    pub bad_tag: u64,
    /// DataStream: an item or field runs past its enclosing length, or a count is implausible.
    pub malformed: u64,
    /// DataStream: rotation matrix not orthonormal.
    pub bad_rotation: u64,
    /// DataStream: protocol sequence broken (e.g. first packet lacks ObjectEnums).
    pub sequence: u64,
    /// DataStream: server refused because it declared Y-up.
    pub y_up: u64,
    /// DataStream: successful connects (handshake done).
    pub connects: u64,
    /// DataStream: connection attempts that failed, and connections lost.
    pub disconnects: u64,
    /// DataStream: times ServerPush produced nothing and ClientPull took over.
    pub pull_fallbacks: u64,
    /// Socket/file errors other than timeouts.
    pub io_errors: u64,
}

impl RxStats {
    /// Count one rejected UDP datagram under its reason.
    pub fn count_udp(&mut self, e: UdpError) {
        let c = match e {
            UdpError::Truncated { .. } => &mut self.truncated,
            UdpError::ItemCount { .. } => &mut self.item_count,
            UdpError::ItemId { .. } => &mut self.item_id,
            UdpError::ItemSize { .. } => &mut self.item_size,
            UdpError::NameUnterminated { .. } | UdpError::NameInvalid { .. } => &mut self.bad_name,
            UdpError::NonFinite { .. } => &mut self.non_finite,
            UdpError::TooManyBodies { .. } => &mut self.too_many_bodies,
            UdpError::BufferTooSmall { .. } | UdpError::Unencodable => &mut self.malformed,
        };
        *c += 1;
    }

    /// Count one rejected DataStream packet (or session event) under its reason.
    pub fn count_ds(&mut self, e: DsError) {
        let c = match e {
            DsError::BadTag { .. } => &mut self.bad_tag,
            DsError::PacketTooLong { .. } => &mut self.oversize,
            DsError::Truncated { .. } | DsError::CountTooLarge { .. } => &mut self.malformed,
            DsError::NameInvalid | DsError::NameTooLong { .. } => &mut self.bad_name,
            DsError::NonFinite => &mut self.non_finite,
            DsError::BadRotation => &mut self.bad_rotation,
            DsError::TooManyBodies => &mut self.too_many_bodies,
            DsError::Sequence => &mut self.sequence,
            DsError::YUp => &mut self.y_up,
        };
        *c += 1;
    }

    /// Total of all rejection counters.
    pub fn rejected(&self) -> u64 {
        self.bad_sender
            + self.oversize
            + self.truncated
            + self.item_count
            + self.item_id
            + self.item_size
            + self.bad_name
            + self.non_finite
            + self.too_many_bodies
            + self.bad_tag
            + self.malformed
            + self.bad_rotation
            + self.sequence
            + self.y_up
    }
}
