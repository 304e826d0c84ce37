//! The CRTP packet codec: one `Repr`-style type per message the daemon sends or receives,
//! each with `parse(&[u8])`, `emit(&mut [u8])` and `buffer_len()` that mirror each other.
//! Pure and allocation-free. It owns the header byte, the 30-byte payload limit, every
//! subsystem's payload layout and the protocol-version choice of wire form ([`intent`]).
//! It does **not** own the Crazyradio USB status byte or the CR2 inline header
//! (`radio::dongle`), safelink sequencing (the link layer) or URIs (`radio::uri`).
//!
//! # Sign and unit conventions (decided once, here)
//! Every field carries the value **as the Crazyflie firmware uses it internally**, in a
//! z-up world frame, with units in the field name:
//! - `roll_deg`, `pitch_deg`: exactly the firmware's attitude setpoint. The wire carries them
//!   unchanged. (cflib negates pitch in `send_setpoint` and `send_setpoint_manual`, so cflib's
//!   `pitch=-2.25` is our `pitch_deg: 2.25`; see the golden tests.)
//! - `yaw_rate_dps`: counter-clockwise-positive (seen from above, z up), the firmware's
//!   internal `attitudeRate.yaw`. Where the firmware negates the received value (legacy RPYT on
//!   port 3, generic types 1/2/5), the **encoder negates** and the parser negates back, so the
//!   wire value is `-yaw_rate_dps` there; types 8/9/10/11 carry it unchanged. Negation maps a
//!   zero of either sign to `+0.0` (so zero emits `00 00 00 00`).
//! - `yaw_deg` / `yaw_rad`: absolute heading, counter-clockwise-positive.
//! - Full-state and packed-pose fields are the wire integers (`x_mm`, `mradps`), with
//!   rounding constructors from SI units.
//!
//! # Layout
//! [`header`] (port/header/packet), [`commander`] (port 3), [`generic`] (port 7), [`hl`] (port 8),
//! [`localization`] (port 6), [`supervisor`] (port 9), [`platform`] (port 13), [`link`] (port 15),
//! [`toc`], [`param`] (port 2), [`log`] (port 5), [`console`] (port 0), [`quat`], [`dispatch`]
//! (decode any packet by endpoint and direction), [`intent`]
//! (protocol-dependent encoders), [`fuzz`] (never-panic bodies).

#![deny(missing_docs)]

/// Declares a `Copy` enum with an explicit `Unknown(u8)` variant and total `From<u8>` /
/// `From<Enum> for u8` conversions (every byte maps to a variant).
macro_rules! total_enum {
    ($(#[$m:meta])* pub enum $name:ident { $($(#[$vm:meta])* $var:ident = $val:expr,)+ }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vm])* $var,)+
            /// A byte with no named meaning (kept, never rejected).
            Unknown(u8),
        }
        impl From<u8> for $name {
            fn from(v: u8) -> Self {
                match v {
                    $($val => Self::$var,)+
                    other => Self::Unknown(other),
                }
            }
        }
        impl From<$name> for u8 {
            fn from(v: $name) -> u8 {
                match v {
                    $($name::$var => $val,)+
                    $name::Unknown(o) => o,
                }
            }
        }
    };
}
pub(crate) use total_enum;

/// Implements [`Message`] for a payload type living on one port/channel.
macro_rules! impl_message {
    ($t:ty, $port:expr, $ch:expr) => {
        impl $crate::Message for $t {
            const PORT: $crate::CrtpPort = $port;
            const CHANNEL: u8 = $ch;
        }
    };
}

pub mod commander;
pub mod console;
pub mod dispatch;
mod error;
pub mod frame;
pub mod fuzz;
pub mod generic;
pub mod header;
pub mod hl;
pub mod intent;
pub mod link;
pub mod localization;
pub mod log;
pub mod param;
pub mod platform;
pub mod quat;
pub mod supervisor;
pub mod text;
pub mod toc;
mod wire;

pub use error::{CrtpError, FwStatus};
pub use frame::Frame;
pub use header::{CrtpHeader, CrtpPacket, CrtpPort};
pub use intent::ProtocolVersion;

/// Maximum CRTP data bytes after the header (`CRTP_MAX_DATA_SIZE`).
pub const MAX_PAYLOAD: usize = 30;

/// A payload codec: `parse` and `emit` mirror each other over the bytes after the header.
pub trait Payload: Sized {
    /// Decode from the payload bytes (header excluded). Rejects trailing bytes.
    fn parse(payload: &[u8]) -> Result<Self, CrtpError>;
    /// Encode into `buf`; returns the number of bytes written (= [`Payload::buffer_len`]).
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError>;
    /// Encoded payload length.
    fn buffer_len(&self) -> usize;
}

/// A payload that always lives on one port and channel.
pub trait Message: Payload {
    /// Its port.
    const PORT: CrtpPort;
    /// Its channel (0-3).
    const CHANNEL: u8;

    /// The packet, with default link bits.
    fn to_packet(&self) -> Result<CrtpPacket, CrtpError> {
        CrtpPacket::from_message(self)
    }
    /// Decode from a packet, checking the endpoint.
    fn from_packet(p: &CrtpPacket) -> Result<Self, CrtpError> {
        p.to_message()
    }
}
