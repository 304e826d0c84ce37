//! TOC protocol v2 (§5.1), shared by the param port (2) and the log port (5), channel 0:
//! info and item requests and replies. v1 (codes 0/1) is not answered by current firmware
//! and is not modelled. Caching by CRC belongs to the caller.

use super::text::NamePair;
use super::wire::{Reader, Writer};
use super::{CrtpError, CrtpHeader, CrtpPacket, CrtpPort, Payload};

total_enum! {
    /// Byte 0 of a TOC request/reply.
    pub enum TocCode {
        /// 0: item v1 (unanswered by current firmware).
        ItemV1 = 0,
        /// 1: info v1 (unanswered by current firmware).
        InfoV1 = 1,
        /// 2: item v2.
        ItemV2 = 2,
        /// 3: info v2.
        InfoV2 = 3,
    }
}

/// Which TOC: the TOC codec is the same on both ports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TocPort {
    /// Parameters, port 2 ch 0.
    Param,
    /// Log variables, port 5 ch 0.
    Log,
}

impl TocPort {
    /// The channel-0 header of this TOC's port.
    pub fn header(self) -> CrtpHeader {
        match self {
            TocPort::Param => CrtpHeader::new(CrtpPort::Param, 0),
            TocPort::Log => CrtpHeader::new(CrtpPort::Log, 0),
        }
    }
    /// A packet on this TOC's endpoint.
    pub fn packet<P: Payload>(self, p: &P) -> Result<CrtpPacket, CrtpError> {
        CrtpPacket::from_payload(self.header(), p)
    }
    /// Which TOC a header addresses (channel 0 of port 2 or 5), if any.
    pub fn of(header: CrtpHeader) -> Option<TocPort> {
        match (header.port, header.channel) {
            (CrtpPort::Param, 0) => Some(TocPort::Param),
            (CrtpPort::Log, 0) => Some(TocPort::Log),
            _ => None,
        }
    }
}

/// Host→CF TOC requests: `[03]` info, `[02][u16 index]` item.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TocRequest {
    /// Count and CRC.
    Info,
    /// One variable by index (0..count−1).
    Item {
        /// The index.
        index: u16,
    },
}

impl Payload for TocRequest {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        let v = match TocCode::from(code) {
            TocCode::InfoV2 => Self::Info,
            TocCode::ItemV2 => Self::Item { index: r.u16()? },
            _ => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        match *self {
            Self::Info => w.u8(TocCode::InfoV2.into())?,
            Self::Item { index } => {
                w.u8(TocCode::ItemV2.into())?;
                w.u16(index)?;
            }
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        match self {
            Self::Info => 1,
            Self::Item { .. } => 3,
        }
    }
}

/// The log TOC's extra info bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LogLimits {
    /// Maximum log blocks (16).
    pub max_blocks: u8,
    /// Maximum log variables in total (128).
    pub max_ops: u8,
}

/// TOC info: `[03][u16 count][u32 crc]` (param, 7 B) plus `[max_blocks][max_ops]` (log, 9 B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TocInfo {
    /// Number of variables.
    pub count: u16,
    /// CRC32 over the TOC (the cache key).
    pub crc32: u32,
    /// Present in log TOC replies only.
    pub log_limits: Option<LogLimits>,
}

/// One TOC entry: `[02][u16 index][u8 type][group]\0[name]\0`.
/// The type byte is a param type ([`super::param::ParamTypeByte`]) or a log type
/// ([`super::log::LogType`], low nibble) depending on the port.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TocItem {
    /// Index.
    pub index: u16,
    /// Raw type byte.
    pub type_byte: u8,
    /// Group and name.
    pub names: NamePair,
}

/// CF→host TOC replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TocReply {
    /// Info v2.
    Info(TocInfo),
    /// Item v2.
    Item(TocItem),
    /// `[02]` alone: the index was out of range.
    ItemOutOfRange,
}

impl Payload for TocReply {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        let v = match TocCode::from(code) {
            TocCode::InfoV2 => {
                let count = r.u16()?;
                let crc32 = r.u32()?;
                let log_limits = if r.remaining() == 0 {
                    None
                } else {
                    Some(LogLimits {
                        max_blocks: r.u8()?,
                        max_ops: r.u8()?,
                    })
                };
                Self::Info(TocInfo {
                    count,
                    crc32,
                    log_limits,
                })
            }
            TocCode::ItemV2 if payload.len() == 1 => Self::ItemOutOfRange,
            TocCode::ItemV2 => Self::Item(TocItem {
                index: r.u16()?,
                type_byte: r.u8()?,
                names: NamePair::read(&mut r)?,
            }),
            _ => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        match self {
            Self::Info(i) => {
                w.u8(TocCode::InfoV2.into())?;
                w.u16(i.count)?;
                w.u32(i.crc32)?;
                if let Some(l) = i.log_limits {
                    w.u8(l.max_blocks)?;
                    w.u8(l.max_ops)?;
                }
            }
            Self::Item(it) => {
                w.u8(TocCode::ItemV2.into())?;
                w.u16(it.index)?;
                w.u8(it.type_byte)?;
                it.names.write(&mut w)?;
            }
            Self::ItemOutOfRange => w.u8(TocCode::ItemV2.into())?,
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        match self {
            Self::Info(i) => 7 + if i.log_limits.is_some() { 2 } else { 0 },
            Self::Item(it) => 4 + it.names.wire_len(),
            Self::ItemOutOfRange => 1,
        }
    }
}
