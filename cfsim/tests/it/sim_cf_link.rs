//! The emulated Crazyflie behind its nRF51 link layer, flown by the emulated Crazyradio and the
//! host's `radio::link::Link` under seeded loss: a setpoint stream arrives exactly once, echoes
//! come back exactly once and in order, and broadcasts (packed positions) reach the CF unacked.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use cfsim::nrf::Nrf51;
use cfsim::{CfConfig, EmulatedCrazyflie};
use flocktime::{Clock, SimClock};
use nalgebra::Vector3;
use radio::crtp::commander::RpytSetpoint;
use radio::crtp::generic::MilliVec3;
use radio::crtp::localization::{ExtPositionPacked, PackedPositionItem};
use radio::crtp::Message;
use radio::dongle::*;
use radio::link::{Link, LinkConfig, LinkState};
use std::sync::{Arc, Mutex};

const ADDR: [u8; 5] = [0xE7, 0xE7, 0xE7, 0xE7, 0x05];
const TARGET: RadioTarget = RadioTarget {
    channel: 80,
    rate: RateCode::R2M,
    address: ADDR,
};

type Cf = Arc<Mutex<Nrf51<EmulatedCrazyflie>>>;

fn setup(
    model: DongleModel,
    up_loss: f64,
    ack_loss: f64,
    seed: u64,
) -> (SimClock, Crazyradio<EmulatedCrazyradio>, Cf) {
    let clock = SimClock::new();
    let mut emu = EmulatedCrazyradio::new(model, clock.clone(), seed);
    let cfg = CfConfig {
        address: 0xE7_E7E7_E705,
        ..CfConfig::default()
    };
    let cf = EmulatedCrazyflie::new(cfg, clock.now());
    let nrf = Arc::new(Mutex::new(Nrf51::new(
        cf,
        80,
        RateCode::R2M,
        cfg.address_bytes(),
    )));
    emu.add_peer(Box::new(nrf.clone()), LinkModel::lossy(up_loss, ack_loss));
    let radio = Crazyradio::open(emu, DriverConfig::default()).unwrap();
    (clock, radio, nrf)
}

fn rpyt(seq: u32) -> Vec<u8> {
    // Thrust 0: the stream keeps the thrust unlocked without flying; roll carries the number.
    let p = RpytSetpoint {
        roll_deg: seq as f32,
        pitch_deg: 0.0,
        yaw_rate_dps: 0.0,
        thrust_pwm: 0,
    }
    .to_packet()
    .unwrap();
    let mut b = [0u8; 32];
    let n = p.emit(&mut b).unwrap();
    b[..n].to_vec()
}

fn echo(seq: u32) -> Vec<u8> {
    let b = seq.to_le_bytes();
    vec![0xFC, b[0], b[1], b[2], b[3]]
}

fn stream(model: DongleModel, up_loss: f64, ack_loss: f64, seed: u64) {
    const N: u32 = 2000;
    let (clock, mut radio, nrf) = setup(model, up_loss, ack_loss, seed);
    let mut link = Link::new(LinkConfig::default(), clock.now());
    let (mut next, mut echoes) = (0u32, Vec::new());
    let mut last = clock.now();
    let mut transactions = 0u32;
    // Every 4th uplink packet is an echo request; the rest are setpoints.
    while (next < N || echoes.len() < (N / 4) as usize) && transactions < 200_000 {
        transactions += 1;
        let data = (next < N).then(|| {
            if next % 4 == 3 {
                echo(next / 4)
            } else {
                rpyt(next)
            }
        });
        let (frame, consumed) = link.transmit(clock.now(), data.as_deref()).unwrap();
        next += u32::from(consumed);
        let r = radio.send(&TARGET, frame.bytes());
        let out = link.on_result(clock.now(), r.as_ref());
        if let Some(f) = out.downlink {
            if f.header() & 0xF3 == 0xF0 {
                echoes.push(u32::from_le_bytes(f.bytes()[1..5].try_into().unwrap()));
            }
        }
        let now = clock.now();
        let dt = (now - last).as_secs_f64();
        nrf.lock()
            .unwrap()
            .device_mut()
            .step(now, dt, Vector3::zeros());
        last = now;
    }
    assert_eq!(link.state(), LinkState::Up { safelink: true });
    let n = nrf.lock().unwrap();
    let cf = n.device();
    let setpoints = u64::from(N - N / 4);
    assert_eq!(
        cf.counters().rx_by_port[3],
        setpoints,
        "setpoints exactly once"
    );
    assert_eq!(
        cf.counters().rx_by_port[15],
        u64::from(N / 4),
        "echo requests exactly once"
    );
    assert_eq!(
        echoes,
        (0..N / 4).collect::<Vec<_>>(),
        "echo replies exactly once, in order"
    );
    assert!(
        n.counters().duplicates > 0,
        "loss exercised: {:?}",
        n.counters()
    );
    assert!(n.counters().downlink_resent > 0, "{:?}", n.counters());
    assert_eq!(cf.counters().tx_dropped, 0);
    assert!(!cf.firmware().thrust_locked());
    eprintln!(
        "{model:?} {up_loss}/{ack_loss}: {transactions} transactions, {:?}",
        n.counters()
    );
}

#[test]
fn setpoint_stream_exactly_once_under_seeded_loss() {
    stream(DongleModel::CR2_LATEST, 0.3, 0.3, 11);
}

#[test]
fn setpoint_stream_exactly_once_on_the_pa_with_heavy_ack_loss() {
    stream(DongleModel::PaRelease053, 0.1, 0.5, 12);
}

#[test]
fn broadcast_packed_positions_reach_the_cf_unacked() {
    let (clock, mut radio, nrf) = setup(DongleModel::CR2_LATEST, 0.0, 0.0, 13);
    let items = [
        PackedPositionItem {
            id: 4,
            pos_mm: MilliVec3::from_si(0.0, 0.0, 1.0),
        },
        PackedPositionItem {
            id: 5,
            pos_mm: MilliVec3::from_si(0.25, -0.5, 1.25),
        },
    ];
    let p = ExtPositionPacked::new(&items).unwrap().to_packet().unwrap();
    let mut buf = [0u8; 32];
    let len = p.emit(&mut buf).unwrap();
    radio
        .send_no_ack(&RadioTarget::broadcast(80, RateCode::R2M), &buf[..len])
        .unwrap();
    let n = nrf.lock().unwrap();
    assert_eq!(n.counters().broadcasts, 1);
    assert_eq!(n.counters().acks, 0);
    let (t, pos) = n.device().firmware().last_ext_pos().unwrap();
    assert!(t <= clock.now());
    assert!((pos - Vector3::new(0.25, -0.5, 1.25)).norm() < 1e-6);
}
