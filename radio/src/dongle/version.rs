//! Crazyradio firmware identification from bcdDevice and the feature gates that follow from it
//! (protocol notes §1.2): which dongle kind, whether inline mode, inline RSSI, the two-packet
//! no-ack form, 250 kbit/s and which channels exist.

/// The hardware family, as far as the host protocol is concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DongleKind {
    /// Crazyradio / Crazyradio PA (nRF24LU1+).
    CrazyradioPa,
    /// Crazyradio 2.0 (nRF52840) with the legacy-compatible USB protocol.
    Crazyradio2,
}

/// Firmware version as reported in bcdDevice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FirmwareVersion {
    bcd: u16,
}

/// bcdDevice of the last PA release (0.53).
pub const BCD_PA_RELEASE_053: u16 = 0x0053;
/// bcdDevice of every PA master build since 2016 (99.55): two no-ack packets per OUT.
pub const BCD_PA_MASTER: u16 = 0x9955;
/// Oldest PA firmware this driver accepts (0.50, like crazyradio-rs).
pub const BCD_PA_MINIMUM: u16 = 0x0050;

impl FirmwareVersion {
    /// Wrap a bcdDevice value.
    pub const fn from_bcd(bcd: u16) -> Self {
        FirmwareVersion { bcd }
    }

    /// The raw bcdDevice.
    pub const fn bcd(self) -> u16 {
        self.bcd
    }

    /// High byte (e.g. 5 for CR2 5.4, 0x99 for PA master).
    pub const fn major(self) -> u8 {
        (self.bcd >> 8) as u8
    }

    /// Low byte (e.g. 4 for CR2 5.4, 0x53 for PA 0.53).
    pub const fn minor(self) -> u8 {
        (self.bcd & 0xFF) as u8
    }

    /// The dongle family: major 0 or 0x99 is a PA; 3 (1.x builds, inferred) and 5 are a 2.0.
    pub const fn kind(self) -> Option<DongleKind> {
        match self.major() {
            0x00 | 0x99 => Some(DongleKind::CrazyradioPa),
            0x03 | 0x05 => Some(DongleKind::Crazyradio2),
            _ => None,
        }
    }

    /// Whether this driver supports the firmware at all.
    pub const fn is_supported(self) -> bool {
        match self.kind() {
            Some(DongleKind::CrazyradioPa) => self.bcd >= BCD_PA_MINIMUM,
            Some(DongleKind::Crazyradio2) => true,
            None => false,
        }
    }

    const fn cr2_at_least(self, major: u8, minor: u8) -> bool {
        matches!(self.kind(), Some(DongleKind::Crazyradio2))
            && (self.major() > major || (self.major() == major && self.minor() >= minor))
    }

    /// CR2 ≥ 5.1: inline settings mode 1.
    pub const fn has_inline(self) -> bool {
        self.cr2_at_least(5, 1)
    }

    /// CR2 ≥ 5.3: inline mode 2 (RSSI in every reply).
    pub const fn has_inline_rssi(self) -> bool {
        self.cr2_at_least(5, 3)
    }

    /// CR2 ≥ 5.0: packet-loss simulation request 0x30.
    pub const fn has_loss_simulation(self) -> bool {
        self.cr2_at_least(5, 0)
    }

    /// A legacy no-ack OUT longer than 32 bytes is sent as two packets (PA 99.55, any CR2).
    pub const fn splits_no_ack_pairs(self) -> bool {
        match self.kind() {
            Some(DongleKind::CrazyradioPa) => self.bcd == BCD_PA_MASTER,
            Some(DongleKind::Crazyradio2) => true,
            None => false,
        }
    }

    /// 250 kbit/s exists (PA only).
    pub const fn has_250k(self) -> bool {
        matches!(self.kind(), Some(DongleKind::CrazyradioPa))
    }

    /// Highest channel that is applied (PA 125, CR2 100).
    pub const fn max_channel(self) -> u8 {
        match self.kind() {
            Some(DongleKind::Crazyradio2) => 100,
            _ => 125,
        }
    }

    /// ARD is applied (PA); the CR2 ignores it.
    pub const fn applies_ard(self) -> bool {
        matches!(self.kind(), Some(DongleKind::CrazyradioPa))
    }
}

impl std::fmt::Display for FirmwareVersion {
    /// Printed like cflib: the two bytes in hex joined by a dot (0.53, 99.55, 5.4).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:x}.{:x}", self.major(), self.minor())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gates() {
        let pa = FirmwareVersion::from_bcd(0x0053);
        assert_eq!(pa.kind(), Some(DongleKind::CrazyradioPa));
        assert!(pa.is_supported() && !pa.splits_no_ack_pairs() && !pa.has_inline());
        assert_eq!(pa.to_string(), "0.53");
        let m = FirmwareVersion::from_bcd(0x9955);
        assert!(m.splits_no_ack_pairs() && m.has_250k());
        assert_eq!(m.to_string(), "99.55");
        let c50 = FirmwareVersion::from_bcd(0x0500);
        assert!(c50.has_loss_simulation() && !c50.has_inline());
        let c52 = FirmwareVersion::from_bcd(0x0502);
        assert!(c52.has_inline() && !c52.has_inline_rssi());
        let c54 = FirmwareVersion::from_bcd(0x0504);
        assert!(c54.has_inline_rssi() && !c54.has_250k() && c54.max_channel() == 100);
        assert_eq!(c54.to_string(), "5.4");
        assert!(!FirmwareVersion::from_bcd(0x0040).is_supported());
        assert!(!FirmwareVersion::from_bcd(0x1234).is_supported());
    }
}
