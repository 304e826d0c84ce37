//! Capture files: the format (below), a writer, a reader, [`ReplaySource`] (a [`MocapSource`]
//! replaying a capture through the same decoders) and [`run_capture`] (the `flockd capture` body).
//!
//! Format, version 1, all integers little-endian:
//!
//! | bytes | field |
//! |---|---|
//! | 0..8 | magic `FLKDVCAP` |
//! | 8..10 | u16 version = 1 |
//! | 10 | u8 protocol: 1 = Tracker UDP object stream, 2 = DataStream |
//! | 11 | u8 flags = 0 |
//! | 12..16 | u32 reserved = 0 |
//!
//! then records back to back: `u64 rx_time_us` (host monotonic receive time), `u32 len`, `len`
//! bytes (one whole UDP datagram, or one whole DataStream packet including its 8-byte header).
//! Bump the version when this changes; `format_is_pinned` guards it.

use crate::body::MocapFrame;
use crate::ds::client::{DataStreamConfig, DataStreamSource};
use crate::ds::state::{DsState, PacketKind};
use crate::ds::wire::{split_packet, Split};
use crate::integrity::GuardConfig;
use crate::source::{MocapSource, RxStats};
use crate::udp::ingest::UdpIngest;
use crate::udp::source::{UdpObjectSource, UdpSourceConfig};
use crate::Error;
use flocktime::{Clock, Duration, Instant, SystemClock};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// File magic.
pub const MAGIC: [u8; 8] = *b"FLKDVCAP";
/// Current format version.
pub const VERSION: u16 = 1;
/// File header bytes.
pub const HEADER_LEN: usize = 16;
/// Record header bytes.
pub const RECORD_HEADER_LEN: usize = 12;
/// Largest record payload accepted.
pub const MAX_RECORD_LEN: usize = 1 << 21;

/// Which protocol a capture holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// Tracker UDP object stream datagrams.
    UdpObjectStream,
    /// DataStream packets.
    DataStream,
}

impl Protocol {
    fn code(self) -> u8 {
        match self {
            Protocol::UdpObjectStream => 1,
            Protocol::DataStream => 2,
        }
    }
}

/// What is wrong with a capture file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CaptureError {
    /// The file does not start with [`MAGIC`].
    #[error("not a flockd Vicon capture (bad magic)")]
    BadMagic,
    /// Unknown version.
    #[error("capture version {got} not supported (this build reads {VERSION})")]
    Version {
        /// Version in the file.
        got: u16,
    },
    /// Unknown protocol byte.
    #[error("unknown protocol code {got}")]
    Protocol {
        /// The byte.
        got: u8,
    },
    /// The file ends inside a header or record.
    #[error("capture truncated at byte {at}")]
    Truncated {
        /// Offset of the incomplete part.
        at: usize,
    },
    /// A record claims more than [`MAX_RECORD_LEN`] bytes.
    #[error("record at byte {at} claims {len} bytes")]
    RecordTooLong {
        /// Offset of the record.
        at: usize,
        /// Its length field.
        len: usize,
    },
}

/// Writes a capture.
#[derive(Debug)]
pub struct CaptureWriter<W: Write> {
    out: W,
    records: u64,
}

impl<W: Write> CaptureWriter<W> {
    /// Write the file header and return the writer.
    pub fn new(mut out: W, protocol: Protocol) -> std::io::Result<Self> {
        let mut h = [0u8; HEADER_LEN];
        let (magic, rest) = h.split_at_mut(8);
        magic.copy_from_slice(&MAGIC);
        let (ver, rest) = rest.split_at_mut(2);
        ver.copy_from_slice(&VERSION.to_le_bytes());
        if let Some(p) = rest.first_mut() {
            *p = protocol.code();
        }
        out.write_all(&h)?;
        Ok(CaptureWriter { out, records: 0 })
    }

    /// Append one record.
    pub fn record(&mut self, rx_time: Instant, bytes: &[u8]) -> std::io::Result<()> {
        self.out.write_all(&rx_time.as_micros().to_le_bytes())?;
        self.out.write_all(&(bytes.len() as u32).to_le_bytes())?;
        self.out.write_all(bytes)?;
        self.records += 1;
        Ok(())
    }

    /// Records written.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Flush and return the inner writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Parse a capture header; returns the protocol.
pub fn read_header(data: &[u8]) -> Result<Protocol, CaptureError> {
    let h = data
        .get(..HEADER_LEN)
        .ok_or(CaptureError::Truncated { at: 0 })?;
    let (magic, rest) = h.split_at(8);
    if magic != MAGIC {
        return Err(CaptureError::BadMagic);
    }
    let (ver, rest) = rest.split_at(2);
    let got = u16::from_le_bytes([
        ver.first().copied().unwrap_or(0),
        ver.get(1).copied().unwrap_or(0),
    ]);
    if got != VERSION {
        return Err(CaptureError::Version { got });
    }
    match rest.first().copied() {
        Some(1) => Ok(Protocol::UdpObjectStream),
        Some(2) => Ok(Protocol::DataStream),
        Some(got) => Err(CaptureError::Protocol { got }),
        None => Err(CaptureError::Truncated { at: 10 }),
    }
}

/// A record: receive time, payload, offset of the next record.
pub type Record<'a> = (Instant, &'a [u8], usize);

/// The record at `at`: its receive time, payload and the offset after it. `Ok(None)` at the end.
pub fn read_record(data: &[u8], at: usize) -> Result<Option<Record<'_>>, CaptureError> {
    if at >= data.len() {
        return Ok(None);
    }
    let h = data
        .get(at..at + RECORD_HEADER_LEN)
        .ok_or(CaptureError::Truncated { at })?;
    let (t, l) = h.split_at(8);
    let t = u64::from_le_bytes(t.try_into().map_err(|_| CaptureError::Truncated { at })?);
    let len =
        u32::from_le_bytes(l.try_into().map_err(|_| CaptureError::Truncated { at })?) as usize;
    if len > MAX_RECORD_LEN {
        return Err(CaptureError::RecordTooLong { at, len });
    }
    let start = at + RECORD_HEADER_LEN;
    let payload = data
        .get(start..start + len)
        .ok_or(CaptureError::Truncated { at })?;
    Ok(Some((Instant::from_micros(t), payload, start + len)))
}

/// Replays a capture through the same decoders as the live sources; each frame keeps its recorded
/// receive time. `recv_timeout` never waits; after the last record it returns [`Error::Closed`].
#[derive(Debug)]
pub struct ReplaySource {
    data: Vec<u8>,
    at: usize,
    protocol: Protocol,
    ds: DsState,
    /// Boxed: it holds several frame buffers.
    udp: Box<UdpIngest>,
    frame: MocapFrame,
    stats: RxStats,
    ended: bool,
}

/// The sender a replayed UDP capture is judged as coming from (a capture holds only datagrams
/// from the sender the capturing receiver accepted).
const REPLAY_SENDER: std::net::SocketAddr = std::net::SocketAddr::V4(std::net::SocketAddrV4::new(
    std::net::Ipv4Addr::UNSPECIFIED,
    0,
));

impl ReplaySource {
    /// Replay the capture bytes `data`.
    pub fn new(data: Vec<u8>) -> Result<Self, Error> {
        Self::with_guard(data, GuardConfig::default())
    }

    /// Replay `data`, judging a UDP capture's stream with `guard` (use the live receiver's).
    pub fn with_guard(data: Vec<u8>, guard: GuardConfig) -> Result<Self, Error> {
        let protocol = read_header(&data)?;
        Ok(ReplaySource {
            data,
            at: HEADER_LEN,
            protocol,
            ds: DsState::new(),
            udp: Box::new(UdpIngest::new(guard, &[])),
            frame: MocapFrame::default(),
            stats: RxStats::default(),
            ended: false,
        })
    }

    /// Replay the capture file at `path`.
    pub fn open(path: &std::path::Path) -> Result<Self, Error> {
        Self::new(std::fs::read(path)?)
    }

    /// The capture's protocol.
    pub fn protocol(&self) -> Protocol {
        self.protocol
    }
}

impl MocapSource for ReplaySource {
    fn recv_timeout(&mut self, _timeout: Duration) -> Result<Option<&MocapFrame>, Error> {
        loop {
            let record = if self.ended {
                None
            } else {
                read_record(&self.data, self.at)?
            };
            let Some((t, payload, next)) = record else {
                // The end: hand on a frame still being assembled, then close.
                self.ended = true;
                if let Some(f) = self
                    .udp
                    .pop(Some(Instant::from_micros(u64::MAX / 2)), &mut self.stats)
                {
                    self.frame = *f;
                    return Ok(Some(&self.frame));
                }
                return Err(Error::Closed);
            };
            if self.protocol == Protocol::UdpObjectStream {
                // A frame whose assembly ends before this record arrived (as live: complete,
                // pushed out, or timed out by the record's receive time).
                if let Some(f) = self.udp.pop(Some(t), &mut self.stats) {
                    self.frame = *f;
                    return Ok(Some(&self.frame));
                }
            }
            self.at = next;
            self.stats.received += 1;
            self.stats.bytes += payload.len() as u64;
            let ok = match self.protocol {
                Protocol::UdpObjectStream => {
                    self.udp.push(REPLAY_SENDER, t, payload, &mut self.stats);
                    match self.udp.pop(Some(t), &mut self.stats) {
                        Some(f) => {
                            self.frame = *f;
                            return Ok(Some(&self.frame));
                        }
                        None => false,
                    }
                }
                Protocol::DataStream => match split_packet(payload) {
                    Ok(Split::Packet { body, .. }) => {
                        match self.ds.on_packet(body, t, &mut self.frame, &mut self.stats) {
                            Ok(k) => k == PacketKind::Frame,
                            Err(e) => {
                                self.stats.count_ds(e);
                                false
                            }
                        }
                    }
                    Ok(Split::Incomplete { .. }) => {
                        self.stats.malformed += 1;
                        false
                    }
                    Err(e) => {
                        self.stats.count_ds(e);
                        false
                    }
                },
            };
            if ok {
                self.stats.frames += 1;
                return Ok(Some(&self.frame));
            }
        }
    }

    fn stats(&self) -> RxStats {
        self.stats
    }
}

/// What to capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CaptureInput {
    /// Listen for the Tracker UDP object stream.
    Udp(UdpSourceConfig),
    /// Connect to a DataStream server.
    DataStream(DataStreamConfig),
}

/// Arguments of `flockd capture`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CaptureArgs {
    /// Input.
    pub input: CaptureInput,
    /// Output file (created or truncated).
    pub out: PathBuf,
    /// Stop after this long (else only when `stop` is set).
    pub duration: Option<Duration>,
}

/// Result of a capture run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CaptureStats {
    /// Records written.
    pub records: u64,
    /// The source's counters.
    pub rx: RxStats,
}

type SharedWriter = Arc<Mutex<Option<CaptureWriter<std::io::BufWriter<std::fs::File>>>>>;

fn tap_into(w: &SharedWriter, failed: &Arc<AtomicBool>) -> crate::udp::source::RawTap {
    let w = Arc::clone(w);
    let failed = Arc::clone(failed);
    Box::new(move |t, bytes| {
        if let Ok(mut g) = w.lock() {
            if let Some(cw) = g.as_mut() {
                if cw.record(t, bytes).is_err() {
                    failed.store(true, Ordering::Relaxed);
                }
            }
        }
    })
}

/// Record raw datagrams/packets with receive times into `args.out` until `stop` is set or the
/// duration ends. Blocking; run it on its own thread. (`flockd capture …` calls this.)
pub fn run_capture(args: &CaptureArgs, stop: &AtomicBool) -> Result<CaptureStats, Error> {
    let file = std::io::BufWriter::new(std::fs::File::create(&args.out)?);
    let protocol = match args.input {
        CaptureInput::Udp(_) => Protocol::UdpObjectStream,
        CaptureInput::DataStream(_) => Protocol::DataStream,
    };
    let writer: SharedWriter = Arc::new(Mutex::new(Some(CaptureWriter::new(file, protocol)?)));
    let failed = Arc::new(AtomicBool::new(false));
    let clock = SystemClock::new();
    let end = args.duration.map(|d| clock.now() + d);
    let mut source: Box<dyn MocapSource> = match args.input {
        CaptureInput::Udp(cfg) => {
            let mut s = UdpObjectSource::bind(cfg, clock.clone())?;
            s.set_tap(tap_into(&writer, &failed));
            Box::new(s)
        }
        CaptureInput::DataStream(cfg) => {
            let mut s = DataStreamSource::new(cfg, clock.clone());
            s.set_tap(tap_into(&writer, &failed));
            Box::new(s)
        }
    };
    while !stop.load(Ordering::Relaxed) && end.map_or(true, |e| clock.now() < e) {
        match source.recv_timeout(Duration::from_millis(100)) {
            Ok(_) => {}
            Err(e) if e.is_transient() => {}
            Err(e) => return Err(e),
        }
        if failed.load(Ordering::Relaxed) {
            return Err(Error::Io(std::io::Error::other("capture write failed")));
        }
    }
    let rx = source.stats();
    drop(source);
    let cw = writer.lock().ok().and_then(|mut g| g.take());
    let records = match cw {
        Some(cw) => {
            let n = cw.records();
            cw.finish()?;
            n
        }
        None => 0,
    };
    Ok(CaptureStats { records, rx })
}

/// A capture replayed in real time as a live source: each frame is handed out when as much time
/// has passed on `clock` as had passed in the capture since its first frame, and is stamped
/// with the clock's time then (so a live daemon, whose control loop reads the same clock, sees
/// it as if it had just arrived). Ends with [`Error::Closed`] after the last frame.
pub struct PacedReplay<C: flocktime::Clock> {
    inner: ReplaySource,
    clock: C,
    /// (capture time of the first frame, clock time when it was handed out)
    origin: Option<(flocktime::Instant, flocktime::Instant)>,
    held: Option<MocapFrame>,
    out: MocapFrame,
}

impl<C: flocktime::Clock> std::fmt::Debug for PacedReplay<C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PacedReplay")
            .field("protocol", &self.inner.protocol())
            .finish()
    }
}

impl<C: flocktime::Clock> PacedReplay<C> {
    /// Replay the capture file `path` paced by `clock`.
    pub fn open(path: &std::path::Path, clock: C) -> Result<Self, Error> {
        Ok(PacedReplay {
            inner: ReplaySource::open(path)?,
            clock,
            origin: None,
            held: None,
            out: MocapFrame::default(),
        })
    }
}

impl<C: flocktime::Clock> MocapSource for PacedReplay<C> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<&MocapFrame>, Error> {
        let next = match self.held.take() {
            Some(f) => f,
            None => *self.inner.recv_timeout(timeout)?.ok_or(Error::Closed)?,
        };
        let now = self.clock.now();
        let (cap0, clk0) = *self.origin.get_or_insert((next.rx_time, now));
        let due = clk0 + next.rx_time.saturating_duration_since(cap0);
        if due > now + timeout {
            self.clock.sleep_until(now + timeout);
            self.held = Some(next);
            return Ok(None);
        }
        self.clock.sleep_until(due);
        self.out = next;
        self.out.rx_time = self.clock.now();
        Ok(Some(&self.out))
    }

    fn stats(&self) -> RxStats {
        self.inner.stats()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_is_pinned() {
        // If this fails you changed the capture format: bump VERSION and update the module doc.
        let mut w = CaptureWriter::new(Vec::new(), Protocol::UdpObjectStream).unwrap();
        w.record(Instant::from_micros(0x0102_0304_0506), &[0xaa, 0xbb])
            .unwrap();
        let v = w.finish().unwrap();
        let expect: Vec<u8> = [
            &b"FLKDVCAP"[..],
            &[1, 0, 1, 0, 0, 0, 0, 0],
            &[0x06, 0x05, 0x04, 0x03, 0x02, 0x01, 0, 0],
            &[2, 0, 0, 0, 0xaa, 0xbb],
        ]
        .concat();
        assert_eq!(v, expect);
        assert_eq!(read_header(&v).unwrap(), Protocol::UdpObjectStream);
        let (t, p, next) = read_record(&v, HEADER_LEN).unwrap().unwrap();
        assert_eq!(
            (t.as_micros(), p, next),
            (0x0102_0304_0506, &[0xaa, 0xbb][..], v.len())
        );
        assert_eq!(read_record(&v, next).unwrap(), None);
        assert_eq!(
            read_record(&v[..v.len() - 1], HEADER_LEN),
            Err(CaptureError::Truncated { at: 16 })
        );
        let mut bad = v.clone();
        bad[8] = 2;
        assert_eq!(read_header(&bad), Err(CaptureError::Version { got: 2 }));
    }

    #[test]
    fn paced_replay_hands_frames_out_at_their_recorded_spacing_stamped_now() {
        use crate::udp::wire::{emit, ObjectItem};
        let item = |x: f64| ObjectItem {
            name: "cf1",
            trans_mm: [x, 0.0, 0.0],
            rot_xyz_rad: [0.0; 3],
        };
        let mut w = CaptureWriter::new(Vec::new(), Protocol::UdpObjectStream).unwrap();
        let mut buf = [0u8; 1024];
        // Frames 1–4 are the stream's probation (integrity: believed after 5 that fit).
        let records = (1u32..=5).map(|k| (k, 6_960_000 + 10_000 * u64::from(k)));
        for (k, t_us) in records.chain([(6, 7_020_000), (7, 7_040_000)]) {
            let n = emit(k, &[item(f64::from(k) * 100.0)], None, &mut buf).unwrap();
            w.record(Instant::from_micros(t_us), &buf[..n]).unwrap();
        }
        let dir = std::env::temp_dir().join(format!("flockd-paced-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("capture.bin");
        std::fs::write(&path, w.finish().unwrap()).unwrap();
        let clock = flocktime::SimClock::new();
        clock.set(Instant::from_millis(100));
        let mut src = PacedReplay::open(&path, clock.clone()).unwrap();
        let mut got = Vec::new();
        loop {
            match src.recv_timeout(Duration::from_millis(5)) {
                Ok(Some(f)) => got.push((f.frame_no, f.rx_time.as_micros())),
                Ok(None) => {}
                Err(Error::Closed) => break,
                Err(e) => panic!("{e}"),
            }
        }
        assert_eq!(got, [(5, 100_000), (6, 110_000), (7, 130_000)]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
