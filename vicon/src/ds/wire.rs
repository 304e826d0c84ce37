//! The Vicon DataStream ("ViconCGStream") wire format (mocap.md §2.3, §2.5): packet framing,
//! primitive reader/writer (little-endian), item iteration, encoders for the items flockd and its
//! fake server send, and [`RxStats::count_ds`] (the counter for each [`DsError`]). Pure; the
//! session state is in [`super::state`], sockets in [`super::client`] and [`crate::fake`].

use crate::source::RxStats;

/// Tag of every packet ("Objects"); wire bytes `01 00 2b 1a`.
pub const PACKET_TAG: u32 = 0x1A2B_0001;
/// Packet header: tag (4) + length (4).
pub const PACKET_HEADER_LEN: usize = 8;
/// Item header: type (4) + length (4).
pub const ITEM_HEADER_LEN: usize = 8;
/// Largest packet body accepted (bytes after the header); larger is treated as a garbled stream.
pub const MAX_PACKET_LEN: usize = 1 << 20;
/// Frame period clock of StreamInfo, ticks per second.
pub const STREAM_CLOCK_HZ: f64 = 135e6;

/// Item type ids (ViconCGStream Enum.h).
pub mod item {
    /// Frame period (static).
    pub const STREAM_INFO: u32 = 1;
    /// Subject names and segments (static).
    pub const SUBJECT_INFO: u32 = 2;
    /// Frame id (dynamic).
    pub const FRAME_INFO: u32 = 5;
    /// Segment poses relative to parent (dynamic).
    pub const LOCAL_SEGMENTS: u32 = 8;
    /// Segment poses in the world frame (dynamic).
    pub const GLOBAL_SEGMENTS: u32 = 9;
    /// Latency samples (dynamic).
    pub const LATENCY_INFO: u32 = 26;
    /// Axis orientation (static).
    pub const APPLICATION_INFO: u32 = 37;
    /// Ping (both directions).
    pub const PING: u32 = 42;
    /// The set of item types offered / wanted.
    pub const OBJECT_ENUMS: u32 = 100_001;
    /// Client asks for a frame (`streaming` = ServerPush).
    pub const REQUEST_FRAME: u32 = 100_002;
    /// Defined keep-alive.
    pub const KEEP_ALIVE: u32 = 100_003;
    /// Per-packet table of contents and "unchanged" static types.
    pub const CONTENTS: u32 = 100_004;
    /// Client asks for the next `count` frames (pre-fetch pull).
    pub const REQUEST_NEXT_FRAME: u32 = 100_008;
}

/// Static item types this crate understands (kept across packets).
pub const STATIC_TYPES: [u32; 3] = [
    item::STREAM_INFO,
    item::SUBJECT_INFO,
    item::APPLICATION_INFO,
];

/// What is wrong with DataStream bytes or a session. Each variant has a counter in [`crate::RxStats`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DsError {
    /// Packet tag is not [`PACKET_TAG`] (the byte stream is garbled; the connection must be reset).
    #[error("packet tag 0x{tag:08x} is not 0x1a2b0001")]
    BadTag {
        /// The tag read.
        tag: u32,
    },
    /// Packet length above [`MAX_PACKET_LEN`].
    #[error("packet length {len} exceeds {max}")]
    PacketTooLong {
        /// The length field.
        len: usize,
        /// The limit.
        max: usize,
    },
    /// An item or field runs past the end of its enclosing item/packet.
    #[error("truncated: need {need} bytes, {got} left")]
    Truncated {
        /// Bytes needed.
        need: usize,
        /// Bytes left.
        got: usize,
    },
    /// An element count larger than the remaining bytes can hold.
    #[error("element count {count} cannot fit the remaining bytes")]
    CountTooLarge {
        /// The count read.
        count: u32,
    },
    /// A subject/segment name is empty or not printable ASCII.
    #[error("invalid name")]
    NameInvalid,
    /// A subject name longer than [`crate::MAX_NAME_LEN`].
    #[error("name is {len} bytes, too long")]
    NameTooLong {
        /// Its length.
        len: usize,
    },
    /// A translation or matrix entry is not finite.
    #[error("non-finite value")]
    NonFinite,
    /// A rotation matrix is not orthonormal with det +1.
    #[error("rotation matrix is not a rotation")]
    BadRotation,
    /// More subjects than a frame holds.
    #[error("too many subjects for one frame")]
    TooManyBodies,
    /// The session broke the protocol sequence (e.g. first packet lacks ObjectEnums).
    #[error("protocol sequence broken")]
    Sequence,
    /// The server declares Y-up axes.
    #[error("server declares Y-up axes")]
    YUp,
}

impl RxStats {
    /// Count one rejected DataStream packet (or session event) under its reason.
    pub fn count_ds(&mut self, e: DsError) {
        let c = match e {
            DsError::BadTag { .. } => &mut self.bad_tag,
            DsError::PacketTooLong { .. } => &mut self.oversize,
            DsError::Truncated { .. } | DsError::CountTooLarge { .. } => &mut self.malformed,
            DsError::NameInvalid | DsError::NameTooLong { .. } => &mut self.bad_name,
            DsError::NonFinite => &mut self.non_finite,
            DsError::BadRotation => &mut self.bad_rotation,
            DsError::TooManyBodies => &mut self.too_many_bodies,
            DsError::Sequence => &mut self.sequence,
            DsError::YUp => &mut self.y_up,
        };
        *c += 1;
    }
}

/// Outcome of looking for one packet at the front of a byte buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split<'a> {
    /// A whole packet: its body (items) and the bytes it occupied including the header.
    Packet {
        /// The items, after the 8-byte header.
        body: &'a [u8],
        /// Header + body length.
        consumed: usize,
    },
    /// Not enough bytes yet; `need` total bytes are required.
    Incomplete {
        /// Total bytes needed (header, or header + body).
        need: usize,
    },
}

/// Find the packet at the front of `buf` (TCP framing: 8-byte header, then `length` bytes).
pub fn split_packet(buf: &[u8]) -> Result<Split<'_>, DsError> {
    let mut r = Reader::new(buf);
    let (Ok(tag), Ok(len)) = (r.u32(), r.u32()) else {
        return Ok(Split::Incomplete {
            need: PACKET_HEADER_LEN,
        });
    };
    if tag != PACKET_TAG {
        return Err(DsError::BadTag { tag });
    }
    let len = len as usize;
    if len > MAX_PACKET_LEN {
        return Err(DsError::PacketTooLong {
            len,
            max: MAX_PACKET_LEN,
        });
    }
    let total = PACKET_HEADER_LEN + len;
    match buf.get(PACKET_HEADER_LEN..total) {
        Some(body) => Ok(Split::Packet {
            body,
            consumed: total,
        }),
        None => Ok(Split::Incomplete { need: total }),
    }
}

/// A bounds-checked little-endian cursor over bytes. Every read either succeeds or returns
/// [`DsError::Truncated`]; it never panics.
#[derive(Debug, Clone, Copy)]
pub struct Reader<'a> {
    buf: &'a [u8],
}

macro_rules! read_le {
    ($name:ident, $t:ty, $n:expr) => {
        /// Read one little-endian value.
        pub fn $name(&mut self) -> Result<$t, DsError> {
            let b: [u8; $n] = self
                .take($n)?
                .try_into()
                .map_err(|_| DsError::Truncated { need: $n, got: 0 })?;
            Ok(<$t>::from_le_bytes(b))
        }
    };
}

impl<'a> Reader<'a> {
    /// A reader over `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        Reader { buf }
    }

    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.buf.len()
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], DsError> {
        if n > self.buf.len() {
            return Err(DsError::Truncated {
                need: n,
                got: self.buf.len(),
            });
        }
        let (head, tail) = self.buf.split_at(n);
        self.buf = tail;
        Ok(head)
    }

    /// One byte.
    pub fn u8(&mut self) -> Result<u8, DsError> {
        let (&b, tail) = self
            .buf
            .split_first()
            .ok_or(DsError::Truncated { need: 1, got: 0 })?;
        self.buf = tail;
        Ok(b)
    }

    read_le!(u32, u32, 4);
    read_le!(u64, u64, 8);
    read_le!(i64, i64, 8);
    read_le!(f32, f32, 4);
    read_le!(f64, f64, 8);

    /// An element count for elements of at least `min_elem` bytes each; refused when they cannot fit.
    pub fn count(&mut self, min_elem: usize) -> Result<u32, DsError> {
        let count = self.u32()?;
        if (count as usize).saturating_mul(min_elem.max(1)) > self.buf.len() {
            return Err(DsError::CountTooLarge { count });
        }
        Ok(count)
    }

    /// A length-prefixed string's bytes.
    pub fn string(&mut self) -> Result<&'a [u8], DsError> {
        let n = self.count(1)?;
        self.take(n as usize)
    }

    /// The next item: its type and payload.
    pub fn item(&mut self) -> Result<(u32, &'a [u8]), DsError> {
        let ty = self.u32()?;
        let len = self.u32()? as usize;
        let payload = self.take(len)?;
        Ok((ty, payload))
    }
}

/// Iterate the items of a packet body; stops after the first error.
pub fn items(body: &[u8]) -> impl Iterator<Item = Result<(u32, &[u8]), DsError>> + '_ {
    let mut r = Reader::new(body);
    let mut failed = false;
    std::iter::from_fn(move || {
        if failed || r.remaining() == 0 {
            return None;
        }
        let it = r.item();
        failed = it.is_err();
        Some(it)
    })
}

/// Builds packets into a reused `Vec` (it keeps its capacity across packets).
#[derive(Debug)]
pub struct Writer<'a> {
    buf: &'a mut Vec<u8>,
    item_start: Option<usize>,
}

impl<'a> Writer<'a> {
    /// Start a packet in `buf` (cleared first).
    pub fn packet(buf: &'a mut Vec<u8>) -> Self {
        buf.clear();
        buf.extend_from_slice(&PACKET_TAG.to_le_bytes());
        buf.extend_from_slice(&0u32.to_le_bytes());
        Writer {
            buf,
            item_start: None,
        }
    }

    fn patch_len(&mut self, at: usize) {
        let len = self.buf.len().saturating_sub(at + 8) as u32;
        if let Some(d) = self.buf.get_mut(at + 4..at + 8) {
            d.copy_from_slice(&len.to_le_bytes());
        }
    }

    /// Open an item of type `ty` (closes any open item first).
    pub fn begin(&mut self, ty: u32) -> &mut Self {
        self.end();
        self.item_start = Some(self.buf.len());
        self.u32(ty).u32(0)
    }

    /// Close the open item, if any.
    pub fn end(&mut self) -> &mut Self {
        if let Some(at) = self.item_start.take() {
            self.patch_len(at);
        }
        self
    }

    /// Close the packet, patching its length; returns the bytes.
    pub fn finish(mut self) -> &'a [u8] {
        self.end();
        self.patch_len(0);
        self.buf
    }

    /// Append raw bytes.
    pub fn bytes(&mut self, b: &[u8]) -> &mut Self {
        self.buf.extend_from_slice(b);
        self
    }
    /// Append one byte.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.bytes(&[v])
    }
    /// Append a u32.
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }
    /// Append a u64.
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }
    /// Append an i64.
    pub fn i64(&mut self, v: i64) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }
    /// Append an f32.
    pub fn f32(&mut self, v: f32) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }
    /// Append an f64.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }
    /// Append a length-prefixed string.
    pub fn string(&mut self, s: &[u8]) -> &mut Self {
        self.u32(s.len() as u32).bytes(s)
    }

    /// ObjectEnums item: a sorted set of item types.
    pub fn object_enums(&mut self, types: &[u32]) -> &mut Self {
        self.begin(item::OBJECT_ENUMS).u32(types.len() as u32);
        for t in types {
            self.u32(*t);
        }
        self.end()
    }

    /// RequestFrame item (`streaming = true` selects ServerPush).
    pub fn request_frame(&mut self, streaming: bool) -> &mut Self {
        self.begin(item::REQUEST_FRAME)
            .u8(u8::from(streaming))
            .end()
    }

    /// RequestNextFrame item.
    pub fn request_next_frame(&mut self, count: u32) -> &mut Self {
        self.begin(item::REQUEST_NEXT_FRAME).u32(count).end()
    }

    /// Contents item: `(type, count)` pairs and the static types unchanged since the last packet.
    pub fn contents(&mut self, counts: &[(u32, u32)], unchanged: &[u32]) -> &mut Self {
        self.begin(item::CONTENTS).u32(counts.len() as u32);
        for (t, n) in counts {
            self.u32(*t).u32(*n);
        }
        self.u32(unchanged.len() as u32);
        for t in unchanged {
            self.u32(*t);
        }
        self.end()
    }

    /// StreamInfo item: frame period in 135 MHz ticks.
    pub fn stream_info(&mut self, period_ticks: i64) -> &mut Self {
        self.begin(item::STREAM_INFO).i64(period_ticks).end()
    }

    /// SubjectInfo item for a subject with one segment of the same name, no markers.
    pub fn subject_info(&mut self, subject_id: u32, name: &[u8], segment_id: u32) -> &mut Self {
        self.begin(item::SUBJECT_INFO).u32(subject_id).string(name);
        self.u32(1).u32(0).u32(segment_id);
        for _ in 0..6 {
            self.f32(0.0);
        }
        self.string(name).u32(0).u32(0).end()
    }

    /// FrameInfo item.
    pub fn frame_info(&mut self, frame_id: u32) -> &mut Self {
        self.begin(item::FRAME_INFO).u32(frame_id).end()
    }

    /// GlobalSegments item: `(segment id, translation mm, row-major rotation)` per segment.
    pub fn global_segments(
        &mut self,
        subject_id: u32,
        segs: &[(u32, [f64; 3], [f64; 9])],
    ) -> &mut Self {
        self.begin(item::GLOBAL_SEGMENTS)
            .u32(subject_id)
            .u32(segs.len() as u32);
        for (id, t, r) in segs {
            self.u32(*id);
            for v in t.iter().chain(r) {
                self.f64(*v);
            }
        }
        self.end()
    }

    /// LatencyInfo item: `(sample name, seconds)`.
    pub fn latency_info(&mut self, samples: &[(&[u8], f64)]) -> &mut Self {
        self.begin(item::LATENCY_INFO).u32(samples.len() as u32);
        for (n, s) in samples {
            self.string(n).f64(*s);
        }
        self.end()
    }

    /// ApplicationInfo item: axis orientation (0 = Z-up, 1 = Y-up).
    pub fn application_info(&mut self, axis: u8) -> &mut Self {
        self.begin(item::APPLICATION_INFO).u8(axis).end()
    }

    /// Ping item.
    pub fn ping(&mut self, id: u64) -> &mut Self {
        self.begin(item::PING).u64(id).end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_frame_bytes_match_the_observed_client() {
        // mocap.md §2.4: `01002b1a 09000000 a2860100 01000000 01`.
        let mut v = Vec::new();
        let mut w = Writer::packet(&mut v);
        w.request_frame(true);
        let b = w.finish();
        assert_eq!(
            b,
            [0x01, 0x00, 0x2b, 0x1a, 9, 0, 0, 0, 0xa2, 0x86, 0x01, 0, 1, 0, 0, 0, 1]
        );
    }

    #[test]
    fn split_and_items() {
        let mut v = Vec::new();
        let mut w = Writer::packet(&mut v);
        w.frame_info(7).stream_info(675_000);
        let b = w.finish().to_vec();
        assert_eq!(
            split_packet(&b[..7]).unwrap(),
            Split::Incomplete { need: 8 }
        );
        assert_eq!(
            split_packet(&b[..9]).unwrap(),
            Split::Incomplete { need: b.len() }
        );
        let Split::Packet { body, consumed } = split_packet(&b).unwrap() else {
            panic!()
        };
        assert_eq!(consumed, b.len());
        let its: Vec<_> = items(body).collect::<Result<_, _>>().unwrap();
        assert_eq!(its[0], (item::FRAME_INFO, &7u32.to_le_bytes()[..]));
        assert_eq!(its[1].0, item::STREAM_INFO);
        let mut bad = b.clone();
        bad[3] = 0;
        assert!(matches!(split_packet(&bad), Err(DsError::BadTag { .. })));
    }

    #[test]
    fn reader_refuses_huge_counts() {
        let b = [0xff, 0xff, 0xff, 0x7f, 1, 2];
        assert_eq!(
            Reader::new(&b).string().unwrap_err(),
            DsError::CountTooLarge { count: 0x7fff_ffff }
        );
    }
}
