//! The CRTP header byte (port, link bits, channel; the null-packet rule) and [`CrtpPacket`],
//! a header plus up to 30 data bytes held inline. The meaning of the link bits (safelink
//! sequence bits) belongs to the link layer, not here.

use super::wire::Writer;
use super::{CrtpError, Message, Payload, MAX_PAYLOAD};

super::total_enum! {
    /// CRTP port (header bits 7-4). Ports 1 and 10-12 are unused and come out as `Unknown`.
    pub enum CrtpPort {
        /// 0: console text from the Crazyflie.
        Console = 0,
        /// 2: parameters.
        Param = 2,
        /// 3: legacy roll/pitch/yaw-rate/thrust commander.
        Commander = 3,
        /// 4: memory.
        Memory = 4,
        /// 5: logging.
        Log = 5,
        /// 6: localization (external position/pose).
        Localization = 6,
        /// 7: generic setpoints.
        GenericSetpoint = 7,
        /// 8: high-level commander.
        HighLevel = 8,
        /// 9: supervisor (protocol ≥ 12).
        Supervisor = 9,
        /// 13: platform (arming fallback, version queries).
        Platform = 13,
        /// 14: client-side debug (host only).
        Debug = 14,
        /// 15: link layer (echo, source, sink, null).
        Link = 15,
    }
}

/// A decoded CRTP header byte: `port << 4 | link_bits << 2 | channel`.
///
/// `link_bits` are bits 3-2. With safelink on, bit 3 is the uplink and bit 2 the downlink
/// sequence bit; the link layer rewrites them at send time. Messages built here use
/// [`CrtpHeader::DEFAULT_LINK_BITS`] (both set, as cflib does), so our bytes match §8.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CrtpHeader {
    /// Port, bits 7-4.
    pub port: CrtpPort,
    /// Channel 0-3, bits 1-0 (masked to 2 bits on emit).
    pub channel: u8,
    /// Bits 3-2 (0-3, masked on emit).
    pub link_bits: u8,
}

impl CrtpHeader {
    /// cflib sets both link bits on every packet (old-bootloader compatibility).
    pub const DEFAULT_LINK_BITS: u8 = 0b11;

    /// A header with [`Self::DEFAULT_LINK_BITS`].
    pub const fn new(port: CrtpPort, channel: u8) -> Self {
        CrtpHeader {
            port,
            channel,
            link_bits: Self::DEFAULT_LINK_BITS,
        }
    }

    /// Decode a header byte (total: every byte is a valid header).
    pub fn from_byte(b: u8) -> Self {
        CrtpHeader {
            port: CrtpPort::from(b >> 4),
            channel: b & 0x03,
            link_bits: (b >> 2) & 0x03,
        }
    }

    /// Encode. `Unknown` ports and out-of-range channel/link bits are masked to their field width.
    pub fn to_byte(self) -> u8 {
        ((u8::from(self.port) & 0x0F) << 4) | ((self.link_bits & 0x03) << 2) | (self.channel & 0x03)
    }

    /// The firmware's null-packet test, `(h & 0xF3) == 0xF3` (port 15, channel 3, any link bits).
    pub fn is_null(self) -> bool {
        self.to_byte() & 0xF3 == 0xF3
    }

    /// Same port and channel (link bits ignored).
    pub fn same_endpoint(self, other: CrtpHeader) -> bool {
        self.to_byte() & 0xF3 == other.to_byte() & 0xF3
    }

    /// This header with other link bits.
    pub fn with_link_bits(self, link_bits: u8) -> Self {
        CrtpHeader {
            link_bits: link_bits & 0x03,
            ..self
        }
    }
}

/// One CRTP packet: header plus 0-30 data bytes, inline (no heap).
#[derive(Debug, Clone, Copy)]
pub struct CrtpPacket {
    header: CrtpHeader,
    len: u8,
    data: [u8; MAX_PAYLOAD],
}

impl PartialEq for CrtpPacket {
    fn eq(&self, other: &Self) -> bool {
        self.header.to_byte() == other.header.to_byte() && self.data() == other.data()
    }
}
impl Eq for CrtpPacket {}

impl CrtpPacket {
    /// A packet from a header and payload (≤ 30 bytes).
    pub fn new(header: CrtpHeader, payload: &[u8]) -> Result<Self, CrtpError> {
        let mut data = [0u8; MAX_PAYLOAD];
        let dst = data
            .get_mut(..payload.len())
            .ok_or(CrtpError::PayloadTooLong {
                len: payload.len(),
                max: MAX_PAYLOAD,
            })?;
        dst.copy_from_slice(payload);
        Ok(CrtpPacket {
            header,
            len: payload.len() as u8,
            data,
        })
    }

    /// The host's poll packet, the single byte `FF` (a null packet).
    pub fn poll() -> Self {
        CrtpPacket {
            header: CrtpHeader::from_byte(0xFF),
            len: 0,
            data: [0; MAX_PAYLOAD],
        }
    }

    /// Build from any payload codec on an explicit header.
    pub fn from_payload<P: Payload>(header: CrtpHeader, p: &P) -> Result<Self, CrtpError> {
        let mut data = [0u8; MAX_PAYLOAD];
        let n = p.emit(&mut data).map_err(|e| match e {
            CrtpError::BufferTooSmall { need, .. } => CrtpError::PayloadTooLong {
                len: need,
                max: MAX_PAYLOAD,
            },
            other => other,
        })?;
        Ok(CrtpPacket {
            header,
            len: n.min(MAX_PAYLOAD) as u8,
            data,
        })
    }

    /// Build from a fixed-endpoint message (header with default link bits).
    pub fn from_message<M: Message>(m: &M) -> Result<Self, CrtpError> {
        Self::from_payload(CrtpHeader::new(M::PORT, M::CHANNEL), m)
    }

    /// Decode a fixed-endpoint message, checking port and channel (link bits ignored).
    pub fn to_message<M: Message>(&self) -> Result<M, CrtpError> {
        if !self
            .header
            .same_endpoint(CrtpHeader::new(M::PORT, M::CHANNEL))
        {
            return Err(CrtpError::WrongEndpoint {
                port: u8::from(self.header.port),
                channel: self.header.channel,
            });
        }
        M::parse(self.data())
    }

    /// Parse a whole frame: header byte then 0-30 data bytes.
    pub fn parse(frame: &[u8]) -> Result<Self, CrtpError> {
        let (&h, rest) = frame
            .split_first()
            .ok_or(CrtpError::Truncated { need: 1, got: 0 })?;
        Self::new(CrtpHeader::from_byte(h), rest)
    }

    /// Emit the whole frame (header then data); returns the length written.
    pub fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.u8(self.header.to_byte())?;
        w.put(self.data())?;
        Ok(w.done())
    }

    /// Frame length: 1 + payload length.
    pub fn buffer_len(&self) -> usize {
        1 + usize::from(self.len)
    }

    /// The header.
    pub fn header(&self) -> CrtpHeader {
        self.header
    }

    /// Replace the header (e.g. to set safelink bits).
    pub fn set_header(&mut self, header: CrtpHeader) {
        self.header = header;
    }

    /// The payload (data after the header).
    pub fn data(&self) -> &[u8] {
        self.data.get(..usize::from(self.len)).unwrap_or(&[])
    }
}
