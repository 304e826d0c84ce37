//! The `udp://` link over real loopback sockets (port 0): one CRTP packet per datagram both ways.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::Duration;
use radio::link::udp::{UdpError, UdpLink};
use std::net::UdpSocket;

#[test]
fn one_crtp_packet_per_datagram() {
    let sim = UdpSocket::bind("127.0.0.1:0").unwrap();
    sim.set_read_timeout(Some(std::time::Duration::from_secs(2)))
        .unwrap();
    let link = UdpLink::connect(&sim.local_addr().unwrap().to_string()).unwrap();
    // Uplink: the cflib-style probe and a setpoint arrive as separate datagrams, unframed.
    link.send(&[0xFF]).unwrap();
    link.send(&[0x7C, 0x07, 1, 2, 3]).unwrap();
    let mut buf = [0u8; 64];
    let (n, from) = sim.recv_from(&mut buf).unwrap();
    assert_eq!(&buf[..n], &[0xFF]);
    let (n, _) = sim.recv_from(&mut buf).unwrap();
    assert_eq!(&buf[..n], &[0x7C, 0x07, 1, 2, 3]);
    assert_eq!(from, link.local_addr().unwrap());
    // Downlink: a console packet, then an empty datagram (skipped), then nothing (timeout).
    sim.send_to(&[0x00, b'o', b'k'], from).unwrap();
    let f = link.recv(Duration::from_secs(2)).unwrap().unwrap();
    assert_eq!(f.bytes(), &[0x00, b'o', b'k']);
    sim.send_to(&[], from).unwrap();
    assert_eq!(link.recv(Duration::from_secs(2)).unwrap(), None);
    assert_eq!(link.recv(Duration::from_millis(1)).unwrap(), None);
    // Frame limits: header + 30 data bytes at most.
    assert_eq!(link.send(&[0; 32]), Err(UdpError::FrameLength(32)));
    assert_eq!(link.send(&[]), Err(UdpError::FrameLength(0)));
    assert!(link.send(&[0x3C; 31]).is_ok());
    assert!(UdpLink::connect("127.0.0.1").is_err(), "no port");
}
