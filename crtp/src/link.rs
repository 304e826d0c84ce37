//! Link port 15 (§3.4, §4.9): echo (ch 0), link source (ch 1) and the null channel 3 as seen
//! by the nRF51 link layer (poll / empty ack, safelink enable/disable and its ack, radio
//! control). Safelink *sequencing* belongs to the link layer; this only encodes the bytes.

use super::text::Bytes30;
use super::wire::{Reader, Writer};
use super::{CrtpError, CrtpPort, Payload};

/// Echo (port 15 ch 0): returned unchanged by the firmware.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Echo {
    /// Opaque data (cflib sends `[00][f64 timestamp]`).
    pub data: Bytes30,
}

impl Payload for Echo {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        Ok(Echo {
            data: Bytes30::new(payload)?,
        })
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.put(self.data.as_bytes())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        self.data.len()
    }
}
impl_message!(Echo, CrtpPort::Link, 0);

/// Link-source request (port 15 ch 1): the single byte `00` (`FD 00` with cflib's header).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LinkSourceRequest;

impl Payload for LinkSourceRequest {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        if code != 0 {
            return Err(CrtpError::UnexpectedCode { code });
        }
        r.finish()?;
        Ok(LinkSourceRequest)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, 1)?;
        w.u8(0)?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        1
    }
}
impl_message!(LinkSourceRequest, CrtpPort::Link, 1);

/// Link-source reply (port 15 ch 1): 30 bytes, "Bitcraze Crazyflie" zero-padded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkSourceReply {
    /// The raw reply bytes (padding included).
    pub text: Bytes30,
}

impl LinkSourceReply {
    /// cflib's test: the reply starts with "Bitcraze Crazyflie".
    pub fn is_crazyflie(&self) -> bool {
        self.text.as_bytes().starts_with(b"Bitcraze Crazyflie")
    }
}

impl Payload for LinkSourceReply {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        Ok(LinkSourceReply {
            text: Bytes30::new(payload)?,
        })
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.put(self.text.as_bytes())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        self.text.len()
    }
}
impl_message!(LinkSourceReply, CrtpPort::Link, 1);

total_enum! {
    /// Radio-control command byte in `FF 03 <cmd> <value>`.
    pub enum RadioControlCode {
        /// 1: set channel.
        SetChannel = 1,
        /// 2: set data rate.
        SetDataRate = 2,
        /// 3: set TX power.
        SetTxPower = 3,
    }
}

/// The payload of a null packet (port 15 ch 3, header `(h & 0xF3) == 0xF3`), as the nRF51
/// interprets it. With the default header these are `FF`, `FF 05 01`, `FF 05 00`,
/// `FF 03 cmd val`. Parse of other null payloads fails with `UnexpectedCode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LinkControl {
    /// No payload: the host's poll packet, or the CF's empty ack (`F3`/`F7`).
    Empty,
    /// `05 01` / `05 00`: safelink enable/disable. The CF's ack repeats the same bytes.
    Safelink {
        /// Enable when true.
        enable: bool,
    },
    /// `03 cmd val`: radio control.
    RadioControl {
        /// What to set.
        command: RadioControlCode,
        /// The value.
        value: u8,
    },
}

impl Payload for LinkControl {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        if payload.is_empty() {
            return Ok(Self::Empty);
        }
        let code = r.u8()?;
        let v = match code {
            0x05 => {
                let b = r.u8()?;
                if b > 1 {
                    return Err(CrtpError::InvalidField {
                        field: "safelink flag",
                    });
                }
                Self::Safelink { enable: b == 1 }
            }
            0x03 => Self::RadioControl {
                command: r.u8()?.into(),
                value: r.u8()?,
            },
            _ => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        match *self {
            Self::Empty => {}
            Self::Safelink { enable } => {
                w.u8(0x05)?;
                w.bool(enable)?;
            }
            Self::RadioControl { command, value } => {
                w.u8(0x03)?;
                w.u8(command.into())?;
                w.u8(value)?;
            }
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        match self {
            Self::Empty => 0,
            Self::Safelink { .. } => 2,
            Self::RadioControl { .. } => 3,
        }
    }
}
impl_message!(LinkControl, CrtpPort::Link, 3);
