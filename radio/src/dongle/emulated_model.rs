//! The firmware profiles of the emulated Crazyradio ([`DongleModel`]) and their timing
//! ([`TimingModel`]). Each behaviour the emulation reproduces is a method here that names the
//! firmware source it follows; `emulated` only asks these methods. Sources, as `repo:path`:
//! `crazyradio-firmware` (PA: tag 0.53 = release, master 92dd1d8 = 99.55) and
//! `crazyradio2-firmware` (tags 1.0–1.2, 1.2.1, 5.0–5.4).

use super::version::BCD_PA_RELEASE_053;
use super::version::{BCD_CR2_V1_ZEPHYR_3_2, BCD_CR2_V1_ZEPHYR_4_2, BCD_PA_MASTER};
use super::wire::InlineMode;

/// Which firmware the emulation behaves like.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DongleModel {
    /// Crazyradio PA, release 0.53 (bcdDevice 0x0053): no-ack packets never reach the air.
    PaRelease053,
    /// Crazyradio PA, master build 99.55 (bcdDevice 0x9955): no-ack works, > 32-byte no-ack
    /// OUTs are split in two packets.
    PaMaster9955,
    /// Crazyradio 2.0 firmware 1.x ("CRPA emulation" builds): legacy protocol only, bcdDevice is
    /// the Zephyr kernel version (inferred, §0.7).
    Crazyradio2V1 {
        /// 1.2.1 (Zephyr 4.2, bcdDevice 0x0402, each no-ack packet sent once) instead of
        /// 1.0–1.2 (Zephyr 3.2, bcdDevice 0x0302, each no-ack packet sent ARC + 1 times).
        patched: bool,
    },
    /// Crazyradio 2.0 firmware 5.`minor` (bcdDevice 0x05mm): loss simulation from 5.0, inline
    /// from 5.1, inline RSSI from 5.3, the 64-byte OUT hold-back from 5.4.
    Crazyradio2 {
        /// Minor version (0-4).
        minor: u8,
    },
}

impl DongleModel {
    /// The latest Crazyradio 2.0 (5.4).
    pub const CR2_LATEST: DongleModel = DongleModel::Crazyradio2 { minor: 4 };
    /// Crazyradio 2.0 firmware 1.2 (the unkind 1.x: broadcasts repeated ARC + 1 times).
    pub const CR2_V1: DongleModel = DongleModel::Crazyradio2V1 { patched: false };
    /// Every profile, for matrix tests.
    pub const ALL: [DongleModel; 5] = [
        DongleModel::PaRelease053,
        DongleModel::PaMaster9955,
        DongleModel::CR2_V1,
        DongleModel::Crazyradio2V1 { patched: true },
        DongleModel::CR2_LATEST,
    ];

    /// bcdDevice of this model.
    pub const fn bcd(self) -> u16 {
        match self {
            DongleModel::PaRelease053 => BCD_PA_RELEASE_053,
            DongleModel::PaMaster9955 => BCD_PA_MASTER,
            DongleModel::Crazyradio2V1 { patched: false } => BCD_CR2_V1_ZEPHYR_3_2,
            DongleModel::Crazyradio2V1 { patched: true } => BCD_CR2_V1_ZEPHYR_4_2,
            DongleModel::Crazyradio2 { minor } => 0x0500 | minor as u16,
        }
    }

    /// A Crazyradio 2.0 (any firmware).
    pub const fn is_cr2(self) -> bool {
        matches!(
            self,
            DongleModel::Crazyradio2 { .. } | DongleModel::Crazyradio2V1 { .. }
        )
    }

    const fn cr2_5_at_least(self, m: u8) -> bool {
        matches!(self, DongleModel::Crazyradio2 { minor } if minor >= m)
    }

    /// A no-ack packet reaches the air. PA 0.53 clocks the payload in with opcode 0xD0, which is
    /// not W_TX_PAYLOAD_NO_ACK (0xB0), and FEATURE is 0x06 (EN_DYN_ACK clear), so the TX FIFO
    /// stays empty and the CE pulse sends nothing; the OUT is accepted and no IN is armed
    /// (`crazyradio-firmware@0.53:firmware/src/radio.c` `radioTxPacketNoAck`, `radioInit`;
    /// `firmware/src/main.c` `main`, the `!needAck` branch).
    pub(super) const fn no_ack_reaches_air(self) -> bool {
        !matches!(self, DongleModel::PaRelease053)
    }

    /// Longest OUT the firmware takes from one USB packet: PA 0.53 caps every OUT at 32 bytes
    /// before looking at the ack mode (`crazyradio-firmware@0.53:firmware/src/main.c`); PA master
    /// at 64 (`crazyradio-firmware:firmware/src/main.c` `legacyRun`); the CR2 reads whole 64-byte
    /// packets (`crazyradio2-firmware:src/legacy_usb.c` `crazyradio_out_cb`).
    pub(super) const fn max_command_len(self) -> usize {
        match self {
            DongleModel::PaRelease053 => 32,
            DongleModel::Crazyradio2 { minor } if minor >= 4 => 128,
            _ => 64,
        }
    }

    /// A no-ack OUT of 33-64 bytes is two packets of length/2
    /// (`crazyradio-firmware:firmware/src/main.c` `legacyRun`; `crazyradio2-firmware@1.0:src/legacy_usb.c`
    /// `usb_thread` and every later tag). PA 0.53 has already capped it at 32.
    pub(super) const fn splits_no_ack(self) -> bool {
        !matches!(self, DongleModel::PaRelease053)
    }

    /// Times one no-ack packet goes on the air at `arc`: CR2 1.0–1.2 leaves the retry loop only
    /// on an ack, so a no-ack packet is sent ARC + 1 times (`crazyradio2-firmware@1.2:src/esb.c`
    /// `esb_send_packet`, crazyradio2-firmware#4); 1.2.1 and 5.x break out at once (PR #11).
    pub(super) const fn no_ack_copies(self, arc: u8) -> u8 {
        match self {
            DongleModel::Crazyradio2V1 { patched: false } => arc + 1,
            _ => 1,
        }
    }

    /// The best inline mode (`crazyradio2-firmware@5.1` / `@5.3:src/legacy_usb.c`
    /// `crazyradio_vendor_handler`: 5.1/5.2 queue only wValue < 2, 5.3+ ≤ 2; older ones STALL 0x23).
    pub(super) const fn inline_max(self) -> Option<InlineMode> {
        if self.cr2_5_at_least(3) {
            Some(InlineMode::OnWithRssi)
        } else if self.cr2_5_at_least(1) {
            Some(InlineMode::On)
        } else {
            None
        }
    }

    /// Request 0x30 is the packet-loss simulation (`crazyradio2-firmware@5.0:src/legacy_usb.c`).
    pub(super) const fn has_loss_simulation(self) -> bool {
        self.cr2_5_at_least(0)
    }

    /// An OUT of exactly 64 bytes is held until a short USB packet follows and then merged with
    /// it into one command of up to 128 bytes (`crazyradio2-firmware@5.4:src/legacy_usb.c`
    /// `crazyradio_out_cb`, from the sniffer-mode commit b355a5c).
    pub(super) const fn holds_full_packet(self) -> bool {
        self.cr2_5_at_least(4)
    }

    /// 5.1 answers invalid inline settings with the legacy 1-byte `00`; 5.2 fixed it to an
    /// inline header (`crazyradio2-firmware`, diff 5.1..5.2 of `src/legacy_usb.c`).
    pub(super) const fn invalid_inline_reply_is_legacy(self) -> bool {
        matches!(self, DongleModel::Crazyradio2 { minor: 1 })
    }

    /// SET_RADIO_ADDRESS data lengths accepted: PA 0.53 exactly 5
    /// (`crazyradio-firmware@0.53:firmware/src/main.c` `handleUsbVendorSetup`), PA master 3-5
    /// (`crazyradio-firmware:firmware/src/main.c`), CR2 exactly 5
    /// (`crazyradio2-firmware:src/legacy_usb.c` `handle_vendor_command`, `wLength == 5`).
    pub(super) fn address_len_ok(self, n: usize) -> bool {
        match self {
            DongleModel::PaMaster9955 => (3..=5).contains(&n),
            _ => n == 5,
        }
    }

    /// SET_MODE (0x22) is accepted: PA master handles it (`crazyradio-firmware:firmware/inc/usb.h`),
    /// every CR2 accepts and ignores it (`crazyradio2-firmware:src/legacy_usb.c`); PA 0.53 does not
    /// know it (`crazyradio-firmware@0.53:firmware/src/main.c`: STALL).
    pub(super) const fn accepts_set_mode(self) -> bool {
        !matches!(self, DongleModel::PaRelease053)
    }

    /// SET_DATA_RATE with wValue ≥ 3: CR2 1.x STALLs (its vendor handler only takes < 3,
    /// `crazyradio2-firmware@1.2:src/legacy_usb.c`); CR2 5.x queues and ignores it; the PA ignores
    /// it (`crazyradio-firmware:firmware/src/radio.c` `radioSetDataRate`).
    pub(super) const fn stalls_bad_rate(self) -> bool {
        matches!(self, DongleModel::Crazyradio2V1 { .. })
    }

    /// The channel the firmware's state starts on: PA 2 (`crazyradio-firmware:firmware/src/radio.c`
    /// `radioConf`), CR2 1.x 2 (`crazyradio2-firmware@1.2:src/legacy_usb.c` `state`; its radio is
    /// on 47 until the host sets a channel, not modelled), CR2 5.x 42
    /// (`crazyradio2-firmware:src/legacy_usb.c` `state`, `src/esb.c` `esb_init`).
    pub(super) const fn initial_channel(self) -> u8 {
        match self {
            DongleModel::Crazyradio2 { .. } => 42,
            _ => 2,
        }
    }
}

/// USB and air timing in simulated time, in microseconds.
///
/// Crazyradio 2.0 (protocol notes §7.4, crazyradio2-firmware#9): ≈2.5 ms per control transfer and
/// ≈0.7 ms per bulk OUT+IN, split here 350 + 350 µs; each hardware retry adds 500 µs (the CR2
/// ignores ARD; assumed). Crazyradio PA (no primary measurement exists, §10): USB full-speed 1 ms
/// frames, OUT and IN in separate frames, so 1 ms each (≈500 acked packets/s, the 2012 wiki figure),
/// 1 ms per control transfer (assumed), and each retry adds the ARD delay.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimingModel {
    /// One vendor control transfer.
    pub control_us: u64,
    /// One bulk OUT including the first radio attempt.
    pub bulk_out_us: u64,
    /// One bulk IN that returns data.
    pub bulk_in_us: u64,
    /// Each extra radio attempt (retry) when ARD is not applied.
    pub retry_us: u64,
    /// Each further radio packet of one OUT (the second of a pair, a repeated no-ack copy).
    pub second_packet_us: u64,
    /// Use the dongle's ARD setting for the retry delay (PA) instead of `retry_us`.
    pub retry_from_ard: bool,
}

impl TimingModel {
    /// The Crazyradio 2.0 model.
    pub const CRAZYRADIO2: TimingModel = TimingModel {
        control_us: 2500,
        bulk_out_us: 350,
        bulk_in_us: 350,
        retry_us: 500,
        second_packet_us: 150,
        retry_from_ard: false,
    };
    /// The Crazyradio PA model.
    pub const CRAZYRADIO_PA: TimingModel = TimingModel {
        control_us: 1000,
        bulk_out_us: 1000,
        bulk_in_us: 1000,
        retry_us: 500,
        second_packet_us: 150,
        retry_from_ard: true,
    };

    /// The model for a firmware model.
    pub const fn for_model(m: DongleModel) -> Self {
        if m.is_cr2() {
            TimingModel::CRAZYRADIO2
        } else {
            TimingModel::CRAZYRADIO_PA
        }
    }
}
