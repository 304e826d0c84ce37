//! [`Frame`]: one radio frame (CRTP header byte plus up to 31 data bytes) stored inline, the unit
//! the link layer queues and the uplink stage of the core emits. A value type: `Copy`, no
//! allocation; it does not interpret the bytes (that is the codec's job).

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

/// A frame must hold 1-32 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("frame length {0} is outside 1-32 bytes")]
pub struct FrameLengthError(pub usize);

impl Frame {
    /// A frame from bytes (1-32).
    pub fn new(bytes: &[u8]) -> Result<Self, FrameLengthError> {
        if bytes.is_empty() || bytes.len() > MAX_FRAME_LEN {
            return Err(FrameLengthError(bytes.len()));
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

impl crate::CrtpPacket {
    /// This packet as a radio frame (header byte and payload).
    pub fn to_frame(&self) -> Result<Frame, crate::CrtpError> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = self.emit(&mut buf)?;
        Frame::new(buf.get(..n).unwrap_or(&[]))
            .map_err(|e| crate::CrtpError::BadLength { len: e.0 })
    }
}
