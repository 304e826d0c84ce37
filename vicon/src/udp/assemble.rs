//! Frames split over several datagrams (pure, no clock, no I/O): Tracker sends one datagram per
//! at most 13 objects (1024 bytes, mocap.md §1.3), all under one frame number. The assembler
//! merges the parts of a frame number and hands the frame on as soon as every expected body
//! is in it (the configured ones, or, with none configured, those of the previous frame);
//! otherwise when the next frame number starts or a timeout after its first
//! part (then incomplete: the missing bodies age towards stale like a lost frame). Two
//! different poses of one body under one frame number are a conflict: that body is marked in
//! [`MocapFrame::conflicted`] and must not be used. The same pose twice is a duplicate part.
//!
//! Emulation note: whether and how Tracker splits a frame is not documented (mocap.md §7); we
//! assume the unkind case — parts are separate datagrams that may be lost or reordered
//! individually, with nothing saying which part is the last.

use crate::body::{Body, BodyName, MocapFrame, MAX_BODIES};
use flocktime::{Duration, Instant};

/// Without configured bodies, an incomplete frame is handed on once no datagram came for this
/// long after its first part (Tracker sends a frame's parts back to back; under a 200 Hz
/// period).
pub const FLUSH_AFTER: Duration = Duration::from_millis(4);

/// With the expected bodies configured, a frame missing some is normally pushed out by the next
/// frame number; this timeout only hands on the last frame before the stream pauses. Long, so a
/// sender descheduled between two parts (the parts then arrive late but in order) still
/// completes its frame instead of splitting it.
pub const FLUSH_AFTER_EXPECTED: Duration = Duration::from_millis(20);

pub use crate::integrity::AssemblyStats;

/// Merges the datagrams of one frame number.
#[derive(Debug, Clone)]
pub struct FrameAssembler {
    expected: [BodyName; MAX_BODIES],
    n_expected: usize,
    learn: bool,
    current: MocapFrame,
    seen: u64,
    open: bool,
    handed: bool,
    started: Instant,
    pushed_out: Option<MocapFrame>,
    out: MocapFrame,
    stats: AssemblyStats,
}

fn same_pose(a: &Body, b: &Body) -> bool {
    a.occluded == b.occluded
        && a.pos_m.map(f64::to_bits) == b.pos_m.map(f64::to_bits)
        && [a.quat.w, a.quat.x, a.quat.y, a.quat.z].map(f64::to_bits)
            == [b.quat.w, b.quat.x, b.quat.y, b.quat.z].map(f64::to_bits)
}

impl FrameAssembler {
    /// An assembler that hands a frame on once all of `expected` are in it (names beyond
    /// [`MAX_BODIES`] are ignored). With no expected bodies, a frame is complete once it holds
    /// every body of the previous frame (the first one is handed on when the next frame number
    /// starts or after [`FLUSH_AFTER`]).
    pub fn new(expected: &[BodyName]) -> Self {
        let mut e = [BodyName::default(); MAX_BODIES];
        let n = expected.len().min(MAX_BODIES);
        for (slot, name) in e.iter_mut().zip(expected) {
            *slot = *name;
        }
        FrameAssembler {
            expected: e,
            n_expected: n,
            learn: n == 0,
            current: MocapFrame::default(),
            seen: 0,
            open: false,
            handed: false,
            started: Instant::ZERO,
            pushed_out: None,
            out: MocapFrame::default(),
            stats: AssemblyStats::default(),
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> AssemblyStats {
        self.stats
    }

    fn flush_after(&self) -> Duration {
        if self.learn {
            FLUSH_AFTER
        } else {
            FLUSH_AFTER_EXPECTED
        }
    }

    fn all_seen(&self) -> bool {
        self.n_expected > 0 && self.seen.count_ones() as usize >= self.n_expected
    }

    fn expected_index(&self, name: &BodyName) -> Option<usize> {
        self.expected
            .get(..self.n_expected)
            .and_then(|e| e.iter().position(|n| n == name))
    }

    /// Start a new frame with its first part (`part`, decoded from one datagram). An open frame
    /// not yet handed on is pushed out first (incomplete).
    pub fn start(&mut self, part: &MocapFrame) {
        if self.open && !self.handed {
            self.stats.incomplete += 1;
            self.pushed_out = Some(self.current);
        }
        self.current = *part;
        self.current.bodies.clear();
        self.current.conflicted = 0;
        self.seen = 0;
        self.open = true;
        self.handed = false;
        self.started = part.rx_time;
        self.merge_bodies(part);
    }

    /// Another part of the current frame.
    pub fn merge(&mut self, part: &MocapFrame) {
        if !self.open {
            self.start(part);
            return;
        }
        if self.handed {
            self.stats.late_parts += 1;
            return;
        }
        self.merge_bodies(part);
    }

    fn merge_bodies(&mut self, part: &MocapFrame) {
        for b in part.bodies.as_slice() {
            let existing = self
                .current
                .bodies
                .as_slice()
                .iter()
                .position(|c| c.name == b.name);
            match existing {
                Some(i) => {
                    let same = self
                        .current
                        .bodies
                        .as_slice()
                        .get(i)
                        .is_some_and(|c| same_pose(c, b));
                    if same {
                        self.stats.duplicate_bodies += 1;
                    } else {
                        self.stats.body_conflicts += 1;
                        if i < 64 {
                            self.current.conflicted |= 1 << i;
                        }
                    }
                }
                None => {
                    if self.current.bodies.push(*b).is_ok() {
                        if let Some(k) = self.expected_index(&b.name) {
                            self.seen |= 1 << k;
                        }
                    }
                }
            }
        }
    }

    /// When the open frame will be handed on incomplete, if one is waiting.
    pub fn deadline(&self) -> Option<Instant> {
        (self.open && !self.handed && self.pushed_out.is_none())
            .then(|| self.started + self.flush_after())
    }

    /// The next frame to hand on at `now`, if any: a frame pushed out by a newer one, the
    /// current one once complete, or the current one after [`FLUSH_AFTER`]. Call with the
    /// time of a receive that found nothing pending (a live receiver that was descheduled must
    /// read the parts already waiting before it times a frame out); `None`: no timeout flush.
    pub fn pop(&mut self, now: impl Into<Option<Instant>>) -> Option<&MocapFrame> {
        let now: Option<Instant> = now.into();
        if let Some(f) = self.pushed_out.take() {
            self.out = f;
            return Some(&self.out);
        }
        if !self.open || self.handed {
            return None;
        }
        let complete = self.all_seen();
        let timed_out =
            now.is_some_and(|t| t.saturating_duration_since(self.started) >= self.flush_after());
        if complete || timed_out {
            if complete {
                self.stats.complete += 1;
            } else if self.n_expected > 0 {
                self.stats.incomplete += 1;
            }
            self.handed = true;
            self.out = self.current;
            if self.learn {
                self.n_expected = 0;
                for (slot, b) in self.expected.iter_mut().zip(self.out.bodies.as_slice()) {
                    *slot = b.name;
                    self.n_expected += 1;
                }
            }
            return Some(&self.out);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::Quat;

    fn body(name: &str, x: f64) -> Body {
        Body {
            name: BodyName::from_str(name).unwrap(),
            pos_m: [x, 0.0, 1.0],
            quat: Quat::IDENTITY,
            occluded: false,
        }
    }

    fn part(frame_no: u32, t_us: u64, bodies: &[Body]) -> MocapFrame {
        let mut f = MocapFrame {
            frame_no,
            rx_time: Instant::from_micros(t_us),
            ..MocapFrame::default()
        };
        for b in bodies {
            f.bodies.push(*b).unwrap();
        }
        f
    }

    fn names(n: usize) -> Vec<BodyName> {
        (0..n)
            .map(|i| BodyName::from_str(&format!("cf{i}")).unwrap())
            .collect()
    }

    fn bodies(r: std::ops::Range<usize>) -> Vec<Body> {
        r.map(|i| body(&format!("cf{i}"), i as f64)).collect()
    }

    #[test]
    fn a_frame_in_four_parts_is_handed_on_when_complete() {
        let mut a = FrameAssembler::new(&names(49));
        let t = 1000;
        a.start(&part(7, t, &bodies(0..13)));
        assert!(a.pop(Instant::from_micros(t)).is_none());
        a.merge(&part(7, t + 10, &bodies(13..26)));
        a.merge(&part(7, t + 20, &bodies(26..39)));
        assert!(a.pop(Instant::from_micros(t + 20)).is_none());
        a.merge(&part(7, t + 30, &bodies(39..49)));
        let f = a.pop(Instant::from_micros(t + 30)).unwrap();
        assert_eq!((f.frame_no, f.bodies.len(), f.conflicted), (7, 49, 0));
        assert!(a.pop(Instant::from_micros(t + 40)).is_none());
        a.merge(&part(7, t + 40, &bodies(0..1)));
        assert_eq!(a.stats().late_parts, 1);
        assert_eq!(a.stats().complete, 1);
    }

    #[test]
    fn a_lost_part_is_handed_on_incomplete() {
        let mut a = FrameAssembler::new(&names(20));
        a.start(&part(1, 0, &bodies(0..13)));
        assert_eq!(a.deadline(), Some(Instant::ZERO + FLUSH_AFTER_EXPECTED));
        assert!(a.pop(Instant::ZERO + FLUSH_AFTER).is_none());
        let f = a.pop(Instant::ZERO + FLUSH_AFTER_EXPECTED).unwrap();
        assert_eq!(f.bodies.len(), 13);
        // The next frame pushes out an incomplete one at once.
        a.start(&part(2, 5000, &bodies(0..13)));
        a.start(&part(3, 10_000, &bodies(0..13)));
        assert_eq!(a.pop(Instant::from_micros(10_000)).unwrap().frame_no, 2);
        assert_eq!(a.stats().incomplete, 2);
    }

    #[test]
    fn two_poses_of_one_body_conflict() {
        let mut a = FrameAssembler::new(&names(3));
        a.start(&part(1, 0, &[body("cf0", 0.0), body("cf1", 1.0)]));
        a.merge(&part(1, 1, &[body("cf1", 2.0), body("cf0", 0.0)]));
        a.merge(&part(1, 2, &[body("cf2", 2.0)]));
        let f = a.pop(Instant::from_micros(2)).unwrap();
        assert_eq!(f.conflicted, 0b10);
        assert_eq!(a.stats().duplicate_bodies, 1);
    }
}
