//! Codec errors for `radio::crtp`, plus the firmware's errno-style status byte ([`FwStatus`]).
//! Every variant is `Copy` and says what is wrong; nothing here allocates.

/// What went wrong while parsing or emitting a CRTP message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CrtpError {
    /// The input ended early: `need` bytes were required, only `got` were there.
    #[error("truncated: need {need} bytes, got {got}")]
    Truncated {
        /// Bytes required to continue.
        need: usize,
        /// Bytes present.
        got: usize,
    },
    /// The message is complete after `expected` bytes but the input has `got`.
    #[error("trailing bytes: message ends after {expected} bytes, input has {got}")]
    TrailingBytes {
        /// Length of the message as decoded.
        expected: usize,
        /// Length of the input.
        got: usize,
    },
    /// The output buffer is too small.
    #[error("buffer too small: need {need} bytes, have {have}")]
    BufferTooSmall {
        /// Bytes the message needs.
        need: usize,
        /// Bytes the buffer has.
        have: usize,
    },
    /// A CRTP payload longer than [`crate::MAX_PAYLOAD`] (30) bytes.
    #[error("payload too long: {len} bytes, max {max}")]
    PayloadTooLong {
        /// Offending length.
        len: usize,
        /// The limit.
        max: usize,
    },
    /// The packet's port/channel is not the one this message lives on.
    #[error("wrong endpoint: port {port} channel {channel}")]
    WrongEndpoint {
        /// Port number found (0-15).
        port: u8,
        /// Channel found (0-3).
        channel: u8,
    },
    /// A type/command byte this message type does not decode (unknown, or a different message).
    #[error("unexpected type/command code 0x{code:02X}")]
    UnexpectedCode {
        /// The byte found.
        code: u8,
    },
    /// A variable-length message whose length is not a valid item layout.
    #[error("bad length {len}")]
    BadLength {
        /// Offending payload length.
        len: usize,
    },
    /// A NUL-terminated string had no NUL before the end of the packet.
    #[error("missing NUL terminator")]
    MissingNul,
    /// A field value that the wire form cannot carry (e.g. a NUL inside a name).
    #[error("invalid field: {field}")]
    InvalidField {
        /// Which field.
        field: &'static str,
    },
    /// More items than fit in one packet.
    #[error("too many items: {got}, max {max}")]
    TooManyItems {
        /// The limit.
        max: usize,
        /// Items offered.
        got: usize,
    },
    /// The requested message has no wire form in this CRTP protocol version.
    #[error("not expressible in CRTP protocol version {version}")]
    UnsupportedByProtocol {
        /// The protocol version given to the encoder.
        version: u8,
    },
}

crate::total_enum! {
    /// The firmware's result byte: 0 = ok, otherwise an errno (`errno.h` of newlib, as the
    /// Crazyflie firmware uses it). Total: any other byte is `Unknown`.
    pub enum FwStatus {
        /// 0: success.
        Ok = 0,
        /// ENOENT: no such id/name/block.
        NoEntry = 2,
        /// EIO: memory write failed.
        Io = 5,
        /// E2BIG: log block too large.
        TooBig = 7,
        /// ENOEXEC: bad trajectory id / unknown command.
        NoExec = 8,
        /// ENOMEM: out of log blocks/variables.
        NoMemory = 12,
        /// EACCES: read-only parameter.
        Access = 13,
        /// EBUSY: the supervisor blocks flight (HL commander).
        Busy = 16,
        /// EEXIST: log block id already used.
        Exists = 17,
        /// EINVAL: type mismatch / invalid argument.
        Invalid = 22,
    }
}
