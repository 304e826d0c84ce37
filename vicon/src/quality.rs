//! Pose quality and velocity estimation (pure: `step(now, frame)`, no clock, no I/O): frame-number
//! bookkeeping (gaps with u32 wrap, duplicates and out-of-order frames dropped, restarts), per-body
//! staleness, occlusion, an outlier gate (implied speed, flight volume), frozen-tracker detection,
//! and an α-β velocity filter whose dt comes from frame numbers, never arrival times.
//!
//! **Staleness.** Let `seq` be the unwrapped frame number of the newest accepted frame and `L` the
//! one at which a body's last sample was accepted. The body is *held* (still valid, last sample
//! kept) while `seq − L < stale_after_frames` **and** `now − rx(L) < stale_after_frames × period`;
//! otherwise it is *stale* (invalid). With the default 3 at 200 Hz: a body absent from 3
//! consecutive frame numbers, or not refreshed for 15 ms of host time, is stale. The time rule
//! ([`PoseQuality::tick`]) covers a stream that stops entirely. An explicitly occluded body (or a
//! frozen one) is invalid at once; it is never handed on as valid.
//!
//! **Velocity filter.** Per axis an α-β filter with dt = Δframe × period (StreamInfo period when the
//! frame carries one, else [`QualityConfig::frame_period`]): predict `x̂ = x + v·dt`, residual
//! `r = z − x̂`, `x = x̂ + α·r`, `v = v + (β/dt)·r`. Defaults α = 0.5, β = α²/(2 − α) = 1/6
//! (Benedict–Bordner, critically damped). Trade-off: velocity noise is σ_v ≈ 0.20·σ_p/dt against
//! √2·σ_p/dt ≈ 1.41·σ_p/dt for a raw two-point difference (7× less; at 200 Hz, σ_p = 0.1 mm gives
//! ≈ 4 mm/s); the price is lag: under constant acceleration a the steady-state velocity error is
//! (α − β/2)·a·dt/β = 2.5·a·dt (12.5 ms × a at 200 Hz), and it settles within ~8 frames after a
//! step. Raise α (and β with it) for less lag and more noise. The filter restarts (v = 0) when a
//! body comes back after being stale.

use crate::body::{BodyName, MocapFrame, Quat, MAX_BODIES};
use flocktime::{Duration, Instant};

/// An axis-aligned flight volume, world frame, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Volume {
    /// Lower corner.
    pub min_m: [f64; 3],
    /// Upper corner.
    pub max_m: [f64; 3],
}

impl Volume {
    /// The volume grown by `m` on every side (for measurement noise at its walls and floor).
    pub fn grown(&self, m: f64) -> Volume {
        let m = if m.is_finite() { m.max(0.0) } else { 0.0 };
        Volume {
            min_m: self.min_m.map(|v| v - m),
            max_m: self.max_m.map(|v| v + m),
        }
    }

    /// True when `p` lies inside (walls included).
    pub fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|i| {
            let (v, lo, hi) = (p.get(i), self.min_m.get(i), self.max_m.get(i));
            matches!((v, lo, hi), (Some(v), Some(lo), Some(hi)) if v >= lo && v <= hi)
        })
    }
}

/// Pose-quality settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QualityConfig {
    /// A body not refreshed for this many frames (or this many periods of host time) is stale.
    pub stale_after_frames: u32,
    /// Frame period when the frame does not carry one (200 Hz → 5 ms).
    pub frame_period: Duration,
    /// Outlier gate: a sample implying a speed above this relative to the last accepted one is
    /// rejected.
    pub max_speed_mps: f64,
    /// Allowance for measurement noise in both gates, m: a sample is an outlier when it lies more
    /// than `max_speed_mps · dt + jump_tolerance_m` from the last accepted one, or outside the
    /// volume grown by this much (a body resting on the floor measures z < 0 half the time).
    /// Without it, 5 mm of noise at 200 Hz alone implies ~2.4 m/s and trips a 3 m/s gate.
    pub jump_tolerance_m: f64,
    /// Samples outside this volume are rejected.
    pub volume: Option<Volume>,
    /// After this many consecutive bit-identical repeats a body is frozen (invalid); `None` = off.
    pub frozen_after_repeats: Option<u32>,
    /// A jump in frame number larger than this (either direction) is a tracker restart.
    pub resync_after_frames: u32,
    /// α of the α-β filter (0 < α ≤ 1).
    pub alpha: f64,
    /// β of the α-β filter (0 < β < 2).
    pub beta: f64,
}

impl Default for QualityConfig {
    fn default() -> Self {
        QualityConfig {
            stale_after_frames: 3,
            frame_period: Duration::from_millis(5),
            max_speed_mps: 3.0,
            jump_tolerance_m: 0.02,
            volume: None,
            frozen_after_repeats: Some(2),
            resync_after_frames: 1000,
            alpha: 0.5,
            beta: 0.5 * 0.5 / 1.5,
        }
    }
}

/// State of one body after the latest step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BodyStatus {
    /// Accepted in the latest frame.
    Fresh,
    /// Not refreshed, but recently enough: last sample held (valid).
    Held,
    /// Not refreshed for too long (invalid).
    #[default]
    Stale,
    /// The mocap system reports it occluded (invalid).
    Occluded,
    /// Bit-identical repeats: the tracker looks frozen (invalid).
    Frozen,
    /// Two different poses of it under one frame number: a second sender (invalid).
    Conflict,
}

impl BodyStatus {
    /// True when the controller may use the pose.
    pub fn is_valid(self) -> bool {
        matches!(self, BodyStatus::Fresh | BodyStatus::Held)
    }
}

/// What the controller gets per body.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyEstimate {
    /// Body name.
    pub name: BodyName,
    /// Status; use the pose only when [`BodyStatus::is_valid`].
    pub status: BodyStatus,
    /// Last accepted measured position, m.
    pub pos_m: [f64; 3],
    /// Last accepted orientation.
    pub quat: Quat,
    /// α-β filtered velocity, m/s.
    pub vel_mps: [f64; 3],
    /// Frames since the last accepted sample (0 when fresh).
    pub age_frames: u64,
    /// Host receive time of the last accepted sample.
    pub last_rx: Instant,
    /// True when this frame's sample was rejected by the outlier gate.
    pub rejected: bool,
    /// This body's counters so far.
    pub counters: BodyCounters,
}

/// Counters of the quality stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QualityStats {
    /// Frames accepted.
    pub frames: u64,
    /// Frame numbers skipped between accepted frames (dropped frames).
    pub gaps: u64,
    /// Frames with the same number as the previous one (dropped).
    pub duplicates: u64,
    /// Frames older than the newest (dropped).
    pub out_of_order: u64,
    /// Jumps treated as a tracker restart.
    pub restarts: u64,
    /// Samples rejected for implied speed.
    pub outlier_speed: u64,
    /// Samples rejected for leaving the flight volume.
    pub outlier_volume: u64,
    /// Samples that were bit-identical repeats beyond the frozen limit.
    pub frozen: u64,
    /// Occluded samples.
    pub occluded: u64,
    /// Bodies that did not fit the track table.
    pub untracked: u64,
    /// Samples withheld because the frame had two different poses of the body.
    pub conflicts: u64,
}

/// Counters of one body (the same reasons as [`QualityStats`], per body).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BodyCounters {
    /// Samples accepted.
    pub accepted: u64,
    /// Accepted frames it was missing from.
    pub missing: u64,
    /// Samples rejected for implied speed.
    pub outlier_speed: u64,
    /// Samples rejected for leaving the flight volume.
    pub outlier_volume: u64,
    /// Occluded samples.
    pub occluded: u64,
    /// Samples withheld for a conflict.
    pub conflicts: u64,
    /// Frozen samples (only with the frozen-tracker rule on).
    pub frozen: u64,
}

/// Verdict on a whole frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameVerdict {
    /// Used.
    Accepted,
    /// Same frame number as the newest: dropped.
    Duplicate,
    /// Older than the newest: dropped.
    OutOfOrder,
    /// A restart: history reset, frame used.
    Restart,
}

#[derive(Debug, Clone, Copy, Default)]
struct Track {
    est: BodyEstimate,
    has_sample: bool,
    last_seq: u64,
    raw_bits: [u64; 7],
    repeats: u32,
    pos_f: [f64; 3],
}

/// The pose-quality stage (one per mocap stream).
#[derive(Debug, Clone)]
pub struct PoseQuality {
    cfg: QualityConfig,
    last_frame_no: Option<u32>,
    seq: u64,
    period: Duration,
    /// Boxed (with `out`: ~30 KB): kept off the stack of whoever builds and moves the stage.
    tracks: Box<[Track; MAX_BODIES]>,
    n: usize,
    out: Box<[BodyEstimate; MAX_BODIES]>,
    stats: QualityStats,
}

fn bits(p: [f64; 3], q: Quat) -> [u64; 7] {
    [
        p[0].to_bits(),
        p[1].to_bits(),
        p[2].to_bits(),
        q.w.to_bits(),
        q.x.to_bits(),
        q.y.to_bits(),
        q.z.to_bits(),
    ]
}

impl PoseQuality {
    /// A quality stage with `cfg`.
    pub fn new(cfg: QualityConfig) -> Self {
        PoseQuality {
            cfg,
            last_frame_no: None,
            seq: 0,
            period: cfg.frame_period,
            tracks: Box::new([Track::default(); MAX_BODIES]),
            n: 0,
            out: Box::new([BodyEstimate::default(); MAX_BODIES]),
            stats: QualityStats::default(),
        }
    }

    /// A quality stage whose first tracks are `names`, in order, before any frame arrives: the
    /// estimate of `names[i]` is then always `estimates()[i]`, so a caller can resolve its bodies
    /// to indices once instead of comparing names every tick. Names beyond [`MAX_BODIES`] are
    /// ignored (counted as untracked when they appear).
    pub fn with_bodies(cfg: QualityConfig, names: &[BodyName]) -> Self {
        let mut q = Self::new(cfg);
        for name in names {
            if q.n >= MAX_BODIES {
                break;
            }
            if let Some(t) = q.tracks.get_mut(q.n) {
                t.est.name = *name;
            }
            if let (Some(o), Some(t)) = (q.out.get_mut(q.n), q.tracks.get(q.n)) {
                *o = t.est;
            }
            q.n += 1;
        }
        q
    }

    /// The settings.
    pub fn config(&self) -> &QualityConfig {
        &self.cfg
    }

    /// Counters so far.
    pub fn stats(&self) -> QualityStats {
        self.stats
    }

    /// The estimates after the latest step/tick, one per body ever seen (in first-seen order).
    pub fn estimates(&self) -> &[BodyEstimate] {
        self.out.get(..self.n).unwrap_or(&[])
    }

    /// Per body counters, in the order of [`PoseQuality::estimates`].
    pub fn body_counters(&self) -> impl Iterator<Item = (&BodyName, &BodyCounters)> {
        self.tracks
            .iter()
            .take(self.n)
            .map(|t| (&t.est.name, &t.est.counters))
    }

    /// The estimate for `name`.
    pub fn estimate(&self, name: &str) -> Option<&BodyEstimate> {
        self.estimates().iter().find(|e| e.name.as_str() == name)
    }

    fn classify(&mut self, frame_no: u32) -> FrameVerdict {
        let Some(last) = self.last_frame_no else {
            // + 1: a sequence number of 0 means "no sample since the last restart".
            self.seq = u64::from(frame_no) + 1;
            return FrameVerdict::Accepted;
        };
        let d = frame_no.wrapping_sub(last) as i32;
        let resync = i64::from(self.cfg.resync_after_frames);
        if d == 0 {
            FrameVerdict::Duplicate
        } else if d < 0 && -i64::from(d) <= resync {
            FrameVerdict::OutOfOrder
        } else if i64::from(d) > resync || d < 0 {
            self.seq += 1;
            FrameVerdict::Restart
        } else {
            let d = u64::from(d.unsigned_abs());
            self.stats.gaps += d - 1;
            self.seq += d;
            FrameVerdict::Accepted
        }
    }

    /// Digest one frame received at `now` (normally `frame.rx_time`).
    pub fn step(&mut self, now: Instant, frame: &MocapFrame) -> FrameVerdict {
        let verdict = self.classify(frame.frame_no);
        match verdict {
            FrameVerdict::Duplicate => {
                self.stats.duplicates += 1;
                return verdict;
            }
            FrameVerdict::OutOfOrder => {
                self.stats.out_of_order += 1;
                return verdict;
            }
            FrameVerdict::Restart => {
                // New numbering: frame ages restart, but the last accepted poses stay the
                // reference of the speed gate (judged on host time, see `update_track`): a
                // restart never lets a body jump.
                self.stats.restarts += 1;
                for t in self.tracks.iter_mut() {
                    t.last_seq = 0;
                    t.repeats = 0;
                    t.est.status = BodyStatus::Stale;
                }
            }
            FrameVerdict::Accepted => {}
        }
        self.last_frame_no = Some(frame.frame_no);
        self.stats.frames += 1;
        self.period = frame
            .frame_period
            .filter(|p| !p.is_zero())
            .unwrap_or(self.cfg.frame_period);
        let seq = self.seq;
        let mut seen = [false; MAX_BODIES];
        for (k, b) in frame.bodies.as_slice().iter().enumerate() {
            let idx = match self
                .tracks
                .get(..self.n)
                .and_then(|t| t.iter().position(|t| t.est.name == b.name))
            {
                Some(i) => i,
                None if self.n < MAX_BODIES => {
                    if let Some(t) = self.tracks.get_mut(self.n) {
                        *t = Track::default();
                        t.est.name = b.name;
                    }
                    self.n += 1;
                    self.n - 1
                }
                None => {
                    self.stats.untracked += 1;
                    continue;
                }
            };
            if let Some(s) = seen.get_mut(idx) {
                *s = true;
            }
            let Some(t) = self.tracks.get_mut(idx) else {
                continue;
            };
            if k < 64 && frame.conflicted & (1 << k) != 0 {
                self.stats.conflicts += 1;
                t.est.counters.conflicts += 1;
                t.est.status = BodyStatus::Conflict;
                t.est.rejected = true;
                continue;
            }
            Self::update_track(&self.cfg, &mut self.stats, t, b, seq, self.period, now);
        }
        for (i, t) in self.tracks.iter_mut().enumerate().take(self.n) {
            if !seen.get(i).copied().unwrap_or(false) {
                t.est.rejected = false;
                t.est.counters.missing += 1;
                if t.est.status == BodyStatus::Conflict {
                    // Absent from a clean frame: it ages like any missing body.
                    t.est.status = BodyStatus::Held;
                }
            }
        }
        self.refresh(now);
        verdict
    }

    fn update_track(
        cfg: &QualityConfig,
        stats: &mut QualityStats,
        t: &mut Track,
        b: &crate::body::Body,
        seq: u64,
        period: Duration,
        now: Instant,
    ) {
        t.est.rejected = false;
        if b.occluded {
            stats.occluded += 1;
            t.est.counters.occluded += 1;
            t.est.status = BodyStatus::Occluded;
            t.repeats = 0;
            return;
        }
        let raw = bits(b.pos_m, b.quat);
        if t.has_sample && raw == t.raw_bits {
            t.repeats = t.repeats.saturating_add(1);
        } else {
            t.repeats = 0;
        }
        t.raw_bits = raw;
        if cfg.frozen_after_repeats.is_some_and(|k| t.repeats >= k) {
            stats.frozen += 1;
            t.est.counters.frozen += 1;
            t.est.status = BodyStatus::Frozen;
            return;
        }
        if cfg
            .volume
            .is_some_and(|v| !v.grown(cfg.jump_tolerance_m).contains(b.pos_m))
        {
            stats.outlier_volume += 1;
            t.est.counters.outlier_volume += 1;
            t.est.rejected = true;
            return;
        }
        let live = t.has_sample
            && t.last_seq > 0
            && seq.saturating_sub(t.last_seq) < u64::from(cfg.stale_after_frames)
            && t.est.status != BodyStatus::Stale;
        let dframes = seq.saturating_sub(t.last_seq).max(1);
        let dt = period.as_secs_f64() * dframes as f64;
        if t.has_sample {
            // The gate applies to every sample after the first, re-acquisitions included: a
            // body can have moved at most `max_speed` × the time since its last accepted
            // sample (frame time while live, host time once stale or after a restart).
            let gate_dt = if live {
                dt
            } else {
                now.saturating_duration_since(t.est.last_rx)
                    .as_secs_f64()
                    .max(period.as_secs_f64())
            };
            let d2: f64 = b
                .pos_m
                .iter()
                .zip(&t.est.pos_m)
                .map(|(a, c)| (a - c).powi(2))
                .sum();
            if d2.sqrt() > cfg.max_speed_mps * gate_dt + cfg.jump_tolerance_m {
                stats.outlier_speed += 1;
                t.est.counters.outlier_speed += 1;
                t.est.rejected = true;
                return;
            }
        }
        if live {
            for ((x, v), z) in t
                .pos_f
                .iter_mut()
                .zip(t.est.vel_mps.iter_mut())
                .zip(&b.pos_m)
            {
                let pred = *x + *v * dt;
                let r = z - pred;
                *x = pred + cfg.alpha * r;
                *v += cfg.beta / dt * r;
            }
        } else {
            t.pos_f = b.pos_m;
            t.est.vel_mps = [0.0; 3];
        }
        t.has_sample = true;
        t.est.counters.accepted += 1;
        t.last_seq = seq;
        t.est.pos_m = b.pos_m;
        t.est.quat = b.quat;
        t.est.last_rx = now;
        t.est.status = BodyStatus::Fresh;
    }

    fn refresh(&mut self, now: Instant) {
        let n_stale = u64::from(self.cfg.stale_after_frames);
        let stale_time = self.period * self.cfg.stale_after_frames;
        for (t, o) in self.tracks.iter_mut().zip(self.out.iter_mut()).take(self.n) {
            let age = self.seq.saturating_sub(t.last_seq);
            t.est.age_frames = if t.has_sample { age } else { u64::MAX };
            if t.est.status.is_valid() || t.est.status == BodyStatus::Stale {
                let too_old = !t.has_sample
                    || age >= n_stale
                    || now.saturating_duration_since(t.est.last_rx) >= stale_time;
                t.est.status = if too_old {
                    BodyStatus::Stale
                } else if age == 0 {
                    BodyStatus::Fresh
                } else {
                    BodyStatus::Held
                };
            }
            *o = t.est;
        }
    }

    /// Re-evaluate time-based staleness at `now` without a new frame (call each control tick).
    pub fn tick(&mut self, now: Instant) -> &[BodyEstimate] {
        self.refresh(now);
        self.estimates()
    }
}

#[cfg(test)]
mod tests;
