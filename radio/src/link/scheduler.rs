//! The radio scheduler for one dongle: many Crazyflies, one [`Link`] each. Every call to
//! [`Scheduler::next`] picks the next USB transfer by class, emergency stop > setpoints > poses >
//! params/logs > polls, round-robin within a class. Setpoints are latest-value slots (a newer one
//! replaces an unsent older one); poses are packed into broadcast packets (2 poses or 4 positions
//! each) repeated `broadcast_repeats` times, or sent unicast; params/logs go through fixed-size
//! FIFOs. All storage is allocated in [`Scheduler::new`]; `next`/`complete`/`submit_*` never
//! allocate. Pure: it takes `now`; [`execute`] is the thin glue to a `Crazyradio`.

use super::budget::PoseMode;
use super::connection::{Link, LinkConfig};
use super::{Frame, LinkError};
use crate::dongle::{
    Ack, Crazyradio, Error as DongleError, ErrorKind, RadioTarget, RateCode, UsbBackend,
};
use crtp::generic::MilliVec3;
use crtp::localization::{
    ExtPosePacked, ExtPositionPacked, LocGeneric, PackedPoseItem, PackedPositionItem,
};
use crtp::quat::CompressedQuat;
use crtp::CrtpPacket;
use flocktime::{Duration, Instant};

/// Traffic classes, highest priority first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Class {
    /// Emergency stop.
    EmergencyStop,
    /// Setpoints (and the safelink handshake).
    Setpoint,
    /// Poses.
    Pose,
    /// Parameters, logs, other acked traffic.
    Param,
    /// Downlink polls.
    Poll,
}

/// One Crazyflie's pose for packed streaming (the caller compresses the quaternion).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PoseItem {
    /// CF id (last address byte).
    pub id: u8,
    /// Position x, y, z in mm.
    pub pos_mm: [i16; 3],
    /// Quaternion in the firmware's "smallest three" u32 form.
    pub quat_packed: u32,
}

/// Scheduler settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SchedulerConfig {
    /// Most Crazyflies on this dongle.
    pub max_links: usize,
    /// Times each no-ack broadcast is sent.
    pub broadcast_repeats: u8,
    /// Pose streaming.
    pub pose_mode: PoseMode,
    /// Per-link param/log FIFO length.
    pub param_queue_len: usize,
    /// Broadcast channel and rate.
    pub broadcast_channel: u8,
    /// Broadcast data rate.
    pub broadcast_rate: RateCode,
    /// Put two equal-length broadcasts of 17-31 bytes in one USB transfer (PA 99.55 / CR2
    /// legacy; never 2 × 32, the 64-byte OUT a CR2 5.4 holds back).
    pub pair_broadcasts: bool,
    /// Poll idle links (downlink); off means the radio idles when nothing is queued.
    pub poll: bool,
    /// A link that had a setpoint sent within this long is streaming: its setpoints' acks bring
    /// the downlink, one packet each (the STM32 hands the nRF51 one queued packet per unicast
    /// packet it receives: `bitcraze/crazyflie-firmware:src/hal/src/radiolink.c`
    /// `radiolinkSyslinkDispatch`), so it is polled only while the downlink outpaces them (the
    /// last [`STREAM_BACKLOG_ACKS`] acks all carried data). Zero: polls as on an idle link
    /// (cflib's rule, [`super::connection::LinkConfig::poll_backoff_after`]).
    pub stream_window: Duration,
}

/// Data acks in a row that show a streaming link's downlink outpacing its setpoints.
pub const STREAM_BACKLOG_ACKS: u32 = 2;

impl Default for SchedulerConfig {
    fn default() -> Self {
        SchedulerConfig {
            max_links: 16,
            broadcast_repeats: 1,
            pose_mode: PoseMode::PackedPose,
            param_queue_len: 8,
            broadcast_channel: 80,
            broadcast_rate: RateCode::R2M,
            pair_broadcasts: false,
            poll: true,
            // 2.5 periods of 100 Hz setpoints.
            stream_window: Duration::from_millis(25),
        }
    }
}

/// A transfer the radio thread must carry out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transfer {
    /// An acked packet to link `link`.
    Unicast {
        /// Link index.
        link: usize,
        /// Where.
        target: RadioTarget,
        /// Bytes (safelink-stamped).
        frame: Frame,
        /// Its class.
        class: Class,
    },
    /// A no-ack broadcast, optionally two packets in one transfer.
    Broadcast {
        /// Where.
        target: RadioTarget,
        /// First packet.
        frame: Frame,
        /// Second packet (same length) when pairing.
        second: Option<Frame>,
        /// Its class.
        class: Class,
    },
}

/// What a completed transfer produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Completion {
    /// Link and downlink packet, when one arrived.
    pub downlink: Option<(usize, Frame)>,
}

/// Counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SchedulerCounters {
    /// Unicast transfers per class (index = class as usize).
    pub unicast: [u64; 5],
    /// Broadcast radio packets (each repeat counted).
    pub broadcast_packets: u64,
    /// USB transfers issued.
    pub transfers: u64,
    /// Unsent setpoints replaced by newer ones.
    pub setpoints_replaced: u64,
    /// Unsent pose broadcasts replaced by newer ones.
    pub poses_replaced: u64,
    /// Transfers that sent an unacked frame again (the cost of loss, against the budget).
    pub retries: u64,
    /// Of those, setpoint retries that carried the newer setpoint waiting behind the lost one
    /// instead of the lost one again.
    pub retries_refreshed: u64,
}

/// A fixed-capacity FIFO of frames.
#[derive(Debug, Clone)]
struct Ring {
    buf: Vec<Frame>,
    head: usize,
    len: usize,
}

impl Ring {
    fn new(cap: usize) -> Self {
        Ring {
            buf: vec![Frame::default(); cap.max(1)],
            head: 0,
            len: 0,
        }
    }
    fn push(&mut self, f: Frame) -> Result<(), LinkError> {
        let cap = self.buf.len();
        if self.len == cap {
            return Err(LinkError::QueueFull { capacity: cap });
        }
        if let Some(slot) = self.buf.get_mut((self.head + self.len) % cap) {
            *slot = f;
        }
        self.len += 1;
        Ok(())
    }
    fn front(&self) -> Option<&Frame> {
        (self.len > 0).then(|| self.buf.get(self.head)).flatten()
    }
    fn pop(&mut self) {
        if self.len > 0 {
            self.head = (self.head + 1) % self.buf.len();
            self.len -= 1;
        }
    }
    fn clear(&mut self) {
        self.len = 0;
    }
}

#[derive(Debug, Clone)]
struct Slot {
    target: RadioTarget,
    link: Link,
    estop: Option<Frame>,
    /// What follows `estop` at e-stop priority, in order: the broadcast form (on a dongle that
    /// cannot broadcast) and the motors-off setpoint.
    estop_then: [Option<Frame>; 2],
    setpoint: Option<Frame>,
    pose: Option<Frame>,
    params: Ring,
    inflight_class: Class,
    /// When a setpoint last went out to this link.
    last_setpoint: Option<Instant>,
}

#[derive(Debug, Clone, Copy)]
struct Broadcast {
    frame: Frame,
    repeats_left: u8,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pending {
    None,
    Unicast(usize),
    Broadcast(Class),
}

/// The scheduler of one dongle.
#[derive(Debug, Clone)]
pub struct Scheduler {
    cfg: SchedulerConfig,
    slots: Vec<Slot>,
    estop_bcast: Option<Broadcast>,
    pose_bcast: Vec<Broadcast>,
    rr: [usize; 5],
    pending: Pending,
    counters: SchedulerCounters,
}

/// Most pose broadcasts [`Scheduler::submit_poses`] builds at once (64 Crazyflies).
const MAX_POSE_BROADCASTS: usize = 32;

fn mm3(v: [i16; 3]) -> MilliVec3 {
    MilliVec3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

fn class_index(c: Class) -> usize {
    c as usize
}

impl Scheduler {
    /// A scheduler with room for `cfg.max_links` links (all storage allocated here).
    pub fn new(cfg: SchedulerConfig) -> Self {
        let max_pose_packets = cfg.max_links.div_ceil(2).max(1);
        Scheduler {
            cfg,
            slots: Vec::with_capacity(cfg.max_links),
            estop_bcast: None,
            pose_bcast: Vec::with_capacity(max_pose_packets),
            rr: [0; 5],
            pending: Pending::None,
            counters: SchedulerCounters::default(),
        }
    }

    /// Add a Crazyflie at `target`; returns its link index.
    pub fn add_link(
        &mut self,
        target: RadioTarget,
        cfg: LinkConfig,
        now: Instant,
    ) -> Result<usize, LinkError> {
        if self.slots.len() >= self.cfg.max_links {
            return Err(LinkError::QueueFull {
                capacity: self.cfg.max_links,
            });
        }
        self.slots.push(Slot {
            target,
            link: Link::new(cfg, now),
            estop: None,
            estop_then: [None; 2],
            setpoint: None,
            pose: None,
            params: Ring::new(self.cfg.param_queue_len),
            inflight_class: Class::Setpoint,
            last_setpoint: None,
        });
        Ok(self.slots.len() - 1)
    }

    fn slot(&mut self, link: usize) -> Result<&mut Slot, LinkError> {
        self.slots.get_mut(link).ok_or(LinkError::NoSuchLink(link))
    }

    /// Number of links.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// True without links.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// A link's state and statistics.
    pub fn link(&self, link: usize) -> Option<&Link> {
        self.slots.get(link).map(|s| &s.link)
    }

    /// Counters.
    pub fn counters(&self) -> SchedulerCounters {
        self.counters
    }

    /// The latest setpoint for `link` (replaces an unsent older one).
    pub fn submit_setpoint(&mut self, link: usize, frame: &[u8]) -> Result<(), LinkError> {
        let f = Frame::new(frame)?;
        let s = self.slot(link)?;
        let replaced = s.setpoint.replace(f).is_some();
        self.counters.setpoints_replaced += u64::from(replaced);
        Ok(())
    }

    /// Queue a param/log/other acked packet for `link` (FIFO, bounded).
    pub fn submit_param(&mut self, link: usize, frame: &[u8]) -> Result<(), LinkError> {
        let f = Frame::new(frame)?;
        self.slot(link)?.params.push(f)
    }

    /// Emergency stop: `unicast` goes to every link ahead of everything else, `broadcast` (if
    /// given) is repeated `broadcast_repeats` times. Pending setpoints, poses and params are dropped.
    pub fn emergency_stop(
        &mut self,
        unicast: &[u8],
        broadcast: Option<&[u8]>,
    ) -> Result<(), LinkError> {
        let f = Frame::new(unicast)?;
        let b = broadcast.map(Frame::new).transpose()?;
        self.stop_every_link(f, None);
        if let Some(b) = b {
            self.estop_bcast = Some(Broadcast {
                frame: b,
                repeats_left: self.cfg.broadcast_repeats.max(1),
            });
        }
        Ok(())
    }

    /// Emergency stop on a dongle that cannot broadcast: `unicast` and then `also` (the broadcast
    /// form, whose port the Crazyflie's firmware may be the one to obey) go to every link, acked,
    /// ahead of everything else. Pending setpoints, poses, params and broadcasts are dropped.
    pub fn emergency_stop_unicast(&mut self, unicast: &[u8], also: &[u8]) -> Result<(), LinkError> {
        let f = Frame::new(unicast)?;
        let g = Frame::new(also)?;
        self.stop_every_link(f, Some(g));
        self.estop_bcast = None;
        Ok(())
    }

    /// Emergency stop with a unicast form per link (`unicast[k]` for link `k`, the first one for
    /// links beyond the slice: each Crazyflie in the form its firmware obeys) and, when given,
    /// `broadcast` repeated `broadcast_repeats` times. With `broadcast_as_unicast` (a dongle that
    /// cannot broadcast) the broadcast form goes to every link acked after its own form, unless
    /// the two are the same. `motors_off`, when given, goes to every link last (all at e-stop
    /// priority; every link gets its e-stop before any link gets a follow-up). Pending
    /// setpoints, poses and params are dropped.
    pub fn emergency_stop_per_link(
        &mut self,
        unicast: &[Frame],
        broadcast: &Frame,
        broadcast_as_unicast: bool,
        motors_off: Option<&Frame>,
    ) {
        let Some(&first) = unicast.first() else {
            return;
        };
        for (k, s) in self.slots.iter_mut().enumerate() {
            let own = unicast.get(k).copied().unwrap_or(first);
            s.estop = Some(own);
            let also = (broadcast_as_unicast && own != *broadcast).then_some(*broadcast);
            s.estop_then = match also {
                Some(b) => [Some(b), motors_off.copied()],
                None => [motors_off.copied(), None],
            };
            s.setpoint = None;
            s.pose = None;
            s.params.clear();
        }
        self.pose_bcast.clear();
        self.estop_bcast = (!broadcast_as_unicast).then(|| Broadcast {
            frame: *broadcast,
            repeats_left: self.cfg.broadcast_repeats.max(1),
        });
    }

    fn stop_every_link(&mut self, first: Frame, second: Option<Frame>) {
        for s in &mut self.slots {
            s.estop = Some(first);
            s.estop_then = [second, None];
            s.setpoint = None;
            s.pose = None;
            s.params.clear();
        }
        self.pose_bcast.clear();
    }

    /// Pose broadcasts, ready to send (e.g. packed ext-poses built by the core's uplink): they
    /// replace any unsent pose broadcast, and each goes out `broadcast_repeats` times.
    pub fn submit_broadcasts(&mut self, frames: &[Frame]) {
        if !self.pose_bcast.is_empty() {
            self.counters.poses_replaced += 1;
        }
        self.pose_bcast.clear();
        let repeats = self.cfg.broadcast_repeats.max(1);
        let cap = self.pose_bcast.capacity();
        for f in frames.iter().take(cap) {
            self.pose_bcast.push(Broadcast {
                frame: *f,
                repeats_left: repeats,
            });
        }
    }

    /// The latest poses (one per CF), packed by the CRTP codec as `cfg.pose_mode` says (2 poses
    /// or 4 positions per broadcast) and submitted as [`Self::submit_broadcasts`]. In unicast
    /// mode nothing is sent here: the caller submits ext-pose packets with
    /// [`Self::submit_pose_unicast`].
    pub fn submit_poses(&mut self, items: &[PoseItem]) {
        let per = match self.cfg.pose_mode {
            PoseMode::PackedPose => ExtPosePacked::MAX_ITEMS,
            PoseMode::PackedPosition => ExtPositionPacked::MAX_ITEMS,
            PoseMode::None | PoseMode::Unicast => return,
        };
        let mut frames = [Frame::default(); MAX_POSE_BROADCASTS];
        let mut n = 0;
        for chunk in items.chunks(per).take(MAX_POSE_BROADCASTS) {
            let msg = if per == ExtPosePacked::MAX_ITEMS {
                let mut its = [PackedPoseItem::default(); ExtPosePacked::MAX_ITEMS];
                for (d, it) in its.iter_mut().zip(chunk) {
                    *d = PackedPoseItem {
                        id: it.id,
                        pos_mm: mm3(it.pos_mm),
                        quat: CompressedQuat(it.quat_packed),
                    };
                }
                ExtPosePacked::new(its.get(..chunk.len()).unwrap_or(&[]))
                    .map(LocGeneric::ExtPosePacked)
                    .and_then(|m| CrtpPacket::from_message(&m))
            } else {
                let mut its = [PackedPositionItem::default(); ExtPositionPacked::MAX_ITEMS];
                for (d, it) in its.iter_mut().zip(chunk) {
                    *d = PackedPositionItem {
                        id: it.id,
                        pos_mm: mm3(it.pos_mm),
                    };
                }
                ExtPositionPacked::new(its.get(..chunk.len()).unwrap_or(&[]))
                    .and_then(|m| CrtpPacket::from_message(&m))
            };
            if let (Ok(f), Some(slot)) = (msg.and_then(|p| p.to_frame()), frames.get_mut(n)) {
                *slot = f;
                n += 1;
            }
        }
        self.submit_broadcasts(frames.get(..n).unwrap_or(&[]));
    }

    /// A unicast pose packet (e.g. ext-pose, port 6 ch 1 type 8) for `link`; latest value wins.
    pub fn submit_pose_unicast(&mut self, link: usize, frame: &[u8]) -> Result<(), LinkError> {
        let f = Frame::new(frame)?;
        self.slot(link)?.pose = Some(f);
        Ok(())
    }

    fn want(s: &Slot, now: Instant, poll: bool, stream_window: Duration) -> Option<Class> {
        if s.link.has_pending() {
            // The unacked frame must go again first (exactly-once), but at e-stop priority when an
            // e-stop waits behind it, so it is not queued behind poses and params.
            if s.estop.is_some() {
                return Some(Class::EmergencyStop);
            }
            return Some(s.inflight_class);
        }
        if !s.link.accepts_data() {
            return None;
        }
        if s.estop.is_some() {
            Some(Class::EmergencyStop)
        } else if s.setpoint.is_some() {
            Some(Class::Setpoint)
        } else if s.pose.is_some() {
            Some(Class::Pose)
        } else if s.params.front().is_some() {
            Some(Class::Param)
        } else if poll && s.link.poll_due(now) && !Self::streaming_drained(s, now, stream_window) {
            Some(Class::Poll)
        } else {
            None
        }
    }

    /// True when `s` streams setpoints and its acks keep up with its downlink: a poll would
    /// only find an empty ack.
    fn streaming_drained(s: &Slot, now: Instant, window: Duration) -> bool {
        !window.is_zero()
            && s.last_setpoint
                .is_some_and(|t| now.saturating_duration_since(t) < window)
            && s.link.data_acks_in_row() < STREAM_BACKLOG_ACKS
    }

    fn broadcast_target(&self) -> RadioTarget {
        RadioTarget::broadcast(self.cfg.broadcast_channel, self.cfg.broadcast_rate)
    }

    fn pick_link(&mut self, class: Class, now: Instant) -> Option<usize> {
        let n = self.slots.len();
        let ci = class_index(class);
        let start = self.rr.get(ci).copied().unwrap_or(0);
        let (poll, window) = (self.cfg.poll, self.cfg.stream_window);
        let found = (1..=n).map(|k| (start + k) % n).find(|&i| {
            self.slots
                .get(i)
                .and_then(|s| Self::want(s, now, poll, window))
                == Some(class)
        })?;
        if let Some(r) = self.rr.get_mut(ci) {
            *r = found;
        }
        Some(found)
    }

    fn unicast(&mut self, i: usize, class: Class, now: Instant) -> Option<Transfer> {
        let s = self.slots.get_mut(i)?;
        let forced = s.link.has_pending();
        let resend = s.link.resending();
        if resend && class == Class::Setpoint && s.inflight_class == Class::Setpoint {
            // A lost setpoint with a newer one waiting: the retry carries the newer one. It stays
            // queued too: if only the ack was lost, the Crazyflie drops this retry as a repeat
            // (same safelink bits), and the newer setpoint must still go once with new bits.
            if let Some(sp) = s.setpoint {
                if let Ok(Some(frame)) = s.link.refresh_inflight(now, sp.bytes()) {
                    self.counters.retries += 1;
                    self.counters.retries_refreshed += 1;
                    return Some(self.issue(i, class, frame));
                }
            }
        }
        let data = if forced {
            None
        } else {
            match class {
                Class::EmergencyStop => s.estop,
                Class::Setpoint => s.setpoint,
                Class::Pose => s.pose,
                Class::Param => s.params.front().copied(),
                Class::Poll => None,
            }
        };
        let (frame, consumed) = s.link.transmit(now, data.as_ref().map(Frame::bytes)).ok()?;
        if consumed {
            match class {
                Class::EmergencyStop => {
                    s.estop = s.estop_then[0].take();
                    s.estop_then.swap(0, 1);
                }
                Class::Setpoint => {
                    s.setpoint = None;
                    s.last_setpoint = Some(now);
                }
                Class::Pose => s.pose = None,
                Class::Param => s.params.pop(),
                Class::Poll => {}
            }
        }
        if !forced {
            s.inflight_class = if consumed {
                class
            } else {
                Class::Poll.min(class)
            };
        }
        self.counters.retries += u64::from(resend);
        Some(self.issue(i, class, frame))
    }

    fn issue(&mut self, i: usize, class: Class, frame: Frame) -> Transfer {
        let target = self.slots.get(i).map_or_else(
            || RadioTarget::broadcast(self.cfg.broadcast_channel, self.cfg.broadcast_rate),
            |s| s.target,
        );
        self.pending = Pending::Unicast(i);
        if let Some(c) = self.counters.unicast.get_mut(class_index(class)) {
            *c += 1;
        }
        self.counters.transfers += 1;
        Transfer::Unicast {
            link: i,
            target,
            frame,
            class,
        }
    }

    fn take_broadcast(&mut self, class: Class) -> Option<Transfer> {
        let target = self.broadcast_target();
        let pair = self.cfg.pair_broadcasts;
        let (frame, second) = if class == Class::EmergencyStop {
            let b = self.estop_bcast.as_mut()?;
            b.repeats_left = b.repeats_left.saturating_sub(1);
            let f = b.frame;
            if b.repeats_left == 0 {
                self.estop_bcast = None;
            }
            (f, None)
        } else {
            let first = self.pose_bcast.iter().position(|b| b.repeats_left > 0)?;
            let f = self.pose_bcast.get(first)?.frame;
            let second = if pair {
                self.pose_bcast.iter().enumerate().position(|(k, b)| {
                    k != first
                        && b.repeats_left > 0
                        && b.frame.len() == f.len()
                        && crate::dongle::wire::pairable(f.len())
                })
            } else {
                None
            };
            let mut out2 = None;
            for k in [Some(first), second].into_iter().flatten() {
                if let Some(b) = self.pose_bcast.get_mut(k) {
                    b.repeats_left -= 1;
                    if k != first {
                        out2 = Some(b.frame);
                    }
                }
            }
            if self.pose_bcast.iter().all(|b| b.repeats_left == 0) {
                self.pose_bcast.clear();
            }
            (f, out2)
        };
        self.pending = Pending::Broadcast(class);
        self.counters.transfers += 1;
        self.counters.broadcast_packets += 1 + u64::from(second.is_some());
        Some(Transfer::Broadcast {
            target,
            frame,
            second,
            class,
        })
    }

    /// The next transfer at `now`, or `None` when there is nothing to send (or a transfer is
    /// still outstanding: call [`Self::complete`] first).
    pub fn next(&mut self, now: Instant) -> Option<Transfer> {
        if self.pending != Pending::None {
            return None;
        }
        if self.estop_bcast.is_some() {
            return self.take_broadcast(Class::EmergencyStop);
        }
        // The most urgent class any link wants (one pass), then the next link in that class's
        // round robin; pose broadcasts go after setpoints and before unicast poses.
        let (poll, window) = (self.cfg.poll, self.cfg.stream_window);
        let best = self
            .slots
            .iter()
            .filter_map(|s| Self::want(s, now, poll, window))
            .min();
        if best.map_or(true, |c| c >= Class::Pose) && !self.pose_bcast.is_empty() {
            return self.take_broadcast(Class::Pose);
        }
        let class = best?;
        let i = self.pick_link(class, now)?;
        self.unicast(i, class, now)
    }

    /// Report the outcome of the transfer last returned by [`Self::next`]. For broadcasts pass
    /// `Ok(None)`; for unicasts the ack, or the driver error (counted as not acked).
    pub fn complete(
        &mut self,
        now: Instant,
        result: Result<Option<&Ack>, ErrorKind>,
    ) -> Completion {
        let pending = std::mem::replace(&mut self.pending, Pending::None);
        let Pending::Unicast(i) = pending else {
            return Completion::default();
        };
        let Some(s) = self.slots.get_mut(i) else {
            return Completion::default();
        };
        let r = match result {
            Ok(Some(a)) => Ok(a),
            Ok(None) => Err(ErrorKind::Protocol),
            Err(e) => Err(e),
        };
        let out = s.link.on_result(now, r);
        Completion {
            downlink: out.downlink.map(|f| (i, f)),
        }
    }
}

/// Carry out one transfer on a Crazyradio and report it back to the scheduler; `now` is taken
/// after the transfer by `clock_after`. Returns the driver error, if any (already accounted as
/// not acked), and what the transfer produced.
pub fn execute<B: UsbBackend>(
    radio: &mut Crazyradio<B>,
    sched: &mut Scheduler,
    transfer: &Transfer,
    clock_after: impl FnOnce() -> Instant,
) -> (Completion, Option<DongleError>) {
    match transfer {
        Transfer::Unicast { target, frame, .. } => {
            let r = radio.send(target, frame.bytes());
            let now = clock_after();
            match r {
                Ok(ack) => (sched.complete(now, Ok(Some(&ack))), None),
                Err(e) => (sched.complete(now, Err(e.kind())), Some(e)),
            }
        }
        Transfer::Broadcast {
            target,
            frame,
            second,
            ..
        } => {
            let r = match second {
                Some(b) => radio
                    .send_no_ack_pair(target, frame.bytes(), b.bytes())
                    .map(|_| ()),
                None => radio.send_no_ack(target, frame.bytes()),
            };
            let now = clock_after();
            (sched.complete(now, Ok(None)), r.err())
        }
    }
}
