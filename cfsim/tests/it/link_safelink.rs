//! Safelink end to end: radio's host `Link` over the `Crazyradio` driver over the emulated dongle
//! to the emulated nRF51 (`cfsim::nrf::Nrf51` before a `RecordingDevice`), with seeded loss of up
//! to 50 % uplink and 50 % acks, and (issue 11) late USB replies: every packet must arrive exactly
//! once and in order, in both directions, and the driver's resync count equals the late replies
//! the dongle injected. (Moved from `radio/tests/it/link_safelink.rs`.)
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

/// Late-reply counts of one run: (driver resyncs, replies the dongle delivered late).
type LateCounts = (u64, u64);

fn run(model: DongleModel, up_loss: f64, ack_loss: f64, seed: u64) -> LateCounts {
    run_with_late_replies(model, up_loss, ack_loss, 0.0, seed)
}

fn run_with_late_replies(
    model: DongleModel,
    up_loss: f64,
    ack_loss: f64,
    late_reply_prob: f64,
    seed: u64,
) -> LateCounts {
    let clock = SimClock::new();
    let mut emu = EmulatedCrazyradio::new(model, clock.clone(), seed);
    emu.set_late_reply_prob(late_reply_prob);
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
    let counts = (radio.resyncs(), radio.backend().log().late_replies);
    eprintln!(
        "{model:?} loss {up_loss}/{ack_loss}, late replies {late_reply_prob}: {transactions} transactions, ack ratio {:.2}, mean retries {:.2}, quality {:.2}, resyncs {} for {} late replies",
        h.ack_ratio, h.mean_retries, h.quality, counts.0, counts.1
    );
    counts
}

#[test]
fn exactly_once_both_ways_at_50_percent_uplink_and_ack_loss() {
    assert_eq!(run(DongleModel::CR2_LATEST, 0.5, 0.5, 1), (0, 0));
}

#[test]
fn r11_exactly_once_with_late_usb_replies_at_1_percent() {
    // Issue 11: 1 % of replies arrive after the host's IN timeout, on top of 50 % loss. Inline
    // (CR2 5.4) and legacy (PA 99.55, CR2 1.x) paths.
    for (model, seed) in [
        (DongleModel::CR2_LATEST, 21),
        (DongleModel::PaMaster9955, 22),
        (DongleModel::CR2_V1, 23),
    ] {
        let (resyncs, late) = run_with_late_replies(model, 0.5, 0.5, 0.01, seed);
        assert!(late > 100, "{model:?}: the fault was exercised ({late})");
        assert_eq!(resyncs, late, "{model:?}: one resync per late reply");
    }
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

#[test]
fn r11_without_resync_a_late_reply_breaks_exactly_once() {
    // The control for the test above: a host that reads the next IN as the answer to its packet
    // (no drain after a timeout) on the same fault, legacy PA 99.55, no radio loss.
    use radio::dongle::usb::request as rq;
    let t = flocktime::Duration::from_millis(10);
    let clock = SimClock::new();
    let mut emu = EmulatedCrazyradio::new(DongleModel::PaMaster9955, clock.clone(), 31);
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
    emu.add_peer(Box::new(cf.clone()), LinkModel::PERFECT);
    emu.set_late_reply_prob(0.01);
    emu.control_out(rq::SET_RADIO_CHANNEL, 80, 0, &[], t)
        .unwrap();
    emu.control_out(rq::SET_RADIO_ADDRESS, 0, 0, &ADDR, t)
        .unwrap();
    let mut link = Link::new(LinkConfig::default(), clock.now());
    let (mut next_up, mut down) = (0usize, Vec::new());
    for _ in 0..(3 * N) {
        let data = (next_up < N).then(|| uplink(next_up));
        let (frame, consumed) = link
            .transmit(clock.now(), data.as_ref().map(|d| &d[..]))
            .unwrap();
        next_up += usize::from(consumed);
        emu.bulk_out(frame.bytes(), t).unwrap();
        let mut buf = [0u8; 64];
        let r = emu.bulk_in(&mut buf, t).map(|n| {
            let reply = wire::parse_legacy_reply(&buf[..n]).unwrap();
            if reply.status.acked {
                Ack::new(reply.status, None, reply.payload)
            } else {
                Ack::lost(3)
            }
        });
        if let Some(f) = link.on_result(clock.now(), r.as_ref()).downlink {
            down.push(f.bytes().to_vec());
        }
        if next_up >= N && down.len() >= N {
            break;
        }
    }
    let cf = cf.lock().unwrap();
    let up_ok = cf.device().delivered().len() == N
        && cf
            .device()
            .delivered()
            .iter()
            .enumerate()
            .all(|(i, p)| p.bytes()[1..] == uplink(i)[1..]);
    let down_ok = down.len() == N
        && down.iter().enumerate().all(|(i, f)| {
            let b = (i as u32).to_le_bytes();
            f[..] == [0x52, b[0], b[1], b[2], b[3]]
        });
    eprintln!(
        "naive host, 1 % late replies: uplink {} delivered (in order: {up_ok}), downlink {} received (in order: {down_ok})",
        cf.device().delivered().len(),
        down.len()
    );
    assert!(
        !(up_ok && down_ok),
        "a shifted reply stream must break exactly-once ({} up, {} down)",
        cf.device().delivered().len(),
        down.len()
    );
}
