//! Per-link statistics over a sliding window, the link-quality figure and the link-lost rule.
//! Pure: every call takes `now`; fixed-size storage, no allocation after construction.
//!
//! **Link quality** (documented figure, in [0, 1]): over the last `window` transactions, each
//! transaction scores 0 if it was not acked and `1 − retries / (ARC + 1)` if it was (ARC 3: a
//! first-try ack scores 1, three retries 0.25); the quality is the mean score, and 0 once the link
//! is lost or before any transaction. Unlike cflib it counts lost transactions; unlike link-rs it also charges retries.
//! **Link lost**: no ack for `link_lost_after` (default 250 ms) since the last ack, or since the
//! link started when there never was one.

use flocktime::{Duration, Instant};

/// Most transactions the sliding window can hold.
pub const MAX_WINDOW: usize = 256;
const RATE_BUCKETS: usize = 10;

/// Statistics settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StatsConfig {
    /// Transactions in the sliding window (1-256; default 100, like cflib).
    pub window: usize,
    /// Window of the rate figures (default 1 s, like link-rs), split in 10 buckets.
    pub rate_window: Duration,
    /// Link lost after this long without any ack (default 250 ms).
    pub link_lost_after: Duration,
    /// The dongle's ARC (hardware retries), for the quality score.
    pub arc: u8,
}

impl Default for StatsConfig {
    fn default() -> Self {
        StatsConfig {
            window: 100,
            rate_window: Duration::from_secs(1),
            link_lost_after: Duration::from_millis(250),
            arc: 3,
        }
    }
}

/// One radio transaction as the statistics see it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Transaction {
    /// The dongle got an ack.
    pub acked: bool,
    /// Hardware retries before the ack.
    pub retries: u8,
    /// Ack RSSI in dBm, when the dongle reports it.
    pub rssi_dbm: Option<i16>,
    /// It carried a data packet (not a poll or handshake).
    pub uplink_data: bool,
    /// It delivered a new downlink packet.
    pub downlink_data: bool,
}

#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    acked: bool,
    retries: u8,
    rssi_dbm: Option<i16>,
}

#[derive(Debug, Clone, Copy, Default)]
struct Bucket {
    epoch: u64,
    transactions: u32,
    uplink: u32,
    downlink: u32,
}

/// A snapshot of a link's health.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkHealth {
    /// Acked / sent over the window (1 when the window is empty).
    pub ack_ratio: f32,
    /// Mean hardware retries of the acked transactions in the window.
    pub mean_retries: f32,
    /// Mean ack RSSI over the window, dBm, when available.
    pub rssi_dbm: Option<f32>,
    /// Data packets sent per second.
    pub uplink_rate_hz: f32,
    /// New downlink packets per second.
    pub downlink_rate_hz: f32,
    /// All radio transactions per second.
    pub transaction_rate_hz: f32,
    /// Transactions in a row without an ack.
    pub consecutive_failures: u32,
    /// Time since the last ack (or since the link started).
    pub since_last_ack: Duration,
    /// The link-quality figure in [0, 1] (see the module doc).
    pub quality: f32,
    /// No ack for `link_lost_after`.
    pub lost: bool,
}

/// Sliding-window link statistics.
#[derive(Debug, Clone)]
pub struct LinkStats {
    cfg: StatsConfig,
    samples: [Sample; MAX_WINDOW],
    head: usize,
    len: usize,
    buckets: [Bucket; RATE_BUCKETS],
    started: Instant,
    last_ack: Option<Instant>,
    consecutive_failures: u32,
    total_sent: u64,
    total_acked: u64,
    /// Running sums over the window, so [`Self::health`] costs O(1) (it is read for every link
    /// every few ms): acked samples, their retries, their score units (`arc + 1 - retries`,
    /// at least 0), and the RSSI readings.
    sums: WindowSums,
}

#[derive(Debug, Clone, Copy, Default)]
struct WindowSums {
    acked: u32,
    retries: u32,
    score_units: u32,
    rssi_dbm: i32,
    rssi_n: u32,
}

impl WindowSums {
    fn apply(&mut self, s: &Sample, full_units: u32, add: bool) {
        let op = |x: &mut u32, v: u32| {
            *x = if add {
                x.saturating_add(v)
            } else {
                x.saturating_sub(v)
            }
        };
        if s.acked {
            op(&mut self.acked, 1);
            op(&mut self.retries, u32::from(s.retries));
            op(
                &mut self.score_units,
                full_units.saturating_sub(u32::from(s.retries)),
            );
        }
        if let Some(r) = s.rssi_dbm {
            self.rssi_dbm += if add { i32::from(r) } else { -i32::from(r) };
            op(&mut self.rssi_n, 1);
        }
    }
}

impl LinkStats {
    /// Empty statistics for a link that starts at `now`.
    pub fn new(cfg: StatsConfig, now: Instant) -> Self {
        let window = cfg.window.clamp(1, MAX_WINDOW);
        LinkStats {
            cfg: StatsConfig { window, ..cfg },
            samples: [Sample::default(); MAX_WINDOW],
            head: 0,
            len: 0,
            buckets: [Bucket::default(); RATE_BUCKETS],
            started: now,
            last_ack: None,
            consecutive_failures: 0,
            total_sent: 0,
            total_acked: 0,
            sums: WindowSums::default(),
        }
    }

    fn full_units(&self) -> u32 {
        u32::from(self.cfg.arc) + 1
    }

    fn bucket_us(&self) -> u64 {
        (u64::try_from(self.cfg.rate_window.as_micros()).unwrap_or(u64::MAX) / RATE_BUCKETS as u64)
            .max(1)
    }

    /// Record one transaction that finished at `now`.
    pub fn record(&mut self, now: Instant, t: Transaction) {
        let s = Sample {
            acked: t.acked,
            retries: t.retries,
            rssi_dbm: t.rssi_dbm,
        };
        let full = self.full_units();
        if let Some(slot) = self.samples.get_mut(self.head) {
            if self.len == self.cfg.window {
                // The window is full: the oldest sample (this slot) leaves it.
                self.sums.apply(slot, full, false);
            }
            *slot = s;
            self.sums.apply(&s, full, true);
        }
        self.head = (self.head + 1) % self.cfg.window;
        self.len = (self.len + 1).min(self.cfg.window);
        self.total_sent += 1;
        if t.acked {
            self.total_acked += 1;
            self.last_ack = Some(now);
            self.consecutive_failures = 0;
        } else {
            self.consecutive_failures = self.consecutive_failures.saturating_add(1);
        }
        let epoch = now.as_micros() / self.bucket_us();
        let idx = (epoch % RATE_BUCKETS as u64) as usize;
        if let Some(b) = self.buckets.get_mut(idx) {
            if b.epoch != epoch {
                *b = Bucket {
                    epoch,
                    ..Bucket::default()
                };
            }
            b.transactions += 1;
            b.uplink += u32::from(t.uplink_data);
            b.downlink += u32::from(t.downlink_data);
        }
    }

    /// Time of the last ack.
    pub fn last_ack(&self) -> Option<Instant> {
        self.last_ack
    }

    /// Totals since start: (sent, acked).
    pub fn totals(&self) -> (u64, u64) {
        (self.total_sent, self.total_acked)
    }

    /// Time since the last ack (or since start).
    pub fn since_last_ack(&self, now: Instant) -> Duration {
        now - self.last_ack.unwrap_or(self.started)
    }

    /// The link-lost rule.
    pub fn is_lost(&self, now: Instant) -> bool {
        self.since_last_ack(now) >= self.cfg.link_lost_after
    }

    /// Restart the link-lost timer (after a reconnect).
    pub fn restart(&mut self, now: Instant) {
        self.started = now;
        self.last_ack = None;
        self.consecutive_failures = 0;
    }

    /// The statistics at `now`.
    pub fn health(&self, now: Instant) -> LinkHealth {
        let WindowSums {
            acked,
            retries,
            score_units,
            rssi_dbm: rssi_sum,
            rssi_n,
        } = self.sums;
        // Each acked sample scores 1 - retries / (arc + 1), at least 0.
        let score = score_units as f32 / self.full_units() as f32;
        let n = self.len as f32;
        let lost = self.is_lost(now);
        let epoch = now.as_micros() / self.bucket_us();
        let (mut tx, mut up, mut down) = (0u32, 0u32, 0u32);
        for b in &self.buckets {
            if b.epoch + (RATE_BUCKETS as u64) > epoch && b.epoch <= epoch {
                tx += b.transactions;
                up += b.uplink;
                down += b.downlink;
            }
        }
        let span = self
            .cfg
            .rate_window
            .min(now - self.started)
            .as_secs_f32()
            .max(1e-6);
        LinkHealth {
            ack_ratio: if self.len == 0 { 1.0 } else { acked as f32 / n },
            mean_retries: if acked == 0 {
                0.0
            } else {
                retries as f32 / acked as f32
            },
            rssi_dbm: (rssi_n > 0).then(|| rssi_sum as f32 / rssi_n as f32),
            uplink_rate_hz: up as f32 / span,
            downlink_rate_hz: down as f32 / span,
            transaction_rate_hz: tx as f32 / span,
            consecutive_failures: self.consecutive_failures,
            since_last_ack: self.since_last_ack(now),
            quality: if lost || self.len == 0 {
                0.0
            } else {
                score / n
            },
            lost,
        }
    }
}
