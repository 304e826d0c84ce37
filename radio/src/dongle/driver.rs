//! The Crazyradio driver over any [`UsbBackend`]: open and version gating, the init sequence every
//! host library sends, a settings cache (no redundant control transfers), inline mode on CR2 ≥ 5.1,
//! acked and no-ack sends (including the two-packets-per-OUT broadcast form), and a host-side
//! channel scan. It decodes acks with `wire`; it knows nothing about safelink or CRTP ports.
//!
//! Firmware limits it works around (protocol notes §0; [`Capabilities`] names the sources):
//! - **No broadcast before PA 99.55**: [`Crazyradio::send_no_ack`] refuses instead of sending
//!   into the void; callers ask [`Crazyradio::capabilities`] and go unicast.
//! - **Inline mode reaches only 2M**: a send at 1M while inline is on turns inline off for good on
//!   this dongle and goes out in legacy mode (logged once), or, with
//!   [`DriverConfig::inline_fallback`] off, fails with [`Error::InlineRate`].
//! - **No bulk OUT of exactly 64 bytes** (CR2 5.4 holds it back): pairs are at most 2 × 31 bytes,
//!   and every OUT goes through one guard.
//! - **USB resynchronisation**: after a bulk timeout the reply may still come and would be read as
//!   the answer to the next packet. Before the next OUT the driver drains EP 0x81 (first read
//!   [`DriverConfig::resync_timeout`], then [`DriverConfig::drain_timeout`]), and in inline mode it
//!   discards replies that cannot belong to the request (an ack for a no-ack packet; a not-acked
//!   reply whose retry count is not ARC). Each discarded reply counts in [`Crazyradio::resyncs`].

use super::usb::{request, UsbBackend, UsbErrorKind, MAX_TRANSFER_LEN};
use super::version::{Capabilities, DongleKind, FirmwareVersion};
use super::wire::{self, AckStatus, InlineMode, InlineOutHeader, RateCode};
use super::{Error, Feature, InvalidSetting};
use flocktime::Duration;

/// The Crazyflie default address (and the dongle's after init): 0xE7E7E7E7E7.
pub const DEFAULT_ADDRESS: [u8; 5] = [0xE7; 5];
/// The broadcast address every nRF51 also listens on: 0xFFE7E7E7E7.
pub const BROADCAST_ADDRESS: [u8; 5] = [0xFF, 0xE7, 0xE7, 0xE7, 0xE7];
/// Channel pushed by the init sequence (the PA's power-on channel).
pub const INIT_CHANNEL: u8 = 2;
/// ARD pushed by the init sequence: 0x80 | 32 ("ack payload of up to 32 bytes").
pub const INIT_ARD_BYTES: u8 = 32;
/// Default ARC (hardware retries).
pub const DEFAULT_ARC: u8 = 3;
/// Maximum stale IN packets read while draining before giving up.
const DRAIN_MAX_PACKETS: usize = 64;
/// Inline replies longer than this are leftover sniffer frames and are skipped.
const MAX_INLINE_REPLY_LEN: usize = 35;

/// Timeouts and preferences of the driver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DriverConfig {
    /// Control transfer timeout (cflib, link-cpp: 1 s).
    pub control_timeout: Duration,
    /// Bulk OUT timeout (link-cpp: 100 ms).
    pub bulk_out_timeout: Duration,
    /// Bulk IN (ack read) timeout (link-cpp: 10 ms; a timeout counts as no ack).
    pub bulk_in_timeout: Duration,
    /// Timeout of each read while draining stale IN packets (1 ms).
    pub drain_timeout: Duration,
    /// Timeout of the first read of a resynchronisation after a bulk timeout (10 ms: the late
    /// reply may still be on its way).
    pub resync_timeout: Duration,
    /// Use the best inline mode the dongle has.
    pub use_inline: bool,
    /// A send at a rate inline mode cannot reach (1M) turns inline off for this dongle and goes
    /// out in legacy mode (default). Off: such a send fails with [`Error::InlineRate`].
    pub inline_fallback: bool,
    /// Hardware retries (ARC), 0-15.
    pub arc: u8,
    /// Output power code 0-3 (3 = 0 dBm).
    pub power: u8,
}

impl Default for DriverConfig {
    fn default() -> Self {
        DriverConfig {
            control_timeout: Duration::from_millis(1000),
            bulk_out_timeout: Duration::from_millis(100),
            bulk_in_timeout: Duration::from_millis(10),
            drain_timeout: Duration::from_millis(1),
            resync_timeout: Duration::from_millis(10),
            use_inline: true,
            inline_fallback: true,
            arc: DEFAULT_ARC,
            power: 3,
        }
    }
}

/// Where a packet goes: channel, data rate and address.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RadioTarget {
    /// Radio channel (0-125 on PA, 0-100 on CR2).
    pub channel: u8,
    /// Data rate.
    pub rate: RateCode,
    /// Address, most significant byte first.
    pub address: [u8; 5],
}

impl RadioTarget {
    /// The broadcast target on `channel` at `rate`.
    pub const fn broadcast(channel: u8, rate: RateCode) -> Self {
        RadioTarget {
            channel,
            rate,
            address: BROADCAST_ADDRESS,
        }
    }
}

/// The decoded result of one acked-mode transmission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ack {
    /// An ack came back.
    pub acked: bool,
    /// Hardware re-sends before the ack (ARC_CNT); equals ARC when not acked (cflib's convention).
    pub retries: u8,
    /// Power detector / "RSSI stronger than -64 dBm" bit.
    pub power_detector: bool,
    /// RSSI of the ack in dBm (CR2 inline mode 2 only, when acked).
    pub rssi_dbm: Option<i16>,
    payload: [u8; wire::MAX_RADIO_PAYLOAD],
    len: u8,
}

impl Ack {
    /// An ack result from its parts (used by emulations and tests).
    pub fn new(status: AckStatus, rssi_dbm: Option<i16>, payload: &[u8]) -> Self {
        let mut buf = [0u8; wire::MAX_RADIO_PAYLOAD];
        let n = payload.len().min(buf.len());
        if let (Some(dst), Some(src)) = (buf.get_mut(..n), payload.get(..n)) {
            dst.copy_from_slice(src);
        }
        Ack {
            acked: status.acked,
            retries: status.retries,
            power_detector: status.power_detector,
            rssi_dbm,
            payload: buf,
            len: n as u8,
        }
    }

    /// A lost transaction after `arc` retries.
    pub fn lost(arc: u8) -> Self {
        let mut a = Ack::new(AckStatus::default(), None, &[]);
        a.retries = arc;
        a
    }

    /// The ack payload (0-32 bytes; empty when not acked).
    pub fn payload(&self) -> &[u8] {
        self.payload.get(..usize::from(self.len)).unwrap_or(&[])
    }
}

/// A set of radio channels 0-127 (scan results).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct ChannelSet(u128);

impl ChannelSet {
    /// Add a channel (ignored above 127).
    pub fn insert(&mut self, ch: u8) {
        if let Some(bit) = 1u128.checked_shl(u32::from(ch)) {
            self.0 |= bit;
        }
    }

    /// Whether `ch` is in the set.
    pub fn contains(&self, ch: u8) -> bool {
        1u128
            .checked_shl(u32::from(ch))
            .is_some_and(|bit| self.0 & bit != 0)
    }

    /// The channels in increasing order.
    pub fn iter(&self) -> impl Iterator<Item = u8> + '_ {
        (0u8..128).filter(|&c| self.contains(c))
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.0 == 0
    }
}

/// What the dongle is known to be set to (None = unknown, must be sent).
#[derive(Debug, Clone, Copy, Default)]
struct SettingsCache {
    channel: Option<u8>,
    rate: Option<RateCode>,
    address: Option<[u8; 5]>,
    power: Option<u8>,
    arc: Option<u8>,
    ard: Option<u8>,
    ack_enable: Option<bool>,
    cont_carrier: Option<bool>,
}

/// A Crazyradio over a USB backend. One thread owns it.
#[derive(Debug)]
pub struct Crazyradio<B: UsbBackend> {
    backend: B,
    version: FirmwareVersion,
    kind: DongleKind,
    cfg: DriverConfig,
    inline: InlineMode,
    /// Inline mode was left because a target needed a rate it cannot carry: do not turn it on again.
    inline_blocked: bool,
    cache: SettingsCache,
    control_transfers: u64,
    loss_sim_on: bool,
    resync_pending: bool,
    resyncs: u64,
}

impl<B: UsbBackend> Crazyradio<B> {
    /// Check the descriptor, gate on the firmware version and run the init sequence.
    pub fn open(backend: B, cfg: DriverConfig) -> Result<Self, Error> {
        let d = backend.descriptor();
        if (d.vendor_id, d.product_id) != (super::usb::CRAZYRADIO_VID, super::usb::CRAZYRADIO_PID) {
            return Err(Error::NotACrazyradio {
                vid: d.vendor_id,
                pid: d.product_id,
            });
        }
        let version = FirmwareVersion::from_bcd(d.bcd_device);
        let kind = match version.kind() {
            Some(k) if version.is_supported() => k,
            _ => return Err(Error::UnsupportedFirmware(version)),
        };
        let mut radio = Crazyradio {
            backend,
            version,
            kind,
            cfg,
            inline: InlineMode::Off,
            inline_blocked: false,
            cache: SettingsCache::default(),
            control_transfers: 0,
            loss_sim_on: false,
            resync_pending: false,
            resyncs: 0,
        };
        radio.reset()?;
        Ok(radio)
    }

    /// Drain, push the full configuration (2M, channel 2, carrier off, E7E7E7E7E7, power, ARC,
    /// ARD 32 bytes, ack on), switch to the best inline mode, drain again.
    pub fn reset(&mut self) -> Result<(), Error> {
        self.drain()?;
        self.cache = SettingsCache::default();
        self.inline = InlineMode::Off;
        self.set_data_rate(RateCode::R2M)?;
        self.set_channel(INIT_CHANNEL)?;
        self.set_cont_carrier(false)?;
        self.set_address(DEFAULT_ADDRESS)?;
        self.set_power(self.cfg.power)?;
        self.set_arc(self.cfg.arc)?;
        self.set_ard_bytes(INIT_ARD_BYTES)?;
        self.set_ack_enable(true)?;
        self.resync_pending = false;
        if self.cfg.use_inline && !self.inline_blocked {
            // Like crazyradio-rs: try the best mode first, ignore refusals (STALL on older 5.x).
            for mode in [InlineMode::OnWithRssi, InlineMode::On] {
                if self.set_inline_mode(mode).is_ok() {
                    break;
                }
            }
        }
        self.drain()
    }

    /// Read and discard stale IN packets until a read times out.
    pub fn drain(&mut self) -> Result<(), Error> {
        let mut buf = [0u8; MAX_TRANSFER_LEN];
        for _ in 0..DRAIN_MAX_PACKETS {
            match self.backend.bulk_in(&mut buf, self.cfg.drain_timeout) {
                Ok(_) => continue,
                Err(e) if e.is_transient() => return Ok(()),
                Err(e) => return Err(e.into()),
            }
        }
        Err(Error::DrainFailed(DRAIN_MAX_PACKETS))
    }

    /// Firmware version from bcdDevice.
    pub fn version(&self) -> FirmwareVersion {
        self.version
    }

    /// PA or 2.0.
    pub fn kind(&self) -> DongleKind {
        self.kind
    }

    /// What the firmware can do (broadcast, pairs, inline, …), from its version.
    pub fn capabilities(&self) -> Capabilities {
        self.version.capabilities()
    }

    /// Stale IN packets discarded to resynchronise replies with requests (after bulk timeouts,
    /// and inline replies that could not belong to their request), since open.
    pub fn resyncs(&self) -> u64 {
        self.resyncs
    }

    /// The inline mode in use.
    pub fn inline_mode(&self) -> InlineMode {
        self.inline
    }

    /// The dongle's serial number, if known.
    pub fn serial(&self) -> Option<&str> {
        self.backend.descriptor().serial.as_deref()
    }

    /// Control transfers sent since open (the settings cache keeps this low).
    pub fn control_transfers(&self) -> u64 {
        self.control_transfers
    }

    /// The backend (tests reach the emulated dongle through this).
    pub fn backend_mut(&mut self) -> &mut B {
        &mut self.backend
    }

    /// The backend, read-only.
    pub fn backend(&self) -> &B {
        &self.backend
    }

    fn control(&mut self, req: u8, value: u16, data: &[u8]) -> Result<(), Error> {
        self.control_transfers += 1;
        self.backend
            .control_out(req, value, 0, data, self.cfg.control_timeout)
            .map_err(Error::from)
    }

    fn check_channel(&self, channel: u8) -> Result<(), Error> {
        let max = self.version.max_channel();
        if channel > max {
            return Err(Error::InvalidSetting(InvalidSetting::Channel {
                channel,
                max,
            }));
        }
        Ok(())
    }

    fn check_rate(&self, rate: RateCode) -> Result<(), Error> {
        match rate {
            RateCode::R1M | RateCode::R2M => Ok(()),
            RateCode::R250K if self.version.has_250k() => Ok(()),
            RateCode::R250K => Err(Error::Unsupported {
                feature: Feature::Rate250K,
                version: self.version,
            }),
            RateCode::Unknown(_) => Err(Error::InvalidSetting(InvalidSetting::DataRate(rate))),
        }
    }

    /// Set the channel. In inline mode this only updates the cache (a control transfer would turn inline off).
    pub fn set_channel(&mut self, channel: u8) -> Result<(), Error> {
        self.check_channel(channel)?;
        if self.cache.channel != Some(channel) && self.inline == InlineMode::Off {
            self.control(request::SET_RADIO_CHANNEL, u16::from(channel), &[])?;
        }
        self.cache.channel = Some(channel);
        Ok(())
    }

    /// Set the data rate (cached; inline: cache only).
    pub fn set_data_rate(&mut self, rate: RateCode) -> Result<(), Error> {
        self.check_rate(rate)?;
        if self.cache.rate != Some(rate) && self.inline == InlineMode::Off {
            self.control(request::SET_DATA_RATE, u16::from(rate.code()), &[])?;
            // The PA recomputes the ARD step from the ack-bytes setting on every rate change.
        }
        self.cache.rate = Some(rate);
        Ok(())
    }

    /// Set the address (cached; inline: cache only).
    pub fn set_address(&mut self, address: [u8; 5]) -> Result<(), Error> {
        if self.cache.address != Some(address) && self.inline == InlineMode::Off {
            self.control(request::SET_RADIO_ADDRESS, 0, &address)?;
        }
        self.cache.address = Some(address);
        Ok(())
    }

    /// Enable or disable auto-ack (cached; inline: cache only, the header carries it).
    pub fn set_ack_enable(&mut self, on: bool) -> Result<(), Error> {
        if self.cache.ack_enable != Some(on) && self.inline == InlineMode::Off {
            self.control(request::ACK_ENABLE, u16::from(on), &[])?;
        }
        self.cache.ack_enable = Some(on);
        Ok(())
    }

    /// Set the output power code 0-3 (0 = -18 dBm … 3 = 0 dBm).
    pub fn set_power(&mut self, code: u8) -> Result<(), Error> {
        if code > 3 {
            return Err(Error::InvalidSetting(InvalidSetting::Power(code)));
        }
        if self.cache.power != Some(code) {
            self.control(request::SET_RADIO_POWER, u16::from(code), &[])?;
        }
        self.cache.power = Some(code);
        Ok(())
    }

    /// Set the hardware retry count (0-15).
    pub fn set_arc(&mut self, arc: u8) -> Result<(), Error> {
        if arc > 15 {
            return Err(Error::InvalidSetting(InvalidSetting::Arc(arc)));
        }
        if self.cache.arc != Some(arc) {
            self.control(request::SET_RADIO_ARC, u16::from(arc), &[])?;
        }
        self.cache.arc = Some(arc);
        Ok(())
    }

    fn set_ard_raw(&mut self, value: u8) -> Result<(), Error> {
        if self.cache.ard != Some(value) {
            self.control(request::SET_RADIO_ARD, u16::from(value), &[])?;
        }
        self.cache.ard = Some(value);
        Ok(())
    }

    /// Set ARD as "expected ack payload bytes" (0-32): sends 0x80 | n.
    pub fn set_ard_bytes(&mut self, bytes: u8) -> Result<(), Error> {
        if usize::from(bytes) > wire::MAX_RADIO_PAYLOAD {
            return Err(Error::InvalidSetting(InvalidSetting::Ard(bytes)));
        }
        self.set_ard_raw(0x80 | bytes)
    }

    /// Set ARD as a delay: the smallest step (250 µs each, 0-15) covering `delay`.
    pub fn set_ard_delay(&mut self, delay: Duration) -> Result<(), Error> {
        let us = delay.as_micros();
        let step = us.div_ceil(250).saturating_sub(1);
        let step = u8::try_from(step).unwrap_or(u8::MAX);
        if step > 15 {
            return Err(Error::InvalidSetting(InvalidSetting::Ard(step)));
        }
        self.set_ard_raw(step)
    }

    /// Continuous-carrier test mode (no packets go out while on).
    pub fn set_cont_carrier(&mut self, on: bool) -> Result<(), Error> {
        if self.cache.cont_carrier != Some(on) {
            self.control(request::SET_CONT_CARRIER, u16::from(on), &[])?;
        }
        self.cache.cont_carrier = Some(on);
        Ok(())
    }

    /// Switch inline mode. Turning it off re-sends channel/rate/address/ack on next use.
    pub fn set_inline_mode(&mut self, mode: InlineMode) -> Result<(), Error> {
        let need = match mode {
            InlineMode::Off => None,
            InlineMode::On => Some((self.version.has_inline(), Feature::Inline)),
            InlineMode::OnWithRssi => Some((self.version.has_inline_rssi(), Feature::InlineRssi)),
        };
        if let Some((false, feature)) = need {
            return Err(Error::Unsupported {
                feature,
                version: self.version,
            });
        }
        if mode != InlineMode::Off {
            self.inline_blocked = false;
        }
        if mode == self.inline {
            return Ok(());
        }
        if mode == InlineMode::Off && !self.version.has_inline() {
            self.inline = mode;
            return Ok(());
        }
        self.control(request::SET_INLINE_MODE, mode.value(), &[])?;
        if mode == InlineMode::Off {
            // While inline was on, these were cached without being sent.
            self.cache.channel = None;
            self.cache.rate = None;
            self.cache.address = None;
            self.cache.ack_enable = None;
        }
        self.inline = mode;
        Ok(())
    }

    /// CR2 ≥ 5.0: let the dongle drop `packet_pct` % of packets and `ack_pct` % of acks.
    pub fn set_loss_simulation(&mut self, packet_pct: u8, ack_pct: u8) -> Result<(), Error> {
        if !self.version.has_loss_simulation() {
            return Err(Error::Unsupported {
                feature: Feature::LossSimulation,
                version: self.version,
            });
        }
        self.control(
            request::CR2_PACKET_LOSS_SIM,
            0,
            &[packet_pct.min(100), ack_pct.min(100)],
        )?;
        self.loss_sim_on = packet_pct > 0 || ack_pct > 0;
        Ok(())
    }

    fn check_payload(payload: &[u8]) -> Result<(), Error> {
        if payload.is_empty() || payload.len() > wire::MAX_RADIO_PAYLOAD {
            return Err(Error::InvalidSetting(InvalidSetting::PayloadLength(
                payload.len(),
            )));
        }
        Ok(())
    }

    fn apply_legacy(&mut self, target: &RadioTarget, ack: bool) -> Result<(), Error> {
        self.set_data_rate(target.rate)?;
        self.set_channel(target.channel)?;
        self.set_address(target.address)?;
        self.set_ack_enable(ack)
    }

    /// Drain EP 0x81 after a bulk timeout: a late reply would otherwise be read as the answer to
    /// the next packet. Each packet found counts as one resync.
    fn resync(&mut self) -> Result<(), Error> {
        let mut buf = [0u8; MAX_TRANSFER_LEN];
        let mut timeout = self.cfg.resync_timeout;
        for _ in 0..DRAIN_MAX_PACKETS {
            match self.backend.bulk_in(&mut buf, timeout) {
                Ok(_) => {
                    self.resyncs += 1;
                    timeout = self.cfg.drain_timeout;
                }
                Err(e) if e.kind() == UsbErrorKind::Timeout => {
                    self.resync_pending = false;
                    return Ok(());
                }
                Err(e) => return Err(e.into()),
            }
        }
        Err(Error::DrainFailed(DRAIN_MAX_PACKETS))
    }

    /// Every bulk OUT goes through here: resynchronise first if a transfer timed out, and never
    /// send exactly 64 bytes (the CR2 5.4 would hold it back until the next OUT).
    fn write_out(&mut self, data: &[u8]) -> Result<(), Error> {
        if data.len() == wire::FULL_PACKET_OUT_LEN {
            return Err(Error::InvalidSetting(InvalidSetting::PayloadLength(
                data.len(),
            )));
        }
        if self.resync_pending {
            self.resync()?;
        }
        match self.backend.bulk_out(data, self.cfg.bulk_out_timeout) {
            Ok(_) => Ok(()),
            Err(e) => {
                self.resync_pending |= e.kind() == UsbErrorKind::Timeout;
                Err(e.into())
            }
        }
    }

    /// One bulk IN with the ack-read timeout; a timeout leaves a resync pending.
    fn read_in(&mut self, buf: &mut [u8]) -> Result<usize, Error> {
        match self.backend.bulk_in(buf, self.cfg.bulk_in_timeout) {
            Ok(n) => Ok(n),
            Err(e) => {
                self.resync_pending |= e.kind() == UsbErrorKind::Timeout;
                Err(e.into())
            }
        }
    }

    /// Whether an inline reply can be the answer to a request with `ack` on. From
    /// `crazyradio2-firmware:src/legacy_usb.c` `usb_thread` and `src/esb.c` `esb_send_packet`:
    /// without ack the ack bit and retry count are never set; with ack, a reply that is not acked
    /// carries retries = ARC (`*retry = arc_counter - 1`), unless the loss simulation returned
    /// early (then the count is stale) or the carrier is on.
    fn inline_reply_fits(&self, ack: bool, status: &AckStatus) -> bool {
        if !ack {
            return !status.acked && status.retries == 0;
        }
        let arc = self.cache.arc.unwrap_or(self.cfg.arc);
        let checkable = arc > 0 && !self.loss_sim_on && self.cache.cont_carrier == Some(false);
        status.acked || status.invalid_settings || !checkable || status.retries == arc
    }

    fn inline_out(
        &mut self,
        target: &RadioTarget,
        ack: bool,
        payload: &[u8],
    ) -> Result<Ack, Error> {
        self.check_channel(target.channel)?;
        self.check_rate(target.rate)?;
        if target.rate != RateCode::R2M {
            return Err(Error::InlineRate {
                rate: target.rate,
                version: self.version,
            });
        }
        let header = InlineOutHeader {
            rate: target.rate,
            ack_enable: ack,
            channel: target.channel,
            address: target.address,
        };
        let mut out = [0u8; wire::MAX_INLINE_OUT_LEN];
        let n = header.emit(payload, &mut out)?;
        self.write_out(out.get(..n).unwrap_or(&[]))?;
        let mut buf = [0u8; MAX_TRANSFER_LEN];
        for _ in 0..DRAIN_MAX_PACKETS {
            let len = self.read_in(&mut buf)?;
            if len > MAX_INLINE_REPLY_LEN {
                continue; // a leftover sniffer frame
            }
            let reply = wire::parse_inline_reply(self.inline, buf.get(..len).unwrap_or(&[]))?;
            if !self.inline_reply_fits(ack, &reply.status) {
                self.resyncs += 1; // a late reply to an earlier request
                continue;
            }
            if reply.status.invalid_settings {
                return Err(Error::InvalidSetting(InvalidSetting::RejectedByDongle));
            }
            if !reply.status.acked {
                return Ok(Ack::lost(self.cache.arc.unwrap_or(self.cfg.arc)));
            }
            let rssi = reply.rssi_magnitude_db.map(|m| -i16::from(m));
            return Ok(Ack::new(reply.status, rssi, reply.payload));
        }
        Err(Error::DrainFailed(DRAIN_MAX_PACKETS))
    }

    /// Whether a packet to `target` goes inline. Inline mode carries only 2M (the firmware hands
    /// the header's rate code to `esb_set_bitrate`, so 1M goes out at 2M): for any other rate the
    /// dongle leaves inline mode for good, or the send fails (`inline_fallback` off).
    fn use_inline_for(&mut self, target: &RadioTarget) -> Result<bool, Error> {
        if self.inline == InlineMode::Off {
            return Ok(false);
        }
        if target.rate == RateCode::R2M {
            return Ok(true);
        }
        self.check_rate(target.rate)?;
        if !self.cfg.inline_fallback {
            return Err(Error::InlineRate {
                rate: target.rate,
                version: self.version,
            });
        }
        tracing::warn!(
            version = %self.version,
            rate = ?target.rate,
            "Crazyradio 2.0 inline mode cannot reach this data rate (the firmware sets 2M for 1M): \
             this dongle continues in legacy mode"
        );
        self.set_inline_mode(InlineMode::Off)?;
        self.inline_blocked = true;
        Ok(false)
    }

    /// Send one packet with auto-ack and return the decoded ack. A bulk IN timeout is an error of
    /// kind `Timeout`, which the link layer counts as not acked; the next transfer resynchronises.
    pub fn send(&mut self, target: &RadioTarget, payload: &[u8]) -> Result<Ack, Error> {
        Self::check_payload(payload)?;
        if self.use_inline_for(target)? {
            return self.inline_out(target, true, payload);
        }
        self.apply_legacy(target, true)?;
        self.write_out(payload)?;
        let mut buf = [0u8; MAX_TRANSFER_LEN];
        let len = self.read_in(&mut buf)?;
        let reply = wire::parse_legacy_reply(buf.get(..len).unwrap_or(&[]))?;
        if !reply.status.acked {
            return Ok(Ack::lost(self.cache.arc.unwrap_or(self.cfg.arc)));
        }
        Ok(Ack::new(reply.status, None, reply.payload))
    }

    fn check_broadcast(&self) -> Result<(), Error> {
        if self.capabilities().broadcast {
            return Ok(());
        }
        Err(Error::Unsupported {
            feature: Feature::Broadcast,
            version: self.version,
        })
    }

    /// Send one packet without ack (broadcast). Legacy mode reads nothing back; inline mode reads
    /// the reply the CR2 always sends. Refused on a PA before 99.55, which accepts the OUT and
    /// puts nothing on the air.
    pub fn send_no_ack(&mut self, target: &RadioTarget, payload: &[u8]) -> Result<(), Error> {
        Self::check_payload(payload)?;
        self.check_broadcast()?;
        if self.use_inline_for(target)? {
            return self.inline_out(target, false, payload).map(|_| ());
        }
        self.apply_legacy(target, false)?;
        self.write_out(payload)
    }

    /// Whether [`Self::send_no_ack_pair`] can put both packets in one USB transfer.
    pub fn pairs_in_one_transfer(&self) -> bool {
        self.inline == InlineMode::Off && self.capabilities().paired_broadcast
    }

    /// Send two no-ack packets. On PA 99.55 and CR2 legacy mode, equal-length packets of 17-31
    /// bytes go in one USB OUT (the firmware splits > 32 bytes in halves; 2 × 32 would be the
    /// 64-byte OUT a CR2 5.4 holds back); otherwise two transfers. Returns the number of USB OUT
    /// transfers used.
    pub fn send_no_ack_pair(
        &mut self,
        target: &RadioTarget,
        first: &[u8],
        second: &[u8],
    ) -> Result<u8, Error> {
        Self::check_payload(first)?;
        Self::check_payload(second)?;
        self.check_broadcast()?;
        let inline = self.use_inline_for(target)?;
        let mut out = [0u8; wire::MAX_PAIR_OUT_LEN];
        if !inline && self.pairs_in_one_transfer() {
            if let Ok(n) = wire::emit_pair(first, second, &mut out) {
                self.apply_legacy(target, false)?;
                self.write_out(out.get(..n).unwrap_or(&[]))?;
                return Ok(1);
            }
        }
        self.send_no_ack(target, first)?;
        self.send_no_ack(target, second)?;
        Ok(2)
    }

    /// Host-side scan: send `probe` with ack on each channel in `channels` and collect the ones
    /// that acked (cflib does this instead of the firmware scan, which has a bug).
    pub fn scan_channels(
        &mut self,
        rate: RateCode,
        address: [u8; 5],
        channels: std::ops::RangeInclusive<u8>,
        probe: &[u8],
    ) -> Result<ChannelSet, Error> {
        let mut found = ChannelSet::default();
        let max = self.version.max_channel();
        for channel in channels.filter(|&c| c <= max) {
            let target = RadioTarget {
                channel,
                rate,
                address,
            };
            match self.send(&target, probe) {
                Ok(ack) if ack.acked => found.insert(channel),
                Ok(_) => {}
                Err(e) if e.is_transient() => {}
                Err(e) => return Err(e),
            }
        }
        Ok(found)
    }

    /// Firmware channel scan (request 0x21): the dongle tries `first..=last` and returns the
    /// channels that acked. cflib avoids it (crazyradio-firmware issue #9); provided for completeness.
    pub fn firmware_scan(
        &mut self,
        first: u8,
        last: u8,
        probe: &[u8],
    ) -> Result<ChannelSet, Error> {
        Self::check_payload(probe)?;
        if self.inline != InlineMode::Off {
            self.set_inline_mode(InlineMode::Off)?;
        }
        self.control_transfers += 1;
        self.backend.control_out(
            request::SCAN_CHANNELS,
            u16::from(first),
            u16::from(last.min(125)),
            probe,
            self.cfg.control_timeout,
        )?;
        self.cache.channel = None; // left on the last channel scanned
        let mut buf = [0u8; MAX_TRANSFER_LEN];
        self.control_transfers += 1;
        let n = self.backend.control_in(
            request::SCAN_CHANNELS,
            0,
            0,
            &mut buf,
            self.cfg.control_timeout,
        )?;
        let mut found = ChannelSet::default();
        if n <= 63 {
            for &c in buf.get(..n).unwrap_or(&[]) {
                found.insert(c);
            }
        }
        Ok(found)
    }
}
