//! The per-Crazyflie link layer and the radio scheduler: safelink sequencing ([`safelink`]),
//! link statistics and the link-quality figure ([`stats`]), the connection state machine with
//! resend-on-no-ack and downlink polling ([`connection`]), the `udp://` link ([`udp`]), the
//! many-Crazyflies-per-dongle scheduler ([`scheduler`]) and the radio budget ([`budget`]).
//!
//! Everything here except `udp` is pure: it takes `now` and never reads a clock or touches USB.
//! The radio thread wires a [`connection::Link`] per Crazyflie to a `dongle::Crazyradio`.

pub mod budget;
pub mod connection;
pub mod safelink;
pub mod scheduler;
pub mod stats;
pub mod udp;

pub use connection::{Link, LinkConfig, LinkState, TxResult};
pub use stats::{LinkHealth, LinkStats, StatsConfig};

/// Largest radio frame: CRTP header plus up to 31 data bytes (the firmware takes 30).
pub const MAX_FRAME_LEN: usize = 32;

/// One radio frame (CRTP header + data), stored inline.
#[derive(Clone, Copy, PartialEq, Eq, Default)]
pub struct Frame {
    buf: [u8; MAX_FRAME_LEN],
    len: u8,
}

impl std::fmt::Debug for Frame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Frame({:02X?})", self.bytes())
    }
}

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
}

impl Frame {
    /// A frame from bytes (1-32).
    pub fn new(bytes: &[u8]) -> Result<Self, LinkError> {
        if bytes.is_empty() || bytes.len() > MAX_FRAME_LEN {
            return Err(LinkError::FrameLength(bytes.len()));
        }
        let mut f = Frame::default();
        if let Some(d) = f.buf.get_mut(..bytes.len()) {
            d.copy_from_slice(bytes);
        }
        f.len = bytes.len() as u8;
        Ok(f)
    }

    /// The bytes.
    pub fn bytes(&self) -> &[u8] {
        self.buf.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// The header byte (0 for an empty frame).
    pub fn header(&self) -> u8 {
        self.buf.first().copied().unwrap_or(0)
    }

    /// Replace the header byte.
    pub fn set_header(&mut self, h: u8) {
        if let Some(b) = self.buf.first_mut() {
            *b = h;
        }
    }

    /// Length in bytes.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    /// True when empty (only the default value).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}
