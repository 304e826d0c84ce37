//! The UDP object-stream receiver: the only module that opens the Tracker UDP socket. Binds to a
//! configured address (loopback by default), drops and counts datagrams from anyone but the
//! configured sender, decodes with [`super::wire`] and stamps each frame with the host clock.

use super::wire::{ObjectStream, MAX_DATAGRAM_LEN};
use crate::body::MocapFrame;
use crate::source::{MocapSource, RxStats};
use crate::Error;
use flocktime::{Clock, Duration, Instant};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};

/// Default Tracker destination port.
pub const DEFAULT_PORT: u16 = 51001;

/// After this many rejected datagrams in one call, `recv_timeout` returns `Ok(None)` so a flood
/// cannot keep the caller from checking its stop flag.
const MAX_REJECTS_PER_CALL: u32 = 64;

/// Where to listen and whom to believe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpSourceConfig {
    /// Local address to bind (default `127.0.0.1:51001`; use the mocap NIC's address in the lab).
    pub bind: SocketAddr,
    /// The only IP address datagrams are accepted from (the Tracker PC); `None`: any sender
    /// (only when the config says so explicitly).
    pub sender_ip: Option<IpAddr>,
    /// If set, the only source port accepted as well.
    pub sender_port: Option<u16>,
}

impl Default for UdpSourceConfig {
    fn default() -> Self {
        UdpSourceConfig {
            bind: SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), DEFAULT_PORT),
            sender_ip: Some(IpAddr::V4(Ipv4Addr::LOCALHOST)),
            sender_port: None,
        }
    }
}

impl UdpSourceConfig {
    /// True when `from` is the configured sender.
    pub fn accepts(&self, from: SocketAddr) -> bool {
        self.sender_ip.map_or(true, |ip| ip == from.ip())
            && self.sender_port.map_or(true, |p| p == from.port())
    }
}

/// A tap called with every datagram from the accepted sender (valid or not) and its receive time;
/// used by the capture recorder.
pub type RawTap = Box<dyn FnMut(Instant, &[u8]) + Send>;

/// The Tracker UDP object stream as a [`MocapSource`].
pub struct UdpObjectSource<C: Clock> {
    socket: UdpSocket,
    cfg: UdpSourceConfig,
    clock: C,
    buf: [u8; MAX_DATAGRAM_LEN + 1],
    frame: MocapFrame,
    stats: RxStats,
    timeout: Option<Duration>,
    tap: Option<RawTap>,
}

impl<C: Clock> UdpObjectSource<C> {
    /// Bind the socket described by `cfg`; `clock` stamps receive times.
    pub fn bind(cfg: UdpSourceConfig, clock: C) -> Result<Self, Error> {
        let socket = UdpSocket::bind(cfg.bind)?;
        Ok(UdpObjectSource {
            socket,
            cfg,
            clock,
            buf: [0; MAX_DATAGRAM_LEN + 1],
            frame: MocapFrame::default(),
            stats: RxStats::default(),
            timeout: None,
            tap: None,
        })
    }

    /// The bound address (useful after binding port 0).
    pub fn local_addr(&self) -> Result<SocketAddr, Error> {
        Ok(self.socket.local_addr()?)
    }

    /// Install a raw-datagram tap (see [`RawTap`]).
    pub fn set_tap(&mut self, tap: RawTap) {
        self.tap = Some(tap);
    }

    fn set_timeout(&mut self, timeout: Duration) -> Result<(), Error> {
        let t = timeout.max(Duration::from_micros(1));
        if self.timeout != Some(t) {
            self.socket.set_read_timeout(Some(t))?;
            self.timeout = Some(t);
        }
        Ok(())
    }
}

impl<C: Clock> MocapSource for UdpObjectSource<C> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<&MocapFrame>, Error> {
        self.set_timeout(timeout)?;
        let mut rejects = 0;
        loop {
            if rejects >= MAX_REJECTS_PER_CALL {
                return Ok(None);
            }
            let (n, from) = match self.socket.recv_from(&mut self.buf) {
                Ok(r) => r,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None)
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    self.stats.io_errors += 1;
                    return Err(e.into());
                }
            };
            let rx_time = self.clock.now();
            self.stats.received += 1;
            self.stats.bytes += n as u64;
            if !self.cfg.accepts(from) {
                self.stats.bad_sender += 1;
                tracing::trace!(%from, "udp datagram from unexpected sender dropped");
                rejects += 1;
                continue;
            }
            let data = self.buf.get(..n).unwrap_or(&[]);
            if let Some(tap) = self.tap.as_mut() {
                tap(rx_time, data);
            }
            if n > MAX_DATAGRAM_LEN {
                self.stats.oversize += 1;
                rejects += 1;
                continue;
            }
            match ObjectStream::parse(data).and_then(|s| s.to_frame(rx_time, &mut self.frame)) {
                Ok(()) => {
                    self.stats.frames += 1;
                    return Ok(Some(&self.frame));
                }
                Err(e) => {
                    self.stats.count_udp(e);
                    rejects += 1;
                }
            }
        }
    }

    fn stats(&self) -> RxStats {
        self.stats
    }
}
