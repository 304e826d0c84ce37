//! Regression (issue 7): a `udp://` Crazyflie streamed setpoints faster than the 10 ms poll period
//! was never polled — UDP has no acks, so only poll replies prove the link alive — and its link was
//! declared lost 250 ms after take-off (found flying `flockd sim --realtime` at 200 Hz).
//! Simulated time, real loopback sockets bound to port 0.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flockd::control::Command;
use flockd::runtime::radio::RadioCore;
use flockd::runtime::wires::Wiring;
use flockd::sim::cf::{CfConfig, EmulatedCrazyflie};
use flockd::sim::udp_server::{UdpCfServer, UdpServerConfig};
use flockd_core::station::uplink::setpoint_frame;
use flockd_core::station::RadioBatch;
use flocktime::{Clock, Duration, Instant, SimClock};
use radio::crtp::ProtocolVersion;
use radio::link::udp::UdpHub;
use radio::link::udp_lane::UdpLane;
use std::net::{IpAddr, Ipv4Addr};
use std::sync::{Arc, Mutex};

#[test]
fn r7_udp_link_stays_up_under_a_200_hz_setpoint_stream() {
    let cf = Arc::new(Mutex::new(EmulatedCrazyflie::new(
        CfConfig::default(),
        Instant::ZERO,
    )));
    let mut server = UdpCfServer::bind(
        UdpServerConfig {
            bind_ip: IpAddr::V4(Ipv4Addr::LOCALHOST),
            base_port: 0,
        },
        vec![cf],
    )
    .unwrap();
    let addr = server.local_addrs()[0];
    let mut hub = UdpHub::new();
    hub.add_peer(&addr.to_string()).unwrap();
    let wiring = Wiring::new(&[1]);
    let ports = wiring.radio(0).unwrap();
    let lane = UdpLane::new(hub, Duration::from_millis(250));
    let mut core = RadioCore::new(0, lane, vec!["cf1".into()]).unwrap();
    let clock = SimClock::new();
    let mut batch = RadioBatch::with_links(1);
    let frame = setpoint_frame(&Command::OFF, ProtocolVersion::LATEST).unwrap();
    let mut lost_at = None;
    // 2 s of a setpoint every 5 ms tick.
    for k in 0..400u32 {
        let now = Instant::ZERO + Duration::from_millis(5) * k;
        clock.set(now);
        batch.setpoints[0] = Some(frame);
        batch.created = now;
        ports.batch.publish(&batch);
        while core.service(clock.now(), &ports) {}
        server.pump(clock.now());
        // Let the replies that the pump just sent be read on the next service.
        while core.service(clock.now(), &ports) {}
        let l = ports.links.get()[0];
        if k > 20 && !l.link_ok && lost_at.is_none() {
            lost_at = Some(k);
        }
    }
    assert_eq!(lost_at, None, "udp link declared lost at tick {lost_at:?}");
    assert!(ports.links.get()[0].connected);
}
