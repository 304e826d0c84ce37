//! Logging, port 5 (§5.3): log types, block control on ch 1 (create/append v2, start, start
//! v2, stop, delete, reset) and its 3-byte reply, and log data on ch 2 decoded by a
//! caller-supplied type list without allocating. A create/append whose last record is cut
//! short (cflib's stray type byte, §0.10) parses as the firmware reads it: whole records only,
//! the rest kept as [`LogVarList::stray`]. TOC access is in [`super::toc`].

use super::wire::{Reader, Writer};
use super::{CrtpError, CrtpPort, FwStatus, Payload};

total_enum! {
    /// Log variable type (TOC type byte & 0x0F, and the nibbles of a block-create type byte).
    pub enum LogType {
        /// 1.
        U8 = 1,
        /// 2.
        U16 = 2,
        /// 3.
        U32 = 3,
        /// 4.
        I8 = 4,
        /// 5.
        I16 = 5,
        /// 6.
        I32 = 6,
        /// 7.
        F32 = 7,
        /// 8: half float.
        Fp16 = 8,
    }
}

impl LogType {
    /// Size on the wire, `None` for unknown types.
    pub fn size(self) -> Option<usize> {
        match self {
            Self::U8 | Self::I8 => Some(1),
            Self::U16 | Self::I16 | Self::Fp16 => Some(2),
            Self::U32 | Self::I32 | Self::F32 => Some(4),
            Self::Unknown(_) => None,
        }
    }
    fn nibble(self) -> u8 {
        u8::from(self) & 0x0F
    }
}

/// Where a block variable comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LogVarSource {
    /// A TOC variable by id (must not be 0xFFFF).
    Toc {
        /// TOC index.
        id: u16,
    },
    /// Raw memory (wire id 0xFFFF followed by the u32 address).
    Memory {
        /// Address in CF memory.
        address: u32,
    },
}

/// One block variable: `[storage << 4 | fetch_as][u16 id]` (+ `[u32 address]` for memory).
/// For TOC variables the firmware takes the storage type from the TOC; cflib still fills the
/// high nibble with it (e.g. `77` for a float), so we keep both nibbles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LogVar {
    /// Storage type (high nibble).
    pub storage: LogType,
    /// Type to send as (low nibble).
    pub fetch_as: LogType,
    /// Which variable.
    pub source: LogVarSource,
}

impl LogVar {
    /// A TOC variable sent in its own type.
    pub fn toc(id: u16, ty: LogType) -> Self {
        LogVar {
            storage: ty,
            fetch_as: ty,
            source: LogVarSource::Toc { id },
        }
    }
    fn wire_len(&self) -> usize {
        match self.source {
            LogVarSource::Toc { .. } => 3,
            LogVarSource::Memory { .. } => 7,
        }
    }
}

const EMPTY_VAR: LogVar = LogVar {
    storage: LogType::U8,
    fetch_as: LogType::U8,
    source: LogVarSource::Toc { id: 0 },
};

/// Up to 9 block variables (what fits in 28 bytes after `[cmd][block id]`), plus the stray
/// bytes of a trailing partial record.
///
/// **Trailing partial record.** The firmware reads `(size − 2) / 3` whole records
/// (`struct ops_setting_v2`, 3 bytes) and never looks at the 1 or 2 bytes after them
/// (`bitcraze/crazyflie-firmware@2026.04:src/modules/src/log.c` ~l.339-347, the same in every
/// release with v2 blocks). cflib 0.1.34 leaves exactly that: when the packet is full it has
/// already appended the next variable's type byte, stops, and sends that variable again at the
/// start of the following APPEND (`cflib/crazyflie/log.py` `_setup_log_elements`). So with ten
/// 1-byte variables the CREATE carries 9 variables and a stray type byte. The parser keeps
/// those bytes in [`LogVarList::stray`] (they name no variable: the firmware creates the block
/// with the whole records only) and `emit` writes them back, so the packet round-trips
/// byte for byte.
#[derive(Debug, Clone, Copy)]
pub struct LogVarList {
    len: u8,
    vars: [LogVar; LogVarList::MAX_VARS],
    stray_len: u8,
    stray: [u8; LogVarList::MAX_STRAY],
}

impl LogVarList {
    /// Most variables per create/append packet.
    pub const MAX_VARS: usize = 9;
    /// Bytes available for variables.
    pub const MAX_BYTES: usize = 28;
    /// Bytes of one TOC variable record (`[type][u16 id]`).
    pub const RECORD_LEN: usize = 3;
    /// Most stray bytes after the last whole record: fewer than one record.
    pub const MAX_STRAY: usize = Self::RECORD_LEN - 1;

    /// From a slice; errors if it would not fit in one packet.
    pub fn new(vars: &[LogVar]) -> Result<Self, CrtpError> {
        let mut a = [EMPTY_VAR; Self::MAX_VARS];
        let too_many = CrtpError::TooManyItems {
            max: Self::MAX_VARS,
            got: vars.len(),
        };
        a.get_mut(..vars.len())
            .ok_or(too_many)?
            .copy_from_slice(vars);
        let l = LogVarList {
            len: vars.len() as u8,
            vars: a,
            stray_len: 0,
            stray: [0; Self::MAX_STRAY],
        };
        l.check_fits()?;
        Ok(l)
    }
    /// The same variables followed by `stray` bytes (at most [`Self::MAX_STRAY`]), as cflib
    /// sends a packet it filled mid-record; errors if they do not fit.
    pub fn with_stray(mut self, stray: &[u8]) -> Result<Self, CrtpError> {
        let dst = self
            .stray
            .get_mut(..stray.len())
            .ok_or(CrtpError::TooManyItems {
                max: Self::MAX_STRAY,
                got: stray.len(),
            })?;
        dst.copy_from_slice(stray);
        self.stray_len = stray.len() as u8;
        self.check_fits()?;
        Ok(self)
    }
    fn check_fits(&self) -> Result<(), CrtpError> {
        if self.wire_len() > Self::MAX_BYTES {
            return Err(CrtpError::PayloadTooLong {
                len: 2 + self.wire_len(),
                max: 30,
            });
        }
        Ok(())
    }
    /// The variables.
    pub fn vars(&self) -> &[LogVar] {
        self.vars.get(..usize::from(self.len)).unwrap_or(&[])
    }
    /// The bytes after the last whole record (0-2), which the firmware ignores; see the type
    /// doc.
    pub fn stray(&self) -> &[u8] {
        self.stray.get(..usize::from(self.stray_len)).unwrap_or(&[])
    }
    fn wire_len(&self) -> usize {
        self.vars().iter().map(LogVar::wire_len).sum::<usize>() + self.stray().len()
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, CrtpError> {
        let mut vars = [EMPTY_VAR; Self::MAX_VARS];
        let mut n = 0usize;
        while r.remaining() >= Self::RECORD_LEN {
            let t = r.u8()?;
            let id = r.u16()?;
            let source = if id == 0xFFFF {
                LogVarSource::Memory { address: r.u32()? }
            } else {
                LogVarSource::Toc { id }
            };
            let slot = vars.get_mut(n).ok_or(CrtpError::TooManyItems {
                max: Self::MAX_VARS,
                got: n + 1,
            })?;
            *slot = LogVar {
                storage: (t >> 4).into(),
                fetch_as: (t & 0x0F).into(),
                source,
            };
            n += 1;
        }
        // Fewer than 3 bytes left: a partial record the firmware never reads.
        let tail = r.rest();
        let mut stray = [0u8; Self::MAX_STRAY];
        stray
            .get_mut(..tail.len())
            .ok_or(CrtpError::TrailingBytes {
                expected: Self::MAX_STRAY,
                got: tail.len(),
            })?
            .copy_from_slice(tail);
        Ok(LogVarList {
            len: n as u8,
            vars,
            stray_len: tail.len() as u8,
            stray,
        })
    }
    fn write(&self, w: &mut Writer<'_>) -> Result<(), CrtpError> {
        for v in self.vars() {
            w.u8((v.storage.nibble() << 4) | v.fetch_as.nibble())?;
            match v.source {
                LogVarSource::Toc { id: 0xFFFF } => {
                    return Err(CrtpError::InvalidField {
                        field: "TOC log var id 0xFFFF",
                    })
                }
                LogVarSource::Toc { id } => w.u16(id)?,
                LogVarSource::Memory { address } => {
                    w.u16(0xFFFF)?;
                    w.u32(address)?;
                }
            }
        }
        w.put(self.stray())
    }
}

impl PartialEq for LogVarList {
    fn eq(&self, o: &Self) -> bool {
        self.vars() == o.vars() && self.stray() == o.stray()
    }
}
impl Eq for LogVarList {}

total_enum! {
    /// Byte 0 on log ch 1 (and of its reply).
    pub enum LogCommand {
        /// 0: create v1 (removed from current firmware).
        CreateV1 = 0,
        /// 1: append v1 (removed).
        AppendV1 = 1,
        /// 2.
        Delete = 2,
        /// 3.
        Start = 3,
        /// 4.
        Stop = 4,
        /// 5.
        Reset = 5,
        /// 6.
        CreateV2 = 6,
        /// 7.
        AppendV2 = 7,
        /// 8.
        StartV2 = 8,
    }
}

/// Host→CF log control (ch 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogControl {
    /// `[02][id]`.
    Delete {
        /// Block id.
        block_id: u8,
    },
    /// `[03][id][period]`, period in 10 ms units (cflib: ms / 10, 1-254; 0 = one sample).
    Start {
        /// Block id.
        block_id: u8,
        /// Period in units of 10 ms.
        period_10ms: u8,
    },
    /// `[04][id]`.
    Stop {
        /// Block id.
        block_id: u8,
    },
    /// `[05]`: delete all blocks.
    Reset,
    /// `[06][id]` + variables.
    CreateV2 {
        /// Block id.
        block_id: u8,
        /// Variables.
        vars: LogVarList,
    },
    /// `[07][id]` + variables.
    AppendV2 {
        /// Block id.
        block_id: u8,
        /// Variables.
        vars: LogVarList,
    },
    /// `[08][id][u16 period ms]`.
    StartV2 {
        /// Block id.
        block_id: u8,
        /// Period, ms.
        period_ms: u16,
    },
}

impl Payload for LogControl {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        let v = match LogCommand::from(code) {
            LogCommand::Delete => Self::Delete { block_id: r.u8()? },
            LogCommand::Start => Self::Start {
                block_id: r.u8()?,
                period_10ms: r.u8()?,
            },
            LogCommand::Stop => Self::Stop { block_id: r.u8()? },
            LogCommand::Reset => Self::Reset,
            LogCommand::CreateV2 => Self::CreateV2 {
                block_id: r.u8()?,
                vars: LogVarList::read(&mut r)?,
            },
            LogCommand::AppendV2 => Self::AppendV2 {
                block_id: r.u8()?,
                vars: LogVarList::read(&mut r)?,
            },
            LogCommand::StartV2 => Self::StartV2 {
                block_id: r.u8()?,
                period_ms: r.u16()?,
            },
            _ => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        match self {
            Self::Delete { block_id } | Self::Stop { block_id } => {
                let c = if matches!(self, Self::Delete { .. }) {
                    2
                } else {
                    4
                };
                w.u8(c)?;
                w.u8(*block_id)?;
            }
            Self::Start {
                block_id,
                period_10ms,
            } => {
                w.u8(3)?;
                w.u8(*block_id)?;
                w.u8(*period_10ms)?;
            }
            Self::Reset => w.u8(5)?,
            Self::CreateV2 { block_id, vars } | Self::AppendV2 { block_id, vars } => {
                let c = if matches!(self, Self::CreateV2 { .. }) {
                    6
                } else {
                    7
                };
                w.u8(c)?;
                w.u8(*block_id)?;
                vars.write(&mut w)?;
            }
            Self::StartV2 {
                block_id,
                period_ms,
            } => {
                w.u8(8)?;
                w.u8(*block_id)?;
                w.u16(*period_ms)?;
            }
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        match self {
            Self::Delete { .. } | Self::Stop { .. } => 2,
            Self::Start { .. } => 3,
            Self::Reset => 1,
            Self::CreateV2 { vars, .. } | Self::AppendV2 { vars, .. } => 2 + vars.wire_len(),
            Self::StartV2 { .. } => 4,
        }
    }
}
impl_message!(LogControl, CrtpPort::Log, 1);

/// Reply to every log control command (ch 1): `[cmd][request byte 1][status]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LogControlReply {
    /// Echoed command.
    pub command: LogCommand,
    /// Echoed byte 1 of the request (the block id; unspecified for reset).
    pub block_id: u8,
    /// Result (ENOENT, E2BIG, ENOEXEC, ENOMEM, EEXIST, …).
    pub status: FwStatus,
}

impl Payload for LogControlReply {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let v = LogControlReply {
            command: r.u8()?.into(),
            block_id: r.u8()?,
            status: r.u8()?.into(),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, 3)?;
        w.u8(self.command.into())?;
        w.u8(self.block_id)?;
        w.u8(self.status.into())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        3
    }
}
impl_message!(LogControlReply, CrtpPort::Log, 1);

/// One decoded log value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LogValue {
    /// u8.
    U8(u8),
    /// u16.
    U16(u16),
    /// u32.
    U32(u32),
    /// i8.
    I8(i8),
    /// i16.
    I16(i16),
    /// i32.
    I32(i32),
    /// f32.
    F32(f32),
    /// Half float, raw bits (see [`fp16_to_f32`]).
    Fp16(u16),
}

impl LogValue {
    /// Its type.
    pub fn log_type(&self) -> LogType {
        match self {
            Self::U8(_) => LogType::U8,
            Self::U16(_) => LogType::U16,
            Self::U32(_) => LogType::U32,
            Self::I8(_) => LogType::I8,
            Self::I16(_) => LogType::I16,
            Self::I32(_) => LogType::I32,
            Self::F32(_) => LogType::F32,
            Self::Fp16(_) => LogType::Fp16,
        }
    }
    /// As f64 (Fp16 decoded).
    pub fn as_f64(&self) -> f64 {
        match *self {
            Self::U8(v) => v.into(),
            Self::U16(v) => v.into(),
            Self::U32(v) => v.into(),
            Self::I8(v) => v.into(),
            Self::I16(v) => v.into(),
            Self::I32(v) => v.into(),
            Self::F32(v) => v.into(),
            Self::Fp16(v) => fp16_to_f32(v).into(),
        }
    }
    fn read(r: &mut Reader<'_>, ty: LogType) -> Result<Self, CrtpError> {
        Ok(match ty {
            LogType::U8 => Self::U8(r.u8()?),
            LogType::U16 => Self::U16(r.u16()?),
            LogType::U32 => Self::U32(r.u32()?),
            LogType::I8 => Self::I8(i8::from_le_bytes(r.array()?)),
            LogType::I16 => Self::I16(r.i16()?),
            LogType::I32 => Self::I32(r.i32()?),
            LogType::F32 => Self::F32(r.f32()?),
            LogType::Fp16 => Self::Fp16(r.u16()?),
            LogType::Unknown(code) => return Err(CrtpError::UnexpectedCode { code }),
        })
    }
    fn write(&self, w: &mut Writer<'_>) -> Result<(), CrtpError> {
        match *self {
            Self::U8(v) => w.u8(v),
            Self::U16(v) | Self::Fp16(v) => w.u16(v),
            Self::U32(v) => w.u32(v),
            Self::I8(v) => w.put(&v.to_le_bytes()),
            Self::I16(v) => w.i16(v),
            Self::I32(v) => w.i32(v),
            Self::F32(v) => w.f32(v),
        }
    }
}

/// IEEE half → f32 (exact; subnormals, infinities and NaN included).
pub fn fp16_to_f32(h: u16) -> f32 {
    let sign = if h & 0x8000 != 0 { -1.0f32 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1F);
    let mant = f32::from(h & 0x3FF);
    match exp {
        0 => sign * mant * 2f32.powi(-24),
        31 if mant == 0.0 => sign * f32::INFINITY,
        31 => f32::NAN,
        e => sign * (1.0 + mant / 1024.0) * 2f32.powi(e - 15),
    }
}

/// Log data (ch 2, CF→host): `[block id][u24 timestamp ms][values…]`, values ≤ 26 bytes.
#[derive(Debug, Clone, Copy)]
pub struct LogData {
    /// Block id.
    pub block_id: u8,
    /// Milliseconds since CF boot, 24 bits (wraps after ~4.66 h).
    pub timestamp_ms: u32,
    len: u8,
    values: [u8; LogData::MAX_VALUES],
}

impl PartialEq for LogData {
    fn eq(&self, o: &Self) -> bool {
        self.block_id == o.block_id
            && self.timestamp_ms == o.timestamp_ms
            && self.value_bytes() == o.value_bytes()
    }
}
impl Eq for LogData {}

impl LogData {
    /// Value bytes per packet.
    pub const MAX_VALUES: usize = 26;
    /// Largest timestamp (2^24 − 1).
    pub const MAX_TIMESTAMP_MS: u32 = 0x00FF_FFFF;

    /// Build from typed values (for tests and the emulated CF).
    pub fn new(block_id: u8, timestamp_ms: u32, values: &[LogValue]) -> Result<Self, CrtpError> {
        if timestamp_ms > Self::MAX_TIMESTAMP_MS {
            return Err(CrtpError::InvalidField {
                field: "timestamp_ms > 24 bits",
            });
        }
        let mut buf = [0u8; Self::MAX_VALUES];
        let mut w = Writer::new(&mut buf, 0)?;
        for v in values {
            v.write(&mut w)
                .map_err(|_| CrtpError::PayloadTooLong { len: 31, max: 30 })?;
        }
        let len = w.done() as u8;
        Ok(LogData {
            block_id,
            timestamp_ms,
            len,
            values: buf,
        })
    }

    /// The raw value bytes.
    pub fn value_bytes(&self) -> &[u8] {
        self.values.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// Decode the values with the block's fetch-as types, in block order. Yields one item per
    /// type; an error item (and then the end) if the data runs out or a type is unknown.
    pub fn values<'a>(&'a self, types: &'a [LogType]) -> LogValues<'a> {
        LogValues {
            r: Reader::new(self.value_bytes()),
            types: types.iter(),
            failed: false,
        }
    }

    /// True when `types` covers the value bytes exactly.
    pub fn matches_layout(&self, types: &[LogType]) -> bool {
        let total: Option<usize> = types.iter().map(|t| t.size()).sum();
        total == Some(self.value_bytes().len())
    }
}

/// Iterator over decoded log values (no allocation).
pub struct LogValues<'a> {
    r: Reader<'a>,
    types: core::slice::Iter<'a, LogType>,
    failed: bool,
}

impl Iterator for LogValues<'_> {
    type Item = Result<LogValue, CrtpError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let ty = *self.types.next()?;
        let v = LogValue::read(&mut self.r, ty);
        self.failed = v.is_err();
        Some(v)
    }
}

impl Payload for LogData {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let block_id = r.u8()?;
        let timestamp_ms = r.u24()?;
        let rest = r.rest();
        let mut values = [0u8; Self::MAX_VALUES];
        let dst = values
            .get_mut(..rest.len())
            .ok_or(CrtpError::PayloadTooLong {
                len: payload.len(),
                max: 30,
            })?;
        dst.copy_from_slice(rest);
        Ok(LogData {
            block_id,
            timestamp_ms,
            len: rest.len() as u8,
            values,
        })
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        if self.timestamp_ms > Self::MAX_TIMESTAMP_MS {
            return Err(CrtpError::InvalidField {
                field: "timestamp_ms > 24 bits",
            });
        }
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.u8(self.block_id)?;
        w.u24(self.timestamp_ms)?;
        w.put(self.value_bytes())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        4 + self.value_bytes().len()
    }
}
impl_message!(LogData, CrtpPort::Log, 2);
