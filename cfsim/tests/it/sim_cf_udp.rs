//! The UDP server of emulated Crazyflies on loopback (server and client both on port 0): the
//! null probe is answered, CRTP requests get their replies as datagrams to the last client,
//! log data flows as the caller steps the physics, malformed datagrams are counted.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use cfsim::udp_server::{UdpCfServer, UdpServerConfig};
use cfsim::{toc, CfConfig, EmulatedCrazyflie};
use flocktime::{Duration, Instant};
use nalgebra::Vector3;
use radio::crtp::dispatch::Downlink;
use radio::crtp::log::{LogControl, LogType, LogVar, LogVarList};
use radio::crtp::toc::{TocPort, TocReply, TocRequest};
use radio::crtp::{CrtpPacket, Message};
use radio::link::udp::UdpLink;
use std::net::{IpAddr, Ipv4Addr, UdpSocket};
use std::sync::{Arc, Mutex};

type Shared = Arc<Mutex<EmulatedCrazyflie>>;

fn setup() -> (Shared, UdpCfServer<Shared>, UdpLink) {
    let cf = Arc::new(Mutex::new(EmulatedCrazyflie::new(
        CfConfig::default(),
        Instant::ZERO,
    )));
    let server = UdpCfServer::bind(
        UdpServerConfig {
            bind_ip: IpAddr::V4(Ipv4Addr::LOCALHOST),
            base_port: 0,
        },
        vec![cf.clone()],
    )
    .unwrap();
    let addr = server.local_addrs()[0];
    assert_ne!(addr.port(), 0);
    let client = UdpLink::connect(&addr.to_string()).unwrap();
    (cf, server, client)
}

/// Pump until `done` holds (loopback delivery is immediate; this only bounds the spin).
fn pump_until(
    server: &mut UdpCfServer<Shared>,
    now: Instant,
    done: impl Fn(&UdpCfServer<Shared>) -> bool,
) {
    for _ in 0..100_000 {
        server.pump(now);
        if done(server) {
            return;
        }
        std::thread::yield_now();
    }
    panic!("server never got there: {:?}", server.stats(0));
}

/// Receive datagrams until one decodes to a message `pick` accepts.
fn recv_until<T>(client: &UdpLink, pick: impl Fn(Downlink) -> Option<T>) -> T {
    for _ in 0..100 {
        let f = client
            .recv(Duration::from_secs(2))
            .unwrap()
            .expect("a datagram");
        let p = CrtpPacket::parse(f.bytes()).unwrap();
        if let Some(t) = Downlink::decode(&p).ok().and_then(&pick) {
            return t;
        }
    }
    panic!("no matching reply");
}

#[test]
fn probe_link_source_and_toc_over_udp() {
    let (_cf, mut server, client) = setup();
    client.send(&[0xFF]).unwrap();
    pump_until(&mut server, Instant::ZERO, |s| {
        s.stats(0).unwrap().probes == 1
    });
    let f = client.recv(Duration::from_secs(2)).unwrap().unwrap();
    assert_eq!(f.bytes(), &[0xF3], "probe answer");
    assert_eq!(server.client(0), Some(client.local_addr().unwrap()));

    client.send(&[0xFD, 0x00]).unwrap();
    pump_until(&mut server, Instant::ZERO, |s| {
        s.stats(0).unwrap().rx_datagrams == 2
    });
    // The boot banner went first; then the link-source reply.
    let src = recv_until(&client, |d| match d {
        Downlink::LinkSource(s) => Some(s),
        _ => None,
    });
    assert!(src.is_crazyflie());

    let req = TocPort::Param.packet(&TocRequest::Info).unwrap();
    let mut b = [0u8; 32];
    let n = req.emit(&mut b).unwrap();
    client.send(&b[..n]).unwrap();
    pump_until(&mut server, Instant::ZERO, |s| {
        s.stats(0).unwrap().rx_datagrams == 3
    });
    let info = recv_until(&client, |d| match d {
        Downlink::Toc(TocPort::Param, TocReply::Info(i)) => Some(i),
        _ => None,
    });
    assert_eq!(usize::from(info.count), toc::PARAM_TOC.len());
}

#[test]
fn log_data_flows_as_the_owner_steps_the_physics() {
    let (cf, mut server, client) = setup();
    let z = toc::find_log("stateEstimate.z").unwrap();
    for c in [
        LogControl::CreateV2 {
            block_id: 1,
            vars: LogVarList::new(&[LogVar::toc(z, LogType::F32)]).unwrap(),
        },
        LogControl::Start {
            block_id: 1,
            period_10ms: 1,
        },
    ] {
        let mut b = [0u8; 32];
        let n = c.to_packet().unwrap().emit(&mut b).unwrap();
        client.send(&b[..n]).unwrap();
    }
    pump_until(&mut server, Instant::ZERO, |s| {
        s.stats(0).unwrap().rx_datagrams == 2
    });
    for ms in 1..=100 {
        cf.lock()
            .unwrap()
            .step(Instant::from_millis(ms), 0.001, Vector3::zeros());
    }
    let sent_before = server.stats(0).unwrap().tx_datagrams;
    server.pump(Instant::from_millis(100));
    let st = server.stats(0).unwrap();
    assert!(st.tx_datagrams - sent_before >= 10, "{st:?}");
    let mut stamps = Vec::new();
    while stamps.len() < 10 {
        let f = client.recv(Duration::from_secs(2)).unwrap().unwrap();
        if let Ok(Downlink::LogData(d)) = Downlink::decode(&CrtpPacket::parse(f.bytes()).unwrap()) {
            assert_eq!(
                d.values(&[LogType::F32]).next().unwrap().unwrap().as_f64(),
                0.0
            );
            stamps.push(d.timestamp_ms);
        }
    }
    assert_eq!(stamps, (1..=10).map(|k| k * 10).collect::<Vec<u32>>());
    assert_eq!(st.send_errors, 0);
}

#[test]
fn malformed_datagrams_are_counted_and_do_not_stop_the_server() {
    let (cf, mut server, client) = setup();
    let raw = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = server.local_addrs()[0];
    raw.send_to(&[], addr).unwrap();
    raw.send_to(&[0x3C; 40], addr).unwrap();
    raw.send_to(&[0x3C, 1, 2], addr).unwrap(); // a truncated setpoint: the CF counts it
    pump_until(&mut server, Instant::ZERO, |s| {
        s.stats(0).unwrap().rx_datagrams == 3
    });
    assert_eq!(server.stats(0).unwrap().malformed, 2);
    assert_eq!(cf.lock().unwrap().counters().rx_malformed, 1);
    // Still serving; replies now go to the last client.
    client.send(&[0xFD, 0x00]).unwrap();
    pump_until(&mut server, Instant::ZERO, |s| {
        s.stats(0).unwrap().rx_datagrams == 4
    });
    let src = recv_until(&client, |d| match d {
        Downlink::LinkSource(s) => Some(s),
        _ => None,
    });
    assert!(src.is_crazyflie());
}
