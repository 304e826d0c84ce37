//! Safelink handshake fallback: the host `Link` over the `Crazyradio` driver over the emulated
//! dongle to a peer that never echoes `FF 05 01`. The exactly-once runs against the emulated
//! nRF51 live with it, in `cfsim/tests/it/link_safelink.rs`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::{Clock, SimClock};
use radio::dongle::*;
use radio::link::{Link, LinkConfig, LinkState};

const ADDR: [u8; 5] = [0xE7, 0xE7, 0xE7, 0xE7, 0x05];

#[test]
fn handshake_falls_back_without_safelink_support() {
    // A peer that acks but never echoes FF 05 01 (an old nRF firmware).
    let clock = SimClock::new();
    let mut emu = EmulatedCrazyradio::new(DongleModel::CR2_LATEST, clock.clone(), 4);
    emu.add_peer(
        Box::new(ScriptedPeer::new(80, RateCode::R2M, ADDR)),
        LinkModel::PERFECT,
    );
    let mut radio = Crazyradio::open(emu, DriverConfig::default()).unwrap();
    let target = RadioTarget {
        channel: 80,
        rate: RateCode::R2M,
        address: ADDR,
    };
    let mut link = Link::new(LinkConfig::default(), clock.now());
    for _ in 0..10 {
        let (f, _) = link.transmit(clock.now(), None).unwrap();
        assert_eq!(f.bytes(), &[0xFF, 0x05, 0x01]);
        let r = radio.send(&target, f.bytes());
        link.on_result(clock.now(), r.as_ref());
    }
    assert_eq!(link.state(), LinkState::Up { safelink: false });
}
