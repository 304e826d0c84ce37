//! The radio-node wire format (issue 16): what the central daemon sends a `flockd radio-node`
//! for one of its lanes ([`Uplink`]: queued frames, an emergency stop, or the will: what the
//! node sends each Crazyflie if the central daemon goes silent in flight) and what the node
//! reports back ([`Report`]: every link's state, the downlink packets, e-stops sent). Pure,
//! allocation-free: encoders write into a caller's buffer, decoders read borrowed bytes and
//! hand items to a callback. Little-endian; every message starts with [`MAGIC`] and
//! [`VERSION`], then a kind byte, a sequence number (u32, wrapping) for loss counting, the
//! sender's wall clock when it sent the message (µs since the UNIX epoch, 0 = not stamped), so
//! the transport's delay can be measured between processes of one machine, and the lane's
//! fingerprint ([`lane_id`]: both ends must mean the same robots by the same link numbers).
//!
//! ```text
//! header:  4E 02 kind:u8 seq:u32 sent_us:u64 lane:u32
//! frames:  header(01) count:u16 { link:u8 (FF = broadcast) class:u8 len:u8 bytes }*
//! estop:   header(02) n:u8 { len:u8 bytes }* bcast:{len:u8 bytes} off:u8 [len:u8 bytes]
//! will:    header(03) count:u16 { link:u8 class:u8 len:u8 bytes }*   (the whole table: links
//!          not in it have none; per link its frames in the order they are to be sent)
//! report:  header(81) alive:u8 can_broadcast:u8 uplink_silent_us:u32 estop_seq:u32 failovers:u32 links:u8
//!          { flags:u8 (1 up, 2 lost, 4 rssi) quality:f32 rssi_dbm:f32 silent_us:u32 resyncs:u32 }*
//!          estops:u8 { link:u8 }* errors:u16 downlinks:u16 { link:u8 len:u8 bytes }*
//! ```

use super::lane::LinkReport;
use super::scheduler::Class;
use super::Frame;

/// First byte of every message.
pub const MAGIC: u8 = 0x4E;
/// The format version this build speaks.
pub const VERSION: u8 = 2;
/// Kind byte: queued frames.
pub const KIND_FRAMES: u8 = 0x01;
/// Kind byte: an emergency stop.
pub const KIND_ESTOP: u8 = 0x02;
/// Kind byte: the will (the frames a node sends each of its Crazyflies once the central daemon
/// is silent: its onboard landing).
pub const KIND_WILL: u8 = 0x03;
/// Kind byte: a node's report.
pub const KIND_REPORT: u8 = 0x81;
/// The link byte of a broadcast.
pub const BROADCAST_LINK: u8 = 0xFF;
/// Largest message an encoder writes.
pub const MAX_MESSAGE: usize = 16 * 1024;
/// Most links a node lane may have (254 and 255 are taken by the e-stop's motors-off frame and
/// the broadcast marker).
pub const MAX_LANE_LINKS: usize = 254;

/// The fingerprint of a lane: FNV-1a over each link's `name` and `uri` in link order, and the
/// link count. Both ends compute it from their config; a message whose fingerprint differs
/// comes from an end that numbers the links otherwise (another config) and is refused.
pub fn lane_id<'a>(links: impl IntoIterator<Item = (&'a str, &'a str)>) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    let mut eat = |b: u8| {
        h ^= u32::from(b);
        h = h.wrapping_mul(0x0100_0193);
    };
    let mut n: u32 = 0;
    for (name, uri) in links {
        for b in name.bytes().chain([0]).chain(uri.bytes()).chain([0]) {
            eat(b);
        }
        n = n.wrapping_add(1);
    }
    for b in n.to_le_bytes() {
        eat(b);
    }
    h
}

/// Why a message does not decode or encode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// It ends early.
    #[error("radio-node message truncated at byte {0}")]
    Truncated(usize),
    /// Not a radio-node message, or another version.
    #[error("not a radio-node v1 message (starts {0:#04x} {1:#04x})")]
    Header(u8, u8),
    /// An unknown kind byte.
    #[error("unknown radio-node message kind {0:#04x}")]
    Kind(u8),
    /// A frame of 0 or more than 32 bytes, or an unknown class.
    #[error("bad frame in a radio-node message at byte {0}")]
    Frame(usize),
    /// Bytes left over after the message.
    #[error("{0} bytes after the end of a radio-node message")]
    Trailing(usize),
    /// The output buffer is too small, or a count does not fit its field.
    #[error("radio-node message does not fit its buffer or fields")]
    Overflow,
}

/// One queued item of a frames message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Item {
    /// `frame` to link `link` in class `class`.
    Unicast {
        /// Link index on the lane.
        link: u8,
        /// Its traffic class.
        class: Class,
        /// The CRTP frame.
        frame: Frame,
    },
    /// A no-ack broadcast to every link.
    Broadcast(Frame),
}

/// A decoded central → node message's header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UplinkHead {
    /// What it is.
    pub kind: UplinkKind,
    /// Its sequence number.
    pub seq: u32,
    /// The sender's wall clock when sent, µs since the UNIX epoch (0: not stamped).
    pub sent_us: u64,
    /// The lane's fingerprint ([`lane_id`]).
    pub lane: u32,
}

/// What a central → node message is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UplinkKind {
    /// Queued frames (the items went to the callback).
    Frames,
    /// An emergency stop (its frames went to the callback: unicast ones, then the broadcast
    /// form as a `Broadcast`, then the motors-off frame as a `Unicast` to link 0xFE).
    Estop,
    /// The will, the whole table (its frames went to the callback as `Unicast` items, per link
    /// in sending order; a link without items has none).
    Will,
}

/// The link byte that marks the motors-off frame inside a decoded e-stop.
pub const MOTORS_OFF_LINK: u8 = 0xFE;

fn class_byte(c: Class) -> u8 {
    match c {
        Class::EmergencyStop => 0,
        Class::Setpoint => 1,
        Class::Pose => 2,
        Class::Param => 3,
        Class::Poll => 4,
    }
}

fn class_of(b: u8) -> Option<Class> {
    Some(match b {
        0 => Class::EmergencyStop,
        1 => Class::Setpoint,
        2 => Class::Pose,
        3 => Class::Param,
        4 => Class::Poll,
        _ => return None,
    })
}

/// Writes a message into a caller's buffer.
#[derive(Debug)]
pub struct Writer<'a> {
    buf: &'a mut [u8],
    at: usize,
    ok: bool,
}

impl<'a> Writer<'a> {
    /// A writer at the start of `buf`.
    pub fn new(buf: &'a mut [u8]) -> Self {
        Writer {
            buf,
            at: 0,
            ok: true,
        }
    }

    fn put(&mut self, bytes: &[u8]) {
        match self.buf.get_mut(self.at..self.at + bytes.len()) {
            Some(dst) if self.ok => {
                dst.copy_from_slice(bytes);
                self.at += bytes.len();
            }
            _ => self.ok = false,
        }
    }

    fn u8(&mut self, v: u8) {
        self.put(&[v]);
    }

    fn frame(&mut self, f: &Frame) {
        self.u8(f.len() as u8);
        self.put(f.bytes());
    }

    /// Where the next byte goes.
    pub fn position(&self) -> usize {
        self.at
    }

    fn patch_u16(&mut self, at: usize, v: u16) {
        match self.buf.get_mut(at..at + 2) {
            Some(dst) => dst.copy_from_slice(&v.to_le_bytes()),
            None => self.ok = false,
        }
    }

    /// The bytes written, or `Overflow`.
    pub fn finish(self) -> Result<usize, WireError> {
        if self.ok {
            Ok(self.at)
        } else {
            Err(WireError::Overflow)
        }
    }
}

/// Encodes a frames message item by item: [`FramesWriter::item`] each, then `finish`.
#[derive(Debug)]
pub struct FramesWriter<'a> {
    w: Writer<'a>,
    count_at: usize,
    count: u16,
}

impl<'a> FramesWriter<'a> {
    /// Start a frames message with sequence number `seq`, sent at `sent_us`, for lane `lane`
    /// ([`lane_id`]), in `buf`.
    pub fn new(buf: &'a mut [u8], seq: u32, sent_us: u64, lane: u32) -> Self {
        Self::with_kind(buf, KIND_FRAMES, seq, sent_us, lane)
    }

    /// Start a will message (the frames layout, kind [`KIND_WILL`]; unicast items only).
    pub fn will(buf: &'a mut [u8], seq: u32, sent_us: u64, lane: u32) -> Self {
        Self::with_kind(buf, KIND_WILL, seq, sent_us, lane)
    }

    fn with_kind(buf: &'a mut [u8], kind: u8, seq: u32, sent_us: u64, lane: u32) -> Self {
        let mut w = Writer::new(buf);
        w.put(&[MAGIC, VERSION, kind]);
        w.put(&seq.to_le_bytes());
        w.put(&sent_us.to_le_bytes());
        w.put(&lane.to_le_bytes());
        let count_at = w.position();
        w.put(&[0, 0]);
        FramesWriter {
            w,
            count_at,
            count: 0,
        }
    }

    /// Append one item.
    pub fn item(&mut self, item: &Item) {
        match item {
            Item::Unicast { link, class, frame } => {
                self.w.u8(*link);
                self.w.u8(class_byte(*class));
                self.w.frame(frame);
            }
            Item::Broadcast(frame) => {
                self.w.u8(BROADCAST_LINK);
                self.w.u8(class_byte(Class::Pose));
                self.w.frame(frame);
            }
        }
        match self.count.checked_add(1) {
            Some(c) => self.count = c,
            None => self.w.ok = false,
        }
    }

    /// Items so far.
    pub fn len(&self) -> usize {
        usize::from(self.count)
    }

    /// True before the first item.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The message length.
    pub fn finish(mut self) -> Result<usize, WireError> {
        let (at, n) = (self.count_at, self.count);
        self.w.patch_u16(at, n);
        self.w.finish()
    }
}

/// Encode an emergency stop: `unicast[k]` for link k, `broadcast` to all, then `motors_off`.
pub fn encode_estop(
    buf: &mut [u8],
    seq: u32,
    sent_us: u64,
    lane: u32,
    unicast: &[Frame],
    broadcast: &Frame,
    motors_off: Option<&Frame>,
) -> Result<usize, WireError> {
    let mut w = Writer::new(buf);
    w.put(&[MAGIC, VERSION, KIND_ESTOP]);
    w.put(&seq.to_le_bytes());
    w.put(&sent_us.to_le_bytes());
    w.put(&lane.to_le_bytes());
    w.u8(u8::try_from(unicast.len()).map_err(|_| WireError::Overflow)?);
    for f in unicast {
        w.frame(f);
    }
    w.frame(broadcast);
    match motors_off {
        Some(f) => {
            w.u8(1);
            w.frame(f);
        }
        None => w.u8(0),
    }
    w.finish()
}

/// Reads a message.
#[derive(Debug, Clone, Copy)]
struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], WireError> {
        let s = self
            .b
            .get(self.at..self.at + n)
            .ok_or(WireError::Truncated(self.at))?;
        self.at += n;
        Ok(s)
    }

    fn u8(&mut self) -> Result<u8, WireError> {
        self.take(1)?
            .first()
            .copied()
            .ok_or(WireError::Truncated(self.at))
    }

    fn arr<const N: usize>(&mut self) -> Result<[u8; N], WireError> {
        let at = self.at;
        <[u8; N]>::try_from(self.take(N)?).map_err(|_| WireError::Truncated(at))
    }

    fn u16(&mut self) -> Result<u16, WireError> {
        Ok(u16::from_le_bytes(self.arr()?))
    }

    fn u32(&mut self) -> Result<u32, WireError> {
        Ok(u32::from_le_bytes(self.arr()?))
    }

    fn u64(&mut self) -> Result<u64, WireError> {
        Ok(u64::from_le_bytes(self.arr()?))
    }

    fn f32(&mut self) -> Result<f32, WireError> {
        Ok(f32::from_le_bytes(self.arr()?))
    }

    fn frame(&mut self) -> Result<Frame, WireError> {
        let at = self.at;
        let n = usize::from(self.u8()?);
        Frame::new(self.take(n)?).map_err(|_| WireError::Frame(at))
    }

    fn header(&mut self) -> Result<(u8, u32, u64, u32), WireError> {
        let (m, v) = (self.u8()?, self.u8()?);
        if m != MAGIC || v != VERSION {
            return Err(WireError::Header(m, v));
        }
        let kind = self.u8()?;
        Ok((kind, self.u32()?, self.u64()?, self.u32()?))
    }

    fn end(&self) -> Result<(), WireError> {
        match self.b.len() - self.at.min(self.b.len()) {
            0 => Ok(()),
            n => Err(WireError::Trailing(n)),
        }
    }
}

/// Decode a central → node message, handing each item to `each` (see [`UplinkKind`] for an
/// e-stop's items); returns its kind and sequence number. Items before a decoding error have
/// been handed on already: a caller that must not act on half a message decodes it twice
/// (first with a no-op callback).
pub fn decode_uplink(b: &[u8], mut each: impl FnMut(Item)) -> Result<UplinkHead, WireError> {
    let mut r = Reader { b, at: 0 };
    let (kind, seq, sent_us, lane) = r.header()?;
    let kind = match kind {
        KIND_FRAMES | KIND_WILL => {
            let will = kind == KIND_WILL;
            let n = r.u16()?;
            for _ in 0..n {
                let at = r.at;
                let link = r.u8()?;
                let class = class_of(r.u8()?).ok_or(WireError::Frame(at))?;
                let frame = r.frame()?;
                each(match link {
                    // A will names its links: no broadcast in it.
                    BROADCAST_LINK if will => return Err(WireError::Frame(at)),
                    BROADCAST_LINK => Item::Broadcast(frame),
                    _ => Item::Unicast { link, class, frame },
                });
            }
            if will {
                UplinkKind::Will
            } else {
                UplinkKind::Frames
            }
        }
        KIND_ESTOP => {
            let n = r.u8()?;
            for link in 0..n {
                let frame = r.frame()?;
                each(Item::Unicast {
                    link,
                    class: Class::EmergencyStop,
                    frame,
                });
            }
            each(Item::Broadcast(r.frame()?));
            if r.u8()? == 1 {
                each(Item::Unicast {
                    link: MOTORS_OFF_LINK,
                    class: Class::EmergencyStop,
                    frame: r.frame()?,
                });
            }
            UplinkKind::Estop
        }
        k => return Err(WireError::Kind(k)),
    };
    r.end()?;
    Ok(UplinkHead {
        kind,
        seq,
        sent_us,
        lane,
    })
}

/// The fixed part of a node's report.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReportHead {
    /// Sequence number.
    pub seq: u32,
    /// The node's wall clock when sent, µs since the UNIX epoch (0: not stamped).
    pub sent_us: u64,
    /// The lane's fingerprint ([`lane_id`]).
    pub lane: u32,
    /// The node's dongle can broadcast (what it detected).
    pub can_broadcast: bool,
    /// Time since the node last received a message from the central daemon, µs
    /// (`u32::MAX`: never, or longer).
    pub uplink_silent_us: u32,
    /// Sequence number of the last e-stop message the node applied (0: none).
    pub estop_seq: u32,
    /// The node's transport (dongle) still answers.
    pub alive: bool,
    /// Times the lane moved to a spare dongle.
    pub failovers: u32,
    /// Transfers that failed since the last report.
    pub errors: u16,
}

/// Per-link flag bits in a report.
const FLAG_UP: u8 = 1;
const FLAG_LOST: u8 = 2;
const FLAG_RSSI: u8 = 4;

/// Encode a report: `links` (every link's state), `estops` (links an e-stop went out to),
/// then `downlinks` (link, packet); returns the length.
pub fn encode_report(
    buf: &mut [u8],
    head: &ReportHead,
    links: &[LinkReport],
    estops: &[u8],
    downlinks: &[(u8, Frame)],
) -> Result<usize, WireError> {
    let mut w = Writer::new(buf);
    w.put(&[MAGIC, VERSION, KIND_REPORT]);
    w.put(&head.seq.to_le_bytes());
    w.put(&head.sent_us.to_le_bytes());
    w.put(&head.lane.to_le_bytes());
    w.u8(u8::from(head.alive));
    w.u8(u8::from(head.can_broadcast));
    w.put(&head.uplink_silent_us.to_le_bytes());
    w.put(&head.estop_seq.to_le_bytes());
    w.put(&head.failovers.to_le_bytes());
    w.u8(u8::try_from(links.len()).map_err(|_| WireError::Overflow)?);
    for l in links {
        let flags = if l.up { FLAG_UP } else { 0 }
            | if l.lost { FLAG_LOST } else { 0 }
            | if l.rssi_dbm.is_some() { FLAG_RSSI } else { 0 };
        w.u8(flags);
        w.put(&l.quality.to_le_bytes());
        w.put(&l.rssi_dbm.unwrap_or(0.0).to_le_bytes());
        let silent_us = u32::try_from(l.silent.as_micros()).unwrap_or(u32::MAX);
        w.put(&silent_us.to_le_bytes());
        let resyncs = u32::try_from(l.usb_resyncs).unwrap_or(u32::MAX);
        w.put(&resyncs.to_le_bytes());
    }
    w.u8(u8::try_from(estops.len()).map_err(|_| WireError::Overflow)?);
    w.put(estops);
    w.put(&head.errors.to_le_bytes());
    w.put(
        &u16::try_from(downlinks.len())
            .map_err(|_| WireError::Overflow)?
            .to_le_bytes(),
    );
    for (link, f) in downlinks {
        w.u8(*link);
        w.frame(f);
    }
    w.finish()
}

/// What a decoded report hands to its callback, in order: each link's state, each e-stop,
/// each downlink packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReportItem {
    /// Link `.0`'s state.
    Link(u8, LinkReport),
    /// An e-stop went out to link `.0`.
    EstopSent(u8),
    /// A downlink packet from link `.0`.
    Downlink(u8, Frame),
}

/// Decode a node's report, handing its items to `each`.
pub fn decode_report(b: &[u8], mut each: impl FnMut(ReportItem)) -> Result<ReportHead, WireError> {
    let mut r = Reader { b, at: 0 };
    let (kind, seq, sent_us, lane) = r.header()?;
    if kind != KIND_REPORT {
        return Err(WireError::Kind(kind));
    }
    let alive = r.u8()? != 0;
    let can_broadcast = r.u8()? != 0;
    let uplink_silent_us = r.u32()?;
    let estop_seq = r.u32()?;
    let failovers = r.u32()?;
    let n = r.u8()?;
    for k in 0..n {
        let flags = r.u8()?;
        let quality = r.f32()?;
        let rssi = r.f32()?;
        let silent_us = r.u32()?;
        let resyncs = r.u32()?;
        each(ReportItem::Link(
            k,
            LinkReport {
                up: flags & FLAG_UP != 0,
                lost: flags & FLAG_LOST != 0,
                quality: if quality.is_finite() {
                    quality.clamp(0.0, 1.0)
                } else {
                    0.0
                },
                rssi_dbm: (flags & FLAG_RSSI != 0 && rssi.is_finite()).then_some(rssi),
                silent: flocktime::Duration::from_micros(u64::from(silent_us)),
                usb_resyncs: u64::from(resyncs),
            },
        ));
    }
    let n = r.u8()?;
    for _ in 0..n {
        each(ReportItem::EstopSent(r.u8()?));
    }
    let errors = r.u16()?;
    let n = r.u16()?;
    for _ in 0..n {
        let link = r.u8()?;
        each(ReportItem::Downlink(link, r.frame()?));
    }
    r.end()?;
    Ok(ReportHead {
        seq,
        sent_us,
        lane,
        can_broadcast,
        uplink_silent_us,
        estop_seq,
        alive,
        failovers,
        errors,
    })
}
