//! Parameters, port 2 (§5.2): the type byte, typed values, read (ch 1) and write (ch 2) by
//! id and their replies, and ch 3 misc: set-by-name and its reply, and the unsolicited
//! "value updated". TOC access is in [`super::toc`]. Which id means what is the caller's.

use super::text::NamePair;
use super::wire::{Reader, Writer};
use super::{CrtpError, CrtpPort, FwStatus, Payload};

total_enum! {
    /// The value type in the low nibble of a param type byte (cflib's codes).
    pub enum ParamValueType {
        /// 0x00.
        I8 = 0x00,
        /// 0x01.
        I16 = 0x01,
        /// 0x02.
        I32 = 0x02,
        /// 0x03.
        I64 = 0x03,
        /// 0x05: half float (raw bits).
        Fp16 = 0x05,
        /// 0x06.
        F32 = 0x06,
        /// 0x07.
        F64 = 0x07,
        /// 0x08.
        U8 = 0x08,
        /// 0x09.
        U16 = 0x09,
        /// 0x0A.
        U32 = 0x0A,
        /// 0x0B.
        U64 = 0x0B,
    }
}

/// A param TOC type byte: bits 0-1 size, 2 float, 3 unsigned, 4 extended, 5 core,
/// 6 read-only, 7 group marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ParamTypeByte(pub u8);

impl ParamTypeByte {
    /// The value type (low nibble).
    pub fn value_type(self) -> ParamValueType {
        ParamValueType::from(self.0 & 0x0F)
    }
    /// Value size in bytes, from bits 0-1 (1, 2, 4 or 8).
    pub fn size(self) -> usize {
        1 << (self.0 & 0x03)
    }
    /// Bit 4: more type info can be fetched.
    pub fn is_extended(self) -> bool {
        self.0 & 0x10 != 0
    }
    /// Bit 5: core parameter.
    pub fn is_core(self) -> bool {
        self.0 & 0x20 != 0
    }
    /// Bit 6: read-only (writes get no reply).
    pub fn is_read_only(self) -> bool {
        self.0 & 0x40 != 0
    }
}

/// A typed parameter value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamValue {
    /// i8.
    I8(i8),
    /// i16.
    I16(i16),
    /// i32.
    I32(i32),
    /// i64.
    I64(i64),
    /// Half float, raw bits.
    Fp16(u16),
    /// f32.
    F32(f32),
    /// f64.
    F64(f64),
    /// u8.
    U8(u8),
    /// u16.
    U16(u16),
    /// u32.
    U32(u32),
    /// u64.
    U64(u64),
}

impl ParamValue {
    /// Its type code.
    pub fn value_type(&self) -> ParamValueType {
        match self {
            Self::I8(_) => ParamValueType::I8,
            Self::I16(_) => ParamValueType::I16,
            Self::I32(_) => ParamValueType::I32,
            Self::I64(_) => ParamValueType::I64,
            Self::Fp16(_) => ParamValueType::Fp16,
            Self::F32(_) => ParamValueType::F32,
            Self::F64(_) => ParamValueType::F64,
            Self::U8(_) => ParamValueType::U8,
            Self::U16(_) => ParamValueType::U16,
            Self::U32(_) => ParamValueType::U32,
            Self::U64(_) => ParamValueType::U64,
        }
    }
}

/// 0-8 little-endian value bytes, untyped (the TOC type says how to read them).
#[derive(Debug, Clone, Copy)]
pub struct RawValue {
    len: u8,
    buf: [u8; 8],
}

impl PartialEq for RawValue {
    fn eq(&self, o: &Self) -> bool {
        self.as_bytes() == o.as_bytes()
    }
}
impl Eq for RawValue {}

impl RawValue {
    /// Copy ≤ 8 bytes.
    pub fn new(bytes: &[u8]) -> Result<Self, CrtpError> {
        let mut buf = [0u8; 8];
        let too_long = CrtpError::TooManyItems {
            max: 8,
            got: bytes.len(),
        };
        buf.get_mut(..bytes.len())
            .ok_or(too_long)?
            .copy_from_slice(bytes);
        Ok(RawValue {
            len: bytes.len() as u8,
            buf,
        })
    }
    /// Encode a typed value, LE.
    pub fn from_value(v: ParamValue) -> Self {
        let mut buf = [0u8; 8];
        let n = {
            let mut put = |b: &[u8]| {
                if let Some(d) = buf.get_mut(..b.len()) {
                    d.copy_from_slice(b);
                }
                b.len()
            };
            match v {
                ParamValue::I8(x) => put(&x.to_le_bytes()),
                ParamValue::I16(x) => put(&x.to_le_bytes()),
                ParamValue::I32(x) => put(&x.to_le_bytes()),
                ParamValue::I64(x) => put(&x.to_le_bytes()),
                ParamValue::Fp16(x) | ParamValue::U16(x) => put(&x.to_le_bytes()),
                ParamValue::F32(x) => put(&x.to_le_bytes()),
                ParamValue::F64(x) => put(&x.to_le_bytes()),
                ParamValue::U8(x) => put(&x.to_le_bytes()),
                ParamValue::U32(x) => put(&x.to_le_bytes()),
                ParamValue::U64(x) => put(&x.to_le_bytes()),
            }
        };
        RawValue { len: n as u8, buf }
    }
    /// The bytes.
    pub fn as_bytes(&self) -> &[u8] {
        self.buf.get(..usize::from(self.len)).unwrap_or(&[])
    }
    /// Decode as `ty`; the length must match the type's size exactly.
    pub fn decode(&self, ty: ParamValueType) -> Result<ParamValue, CrtpError> {
        let mut r = Reader::new(self.as_bytes());
        let v = match ty {
            ParamValueType::I8 => ParamValue::I8(i8::from_le_bytes(r.array()?)),
            ParamValueType::I16 => ParamValue::I16(r.i16()?),
            ParamValueType::I32 => ParamValue::I32(r.i32()?),
            ParamValueType::I64 => ParamValue::I64(i64::from_le_bytes(r.array()?)),
            ParamValueType::Fp16 => ParamValue::Fp16(r.u16()?),
            ParamValueType::F32 => ParamValue::F32(r.f32()?),
            ParamValueType::F64 => ParamValue::F64(f64::from_le_bytes(r.array()?)),
            ParamValueType::U8 => ParamValue::U8(r.u8()?),
            ParamValueType::U16 => ParamValue::U16(r.u16()?),
            ParamValueType::U32 => ParamValue::U32(r.u32()?),
            ParamValueType::U64 => ParamValue::U64(u64::from_le_bytes(r.array()?)),
            ParamValueType::Unknown(code) => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(v)
    }
}

/// Read request (ch 1): `[u16 id]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ParamReadRequest {
    /// Param id (TOC index).
    pub id: u16,
}

impl Payload for ParamReadRequest {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let v = ParamReadRequest { id: r.u16()? };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, 2)?;
        w.u16(self.id)?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        2
    }
}
impl_message!(ParamReadRequest, CrtpPort::Param, 1);

/// Read reply (ch 1): `[u16 id][u8 status][value]`. Status 0 carries the value; ENOENT (2)
/// comes with no value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParamReadReply {
    /// Param id.
    pub id: u16,
    /// 0 = ok.
    pub status: FwStatus,
    /// The value bytes (empty on error).
    pub value: RawValue,
}

impl Payload for ParamReadReply {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        Ok(ParamReadReply {
            id: r.u16()?,
            status: r.u8()?.into(),
            value: RawValue::new(r.rest())?,
        })
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.u16(self.id)?;
        w.u8(self.status.into())?;
        w.put(self.value.as_bytes())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        3 + self.value.as_bytes().len()
    }
}
impl_message!(ParamReadReply, CrtpPort::Param, 1);

/// Write (ch 2): `[u16 id][value LE]`. The reply is the same bytes (the value as set); an
/// unknown id is answered `[u16 id][02]`, which parses as a 1-byte value 2, so callers
/// compare the length against the param's size. Read-only params get no reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParamWrite {
    /// Param id.
    pub id: u16,
    /// Value bytes, size from the TOC type.
    pub value: RawValue,
}

impl Payload for ParamWrite {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        Ok(ParamWrite {
            id: r.u16()?,
            value: RawValue::new(r.rest())?,
        })
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.u16(self.id)?;
        w.put(self.value.as_bytes())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        2 + self.value.as_bytes().len()
    }
}
impl_message!(ParamWrite, CrtpPort::Param, 2);

/// Misc command codes (ch 3, byte 0).
pub const MISC_SET_BY_NAME: u8 = 0x00;
/// Misc: CF→host value-updated notification.
pub const MISC_VALUE_UPDATED: u8 = 0x01;

/// Set-by-name (ch 3): `[00][group]\0[name]\0[u8 type][value]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParamSetByName {
    /// Group and name.
    pub names: NamePair,
    /// The type byte; must match the param's TOC type (else EINVAL).
    pub type_byte: ParamTypeByte,
    /// The value bytes (all bytes after the type byte on parse).
    pub value: RawValue,
}

impl Payload for ParamSetByName {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        if code != MISC_SET_BY_NAME {
            return Err(CrtpError::UnexpectedCode { code });
        }
        let names = NamePair::read(&mut r)?;
        let type_byte = ParamTypeByte(r.u8()?);
        Ok(ParamSetByName {
            names,
            type_byte,
            value: RawValue::new(r.rest())?,
        })
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.u8(MISC_SET_BY_NAME)?;
        self.names.write(&mut w)?;
        w.u8(self.type_byte.0)?;
        w.put(self.value.as_bytes())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        2 + self.names.wire_len() + self.value.as_bytes().len()
    }
}
impl_message!(ParamSetByName, CrtpPort::Param, 3);

/// Set-by-name reply (ch 3): `[00][group]\0[name]\0[u8 error]` (0, ENOENT, EINVAL, EACCES).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParamSetByNameReply {
    /// Group and name.
    pub names: NamePair,
    /// Result.
    pub status: FwStatus,
}

impl Payload for ParamSetByNameReply {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        if code != MISC_SET_BY_NAME {
            return Err(CrtpError::UnexpectedCode { code });
        }
        let v = ParamSetByNameReply {
            names: NamePair::read(&mut r)?,
            status: r.u8()?.into(),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.u8(MISC_SET_BY_NAME)?;
        self.names.write(&mut w)?;
        w.u8(self.status.into())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        2 + self.names.wire_len()
    }
}
impl_message!(ParamSetByNameReply, CrtpPort::Param, 3);

/// Unsolicited "value updated" (ch 3, CF→host): `[01][u16 id][value]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParamValueUpdated {
    /// Param id.
    pub id: u16,
    /// New value bytes.
    pub value: RawValue,
}

impl Payload for ParamValueUpdated {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        if code != MISC_VALUE_UPDATED {
            return Err(CrtpError::UnexpectedCode { code });
        }
        Ok(ParamValueUpdated {
            id: r.u16()?,
            value: RawValue::new(r.rest())?,
        })
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.u8(MISC_VALUE_UPDATED)?;
        w.u16(self.id)?;
        w.put(self.value.as_bytes())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        3 + self.value.as_bytes().len()
    }
}
impl_message!(ParamValueUpdated, CrtpPort::Param, 3);
