//! The `udp://` link over real loopback sockets (port 0): one CRTP packet per datagram both ways.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::Duration;
use radio::link::udp::{Flushed, HubRead, UdpError, UdpHub, UdpLink};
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

#[test]
fn a_hub_serves_many_peers_on_one_socket_and_tells_them_apart_by_sender() {
    let sims: Vec<UdpSocket> = (0..3)
        .map(|_| UdpSocket::bind("127.0.0.1:0").unwrap())
        .collect();
    let mut hub = UdpHub::new();
    for (k, s) in sims.iter().enumerate() {
        assert_eq!(
            hub.add_peer(&s.local_addr().unwrap().to_string()).unwrap(),
            k
        );
        s.set_read_timeout(Some(std::time::Duration::from_secs(2)))
            .unwrap();
    }
    // Uplink: each peer gets its own datagrams, all from the hub's one local address.
    hub.send(2, &[0x7C, 2]).unwrap();
    hub.send(0, &[0x7C, 0]).unwrap();
    let mut buf = [0u8; 64];
    let (n, from2) = sims[2].recv_from(&mut buf).unwrap();
    assert_eq!(&buf[..n], &[0x7C, 2]);
    let (n, from0) = sims[0].recv_from(&mut buf).unwrap();
    assert_eq!(&buf[..n], &[0x7C, 0]);
    assert_eq!(from0, from2);
    assert_eq!(from0.port(), hub.local_addr(0).unwrap().port());
    // Downlink: the sender says which peer; empty and oversized datagrams and strangers are
    // dropped, and an empty socket reads as Empty (non-blocking, no wait).
    sims[1].send_to(&[0x00, b'h'], from0).unwrap();
    sims[0].send_to(&[], from0).unwrap();
    sims[2].send_to(&[0x3C; 40], from0).unwrap();
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    stranger.send_to(&[0x00, b'x'], from0).unwrap();
    let mut reads = Vec::new();
    let t0 = std::time::Instant::now();
    while reads.len() < 4 && t0.elapsed() < std::time::Duration::from_secs(2) {
        match hub.recv().unwrap() {
            HubRead::Empty => std::thread::yield_now(),
            r => reads.push(r),
        }
    }
    assert_eq!(reads.len(), 4, "{reads:?}");
    assert!(matches!(reads[0], HubRead::Frame(1, f) if f.bytes() == [0x00, b'h']));
    assert_eq!(reads[1], HubRead::Malformed);
    assert_eq!(reads[2], HubRead::Malformed);
    assert_eq!(reads[3], HubRead::Foreign);
    assert_eq!(hub.recv().unwrap(), HubRead::Empty);
    // Frame limits as for one link; an unknown peer index is refused.
    assert_eq!(hub.send(0, &[0; 32]), Err(UdpError::FrameLength(32)));
    assert!(hub.send(3, &[0xFF]).is_err());
    assert!(hub.add_peer("127.0.0.1").is_err(), "no port");
}

#[test]
fn queued_datagrams_go_out_in_one_batch_per_family_in_order() {
    use radio::link::udp::UDP_BATCH;
    let v4: Vec<UdpSocket> = (0..2)
        .map(|_| UdpSocket::bind("127.0.0.1:0").unwrap())
        .collect();
    // IPv6 loopback may be missing on a CI machine: then only IPv4 is checked.
    let v6 = UdpSocket::bind("[::1]:0").ok();
    let mut hub = UdpHub::new();
    for s in v4.iter().chain(v6.iter()) {
        hub.add_peer(&s.local_addr().unwrap().to_string()).unwrap();
        s.set_read_timeout(Some(std::time::Duration::from_secs(2)))
            .unwrap();
    }
    let peers = hub.peers().len();
    // 10 datagrams per peer, interleaved: one flush, one sendmmsg per family (Linux).
    for i in 0..10u8 {
        for p in 0..peers {
            assert_eq!(hub.queue(p, &[0x7C, p as u8, i]).unwrap(), None);
        }
    }
    assert_eq!(hub.pending(), 10 * peers);
    let f = hub.flush();
    assert_eq!(hub.pending(), 0);
    assert_eq!((f.sent, f.failed), (10 * peers, 0));
    if cfg!(target_os = "linux") {
        assert_eq!(f.calls, if v6.is_some() { 2 } else { 1 });
    }
    let mut buf = [0u8; 64];
    for (p, s) in v4.iter().chain(v6.iter()).enumerate() {
        for i in 0..10u8 {
            let (n, _) = s.recv_from(&mut buf).unwrap();
            assert_eq!(&buf[..n], &[0x7C, p as u8, i], "peer {p} datagram {i}");
        }
    }
    // A full queue is flushed before the next datagram: nothing is dropped.
    let mut flushed = Flushed::default();
    for i in 0..(UDP_BATCH + 5) {
        if let Some(f) = hub.queue(0, &[0x7C, (i % 251) as u8]).unwrap() {
            flushed = f;
        }
    }
    assert_eq!(flushed.sent, UDP_BATCH);
    assert_eq!(hub.pending(), 5);
    assert_eq!(hub.flush().sent, 5);
    for i in 0..(UDP_BATCH + 5) {
        let (n, _) = v4[0].recv_from(&mut buf).unwrap();
        assert_eq!(&buf[..n], &[0x7C, (i % 251) as u8]);
    }
    // Bad frames and unknown peers are refused at the queue; an empty flush sends nothing.
    assert_eq!(hub.queue(0, &[0; 32]), Err(UdpError::FrameLength(32)));
    assert_eq!(hub.queue(0, &[]), Err(UdpError::FrameLength(0)));
    assert!(hub.queue(peers, &[0xFF]).is_err());
    assert_eq!(hub.flush(), Flushed::default());
}
