//! Issue 11 at the lane seam: a `DongleLane` whose dongle cannot broadcast (Crazyradio PA 0.53)
//! says so, refuses pose broadcasts instead of losing them, and sends the broadcast e-stop form
//! unicast and acked to every link right after the unicast form; a lane that can broadcast keeps
//! broadcasting; the dongle's resync count reaches the link report; UDP lanes report no broadcast.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::{Clock, Instant, SimClock};
use radio::dongle::*;
use radio::link::scheduler::{Scheduler, SchedulerConfig};
use radio::link::udp::UdpHub;
use radio::link::udp_lane::UdpLane;
use radio::link::{CrtpLink, DongleLane, Frame, LinkConfig, LinkError};
use std::sync::{Arc, Mutex};

type Peer = Arc<Mutex<ScriptedPeer>>;

fn addr(i: u8) -> [u8; 5] {
    [0xE7, 0xE7, 0xE7, 0xE7, i]
}

fn lane(model: DongleModel) -> (DongleLane<EmulatedCrazyradio>, Vec<Peer>, SimClock) {
    let clock = SimClock::new();
    let mut e = EmulatedCrazyradio::new(model, clock.clone(), 5);
    let peers: Vec<Peer> = (1..=2)
        .map(|i| Arc::new(Mutex::new(ScriptedPeer::new(80, RateCode::R2M, addr(i)))))
        .collect();
    for p in &peers {
        e.add_peer(Box::new(p.clone()), LinkModel::PERFECT);
    }
    let radio = Crazyradio::open(e, DriverConfig::default()).unwrap();
    let mut sched = Scheduler::new(SchedulerConfig {
        pair_broadcasts: radio.pairs_in_one_transfer(),
        poll: false,
        ..SchedulerConfig::default()
    });
    let cfg = LinkConfig {
        safelink: false,
        ..LinkConfig::default()
    };
    for i in 1..=2 {
        let t = RadioTarget {
            channel: 80,
            rate: RateCode::R2M,
            address: addr(i),
        };
        sched.add_link(t, cfg, clock.now()).unwrap();
    }
    let lane = DongleLane::new(radio, sched, Arc::new(clock.clone()));
    (lane, peers, clock)
}

fn pump(lane: &mut DongleLane<EmulatedCrazyradio>, clock: &SimClock) -> Vec<usize> {
    let mut estops = Vec::new();
    for _ in 0..100 {
        let p = lane.poll(clock.now());
        if !p.worked {
            break;
        }
        estops.extend(p.estop_sent);
    }
    estops
}

#[test]
fn r11_pa_053_lane_sends_the_broadcast_estop_unicast() {
    let (mut l, peers, clock) = lane(DongleModel::PaRelease053);
    assert!(!l.can_broadcast());
    let pose = Frame::new(&[0x6D, 0x09, 0x01]).unwrap();
    assert_eq!(l.broadcast(&[pose]), Err(LinkError::BroadcastUnsupported));
    let unicast = Frame::new(&[0x9C, 0x03]).unwrap(); // supervisor port 9
    let legacy = Frame::new(&[0x6D, 0x03]).unwrap(); // localization e-stop
    let off = Frame::new(&[0x3C, 0x00]).unwrap(); // stands for the zero-thrust setpoint
    l.emergency_stop(&[unicast], &legacy, Some(&off)).unwrap();
    let estops = pump(&mut l, &clock);
    assert_eq!(
        estops,
        vec![1, 0, 1, 0, 1, 0],
        "each link's e-stop before any follow-up, then the two follow-ups round-robin"
    );
    for p in &peers {
        let p = p.lock().unwrap();
        assert_eq!(
            p.heard,
            vec![vec![0x9C, 0x03], vec![0x6D, 0x03], vec![0x3C, 0x00]],
            "acked, in order"
        );
        assert!(p.heard_broadcast.is_empty());
    }
}

#[test]
fn r11_a_broadcasting_lane_keeps_broadcasting() {
    let (mut l, peers, clock) = lane(DongleModel::PaMaster9955);
    assert!(l.can_broadcast());
    let pose = Frame::new(&[0x6D, 0x09, 0x01]).unwrap();
    l.broadcast(&[pose]).unwrap();
    let unicast = Frame::new(&[0x9C, 0x03]).unwrap();
    let legacy = Frame::new(&[0x6D, 0x03]).unwrap();
    l.emergency_stop(&[unicast], &legacy, None).unwrap();
    pump(&mut l, &clock);
    for p in &peers {
        let p = p.lock().unwrap();
        assert_eq!(p.heard, vec![vec![0x9C, 0x03]]);
        assert_eq!(
            p.heard_broadcast,
            vec![vec![0x6D, 0x03]],
            "pose dropped by the e-stop"
        );
    }
}

#[test]
fn r11_resyncs_reach_the_link_report() {
    let (mut l, _peers, clock) = lane(DongleModel::CR2_LATEST);
    let sp = Frame::new(&[0x3C, 0, 0]).unwrap();
    l.radio_mut().backend_mut().late_reply_next();
    l.send(0, radio::link::scheduler::Class::Setpoint, &sp)
        .unwrap();
    pump(&mut l, &clock);
    l.send(0, radio::link::scheduler::Class::Setpoint, &sp)
        .unwrap();
    pump(&mut l, &clock);
    let r = l.health(1, clock.now());
    assert_eq!(r.usb_resyncs, 1);
    assert_eq!(l.radio().backend().log().late_replies, 1);
}

#[test]
fn udp_lanes_do_not_broadcast() {
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut hub = UdpHub::new();
    hub.add_peer(&sock.local_addr().unwrap().to_string())
        .unwrap();
    let lane = UdpLane::new(hub, flocktime::Duration::from_millis(250));
    assert!(!lane.can_broadcast());
    assert_eq!(lane.health(0, Instant::ZERO).usb_resyncs, 0);
}

#[test]
fn a_udp_lane_sends_what_it_queued_at_the_next_poll_or_when_dropped() {
    use radio::link::scheduler::Class;
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_nonblocking(true).unwrap();
    let mut hub = UdpHub::new();
    hub.add_peer(&sock.local_addr().unwrap().to_string())
        .unwrap();
    let mut lane = UdpLane::new(hub, flocktime::Duration::from_millis(250));
    let setpoint = Frame::new(&[0x3C, 1, 2, 3]).unwrap();
    let t = Instant::ZERO + flocktime::Duration::from_millis(1);
    // The first poll probes the silent peer and sends it at once.
    lane.poll(t);
    let mut buf = [0u8; 64];
    let recv_all = |buf: &mut [u8]| {
        let mut got = Vec::new();
        let t0 = std::time::Instant::now();
        // Loopback delivers at once; the deadline only guards a broken test machine.
        while t0.elapsed() < std::time::Duration::from_millis(200) {
            match sock.recv_from(buf) {
                Ok((n, _)) => got.push(buf[..n].to_vec()),
                Err(_) if !got.is_empty() => break,
                Err(_) => std::thread::yield_now(),
            }
        }
        got
    };
    assert_eq!(recv_all(&mut buf), vec![vec![0xFF]]);
    // A send waits for the poll (and asks for it: no idle wait while something is queued).
    lane.send(0, Class::Setpoint, &setpoint).unwrap();
    lane.send(0, Class::Setpoint, &setpoint).unwrap();
    assert!(sock.recv_from(&mut buf).is_err(), "sent before the poll");
    assert_eq!(lane.idle_wait(t), Some(flocktime::Duration::ZERO));
    lane.poll(t);
    assert_eq!(recv_all(&mut buf), vec![vec![0x3C, 1, 2, 3]; 2]);
    assert_eq!(lane.sent().0, 3);
    // What is still queued when the lane goes (its thread's last e-stop) is sent on drop.
    lane.emergency_stop(&[setpoint], &setpoint, None).unwrap();
    drop(lane);
    assert_eq!(recv_all(&mut buf).len(), 3, "the e-stop's three repeats");
}
