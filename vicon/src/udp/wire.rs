//! The Vicon Tracker "UDP object stream" datagram codec (mocap.md §1.2): a strict, allocation-free
//! parse into a borrowed view, the matching emit, and the conversion to a [`MocapFrame`] (mm → m,
//! Euler XYZ → quaternion), and [`RxStats::count_udp`] (the counter for each [`UdpError`]).
//! No sockets here.
//!
//! Layout (little-endian, packed): `u32 frame_no, u8 items`, then per item `u8 id (0 = object),
//! u16 data_size (72), char[24] name (NUL-terminated), f64 trans_mm[3], f64 rot_xyz_rad[3]`.

use crate::body::{Body, BodyName, MocapFrame, Quat};
use crate::rot::quat_from_euler_xyz;
use crate::source::RxStats;
use flocktime::Instant;

/// Header bytes: frame number (4) and item count (1).
pub const HEADER_LEN: usize = 5;
/// Item header bytes: id (1) and data size (2).
pub const ITEM_HEADER_LEN: usize = 3;
/// Data size of an object item.
pub const OBJECT_DATA_LEN: usize = 72;
/// Stride of an object item.
pub const ITEM_LEN: usize = ITEM_HEADER_LEN + OBJECT_DATA_LEN;
/// Width of the NUL-padded name field.
pub const NAME_FIELD_LEN: usize = 24;
/// Item id of an object.
pub const ITEM_ID_OBJECT: u8 = 0;
/// Largest datagram Tracker sends (and the receive buffer size); holds 13 objects.
pub const MAX_DATAGRAM_LEN: usize = 1024;

mod field {
    use core::ops::Range;
    pub const FRAME_NO: Range<usize> = 0..4;
    pub const ITEMS: usize = 4;
    // Offsets inside an item.
    pub const ID: usize = 0;
    pub const SIZE: Range<usize> = 1..3;
    pub const NAME: Range<usize> = 3..27;
    pub const VALUES: usize = 27;
}

/// What is wrong with a datagram. Every variant has a counter in the receiver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum UdpError {
    /// Shorter than the 5-byte header.
    #[error("datagram truncated: need {need} bytes, got {got}")]
    Truncated {
        /// Bytes needed.
        need: usize,
        /// Bytes present.
        got: usize,
    },
    /// `items × 75 + 5` exceeds the datagram length.
    #[error("{items} items need {need} bytes but the datagram has {got}")]
    ItemCount {
        /// Declared item count.
        items: u8,
        /// Bytes those items need.
        need: usize,
        /// Datagram length.
        got: usize,
    },
    /// An item id other than 0 (object).
    #[error("item {index}: unknown item id {id}")]
    ItemId {
        /// Item index.
        index: u8,
        /// The id.
        id: u8,
    },
    /// An object item whose data size is not 72.
    #[error("item {index}: data size {size}, expected 72")]
    ItemSize {
        /// Item index.
        index: u8,
        /// The size field.
        size: u16,
    },
    /// No NUL within the 24-byte name field (names are at most 23 bytes).
    #[error("item {index}: name not NUL-terminated")]
    NameUnterminated {
        /// Item index.
        index: u8,
    },
    /// Empty name or a byte outside printable ASCII before the NUL.
    #[error("item {index}: empty or non-printable name")]
    NameInvalid {
        /// Item index.
        index: u8,
    },
    /// A translation or rotation value is NaN or infinite.
    #[error("item {index}: non-finite value")]
    NonFinite {
        /// Item index.
        index: u8,
    },
    /// More items than a [`MocapFrame`] holds.
    #[error("{items} items exceed the frame capacity")]
    TooManyBodies {
        /// Declared item count.
        items: u8,
    },
    /// Emit: the output buffer is too small.
    #[error("emit buffer too small: need {need}, got {got}")]
    BufferTooSmall {
        /// Bytes needed.
        need: usize,
        /// Bytes available.
        got: usize,
    },
    /// Emit: more than 255 items, or a name longer than 23 bytes / not printable.
    #[error("emit: item cannot be encoded")]
    Unencodable,
}

impl RxStats {
    /// Count one rejected UDP datagram under its reason.
    pub fn count_udp(&mut self, e: UdpError) {
        let c = match e {
            UdpError::Truncated { .. } => &mut self.truncated,
            UdpError::ItemCount { .. } => &mut self.item_count,
            UdpError::ItemId { .. } => &mut self.item_id,
            UdpError::ItemSize { .. } => &mut self.item_size,
            UdpError::NameUnterminated { .. } | UdpError::NameInvalid { .. } => &mut self.bad_name,
            UdpError::NonFinite { .. } => &mut self.non_finite,
            UdpError::TooManyBodies { .. } => &mut self.too_many_bodies,
            UdpError::BufferTooSmall { .. } | UdpError::Unencodable => &mut self.malformed,
        };
        *c += 1;
    }
}

/// One object item, borrowed from the datagram; values exactly as on the wire.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectItem<'a> {
    /// Object name (1..=23 printable ASCII bytes).
    pub name: &'a str,
    /// Translation, millimetres, world frame.
    pub trans_mm: [f64; 3],
    /// Euler XYZ angles in radians, R = Rx·Ry·Rz.
    pub rot_xyz_rad: [f64; 3],
}

impl ObjectItem<'_> {
    /// True when all six values are exactly zero, which Tracker parsers read as "not tracked".
    pub fn is_zero(&self) -> bool {
        self.trans_mm
            .iter()
            .chain(&self.rot_xyz_rad)
            .all(|v| *v == 0.0)
    }

    /// The body in SI units (mm → m, Euler → quaternion); an all-zero item is marked occluded.
    pub fn to_body(&self) -> Result<Body, UdpError> {
        let name = BodyName::from_str(self.name).map_err(|_| UdpError::Unencodable)?;
        if self.is_zero() {
            return Ok(Body {
                name,
                pos_m: [0.0; 3],
                quat: Quat::default(),
                occluded: true,
            });
        }
        let [x, y, z] = self.trans_mm;
        let [rx, ry, rz] = self.rot_xyz_rad;
        Ok(Body {
            name,
            pos_m: [x * 1e-3, y * 1e-3, z * 1e-3],
            quat: quat_from_euler_xyz(rx, ry, rz),
            occluded: false,
        })
    }
}

/// A datagram that passed every check; iterating it cannot fail.
#[derive(Debug, Clone, Copy)]
pub struct ObjectStream<'a> {
    frame_no: u32,
    items: u8,
    buf: &'a [u8],
}

fn le_f64(b: &[u8], at: usize) -> f64 {
    b.get(at..at + 8)
        .and_then(|s| <[u8; 8]>::try_from(s).ok())
        .map_or(f64::NAN, f64::from_le_bytes)
}

fn item_at(buf: &[u8], k: usize) -> &[u8] {
    let start = HEADER_LEN + ITEM_LEN * k;
    buf.get(start..start + ITEM_LEN).unwrap_or(&[])
}

fn name_of(item: &[u8], index: u8) -> Result<&str, UdpError> {
    let field = item.get(field::NAME).unwrap_or(&[]);
    let len = field
        .iter()
        .position(|&c| c == 0)
        .ok_or(UdpError::NameUnterminated { index })?;
    let name = field.get(..len).unwrap_or(&[]);
    if name.is_empty() || name.iter().any(|c| !(0x20..=0x7e).contains(c)) {
        return Err(UdpError::NameInvalid { index });
    }
    std::str::from_utf8(name).map_err(|_| UdpError::NameInvalid { index })
}

fn values_of(item: &[u8]) -> [f64; 6] {
    let mut v = [0.0; 6];
    for (i, slot) in v.iter_mut().enumerate() {
        *slot = le_f64(item, field::VALUES + 8 * i);
    }
    v
}

impl<'a> ObjectStream<'a> {
    /// Check `buf` completely: header, item count against length, each item's id, size, name and
    /// values. Bytes after the last item (padding to 256/512/1024) are ignored.
    pub fn parse(buf: &'a [u8]) -> Result<Self, UdpError> {
        let (frame_no, items) = match (buf.get(field::FRAME_NO), buf.get(field::ITEMS)) {
            (Some(f), Some(&n)) => {
                let f: [u8; 4] = f.try_into().map_err(|_| UdpError::Truncated {
                    need: HEADER_LEN,
                    got: buf.len(),
                })?;
                (u32::from_le_bytes(f), n)
            }
            _ => {
                return Err(UdpError::Truncated {
                    need: HEADER_LEN,
                    got: buf.len(),
                })
            }
        };
        let need = HEADER_LEN + ITEM_LEN * usize::from(items);
        if need > buf.len() {
            return Err(UdpError::ItemCount {
                items,
                need,
                got: buf.len(),
            });
        }
        if usize::from(items) > crate::body::MAX_BODIES {
            return Err(UdpError::TooManyBodies { items });
        }
        for index in 0..items {
            let item = item_at(buf, usize::from(index));
            let id = item.get(field::ID).copied().unwrap_or(u8::MAX);
            if id != ITEM_ID_OBJECT {
                return Err(UdpError::ItemId { index, id });
            }
            let size = item
                .get(field::SIZE)
                .and_then(|s| <[u8; 2]>::try_from(s).ok())
                .map_or(0, u16::from_le_bytes);
            if usize::from(size) != OBJECT_DATA_LEN {
                return Err(UdpError::ItemSize { index, size });
            }
            name_of(item, index)?;
            if values_of(item).iter().any(|v| !v.is_finite()) {
                return Err(UdpError::NonFinite { index });
            }
        }
        Ok(ObjectStream {
            frame_no,
            items,
            buf,
        })
    }

    /// Tracker frame number.
    pub fn frame_no(&self) -> u32 {
        self.frame_no
    }

    /// Number of object items.
    pub fn len(&self) -> usize {
        usize::from(self.items)
    }

    /// True when the datagram carries no objects.
    pub fn is_empty(&self) -> bool {
        self.items == 0
    }

    /// The object items, in wire order.
    pub fn items(&self) -> impl Iterator<Item = ObjectItem<'a>> + 'a {
        let buf = self.buf;
        (0..self.items).map(move |index| {
            let item = item_at(buf, usize::from(index));
            let v = values_of(item);
            ObjectItem {
                name: name_of(item, index).unwrap_or(""),
                trans_mm: [v[0], v[1], v[2]],
                rot_xyz_rad: [v[3], v[4], v[5]],
            }
        })
    }

    /// Fill `out` with this datagram's frame (frame number, `rx_time`, bodies in SI units).
    pub fn to_frame(&self, rx_time: Instant, out: &mut MocapFrame) -> Result<(), UdpError> {
        out.frame_no = self.frame_no;
        out.rx_time = rx_time;
        out.server_latency = None;
        out.frame_period = None;
        out.conflicted = 0;
        out.bodies.clear();
        for item in self.items() {
            let body = item.to_body()?;
            out.bodies
                .push(body)
                .map_err(|_| UdpError::TooManyBodies { items: self.items })?;
        }
        Ok(())
    }
}

/// What [`decode_lenient`] kept of a datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decoded {
    /// Tracker frame number.
    pub frame_no: u32,
    /// Items the header declares.
    pub declared: u8,
    /// Items skipped (bad id, size, name or value, past the end, beyond the frame capacity).
    pub skipped: usize,
}

/// Check one item at `at` of `buf`; `Ok(Some(end, item))` for a good object, `Ok(None)` plus
/// the error for an item skipped by its size field, `Err` when the walk cannot go on.
fn walk_item(
    buf: &[u8],
    at: usize,
    index: u8,
) -> Result<(usize, Result<ObjectItem<'_>, UdpError>), UdpError> {
    let len = buf.len();
    let past = UdpError::ItemCount {
        items: index.saturating_add(1),
        need: at + ITEM_LEN,
        got: len,
    };
    let head = buf.get(at..at + ITEM_HEADER_LEN).ok_or(past)?;
    let id = head.first().copied().unwrap_or(u8::MAX);
    let size = head
        .get(1..3)
        .and_then(|s| <[u8; 2]>::try_from(s).ok())
        .map_or(0, u16::from_le_bytes);
    let end = at + ITEM_HEADER_LEN + usize::from(size);
    if end > len {
        return Err(past);
    }
    if id != ITEM_ID_OBJECT {
        return Ok((end, Err(UdpError::ItemId { index, id })));
    }
    if usize::from(size) != OBJECT_DATA_LEN {
        return Ok((end, Err(UdpError::ItemSize { index, size })));
    }
    let item = buf.get(at..end).unwrap_or(&[]);
    let name = match name_of(item, index) {
        Ok(n) => n,
        Err(e) => return Ok((end, Err(e))),
    };
    let v = values_of(item);
    if v.iter().any(|x| !x.is_finite()) {
        return Ok((end, Err(UdpError::NonFinite { index })));
    }
    Ok((
        end,
        Ok(ObjectItem {
            name,
            trans_mm: [v[0], v[1], v[2]],
            rot_xyz_rad: [v[3], v[4], v[5]],
        }),
    ))
}

/// Decode what can be kept of a datagram into `out` (mocap.md §5): items are walked by their
/// size field, so an item with an unknown id, a wrong size, a bad name or a non-finite value is
/// skipped and the other bodies are kept (as UoBFlightLab/vicon_udp `UDPInterface.hpp` skips
/// unknown items by `ItemDataSize`). The walk stops at an item that runs past the end; the
/// items before it are kept. `Err` only when the header is short or no declared item could be
/// kept (then the error is the first item's). Trailing padding is ignored. No allocation.
pub fn decode_lenient(
    buf: &[u8],
    rx_time: Instant,
    out: &mut MocapFrame,
) -> Result<Decoded, UdpError> {
    let truncated = UdpError::Truncated {
        need: HEADER_LEN,
        got: buf.len(),
    };
    let frame_no = buf
        .get(field::FRAME_NO)
        .and_then(|f| <[u8; 4]>::try_from(f).ok())
        .map(u32::from_le_bytes)
        .ok_or(truncated)?;
    let declared = buf.get(field::ITEMS).copied().ok_or(truncated)?;
    out.frame_no = frame_no;
    out.rx_time = rx_time;
    out.server_latency = None;
    out.frame_period = None;
    out.conflicted = 0;
    out.bodies.clear();
    let mut first_err = None;
    let mut skipped = 0usize;
    let mut at = HEADER_LEN;
    for index in 0..declared {
        let (end, item) = match walk_item(buf, at, index) {
            Ok(r) => r,
            Err(e) => {
                first_err.get_or_insert(e);
                skipped += usize::from(declared - index);
                break;
            }
        };
        at = end;
        let body = item.and_then(|i| i.to_body());
        match body {
            Ok(b) => {
                if out.bodies.push(b).is_err() {
                    first_err.get_or_insert(UdpError::TooManyBodies { items: declared });
                    skipped += 1;
                }
            }
            Err(e) => {
                first_err.get_or_insert(e);
                skipped += 1;
            }
        }
    }
    match first_err {
        Some(e) if out.bodies.is_empty() => Err(e),
        _ => Ok(Decoded {
            frame_no,
            declared,
            skipped,
        }),
    }
}

/// Bytes an emitted datagram with `items` objects occupies (before padding).
pub fn buffer_len(items: usize) -> usize {
    HEADER_LEN + ITEM_LEN * items
}

/// Write a datagram into `buf`; returns its length. With `pad_to`, zero-pad up to that length
/// (Tracker appears to pad to 256/512/1024). Mirrors [`ObjectStream::parse`].
pub fn emit(
    frame_no: u32,
    items: &[ObjectItem<'_>],
    pad_to: Option<usize>,
    buf: &mut [u8],
) -> Result<usize, UdpError> {
    let count = u8::try_from(items.len()).map_err(|_| UdpError::Unencodable)?;
    let body_len = buffer_len(items.len());
    let total = pad_to.map_or(body_len, |p| p.max(body_len));
    if buf.len() < total {
        return Err(UdpError::BufferTooSmall {
            need: total,
            got: buf.len(),
        });
    }
    let out = buf.get_mut(..total).ok_or(UdpError::BufferTooSmall {
        need: total,
        got: 0,
    })?;
    out.fill(0);
    let (header, rest) = out.split_at_mut(HEADER_LEN);
    header.copy_from_slice(&[0; HEADER_LEN]);
    if let Some(f) = header.get_mut(field::FRAME_NO) {
        f.copy_from_slice(&frame_no.to_le_bytes());
    }
    if let Some(n) = header.get_mut(field::ITEMS) {
        *n = count;
    }
    for (item, chunk) in items.iter().zip(rest.chunks_exact_mut(ITEM_LEN)) {
        let name = item.name.as_bytes();
        if name.is_empty()
            || name.len() >= NAME_FIELD_LEN
            || name.iter().any(|c| !(0x20..=0x7e).contains(c))
        {
            return Err(UdpError::Unencodable);
        }
        if let Some(id) = chunk.get_mut(field::ID) {
            *id = ITEM_ID_OBJECT;
        }
        if let Some(s) = chunk.get_mut(field::SIZE) {
            s.copy_from_slice(&(OBJECT_DATA_LEN as u16).to_le_bytes());
        }
        if let Some(n) = chunk.get_mut(field::NAME.start..field::NAME.start + name.len()) {
            n.copy_from_slice(name);
        }
        let values = item.trans_mm.iter().chain(&item.rot_xyz_rad);
        for (i, v) in values.enumerate() {
            let at = field::VALUES + 8 * i;
            if let Some(d) = chunk.get_mut(at..at + 8) {
                d.copy_from_slice(&v.to_le_bytes());
            }
        }
    }
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> [ObjectItem<'static>; 2] {
        [
            ObjectItem {
                name: "cf1",
                trans_mm: [1000.0, -250.5, 300.0],
                rot_xyz_rad: [0.0, 0.0, 0.5],
            },
            ObjectItem {
                name: "cf2",
                trans_mm: [0.0, 0.0, 1.0],
                rot_xyz_rad: [0.1, -0.2, 3.0],
            },
        ]
    }

    #[test]
    fn emit_then_parse() {
        let mut buf = [0u8; MAX_DATAGRAM_LEN];
        let n = emit(77, &sample(), Some(256), &mut buf).unwrap();
        assert_eq!(n, 256);
        let s = ObjectStream::parse(&buf[..n]).unwrap();
        assert_eq!(s.frame_no(), 77);
        let got: Vec<_> = s.items().collect();
        assert_eq!(got, sample());
    }

    #[test]
    fn rejects_each_defect() {
        let mut buf = [0u8; 256];
        let n = emit(1, &sample(), None, &mut buf).unwrap();
        assert_eq!(n, 155);
        assert_eq!(
            ObjectStream::parse(&buf[..4]).unwrap_err(),
            UdpError::Truncated { need: 5, got: 4 }
        );
        assert!(matches!(
            ObjectStream::parse(&buf[..154]),
            Err(UdpError::ItemCount { items: 2, .. })
        ));
        let mut b = buf;
        b[5 + 75] = 1;
        assert_eq!(
            ObjectStream::parse(&b[..n]).unwrap_err(),
            UdpError::ItemId { index: 1, id: 1 }
        );
        let mut b = buf;
        b[6] = 71;
        assert_eq!(
            ObjectStream::parse(&b[..n]).unwrap_err(),
            UdpError::ItemSize { index: 0, size: 71 }
        );
        let mut b = buf;
        b[8..32].fill(b'a');
        assert_eq!(
            ObjectStream::parse(&b[..n]).unwrap_err(),
            UdpError::NameUnterminated { index: 0 }
        );
        let mut b = buf;
        b[8] = 0;
        assert_eq!(
            ObjectStream::parse(&b[..n]).unwrap_err(),
            UdpError::NameInvalid { index: 0 }
        );
        let mut b = buf;
        b[32..40].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(
            ObjectStream::parse(&b[..n]).unwrap_err(),
            UdpError::NonFinite { index: 0 }
        );
    }

    #[test]
    fn a_bad_item_costs_only_itself() {
        let three = [sample()[0], sample()[1], sample()[0]];
        let mut buf = [0u8; 256];
        let n = emit(9, &three, None, &mut buf).unwrap();
        let mut f = MocapFrame::default();
        // Item 1: an unknown id (skipped by its size field); item 2: a NaN.
        let mut b = buf;
        b[5 + 75] = 4;
        b[5 + 150 + 27..5 + 150 + 35].copy_from_slice(&f64::NAN.to_le_bytes());
        let d = decode_lenient(&b[..n], Instant::ZERO, &mut f).unwrap();
        assert_eq!((d.frame_no, d.declared, d.skipped), (9, 3, 2));
        assert_eq!(f.bodies.len(), 1);
        assert_eq!(f.bodies.as_slice()[0].name.as_str(), "cf1");
        // An item of another size (here 10 bytes of data) is stepped over by its size field.
        let mut v = buf[..5].to_vec();
        v.extend_from_slice(&[7, 10, 0]);
        v.extend_from_slice(&[0xee; 10]);
        v.extend_from_slice(&buf[5 + 75..n]);
        v[4] = 3;
        let d = decode_lenient(&v, Instant::ZERO, &mut f).unwrap();
        assert_eq!((d.skipped, f.bodies.len()), (1, 2));
        assert_eq!(f.bodies.as_slice()[0].name.as_str(), "cf2");
        // A declared count beyond the datagram keeps the items that are there.
        let mut b = buf;
        b[4] = 5;
        let d = decode_lenient(&b[..n], Instant::ZERO, &mut f).unwrap();
        assert_eq!((d.skipped, f.bodies.len()), (2, 3));
        // Nothing keepable: the first item's error.
        let mut b = buf;
        b[4] = 1;
        b[5] = 2;
        assert_eq!(
            decode_lenient(&b[..n], Instant::ZERO, &mut f),
            Err(UdpError::ItemId { index: 0, id: 2 })
        );
        assert!(matches!(
            decode_lenient(&b[..3], Instant::ZERO, &mut f),
            Err(UdpError::Truncated { .. })
        ));
    }

    #[test]
    fn converts_units() {
        let mut buf = [0u8; 256];
        let n = emit(5, &sample(), None, &mut buf).unwrap();
        let mut f = MocapFrame::default();
        ObjectStream::parse(&buf[..n])
            .unwrap()
            .to_frame(Instant::from_micros(9), &mut f)
            .unwrap();
        let b = f.bodies.find("cf1").unwrap();
        assert_eq!(b.pos_m, [1.0, -0.2505, 0.3]);
        assert!((b.quat.z - 0.25_f64.sin()).abs() < 1e-12);
    }
}
