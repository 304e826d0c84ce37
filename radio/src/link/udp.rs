//! The `udp://host:port` link: one CRTP packet (header plus 0-30 data bytes) per datagram, no
//! framing and no acks, as cflib's SITL/simulator driver speaks it (protocol notes §2). This is
//! the only link-layer module that opens sockets.

use super::{Frame, MAX_FRAME_LEN};
use flocktime::Duration;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

/// Largest CRTP frame on UDP: header plus 30 data bytes.
pub const MAX_UDP_FRAME: usize = 31;

/// UDP link errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum UdpError {
    /// A socket call failed.
    #[error("UDP socket error: {0:?}")]
    Io(std::io::ErrorKind),
    /// `host:port` did not resolve.
    #[error("cannot resolve the UDP peer address")]
    Resolve,
    /// A frame must hold 1-31 bytes.
    #[error("CRTP frame of {0} bytes does not fit a UDP link frame (1-31)")]
    FrameLength(usize),
}

impl From<std::io::Error> for UdpError {
    fn from(e: std::io::Error) -> Self {
        UdpError::Io(e.kind())
    }
}

/// A connected UDP CRTP link.
#[derive(Debug)]
pub struct UdpLink {
    socket: UdpSocket,
    peer: SocketAddr,
}

impl UdpLink {
    /// Bind an ephemeral local port of the peer's family and connect to `peer` ("host:port").
    pub fn connect(peer: &str) -> Result<Self, UdpError> {
        let peer = peer.to_socket_addrs()?.next().ok_or(UdpError::Resolve)?;
        let local: SocketAddr = if peer.is_ipv4() {
            SocketAddr::from(([0, 0, 0, 0], 0))
        } else {
            SocketAddr::from(([0u16; 8], 0))
        };
        let socket = UdpSocket::bind(local)?;
        socket.connect(peer)?;
        Ok(UdpLink { socket, peer })
    }

    /// The peer address.
    pub fn peer(&self) -> SocketAddr {
        self.peer
    }

    /// The local address.
    pub fn local_addr(&self) -> Result<SocketAddr, UdpError> {
        Ok(self.socket.local_addr()?)
    }

    /// Send one CRTP frame as one datagram.
    pub fn send(&self, frame: &[u8]) -> Result<(), UdpError> {
        if frame.is_empty() || frame.len() > MAX_UDP_FRAME {
            return Err(UdpError::FrameLength(frame.len()));
        }
        self.socket.send(frame)?;
        Ok(())
    }

    /// Wait up to `timeout` for one datagram (under 1 ms: do not wait at all); `Ok(None)` on
    /// timeout. Empty or oversized
    /// datagrams are skipped (returned as `None`).
    pub fn recv(&self, timeout: Duration) -> Result<Option<Frame>, UdpError> {
        // The OS rounds a socket read timeout up to a scheduler tick (ms), so a short timeout is
        // a non-blocking read instead: draining an empty socket must not cost milliseconds.
        if timeout < Duration::from_millis(1) {
            self.socket.set_nonblocking(true)?;
        } else {
            self.socket.set_nonblocking(false)?;
            self.socket.set_read_timeout(Some(timeout))?;
        }
        let mut buf = [0u8; MAX_FRAME_LEN + 1];
        match self.socket.recv(&mut buf) {
            Ok(n) if (1..=MAX_UDP_FRAME).contains(&n) => {
                Ok(buf.get(..n).and_then(|b| Frame::new(b).ok()))
            }
            Ok(_) => Ok(None),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(e.into()),
        }
    }
}

/// How often a [`UdpLane`] sends each peer a null packet, so a peer that answers polls shows
/// life (setpoints get no answer over UDP: there are no acks).
pub const UDP_POLL_PERIOD: Duration = Duration::from_millis(10);

/// How many times an emergency stop is sent to each peer (UDP has no acks).
pub const UDP_ESTOP_REPEATS: usize = 3;

/// `udp://` peers as a radio lane (`super::lane::CrtpLink`): sends go out as datagrams at once
/// (there is nothing to schedule without acks), a broadcast goes to every peer (UDP has no
/// broadcast address), each poll sends the null packets that are due and takes at most one
/// datagram; a peer is lost after `link_lost_after` without any datagram from it.
#[derive(Debug)]
pub struct UdpLane {
    peers: Vec<UdpLink>,
    last_rx: Vec<Option<flocktime::Instant>>,
    last_poll: Vec<Option<flocktime::Instant>>,
    next_rx: usize,
    link_lost_after: Duration,
    send_errors: u64,
}

impl UdpLane {
    /// A lane over `peers`.
    pub fn new(peers: Vec<UdpLink>, link_lost_after: Duration) -> Self {
        let n = peers.len();
        UdpLane {
            peers,
            last_rx: vec![None; n],
            last_poll: vec![None; n],
            next_rx: 0,
            link_lost_after,
            send_errors: 0,
        }
    }

    /// The peers.
    pub fn peers(&self) -> &[UdpLink] {
        &self.peers
    }

    /// Datagrams that could not be sent (they show up as a silent link).
    pub fn send_errors(&self) -> u64 {
        self.send_errors
    }

    fn send_to(&mut self, link: usize, frame: &[u8]) -> Result<(), super::LinkError> {
        let p = self
            .peers
            .get(link)
            .ok_or(super::LinkError::NoSuchLink(link))?;
        if p.send(frame).is_err() {
            self.send_errors += 1;
        }
        Ok(())
    }
}

impl super::lane::CrtpLink for UdpLane {
    fn links(&self) -> usize {
        self.peers.len()
    }

    fn send(
        &mut self,
        link: usize,
        _class: super::scheduler::Class,
        frame: &Frame,
    ) -> Result<(), super::LinkError> {
        self.send_to(link, frame.bytes())
    }

    fn broadcast(&mut self, frames: &[Frame]) -> Result<(), super::LinkError> {
        for k in 0..self.peers.len() {
            for f in frames {
                self.send_to(k, f.bytes())?;
            }
        }
        Ok(())
    }

    fn emergency_stop(
        &mut self,
        unicast: &Frame,
        broadcast: &Frame,
    ) -> Result<(), super::LinkError> {
        for _ in 0..UDP_ESTOP_REPEATS {
            for k in 0..self.peers.len() {
                // Both forms: the peer's protocol version may not be known.
                self.send_to(k, unicast.bytes())?;
                self.send_to(k, broadcast.bytes())?;
            }
        }
        Ok(())
    }

    fn poll(&mut self, now: flocktime::Instant) -> super::lane::Polled {
        let mut out = super::lane::Polled::default();
        for (k, p) in self.peers.iter().enumerate() {
            let due = self
                .last_poll
                .get(k)
                .copied()
                .flatten()
                .map_or(true, |t| now - t >= UDP_POLL_PERIOD);
            if due {
                if p.send(&[0xFF]).is_ok() {
                    out.worked = true;
                } else {
                    self.send_errors += 1;
                }
                if let Some(t) = self.last_poll.get_mut(k) {
                    *t = Some(now);
                }
            }
        }
        let n = self.peers.len();
        for step in 0..n {
            let k = (self.next_rx + step) % n;
            let Some(p) = self.peers.get(k) else { continue };
            match p.recv(Duration::ZERO) {
                Ok(Some(f)) => {
                    if let Some(t) = self.last_rx.get_mut(k) {
                        *t = Some(now);
                    }
                    self.next_rx = (k + 1) % n;
                    out.worked = true;
                    out.downlink = Some((k, f));
                    return out;
                }
                Ok(None) => {}
                Err(e) => out.error = Some(super::lane::LaneError::Udp(e)),
            }
        }
        out
    }

    fn health(&self, link: usize, now: flocktime::Instant) -> super::lane::LinkReport {
        let rx = self.last_rx.get(link).copied().flatten();
        let alive = rx.is_some_and(|t| now - t < self.link_lost_after);
        super::lane::LinkReport {
            up: rx.is_some(),
            lost: !alive,
            quality: if alive { 1.0 } else { 0.0 },
            rssi_dbm: None,
        }
    }

    fn alive(&self) -> bool {
        true
    }
}
