//! The emulated Crazyflie's nRF51 radio link layer (protocol notes §3.4-§3.5) in front of a
//! [`CrtpDevice`]: it listens on one channel/rate/address plus the broadcast address, runs the
//! safelink handshake and 1-bit sequence numbers both ways (duplicates dropped but acked, a
//! downlink packet resent until the host flips its bit), never delivers null packets, answers
//! with empty acks `F3 | down << 2`, never acks broadcasts, and applies the radio-control side
//! channel (`FF 03 1|2 <v>`: channel, data rate). It implements `radio::dongle::AirPeer`, so the
//! emulated Crazyradio can fly it. Allocation-free per packet.

use super::CrtpDevice;
use flocktime::Instant;
use radio::crtp::CrtpPacket;
use radio::dongle::{AirFrame, AirPeer, AirReply, RateCode, BROADCAST_ADDRESS};

/// Link-layer counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NrfCounters {
    /// Unicast packets acked.
    pub acks: u64,
    /// Uplink packets handed to the device (unicast and broadcast).
    pub delivered: u64,
    /// Uplink duplicates dropped by the sequence bit.
    pub duplicates: u64,
    /// Broadcast packets heard.
    pub broadcasts: u64,
    /// Downlink packets sent in an ack for the first time.
    pub downlink_sent: u64,
    /// Downlink packets resent (the host had not taken them).
    pub downlink_resent: u64,
    /// Safelink handshakes seen.
    pub handshakes: u64,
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
    /// The downlink packet offered in acks until the host flips its down bit.
    offered: Option<CrtpPacket>,
    /// A packet that was offered when a handshake reset the bits: it goes out first after it.
    carry: Option<CrtpPacket>,
    counters: NrfCounters,
    /// When true the radio hears nothing (out of range, switched off).
    pub silent: bool,
}

fn is_null(h: u8) -> bool {
    h & 0xF3 == 0xF3
}

impl<D: CrtpDevice> Nrf51<D> {
    /// An nRF51 listening on `channel`/`rate`/`address` (and the broadcast address).
    pub fn new(device: D, channel: u8, rate: RateCode, address: [u8; 5]) -> Self {
        Nrf51 {
            device,
            channel,
            rate,
            address,
            safelink: false,
            curr_up: false,
            curr_down: false,
            offered: None,
            carry: None,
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

    /// Counters.
    pub fn counters(&self) -> &NrfCounters {
        &self.counters
    }

    fn hears(&self, f: &AirFrame<'_>) -> bool {
        f.channel == self.channel
            && f.rate == self.rate
            && (f.address == self.address || f.address == BROADCAST_ADDRESS)
    }

    fn ack_with(&self, p: Option<CrtpPacket>) -> AirReply {
        let down = u8::from(self.curr_down) << 2;
        let Some(p) = p else {
            return AirReply::with_payload(&[0xF3 | down]);
        };
        let mut buf = [0u8; 32];
        let n = p.emit(&mut buf).unwrap_or(0);
        if let Some(h) = buf.first_mut() {
            *h = (*h & !0x0C) | down;
        }
        AirReply::with_payload(buf.get(..n).unwrap_or(&[0xF3]))
    }

    fn deliver(&mut self, now: Instant, payload: &[u8]) {
        self.counters.delivered += 1;
        self.device.uplink(now, payload);
    }

    fn radio_control(&mut self, payload: &[u8]) {
        match payload {
            [_, 0x03, 1, ch, ..] => self.channel = *ch,
            [_, 0x03, 2, r, ..] => {
                self.rate = match r {
                    0 => RateCode::R250K,
                    1 => RateCode::R1M,
                    _ => RateCode::R2M,
                }
            }
            _ => {}
        }
    }
}

impl<D: CrtpDevice> AirPeer for Nrf51<D> {
    fn receive(&mut self, now: Instant, f: &AirFrame<'_>) -> Option<AirReply> {
        if self.silent || !self.hears(f) {
            return None;
        }
        let Some(&h) = f.payload.first() else {
            return Some(AirReply::empty());
        };
        if f.address == BROADCAST_ADDRESS {
            self.counters.broadcasts += 1;
            if !is_null(h) {
                self.deliver(now, f.payload);
            }
            return None;
        }
        self.counters.acks += 1;
        if is_null(h) {
            if let [_, 0x05, on @ (0 | 1)] = f.payload {
                self.counters.handshakes += 1;
                self.safelink = *on == 1;
                self.curr_up = true;
                self.curr_down = true;
                if let Some(p) = self.offered.take() {
                    self.carry.get_or_insert(p);
                }
                return Some(AirReply::with_payload(f.payload));
            }
            self.radio_control(f.payload);
        }
        if !self.safelink {
            if !is_null(h) {
                self.deliver(now, f.payload);
            }
            // Without safelink every ack takes a new packet: a lost ack loses it.
            let next = self.carry.take().or_else(|| self.device.downlink());
            if next.is_some() {
                self.counters.downlink_sent += 1;
            }
            return Some(self.ack_with(next));
        }
        let up = h & 0x08 != 0;
        if up != self.curr_up {
            self.curr_up = up;
            if !is_null(h) {
                self.deliver(now, f.payload);
            }
        } else if !is_null(h) {
            self.counters.duplicates += 1;
        }
        let down = h & 0x04 != 0;
        if down != self.curr_down {
            self.curr_down = down;
            self.offered = self.carry.take().or_else(|| self.device.downlink());
            if self.offered.is_some() {
                self.counters.downlink_sent += 1;
            }
        } else if self.offered.is_some() {
            self.counters.downlink_resent += 1;
        }
        Some(self.ack_with(self.offered))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use radio::crtp::{CrtpHeader, CrtpPort};

    #[derive(Default)]
    struct Probe {
        up: Vec<Vec<u8>>,
        down: std::collections::VecDeque<CrtpPacket>,
    }
    impl CrtpDevice for Probe {
        fn uplink(&mut self, _now: Instant, frame: &[u8]) {
            self.up.push(frame.to_vec());
        }
        fn downlink(&mut self) -> Option<CrtpPacket> {
            self.down.pop_front()
        }
    }

    const ADDR: [u8; 5] = [0xE7, 0xE7, 0xE7, 0xE7, 0x01];

    fn frame(payload: &[u8]) -> AirFrame<'_> {
        AirFrame {
            channel: 80,
            rate: RateCode::R2M,
            address: ADDR,
            ack_requested: true,
            payload,
        }
    }

    #[test]
    fn handshake_sequence_duplicates_and_resends() {
        let mut n = Nrf51::new(Probe::default(), 80, RateCode::R2M, ADDR);
        let p = CrtpPacket::new(CrtpHeader::new(CrtpPort::Console, 0), b"hi").unwrap();
        n.device_mut().down.push_back(p);
        let t = Instant::ZERO;
        let r = n.receive(t, &frame(&[0xFF, 0x05, 0x01])).unwrap();
        assert_eq!(r.payload(), &[0xFF, 0x05, 0x01]);
        // Host up = 0, down = 0: new uplink, and the first downlink is offered with bit 2 = 0.
        let r = n.receive(t, &frame(&[0x30, 1])).unwrap();
        assert_eq!(r.payload(), &[0x00, b'h', b'i']);
        // The ack was lost: the host resends the same bytes: duplicate, same downlink again.
        let r = n.receive(t, &frame(&[0x30, 1])).unwrap();
        assert_eq!(r.payload(), &[0x00, b'h', b'i']);
        assert_eq!(n.device().up.len(), 1);
        assert_eq!(n.counters().duplicates, 1);
        // Host took it: up = 1, down = 1 → empty ack with bit 2 set.
        let r = n.receive(t, &frame(&[0xFF])).unwrap();
        assert_eq!(r.payload(), &[0xF7]);
        assert_eq!(n.device().up.len(), 1, "null packets are never delivered");
    }

    #[test]
    fn broadcasts_are_delivered_but_never_acked_and_other_addresses_ignored() {
        let mut n = Nrf51::new(Probe::default(), 80, RateCode::R2M, ADDR);
        let mut f = frame(&[0x6E, 1, 2, 3, 4, 5, 6, 7]);
        f.address = BROADCAST_ADDRESS;
        f.ack_requested = false;
        assert!(n.receive(Instant::ZERO, &f).is_none());
        f.address = [0xE7, 0xE7, 0xE7, 0xE7, 0x02];
        assert!(n.receive(Instant::ZERO, &f).is_none());
        assert_eq!(n.device().up.len(), 1);
    }

    #[test]
    fn radio_control_retunes() {
        let mut n = Nrf51::new(Probe::default(), 80, RateCode::R2M, ADDR);
        n.receive(Instant::ZERO, &frame(&[0xFF, 0x03, 0x01, 42]))
            .unwrap();
        assert_eq!(n.tuning().0, 42);
        assert!(n.receive(Instant::ZERO, &frame(&[0xFF])).is_none());
    }
}
