//! An emulated Crazyradio behind the [`UsbBackend`] seam, behaving like the dongle firmware of a
//! [`DongleModel`] (`emulated_model` names the source of every per-firmware behaviour): PA 0.53
//! (no-ack packets never reach the air), PA 99.55 (two-packet no-ack OUT), Crazyradio 2.0 1.x
//! (legacy only, broadcasts repeated ARC + 1 times before 1.2.1) and 5.x (legacy and inline
//! modes 1/2 with the inline data-rate bug, no 250K, channels ≤ 100, ARD ignored, control
//! requests that turn inline off, loss simulation, the 5.4 64-byte OUT hold-back). Faults: unplug,
//! one failing transfer, stale IN packets, and late replies (a reply that arrives after the host's
//! IN timeout and then waits in the IN endpoint). The air side reaches [`AirPeer`]s through
//! seeded per-peer loss with ARC retries. Every transfer advances a shared [`SimClock`] by the
//! [`TimingModel`].

use super::emulated_air::{AirFrame, AirPeer, AirReply, LinkModel};
use super::emulated_control::{EmulatedControl, TransferLog};
use super::emulated_model::{DongleModel, TimingModel};
use super::usb::{request, DeviceDescriptor, UsbBackend, UsbError, UsbErrorKind, UsbOp};
use super::usb::{CRAZYRADIO_PID, CRAZYRADIO_VID, MAX_TRANSFER_LEN};
use super::wire::{self, AckStatus, InlineMode, RateCode, Reply};
use flocktime::{Clock, Duration, SimClock};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

const MAX_PENDING_IN: usize = 8;

struct Peer {
    air: Box<dyn AirPeer + Send>,
    link: LinkModel,
}

/// One packet waiting in the IN endpoint (at most one USB packet, [`MAX_TRANSFER_LEN`] bytes, as
/// a full-speed bulk endpoint sends); `late` until the host's first read has timed out. Inline:
/// no allocation per reply.
#[derive(Debug)]
struct InPacket {
    buf: [u8; MAX_TRANSFER_LEN],
    len: u8,
    late: bool,
}

impl InPacket {
    /// `data` (cut to one USB packet).
    fn new(data: &[u8], late: bool) -> Self {
        let mut buf = [0u8; MAX_TRANSFER_LEN];
        let n = data.len().min(MAX_TRANSFER_LEN);
        if let (Some(dst), Some(src)) = (buf.get_mut(..n), data.get(..n)) {
            dst.copy_from_slice(src);
        }
        InPacket {
            buf,
            len: u8::try_from(n).unwrap_or(u8::MAX),
            late,
        }
    }

    fn data(&self) -> &[u8] {
        self.buf.get(..usize::from(self.len)).unwrap_or(&[])
    }
}

/// The most control transfers [`EmulatedCrazyradio::control_history`] keeps (the older half is
/// dropped when it fills).
pub const CONTROL_HISTORY_CAP: usize = 4096;

/// The emulated dongle. Build it, add peers, then hand it to `Crazyradio::open`.
pub struct EmulatedCrazyradio {
    model: DongleModel,
    descriptor: DeviceDescriptor,
    clock: SimClock,
    timing: TimingModel,
    rng: ChaCha8Rng,
    fault_rng: ChaCha8Rng,
    /// The firmware's state: what the host set (CR2 `state.channel`, `state.datarate`).
    channel: u8,
    rate: RateCode,
    /// What the radio really runs on (CR2: `esb_set_channel` applies only ≤ 100, `esb_set_bitrate`
    /// only its enum values). On the PA always the same as the state.
    air_channel: u8,
    air_rate: RateCode,
    address: [u8; 5],
    power: u8,
    arc: u8,
    ard: u8,
    ack_enable: bool,
    cont_carrier: bool,
    inline: InlineMode,
    loss_sim: (u8, u8),
    last_rssi: u8,
    scan_result: Vec<u8>,
    pending_in: VecDeque<InPacket>,
    held_out: Option<Vec<u8>>,
    plugged: bool,
    fail_next: Option<(UsbOp, UsbErrorKind)>,
    peers: Vec<Peer>,
    control: EmulatedControl,
    log: TransferLog,
    last_us: u64,
    last_out: Vec<u8>,
    /// Accepted control transfers (request, value, index, data), oldest first, for tests: the
    /// newest [`CONTROL_HISTORY_CAP`] at most (a long `flockd run --emulated` must not grow).
    pub control_history: Vec<(u8, u16, u16, Vec<u8>)>,
}

impl std::fmt::Debug for EmulatedCrazyradio {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EmulatedCrazyradio")
            .field("model", &self.model)
            .field("channel", &self.channel)
            .field("inline", &self.inline)
            .field("log", &self.log)
            .finish_non_exhaustive()
    }
}

impl EmulatedCrazyradio {
    /// A freshly plugged dongle of `model`, advancing `clock`, with RNG `seed`.
    pub fn new(model: DongleModel, clock: SimClock, seed: u64) -> Self {
        let bcd = model.bcd();
        let channel = model.initial_channel();
        EmulatedCrazyradio {
            model,
            descriptor: DeviceDescriptor {
                vendor_id: CRAZYRADIO_VID,
                product_id: CRAZYRADIO_PID,
                bcd_device: bcd,
                serial: Some(format!("EMU{seed:08X}")),
            },
            clock,
            timing: TimingModel::for_model(model),
            rng: ChaCha8Rng::seed_from_u64(seed),
            fault_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_1A7E_4E91_7000),
            channel,
            rate: RateCode::R2M,
            air_channel: channel,
            air_rate: RateCode::R2M,
            address: [0xE7; 5],
            power: 3,
            arc: 3,
            ard: 0x80 | 32,
            ack_enable: true,
            cont_carrier: false,
            inline: InlineMode::Off,
            loss_sim: (0, 0),
            last_rssi: 0,
            scan_result: Vec::new(),
            pending_in: VecDeque::new(),
            held_out: None,
            plugged: true,
            fail_next: None,
            peers: Vec::new(),
            control: EmulatedControl::default(),
            log: TransferLog::default(),
            last_us: 0,
            last_out: Vec::with_capacity(64),
            control_history: Vec::new(),
        }
    }

    /// The firmware profile.
    pub fn model(&self) -> DongleModel {
        self.model
    }

    /// Put a peer on the air with its link model.
    pub fn add_peer(&mut self, peer: Box<dyn AirPeer + Send>, link: LinkModel) -> usize {
        self.peers.push(Peer { air: peer, link });
        self.peers.len() - 1
    }

    /// Change a peer's link model.
    pub fn set_link(&mut self, peer: usize, link: LinkModel) {
        self.control.set_link(peer, link);
    }

    /// A handle on this dongle's faults and OUT log that stays usable after the dongle has been
    /// handed to a driver (and to another thread).
    pub fn control(&self) -> EmulatedControl {
        self.control.clone()
    }

    /// See [`EmulatedControl::set_late_reply_prob`].
    pub fn set_late_reply_prob(&mut self, p: f64) {
        self.control.set_late_reply_prob(p);
    }

    /// See [`EmulatedControl::late_reply_next`].
    pub fn late_reply_next(&mut self) {
        self.control.late_reply_next();
    }

    fn link_of(&self, peer: usize) -> Option<LinkModel> {
        let base = self.peers.get(peer)?.link;
        Some(
            self.control
                .with(|s| s.links.get(peer).copied().flatten())
                .unwrap_or(base),
        )
    }

    /// Replace the timing model.
    pub fn set_timing(&mut self, t: TimingModel) {
        self.timing = t;
    }

    /// The timing model.
    pub fn timing(&self) -> TimingModel {
        self.timing
    }

    /// Unplug (every later transfer fails with `Disconnected`) or plug back.
    pub fn set_plugged(&mut self, plugged: bool) {
        self.plugged = plugged;
        self.control.set_plugged(plugged);
    }

    /// Make the next transfer of `op` fail with `kind` (after its time is spent).
    pub fn fail_next(&mut self, op: UsbOp, kind: UsbErrorKind) {
        self.fail_next = Some((op, kind));
    }

    /// Leave a stale packet in the IN endpoint (as after a host crash).
    pub fn inject_stale_in(&mut self, data: &[u8]) {
        self.pending_in.push_back(InPacket::new(data, false));
    }

    /// Counters.
    pub fn log(&self) -> TransferLog {
        self.log
    }

    /// Simulated duration of the last transfer.
    pub fn last_transfer(&self) -> Duration {
        Duration::from_micros(self.last_us)
    }

    /// The bytes of the last bulk OUT transfer.
    pub fn last_bulk_out(&self) -> &[u8] {
        &self.last_out
    }

    /// The shared simulated clock.
    pub fn clock(&self) -> &SimClock {
        &self.clock
    }

    /// Current radio settings as the firmware stores them: (channel, rate, address, ack
    /// enabled, inline mode).
    pub fn radio_state(&self) -> (u8, RateCode, [u8; 5], bool, InlineMode) {
        (
            self.channel,
            self.rate,
            self.address,
            self.ack_enable,
            self.inline,
        )
    }

    /// What the radio really transmits on: (channel, data rate). Differs from [`Self::radio_state`]
    /// on a CR2 after an unapplied channel (> 100) or after an inline header's rate code.
    pub fn air_state(&self) -> (u8, RateCode) {
        (self.air_channel, self.air_rate)
    }

    /// Current (power, ARC, ARD raw value, continuous carrier).
    pub fn tx_state(&self) -> (u8, u8, u8, bool) {
        (self.power, self.arc, self.ard, self.cont_carrier)
    }

    fn spend(&mut self, us: u64) {
        self.last_us = us;
        self.log.busy_us += us;
        self.clock.advance(Duration::from_micros(us));
    }

    fn spend_extra(&mut self, us: u64) {
        self.log.busy_us += us;
        self.last_us += us;
        self.clock.advance(Duration::from_micros(us));
    }

    fn gate(&mut self, op: UsbOp) -> Result<(), UsbError> {
        if !self.plugged || self.control.with(|s| s.unplugged) {
            self.last_us = 0;
            return Err(UsbError::new(op, UsbErrorKind::Disconnected));
        }
        if let Some((o, k)) = self.fail_next {
            if o == op {
                self.fail_next = None;
                return Err(UsbError::new(op, k));
            }
        }
        Ok(())
    }

    /// Whether the stored settings let the firmware transmit. The PA sends whatever it is set
    /// to (it refuses bad values at the request). The CR2 checks `state.datarate != 0 &&
    /// state.channel <= 100` before each send (`crazyradio2-firmware:src/legacy_usb.c`
    /// `usb_thread`): 250K and channels above 100 are stored but never sent.
    fn settings_valid(&self) -> bool {
        if !self.model.is_cr2() {
            return true;
        }
        self.rate != RateCode::R250K && self.channel <= 100
    }

    fn retry_delay_us(&self) -> u64 {
        if !self.timing.retry_from_ard {
            return self.timing.retry_us;
        }
        let step = if self.ard & 0x80 != 0 {
            // Smallest step whose ack-payload capacity covers the requested bytes (§1.4).
            let bytes = self.ard & 0x7F;
            let table: &[u8] = match self.rate {
                RateCode::R250K => &[0, 0, 8, 16, 24, 32],
                RateCode::R1M => &[15, 32],
                _ => &[5, 32],
            };
            table
                .iter()
                .position(|&cap| cap >= bytes)
                .unwrap_or(table.len()) as u64
        } else {
            u64::from(self.ard & 0x0F)
        };
        (step + 1) * 250
    }

    fn draw(&mut self, p: f64) -> bool {
        p > 0.0 && self.rng.gen::<f64>() < p
    }

    fn frame<'a>(&self, payload: &'a [u8], ack_requested: bool) -> AirFrame<'a> {
        AirFrame {
            channel: self.air_channel,
            rate: self.air_rate,
            address: self.address,
            ack_requested,
            // The nRF radios send at most MAXLEN = 32 payload bytes.
            payload: payload.get(..wire::MAX_RADIO_PAYLOAD).unwrap_or(payload),
        }
    }

    /// One `esb_send_packet` / `radioSendPacket` with ARC retries: (status, rssi magnitude, ack
    /// payload). Not acked reports `retries = ARC`, as the CR2 does (`*retry = arc_counter - 1`,
    /// `crazyradio2-firmware:src/esb.c`); the PA's legacy reply drops it (status byte 0).
    fn transact(&mut self, payload: &[u8]) -> (AckStatus, u8, AirReply) {
        if self.cont_carrier {
            // esb_send_packet returns false while the carrier is on (CR2).
            return (AckStatus::default(), 0, AirReply::empty());
        }
        self.log.radio_packets += 1;
        let now = self.clock.now();
        let (sim_pkt, sim_ack) = self.loss_sim;
        let sim_pkt_lost = self.draw(f64::from(sim_pkt) / 100.0);
        let sim_ack_lost = self.draw(f64::from(sim_ack) / 100.0);
        let mut extra_us = 0;
        for attempt in 0..=self.arc {
            self.log.radio_attempts += 1;
            if attempt > 0 {
                extra_us += self.retry_delay_us();
            }
            if sim_pkt_lost {
                // The CR2 simulation drops the packet before the radio (esb.c): nothing is sent.
                break;
            }
            let frame = self.frame(payload, true);
            let mut got: Option<(AirReply, LinkModel)> = None;
            for i in 0..self.peers.len() {
                let Some(link) = self.link_of(i) else {
                    continue;
                };
                if self.draw(link.uplink_loss) {
                    continue;
                }
                let reply = self
                    .peers
                    .get_mut(i)
                    .and_then(|p| p.air.receive(now, &frame));
                if let (Some(r), None) = (reply, got) {
                    got = Some((r, link));
                }
            }
            let Some((reply, link)) = got else { continue };
            if self.draw(link.ack_loss) {
                continue;
            }
            let jitter = if link.rssi_jitter_db > 0 {
                self.rng
                    .gen_range(-link.rssi_jitter_db..=link.rssi_jitter_db)
            } else {
                0
            };
            let rssi_dbm = (link.rssi_dbm + jitter).clamp(-127, 0);
            let mag = rssi_dbm.unsigned_abs() as u8;
            self.last_rssi = mag;
            self.spend_extra(extra_us);
            if sim_ack_lost {
                // Acked on the air, dropped by the simulation after the loop (esb.c).
                return (
                    AckStatus {
                        retries: attempt,
                        power_detector: mag < 64,
                        ..AckStatus::default()
                    },
                    mag,
                    AirReply::empty(),
                );
            }
            self.log.acked += 1;
            let status = AckStatus {
                acked: true,
                power_detector: mag < 64,
                invalid_settings: false,
                retries: attempt,
            };
            return (status, mag, reply);
        }
        self.spend_extra(extra_us);
        let status = AckStatus {
            retries: if sim_pkt_lost { 0 } else { self.arc },
            // No ack: the RSSI sample is the previous one (RSSISTART runs on an address match).
            power_detector: self.last_rssi < 64,
            ..AckStatus::default()
        };
        (status, self.last_rssi, AirReply::empty())
    }

    /// One no-ack packet: `no_ack_copies` times on the air, never acked; nothing at all on a
    /// PA 0.53 (`emulated_model::DongleModel::no_ack_reaches_air`).
    fn broadcast(&mut self, payload: &[u8]) {
        if !self.model.no_ack_reaches_air() || self.cont_carrier {
            return;
        }
        let (sim_pkt, _) = self.loss_sim;
        if self.draw(f64::from(sim_pkt) / 100.0) {
            return;
        }
        let copies = self.model.no_ack_copies(self.arc);
        let now = self.clock.now();
        self.log.radio_packets += 1;
        for copy in 0..copies {
            self.log.radio_attempts += 1;
            if copy > 0 {
                self.spend_extra(self.timing.second_packet_us);
            }
            let frame = self.frame(payload, false);
            for i in 0..self.peers.len() {
                let Some(link) = self.link_of(i) else {
                    continue;
                };
                if self.draw(link.uplink_loss) {
                    continue;
                }
                if let Some(p) = self.peers.get_mut(i) {
                    let _ = p.air.receive(now, &frame);
                }
            }
        }
    }

    fn queue_in(&mut self, data: &[u8], awaited: bool) {
        if self.pending_in.len() >= MAX_PENDING_IN {
            self.pending_in.pop_front();
        }
        let late = awaited && self.draw_late();
        self.pending_in.push_back(InPacket::new(data, late));
    }

    fn draw_late(&mut self) -> bool {
        let (p, forced) = self.control.with(|s| {
            let forced = s.late_next > 0;
            if forced {
                s.late_next -= 1;
            }
            (s.late_reply_prob, forced)
        });
        forced || (p > 0.0 && self.fault_rng.gen::<f64>() < p)
    }

    /// The legacy reply: not acked is the single byte 00 on both PA (`IN1BUF[0] = ack`, ack = 0,
    /// `crazyradio-firmware:firmware/src/main.c` `legacyRun`) and CR2 (`no_ack_answer`,
    /// `crazyradio2-firmware:src/legacy_usb.c` `usb_thread`); acked is status + ack payload.
    fn queue_legacy_reply(&mut self, status: AckStatus, payload: &[u8]) {
        let mut out = [0u8; 40];
        let n = if status.acked {
            wire::emit_legacy_reply(status, payload, &mut out)
        } else {
            wire::emit_legacy_reply(AckStatus::default(), &[], &mut out)
        };
        if let Ok(n) = n {
            self.queue_in(out.get(..n).unwrap_or(&[]), true);
        }
    }

    fn queue_inline_reply(&mut self, status: AckStatus, rssi: u8, payload: &[u8]) {
        let mut out = [0u8; 40];
        let reply = Reply {
            status,
            rssi_magnitude_db: Some(rssi),
            payload,
        };
        if let Ok(n) = wire::emit_inline_reply(self.inline, &reply, &mut out) {
            self.queue_in(out.get(..n).unwrap_or(&[]), true);
        }
    }

    /// `esb_set_bitrate(code)` with a SET_DATA_RATE / inline-header code: the firmware's enum is
    /// 1M = 0, 2M = 1, and any other value changes nothing (`crazyradio2-firmware:src/esb.c`
    /// `esb_set_bitrate`, `src/esb.h` `esbBitrate_t`).
    fn esb_set_bitrate(&mut self, enum_value: u8) {
        match enum_value {
            0 => self.air_rate = RateCode::R1M,
            1 => self.air_rate = RateCode::R2M,
            _ => {}
        }
    }

    /// `esb_set_channel`: only 0-100 reaches the radio.
    fn esb_set_channel(&mut self, channel: u8) {
        if channel <= 100 {
            self.air_channel = channel;
        }
    }

    /// One inline command (CR2 ≥ 5.1, `crazyradio2-firmware:src/legacy_usb.c` `usb_thread`):
    /// the header's settings stick, its rate code goes to `esb_set_bitrate` unchanged (1M → 2M,
    /// 2M → unchanged), and a reply is always written, also for no-ack packets.
    fn inline_command(&mut self, data: &[u8]) {
        let (Some(&len), Some(&flags), Some(&channel), Some(addr)) = (
            data.first(),
            data.get(1),
            data.get(2),
            data.get(3..wire::INLINE_OUT_HEADER_LEN),
        ) else {
            return; // shorter than the header: garbage from the static buffer; not modelled
        };
        let code = flags & 0x03;
        self.channel = channel;
        self.esb_set_channel(channel);
        self.rate = RateCode::from_code(code);
        self.esb_set_bitrate(code);
        self.ack_enable = flags & 0x10 != 0;
        self.address.copy_from_slice(addr);
        // The payload length comes from the header's length byte, not the transfer.
        let Some(payload_len) = usize::from(len).checked_sub(wire::INLINE_OUT_HEADER_LEN) else {
            return; // a negative length: memcpy of a huge size on the real dongle; not modelled
        };
        let payload_len = payload_len.min(wire::MAX_INLINE_OUT_LEN);
        let mut payload = [0u8; wire::MAX_INLINE_OUT_LEN];
        let body = data.get(wire::INLINE_OUT_HEADER_LEN..).unwrap_or(&[]);
        let n = body.len().min(payload_len);
        if let (Some(d), Some(s)) = (payload.get_mut(..n), body.get(..n)) {
            d.copy_from_slice(s);
        }
        let payload = payload.get(..payload_len).unwrap_or(&[]);
        if code == 0 || channel > 100 {
            if self.model.invalid_inline_reply_is_legacy() {
                self.queue_in(&[0x00], true);
            } else {
                let status = AckStatus {
                    invalid_settings: true,
                    ..AckStatus::default()
                };
                self.queue_inline_reply(status, 0, &[]);
            }
            return;
        }
        if self.ack_enable {
            let (status, rssi, reply) = self.transact(payload);
            self.queue_inline_reply(status, rssi, reply.payload());
        } else {
            self.broadcast(payload);
            // ack, RSSI flag and retry count are filled in only when ack is enabled.
            self.queue_inline_reply(AckStatus::default(), self.last_rssi, &[]);
        }
    }

    /// One legacy command: PA `crazyradio-firmware@0.53:firmware/src/main.c` `main` and
    /// `crazyradio-firmware:firmware/src/main.c` `legacyRun`; CR2
    /// `crazyradio2-firmware:src/legacy_usb.c` `usb_thread` (legacy branch).
    fn legacy_command(&mut self, data: &[u8]) {
        if self.cont_carrier && !self.model.is_cr2() {
            return; // the PA does not look at OUT1 while the carrier is on (`!contCarrier`, main.c)
        }
        let data = data.get(..self.model.max_command_len()).unwrap_or(data);
        let cr2 = self.model.is_cr2();
        let mut packet = data;
        if !self.ack_enable && data.len() > wire::MAX_RADIO_PAYLOAD && self.model.splits_no_ack() {
            let (first, second) = wire::split_no_ack_out(data, true);
            // The CR2 sends the first half before it checks the settings (legacy_usb.c usb_thread).
            self.broadcast(first);
            self.spend_extra(self.timing.second_packet_us);
            packet = second.unwrap_or(&[]);
        } else {
            packet = packet.get(..wire::MAX_RADIO_PAYLOAD).unwrap_or(packet);
        }
        if cr2 && !self.settings_valid() {
            // A single 00 IN, even with ack disabled (§1.7).
            self.queue_in(&[0x00], self.ack_enable);
            return;
        }
        if self.ack_enable {
            let (status, _, reply) = self.transact(packet);
            self.queue_legacy_reply(status, reply.payload());
        } else {
            self.broadcast(packet);
        }
    }

    fn command(&mut self, data: &[u8]) {
        if self.inline != InlineMode::Off {
            self.inline_command(data);
        } else {
            self.legacy_command(data);
        }
    }

    /// The OUT endpoint: a transfer arrives as 64-byte USB packets plus a short one. The 5.4
    /// merges a full packet with what follows (`crazyradio2-firmware@5.4:src/legacy_usb.c`
    /// `crazyradio_out_cb`); older firmware takes each USB packet as one command
    /// (`crazyradio2-firmware@5.3:src/legacy_usb.c` `crazyradio_out_cb`, the PA's OUT1BC).
    fn out_packets(&mut self, data: &[u8]) {
        // An empty transfer is one zero-length packet.
        let zlp: Option<&[u8]> = data.is_empty().then_some(&[]);
        for chunk in data.chunks(MAX_TRANSFER_LEN).chain(zlp) {
            if !self.model.holds_full_packet() {
                self.command(chunk);
                continue;
            }
            if let Some(mut held) = self.held_out.take() {
                let room = self.model.max_command_len().saturating_sub(held.len());
                held.extend_from_slice(chunk.get(..room).unwrap_or(chunk));
                if chunk.len() < MAX_TRANSFER_LEN {
                    self.command(&held);
                } else {
                    self.held_out = Some(held);
                }
            } else if chunk.len() == wire::FULL_PACKET_OUT_LEN {
                self.log.held_outs += 1;
                self.held_out = Some(chunk.to_vec());
            } else {
                self.command(chunk);
            }
        }
    }

    fn stall(op: UsbOp) -> UsbError {
        UsbError::new(op, UsbErrorKind::Stall)
    }

    /// CR2 5.x: SET_RADIO_CHANNEL, SET_RADIO_ADDRESS, SET_DATA_RATE and ACK_ENABLE reset inline
    /// mode (`crazyradio2-firmware:src/legacy_usb.c` `handle_vendor_command`).
    fn inline_off(&mut self) {
        self.inline = InlineMode::Off;
    }

    fn vendor_out(&mut self, req: u8, value: u16, index: u16, data: &[u8]) -> Result<(), UsbError> {
        let op = UsbOp::ControlOut;
        let cr2 = self.model.is_cr2();
        let low = (value & 0xFF) as u8;
        match req {
            request::SET_RADIO_CHANNEL => {
                if cr2 {
                    self.channel = low; // stored; only ≤ 100 reaches the radio
                    self.esb_set_channel(low);
                } else if value <= 125 {
                    self.channel = low;
                    self.air_channel = low;
                }
                self.inline_off();
            }
            request::SET_RADIO_ADDRESS => {
                if !self.model.address_len_ok(data.len()) {
                    return Err(Self::stall(op));
                }
                let mut a = [0u8; 5];
                let off = 5 - data.len();
                if let Some(dst) = a.get_mut(off..) {
                    dst.copy_from_slice(data);
                }
                self.address = a;
                self.inline_off();
            }
            request::SET_DATA_RATE => {
                if value >= 3 && self.model.stalls_bad_rate() {
                    return Err(Self::stall(op));
                }
                if value <= 2 {
                    self.rate = RateCode::from_code(low);
                    match (cr2, low) {
                        // SET_DATA_RATE maps 1 → radioBitrate1M, 2 → radioBitrate2M, 0 → nothing.
                        (true, 1) => self.esb_set_bitrate(0),
                        (true, 2) => self.esb_set_bitrate(1),
                        (true, _) => {}
                        (false, _) => self.air_rate = self.rate,
                    }
                }
                self.inline_off();
            }
            request::SET_RADIO_POWER => self.power = low.min(3),
            request::SET_RADIO_ARD => {
                if !cr2 {
                    self.ard = low;
                }
            }
            request::SET_RADIO_ARC => self.arc = low & 0x0F,
            request::ACK_ENABLE => {
                self.ack_enable = value != 0;
                self.inline_off();
            }
            request::SET_CONT_CARRIER => self.cont_carrier = value != 0,
            request::SCAN_CHANNELS => self.fw_scan(low, (index & 0xFF) as u8, data),
            request::SET_MODE if self.model.accepts_set_mode() => {}
            request::SET_INLINE_MODE => {
                match (InlineMode::from_value(value), self.model.inline_max()) {
                    (Some(InlineMode::Off), Some(_)) => self.inline = InlineMode::Off,
                    (Some(InlineMode::On), Some(_)) => self.inline = InlineMode::On,
                    (Some(InlineMode::OnWithRssi), Some(InlineMode::OnWithRssi)) => {
                        self.inline = InlineMode::OnWithRssi
                    }
                    _ => return Err(Self::stall(op)),
                }
            }
            request::CR2_PACKET_LOSS_SIM if self.model.has_loss_simulation() => {
                let [p, a] = data else {
                    return Err(Self::stall(op));
                };
                self.loss_sim = (*p, *a);
            }
            request::CR2_PACKET_LOSS_SIM if self.model == DongleModel::PaMaster9955 => {}
            _ => return Err(Self::stall(op)),
        }
        if self.control_history.len() >= CONTROL_HISTORY_CAP {
            self.control_history.drain(..CONTROL_HISTORY_CAP / 2);
        }
        self.control_history
            .push((req, value, index, data.to_vec()));
        Ok(())
    }

    fn fw_scan(&mut self, first: u8, last: u8, probe: &[u8]) {
        self.scan_result.clear();
        let step = if !self.model.is_cr2() && self.rate == RateCode::R2M {
            2
        } else {
            1
        };
        let last = last.min(if self.model.is_cr2() { 100 } else { 125 });
        let mut ch = first;
        while ch <= last {
            self.channel = ch;
            self.air_channel = ch;
            if self.transact(probe).0.acked && self.scan_result.len() < 63 {
                self.scan_result.push(ch);
            }
            ch = match ch.checked_add(step) {
                Some(c) => c,
                None => break,
            };
        }
    }
}

impl UsbBackend for EmulatedCrazyradio {
    fn descriptor(&self) -> &DeviceDescriptor {
        &self.descriptor
    }

    fn control_out(
        &mut self,
        req: u8,
        value: u16,
        index: u16,
        data: &[u8],
        _t: Duration,
    ) -> Result<(), UsbError> {
        self.gate(UsbOp::ControlOut)?;
        self.log.control += 1;
        self.spend(self.timing.control_us);
        self.vendor_out(req, value, index, data)
    }

    fn control_in(
        &mut self,
        req: u8,
        _value: u16,
        _index: u16,
        buf: &mut [u8],
        _t: Duration,
    ) -> Result<usize, UsbError> {
        self.gate(UsbOp::ControlIn)?;
        self.log.control += 1;
        self.spend(self.timing.control_us);
        if req != request::SCAN_CHANNELS {
            return Err(Self::stall(UsbOp::ControlIn));
        }
        let n = self.scan_result.len().min(buf.len());
        if let (Some(d), Some(s)) = (buf.get_mut(..n), self.scan_result.get(..n)) {
            d.copy_from_slice(s);
        }
        Ok(n)
    }

    fn bulk_out(&mut self, data: &[u8], _t: Duration) -> Result<usize, UsbError> {
        self.gate(UsbOp::BulkOut)?;
        let t = self.clock.now();
        self.control.with(|s| {
            if let Some(log) = s.out_log.as_mut() {
                log.push((t, data.to_vec()));
            }
        });
        self.log.bulk_out += 1;
        self.spend(self.timing.bulk_out_us);
        self.last_out.clear();
        self.last_out.extend_from_slice(data);
        self.out_packets(data);
        Ok(data.len())
    }

    fn bulk_in(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, UsbError> {
        self.gate(UsbOp::BulkIn)?;
        let timeout_us = u64::try_from(timeout.as_micros()).unwrap_or(u64::MAX);
        let Some(front) = self.pending_in.front_mut() else {
            self.spend(timeout_us);
            return Err(UsbError::new(UsbOp::BulkIn, UsbErrorKind::Timeout));
        };
        if front.late {
            // The reply arrives just after this read gave up, and waits for the next one.
            front.late = false;
            self.log.late_replies += 1;
            self.spend(timeout_us);
            return Err(UsbError::new(UsbOp::BulkIn, UsbErrorKind::Timeout));
        }
        let Some(p) = self.pending_in.pop_front() else {
            return Err(UsbError::new(UsbOp::BulkIn, UsbErrorKind::Timeout));
        };
        self.log.bulk_in += 1;
        self.spend(self.timing.bulk_in_us);
        let data = p.data();
        if data.len() > buf.len() {
            return Err(UsbError::new(UsbOp::BulkIn, UsbErrorKind::Overflow));
        }
        if let Some(d) = buf.get_mut(..data.len()) {
            d.copy_from_slice(data);
        }
        Ok(data.len())
    }
}
