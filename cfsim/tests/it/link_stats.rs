//! The link-lost rule in simulated time against the emulated Crazyflie radio
//! (`cfsim::nrf::Nrf51`): a silent Crazyflie and a vanished dongle. (Moved from
//! `radio/tests/it/link_stats.rs`, whose scripted-pattern tests stay in radio.)
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use cfsim::nrf::{Nrf51, RecordingDevice};
use flocktime::{Clock, Duration, Instant, SimClock};
use radio::dongle::*;
use radio::link::{Link, LinkConfig};
use std::sync::{Arc, Mutex};

/// Tick a link at 1 kHz over the emulated CR2; from `cut` on, `fail` breaks the air or USB.
fn lost_after(
    fail: impl Fn(&mut Crazyradio<EmulatedCrazyradio>, &Arc<Mutex<Nrf51<RecordingDevice>>>),
) -> (Instant, Instant) {
    let clock = SimClock::new();
    let addr = [0xE7, 0xE7, 0xE7, 0xE7, 0x01];
    let mut emu = EmulatedCrazyradio::new(DongleModel::CR2_LATEST, clock.clone(), 5);
    let cf = Arc::new(Mutex::new(Nrf51::recording(80, RateCode::R2M, addr)));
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
