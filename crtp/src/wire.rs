//! Little-endian cursor helpers shared by every codec in `radio::crtp` (crate-private).
//! Every access is length-checked; nothing panics or allocates.

use super::CrtpError;

/// A bounds-checked little-endian reader over a payload.
pub(crate) struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(buf: &'a [u8]) -> Self {
        Reader { buf, pos: 0 }
    }

    pub(crate) fn take(&mut self, n: usize) -> Result<&'a [u8], CrtpError> {
        let end = self.pos.saturating_add(n);
        let got = self.buf.len();
        let s = self
            .buf
            .get(self.pos..end)
            .ok_or(CrtpError::Truncated { need: end, got })?;
        self.pos = end;
        Ok(s)
    }

    pub(crate) fn array<const N: usize>(&mut self) -> Result<[u8; N], CrtpError> {
        let need = self.pos.saturating_add(N);
        let got = self.buf.len();
        self.take(N)?
            .try_into()
            .map_err(|_| CrtpError::Truncated { need, got })
    }

    pub(crate) fn u8(&mut self) -> Result<u8, CrtpError> {
        Ok(u8::from_le_bytes(self.array()?))
    }
    pub(crate) fn bool(&mut self) -> Result<bool, CrtpError> {
        Ok(self.u8()? != 0)
    }
    pub(crate) fn u16(&mut self) -> Result<u16, CrtpError> {
        Ok(u16::from_le_bytes(self.array()?))
    }
    pub(crate) fn i16(&mut self) -> Result<i16, CrtpError> {
        Ok(i16::from_le_bytes(self.array()?))
    }
    pub(crate) fn u32(&mut self) -> Result<u32, CrtpError> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    pub(crate) fn i32(&mut self) -> Result<i32, CrtpError> {
        Ok(i32::from_le_bytes(self.array()?))
    }
    pub(crate) fn f32(&mut self) -> Result<f32, CrtpError> {
        Ok(f32::from_le_bytes(self.array()?))
    }
    /// A 24-bit little-endian unsigned integer.
    pub(crate) fn u24(&mut self) -> Result<u32, CrtpError> {
        let [a, b, c] = self.array::<3>()?;
        Ok(u32::from_le_bytes([a, b, c, 0]))
    }
    /// Bytes up to (not including) the next NUL; the NUL is consumed.
    pub(crate) fn cstr(&mut self) -> Result<&'a [u8], CrtpError> {
        let rest = self.buf.get(self.pos..).unwrap_or(&[]);
        let n = rest
            .iter()
            .position(|&b| b == 0)
            .ok_or(CrtpError::MissingNul)?;
        let s = self.take(n)?;
        self.take(1)?;
        Ok(s)
    }
    pub(crate) fn remaining(&self) -> usize {
        self.buf.len().saturating_sub(self.pos)
    }
    /// Everything not read yet.
    pub(crate) fn rest(&mut self) -> &'a [u8] {
        let s = self.buf.get(self.pos..).unwrap_or(&[]);
        self.pos = self.buf.len();
        s
    }
    /// Errors with `TrailingBytes` unless the whole input was consumed.
    pub(crate) fn finish(self) -> Result<(), CrtpError> {
        if self.pos == self.buf.len() {
            Ok(())
        } else {
            Err(CrtpError::TrailingBytes {
                expected: self.pos,
                got: self.buf.len(),
            })
        }
    }
}

/// A bounds-checked little-endian writer; `new` checks the whole message fits first.
pub(crate) struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(buf: &'a mut [u8], total: usize) -> Result<Self, CrtpError> {
        if buf.len() < total {
            return Err(CrtpError::BufferTooSmall {
                need: total,
                have: buf.len(),
            });
        }
        Ok(Writer { buf, pos: 0 })
    }
    pub(crate) fn put(&mut self, bytes: &[u8]) -> Result<(), CrtpError> {
        let end = self.pos.saturating_add(bytes.len());
        let have = self.buf.len();
        let dst = self
            .buf
            .get_mut(self.pos..end)
            .ok_or(CrtpError::BufferTooSmall { need: end, have })?;
        dst.copy_from_slice(bytes);
        self.pos = end;
        Ok(())
    }
    pub(crate) fn u8(&mut self, v: u8) -> Result<(), CrtpError> {
        self.put(&[v])
    }
    pub(crate) fn bool(&mut self, v: bool) -> Result<(), CrtpError> {
        self.put(&[u8::from(v)])
    }
    pub(crate) fn u16(&mut self, v: u16) -> Result<(), CrtpError> {
        self.put(&v.to_le_bytes())
    }
    pub(crate) fn i16(&mut self, v: i16) -> Result<(), CrtpError> {
        self.put(&v.to_le_bytes())
    }
    pub(crate) fn u32(&mut self, v: u32) -> Result<(), CrtpError> {
        self.put(&v.to_le_bytes())
    }
    pub(crate) fn i32(&mut self, v: i32) -> Result<(), CrtpError> {
        self.put(&v.to_le_bytes())
    }
    pub(crate) fn f32(&mut self, v: f32) -> Result<(), CrtpError> {
        self.put(&v.to_le_bytes())
    }
    pub(crate) fn u24(&mut self, v: u32) -> Result<(), CrtpError> {
        let [a, b, c, _] = v.to_le_bytes();
        self.put(&[a, b, c])
    }
    /// Bytes then a NUL.
    pub(crate) fn cstr(&mut self, s: &[u8]) -> Result<(), CrtpError> {
        self.put(s)?;
        self.u8(0)
    }
    pub(crate) fn done(self) -> usize {
        self.pos
    }
}

/// The sign flip for wire fields the firmware negates (legacy yaw rate). Zero of either
/// sign maps to **+0.0**, so a zero physical value always emits `00 00 00 00` (byte-exact
/// with cflib's integer-argument packets); a wire `-0.0` therefore parses to `+0.0`.
pub(crate) fn neg_wire(x: f32) -> f32 {
    if x == 0.0 {
        0.0
    } else {
        -x
    }
}
