//! The per-Crazyflie link layer and the radio scheduler: safelink sequencing ([`safelink`]),
//! link statistics and the link-quality figure ([`stats`]), the connection state machine with
//! resend-on-no-ack and downlink polling ([`connection`]), the `udp://` link ([`udp`]), lanes
//! served by a radio node on another machine ([`remote`], wire format [`node_wire`]), the
//! many-Crazyflies-per-dongle scheduler ([`scheduler`]) and the radio budget ([`budget`]).
//!
//! Everything here except `udp` is pure: it takes `now` and never reads a clock or touches USB.
//! The radio thread wires a [`connection::Link`] per Crazyflie to a `dongle::Crazyradio`.

pub mod budget;
pub mod connection;
pub mod lane;
pub mod node_wire;
pub mod remote;
pub mod safelink;
pub mod scheduler;
pub mod stats;
pub mod udp;
pub mod udp_lane;
pub mod will;

pub use connection::{Link, LinkConfig, LinkState, TxResult};
pub use crtp::frame::{Frame, FrameLengthError, MAX_FRAME_LEN};
pub use lane::{CrtpLink, DongleLane, LaneError, LinkReport, Polled};
pub use stats::{LinkHealth, LinkStats, StatsConfig};

/// Errors of the link layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LinkError {
    /// A frame must hold 1-32 bytes.
    #[error("frame length {0} is outside 1-32 bytes")]
    FrameLength(usize),
    /// A bounded queue is full.
    #[error("queue full ({capacity} entries)")]
    QueueFull {
        /// Its capacity.
        capacity: usize,
    },
    /// No link with this index.
    #[error("no link {0}")]
    NoSuchLink(usize),
    /// The radio node of a remote lane could not be sent the message.
    #[error("the radio node could not be reached")]
    NodeUnreachable,
    /// The lane's dongle cannot send broadcasts (a Crazyradio PA before firmware 99.55): send
    /// poses unicast ([`CrtpLink::can_broadcast`]).
    #[error("this dongle cannot broadcast (Crazyradio PA firmware before 99.55): send unicast")]
    BroadcastUnsupported,
}

impl From<FrameLengthError> for LinkError {
    fn from(e: FrameLengthError) -> Self {
        LinkError::FrameLength(e.0)
    }
}
