//! Pure byte codec of the Crazyradio USB data path: the ack status byte, the legacy IN reply, the
//! PA/CR2 two-packets-per-OUT broadcast form, and the Crazyradio 2.0 inline-mode OUT header and IN
//! reply (modes 1 and 2). No I/O and no allocation; the driver and the emulated dongle both use it.
//! Facts: protocol notes §1.5 (legacy) and §1.6 (inline).

/// Largest radio (ESB) payload, in bytes: CRTP header plus up to 31 data bytes.
pub const MAX_RADIO_PAYLOAD: usize = 32;
/// Length of the inline-mode OUT header.
pub const INLINE_OUT_HEADER_LEN: usize = 8;
/// Largest inline-mode OUT transfer (header + 32 payload bytes).
pub const MAX_INLINE_OUT_LEN: usize = INLINE_OUT_HEADER_LEN + MAX_RADIO_PAYLOAD;
/// Largest legacy IN reply (status byte + 32 ack payload bytes).
pub const MAX_LEGACY_REPLY_LEN: usize = 1 + MAX_RADIO_PAYLOAD;
/// A bulk OUT of exactly this length (one full 64-byte USB packet and no short packet after it)
/// is held back by the Crazyradio 2.0 5.4 until the next OUT arrives, then merged with it
/// (`crazyradio2-firmware@5.4:src/legacy_usb.c` `crazyradio_out_cb`). Nothing here emits it.
pub const FULL_PACKET_OUT_LEN: usize = 64;
/// Largest bulk OUT of the two-packet no-ack form: 2 × 31 bytes, since 2 × 32 would be a
/// [`FULL_PACKET_OUT_LEN`] transfer.
pub const MAX_PAIR_OUT_LEN: usize = 2 * (MAX_RADIO_PAYLOAD - 1);

mod status_bits {
    pub const ACK: u8 = 0x01;
    pub const POWER_DETECTOR: u8 = 0x02;
    pub const INVALID_SETTINGS: u8 = 0x04;
    pub const RETRY_SHIFT: u8 = 4;
}

mod inline_field {
    pub const LEN: usize = 0;
    pub const FLAGS: usize = 1;
    pub const CHANNEL: usize = 2;
    pub const ADDRESS: core::ops::Range<usize> = 3..8;
    pub const RATE_MASK: u8 = 0x03;
    pub const ACK_ENABLE: u8 = 0x10;
}

/// What is wrong with a buffer handed to the codec.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The buffer is shorter than the format needs.
    #[error("truncated: need {need} bytes, got {got}")]
    Truncated {
        /// Bytes needed.
        need: usize,
        /// Bytes present.
        got: usize,
    },
    /// The buffer (or payload) is longer than the format allows.
    #[error("too long: at most {max} bytes, got {got}")]
    TooLong {
        /// Maximum length.
        max: usize,
        /// Length given.
        got: usize,
    },
    /// The inline length byte disagrees with the transfer length.
    #[error("inline length byte says {declared}, transfer has {got} bytes")]
    LengthMismatch {
        /// Value of the length byte.
        declared: usize,
        /// Actual transfer length.
        got: usize,
    },
    /// The two halves of a two-packet no-ack transfer differ in length, fit in 32 bytes, or would
    /// make a 64-byte OUT.
    #[error("two-packet transfer needs two equal halves of 17-31 bytes, got {first} and {second}")]
    BadPair {
        /// Length of the first packet.
        first: usize,
        /// Length of the second packet.
        second: usize,
    },
    /// The output buffer is too small.
    #[error("output buffer too small: need {need}, have {have}")]
    BufferTooSmall {
        /// Bytes needed.
        need: usize,
        /// Bytes available.
        have: usize,
    },
}

/// The data-rate code used by SET_DATA_RATE and the inline header (bits 0-1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RateCode {
    /// 250 kbit/s (code 0; not supported by the Crazyradio 2.0).
    R250K,
    /// 1 Mbit/s (code 1).
    R1M,
    /// 2 Mbit/s (code 2, the default).
    R2M,
    /// Any other code (3): ignored by the PA, invalid everywhere.
    Unknown(u8),
}

impl std::fmt::Display for RateCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RateCode::R250K => f.write_str("250K"),
            RateCode::R1M => f.write_str("1M"),
            RateCode::R2M => f.write_str("2M"),
            RateCode::Unknown(c) => write!(f, "rate code {c}"),
        }
    }
}

impl RateCode {
    /// The code for a wire value.
    pub const fn from_code(code: u8) -> Self {
        match code {
            0 => RateCode::R250K,
            1 => RateCode::R1M,
            2 => RateCode::R2M,
            other => RateCode::Unknown(other),
        }
    }

    /// The wire value.
    pub const fn code(self) -> u8 {
        match self {
            RateCode::R250K => 0,
            RateCode::R1M => 1,
            RateCode::R2M => 2,
            RateCode::Unknown(c) => c,
        }
    }
}

/// The decoded ack status byte (legacy IN byte 0, inline IN byte 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AckStatus {
    /// Bit 0: an ack was received.
    pub acked: bool,
    /// Bit 1: power detector (PA: nRF24 RPD, signal above about -64 dBm; CR2: RSSI stronger than -64 dBm).
    pub power_detector: bool,
    /// Bit 2 (inline mode only): the settings were invalid and nothing was transmitted.
    pub invalid_settings: bool,
    /// Bits 4-7: hardware re-sends needed before the ack (0 = first try).
    pub retries: u8,
}

impl AckStatus {
    /// Decode a status byte (reserved bit 3 is ignored).
    pub const fn from_byte(b: u8) -> Self {
        AckStatus {
            acked: b & status_bits::ACK != 0,
            power_detector: b & status_bits::POWER_DETECTOR != 0,
            invalid_settings: b & status_bits::INVALID_SETTINGS != 0,
            retries: b >> status_bits::RETRY_SHIFT,
        }
    }

    /// Encode (retries are masked to 4 bits).
    pub const fn to_byte(self) -> u8 {
        let mut b = (self.retries & 0x0F) << status_bits::RETRY_SHIFT;
        if self.acked {
            b |= status_bits::ACK;
        }
        if self.power_detector {
            b |= status_bits::POWER_DETECTOR;
        }
        if self.invalid_settings {
            b |= status_bits::INVALID_SETTINGS;
        }
        b
    }
}

/// Crazyradio 2.0 inline settings mode (request 0x23).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum InlineMode {
    /// Legacy protocol: settings by control transfer, raw payload OUT, status + payload IN.
    Off,
    /// Mode 1: 8-byte OUT header, 2-byte IN header.
    On,
    /// Mode 2: like mode 1 plus an RSSI byte in the IN header (3 bytes).
    OnWithRssi,
}

impl InlineMode {
    /// wValue of SET_INLINE_MODE.
    pub const fn value(self) -> u16 {
        match self {
            InlineMode::Off => 0,
            InlineMode::On => 1,
            InlineMode::OnWithRssi => 2,
        }
    }

    /// The mode for a wValue (None for values the firmware STALLs).
    pub const fn from_value(v: u16) -> Option<Self> {
        match v {
            0 => Some(InlineMode::Off),
            1 => Some(InlineMode::On),
            2 => Some(InlineMode::OnWithRssi),
            _ => None,
        }
    }

    /// Length of the IN reply header in this mode (0 when off).
    pub const fn in_header_len(self) -> usize {
        match self {
            InlineMode::Off => 0,
            InlineMode::On => 2,
            InlineMode::OnWithRssi => 3,
        }
    }
}

/// A dongle's reply to one transmission, borrowing the ack payload from the transfer buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reply<'a> {
    /// The status byte.
    pub status: AckStatus,
    /// Inline mode 2 only: RSSI magnitude in dB (60 means -60 dBm); meaningful only when acked.
    pub rssi_magnitude_db: Option<u8>,
    /// The ack payload (0-32 bytes).
    pub payload: &'a [u8],
}

fn check_payload(payload: &[u8]) -> Result<(), WireError> {
    if payload.len() > MAX_RADIO_PAYLOAD {
        return Err(WireError::TooLong {
            max: MAX_RADIO_PAYLOAD,
            got: payload.len(),
        });
    }
    Ok(())
}

fn out_slot(out: &mut [u8], need: usize) -> Result<&mut [u8], WireError> {
    let have = out.len();
    out.get_mut(..need)
        .ok_or(WireError::BufferTooSmall { need, have })
}

/// Parse a legacy-mode IN reply: status byte, then 0-32 ack payload bytes.
pub fn parse_legacy_reply(buf: &[u8]) -> Result<Reply<'_>, WireError> {
    let (&status, payload) = buf
        .split_first()
        .ok_or(WireError::Truncated { need: 1, got: 0 })?;
    if buf.len() > MAX_LEGACY_REPLY_LEN {
        return Err(WireError::TooLong {
            max: MAX_LEGACY_REPLY_LEN,
            got: buf.len(),
        });
    }
    Ok(Reply {
        status: AckStatus::from_byte(status),
        rssi_magnitude_db: None,
        payload,
    })
}

/// Emit a legacy-mode IN reply into `out`; returns its length.
pub fn emit_legacy_reply(
    status: AckStatus,
    payload: &[u8],
    out: &mut [u8],
) -> Result<usize, WireError> {
    check_payload(payload)?;
    let len = 1 + payload.len();
    let slot = out_slot(out, len)?;
    if let Some((s, rest)) = slot.split_first_mut() {
        *s = status.to_byte();
        rest.copy_from_slice(payload);
    }
    Ok(len)
}

/// Whether two no-ack packets of `len` bytes each can share one OUT: the total must exceed 32
/// bytes (so the firmware splits it) and must not be [`FULL_PACKET_OUT_LEN`] (17-31 bytes each).
pub const fn pairable(len: usize) -> bool {
    2 * len > MAX_RADIO_PAYLOAD && 2 * len <= MAX_PAIR_OUT_LEN
}

/// Emit the two-packets-in-one-OUT no-ack form (PA 99.55 and CR2 legacy mode): both packets must
/// have the same length and be [`pairable`].
pub fn emit_pair(first: &[u8], second: &[u8], out: &mut [u8]) -> Result<usize, WireError> {
    let (a, b) = (first.len(), second.len());
    if a != b || !pairable(a) {
        return Err(WireError::BadPair {
            first: a,
            second: b,
        });
    }
    let slot = out_slot(out, a + b)?;
    let (x, y) = slot.split_at_mut(a);
    x.copy_from_slice(first);
    y.copy_from_slice(second);
    Ok(a + b)
}

/// Split a legacy no-ack OUT the way the firmware does: > 32 bytes is two packets of length/2.
/// Returns `(first, Some(second))` for the two-packet form, `(whole, None)` otherwise.
pub fn split_no_ack_out(buf: &[u8], splits: bool) -> (&[u8], Option<&[u8]>) {
    if splits && buf.len() > MAX_RADIO_PAYLOAD {
        let (a, b) = buf.split_at(buf.len() / 2);
        let b = b.get(..a.len()).unwrap_or(b);
        (a, Some(b))
    } else {
        (buf, None)
    }
}

/// The 8-byte inline-mode OUT header: per-packet radio settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InlineOutHeader {
    /// Data rate (bits 0-1 of byte 1).
    pub rate: RateCode,
    /// Bit 4 of byte 1: request an ack (unicast) or not (broadcast).
    pub ack_enable: bool,
    /// Radio channel (CR2 valid range 0-100).
    pub channel: u8,
    /// Radio address, most significant byte first.
    pub address: [u8; 5],
}

impl InlineOutHeader {
    /// Emit header plus payload into `out`; returns the transfer length (8 + payload length).
    pub fn emit(&self, payload: &[u8], out: &mut [u8]) -> Result<usize, WireError> {
        check_payload(payload)?;
        let len = INLINE_OUT_HEADER_LEN + payload.len();
        let slot = out_slot(out, len)?;
        let (head, body) = slot.split_at_mut(INLINE_OUT_HEADER_LEN);
        let mut flags = self.rate.code() & inline_field::RATE_MASK;
        if self.ack_enable {
            flags |= inline_field::ACK_ENABLE;
        }
        if let [l, f, c, a0, a1, a2, a3, a4] = head {
            *l = len as u8; // ≤ 40
            *f = flags;
            *c = self.channel;
            let [b0, b1, b2, b3, b4] = self.address;
            (*a0, *a1, *a2, *a3, *a4) = (b0, b1, b2, b3, b4);
        }
        body.copy_from_slice(payload);
        Ok(len)
    }

    /// Parse an inline OUT transfer into its header and payload.
    pub fn parse(buf: &[u8]) -> Result<(Self, &[u8]), WireError> {
        if buf.len() < INLINE_OUT_HEADER_LEN {
            return Err(WireError::Truncated {
                need: INLINE_OUT_HEADER_LEN,
                got: buf.len(),
            });
        }
        if buf.len() > MAX_INLINE_OUT_LEN {
            return Err(WireError::TooLong {
                max: MAX_INLINE_OUT_LEN,
                got: buf.len(),
            });
        }
        let declared = usize::from(buf.get(inline_field::LEN).copied().unwrap_or(0));
        if declared != buf.len() {
            return Err(WireError::LengthMismatch {
                declared,
                got: buf.len(),
            });
        }
        let flags = buf.get(inline_field::FLAGS).copied().unwrap_or(0);
        let channel = buf.get(inline_field::CHANNEL).copied().unwrap_or(0);
        let address: [u8; 5] = buf
            .get(inline_field::ADDRESS)
            .and_then(|s| s.try_into().ok())
            .unwrap_or([0; 5]);
        let payload = buf.get(INLINE_OUT_HEADER_LEN..).unwrap_or(&[]);
        Ok((
            InlineOutHeader {
                rate: RateCode::from_code(flags & inline_field::RATE_MASK),
                ack_enable: flags & inline_field::ACK_ENABLE != 0,
                channel,
                address,
            },
            payload,
        ))
    }
}

/// Parse an inline-mode IN reply (mode 1 or 2). `mode` must not be `Off`.
pub fn parse_inline_reply(mode: InlineMode, buf: &[u8]) -> Result<Reply<'_>, WireError> {
    let head = mode.in_header_len().max(2);
    if buf.len() < head {
        return Err(WireError::Truncated {
            need: head,
            got: buf.len(),
        });
    }
    if buf.len() > head + MAX_RADIO_PAYLOAD {
        return Err(WireError::TooLong {
            max: head + MAX_RADIO_PAYLOAD,
            got: buf.len(),
        });
    }
    let declared = usize::from(buf.first().copied().unwrap_or(0));
    if declared != buf.len() {
        return Err(WireError::LengthMismatch {
            declared,
            got: buf.len(),
        });
    }
    let status = AckStatus::from_byte(buf.get(1).copied().unwrap_or(0));
    let rssi_magnitude_db = match mode {
        InlineMode::OnWithRssi => buf.get(2).copied(),
        _ => None,
    };
    Ok(Reply {
        status,
        rssi_magnitude_db,
        payload: buf.get(head..).unwrap_or(&[]),
    })
}

/// Emit an inline-mode IN reply (mode 1 or 2); returns its length. In mode 2 a missing RSSI is sent as 0.
pub fn emit_inline_reply(
    mode: InlineMode,
    reply: &Reply<'_>,
    out: &mut [u8],
) -> Result<usize, WireError> {
    check_payload(reply.payload)?;
    let head = mode.in_header_len().max(2);
    let len = head + reply.payload.len();
    let slot = out_slot(out, len)?;
    let (h, body) = slot.split_at_mut(head);
    if let Some(b) = h.get_mut(0) {
        *b = len as u8; // ≤ 35
    }
    if let Some(b) = h.get_mut(1) {
        *b = reply.status.to_byte();
    }
    if let Some(b) = h.get_mut(2) {
        *b = reply.rssi_magnitude_db.unwrap_or(0);
    }
    body.copy_from_slice(reply.payload);
    Ok(len)
}

impl From<crate::uri::DataRate> for RateCode {
    fn from(r: crate::uri::DataRate) -> Self {
        match r {
            crate::uri::DataRate::Dr250K => RateCode::R250K,
            crate::uri::DataRate::Dr1M => RateCode::R1M,
            crate::uri::DataRate::Dr2M => RateCode::R2M,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // §1.5 examples: `01` acked at once; `31 F7` acked after 3 retries with the empty CRTP ack F7.
    static LEGACY_ACK_RETRY3: [u8; 2] = [0x31, 0xF7];
    // §8 row 45: CR2 inline no-ack broadcast of a 1-item packed pose, channel 80, 2M, FFE7E7E7E7.
    static INLINE_BROADCAST_POSE: [u8; 21] = [
        0x15, 0x02, 0x50, 0xFF, 0xE7, 0xE7, 0xE7, 0xE7, 0x6D, 0x09, 0x05, 0xE8, 0x03, 0xD0, 0x07,
        0xF4, 0x01, 0x00, 0x00, 0x00, 0xC0,
    ];

    #[test]
    fn status_byte_round_trips_every_value() {
        for b in 0u8..=255 {
            let s = AckStatus::from_byte(b);
            assert_eq!(s.to_byte(), b & !0x08, "byte {b:#04x}");
        }
        let s = AckStatus::from_byte(0x31);
        assert!(s.acked && !s.power_detector && s.retries == 3);
    }

    #[test]
    fn legacy_reply_parse_and_emit() {
        let r = parse_legacy_reply(&LEGACY_ACK_RETRY3).unwrap();
        assert_eq!(r.status.retries, 3);
        assert_eq!(r.payload, &[0xF7]);
        let mut out = [0u8; 40];
        let n = emit_legacy_reply(r.status, r.payload, &mut out).unwrap();
        assert_eq!(&out[..n], &LEGACY_ACK_RETRY3);
        assert_eq!(
            parse_legacy_reply(&[]),
            Err(WireError::Truncated { need: 1, got: 0 })
        );
        assert!(matches!(
            parse_legacy_reply(&[0; 34]),
            Err(WireError::TooLong { .. })
        ));
    }

    #[test]
    fn inline_header_parse_and_emit() {
        let (h, p) = InlineOutHeader::parse(&INLINE_BROADCAST_POSE).unwrap();
        assert_eq!(h.channel, 80);
        assert_eq!(h.rate, RateCode::R2M);
        assert!(!h.ack_enable);
        assert_eq!(h.address, [0xFF, 0xE7, 0xE7, 0xE7, 0xE7]);
        let mut out = [0u8; 40];
        let n = h.emit(p, &mut out).unwrap();
        assert_eq!(&out[..n], &INLINE_BROADCAST_POSE);
        let mut bad = INLINE_BROADCAST_POSE;
        bad[0] = 0x14;
        assert_eq!(
            InlineOutHeader::parse(&bad),
            Err(WireError::LengthMismatch {
                declared: 20,
                got: 21
            })
        );
        assert!(h.emit(&[0; 33], &mut out).is_err());
        assert!(h.emit(&[0; 4], &mut [0u8; 11]).is_err());
    }

    #[test]
    fn inline_reply_modes() {
        let r = parse_inline_reply(InlineMode::On, &[0x03, 0x11, 0xF7]).unwrap();
        assert!(r.status.acked && r.status.retries == 1 && r.rssi_magnitude_db.is_none());
        assert_eq!(r.payload, &[0xF7]);
        let r = parse_inline_reply(InlineMode::OnWithRssi, &[0x04, 0x03, 0x3C, 0xF3]).unwrap();
        assert_eq!(r.rssi_magnitude_db, Some(60));
        assert!(r.status.power_detector);
        let mut out = [0u8; 40];
        let n = emit_inline_reply(InlineMode::OnWithRssi, &r, &mut out).unwrap();
        assert_eq!(&out[..n], &[0x04, 0x03, 0x3C, 0xF3]);
        let r = parse_inline_reply(InlineMode::On, &[0x02, 0x04]).unwrap();
        assert!(r.status.invalid_settings && !r.status.acked);
        assert!(parse_inline_reply(InlineMode::On, &[0x02]).is_err());
    }

    #[test]
    fn pair_form_rules() {
        let a = [0x6E; 29];
        let mut out = [0u8; 64];
        assert_eq!(emit_pair(&a, &a, &mut out), Ok(58));
        assert!(emit_pair(&a[..16], &a[..16], &mut out).is_err());
        assert!(emit_pair(&a[..20], &a[..19], &mut out).is_err());
        // 2 × 32 bytes would be a 64-byte OUT, which the CR2 5.4 holds back.
        let full = [0x6E; 32];
        assert!(emit_pair(&full, &full, &mut out).is_err());
        assert_eq!(emit_pair(&full[..31], &full[..31], &mut out), Ok(62));
        let (x, y) = split_no_ack_out(&out[..58], true);
        assert_eq!((x.len(), y.map(<[u8]>::len)), (29, Some(29)));
        assert_eq!(split_no_ack_out(&out[..58], false).1, None);
    }
}
