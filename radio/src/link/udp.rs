//! The `udp://host:port` link: one CRTP packet (header plus 0-30 data bytes) per datagram, no
//! framing and no acks, as cflib's SITL/simulator driver speaks it (protocol notes §2).
//! [`UdpLink`] is one connected peer; [`UdpHub`] is every peer of a lane on one non-blocking
//! socket per address family (one empty read per poll, whatever the number of peers, and no
//! per-read mode switch). This is the only link-layer module that opens sockets.

use super::{Frame, MAX_FRAME_LEN};
use flocktime::Duration;
use std::cell::Cell;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

/// Largest CRTP frame on UDP: header plus 30 data bytes.
pub const MAX_UDP_FRAME: usize = 31;

/// UDP link errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum UdpError {
    /// A socket call failed.
    #[error("UDP socket error: {0}")]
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
    /// The socket's blocking mode as last set (`None`: never set), so a read switches it only
    /// when it changes.
    nonblocking: Cell<Option<bool>>,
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
        Ok(UdpLink {
            socket,
            peer,
            nonblocking: Cell::new(None),
        })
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
        let nonblocking = timeout < Duration::from_millis(1);
        if self.nonblocking.get() != Some(nonblocking) {
            self.socket.set_nonblocking(nonblocking)?;
            self.nonblocking.set(Some(nonblocking));
        }
        if !nonblocking {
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

/// What [`UdpHub::recv`] read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HubRead {
    /// Nothing is waiting.
    Empty,
    /// A CRTP frame from peer `0`.
    Frame(usize, Frame),
    /// A datagram that is no CRTP frame (empty or longer than 31 bytes), from a peer; dropped.
    Malformed,
    /// A datagram from an address that is no peer; dropped.
    Foreign,
}

/// Every `udp://` peer of a lane on one unconnected, non-blocking socket per address family.
/// A peer is known by the address its datagrams come from, which is the address they are sent
/// to (a cflib SITL or `flockd world` answers from the port it listens on).
#[derive(Debug, Default)]
pub struct UdpHub {
    v4: Option<UdpSocket>,
    v6: Option<UdpSocket>,
    peers: Vec<SocketAddr>,
    /// Peer indices ordered by address, for the lookup of a datagram's sender.
    by_addr: Vec<(SocketAddr, usize)>,
}

impl UdpHub {
    /// A hub with no peers (no socket yet).
    pub fn new() -> Self {
        Self::default()
    }

    /// Add the peer "host:port" (its family's socket is bound on first use, an ephemeral port);
    /// its index is returned.
    pub fn add_peer(&mut self, peer: &str) -> Result<usize, UdpError> {
        let addr = peer.to_socket_addrs()?.next().ok_or(UdpError::Resolve)?;
        let slot = if addr.is_ipv4() {
            &mut self.v4
        } else {
            &mut self.v6
        };
        if slot.is_none() {
            let local: SocketAddr = if addr.is_ipv4() {
                SocketAddr::from(([0, 0, 0, 0], 0))
            } else {
                SocketAddr::from(([0u16; 8], 0))
            };
            let socket = UdpSocket::bind(local)?;
            socket.set_nonblocking(true)?;
            *slot = Some(socket);
        }
        let k = self.peers.len();
        self.peers.push(addr);
        let at = self.by_addr.partition_point(|(a, _)| *a < addr);
        self.by_addr.insert(at, (addr, k));
        Ok(k)
    }

    /// The peers' addresses, by index.
    pub fn peers(&self) -> &[SocketAddr] {
        &self.peers
    }

    /// The local address of the socket for `peer`'s family.
    pub fn local_addr(&self, peer: usize) -> Result<SocketAddr, UdpError> {
        let addr = self.peers.get(peer).ok_or(UdpError::Resolve)?;
        let socket = self.socket_for(addr).ok_or(UdpError::Resolve)?;
        Ok(socket.local_addr()?)
    }

    fn socket_for(&self, addr: &SocketAddr) -> Option<&UdpSocket> {
        if addr.is_ipv4() {
            self.v4.as_ref()
        } else {
            self.v6.as_ref()
        }
    }

    /// Send one CRTP frame to peer `peer` as one datagram (never blocks: a full socket buffer
    /// is an error, the datagram lost as on a lossy link).
    pub fn send(&self, peer: usize, frame: &[u8]) -> Result<(), UdpError> {
        if frame.is_empty() || frame.len() > MAX_UDP_FRAME {
            return Err(UdpError::FrameLength(frame.len()));
        }
        let addr = self.peers.get(peer).ok_or(UdpError::Resolve)?;
        let socket = self.socket_for(addr).ok_or(UdpError::Resolve)?;
        socket.send_to(frame, addr)?;
        Ok(())
    }

    /// Read one waiting datagram without blocking (IPv4 socket first).
    pub fn recv(&self) -> Result<HubRead, UdpError> {
        for socket in [self.v4.as_ref(), self.v6.as_ref()].into_iter().flatten() {
            let mut buf = [0u8; MAX_FRAME_LEN + 1];
            let (n, from) = match socket.recv_from(&mut buf) {
                Ok(r) => r,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => continue,
                // An ICMP "port unreachable" from an earlier send to a peer that is not
                // listening (yet): that peer stays silent; the others are unaffected.
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {
                    return Ok(HubRead::Empty)
                }
                Err(e) => return Err(e.into()),
            };
            let Ok(i) = self.by_addr.binary_search_by(|(a, _)| a.cmp(&from)) else {
                return Ok(HubRead::Foreign);
            };
            let k = self.by_addr.get(i).map_or(0, |e| e.1);
            return Ok(match buf.get(..n).and_then(|b| Frame::new(b).ok()) {
                Some(f) if n <= MAX_UDP_FRAME => HubRead::Frame(k, f),
                _ => HubRead::Malformed,
            });
        }
        Ok(HubRead::Empty)
    }
}
