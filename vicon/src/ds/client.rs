//! The DataStream TCP client: the only module that opens the DataStream socket. Connects to a
//! configured server address, does the ObjectEnums handshake, asks for ServerPush (falls back to
//! ClientPull when no frame comes), reframes the byte stream, and reconnects with [`Backoff`].

use super::backoff::Backoff;
use super::state::{DsState, PacketKind};
use super::wire::{item, split_packet, DsError, Split, Writer, MAX_PACKET_LEN, PACKET_HEADER_LEN};
use crate::body::MocapFrame;
use crate::source::{MocapSource, RxStats};
use crate::udp::source::RawTap;
use crate::Error;
use flocktime::{Clock, Duration, Instant};
use std::io::{Read, Write};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpStream};

/// Default DataStream port.
pub const DEFAULT_PORT: u16 = 801;

/// The item types flockd asks for (intersected with the server's offer).
pub const WANTED: [u32; 7] = [
    item::STREAM_INFO,
    item::SUBJECT_INFO,
    item::FRAME_INFO,
    item::GLOBAL_SEGMENTS,
    item::LATENCY_INFO,
    item::APPLICATION_INFO,
    item::CONTENTS,
];

/// How frames are requested.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamMode {
    /// Ask once for ServerPush; if no frame arrives within the fallback time, use ClientPull.
    PushWithPullFallback,
    /// Request every frame (ClientPull).
    ClientPull,
}

/// DataStream client settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DataStreamConfig {
    /// Server address (an IP, not a name; default `127.0.0.1:801`).
    pub server: SocketAddr,
    /// Request mode.
    pub mode: StreamMode,
    /// In push mode, switch to ClientPull when no frame arrived this long after the request.
    pub pull_fallback_after: Duration,
    /// TCP connect and handshake timeout.
    pub connect_timeout: Duration,
    /// First reconnect delay.
    pub backoff_initial: Duration,
    /// Largest reconnect delay.
    pub backoff_max: Duration,
}

impl Default for DataStreamConfig {
    fn default() -> Self {
        DataStreamConfig {
            server: SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), DEFAULT_PORT),
            mode: StreamMode::PushWithPullFallback,
            pull_fallback_after: Duration::from_millis(500),
            connect_timeout: Duration::from_secs(2),
            backoff_initial: Duration::from_millis(100),
            backoff_max: Duration::from_secs(5),
        }
    }
}

struct Conn {
    stream: TcpStream,
    pulling: bool,
    requested_at: Instant,
    frames: u64,
}

/// The DataStream protocol as a [`MocapSource`].
pub struct DataStreamSource<C: Clock> {
    cfg: DataStreamConfig,
    clock: C,
    conn: Option<Conn>,
    backoff: Backoff,
    state: DsState,
    buf: Vec<u8>,
    start: usize,
    end: usize,
    tx: Vec<u8>,
    frame: MocapFrame,
    stats: RxStats,
    tap: Option<RawTap>,
    read_timeout: Option<Duration>,
}

fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

impl<C: Clock> DataStreamSource<C> {
    /// A client for `cfg.server`; connects lazily on the first `recv_timeout`.
    pub fn new(cfg: DataStreamConfig, clock: C) -> Self {
        DataStreamSource {
            cfg,
            clock,
            conn: None,
            backoff: Backoff::new(cfg.backoff_initial, cfg.backoff_max),
            state: DsState::new(),
            buf: vec![0; 64 * 1024],
            start: 0,
            end: 0,
            tx: Vec::with_capacity(256),
            frame: MocapFrame::default(),
            stats: RxStats::default(),
            tap: None,
            read_timeout: None,
        }
    }

    /// Install a raw-packet tap (called with each whole packet, header included).
    pub fn set_tap(&mut self, tap: RawTap) {
        self.tap = Some(tap);
    }

    /// True while connected.
    pub fn is_connected(&self) -> bool {
        self.conn.is_some()
    }

    /// True when the current connection fell back to ClientPull.
    pub fn is_pulling(&self) -> bool {
        self.conn.as_ref().is_some_and(|c| c.pulling)
    }

    fn drop_conn(&mut self) {
        if self.conn.take().is_some() {
            self.stats.disconnects += 1;
        }
        self.backoff.on_failure(self.clock.now());
        self.start = 0;
        self.end = 0;
        self.read_timeout = None;
    }

    fn send_request(&mut self, pull: bool) -> Result<(), Error> {
        let Some(conn) = self.conn.as_mut() else {
            return Ok(());
        };
        let mut w = Writer::packet(&mut self.tx);
        w.request_frame(!pull);
        conn.stream.write_all(w.finish())?;
        conn.requested_at = self.clock.now();
        Ok(())
    }

    /// Read until one whole packet is buffered or the read times out. `Ok(None)` on timeout.
    fn next_packet(&mut self, timeout: Duration) -> Result<Option<(usize, usize)>, Error> {
        loop {
            let avail = self.buf.get(self.start..self.end).unwrap_or(&[]);
            let need = match split_packet(avail) {
                Ok(Split::Packet { consumed, .. }) => return Ok(Some((self.start, consumed))),
                Ok(Split::Incomplete { need }) => need,
                Err(e) => return Err(e.into()),
            };
            if self.start > 0 && (self.start + need > self.buf.len() || self.start == self.end) {
                self.buf.copy_within(self.start..self.end, 0);
                self.end -= self.start;
                self.start = 0;
            }
            if need > self.buf.len() {
                self.buf
                    .resize(need.min(MAX_PACKET_LEN + PACKET_HEADER_LEN), 0);
            }
            let Some(conn) = self.conn.as_mut() else {
                return Ok(None);
            };
            let t = timeout.max(Duration::from_millis(1));
            if self.read_timeout != Some(t) {
                conn.stream.set_read_timeout(Some(t))?;
                self.read_timeout = Some(t);
            }
            let space = self.buf.get_mut(self.end..).unwrap_or(&mut []);
            match conn.stream.read(space) {
                Ok(0) => return Err(Error::Closed),
                Ok(n) => {
                    self.end += n;
                    self.stats.bytes += n as u64;
                }
                Err(e) if is_timeout(&e) => return Ok(None),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
        }
    }

    fn connect(&mut self) -> Result<(), Error> {
        let stream = TcpStream::connect_timeout(&self.cfg.server, self.cfg.connect_timeout)?;
        stream.set_nodelay(true)?;
        self.state = DsState::new();
        self.start = 0;
        self.end = 0;
        self.read_timeout = None;
        let now = self.clock.now();
        self.conn = Some(Conn {
            stream,
            pulling: self.cfg.mode == StreamMode::ClientPull,
            requested_at: now,
            frames: 0,
        });
        // Handshake: the server's first packet must carry ObjectEnums.
        let Some((at, len)) = self.next_packet(self.cfg.connect_timeout)? else {
            return Err(DsError::Sequence.into());
        };
        let kind = self.digest(at, len)?;
        if kind != PacketKind::ObjectEnums {
            return Err(DsError::Sequence.into());
        }
        let mut want = [0u32; WANTED.len()];
        let mut n = 0;
        for t in WANTED {
            if self.state.offered().contains(&t) {
                if let Some(slot) = want.get_mut(n) {
                    *slot = t;
                    n += 1;
                }
            }
        }
        let want = want.get_mut(..n).unwrap_or(&mut []);
        want.sort_unstable();
        let mut w = Writer::packet(&mut self.tx);
        w.object_enums(want);
        if let Some(c) = self.conn.as_mut() {
            c.stream.write_all(w.finish())?;
        }
        let pull = self.cfg.mode == StreamMode::ClientPull;
        self.send_request(pull)?;
        self.stats.connects += 1;
        self.backoff.on_success();
        tracing::info!(server = %self.cfg.server, "DataStream connected");
        Ok(())
    }

    /// Decode the packet at `buf[at..at + len]` and consume it.
    fn digest(&mut self, at: usize, len: usize) -> Result<PacketKind, Error> {
        let now = self.clock.now();
        let pkt = self.buf.get(at..at + len).unwrap_or(&[]);
        self.start = at + len;
        self.stats.received += 1;
        if let Some(tap) = self.tap.as_mut() {
            tap(now, pkt);
        }
        let body = pkt.get(PACKET_HEADER_LEN..).unwrap_or(&[]);
        match self
            .state
            .on_packet(body, now, &mut self.frame, &mut self.stats)
        {
            Ok(k) => Ok(k),
            Err(DsError::YUp) => Err(Error::YUpServer),
            Err(e) => Err(e.into()),
        }
    }

    fn count(&mut self, e: &Error) {
        match e {
            Error::Ds(d) => self.stats.count_ds(*d),
            Error::YUpServer => self.stats.count_ds(DsError::YUp),
            Error::Io(_) => self.stats.io_errors += 1,
            _ => {}
        }
    }

    fn poll_once(&mut self, deadline: Instant) -> Result<Option<()>, Error> {
        let now = self.clock.now();
        if self.conn.is_none() {
            if !self.backoff.ready(now) {
                self.clock
                    .sleep_until(self.backoff.next_attempt().min(deadline));
                if !self.backoff.ready(self.clock.now()) {
                    return Ok(None);
                }
            }
            self.connect()?;
        }
        let mut remaining = deadline.saturating_duration_since(self.clock.now());
        if self
            .conn
            .as_ref()
            .is_some_and(|c| c.frames == 0 || c.pulling)
        {
            // Wake up in time to fall back to (or re-send) a pull request.
            remaining = remaining.min(self.cfg.pull_fallback_after);
        }
        match self.next_packet(remaining)? {
            Some((at, len)) => {
                if self.digest(at, len)? == PacketKind::Frame {
                    let pulling = match self.conn.as_mut() {
                        Some(c) => {
                            c.frames += 1;
                            c.pulling
                        }
                        None => false,
                    };
                    if pulling {
                        self.send_request(true)?;
                    }
                    self.stats.frames += 1;
                    return Ok(Some(()));
                }
                Ok(None)
            }
            None => {
                let now = self.clock.now();
                let fallback = self.cfg.pull_fallback_after;
                if let Some(c) = self.conn.as_mut() {
                    let silent = now.saturating_duration_since(c.requested_at) >= fallback;
                    if silent && (c.frames == 0 || c.pulling) {
                        if !c.pulling {
                            c.pulling = true;
                            self.stats.pull_fallbacks += 1;
                            tracing::info!(
                                "DataStream ServerPush silent; falling back to ClientPull"
                            );
                        }
                        self.send_request(true)?;
                    }
                }
                Ok(None)
            }
        }
    }
}

impl<C: Clock> MocapSource for DataStreamSource<C> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<&MocapFrame>, Error> {
        let deadline = self.clock.now() + timeout;
        loop {
            match self.poll_once(deadline) {
                Ok(Some(())) => return Ok(Some(&self.frame)),
                Ok(None) => {}
                Err(e) => {
                    self.count(&e);
                    tracing::debug!(error = %e, "DataStream connection dropped");
                    self.drop_conn();
                    if matches!(e, Error::YUpServer) {
                        return Err(e);
                    }
                }
            }
            if self.clock.now() >= deadline {
                return Ok(None);
            }
        }
    }

    fn stats(&self) -> RxStats {
        self.stats
    }
}
