//! Radio scheduler benchmark: the scheduler driving the Crazyradio driver over the emulated
//! Crazyradio 2.0 (inline mode timing model: 0.35 + 0.35 ms per bulk OUT+IN) with 1, 3 and 10
//! safelink Crazyflies at 200 Hz setpoints plus packed pose broadcasts, for 10 s of simulated
//! time each. Prints the achieved transfer rate as a fraction of the model's capacity, setpoint
//! delivery, and host CPU time per packet (scheduler alone, and the whole emulated loop).
//! The Crazyflie radios are `cfsim::nrf::Nrf51` before a `RecordingDevice` (this bench lived in
//! `radio/benches/` while radio had its own safelink emulation).

use cfsim::nrf::{Nrf51, RecordingDevice};
use flocktime::{Clock, Duration, Instant, SimClock};
use radio::dongle::*;
use radio::link::scheduler::{execute, PoseItem, Scheduler, SchedulerConfig, Transfer};
use radio::link::LinkConfig;
use std::sync::{Arc, Mutex};

const RATE_HZ: u64 = 200;
const SIM_SECONDS: u64 = 10;

fn addr(i: u8) -> [u8; 5] {
    [0xE7, 0xE7, 0xE7, 0xE7, i]
}

fn link_cfg() -> LinkConfig {
    // Continuous downlink polling (link-rs style, no back-off) keeps the radio busy between setpoints.
    LinkConfig {
        poll_backoff_period: Duration::ZERO,
        ..LinkConfig::default()
    }
}

struct Row {
    n: usize,
    transfers_per_s: f64,
    capacity_per_s: f64,
    setpoint_fraction: f64,
    pose_packets_per_s: f64,
    host_us_per_packet: f64,
}

fn emulated(n: usize) -> Row {
    let clock = SimClock::new();
    let mut emu = EmulatedCrazyradio::new(DongleModel::CR2_LATEST, clock.clone(), 42);
    let timing = emu.timing();
    let mut s = Scheduler::new(SchedulerConfig {
        max_links: n,
        ..SchedulerConfig::default()
    });
    let mut cfs = Vec::new();
    for i in 1..=n as u8 {
        // History for every setpoint of the run, so delivery can be counted from it.
        let history = (RATE_HZ * SIM_SECONDS) as usize + 64;
        let cf = Arc::new(Mutex::new(Nrf51::new(
            RecordingDevice::new(history, 0),
            80,
            RateCode::R2M,
            addr(i),
        )));
        emu.add_peer(Box::new(cf.clone()), LinkModel::PERFECT);
        cfs.push(cf);
        let t = RadioTarget {
            channel: 80,
            rate: RateCode::R2M,
            address: addr(i),
        };
        s.add_link(t, link_cfg(), clock.now()).unwrap_or_default();
    }
    let Ok(mut radio) = Crazyradio::open(emu, DriverConfig::default()) else {
        return Row {
            n,
            transfers_per_s: 0.0,
            capacity_per_s: 0.0,
            setpoint_fraction: 0.0,
            pose_packets_per_s: 0.0,
            host_us_per_packet: 0.0,
        };
    };
    let start = clock.now() + Duration::from_millis(10);
    clock.set(start);
    let out0 = radio.backend().log().bulk_out;
    let period = Duration::from_micros(1_000_000 / RATE_HZ);
    let ticks = RATE_HZ * SIM_SECONDS;
    let poses: Vec<PoseItem> = (1..=n as u8)
        .map(|id| PoseItem {
            id,
            ..PoseItem::default()
        })
        .collect();
    let wall = std::time::Instant::now();
    for k in 0..ticks {
        let deadline = start + period * (k as u32 + 1);
        for i in 0..n {
            let _ = s.submit_setpoint(i, &[0x7C, 0x07, (k & 0xFF) as u8, (k >> 8) as u8]);
        }
        s.submit_poses(&poses);
        while clock.now() < deadline {
            let Some(t) = s.next(clock.now()) else {
                clock.set(deadline);
                break;
            };
            let _ = execute(&mut radio, &mut s, &t, || clock.now());
        }
    }
    let wall = wall.elapsed();
    let sim_s = (clock.now() - start).as_secs_f64();
    let transfers = radio.backend().log().bulk_out - out0;
    let delivered: usize = cfs
        .iter()
        .map(|cf| {
            cf.lock()
                .map(|c| {
                    c.device()
                        .delivered()
                        .iter()
                        .filter(|p| p.bytes().first().is_some_and(|h| h & 0xF3 == 0x70))
                        .count()
                })
                .unwrap_or(0)
        })
        .sum();
    Row {
        n,
        transfers_per_s: transfers as f64 / sim_s,
        capacity_per_s: 1e6 / (timing.bulk_out_us + timing.bulk_in_us) as f64,
        setpoint_fraction: delivered as f64 / (ticks as f64 * n as f64),
        pose_packets_per_s: s.counters().broadcast_packets as f64 / sim_s,
        host_us_per_packet: wall.as_secs_f64() * 1e6 / transfers as f64,
    }
}

/// Scheduler alone: next() + complete() with a canned ack, setpoints and poses each simulated tick.
fn scheduler_only(n: usize) -> f64 {
    let mut s = Scheduler::new(SchedulerConfig {
        max_links: n,
        ..SchedulerConfig::default()
    });
    for i in 1..=n as u8 {
        let t = RadioTarget {
            channel: 80,
            rate: RateCode::R2M,
            address: addr(i),
        };
        s.add_link(
            t,
            LinkConfig {
                safelink: false,
                ..link_cfg()
            },
            Instant::ZERO,
        )
        .unwrap_or_default();
    }
    let ack = Ack::new(
        AckStatus {
            acked: true,
            ..AckStatus::default()
        },
        None,
        &[0xF3],
    );
    let poses: Vec<PoseItem> = (1..=n as u8)
        .map(|id| PoseItem {
            id,
            ..PoseItem::default()
        })
        .collect();
    let per_tick = 7u64; // ≈ 1428 transfers/s ÷ 200 Hz
    let total = 2_000_000u64;
    let wall = std::time::Instant::now();
    let mut now = Instant::ZERO;
    for k in 0..total {
        if k % per_tick == 0 {
            for i in 0..n {
                let _ = s.submit_setpoint(i, &[0x7C, 0x07, k as u8]);
            }
            s.submit_poses(&poses);
        }
        now = now + Duration::from_micros(700);
        match s.next(now) {
            Some(Transfer::Unicast { .. }) => {
                std::hint::black_box(s.complete(now, Ok(Some(&ack))));
            }
            Some(Transfer::Broadcast { .. }) => {
                s.complete(now, Ok(None));
            }
            None => {}
        }
    }
    wall.elapsed().as_secs_f64() * 1e6 / total as f64
}

fn main() {
    println!("scheduler over emulated Crazyradio 2.0 inline, {RATE_HZ} Hz setpoints + packed poses, {SIM_SECONDS} s simulated");
    println!("| CFs | transfers/s | capacity/s | fraction | setpoints delivered | pose packets/s | host µs/packet (loop) | host µs/packet (scheduler) |");
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    for n in [1usize, 3, 10] {
        let r = emulated(n);
        let sched = scheduler_only(n);
        println!(
            "| {} | {:.0} | {:.0} | {:.3} | {:.3} | {:.0} | {:.2} | {:.3} |",
            r.n,
            r.transfers_per_s,
            r.capacity_per_s,
            r.transfers_per_s / r.capacity_per_s,
            r.setpoint_fraction,
            r.pose_packets_per_s,
            r.host_us_per_packet,
            sched
        );
    }
}
