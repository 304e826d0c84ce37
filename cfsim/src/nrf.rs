//! The emulated Crazyflie's nRF51 radio link layer (protocol notes §3.4-§3.5) in front of a
//! [`CrtpDevice`] (the STM32): the one safelink emulation of the workspace. It follows the
//! firmware's ESB receive interrupt and main loop (`bitcraze/crazyflie2-nrf-firmware:src/esb.c`
//! `esbInterruptHandler`/`setupTx`, `src/main.c`) and the STM32's side of the syslink pacing
//! (`bitcraze/crazyflie-firmware:src/hal/src/radiolink.c` `radiolinkSyslinkDispatch`), quirks
//! included:
//!
//! * it listens on one channel/rate/address plus the broadcast address; broadcasts are never
//!   acked and go to the device as broadcasts;
//! * safelink handshake `FF 05 xx` (exactly 3 bytes, any non-zero `xx` turns it on), answered by
//!   echoing it; both counters reset to 1;
//! * 1-bit sequence numbers both ways: an uplink whose bit 3 equals the CF's is a duplicate
//!   (acked, not delivered); a downlink packet is resent until the host flips bit 2;
//! * downlink pacing: the STM32 hands one queued packet to the nRF51 per unicast packet it
//!   receives (null packets included), into a 7-packet TX queue; a reply is therefore sent two
//!   transactions after its request at the earliest, and a packet handed over to a full queue is
//!   lost;
//! * a fresh ack after the handshake echo (any "service" packet) advances the TX queue as if the
//!   echo were a data packet: the packet at its head is dropped unsent, and of two handshakes in a
//!   row the second is not echoed; the packet offered when a handshake arrives is dropped too;
//! * null packets are never delivered to the device; empty acks are `F3 | down << 2`;
//!   P2P packets (`Fx 8p …`) get a zero-length ack and leave the sequence bits alone;
//!   bootloader packets (`Fx FE …`) get a fresh ack without touching the bits (their commands are
//!   not emulated); radio control `Fx 03 1|2 <v>` retunes channel or data rate, but only when the
//!   packet counts as new;
//! * without safelink every packet is new and every ack takes the next packet (a lost ack loses
//!   it), and the downlink header is sent as the device wrote it.
//!
//! It implements `radio::dongle::AirPeer`, so the emulated Crazyradio can fly it. Allocation-free
//! per packet. [`RecordingDevice`] is a bounded recording device for link tests, benches and the
//! daemon's `--emulated` mode (`Nrf51::recording`).

use super::CrtpDevice;
use flocktime::Instant;
use radio::crtp::{CrtpError, CrtpPacket};
use radio::dongle::wire::MAX_RADIO_PAYLOAD;
use radio::dongle::{AirFrame, AirPeer, AirReply, RateCode, BROADCAST_ADDRESS};
use std::collections::VecDeque;

/// Usable slots of the nRF51 TX queue: `TXQ_LEN` 8, one kept free (`esbCanTxPacket`).
pub const TX_QUEUE_LEN: usize = 7;

const UP_BIT: u8 = 0x08;
const DOWN_BIT: u8 = 0x04;

/// Link-layer counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NrfCounters {
    /// Unicast packets acked.
    pub acks: u64,
    /// Uplink packets handed to the device (unicast and broadcast; never null packets).
    pub delivered: u64,
    /// Uplink duplicates dropped by the sequence bit.
    pub duplicates: u64,
    /// Broadcast packets heard.
    pub broadcasts: u64,
    /// Downlink packets sent in an ack for the first time.
    pub downlink_sent: u64,
    /// Downlink packets resent (the host had not taken them).
    pub downlink_resent: u64,
    /// Downlink packets lost inside the nRF51 without being sent: handed over to a full TX queue,
    /// or dropped by the queue advance that follows a handshake echo.
    pub downlink_dropped: u64,
    /// Safelink handshakes seen.
    pub handshakes: u64,
    /// Radio-control commands (`Fx 03 …`) carried out.
    pub radio_commands: u64,
    /// P2P packets (`Fx 8p …`) heard; they go to the STM32's P2P path, never as CRTP.
    pub p2p: u64,
    /// Bootloader/power commands (`Fx FE …`) heard; acked, otherwise not emulated.
    pub bootloader: u64,
}

/// What the last ack carried (`esb.c` `lastSentPacket`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LastSent {
    /// Nothing yet (a null pointer in the firmware).
    Nothing,
    /// The empty ack.
    Ack,
    /// The service packet (the handshake echo).
    Service,
    /// The packet at the head of the TX queue.
    Tx,
}

/// A radio payload of up to 32 bytes, inline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Buf {
    buf: [u8; MAX_RADIO_PAYLOAD],
    len: u8,
}

impl Buf {
    const EMPTY: Buf = Buf {
        buf: [0; MAX_RADIO_PAYLOAD],
        len: 0,
    };

    /// `bytes`, truncated to 32.
    fn new(bytes: &[u8]) -> Self {
        let mut b = Buf::EMPTY;
        let n = bytes.len().min(MAX_RADIO_PAYLOAD);
        if let (Some(d), Some(s)) = (b.buf.get_mut(..n), bytes.get(..n)) {
            d.copy_from_slice(s);
        }
        b.len = n as u8;
        b
    }

    fn from_packet(p: &CrtpPacket) -> Self {
        let mut b = Buf::EMPTY;
        b.len = p.emit(&mut b.buf).unwrap_or(0) as u8;
        b
    }

    fn bytes(&self) -> &[u8] {
        self.buf.get(..usize::from(self.len)).unwrap_or(&[])
    }

    fn reply(&self) -> AirReply {
        AirReply::with_payload(self.bytes())
    }
}

/// The nRF51 in front of one device.
#[derive(Debug, Clone)]
pub struct Nrf51<D> {
    device: D,
    channel: u8,
    rate: RateCode,
    address: [u8; 5],
    safelink: bool,
    curr_up: bool,
    curr_down: bool,
    last_sent: LastSent,
    /// `ackPacket`: the empty ack as last built (a P2P ack empties it).
    ack: Buf,
    /// `servicePacket`: the handshake echo until the next fresh ack.
    service: Option<Buf>,
    /// Downlink packets the STM32 has handed over; the head is the one offered in acks.
    txq: VecDeque<Buf>,
    counters: NrfCounters,
    /// When true the radio hears nothing (out of range, switched off).
    pub silent: bool,
}

fn is_null(h: u8) -> bool {
    h & 0xF3 == 0xF3
}

impl Nrf51<RecordingDevice> {
    /// An nRF51 in front of a [`RecordingDevice`] with the default (bounded) history.
    pub fn recording(channel: u8, rate: RateCode, address: [u8; 5]) -> Self {
        Nrf51::new(RecordingDevice::default(), channel, rate, address)
    }
}

impl<D: CrtpDevice> Nrf51<D> {
    /// An nRF51 listening on `channel`/`rate`/`address` (and the broadcast address), as after
    /// boot: safelink off, both counters 1 (`esb.c`: `curr_down = 1`, `curr_up = 1`).
    pub fn new(device: D, channel: u8, rate: RateCode, address: [u8; 5]) -> Self {
        Nrf51 {
            device,
            channel,
            rate,
            address,
            safelink: false,
            curr_up: true,
            curr_down: true,
            last_sent: LastSent::Nothing,
            ack: Buf::EMPTY,
            service: None,
            txq: VecDeque::with_capacity(TX_QUEUE_LEN),
            counters: NrfCounters::default(),
            silent: false,
        }
    }

    /// The device behind it.
    pub fn device(&self) -> &D {
        &self.device
    }

    /// The device behind it, mutably (to step the physics).
    pub fn device_mut(&mut self) -> &mut D {
        &mut self.device
    }

    /// Whether safelink is on.
    pub fn safelink(&self) -> bool {
        self.safelink
    }

    /// Where it listens: (channel, rate, address).
    pub fn tuning(&self) -> (u8, RateCode, [u8; 5]) {
        (self.channel, self.rate, self.address)
    }

    /// Downlink packets in the nRF51's TX queue (handed over by the device, not yet taken).
    pub fn tx_queue_len(&self) -> usize {
        self.txq.len()
    }

    /// Counters.
    pub fn counters(&self) -> &NrfCounters {
        &self.counters
    }

    fn hears(&self, f: &AirFrame<'_>) -> bool {
        f.channel == self.channel
            && f.rate == self.rate
            && (f.address == self.address || f.address == BROADCAST_ADDRESS)
    }

    /// `setupTx(false, false)`: a fresh ack. Unless the last ack was the empty one, the TX queue
    /// advances, even when the last ack was the service packet and its head was never sent.
    fn fresh_ack(&mut self) -> AirReply {
        if self.last_sent != LastSent::Ack
            && self.txq.pop_front().is_some()
            && self.last_sent != LastSent::Tx
        {
            self.counters.downlink_dropped += 1;
        }
        if self.last_sent == LastSent::Service {
            self.service = None;
        }
        if let Some(s) = self.service {
            self.last_sent = LastSent::Service;
            return s.reply();
        }
        let down = u8::from(self.curr_down) << 2;
        if let Some(p) = self.txq.front_mut() {
            if self.safelink {
                if let Some(h) = p.buf.first_mut() {
                    *h = (*h & 0xF3) | down;
                }
            }
            let r = p.reply();
            self.last_sent = LastSent::Tx;
            self.counters.downlink_sent += 1;
            return r;
        }
        self.ack = Buf::new(&[0xF3 | down]);
        self.last_sent = LastSent::Ack;
        self.ack.reply()
    }

    /// `setupTx(true, false)`: the last ack again.
    fn resend(&mut self) -> AirReply {
        match (self.last_sent, self.txq.front(), self.service) {
            (LastSent::Tx, Some(p), _) => {
                self.counters.downlink_resent += 1;
                p.reply()
            }
            (LastSent::Service, _, Some(s)) => s.reply(),
            _ => self.ack.reply(),
        }
    }

    /// `main.c` for one packet taken from the receive queue, then the STM32's radiolink.
    fn main_loop(&mut self, now: Instant, p: &[u8], broadcast: bool) {
        match p {
            [h, 0x03, cmd, v, ..] if is_null(*h) => {
                self.radio_command(*cmd, *v);
                return;
            }
            [h, 0xFE, _, ..] if is_null(*h) => {
                self.counters.bootloader += 1;
                return;
            }
            [h, b, ..] if is_null(*h) && b & 0xF0 == 0x80 => {
                self.counters.p2p += 1;
                return;
            }
            _ => {}
        }
        let null = !matches!(p.first(), Some(&h) if !is_null(h));
        if broadcast {
            // SYSLINK_RADIO_RAW_BROADCAST: best effort, nothing handed back.
            if !null {
                self.counters.delivered += 1;
                self.device.uplink_broadcast(now, p);
            }
            return;
        }
        // SYSLINK_RADIO_RAW: "If a radio packet is received, one can be sent" (radiolink.c),
        // before the device has processed this packet; the nRF51 queues it if there is room.
        if let Some(d) = self.device.downlink() {
            if self.txq.len() < TX_QUEUE_LEN {
                self.txq.push_back(Buf::from_packet(&d));
            } else {
                self.counters.downlink_dropped += 1;
            }
        }
        if !null {
            self.counters.delivered += 1;
            self.device.uplink(now, p);
        }
    }

    /// `handleRadioCmd` (`main.c`).
    fn radio_command(&mut self, cmd: u8, value: u8) {
        self.counters.radio_commands += 1;
        match cmd {
            // esbSetChannel tests the *current* channel (`if (channel < 126)`), not the new one.
            1 if self.channel < 126 => self.channel = value,
            // esbInit switches on 0-2 only; another code leaves the radio at its old rate.
            2 => {
                if let r @ (RateCode::R250K | RateCode::R1M | RateCode::R2M) =
                    RateCode::from_code(value)
                {
                    self.rate = r;
                }
            }
            // 3 = TX power: no effect on the emulated air.
            _ => {}
        }
    }
}

impl<D: CrtpDevice> AirPeer for Nrf51<D> {
    fn receive(&mut self, now: Instant, f: &AirFrame<'_>) -> Option<AirReply> {
        if self.silent || !self.hears(f) {
            return None;
        }
        if f.address == BROADCAST_ADDRESS {
            // Local address 1: queued for the main loop, "broadcast => no ack".
            self.counters.broadcasts += 1;
            self.main_loop(now, f.payload, true);
            return None;
        }
        let p = f.payload;
        let Some(&h) = p.first() else {
            // The firmware would test a stale byte here; answer without payload, change nothing.
            return Some(AirReply::empty());
        };
        self.counters.acks += 1;
        let null = is_null(h);
        match p {
            [_, b, ..] if null && b & 0xF0 == 0x80 => {
                // P2P: acked at once with a zero-length ack (setupTx(false, true) empties
                // ackPacket), sequence bits untouched.
                self.ack = Buf::EMPTY;
                self.main_loop(now, p, false);
                return Some(AirReply::empty());
            }
            [_, 0xFE, ..] if null => {
                // Bootloader: a fresh ack right away, sequence bits untouched.
                let r = self.fresh_ack();
                self.main_loop(now, p, false);
                return Some(r);
            }
            [_, 0x05, on] if null => {
                self.counters.handshakes += 1;
                self.safelink = *on != 0;
                self.service = Some(Buf::new(p));
                let r = self.fresh_ack();
                self.curr_up = true;
                self.curr_down = true;
                return Some(r);
            }
            _ => {}
        }
        let fresh = !self.safelink || (h & UP_BIT != 0) != self.curr_up;
        if fresh {
            self.curr_up = !self.curr_up;
        } else if !null {
            self.counters.duplicates += 1;
        }
        let reply = if !self.safelink || (h & DOWN_BIT != 0) != self.curr_down {
            self.curr_down = !self.curr_down;
            self.fresh_ack()
        } else {
            self.resend()
        };
        // The ack is chosen in the interrupt; the main loop handles the packet afterwards.
        if fresh {
            self.main_loop(now, p, false);
        }
        Some(reply)
    }
}

/// Packets kept per list by a default [`RecordingDevice`].
pub const DEFAULT_HISTORY: usize = 64;
/// Downlink packets a default [`RecordingDevice`] holds.
pub const DEFAULT_DOWNLINK_CAPACITY: usize = 64;

/// One uplink packet as a [`RecordingDevice`] received it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeardFrame {
    at: Instant,
    frame: Buf,
}

impl HeardFrame {
    /// When it arrived.
    pub fn at(&self) -> Instant {
        self.at
    }

    /// The frame: header (with the host's link bits) and data.
    pub fn bytes(&self) -> &[u8] {
        self.frame.bytes()
    }
}

/// Totals of a [`RecordingDevice`] (its lists keep only the newest packets).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RecordingCounts {
    /// Unicast packets received.
    pub delivered: u64,
    /// Broadcast packets received.
    pub broadcasts: u64,
    /// Downlink packets taken by the nRF51.
    pub downlink_taken: u64,
}

/// Why [`RecordingDevice::push_downlink`] refused a packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DownlinkRefused {
    /// Not a CRTP frame (empty, or more than 30 data bytes).
    #[error("not a CRTP frame: {0}")]
    Malformed(CrtpError),
    /// The queue is full.
    #[error("downlink queue full ({capacity} packets)")]
    Full {
        /// Its capacity.
        capacity: usize,
    },
}

/// A [`CrtpDevice`] that records what it receives and sends what it is given: the STM32 of a
/// Crazyflie that does nothing else. Both lists and the downlink queue are bounded, so it can run
/// for ever (the oldest packets are forgotten; [`RecordingCounts`] keep the totals).
#[derive(Debug, Clone)]
pub struct RecordingDevice {
    history: usize,
    delivered: VecDeque<HeardFrame>,
    broadcasts: VecDeque<HeardFrame>,
    downlink_capacity: usize,
    downlink: VecDeque<CrtpPacket>,
    counts: RecordingCounts,
}

impl Default for RecordingDevice {
    fn default() -> Self {
        RecordingDevice::new(DEFAULT_HISTORY, DEFAULT_DOWNLINK_CAPACITY)
    }
}

impl RecordingDevice {
    /// Keeping the newest `history` packets per list and up to `downlink_capacity` queued
    /// downlink packets.
    pub fn new(history: usize, downlink_capacity: usize) -> Self {
        RecordingDevice {
            history,
            delivered: VecDeque::new(),
            broadcasts: VecDeque::new(),
            downlink_capacity,
            downlink: VecDeque::new(),
            counts: RecordingCounts::default(),
        }
    }

    /// The newest unicast packets received, oldest first (null packets never arrive).
    pub fn delivered(&self) -> &VecDeque<HeardFrame> {
        &self.delivered
    }

    /// The newest broadcast packets received, oldest first.
    pub fn broadcasts(&self) -> &VecDeque<HeardFrame> {
        &self.broadcasts
    }

    /// Totals.
    pub fn counts(&self) -> RecordingCounts {
        self.counts
    }

    /// Queue a downlink frame (header plus data; the nRF51 rewrites bit 2 under safelink).
    pub fn push_downlink(&mut self, frame: &[u8]) -> Result<(), DownlinkRefused> {
        let p = CrtpPacket::parse(frame).map_err(DownlinkRefused::Malformed)?;
        if self.downlink.len() >= self.downlink_capacity {
            return Err(DownlinkRefused::Full {
                capacity: self.downlink_capacity,
            });
        }
        self.downlink.push_back(p);
        Ok(())
    }

    /// Downlink packets not yet handed to the nRF51.
    pub fn downlink_pending(&self) -> usize {
        self.downlink.len()
    }

    fn record(list: &mut VecDeque<HeardFrame>, history: usize, now: Instant, frame: &[u8]) {
        if history == 0 {
            return;
        }
        while list.len() >= history {
            list.pop_front();
        }
        list.push_back(HeardFrame {
            at: now,
            frame: Buf::new(frame),
        });
    }
}

impl CrtpDevice for RecordingDevice {
    fn uplink(&mut self, now: Instant, frame: &[u8]) {
        self.counts.delivered += 1;
        Self::record(&mut self.delivered, self.history, now, frame);
    }

    fn uplink_broadcast(&mut self, now: Instant, frame: &[u8]) {
        self.counts.broadcasts += 1;
        Self::record(&mut self.broadcasts, self.history, now, frame);
    }

    fn downlink(&mut self) -> Option<CrtpPacket> {
        let p = self.downlink.pop_front()?;
        self.counts.downlink_taken += 1;
        Some(p)
    }
}

#[cfg(test)]
mod tests;
