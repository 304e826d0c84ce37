//! The radio scheduler over the emulated Crazyradio 2.0 with ten safelink Crazyflie radios
//! (`cfsim::nrf::Nrf51` before a `RecordingDevice`) under seeded loss. (Moved from
//! `radio/tests/it/link_scheduler.rs`, whose scheduler-only tests stay in radio.)
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use cfsim::nrf::Nrf51;
use flocktime::{Clock, Instant, SimClock};
use radio::dongle::*;
use radio::link::scheduler::{execute, PoseItem, Scheduler, SchedulerConfig};
use radio::link::LinkConfig;
use std::sync::{Arc, Mutex};

fn addr(i: u8) -> [u8; 5] {
    [0xE7, 0xE7, 0xE7, 0xE7, i]
}

fn target(i: u8) -> RadioTarget {
    RadioTarget {
        channel: 80,
        rate: RateCode::R2M,
        address: addr(i),
    }
}

#[test]
fn ten_crazyflies_over_the_emulated_cr2_with_safelink() {
    let clock = SimClock::new();
    let mut emu = EmulatedCrazyradio::new(DongleModel::CR2_LATEST, clock.clone(), 11);
    let mut cfs = Vec::new();
    let mut s = Scheduler::new(SchedulerConfig::default());
    for i in 1..=10u8 {
        let cf = Arc::new(Mutex::new(Nrf51::recording(80, RateCode::R2M, addr(i))));
        cf.lock()
            .unwrap()
            .device_mut()
            .push_downlink(&[0x00, b'h', b'i', i])
            .unwrap();
        emu.add_peer(Box::new(cf.clone()), LinkModel::lossy(0.1, 0.1));
        cfs.push(cf);
        s.add_link(target(i), LinkConfig::default(), clock.now())
            .unwrap();
    }
    let mut radio = Crazyradio::open(emu, DriverConfig::default()).unwrap();
    let mut downlinks = Vec::new();
    // 50 ticks of 10 ms: each tick a setpoint per CF and the poses.
    for tick in 0..50u64 {
        let t0 = Instant::from_millis(10 * tick + 100);
        clock.set(t0);
        for i in 0..10u8 {
            s.submit_setpoint(usize::from(i), &[0x7C, 0x07, i, tick as u8])
                .unwrap();
        }
        let poses: Vec<PoseItem> = (1..=10)
            .map(|id| PoseItem {
                id,
                ..Default::default()
            })
            .collect();
        s.submit_poses(&poses);
        while clock.now() < t0 + flocktime::Duration::from_millis(10) {
            let Some(t) = s.next(clock.now()) else { break };
            let (c, _) = execute(&mut radio, &mut s, &t, || clock.now());
            downlinks.extend(c.downlink);
        }
    }
    for (i, cf) in cfs.iter().enumerate() {
        let cf = cf.lock().unwrap();
        let setpoints: Vec<u8> = cf
            .device()
            .delivered()
            .iter()
            .map(|p| p.bytes())
            .filter(|p| p[0] & 0xF3 == 0x70)
            .map(|p| p[3])
            .collect();
        assert!(
            setpoints.len() >= 45,
            "CF {i}: {} setpoints",
            setpoints.len()
        );
        assert!(
            setpoints.windows(2).all(|w| w[0] < w[1]),
            "in order, no duplicates"
        );
        assert!(cf.device().counts().broadcasts >= 40, "poses heard");
    }
    assert_eq!(
        downlinks.len(),
        10,
        "every console packet once: {downlinks:?}"
    );
}
