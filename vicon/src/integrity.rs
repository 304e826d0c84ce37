//! Stream integrity of a datagram mocap stream (pure: `judge(now, from, frame_no)`, no clock,
//! no I/O). Neither Vicon protocol authenticates anything (mocap.md §1.5, §5), so the
//! established stream is the reference and every datagram is judged against it:
//!
//! * **One stream.** The first sender whose frame numbers advance consistently for
//!   [`GuardConfig::establish_frames`] datagrams becomes the stream; its frames are handed on
//!   only then. While it runs, datagrams from any other address (another port of the same host
//!   included) are a *second sender*: counted, recorded, never used.
//! * **Frame numbers that fit.** From the established sender a frame number must advance by at
//!   most `slack_frames + 1.5 × elapsed × rate` (rate: the configured one or the stream's
//!   measured one, whichever is higher), where `elapsed` is the host time since the last frame
//!   that fitted. A larger jump either way is a *frame-number conflict* (counted, dropped); a
//!   number up to 1000 behind is a late datagram (out of order, dropped); the same number again
//!   is another part of the current frame (Tracker splits frames over several datagrams).
//! * **Restart only when the old stream stops.** A Tracker restart (new numbering, or a new
//!   source port) is accepted only after nothing fitting came for
//!   [`GuardConfig::takeover_after`]; the newcomer then goes through probation like the first.
//!
//! Conflicts between two samples of one body under one frame number are found by the frame
//! assembler ([`crate::udp::assemble`]); all three kinds are counted in [`Integrity`], which every
//! handed-on frame carries so the control side can record the failsafe cause.

use flocktime::{Duration, Instant};
use std::net::SocketAddr;

/// How far behind the newest frame number a datagram counts as late rather than a conflict.
pub const LATE_WINDOW_FRAMES: i64 = 1000;

/// Integrity settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GuardConfig {
    /// The configured frame period (200 Hz → 5 ms).
    pub frame_period: Duration,
    /// Frame numbers may run ahead of the elapsed time by this many frames.
    pub slack_frames: u32,
    /// Consecutive fitting datagrams before a new sender is believed.
    pub establish_frames: u32,
    /// Silence of the established stream after which a newcomer may take over.
    pub takeover_after: Duration,
}

impl Default for GuardConfig {
    fn default() -> Self {
        GuardConfig {
            frame_period: Duration::from_millis(5),
            slack_frames: 3,
            establish_frames: 5,
            takeover_after: Duration::from_millis(100),
        }
    }
}

/// Which integrity rule a datagram or sample broke.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConflictKind {
    /// A datagram from a sender other than the established stream's.
    SecondSender,
    /// A frame number that does not fit the stream (jump ahead or far back).
    FrameNumber,
    /// Two different poses of one body under one frame number.
    BodyPose,
}

impl ConflictKind {
    /// Short name for records and logs.
    pub fn name(self) -> &'static str {
        match self {
            ConflictKind::SecondSender => "second_sender",
            ConflictKind::FrameNumber => "frame_number",
            ConflictKind::BodyPose => "body_pose",
        }
    }
}

/// The latest conflict seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Conflict {
    /// Which rule.
    pub kind: ConflictKind,
    /// Host receive time.
    pub at: Instant,
    /// Who sent it.
    pub from: SocketAddr,
    /// The established stream's sender at the time (if any).
    pub stream: Option<SocketAddr>,
    /// The frame number it carried.
    pub frame_no: u32,
    /// The stream's newest frame number at the time.
    pub stream_frame_no: u32,
}

/// Integrity counters of one stream (cumulative; every handed-on frame carries a copy).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Integrity {
    /// Datagrams from a second sender.
    pub second_sender: u64,
    /// Datagrams whose frame number does not fit the stream.
    pub frame_jumps: u64,
    /// Samples of a body that conflict with another sample of it in the same frame.
    pub body_conflicts: u64,
    /// Datagrams up to [`LATE_WINDOW_FRAMES`] behind the newest (late; dropped).
    pub out_of_order: u64,
    /// Datagrams of a sender still on probation (not yet believed).
    pub probation: u64,
    /// Streams established after the first (restarts after the old one stopped).
    pub restarts: u64,
    /// The latest conflict.
    pub last: Option<Conflict>,
}

impl Integrity {
    /// All conflicts.
    pub fn conflicts(&self) -> u64 {
        self.second_sender + self.frame_jumps + self.body_conflicts
    }
}

/// Counters of the frame assembler ([`crate::udp::assemble::FrameAssembler`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AssemblyStats {
    /// Frames handed on with every expected body.
    pub complete: u64,
    /// Frames handed on without some expected body (a part lost or late).
    pub incomplete: u64,
    /// Parts that arrived for a frame already handed on (ignored).
    pub late_parts: u64,
    /// Parts repeating a body with the same pose (ignored).
    pub duplicate_bodies: u64,
    /// Samples conflicting with another sample of the same body in the same frame.
    pub body_conflicts: u64,
}

/// What to do with one datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Judgement {
    /// It starts a new frame of the stream; `restart` when the stream was (re)established by it.
    NewFrame {
        /// The stream was established or re-established with this datagram.
        restart: bool,
    },
    /// Another part of the current frame (same frame number, same sender).
    SameFrame,
    /// Dropped; the reason is counted.
    Drop,
}

#[derive(Debug, Clone, Copy)]
struct Stream {
    from: SocketAddr,
    frame_no: u32,
    at: Instant,
    fits: u32,
    established: bool,
    rate_hz: f64,
}

/// The judge of one datagram stream.
#[derive(Debug, Clone)]
pub struct StreamGuard {
    cfg: GuardConfig,
    stream: Option<Stream>,
    ever_established: bool,
    counters: Integrity,
}

impl StreamGuard {
    /// A guard with `cfg`.
    pub fn new(cfg: GuardConfig) -> Self {
        StreamGuard {
            cfg,
            stream: None,
            ever_established: false,
            counters: Integrity::default(),
        }
    }

    /// The counters so far.
    pub fn integrity(&self) -> Integrity {
        self.counters
    }

    /// Count a body conflict found by the assembler.
    pub fn count_body_conflict(&mut self, at: Instant, from: SocketAddr, frame_no: u32) {
        self.counters.body_conflicts += 1;
        self.counters.last = Some(Conflict {
            kind: ConflictKind::BodyPose,
            at,
            from,
            stream: self.established(),
            frame_no,
            stream_frame_no: frame_no,
        });
    }

    /// The established sender, if any.
    pub fn established(&self) -> Option<SocketAddr> {
        self.stream.filter(|s| s.established).map(|s| s.from)
    }

    fn conflict(&mut self, kind: ConflictKind, at: Instant, from: SocketAddr, frame_no: u32) {
        match kind {
            ConflictKind::SecondSender => self.counters.second_sender += 1,
            ConflictKind::FrameNumber => self.counters.frame_jumps += 1,
            ConflictKind::BodyPose => self.counters.body_conflicts += 1,
        }
        self.counters.last = Some(Conflict {
            kind,
            at,
            from,
            stream: self.established(),
            frame_no,
            stream_frame_no: self.stream.map_or(0, |s| s.frame_no),
        });
    }

    fn fresh(&self, from: SocketAddr, frame_no: u32, now: Instant) -> Stream {
        Stream {
            from,
            frame_no,
            at: now,
            fits: 1,
            established: false,
            rate_hz: 1.0 / self.cfg.frame_period.as_secs_f64().max(1e-6),
        }
    }

    /// Judge one datagram from `from` carrying `frame_no`, received at `now`.
    pub fn judge(&mut self, now: Instant, from: SocketAddr, frame_no: u32) -> Judgement {
        let Some(mut s) = self.stream else {
            self.stream = Some(self.fresh(from, frame_no, now));
            return self.after_fit(now);
        };
        let silent = now.saturating_duration_since(s.at) >= self.cfg.takeover_after;
        if from != s.from {
            if silent || !s.established {
                // The old stream stopped (or was never believed): the newcomer starts probation.
                if !s.established {
                    self.conflict(ConflictKind::SecondSender, now, from, frame_no);
                }
                self.stream = Some(self.fresh(from, frame_no, now));
                return self.after_fit(now);
            }
            self.conflict(ConflictKind::SecondSender, now, from, frame_no);
            return Judgement::Drop;
        }
        let d = i64::from(frame_no.wrapping_sub(s.frame_no) as i32);
        if d == 0 {
            return if s.established {
                Judgement::SameFrame
            } else {
                self.counters.probation += 1;
                Judgement::Drop
            };
        }
        let elapsed_s = now.saturating_duration_since(s.at).as_secs_f64();
        let cfg_rate = 1.0 / self.cfg.frame_period.as_secs_f64().max(1e-6);
        let allowed = f64::from(self.cfg.slack_frames) + 1.5 * elapsed_s * s.rate_hz.max(cfg_rate);
        if d > 0 && (d as f64) <= allowed {
            if elapsed_s >= 0.002 {
                let inst = d as f64 / elapsed_s;
                s.rate_hz = (0.9 * s.rate_hz + 0.1 * inst).clamp(cfg_rate, 20_000.0);
            }
            s.frame_no = frame_no;
            s.at = now;
            s.fits = s.fits.saturating_add(1);
            self.stream = Some(s);
            return self.after_fit(now);
        }
        if silent {
            // Nothing fitting for the takeover time: a restart of the same sender.
            self.stream = Some(self.fresh(from, frame_no, now));
            return self.after_fit(now);
        }
        if d < 0 && -d <= LATE_WINDOW_FRAMES {
            self.counters.out_of_order += 1;
            return Judgement::Drop;
        }
        if !s.established {
            // A sender on probation whose numbers do not fit itself starts over.
            self.counters.probation += 1;
            self.stream = Some(self.fresh(from, frame_no, now));
            return Judgement::Drop;
        }
        self.conflict(ConflictKind::FrameNumber, now, from, frame_no);
        Judgement::Drop
    }

    fn after_fit(&mut self, _now: Instant) -> Judgement {
        let Some(mut s) = self.stream else {
            return Judgement::Drop;
        };
        if s.established {
            return Judgement::NewFrame { restart: false };
        }
        if s.fits >= self.cfg.establish_frames {
            s.established = true;
            self.stream = Some(s);
            let restart = self.ever_established;
            if restart {
                self.counters.restarts += 1;
            }
            self.ever_established = true;
            return Judgement::NewFrame { restart };
        }
        self.counters.probation += 1;
        Judgement::Drop
    }
}

#[cfg(test)]
mod tests;
