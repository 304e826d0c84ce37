//! Host side of safelink, the nRF51's 1-bit sequence scheme (protocol notes §3.5), and the
//! link-port null packets it rides on: handshake `FF 05 01`, poll `FF`, stamping header bits 3
//! (up) and 2 (down), and the accept/duplicate decision on each ack. Pure; no queues.

/// Safelink enable request; the CF echoes it in the ack.
pub const SAFELINK_ENABLE: [u8; 3] = [0xFF, 0x05, 0x01];
/// Safelink disable request.
pub const SAFELINK_DISABLE: [u8; 3] = [0xFF, 0x05, 0x00];
/// The poll packet (a null packet, never delivered to the STM32).
pub const POLL: [u8; 1] = [0xFF];

const UP_BIT: u8 = 0x08;
const DOWN_BIT: u8 = 0x04;
const LINK_BITS_CLEAR: u8 = 0xF3;

/// The firmware's null-packet test on a header byte: `(h & 0xF3) == 0xF3`.
///
/// Local helper so the link layer does not depend on the CRTP codec's types; it is the same rule
/// as `crtp::CrtpHeader::is_null`.
pub const fn is_null_header(h: u8) -> bool {
    h & LINK_BITS_CLEAR == LINK_BITS_CLEAR
}

/// Mask the safelink bits out of a downlink header (link-rs does the same).
pub const fn mask_link_bits(h: u8) -> u8 {
    h & LINK_BITS_CLEAR
}

/// What an ack meant for the downlink.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AckVerdict {
    /// A new downlink packet (deliver it, unless it is a null/empty ack).
    New,
    /// A repeat of a downlink packet already taken: discard.
    Duplicate,
    /// A zero-length ack: no downlink information.
    Empty,
}

/// The host's two sequence bits after a successful handshake (both 0; the CF starts at 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Safelink {
    up: bool,
    down: bool,
}

impl Safelink {
    /// State right after the CF echoed `FF 05 01`.
    pub const fn new() -> Self {
        Safelink {
            up: false,
            down: false,
        }
    }

    /// Clear header bits 2-3 and set bit 3 = up, bit 2 = down.
    pub const fn stamp(&self, header: u8) -> u8 {
        let mut h = header & LINK_BITS_CLEAR;
        if self.up {
            h |= UP_BIT;
        }
        if self.down {
            h |= DOWN_BIT;
        }
        h
    }

    /// Account for an ack to the last stamped packet: toggle `up`; accept the payload if its bit 2
    /// equals `down` (then toggle `down`). Call only for acked transactions.
    pub fn on_ack(&mut self, ack_payload: &[u8]) -> AckVerdict {
        self.up = !self.up;
        let Some(&h) = ack_payload.first() else {
            return AckVerdict::Empty;
        };
        if (h & DOWN_BIT != 0) == self.down {
            self.down = !self.down;
            AckVerdict::New
        } else {
            AckVerdict::Duplicate
        }
    }

    /// The current (up, down) bits.
    pub const fn bits(&self) -> (bool, bool) {
        (self.up, self.down)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamping_and_acceptance() {
        let mut s = Safelink::new();
        assert_eq!(s.stamp(0x3C), 0x30);
        assert_eq!(s.stamp(0xFF), 0xF3);
        // CF flipped its down bit to 0 and sends data with bit 2 = 0: accept.
        assert_eq!(s.on_ack(&[0x52, 1]), AckVerdict::New);
        assert_eq!(s.bits(), (true, true));
        assert_eq!(s.stamp(0x3C), 0x3C);
        // A repeat carries the old bit: duplicate.
        assert_eq!(s.on_ack(&[0x52, 1]), AckVerdict::Duplicate);
        assert_eq!(s.on_ack(&[0xF7]), AckVerdict::New);
        assert_eq!(s.on_ack(&[]), AckVerdict::Empty);
        assert!(is_null_header(0xF7) && is_null_header(0xFB) && !is_null_header(0xF2));
        assert_eq!(mask_link_bits(0x5E), 0x52);
    }
}
