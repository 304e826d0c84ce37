//! The fake DataStream server: accepts one client at a time, offers its item types (ObjectEnums),
//! reads the client's selection and RequestFrame, then serves frames by ServerPush or ClientPull.
//! Static items (StreamInfo, SubjectInfo, ApplicationInfo) go out in the first frame and whenever
//! the subject set changes; every `statics_every` frames StreamInfo is re-sent with SubjectInfo and
//! ApplicationInfo listed as "unchanged" in Contents, which exercises the client's copy rule.

use crate::body::{Bodies, BodyName};
use crate::ds::wire::{
    item, split_packet, DsError, Reader, Split, Writer, PACKET_HEADER_LEN, STREAM_CLOCK_HZ,
};
use crate::rot::matrix_from_quat;
use crate::Error;
use flocktime::Duration;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicU64, Ordering};

/// Item types the fake offers.
pub const OFFERED: [u32; 9] = [
    item::STREAM_INFO,
    item::SUBJECT_INFO,
    item::FRAME_INFO,
    item::LOCAL_SEGMENTS,
    item::GLOBAL_SEGMENTS,
    item::LATENCY_INFO,
    item::APPLICATION_INFO,
    item::CONTENTS,
    item::PING,
];

/// A listening fake server.
#[derive(Debug)]
pub struct DataStreamServer {
    listener: TcpListener,
    ignore_push: bool,
    period_ticks: AtomicU64,
    /// Axis byte sent in ApplicationInfo (0 = Z-up; 1 = Y-up to test the refusal).
    pub axis: u8,
}

/// One served client.
#[derive(Debug)]
pub struct ServerConn {
    stream: TcpStream,
    push: bool,
    ignore_push: bool,
    pending_pulls: u32,
    push_ignored: bool,
    names: Vec<BodyName>,
    period_ticks: i64,
    axis: u8,
    frames: u64,
    /// Re-send StreamInfo (with SubjectInfo/ApplicationInfo "unchanged") every this many frames.
    pub statics_every: u64,
    rx: Vec<u8>,
    tx: Vec<u8>,
    /// The types the client selected.
    pub selected: Vec<u32>,
}

impl DataStreamServer {
    /// Listen on `addr` (port 0 = any).
    pub fn bind(addr: SocketAddr, ignore_push: bool) -> Result<Self, Error> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        Ok(DataStreamServer {
            listener,
            ignore_push,
            period_ticks: AtomicU64::new(675_000),
            axis: 0,
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> Result<SocketAddr, Error> {
        Ok(self.listener.local_addr()?)
    }

    /// Frame period announced in StreamInfo.
    pub fn set_stream_period(&self, period: Duration) {
        let ticks = (period.as_secs_f64() * STREAM_CLOCK_HZ).round() as u64;
        self.period_ticks.store(ticks, Ordering::Relaxed);
    }

    /// Wait up to `timeout` for a client and do the handshake (offer, selection, first request).
    pub fn accept_timeout(&self, timeout: Duration) -> Result<Option<ServerConn>, Error> {
        let step = Duration::from_millis(2);
        let mut waited = Duration::ZERO;
        let stream = loop {
            match self.listener.accept() {
                Ok((s, _)) => break s,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    if waited >= timeout {
                        return Ok(None);
                    }
                    std::thread::sleep(step);
                    waited += step;
                }
                Err(e) => return Err(e.into()),
            }
        };
        stream.set_nonblocking(false)?;
        stream.set_nodelay(true)?;
        stream.set_read_timeout(Some(Duration::from_secs(5)))?;
        let mut c = ServerConn {
            stream,
            push: false,
            ignore_push: self.ignore_push,
            pending_pulls: 0,
            push_ignored: false,
            names: Vec::new(),
            period_ticks: i64::try_from(self.period_ticks.load(Ordering::Relaxed))
                .unwrap_or(675_000),
            axis: self.axis,
            frames: 0,
            statics_every: 50,
            rx: Vec::new(),
            tx: Vec::new(),
            selected: Vec::new(),
        };
        let mut w = Writer::packet(&mut c.tx);
        w.object_enums(&OFFERED);
        c.stream.write_all(w.finish())?;
        // Selection, then the first RequestFrame.
        while c.selected.is_empty() || (!c.push && c.pending_pulls == 0 && !c.push_ignored) {
            if !c.read_requests(true)? {
                return Err(Error::Io(std::io::ErrorKind::TimedOut.into()));
            }
        }
        Ok(Some(c))
    }
}

impl ServerConn {
    /// Read and apply client packets; with `block`, wait (up to the read timeout) for data.
    /// Returns false when nothing was read.
    fn read_requests(&mut self, block: bool) -> Result<bool, Error> {
        self.stream.set_nonblocking(!block)?;
        let mut tmp = [0u8; 4096];
        let r = self.stream.read(&mut tmp);
        self.stream.set_nonblocking(false)?;
        match r {
            Ok(0) => return Err(Error::Closed),
            Ok(n) => self.rx.extend_from_slice(tmp.get(..n).unwrap_or(&[])),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return Ok(false)
            }
            Err(e) => return Err(e.into()),
        }
        loop {
            let consumed = match split_packet(&self.rx)? {
                Split::Incomplete { .. } => break,
                Split::Packet { body, consumed } => {
                    let mut r = Reader::new(body);
                    while r.remaining() > 0 {
                        let (ty, p) = r.item()?;
                        let mut pr = Reader::new(p);
                        match ty {
                            item::OBJECT_ENUMS => {
                                let n = pr.count(4)?;
                                self.selected.clear();
                                for _ in 0..n {
                                    self.selected.push(pr.u32()?);
                                }
                                if self.selected.is_empty() {
                                    return Err(DsError::Sequence.into());
                                }
                            }
                            item::REQUEST_FRAME => {
                                let streaming = pr.u8()? != 0;
                                if streaming {
                                    if !self.ignore_push {
                                        self.push = true;
                                    } else {
                                        self.push_ignored = true;
                                    }
                                } else {
                                    self.pending_pulls += 1;
                                }
                            }
                            item::REQUEST_NEXT_FRAME => self.pending_pulls += pr.u32()?.min(16),
                            _ => {}
                        }
                    }
                    consumed
                }
            };
            self.rx.drain(..consumed);
        }
        Ok(true)
    }

    /// True when the client asked for ServerPush (and it was honoured).
    pub fn is_push(&self) -> bool {
        self.push
    }

    /// Serve one frame: in push mode at once, in pull mode after the client's next request
    /// (waiting up to the 5 s read timeout). `latency` is reported in LatencyInfo.
    pub fn send_frame(
        &mut self,
        frame_no: u32,
        bodies: &Bodies,
        latency: Option<Duration>,
    ) -> Result<(), Error> {
        self.read_requests(false)?;
        while !self.push && self.pending_pulls == 0 {
            if !self.read_requests(true)? {
                return Err(Error::Io(std::io::ErrorKind::TimedOut.into()));
            }
        }
        self.pending_pulls = self.pending_pulls.saturating_sub(1);
        let mut changed = false;
        for b in bodies.as_slice() {
            if !self.names.contains(&b.name) {
                self.names.push(b.name);
                changed = true;
            }
        }
        let first = self.frames == 0;
        let periodic = self.statics_every > 0 && self.frames % self.statics_every == 0 && !first;
        let mut w = Writer::packet(&mut self.tx);
        if first || changed {
            w.contents(&[], &[]);
            w.stream_info(self.period_ticks).application_info(self.axis);
            for (i, n) in self.names.iter().enumerate() {
                w.subject_info(i as u32 + 10, n.as_bytes(), 1);
            }
        } else if periodic {
            w.contents(&[], &[item::SUBJECT_INFO, item::APPLICATION_INFO]);
            w.stream_info(self.period_ticks);
        }
        w.frame_info(frame_no);
        if let Some(l) = latency {
            w.latency_info(&[
                (b"Data Collected", l.as_secs_f64() * 0.5),
                (b"Data Streamed", l.as_secs_f64() * 0.5),
            ]);
        }
        for b in bodies.as_slice() {
            let Some(i) = self.names.iter().position(|n| *n == b.name) else {
                continue;
            };
            let sid = i as u32 + 10;
            if b.occluded {
                w.global_segments(sid, &[]);
            } else {
                let t = [b.pos_m[0] * 1e3, b.pos_m[1] * 1e3, b.pos_m[2] * 1e3];
                w.global_segments(sid, &[(1, t, matrix_from_quat(b.quat))]);
            }
        }
        let pkt = w.finish();
        debug_assert!(pkt.len() >= PACKET_HEADER_LEN);
        self.stream.write_all(pkt)?;
        self.frames += 1;
        Ok(())
    }

    /// Write raw bytes to the client (for garbled-stream tests).
    pub fn send_raw(&mut self, bytes: &[u8]) -> Result<(), Error> {
        self.stream.write_all(bytes)?;
        Ok(())
    }
}
