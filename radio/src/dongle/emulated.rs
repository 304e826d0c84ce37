//! An emulated Crazyradio behind the [`UsbBackend`] seam, behaving like the dongle firmware:
//! Crazyradio PA 0.53 and 99.55 (two-packet no-ack OUT), Crazyradio 2.0 5.x (legacy and inline
//! modes 1/2, no 250K, channels ≤ 100, ARD ignored, control requests that turn inline off, loss
//! simulation request). The air side reaches [`AirPeer`]s through seeded per-peer loss with ARC
//! retries. Every transfer advances a shared [`SimClock`] by the [`TimingModel`].

use super::emulated_air::{AirFrame, AirPeer, AirReply, LinkModel};
use super::usb::{request, DeviceDescriptor, UsbBackend, UsbError, UsbErrorKind, UsbOp};
use super::usb::{CRAZYRADIO_PID, CRAZYRADIO_VID};
use super::version::{FirmwareVersion, BCD_PA_MASTER, BCD_PA_RELEASE_053};
use super::wire::{self, AckStatus, InlineMode, InlineOutHeader, RateCode, Reply};
use flocktime::{Clock, Duration, SimClock};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

/// Which firmware the emulation behaves like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DongleModel {
    /// Crazyradio PA, release 0.53 (bcdDevice 0x0053).
    PaRelease053,
    /// Crazyradio PA, master build 99.55 (bcdDevice 0x9955): splits > 32-byte no-ack OUTs.
    PaMaster9955,
    /// Crazyradio 2.0 firmware 5.`minor` (bcdDevice 0x05mm): inline from 5.1, inline RSSI from 5.3.
    Crazyradio2 {
        /// Minor version (0-4).
        minor: u8,
    },
}

impl DongleModel {
    /// The latest Crazyradio 2.0 (5.4).
    pub const CR2_LATEST: DongleModel = DongleModel::Crazyradio2 { minor: 4 };

    /// bcdDevice of this model.
    pub const fn bcd(self) -> u16 {
        match self {
            DongleModel::PaRelease053 => BCD_PA_RELEASE_053,
            DongleModel::PaMaster9955 => BCD_PA_MASTER,
            DongleModel::Crazyradio2 { minor } => 0x0500 | minor as u16,
        }
    }

    const fn is_cr2(self) -> bool {
        matches!(self, DongleModel::Crazyradio2 { .. })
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
    /// The second radio packet of a two-packet no-ack OUT.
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

/// Transfer counters of the emulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TransferLog {
    /// Control transfers (accepted or stalled).
    pub control: u64,
    /// Bulk OUT transfers.
    pub bulk_out: u64,
    /// Bulk IN transfers that returned data.
    pub bulk_in: u64,
    /// Radio packets put on the air (first attempts; retries not counted).
    pub radio_packets: u64,
    /// Radio attempts including retries.
    pub radio_attempts: u64,
    /// Transactions reported acked.
    pub acked: u64,
    /// Simulated time spent in transfers, µs.
    pub busy_us: u64,
}

const MAX_PENDING_IN: usize = 8;

/// What a test or a simulated world changes on a dongle it no longer owns (the dongle belongs to
/// a radio thread): unplug, per-peer link models, and a log of every bulk OUT transfer.
#[derive(Debug, Default)]
struct AirState {
    unplugged: bool,
    links: Vec<Option<LinkModel>>,
    out_log: Option<Vec<(flocktime::Instant, Vec<u8>)>>,
}

/// A shareable handle on an emulated dongle's faults and OUT log ([`EmulatedCrazyradio::control`]).
#[derive(Debug, Clone, Default)]
pub struct EmulatedControl(std::sync::Arc<std::sync::Mutex<AirState>>);

impl EmulatedControl {
    fn with<R>(&self, f: impl FnOnce(&mut AirState) -> R) -> R {
        let mut g = self
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        f(&mut g)
    }

    /// Unplug (every later transfer fails with `Disconnected`) or plug back.
    pub fn set_plugged(&self, plugged: bool) {
        self.with(|s| s.unplugged = !plugged);
    }

    /// Change peer `peer`'s link model.
    pub fn set_link(&self, peer: usize, link: LinkModel) {
        self.with(|s| {
            if s.links.len() <= peer {
                s.links.resize(peer + 1, None);
            }
            if let Some(l) = s.links.get_mut(peer) {
                *l = Some(link);
            }
        });
    }

    /// Start keeping every bulk OUT transfer with its (simulated) time.
    pub fn record_out(&self) {
        self.with(|s| s.out_log = Some(Vec::new()));
    }

    /// The bulk OUT transfers recorded so far (taken).
    pub fn take_out_log(&self) -> Vec<(flocktime::Instant, Vec<u8>)> {
        self.with(|s| s.out_log.as_mut().map(std::mem::take).unwrap_or_default())
    }
}

struct Peer {
    air: Box<dyn AirPeer + Send>,
    link: LinkModel,
}

/// The emulated dongle. Build it, add peers, then hand it to `Crazyradio::open`.
pub struct EmulatedCrazyradio {
    model: DongleModel,
    version: FirmwareVersion,
    descriptor: DeviceDescriptor,
    clock: SimClock,
    timing: TimingModel,
    rng: ChaCha8Rng,
    channel: u8,
    rate: RateCode,
    address: [u8; 5],
    power: u8,
    arc: u8,
    ard: u8,
    ack_enable: bool,
    cont_carrier: bool,
    inline: InlineMode,
    loss_sim: (u8, u8),
    scan_result: Vec<u8>,
    pending_in: VecDeque<Vec<u8>>,
    plugged: bool,
    fail_next: Option<(UsbOp, UsbErrorKind)>,
    peers: Vec<Peer>,
    control: EmulatedControl,
    log: TransferLog,
    last_us: u64,
    last_out: Vec<u8>,
    /// Every accepted control transfer (request, value, index, data), for tests.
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
        EmulatedCrazyradio {
            model,
            version: FirmwareVersion::from_bcd(bcd),
            descriptor: DeviceDescriptor {
                vendor_id: CRAZYRADIO_VID,
                product_id: CRAZYRADIO_PID,
                bcd_device: bcd,
                serial: Some(format!("EMU{seed:08X}")),
            },
            clock,
            timing: TimingModel::for_model(model),
            rng: ChaCha8Rng::seed_from_u64(seed),
            channel: if model.is_cr2() { 42 } else { 2 },
            rate: RateCode::R2M,
            address: [0xE7; 5],
            power: 3,
            arc: 3,
            ard: 0x80 | 32,
            ack_enable: true,
            cont_carrier: false,
            inline: InlineMode::Off,
            loss_sim: (0, 0),
            scan_result: Vec::new(),
            pending_in: VecDeque::new(),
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
        self.pending_in.push_back(data.to_vec());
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

    /// Current radio settings: (channel, rate, address, ack enabled, inline mode).
    pub fn radio_state(&self) -> (u8, RateCode, [u8; 5], bool, InlineMode) {
        (
            self.channel,
            self.rate,
            self.address,
            self.ack_enable,
            self.inline,
        )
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

    /// Whether current settings are valid for transmission (CR2: channel ≤ 100, no 250K).
    fn settings_valid(&self, channel: u8, rate: RateCode) -> bool {
        let rate_ok = match rate {
            RateCode::R1M | RateCode::R2M => true,
            RateCode::R250K => !self.model.is_cr2(),
            RateCode::Unknown(_) => false,
        };
        rate_ok && channel <= self.version.max_channel()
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

    /// One acked transaction with ARC retries: returns (status, rssi magnitude, ack payload).
    fn transact(&mut self, frame: &AirFrame<'_>) -> (AckStatus, u8, AirReply) {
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
                continue;
            }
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
                    .and_then(|p| p.air.receive(now, frame));
                if let (Some(r), None) = (reply, got) {
                    got = Some((r, link));
                }
            }
            let Some((reply, link)) = got else { continue };
            if self.draw(link.ack_loss) || sim_ack_lost {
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
            self.spend_extra(extra_us);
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
        (AckStatus::default(), 0, AirReply::empty())
    }

    fn spend_extra(&mut self, us: u64) {
        self.log.busy_us += us;
        self.last_us += us;
        self.clock.advance(Duration::from_micros(us));
    }

    fn broadcast(&mut self, frame: &AirFrame<'_>) {
        self.log.radio_packets += 1;
        self.log.radio_attempts += 1;
        let now = self.clock.now();
        for i in 0..self.peers.len() {
            let Some(link) = self.link_of(i) else {
                continue;
            };
            if self.draw(link.uplink_loss) {
                continue;
            }
            if let Some(p) = self.peers.get_mut(i) {
                let _ = p.air.receive(now, frame);
            }
        }
    }

    fn queue_in(&mut self, data: Vec<u8>) {
        if self.pending_in.len() >= MAX_PENDING_IN {
            self.pending_in.pop_front();
        }
        self.pending_in.push_back(data);
    }

    fn queue_reply(&mut self, mode: InlineMode, status: AckStatus, rssi: u8, payload: &[u8]) {
        let mut out = [0u8; 40];
        let reply = Reply {
            status,
            rssi_magnitude_db: Some(rssi),
            payload,
        };
        let n = if mode == InlineMode::Off {
            wire::emit_legacy_reply(status, payload, &mut out)
        } else {
            wire::emit_inline_reply(mode, &reply, &mut out)
        };
        if let Ok(n) = n {
            self.queue_in(out.get(..n).unwrap_or(&[]).to_vec());
        }
    }

    fn inline_out(&mut self, data: &[u8]) {
        let Ok((h, payload)) = InlineOutHeader::parse(data) else {
            return; // malformed: the firmware drops it, the host times out
        };
        // Inline settings stick as if set by control requests.
        self.channel = h.channel;
        self.rate = h.rate;
        self.address = h.address;
        self.ack_enable = h.ack_enable;
        let mode = self.inline;
        if !self.settings_valid(h.channel, h.rate) || payload.is_empty() {
            let status = AckStatus {
                invalid_settings: true,
                ..AckStatus::default()
            };
            self.queue_reply(mode, status, 0, &[]);
            return;
        }
        let frame = AirFrame {
            channel: h.channel,
            rate: h.rate,
            address: h.address,
            ack_requested: h.ack_enable,
            payload,
        };
        if h.ack_enable {
            let (status, rssi, reply) = self.transact(&frame);
            self.queue_reply(mode, status, rssi, reply.payload());
        } else {
            self.broadcast(&frame);
            self.queue_reply(mode, AckStatus::default(), 0, &[]);
        }
    }

    fn legacy_out(&mut self, data: &[u8]) {
        if self.cont_carrier {
            return;
        }
        let (channel, rate, address) = (self.channel, self.rate, self.address);
        if !self.settings_valid(channel, rate) {
            // CR2: a single 00 reply, even with ack disabled (§1.7). PA never gets here.
            self.queue_in(vec![0x00]);
            return;
        }
        if self.ack_enable {
            if data.is_empty() || data.len() > wire::MAX_RADIO_PAYLOAD {
                return;
            }
            let frame = AirFrame {
                channel,
                rate,
                address,
                ack_requested: true,
                payload: data,
            };
            let (status, _, reply) = self.transact(&frame);
            self.queue_reply(InlineMode::Off, status, 0, reply.payload());
            return;
        }
        let (first, second) = wire::split_no_ack_out(data, self.version.splits_no_ack_pairs());
        let first = first.get(..wire::MAX_RADIO_PAYLOAD).unwrap_or(first);
        for (i, p) in [Some(first), second].into_iter().flatten().enumerate() {
            if i > 0 {
                self.spend_extra(self.timing.second_packet_us);
            }
            let frame = AirFrame {
                channel,
                rate,
                address,
                ack_requested: false,
                payload: p,
            };
            self.broadcast(&frame);
        }
    }

    fn stall(op: UsbOp) -> UsbError {
        UsbError::new(op, UsbErrorKind::Stall)
    }

    fn inline_off(&mut self) {
        if self.model.is_cr2() {
            self.inline = InlineMode::Off;
        }
    }

    fn vendor_out(&mut self, req: u8, value: u16, index: u16, data: &[u8]) -> Result<(), UsbError> {
        let op = UsbOp::ControlOut;
        let cr2 = self.model.is_cr2();
        let low = (value & 0xFF) as u8;
        match req {
            request::SET_RADIO_CHANNEL => {
                if cr2 || value <= 125 {
                    self.channel = low; // CR2 stores any value; only ≤ 100 is usable
                }
                self.inline_off();
            }
            request::SET_RADIO_ADDRESS => {
                let ok = if cr2 {
                    data.len() == 5
                } else {
                    (3..=5).contains(&data.len())
                };
                if !ok {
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
                if cr2 || value <= 2 {
                    self.rate = RateCode::from_code(low);
                }
                self.inline_off();
            }
            request::SET_RADIO_POWER => self.power = low & 0x03,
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
            request::SET_MODE if self.model == DongleModel::PaMaster9955 || cr2 => {}
            request::SET_INLINE_MODE if self.version.has_inline() => {
                match InlineMode::from_value(value) {
                    Some(InlineMode::OnWithRssi) if !self.version.has_inline_rssi() => {
                        return Err(Self::stall(op))
                    }
                    Some(m) => self.inline = m,
                    None => return Err(Self::stall(op)),
                }
            }
            request::CR2_PACKET_LOSS_SIM if self.version.has_loss_simulation() => {
                let [p, a] = data else {
                    return Err(Self::stall(op));
                };
                self.loss_sim = (*p, *a);
            }
            request::CR2_PACKET_LOSS_SIM if self.model == DongleModel::PaMaster9955 => {}
            _ => return Err(Self::stall(op)),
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
        let last = last.min(self.version.max_channel());
        let mut ch = first;
        while ch <= last {
            self.channel = ch;
            let frame = AirFrame {
                channel: ch,
                rate: self.rate,
                address: self.address,
                ack_requested: true,
                payload: probe,
            };
            if self.transact(&frame).0.acked && self.scan_result.len() < 63 {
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
        if self.inline != InlineMode::Off {
            self.inline_out(data);
        } else {
            self.legacy_out(data);
        }
        Ok(data.len())
    }

    fn bulk_in(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, UsbError> {
        self.gate(UsbOp::BulkIn)?;
        let Some(p) = self.pending_in.pop_front() else {
            let us = u64::try_from(timeout.as_micros()).unwrap_or(u64::MAX);
            self.spend(us);
            return Err(UsbError::new(UsbOp::BulkIn, UsbErrorKind::Timeout));
        };
        self.log.bulk_in += 1;
        self.spend(self.timing.bulk_in_us);
        if p.len() > buf.len() {
            return Err(UsbError::new(UsbOp::BulkIn, UsbErrorKind::Overflow));
        }
        if let Some(d) = buf.get_mut(..p.len()) {
            d.copy_from_slice(&p);
        }
        Ok(p.len())
    }
}
