//! The `udp://host:port` link: one CRTP packet (header plus 0-30 data bytes) per datagram, no
//! framing and no acks, as cflib's SITL/simulator driver speaks it (protocol notes §2).
//! [`UdpLink`] is one connected peer; [`UdpHub`] is every peer of a lane on one non-blocking
//! socket per address family (one empty read per poll, whatever the number of peers, and no
//! per-read mode switch), which can also queue datagrams and send them with one `sendmmsg` call
//! per family ([`UdpHub::queue`], [`UdpHub::flush`]; Linux; elsewhere one `sendto` each). This
//! is the only link-layer module that opens sockets.

use super::{Frame, MAX_FRAME_LEN};
use flocktime::Duration;
use std::cell::Cell;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

/// Largest CRTP frame on UDP: header plus 30 data bytes.
pub const MAX_UDP_FRAME: usize = 31;

/// Datagrams a [`UdpHub`] queues at most; a full queue is flushed before the next one.
pub const UDP_BATCH: usize = 64;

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
#[derive(Debug)]
pub struct UdpHub {
    v4: Option<UdpSocket>,
    v6: Option<UdpSocket>,
    peers: Vec<SocketAddr>,
    /// Peer indices ordered by address, for the lookup of a datagram's sender.
    by_addr: Vec<(SocketAddr, usize)>,
    /// Datagrams queued for the next [`UdpHub::flush`] (capacity [`UDP_BATCH`], allocated once).
    pending: Vec<Queued>,
    /// The peers' addresses in the form `sendmmsg` takes, by index.
    #[cfg(target_os = "linux")]
    raw_addrs: Vec<rustix::net::SocketAddrAny>,
}

/// One queued datagram.
#[derive(Debug, Clone, Copy)]
struct Queued {
    peer: usize,
    len: usize,
    bytes: [u8; MAX_UDP_FRAME],
}

/// What a [`UdpHub::flush`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Flushed {
    /// Datagrams handed to the kernel.
    pub sent: usize,
    /// Datagrams the kernel refused (e.g. a full socket buffer): lost, as on a lossy link.
    pub failed: usize,
    /// System calls made.
    pub calls: usize,
}

impl Default for UdpHub {
    fn default() -> Self {
        UdpHub {
            v4: None,
            v6: None,
            peers: Vec::new(),
            by_addr: Vec::new(),
            pending: Vec::with_capacity(UDP_BATCH),
            #[cfg(target_os = "linux")]
            raw_addrs: Vec::new(),
        }
    }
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
        #[cfg(target_os = "linux")]
        self.raw_addrs.push(rustix::net::SocketAddrAny::from(addr));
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

    /// Queue one CRTP frame for peer `peer`, to go out at the next [`UdpHub::flush`]. A full
    /// queue ([`UDP_BATCH`]) is flushed first; what that flush did is returned.
    pub fn queue(&mut self, peer: usize, frame: &[u8]) -> Result<Option<Flushed>, UdpError> {
        if frame.is_empty() || frame.len() > MAX_UDP_FRAME {
            return Err(UdpError::FrameLength(frame.len()));
        }
        if peer >= self.peers.len() {
            return Err(UdpError::Resolve);
        }
        let flushed = (self.pending.len() >= UDP_BATCH).then(|| self.flush());
        let mut q = Queued {
            peer,
            len: frame.len(),
            bytes: [0; MAX_UDP_FRAME],
        };
        if let Some(b) = q.bytes.get_mut(..frame.len()) {
            b.copy_from_slice(frame);
        }
        self.pending.push(q);
        Ok(flushed)
    }

    /// Datagrams queued and not yet flushed.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Send every queued datagram, in queue order per address family: one `sendmmsg` per
    /// family on Linux (more only if the kernel takes part of a batch), one `sendto` each
    /// elsewhere. Never blocks: a datagram the kernel refuses is counted in `failed` and lost.
    pub fn flush(&mut self) -> Flushed {
        let mut out = Flushed::default();
        for v6 in [false, true] {
            let socket = if v6 {
                self.v6.as_ref()
            } else {
                self.v4.as_ref()
            };
            let Some(socket) = socket else {
                continue;
            };
            let peers = &self.peers;
            let mine = self
                .pending
                .iter()
                .filter(|q| peers.get(q.peer).is_some_and(|a| a.is_ipv6() == v6));
            #[cfg(target_os = "linux")]
            let f = send_batch(socket, &self.raw_addrs, mine);
            #[cfg(not(target_os = "linux"))]
            let f = send_each(socket, peers, mine);
            out.sent += f.sent;
            out.failed += f.failed;
            out.calls += f.calls;
        }
        self.pending.clear();
        out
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

/// The queued datagrams `queued` (all of one family) on `socket`, [`UDP_BATCH`] per `sendmmsg`.
#[cfg(target_os = "linux")]
fn send_batch<'q>(
    socket: &UdpSocket,
    addrs: &[rustix::net::SocketAddrAny],
    queued: impl Iterator<Item = &'q Queued>,
) -> Flushed {
    use rustix::net::{sendmmsg, MMsgHdr, SendAncillaryBuffer, SendFlags, SocketAddrAny};
    use std::io::IoSlice;
    let mut out = Flushed::default();
    let mut queued = queued.peekable();
    // Stand-in address for the unused slots (never sent).
    let unused = SocketAddrAny::from(SocketAddr::from(([0, 0, 0, 0], 0)));
    while queued.peek().is_some() {
        let mut iovs = [IoSlice::new(&[]); UDP_BATCH];
        let mut to = [&unused; UDP_BATCH];
        let mut n = 0;
        // The slots first: when they run out, no queued datagram is taken (and lost).
        for ((iov, addr), q) in iovs.iter_mut().zip(to.iter_mut()).zip(queued.by_ref()) {
            let (Some(bytes), Some(a)) = (q.bytes.get(..q.len), addrs.get(q.peer)) else {
                out.failed += 1;
                continue;
            };
            *iov = IoSlice::new(bytes);
            *addr = a;
            n += 1;
        }
        let mut control: [SendAncillaryBuffer<'_, '_, '_>; UDP_BATCH] =
            std::array::from_fn(|_| SendAncillaryBuffer::default());
        let mut iov_of = iovs.chunks_exact(1);
        let mut addr_of = to.iter();
        let mut msgs = control
            .each_mut()
            .map(|c| match (iov_of.next(), addr_of.next()) {
                (Some(iov), Some(a)) => MMsgHdr::new_with_addr(a, iov, c),
                _ => MMsgHdr::new(&[], c),
            });
        let mut from = 0;
        while from < n {
            let Some(batch) = msgs.get_mut(from..n) else {
                break;
            };
            out.calls += 1;
            match sendmmsg(socket, batch, SendFlags::empty()) {
                Ok(0) => {
                    out.failed += n - from;
                    break;
                }
                Ok(k) => {
                    out.sent += k;
                    from += k;
                }
                Err(rustix::io::Errno::INTR) => {}
                // The kernel reports an error only for the first message of a call: that one
                // is lost, the rest go in the next call.
                Err(_) => {
                    out.failed += 1;
                    from += 1;
                }
            }
        }
    }
    out
}

/// The queued datagrams `queued` on `socket`, one `sendto` each (no `sendmmsg` here).
#[cfg(not(target_os = "linux"))]
fn send_each<'q>(
    socket: &UdpSocket,
    peers: &[SocketAddr],
    queued: impl Iterator<Item = &'q Queued>,
) -> Flushed {
    let mut out = Flushed::default();
    for q in queued {
        out.calls += 1;
        match (q.bytes.get(..q.len), peers.get(q.peer)) {
            (Some(b), Some(a)) if socket.send_to(b, a).is_ok() => out.sent += 1,
            _ => out.failed += 1,
        }
    }
    out
}
