//! DataStream client session state (pure): the static items kept across packets with the Contents
//! "unchanged" rule, and the decoding of one packet into a [`MocapFrame`] (GlobalSegments mm →
//! m, row-major matrix → quaternion, a missing segment = occluded). No sockets, no clock.

use super::wire::{item, items, DsError, Reader, STATIC_TYPES, STREAM_CLOCK_HZ};
use crate::body::{Body, BodyName, MocapFrame, Quat};
use crate::rot::quat_from_matrix;
use crate::source::RxStats;
use flocktime::{Duration, Instant};

/// Most types an "unchanged" set may list that we remember (more are ignored).
const MAX_UNCHANGED: usize = 16;

/// One subject as declared by SubjectInfo: the segment whose name equals the subject's (or the
/// first segment) carries the body pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SubjectStatic {
    /// Server subject id.
    pub id: u32,
    /// Subject name.
    pub name: BodyName,
    /// Segment id used for the pose.
    pub segment_id: u32,
}

/// The static state: what the last static-bearing packet said, per static item type.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StaticState {
    /// StreamInfo frame period, 135 MHz ticks.
    pub period_ticks: Option<i64>,
    /// SubjectInfo items, in wire order.
    pub subjects: Vec<SubjectStatic>,
    /// ApplicationInfo axis byte (0 = Z-up, 1 = Y-up).
    pub axis: Option<u8>,
}

impl StaticState {
    /// The frame period from StreamInfo.
    pub fn period(&self) -> Option<Duration> {
        let t = self.period_ticks.filter(|t| *t > 0)?;
        Some(Duration::from_secs_f64(t as f64 / STREAM_CLOCK_HZ))
    }

    fn clear_type(&mut self, ty: u32) {
        match ty {
            item::STREAM_INFO => self.period_ticks = None,
            item::SUBJECT_INFO => self.subjects.clear(),
            item::APPLICATION_INFO => self.axis = None,
            _ => {}
        }
    }

    fn copy_type(&mut self, ty: u32, from: &StaticState) {
        match ty {
            item::STREAM_INFO => self.period_ticks = from.period_ticks,
            item::SUBJECT_INFO => {
                self.subjects.clear();
                self.subjects.extend_from_slice(&from.subjects);
            }
            item::APPLICATION_INFO => self.axis = from.axis,
            _ => {}
        }
    }
}

/// What a packet turned out to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PacketKind {
    /// It carried ObjectEnums (the server's offer; see [`DsState::offered`]).
    ObjectEnums,
    /// It carried a frame (FrameInfo); the output frame was filled.
    Frame,
    /// Anything else (pings, keep-alives, static-only updates).
    Other,
}

/// The client's view of a DataStream session.
#[derive(Debug, Default)]
pub struct DsState {
    statics: StaticState,
    scratch: StaticState,
    offered: Vec<u32>,
}

fn parse_subject(p: &[u8]) -> Result<(u32, &[u8], Option<u32>), DsError> {
    let mut r = Reader::new(p);
    let id = r.u32()?;
    let name = r.string()?;
    let nseg = r.count(4 + 4 + 24 + 4)?;
    let mut first = None;
    let mut same = None;
    for _ in 0..nseg {
        let _parent = r.u32()?;
        let seg = r.u32()?;
        r.take(24)?;
        let seg_name = r.string()?;
        first = first.or(Some(seg));
        if same.is_none() && seg_name == name {
            same = Some(seg);
        }
    }
    // Markers and attachments: validate the structure, contents unused.
    let nmark = r.count(8)?;
    for _ in 0..nmark {
        r.u32()?;
        r.string()?;
    }
    let natt = r.count(8)?;
    r.take(natt as usize * 8)?;
    Ok((id, name, same.or(first)))
}

/// Translation (mm) and row-major rotation of one segment.
type SegPose = ([f64; 3], [f64; 9]);

fn parse_segments(p: &[u8], want: u32) -> Result<(u32, Option<SegPose>), DsError> {
    let mut r = Reader::new(p);
    let subject = r.u32()?;
    let n = r.count(4 + 8 * 12)?;
    let mut found = None;
    for _ in 0..n {
        let seg = r.u32()?;
        let mut t = [0.0; 3];
        for v in t.iter_mut() {
            *v = r.f64()?;
        }
        let mut m = [0.0; 9];
        for v in m.iter_mut() {
            *v = r.f64()?;
        }
        if seg == want && found.is_none() {
            found = Some((t, m));
        }
    }
    Ok((subject, found))
}

fn segment_body(name: BodyName, t_mm: [f64; 3], m: &[f64; 9]) -> Result<Body, DsError> {
    if t_mm.iter().chain(m).any(|v| !v.is_finite()) {
        return Err(DsError::NonFinite);
    }
    let quat = quat_from_matrix(m).ok_or(DsError::BadRotation)?;
    Ok(Body {
        name,
        pos_m: [t_mm[0] * 1e-3, t_mm[1] * 1e-3, t_mm[2] * 1e-3],
        quat,
        occluded: false,
    })
}

impl DsState {
    /// A fresh session (call again after a reconnect).
    pub fn new() -> Self {
        Self::default()
    }

    /// The static state now in force.
    pub fn statics(&self) -> &StaticState {
        &self.statics
    }

    /// The item types the server offered in its ObjectEnums.
    pub fn offered(&self) -> &[u32] {
        &self.offered
    }

    /// Digest one packet body. Fills `out` and returns [`PacketKind::Frame`] when it carries a
    /// frame. Per-subject defects (bad name, non-finite value, bad rotation) are counted in `stats`
    /// and that body is reported occluded; structural defects reject the packet.
    pub fn on_packet(
        &mut self,
        body: &[u8],
        rx_time: Instant,
        out: &mut MocapFrame,
        stats: &mut RxStats,
    ) -> Result<PacketKind, DsError> {
        // Pass 1: structure, Contents, statics present, FrameInfo, ObjectEnums.
        let mut unchanged = [0u32; MAX_UNCHANGED];
        let mut n_unchanged = 0usize;
        let mut has_static = false;
        let mut frame_id = None;
        let mut enums = None;
        for it in items(body) {
            let (ty, p) = it?;
            match ty {
                item::CONTENTS => {
                    let mut r = Reader::new(p);
                    let n = r.count(8)?;
                    r.take(n as usize * 8)?;
                    let m = r.count(4)?;
                    for _ in 0..m {
                        let t = r.u32()?;
                        if let Some(slot) = unchanged.get_mut(n_unchanged) {
                            *slot = t;
                            n_unchanged += 1;
                        }
                    }
                }
                item::FRAME_INFO => frame_id = Some(Reader::new(p).u32()?),
                item::OBJECT_ENUMS => enums = Some(p),
                t if STATIC_TYPES.contains(&t) => has_static = true,
                _ => {}
            }
        }
        if let Some(p) = enums {
            let mut r = Reader::new(p);
            let n = r.count(4)?;
            self.offered.clear();
            for _ in 0..n {
                self.offered.push(r.u32()?);
            }
        }
        let unchanged = unchanged.get(..n_unchanged).unwrap_or(&[]);
        if has_static {
            self.update_statics(body, unchanged, stats)?;
        }
        if self.statics.axis == Some(1) {
            return Err(DsError::YUp);
        }
        let Some(frame_id) = frame_id else {
            return Ok(if enums.is_some() {
                PacketKind::ObjectEnums
            } else {
                PacketKind::Other
            });
        };
        // Pass 2: the frame.
        out.frame_no = frame_id;
        out.rx_time = rx_time;
        out.frame_period = self.statics.period();
        out.server_latency = None;
        out.bodies.clear();
        for s in &self.statics.subjects {
            let b = Body {
                name: s.name,
                pos_m: [0.0; 3],
                quat: Quat::default(),
                occluded: true,
            };
            if out.bodies.push(b).is_err() {
                stats.too_many_bodies += 1;
                break;
            }
        }
        let mut latency_s = None;
        for it in items(body) {
            let (ty, p) = it?;
            match ty {
                item::LATENCY_INFO => {
                    let mut r = Reader::new(p);
                    let n = r.count(12)?;
                    let mut sum = 0.0;
                    for _ in 0..n {
                        r.string()?;
                        sum += r.f64()?;
                    }
                    latency_s = Some(sum);
                }
                item::GLOBAL_SEGMENTS => {
                    let subject = Reader::new(p).u32()?;
                    let Some((idx, s)) = self
                        .statics
                        .subjects
                        .iter()
                        .enumerate()
                        .find(|(_, s)| s.id == subject)
                    else {
                        continue;
                    };
                    let (_, found) = parse_segments(p, s.segment_id)?;
                    let Some((t, m)) = found else { continue };
                    match segment_body(s.name, t, &m) {
                        Ok(b) => {
                            if let Some(slot) = out.bodies.as_mut_slice().get_mut(idx) {
                                *slot = b;
                            }
                        }
                        Err(e) => stats.count_ds(e),
                    }
                }
                _ => {}
            }
        }
        out.server_latency = latency_s
            .filter(|s| s.is_finite() && *s >= 0.0 && *s < 3600.0)
            .map(Duration::from_secs_f64);
        Ok(PacketKind::Frame)
    }

    fn update_statics(
        &mut self,
        body: &[u8],
        unchanged: &[u32],
        stats: &mut RxStats,
    ) -> Result<(), DsError> {
        let mut next = std::mem::take(&mut self.scratch);
        for ty in STATIC_TYPES {
            if unchanged.contains(&ty) {
                next.copy_type(ty, &self.statics);
            } else {
                next.clear_type(ty);
            }
        }
        for it in items(body) {
            let (ty, p) = it?;
            if unchanged.contains(&ty) {
                continue;
            }
            match ty {
                item::STREAM_INFO => next.period_ticks = Some(Reader::new(p).i64()?),
                item::APPLICATION_INFO => next.axis = Some(Reader::new(p).u8()?),
                item::SUBJECT_INFO => {
                    let (id, name, seg) = parse_subject(p)?;
                    let name = match BodyName::from_bytes(name) {
                        Ok(n) => n,
                        Err(crate::body::NameError::TooLong { len, .. }) => {
                            stats.count_ds(DsError::NameTooLong { len });
                            continue;
                        }
                        Err(_) => {
                            stats.count_ds(DsError::NameInvalid);
                            continue;
                        }
                    };
                    let Some(segment_id) = seg else { continue };
                    next.subjects.push(SubjectStatic {
                        id,
                        name,
                        segment_id,
                    });
                }
                _ => {}
            }
        }
        self.scratch = std::mem::replace(&mut self.statics, next);
        Ok(())
    }
}
