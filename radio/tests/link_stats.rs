//! Link statistics against scripted ack patterns, and the link-lost rule in simulated time
//! (a silent Crazyflie and a vanished dongle).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::{Clock, Duration, Instant, SimClock};
use radio::dongle::*;
use radio::link::stats::Transaction;
use radio::link::{Link, LinkConfig, LinkStats, StatsConfig};
use std::sync::{Arc, Mutex};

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

/// Tick a link at 1 kHz over the emulated CR2; from `cut` on, `fail` breaks the air or USB.
fn lost_after(
    fail: impl Fn(&mut Crazyradio<EmulatedCrazyradio>, &Arc<Mutex<SafelinkCf>>),
) -> (Instant, Instant) {
    let clock = SimClock::new();
    let addr = [0xE7, 0xE7, 0xE7, 0xE7, 0x01];
    let mut emu = EmulatedCrazyradio::new(DongleModel::CR2_LATEST, clock.clone(), 5);
    let cf = Arc::new(Mutex::new(SafelinkCf::new(80, RateCode::R2M, addr)));
    emu.add_peer(Box::new(cf.clone()), LinkModel::PERFECT);
    let mut radio = Crazyradio::open(emu, DriverConfig::default()).unwrap();
    let target = RadioTarget {
        channel: 80,
        rate: RateCode::R2M,
        address: addr,
    };
    let mut link = Link::new(LinkConfig::default(), clock.now());
    let cut = Instant::from_millis(500);
    let mut k = 0u64;
    loop {
        k += 1;
        clock.set(Instant::from_millis(k));
        let now = clock.now();
        if now == cut {
            fail(&mut radio, &cf);
        }
        let (f, _) = link.transmit(now, Some(&[0x3C, 0, 0])).unwrap();
        let r = radio.send(&target, f.bytes());
        link.on_result(clock.now(), r.as_ref());
        let now = clock.now();
        if link.is_lost(now) {
            assert!(now > cut, "lost before the cut");
            return (link.stats().last_ack().unwrap(), now);
        }
        assert!(k < 5000);
    }
}

#[test]
fn link_lost_250_ms_after_last_ack_when_the_cf_goes_silent() {
    let (last, lost) = lost_after(|_, cf| cf.lock().unwrap().silent = true);
    let gap = lost - last;
    eprintln!("silent CF: last ack {last}, lost at {lost}, gap {gap:?}");
    assert!(
        gap >= Duration::from_millis(250)
            && gap <= Duration::from_millis(251) + Duration::from_micros(2200),
        "{gap:?}"
    );
}

#[test]
fn a_vanishing_dongle_surfaces_as_link_loss() {
    let (last, lost) = lost_after(|radio, _| radio.backend_mut().set_plugged(false));
    let gap = lost - last;
    eprintln!("unplugged dongle: last ack {last}, lost at {lost}, gap {gap:?}");
    assert!(
        gap >= Duration::from_millis(250) && gap <= Duration::from_millis(251),
        "{gap:?}"
    );
}
