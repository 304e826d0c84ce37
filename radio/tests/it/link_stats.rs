//! Link statistics against scripted ack patterns. The link-lost rule against the emulated
//! Crazyflie radio is in `cfsim/tests/it/link_stats.rs`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::{Duration, Instant};
use radio::link::stats::Transaction;
use radio::link::{LinkStats, StatsConfig};

fn t(acked: bool, retries: u8) -> Transaction {
    Transaction {
        acked,
        retries,
        rssi_dbm: acked.then_some(-50),
        uplink_data: true,
        downlink_data: acked,
    }
}

#[test]
fn scripted_patterns() {
    let cfg = StatsConfig {
        window: 8,
        ..StatsConfig::default()
    };
    let mut s = LinkStats::new(cfg, Instant::ZERO);
    // Pattern over 8 transactions at 1 ms: ack(0), ack(1), lost, ack(3), ack(0), lost, lost, ack(2).
    let pattern = [
        (true, 0),
        (true, 1),
        (false, 3),
        (true, 3),
        (true, 0),
        (false, 3),
        (false, 3),
        (true, 2),
    ];
    for (k, &(a, r)) in pattern.iter().enumerate() {
        s.record(Instant::from_millis(k as u64 + 1), t(a, r));
    }
    let h = s.health(Instant::from_millis(8));
    assert_eq!(h.ack_ratio, 5.0 / 8.0);
    assert_eq!(h.mean_retries, 6.0 / 5.0);
    assert_eq!(h.rssi_dbm, Some(-50.0));
    assert_eq!(h.consecutive_failures, 0);
    // Scores: 1, .75, 0, .25, 1, 0, 0, .5 → 3.5 / 8.
    assert!((h.quality - 3.5 / 8.0).abs() < 1e-6, "{}", h.quality);
    // 8 transactions, 8 data packets, 5 downlinks within the first 8 ms of the link.
    assert!(
        (h.transaction_rate_hz - 1000.0).abs() < 1.0,
        "{}",
        h.transaction_rate_hz
    );
    assert!((h.downlink_rate_hz - 625.0).abs() < 1.0);
    // Sliding: 8 more first-try acks push the old pattern out.
    for k in 0..8 {
        s.record(Instant::from_millis(9 + k), t(true, 0));
    }
    let h = s.health(Instant::from_millis(16));
    assert_eq!((h.ack_ratio, h.mean_retries, h.quality), (1.0, 0.0, 1.0));
    // Failures in a row.
    for k in 0..5 {
        s.record(Instant::from_millis(17 + k), t(false, 3));
    }
    let h = s.health(Instant::from_millis(21));
    assert_eq!(h.consecutive_failures, 5);
    assert_eq!(h.since_last_ack, Duration::from_millis(5));
    assert_eq!(h.ack_ratio, 3.0 / 8.0);
}

#[test]
fn rates_over_a_one_second_window() {
    let mut s = LinkStats::new(StatsConfig::default(), Instant::ZERO);
    // 200 data packets/s with 50 downlinks/s for 3 s.
    for k in 0..600u64 {
        let mut tx = t(true, 0);
        tx.downlink_data = k % 4 == 0;
        s.record(Instant::from_micros(k * 5000 + 1), tx);
    }
    let h = s.health(Instant::from_secs_f64(3.0));
    assert!(
        (h.uplink_rate_hz - 200.0).abs() < 25.0,
        "{}",
        h.uplink_rate_hz
    );
    assert!(
        (h.downlink_rate_hz - 50.0).abs() < 10.0,
        "{}",
        h.downlink_rate_hz
    );
    // Quiet for 2 s: rates drop to 0 and the link is lost.
    let h = s.health(Instant::from_secs_f64(5.0));
    assert_eq!(h.uplink_rate_hz, 0.0);
    assert!(h.lost && h.quality == 0.0);
}

#[test]
fn the_running_window_sums_match_a_recount_over_a_long_seeded_sequence() {
    // health() keeps running sums instead of re-reading the window: over 5,000 transactions
    // (wrapping a 37-slot window many times) it must equal a plain recount of the last 37.
    let cfg = StatsConfig {
        window: 37,
        ..StatsConfig::default()
    };
    let full = f32::from(cfg.arc) + 1.0;
    let mut s = LinkStats::new(cfg, Instant::ZERO);
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let mut all: Vec<Transaction> = Vec::new();
    for k in 0..5_000u64 {
        let r = next();
        let tr = Transaction {
            acked: r % 5 != 0,
            retries: (r >> 8) as u8 % 6, // beyond arc + 1 too: the score clamps at 0
            rssi_dbm: ((r >> 16) % 3 != 0).then_some(-(((r >> 20) % 90) as i16)),
            uplink_data: true,
            downlink_data: false,
        };
        all.push(tr);
        let now = Instant::ZERO + Duration::from_millis(k);
        s.record(now, tr);
        let win = &all[all.len().saturating_sub(37)..];
        let acked: Vec<&Transaction> = win.iter().filter(|t| t.acked).collect();
        let score: f32 = acked
            .iter()
            .map(|t| (1.0 - f32::from(t.retries) / full).max(0.0))
            .sum();
        let rssi: Vec<f32> = win
            .iter()
            .filter_map(|t| t.rssi_dbm)
            .map(f32::from)
            .collect();
        let h = s.health(now);
        assert!((h.ack_ratio - acked.len() as f32 / win.len() as f32).abs() < 1e-6);
        let q = score / win.len() as f32;
        assert!((h.quality - q).abs() < 1e-5, "k={k}: {} vs {q}", h.quality);
        let mr = if acked.is_empty() {
            0.0
        } else {
            acked.iter().map(|t| f32::from(t.retries)).sum::<f32>() / acked.len() as f32
        };
        assert!((h.mean_retries - mr).abs() < 1e-5);
        match h.rssi_dbm {
            Some(v) => assert!((v - rssi.iter().sum::<f32>() / rssi.len() as f32).abs() < 1e-3),
            None => assert!(rssi.is_empty()),
        }
    }
}
