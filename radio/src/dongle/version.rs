//! Crazyradio firmware identification from bcdDevice and, in one place, what each firmware can
//! do ([`Capabilities`], protocol notes §0 and §1.2): which dongle kind, broadcasts, the
//! two-packet no-ack form, inline mode and its limits, 250 kbit/s and which channels exist.
//! Every gate names the firmware source it follows.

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
/// bcdDevice of every PA master build since 2016 (99.55): no-ack packets work, two per OUT.
pub const BCD_PA_MASTER: u16 = 0x9955;
/// Oldest PA firmware this driver accepts (0.50, like crazyradio-rs).
pub const BCD_PA_MINIMUM: u16 = 0x0050;
/// bcdDevice of Crazyradio 2.0 firmware 1.0–1.2: not set by the application, so Zephyr's
/// `USB_BCD_DRN` (kernel major.minor in BCD) of the pinned Zephyr v3.2.0
/// (`crazyradio2-firmware@1.2:tools/west.yml`). Inferred, not read from a device (§10).
pub const BCD_CR2_V1_ZEPHYR_3_2: u16 = 0x0302;
/// bcdDevice of Crazyradio 2.0 firmware 1.2.1, built on Zephyr v4.2.0
/// (`crazyradio2-firmware@1.2.1:tools/west.yml`). Inferred like [`BCD_CR2_V1_ZEPHYR_3_2`].
pub const BCD_CR2_V1_ZEPHYR_4_2: u16 = 0x0402;

/// What the firmware behind a bcdDevice can do. Derived in [`FirmwareVersion::capabilities`],
/// the only place where the host decides by version.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Capabilities {
    /// No-ack (broadcast) packets reach the air. False on a PA before 99.55: release 0.53 writes
    /// the payload with opcode 0xD0 instead of W_TX_PAYLOAD_NO_ACK (0xB0) and never sets
    /// EN_DYN_ACK (`crazyradio-firmware@0.53:firmware/src/radio.c` `radioTxPacketNoAck`,
    /// `radioInit` FEATURE = 0x06); crazyflie-link-cpp refuses broadcasts below 99.55
    /// (`crazyflie-link-cpp:src/CrazyradioThread.cpp` `supports_broadcasts`).
    pub broadcast: bool,
    /// A legacy no-ack OUT longer than 32 bytes goes out as two packets of half its length
    /// (`crazyradio-firmware:firmware/src/main.c` `legacyRun`; `crazyradio2-firmware:src/legacy_usb.c`
    /// `usb_thread`, in every release since 1.0).
    pub paired_broadcast: bool,
    /// Inline settings mode 1 (CR2 ≥ 5.1, `crazyradio2-firmware@5.1:src/legacy_usb.c`).
    pub inline: bool,
    /// Inline mode 2, RSSI in every reply (CR2 ≥ 5.3).
    pub inline_rssi: bool,
    /// Inline mode reaches only 2M Crazyflies: the firmware passes the header's rate code straight
    /// to `esb_set_bitrate`, whose enum is 1M = 0, 2M = 1, so code 1 (1M) sets 2M and code 2 (2M)
    /// leaves the radio as it was (`crazyradio2-firmware:src/legacy_usb.c` `usb_thread`,
    /// `src/esb.h` `esbBitrate_t`; 5.1 to 5.4).
    pub inline_2m_only: bool,
    /// Packet-loss simulation, request 0x30 (CR2 ≥ 5.0).
    pub loss_simulation: bool,
    /// 250 kbit/s exists (PA only; the CR2 stores it and then sends nothing).
    pub rate_250k: bool,
    /// Highest channel that is applied (PA 125, CR2 100).
    pub max_channel: u8,
    /// ARD is applied (PA); the CR2 only logs it.
    pub applies_ard: bool,
    /// Every no-ack packet goes out ARC + 1 times: the retry loop only stops on an ack
    /// (`crazyradio2-firmware@1.2:src/esb.c` `esb_send_packet`, crazyradio2-firmware#4; fixed by
    /// PR #11 in 1.2.1). True for bcdDevice 0x03xx (1.0–1.2).
    pub repeats_broadcasts: bool,
    /// A bulk OUT of exactly 64 bytes is held until a short packet follows and is then merged
    /// with it (`crazyradio2-firmware@5.4:src/legacy_usb.c` `crazyradio_out_cb`). True from 5.4.
    pub holds_64_byte_out: bool,
}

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

    /// The dongle family: major 0 or 0x99 is a PA; 3 and 4 (firmware 1.x, the Zephyr version,
    /// inferred) and 5 are a 2.0.
    pub const fn kind(self) -> Option<DongleKind> {
        match self.major() {
            0x00 | 0x99 => Some(DongleKind::CrazyradioPa),
            0x03..=0x05 => Some(DongleKind::Crazyradio2),
            _ => None,
        }
    }

    /// A Crazyradio 2.0 on firmware 1.x (legacy protocol only; bcdDevice is the Zephyr version).
    pub const fn is_cr2_v1(self) -> bool {
        matches!(self.major(), 0x03 | 0x04)
    }

    /// Whether this driver supports the firmware at all.
    pub const fn is_supported(self) -> bool {
        match self.kind() {
            Some(DongleKind::CrazyradioPa) => self.bcd >= BCD_PA_MINIMUM,
            Some(DongleKind::Crazyradio2) => true,
            None => false,
        }
    }

    const fn cr2_5_at_least(self, minor: u8) -> bool {
        self.major() == 0x05 && self.minor() >= minor
    }

    /// Everything the host decides by firmware version.
    pub const fn capabilities(self) -> Capabilities {
        let cr2 = matches!(self.kind(), Some(DongleKind::Crazyradio2));
        let pa = matches!(self.kind(), Some(DongleKind::CrazyradioPa));
        let pa_master = pa && self.bcd >= BCD_PA_MASTER;
        let inline = self.cr2_5_at_least(1);
        Capabilities {
            broadcast: pa_master || cr2,
            paired_broadcast: pa_master || cr2,
            inline,
            inline_rssi: self.cr2_5_at_least(3),
            inline_2m_only: inline,
            loss_simulation: self.cr2_5_at_least(0),
            rate_250k: pa,
            max_channel: if cr2 { 100 } else { 125 },
            applies_ard: pa,
            repeats_broadcasts: self.major() == 0x03,
            holds_64_byte_out: self.cr2_5_at_least(4),
        }
    }

    /// CR2 ≥ 5.1: inline settings mode 1.
    pub const fn has_inline(self) -> bool {
        self.capabilities().inline
    }

    /// CR2 ≥ 5.3: inline mode 2 (RSSI in every reply).
    pub const fn has_inline_rssi(self) -> bool {
        self.capabilities().inline_rssi
    }

    /// CR2 ≥ 5.0: packet-loss simulation request 0x30.
    pub const fn has_loss_simulation(self) -> bool {
        self.capabilities().loss_simulation
    }

    /// A legacy no-ack OUT longer than 32 bytes is sent as two packets (PA 99.55, any CR2).
    pub const fn splits_no_ack_pairs(self) -> bool {
        self.capabilities().paired_broadcast
    }

    /// 250 kbit/s exists (PA only).
    pub const fn has_250k(self) -> bool {
        self.capabilities().rate_250k
    }

    /// Highest channel that is applied (PA 125, CR2 100).
    pub const fn max_channel(self) -> u8 {
        self.capabilities().max_channel
    }

    /// ARD is applied (PA); the CR2 ignores it.
    pub const fn applies_ard(self) -> bool {
        self.capabilities().applies_ard
    }
}

impl std::fmt::Display for FirmwareVersion {
    /// Printed like cflib: the two bytes in hex joined by a dot (0.53, 99.55, 5.4); a CR2 1.x,
    /// whose bcdDevice is the Zephyr version, as `1.x (bcdDevice 3.2)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_cr2_v1() {
            write!(f, "1.x (bcdDevice {:x}.{:x})", self.major(), self.minor())
        } else {
            write!(f, "{:x}.{:x}", self.major(), self.minor())
        }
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
        let v1 = FirmwareVersion::from_bcd(BCD_CR2_V1_ZEPHYR_3_2);
        let c = v1.capabilities();
        assert_eq!(v1.kind(), Some(DongleKind::Crazyradio2));
        assert!(v1.is_supported() && c.broadcast && c.paired_broadcast && c.repeats_broadcasts);
        assert!(!c.inline && !c.loss_simulation && !c.holds_64_byte_out);
        assert_eq!(v1.to_string(), "1.x (bcdDevice 3.2)");
        let v121 = FirmwareVersion::from_bcd(BCD_CR2_V1_ZEPHYR_4_2).capabilities();
        assert!(v121.broadcast && !v121.repeats_broadcasts && !v121.inline);
        assert!(!pa.capabilities().broadcast && !pa.capabilities().paired_broadcast);
        assert!(m.capabilities().broadcast);
        assert!(c54.capabilities().holds_64_byte_out && c54.capabilities().inline_2m_only);
        assert!(!c52.capabilities().holds_64_byte_out);
        assert!(!FirmwareVersion::from_bcd(0x0040).is_supported());
        assert!(!FirmwareVersion::from_bcd(0x1234).is_supported());
    }
}
