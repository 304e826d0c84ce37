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
