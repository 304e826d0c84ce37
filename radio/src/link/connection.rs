//! One Crazyflie's link as a pure state machine: the safelink handshake (falling back to no
//! safelink after 10 tries), safelink stamping, resend-on-no-ack of the same bytes, downlink
//! polling with null packets and back-off, exactly-once downlink delivery, statistics and link
//! loss. It decides *what* bytes go next for this Crazyflie; the scheduler decides *when*.

use super::safelink::{self, AckVerdict, Safelink};
use super::stats::{LinkHealth, LinkStats, StatsConfig, Transaction};
use super::{Frame, LinkError};
use crate::dongle::Ack;
use flocktime::{Duration, Instant};

/// Link settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkConfig {
    /// Try the safelink handshake (on by default, like every host library).
    pub safelink: bool,
    /// Handshake attempts before falling back to no safelink (cflib: 10).
    pub handshake_tries: u8,
    /// Statistics and link-lost settings.
    pub stats: StatsConfig,
    /// Back off polling after this many empty acks in a row (cflib: 10).
    pub poll_backoff_after: u32,
    /// Poll at most once per this period while backed off (cflib: 10 ms). Zero disables back-off.
    pub poll_backoff_period: Duration,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            safelink: true,
            handshake_tries: 10,
            stats: StatsConfig::default(),
            poll_backoff_after: 10,
            poll_backoff_period: Duration::from_millis(10),
        }
    }
}

/// Where the link is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkState {
    /// Sending `FF 05 01`; `tries` so far.
    Handshaking {
        /// Attempts made.
        tries: u8,
    },
    /// Running, with or without safelink.
    Up {
        /// Whether safelink sequencing is on.
        safelink: bool,
    },
}

/// What one transaction's outcome meant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TxResult {
    /// A new downlink packet (header with link bits masked), delivered exactly once.
    pub downlink: Option<Frame>,
    /// The in-flight data packet was acked and is done.
    pub delivered_uplink: bool,
}

/// The kind of the in-flight frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Inflight {
    Handshake,
    Poll(Frame),
    Data(Frame),
}

/// One Crazyflie's link.
#[derive(Debug, Clone)]
pub struct Link {
    cfg: LinkConfig,
    state: LinkState,
    seq: Safelink,
    inflight: Option<Inflight>,
    stats: LinkStats,
    empty_acks: u32,
    /// Fresh data acks in a row (the downlink has kept every ack full).
    data_acks: u32,
    last_tx: Option<Instant>,
}

impl Link {
    /// A link that starts (handshaking, or directly up without safelink) at `now`.
    pub fn new(cfg: LinkConfig, now: Instant) -> Self {
        Link {
            cfg,
            state: if cfg.safelink {
                LinkState::Handshaking { tries: 0 }
            } else {
                LinkState::Up { safelink: false }
            },
            seq: Safelink::new(),
            inflight: None,
            stats: LinkStats::new(cfg.stats, now),
            empty_acks: 0,
            data_acks: 0,
            last_tx: None,
        }
    }

    /// The state.
    pub fn state(&self) -> LinkState {
        self.state
    }

    /// Start over (handshake again) at `now`, dropping anything in flight.
    pub fn reconnect(&mut self, now: Instant) {
        let stats = self.stats.clone();
        *self = Link::new(self.cfg, now);
        self.stats = stats;
        self.stats.restart(now);
    }

    /// True when the next transmission is forced: a handshake or a resend of an un-acked frame.
    pub fn has_pending(&self) -> bool {
        matches!(self.state, LinkState::Handshaking { .. }) || self.inflight.is_some()
    }

    /// True when the next transmit sends an unacked frame again (not the handshake).
    pub fn resending(&self) -> bool {
        matches!(self.state, LinkState::Up { .. })
            && matches!(self.inflight, Some(Inflight::Data(_) | Inflight::Poll(_)))
    }

    /// True when the link can take a new data packet (up, nothing in flight).
    pub fn accepts_data(&self) -> bool {
        matches!(self.state, LinkState::Up { .. }) && self.inflight.is_none()
    }

    /// Fresh data acks in a row: every one of the last this many acks carried a downlink packet.
    pub fn data_acks_in_row(&self) -> u32 {
        self.data_acks
    }

    /// True when a poll is due at `now` (idle link, back-off respected).
    pub fn poll_due(&self, now: Instant) -> bool {
        if !self.accepts_data() {
            return false;
        }
        if self.empty_acks <= self.cfg.poll_backoff_after || self.cfg.poll_backoff_period.is_zero()
        {
            return true;
        }
        self.last_tx
            .map_or(true, |t| now >= t + self.cfg.poll_backoff_period)
    }

    /// Replace the unacked data frame with `data` (header + data), stamped with the same
    /// safelink sequence bits, so the resend carries it instead: for latest-value traffic
    /// (setpoints), where a newer value makes the lost one worthless. If the Crazyflie did get
    /// the old frame (only the ack was lost), safelink drops the new one as a repeat: the caller
    /// must send `data` once more after the ack (the scheduler keeps it queued). `None`
    /// (nothing replaced) unless a data frame is in flight.
    pub fn refresh_inflight(
        &mut self,
        now: Instant,
        data: &[u8],
    ) -> Result<Option<Frame>, LinkError> {
        if !matches!(self.inflight, Some(Inflight::Data(_))) {
            return Ok(None);
        }
        self.last_tx = Some(now);
        let f = self.stamp(Frame::new(data)?);
        self.inflight = Some(Inflight::Data(f));
        Ok(Some(f))
    }

    fn stamp(&self, mut f: Frame) -> Frame {
        if let LinkState::Up { safelink: true } = self.state {
            f.set_header(self.seq.stamp(f.header()));
        }
        f
    }

    /// The frame to send now: the handshake, the resend of the in-flight frame, `data` (which the
    /// link then owns until acked; returns `consumed = true`), or a poll. `data` is header + data.
    pub fn transmit(
        &mut self,
        now: Instant,
        data: Option<&[u8]>,
    ) -> Result<(Frame, bool), LinkError> {
        self.last_tx = Some(now);
        if let LinkState::Handshaking { .. } = self.state {
            self.inflight = Some(Inflight::Handshake);
            return Ok((Frame::new(&safelink::SAFELINK_ENABLE)?, false));
        }
        match self.inflight {
            Some(Inflight::Data(f) | Inflight::Poll(f)) => return Ok((f, false)),
            Some(Inflight::Handshake) | None => {}
        }
        if let Some(d) = data {
            let f = self.stamp(Frame::new(d)?);
            self.inflight = Some(Inflight::Data(f));
            return Ok((f, true));
        }
        let f = self.stamp(Frame::new(&safelink::POLL)?);
        self.inflight = Some(Inflight::Poll(f));
        Ok((f, false))
    }

    /// Account for the outcome of the frame last returned by [`Self::transmit`]. `Err` (a USB
    /// timeout, a vanished dongle) counts as not acked.
    pub fn on_result<E>(&mut self, now: Instant, result: Result<&Ack, E>) -> TxResult {
        let ack = result.ok().filter(|a| a.acked);
        let inflight = self.inflight;
        let mut out = TxResult::default();
        let mut t = Transaction {
            acked: ack.is_some(),
            retries: ack.map_or(self.cfg.stats.arc, |a| a.retries),
            rssi_dbm: ack.and_then(|a| a.rssi_dbm),
            uplink_data: matches!(inflight, Some(Inflight::Data(_))),
            downlink_data: false,
        };
        if let Some(a) = ack {
            let payload = a.payload();
            match (self.state, inflight) {
                (LinkState::Handshaking { .. }, _) => {
                    if payload == safelink::SAFELINK_ENABLE {
                        self.state = LinkState::Up { safelink: true };
                        self.seq = Safelink::new();
                    } else {
                        self.handshake_failed();
                    }
                }
                (LinkState::Up { safelink: sl }, _) => {
                    let fresh = if sl {
                        self.seq.on_ack(payload) == AckVerdict::New
                    } else {
                        !payload.is_empty()
                    };
                    let is_data = payload
                        .first()
                        .is_some_and(|&h| !safelink::is_null_header(h));
                    if fresh && is_data {
                        if let Ok(mut f) = Frame::new(payload) {
                            f.set_header(safelink::mask_link_bits(f.header()));
                            out.downlink = Some(f);
                            t.downlink_data = true;
                        }
                        self.empty_acks = 0;
                        self.data_acks = self.data_acks.saturating_add(1);
                    } else {
                        self.empty_acks = self.empty_acks.saturating_add(1);
                        self.data_acks = 0;
                    }
                    out.delivered_uplink = matches!(inflight, Some(Inflight::Data(_)));
                }
            }
            self.inflight = None;
        } else if let LinkState::Handshaking { .. } = self.state {
            self.handshake_failed();
            self.inflight = None;
        }
        self.stats.record(now, t);
        out
    }

    fn handshake_failed(&mut self) {
        if let LinkState::Handshaking { tries } = self.state {
            let tries = tries.saturating_add(1);
            self.state = if tries >= self.cfg.handshake_tries {
                LinkState::Up { safelink: false }
            } else {
                LinkState::Handshaking { tries }
            };
        }
    }

    /// Statistics at `now`.
    pub fn health(&self, now: Instant) -> LinkHealth {
        self.stats.health(now)
    }

    /// The link-lost rule at `now`.
    pub fn is_lost(&self, now: Instant) -> bool {
        self.stats.is_lost(now)
    }

    /// The raw statistics.
    pub fn stats(&self) -> &LinkStats {
        &self.stats
    }
}
