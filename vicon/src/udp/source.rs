//! The UDP object-stream receiver: the only module that opens the Tracker UDP socket. Binds to a
//! configured address (loopback by default), drops and counts datagrams from anyone but the
//! configured sender, stamps each with the host clock and hands it to [`super::ingest`]
//! (decode what can be kept, judge it against the established stream, merge a frame's parts).

use super::ingest::UdpIngest;
use super::wire::MAX_DATAGRAM_LEN;
use crate::body::{BodyName, MocapFrame};
use crate::integrity::GuardConfig;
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
    /// Stream-integrity settings.
    pub guard: GuardConfig,
}

impl Default for UdpSourceConfig {
    fn default() -> Self {
        UdpSourceConfig {
            bind: SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), DEFAULT_PORT),
            sender_ip: Some(IpAddr::V4(Ipv4Addr::LOCALHOST)),
            sender_port: None,
            guard: GuardConfig::default(),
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
    /// Boxed: it holds several frame buffers.
    ingest: Box<UdpIngest>,
    frame: MocapFrame,
    stats: RxStats,
    timeout: Option<Duration>,
    tap: Option<RawTap>,
    /// When a datagram from an unexpected sender was last logged at WARN.
    bad_sender_logged: Option<Instant>,
}

/// A datagram from an unexpected sender is logged (with its address) at most this often.
const BAD_SENDER_LOG_EVERY: Duration = Duration::from_secs(5);

impl<C: Clock> UdpObjectSource<C> {
    /// Bind the socket described by `cfg`; `clock` stamps receive times.
    pub fn bind(cfg: UdpSourceConfig, clock: C) -> Result<Self, Error> {
        let socket = UdpSocket::bind(cfg.bind)?;
        Ok(UdpObjectSource {
            socket,
            cfg,
            clock,
            buf: [0; MAX_DATAGRAM_LEN + 1],
            ingest: Box::new(UdpIngest::new(cfg.guard, &[])),
            frame: MocapFrame::default(),
            stats: RxStats::default(),
            timeout: None,
            tap: None,
            bad_sender_logged: None,
        })
    }

    /// The bodies a frame is complete with (the daemon's UAVs): a frame split over several
    /// datagrams is handed on as soon as all of them are in. Call before the first receive.
    pub fn set_expected_bodies(&mut self, names: &[BodyName]) {
        *self.ingest = UdpIngest::new(self.cfg.guard, names);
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
        // Whole milliseconds (rounded up): the timeout then rarely changes between calls, and
        // each change is a syscall.
        let ms = u64::try_from(timeout.as_micros().div_ceil(1000)).unwrap_or(u64::MAX);
        let t = Duration::from_millis(ms.max(1));
        if self.timeout != Some(t) {
            self.socket.set_read_timeout(Some(t))?;
            self.timeout = Some(t);
        }
        Ok(())
    }
}

impl<C: Clock> MocapSource for UdpObjectSource<C> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<&MocapFrame>, Error> {
        let give_up = self.clock.now() + timeout;
        let mut rejects = 0;
        loop {
            let now = self.clock.now();
            if let Some(f) = self.ingest.pop(None, &mut self.stats) {
                self.frame = *f;
                return Ok(Some(&self.frame));
            }
            if rejects >= MAX_REJECTS_PER_CALL {
                return Ok(None);
            }
            if now >= give_up {
                // Datagrams kept coming without completing a frame: give the caller its turn
                // (it checks its stop flag), handing on what is due.
                if let Some(f) = self.ingest.pop(Some(now), &mut self.stats) {
                    self.frame = *f;
                    return Ok(Some(&self.frame));
                }
                return Ok(None);
            }
            let until = self.ingest.deadline().map_or(give_up, |d| d.min(give_up));
            self.set_timeout(until.saturating_duration_since(now))?;
            let (n, from) = match self.socket.recv_from(&mut self.buf) {
                Ok(r) => r,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    // Nothing pending: now an open frame whose parts stopped may go on.
                    let now = self.clock.now();
                    if let Some(f) = self.ingest.pop(Some(now), &mut self.stats) {
                        self.frame = *f;
                        return Ok(Some(&self.frame));
                    }
                    if now >= give_up {
                        return Ok(None);
                    }
                    continue;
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
                let due = self.bad_sender_logged.map_or(true, |t| {
                    rx_time.saturating_duration_since(t) >= BAD_SENDER_LOG_EVERY
                });
                if due {
                    // mocap.md §5: log the source of rejected datagrams (rate-limited).
                    tracing::warn!(%from, bad_sender = self.stats.bad_sender, "mocap datagram from a sender that is not the configured Vicon host: dropped");
                    self.bad_sender_logged = Some(rx_time);
                }
                rejects += 1;
                continue;
            }
            let data = self.buf.get(..n).unwrap_or(&[]);
            if let Some(tap) = self.tap.as_mut() {
                tap(rx_time, data);
            }
            if !self.ingest.push(from, rx_time, data, &mut self.stats) {
                rejects += 1;
            }
        }
    }

    fn stats(&self) -> RxStats {
        self.stats
    }
}
