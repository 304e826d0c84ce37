//! Safelink end to end: radio's host `Link` over the `Crazyradio` driver over the emulated dongle
//! to the emulated nRF51 (`cfsim::nrf::Nrf51` before a `RecordingDevice`), with seeded loss of up
//! to 50 % uplink and 50 % acks. Every packet must arrive exactly once and in order, in both
//! directions. (Moved from `radio/tests/it/link_safelink.rs`.)
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use cfsim::nrf::{Nrf51, RecordingDevice};
use flocktime::{Clock, SimClock};
use radio::dongle::*;
use radio::link::{Link, LinkConfig, LinkState};
use std::sync::{Arc, Mutex};

const ADDR: [u8; 5] = [0xE7, 0xE7, 0xE7, 0xE7, 0x05];
const N: usize = 10_000;

fn uplink(i: usize) -> [u8; 4] {
    // Port 2 ch 2 (param write) carrying a sequence number; never a null header.
    let b = (i as u32).to_le_bytes();
    [0x2E, b[0], b[1], b[2]]
}

fn run(model: DongleModel, up_loss: f64, ack_loss: f64, seed: u64) {
    let clock = SimClock::new();
    let mut emu = EmulatedCrazyradio::new(model, clock.clone(), seed);
    let cf = Arc::new(Mutex::new(Nrf51::new(
        RecordingDevice::new(N, N),
        80,
        RateCode::R2M,
        ADDR,
    )));
    for i in 0..N {
        let b = (i as u32).to_le_bytes();
        cf.lock()
            .unwrap()
            .device_mut()
            .push_downlink(&[0x52, b[0], b[1], b[2], b[3]])
            .unwrap();
    }
    emu.add_peer(Box::new(cf.clone()), LinkModel::lossy(up_loss, ack_loss));
    let mut radio = Crazyradio::open(emu, DriverConfig::default()).unwrap();
    let target = RadioTarget {
        channel: 80,
        rate: RateCode::R2M,
        address: ADDR,
    };
    let mut link = Link::new(LinkConfig::default(), clock.now());
    let (mut next_up, mut down) = (0usize, Vec::with_capacity(N));
    let mut transactions = 0u64;
    while (next_up < N || down.len() < N) && transactions < 400_000 {
        transactions += 1;
        let data = (next_up < N).then(|| uplink(next_up));
        let (frame, consumed) = link
            .transmit(clock.now(), data.as_ref().map(|d| &d[..]))
            .unwrap();
        if consumed {
            next_up += 1;
        }
        let r = radio.send(&target, frame.bytes());
        let out = link.on_result(clock.now(), r.as_ref());
        if let Some(f) = out.downlink {
            down.push(f);
        }
    }
    assert_eq!(
        link.state(),
        LinkState::Up { safelink: true },
        "handshake under loss"
    );
    let cf = cf.lock().unwrap();
    assert!(cf.safelink());
    // Uplink: each packet exactly once, in order (header with the sequence bits masked).
    assert_eq!(
        cf.device().delivered().len(),
        N,
        "uplink count ({model:?} {up_loss}/{ack_loss})"
    );
    for (i, p) in cf.device().delivered().iter().enumerate() {
        let p = p.bytes();
        assert_eq!(p[0] & 0xF3, 0x22, "header");
        assert_eq!(&p[1..], &uplink(i)[1..], "uplink #{i}");
    }
    // Downlink: each exactly once, in order, header masked.
    assert_eq!(down.len(), N, "downlink count");
    for (i, f) in down.iter().enumerate() {
        let b = (i as u32).to_le_bytes();
        assert_eq!(f.bytes(), &[0x52, b[0], b[1], b[2], b[3]], "downlink #{i}");
    }
    let h = link.health(clock.now());
    eprintln!(
        "{model:?} loss {up_loss}/{ack_loss}: {transactions} transactions, ack ratio {:.2}, mean retries {:.2}, quality {:.2}",
        h.ack_ratio, h.mean_retries, h.quality
    );
}

#[test]
fn exactly_once_both_ways_at_50_percent_uplink_and_ack_loss() {
    run(DongleModel::CR2_LATEST, 0.5, 0.5, 1);
}

#[test]
fn exactly_once_on_the_pa_legacy_path_with_asymmetric_loss() {
    run(DongleModel::PaMaster9955, 0.5, 0.1, 2);
    run(DongleModel::Crazyradio2 { minor: 2 }, 0.1, 0.5, 3);
}

#[test]
fn without_safelink_a_lost_ack_duplicates_the_uplink() {
    // The reason safelink exists: with it off, a resend after a lost ack delivers twice.
    let clock = SimClock::new();
    let mut emu = EmulatedCrazyradio::new(DongleModel::CR2_LATEST, clock.clone(), 9);
    let cf = Arc::new(Mutex::new(Nrf51::recording(80, RateCode::R2M, ADDR)));
    emu.add_peer(Box::new(cf.clone()), LinkModel::lossy(0.0, 0.5));
    let mut radio = Crazyradio::open(
        emu,
        DriverConfig {
            arc: 0,
            ..DriverConfig::default()
        },
    )
    .unwrap();
    let target = RadioTarget {
        channel: 80,
        rate: RateCode::R2M,
        address: ADDR,
    };
    let mut link = Link::new(
        LinkConfig {
            safelink: false,
            ..LinkConfig::default()
        },
        clock.now(),
    );
    let mut sent = 0;
    while sent < 200 {
        let d = uplink(sent);
        let (f, consumed) = link.transmit(clock.now(), Some(&d)).unwrap();
        sent += usize::from(consumed);
        let r = radio.send(&target, f.bytes());
        link.on_result(clock.now(), r.as_ref());
    }
    assert!(cf.lock().unwrap().device().counts().delivered > 250);
}
