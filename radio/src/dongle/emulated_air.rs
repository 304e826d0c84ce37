//! The air side of the emulated Crazyradio: the [`AirPeer`] trait emulated Crazyflies implement,
//! the per-peer [`LinkModel`] (seeded loss, RSSI) and a [`ScriptedPeer`] for driver tests. The
//! emulated Crazyflie radio (the nRF51 link layer: safelink, sequence bits, null packets,
//! broadcasts) is `cfsim::nrf::Nrf51` in the `flockd-cfsim` crate, which depends on this one.

use super::driver::BROADCAST_ADDRESS;
use super::wire::{RateCode, MAX_RADIO_PAYLOAD};
use flocktime::Instant;
use std::collections::VecDeque;

/// One radio packet on the air, as a peer hears it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AirFrame<'a> {
    /// Channel.
    pub channel: u8,
    /// Data rate.
    pub rate: RateCode,
    /// Destination address, most significant byte first.
    pub address: [u8; 5],
    /// Whether the sender waits for an ack (false for broadcasts).
    pub ack_requested: bool,
    /// The radio payload (CRTP header plus data).
    pub payload: &'a [u8],
}

/// The ack a peer sends back, with its payload (0-32 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AirReply {
    buf: [u8; MAX_RADIO_PAYLOAD],
    len: u8,
}

impl AirReply {
    /// An ack with `payload` (truncated to 32 bytes).
    pub fn with_payload(payload: &[u8]) -> Self {
        let mut r = AirReply::default();
        let n = payload.len().min(MAX_RADIO_PAYLOAD);
        if let (Some(d), Some(s)) = (r.buf.get_mut(..n), payload.get(..n)) {
            d.copy_from_slice(s);
        }
        r.len = n as u8;
        r
    }

    /// An ack without payload.
    pub fn empty() -> Self {
        AirReply::default()
    }

    /// The ack payload.
    pub fn payload(&self) -> &[u8] {
        self.buf.get(..usize::from(self.len)).unwrap_or(&[])
    }
}

/// Something on the air that can hear the dongle: an emulated Crazyflie's radio.
pub trait AirPeer {
    /// Called for every packet that reaches this peer (after uplink loss). Return `Some(ack)` if
    /// the peer is addressed and acks it, `None` if it is not listening on this channel/rate/address.
    /// For frames with `ack_requested == false` the reply is ignored (broadcasts are never acked).
    fn receive(&mut self, now: Instant, frame: &AirFrame<'_>) -> Option<AirReply>;
}

/// How the air between the dongle and one peer behaves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkModel {
    /// Probability (0-1) that one transmission attempt does not reach the peer.
    pub uplink_loss: f64,
    /// Probability (0-1) that the peer's ack does not reach the dongle.
    pub ack_loss: f64,
    /// Mean RSSI of the peer's acks at the dongle, in dBm (e.g. -50).
    pub rssi_dbm: i16,
    /// Uniform RSSI jitter, ± dB.
    pub rssi_jitter_db: i16,
}

impl LinkModel {
    /// A perfect link at -45 dBm.
    pub const PERFECT: LinkModel = LinkModel {
        uplink_loss: 0.0,
        ack_loss: 0.0,
        rssi_dbm: -45,
        rssi_jitter_db: 0,
    };

    /// A link with the given loss probabilities.
    pub const fn lossy(uplink_loss: f64, ack_loss: f64) -> Self {
        LinkModel {
            uplink_loss,
            ack_loss,
            rssi_dbm: -60,
            rssi_jitter_db: 5,
        }
    }
}

impl Default for LinkModel {
    fn default() -> Self {
        LinkModel::PERFECT
    }
}

/// Where a peer listens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Tuning {
    channel: u8,
    rate: RateCode,
    address: [u8; 5],
}

impl Tuning {
    fn hears(&self, f: &AirFrame<'_>) -> bool {
        f.channel == self.channel
            && f.rate == self.rate
            && (f.address == self.address || f.address == BROADCAST_ADDRESS)
    }
}

/// A peer that records what it hears and answers with scripted ack payloads (then empty acks).
#[derive(Debug, Clone)]
pub struct ScriptedPeer {
    tuning: Tuning,
    replies: VecDeque<AirReply>,
    /// Every unicast payload heard, in order (duplicates included).
    pub heard: Vec<Vec<u8>>,
    /// Every broadcast payload heard, in order.
    pub heard_broadcast: Vec<Vec<u8>>,
    /// When true the peer hears nothing (powered off).
    pub silent: bool,
}

impl ScriptedPeer {
    /// A peer on `channel`/`rate`/`address` (it also hears the broadcast address).
    pub fn new(channel: u8, rate: RateCode, address: [u8; 5]) -> Self {
        ScriptedPeer {
            tuning: Tuning {
                channel,
                rate,
                address,
            },
            replies: VecDeque::new(),
            heard: Vec::new(),
            heard_broadcast: Vec::new(),
            silent: false,
        }
    }

    /// Queue an ack payload for a future unicast packet.
    pub fn push_reply(&mut self, payload: &[u8]) {
        self.replies.push_back(AirReply::with_payload(payload));
    }
}

impl AirPeer for ScriptedPeer {
    fn receive(&mut self, _now: Instant, f: &AirFrame<'_>) -> Option<AirReply> {
        if self.silent || !self.tuning.hears(f) {
            return None;
        }
        if f.address == BROADCAST_ADDRESS {
            self.heard_broadcast.push(f.payload.to_vec());
            return None;
        }
        self.heard.push(f.payload.to_vec());
        Some(self.replies.pop_front().unwrap_or_default())
    }
}

/// A peer shared with the test or simulator that inspects it (lock poisoning makes it deaf).
impl<P: AirPeer> AirPeer for std::sync::Arc<std::sync::Mutex<P>> {
    fn receive(&mut self, now: Instant, frame: &AirFrame<'_>) -> Option<AirReply> {
        self.lock().ok()?.receive(now, frame)
    }
}
