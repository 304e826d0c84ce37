//! A lane served by a `flockd radio-node` on another machine (issue 16). The central daemon's
//! radio core drives a [`RemoteLane`] like any [`CrtpLink`]: its frames are gathered and sent
//! to the node as one message per poll ([`super::node_wire`]), the node's reports bring back
//! each link's state, the downlink and the e-stops it sent. A node that stops reporting for
//! the link-lost timeout makes every link of the lane lost, so the failsafes act as for a
//! Crazyflie out of range. [`NodeServer`] is the node's side: it applies the messages to its
//! local lane (a Crazyradio, or `udp://` peers), polls it, and reports. Both speak through a
//! [`NodeTransport`] (Zenoh in the daemon; [`ChannelTransport`] in-process, for tests).

use std::collections::VecDeque;

use flocktime::{Duration, Instant};

use super::lane::{CrtpLink, LinkReport, Polled};
use super::node_wire::{
    decode_report, decode_uplink, encode_estop, encode_report, FramesWriter, Item, ReportHead,
    ReportItem, UplinkKind, MAX_LANE_LINKS, MAX_MESSAGE, MOTORS_OFF_LINK,
};
use super::scheduler::Class;
use super::will::{CentralWill, Deputy, Firing, Will, WILL_REPEATS};
use super::{Frame, LinkError};

/// How a central daemon and a radio node exchange messages (one per lane and direction).
pub trait NodeTransport: Send {
    /// Hand one message to the other side; false if it could not be sent (counted).
    fn send(&mut self, msg: &[u8]) -> bool;
    /// The next message from the other side, copied into `buf`; its length.
    fn recv(&mut self, buf: &mut [u8]) -> Option<usize>;
}

impl<T: NodeTransport + ?Sized> NodeTransport for Box<T> {
    fn send(&mut self, msg: &[u8]) -> bool {
        (**self).send(msg)
    }

    fn recv(&mut self, buf: &mut [u8]) -> Option<usize> {
        (**self).recv(buf)
    }
}

/// Called when a message arrives for a lane (wakes its thread).
pub type WakeFn = Box<dyn Fn() + Send + Sync>;

/// Reads the wall clock, µs since the UNIX epoch, to stamp messages (the processes of one
/// machine can compare them; 0: not stamped).
pub type StampFn = Box<dyn Fn() -> u64 + Send>;

type WakeSlot = std::sync::Arc<std::sync::Mutex<Option<WakeFn>>>;

/// An in-process transport: two bounded channels (tests, and a node in the same process).
pub struct ChannelTransport {
    tx: std::sync::mpsc::SyncSender<Vec<u8>>,
    rx: std::sync::mpsc::Receiver<Vec<u8>>,
    own_wake: WakeSlot,
    peer_wake: WakeSlot,
}

impl std::fmt::Debug for ChannelTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChannelTransport").finish_non_exhaustive()
    }
}

impl ChannelTransport {
    /// Two connected ends (each holds `capacity` messages at most).
    pub fn pair(capacity: usize) -> (Self, Self) {
        let (a_tx, a_rx) = std::sync::mpsc::sync_channel(capacity);
        let (b_tx, b_rx) = std::sync::mpsc::sync_channel(capacity);
        let (wa, wb): (WakeSlot, WakeSlot) = (Default::default(), Default::default());
        (
            ChannelTransport {
                tx: a_tx,
                rx: b_rx,
                own_wake: std::sync::Arc::clone(&wa),
                peer_wake: std::sync::Arc::clone(&wb),
            },
            ChannelTransport {
                tx: b_tx,
                rx: a_rx,
                own_wake: wb,
                peer_wake: wa,
            },
        )
    }

    /// Call `wake` whenever the other end sends this end a message.
    pub fn set_wake(&self, wake: WakeFn) {
        if let Ok(mut w) = self.own_wake.lock() {
            *w = Some(wake);
        }
    }
}

impl NodeTransport for ChannelTransport {
    fn send(&mut self, msg: &[u8]) -> bool {
        let ok = self.tx.try_send(msg.to_vec()).is_ok();
        if let Ok(w) = self.peer_wake.lock() {
            if let Some(w) = w.as_ref() {
                w();
            }
        }
        ok
    }

    fn recv(&mut self, buf: &mut [u8]) -> Option<usize> {
        let m = self.rx.try_recv().ok()?;
        let dst = buf.get_mut(..m.len())?;
        dst.copy_from_slice(&m);
        Some(m.len())
    }
}

/// Counters of a [`RemoteLane`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RemoteCounters {
    /// Messages sent to the node (heartbeats and e-stop resends included).
    pub sent: u64,
    /// Messages that could not be sent.
    pub send_failures: u64,
    /// Reports received.
    pub reports: u64,
    /// Reports missing by their sequence numbers.
    pub reports_missed: u64,
    /// Messages from the node that did not decode.
    pub malformed: u64,
    /// Reports for another lane fingerprint (the node numbers its links from another config).
    pub foreign: u64,
    /// Downlink packets dropped because the queue was full.
    pub downlink_dropped: u64,
    /// Failed transfers the node reported.
    pub node_errors: u64,
    /// E-stop messages sent again because the node had not confirmed every link yet.
    pub estop_resends: u64,
    /// Will tables sent to the node.
    pub wills_sent: u64,
}

/// Frames a lane queues between two polls, at most (setpoint, pose and a few params per link).
const PENDING_PER_LINK: usize = 8;
/// Downlink packets held for the radio core, at most.
const DOWNLINK_QUEUE: usize = 512;
/// The longest the central daemon stays silent towards a node (an empty frames message then
/// tells the node it is alive, and the node's report says how long it has not heard from it).
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(5);
/// How often an unconfirmed e-stop is sent to the node again.
pub const ESTOP_RESEND_PERIOD: Duration = Duration::from_millis(5);
/// How long an e-stop is sent again while the node does not confirm it.
pub const ESTOP_RESEND_FOR: Duration = Duration::from_secs(2);
/// How often a lane logs its counters when something went wrong.
const LOG_PERIOD: Duration = Duration::from_secs(10);

/// An e-stop the node has not confirmed yet (its report names the last e-stop it applied).
struct EstopOwed {
    msg: Box<[u8]>,
    len: usize,
    seq: u32,
    first: Option<Instant>,
    last: Option<Instant>,
}

/// A lane whose links a radio node serves.
pub struct RemoteLane<T: NodeTransport> {
    transport: T,
    links: usize,
    can_broadcast: bool,
    node_timeout: Duration,
    lane_id: u32,
    pending: Vec<Item>,
    buf: Box<[u8]>,
    inbuf: Box<[u8]>,
    seq_out: u32,
    seq_in: Option<u32>,
    last_sent: Option<Instant>,
    reports: Vec<LinkReport>,
    last_report: Option<Instant>,
    node_alive: bool,
    node_can_broadcast: bool,
    uplink_silent: Duration,
    failovers: u32,
    downlink: VecDeque<(usize, Frame)>,
    estops: VecDeque<usize>,
    estop: Option<EstopOwed>,
    counters: RemoteCounters,
    logged: RemoteCounters,
    next_log: Option<Instant>,
    /// The node fault last logged (a change is logged at once, saying why the links are lost).
    fault: Option<&'static str>,
    stamp: Option<StampFn>,
    /// The will table sent to the node.
    will: CentralWill,
}

impl<T: NodeTransport> std::fmt::Debug for RemoteLane<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RemoteLane")
            .field("links", &self.links)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl<T: NodeTransport> RemoteLane<T> {
    /// A lane of `links` links (at most [`MAX_LANE_LINKS`]) with fingerprint `lane_id`
    /// ([`super::node_wire::lane_id`]) served over `transport`; the node's dongle can broadcast
    /// (`can_broadcast`, from the dongle kind the config declares: a node whose dongle cannot
    /// makes its links lost); its links are lost once the node has not reported, or has not
    /// heard from this side, for `node_timeout` (the link-lost timeout).
    pub fn new(
        transport: T,
        links: usize,
        can_broadcast: bool,
        node_timeout: Duration,
        lane_id: u32,
    ) -> Self {
        let links = links.min(MAX_LANE_LINKS);
        RemoteLane {
            transport,
            links,
            can_broadcast,
            node_timeout,
            lane_id,
            pending: Vec::with_capacity(links * PENDING_PER_LINK + 4),
            buf: vec![0u8; MAX_MESSAGE].into_boxed_slice(),
            inbuf: vec![0u8; MAX_MESSAGE].into_boxed_slice(),
            seq_out: 0,
            seq_in: None,
            last_sent: None,
            reports: vec![LinkReport::default(); links],
            last_report: None,
            node_alive: true,
            node_can_broadcast: true,
            uplink_silent: Duration::ZERO,
            failovers: 0,
            downlink: VecDeque::with_capacity(DOWNLINK_QUEUE),
            estops: VecDeque::with_capacity(links.max(1)),
            estop: None,
            counters: RemoteCounters::default(),
            logged: RemoteCounters::default(),
            next_log: None,
            fault: None,
            stamp: None,
            will: CentralWill::new(links),
        }
    }

    /// Stamp every message with `stamp`'s wall clock (the node measures the transport's delay).
    pub fn with_stamp(mut self, stamp: StampFn) -> Self {
        self.stamp = Some(stamp);
        self
    }

    fn now_us(&self) -> u64 {
        self.stamp.as_ref().map_or(0, |f| f())
    }

    /// Counters.
    pub fn counters(&self) -> RemoteCounters {
        self.counters
    }

    /// When the node last reported.
    pub fn last_report(&self) -> Option<Instant> {
        self.last_report
    }

    /// True while an e-stop waits for the node's confirmation.
    pub fn estop_unconfirmed(&self) -> bool {
        self.estop.is_some()
    }

    /// Send the queued frames, or a heartbeat when nothing was sent for [`HEARTBEAT_PERIOD`].
    fn flush(&mut self, now: Instant) -> bool {
        let quiet = self.last_sent.map_or(true, |t| now - t >= HEARTBEAT_PERIOD);
        if self.pending.is_empty() && !quiet {
            return false;
        }
        self.seq_out = self.seq_out.wrapping_add(1);
        let sent_us = self.now_us();
        let mut w = FramesWriter::new(&mut self.buf, self.seq_out, sent_us, self.lane_id);
        for it in &self.pending {
            w.item(it);
        }
        self.pending.clear();
        match w.finish() {
            Ok(n) => {
                self.ship(n);
            }
            Err(_) => self.counters.send_failures += 1,
        }
        self.last_sent = Some(now);
        true
    }

    /// Send the will table when it changed or is due again ([`super::will::WILL_RESEND`]).
    fn send_will(&mut self, now: Instant) -> bool {
        if !self.will.due(now) {
            return false;
        }
        self.seq_out = self.seq_out.wrapping_add(1);
        let sent_us = self.now_us();
        match self
            .will
            .encode(&mut self.buf, self.seq_out, sent_us, self.lane_id, now)
        {
            Ok(n) => {
                if self.ship(n) {
                    self.counters.wills_sent += 1;
                }
            }
            Err(_) => self.counters.send_failures += 1,
        }
        true
    }

    fn ship(&mut self, n: usize) -> bool {
        let ok = self.buf.get(..n).is_some_and(|m| self.transport.send(m));
        if ok {
            self.counters.sent += 1;
        } else {
            self.counters.send_failures += 1;
        }
        ok
    }

    /// Send an unconfirmed e-stop again every [`ESTOP_RESEND_PERIOD`], for [`ESTOP_RESEND_FOR`].
    fn resend_estop(&mut self, now: Instant) -> bool {
        let Some(e) = self.estop.as_mut() else {
            return false;
        };
        let first = *e.first.get_or_insert(now);
        if now - first >= ESTOP_RESEND_FOR {
            tracing::error!(
                links = self.links,
                "the radio node never confirmed the emergency stop (unreachable?): its Crazyflies may still fly"
            );
            self.estop = None;
            return false;
        }
        if e.last.is_some_and(|t| now - t < ESTOP_RESEND_PERIOD) {
            return false;
        }
        e.last = Some(now);
        let ok = e.msg.get(..e.len).is_some_and(|m| self.transport.send(m));
        self.counters.estop_resends += 1;
        if ok {
            self.counters.sent += 1;
        } else {
            self.counters.send_failures += 1;
        }
        true
    }

    fn take_reports(&mut self, now: Instant) -> bool {
        let mut any = false;
        let mut msg = std::mem::take(&mut self.inbuf);
        while let Some(n) = self.transport.recv(&mut msg) {
            any = true;
            let Some(m) = msg.get(..n) else { continue };
            // Decode once without acting, so half a message never applies.
            let head = match decode_report(m, |_| {}) {
                Ok(h) => h,
                Err(_) => {
                    self.counters.malformed += 1;
                    continue;
                }
            };
            if head.lane != self.lane_id {
                self.counters.foreign += 1;
                continue;
            }
            let (reports, downlink, estops, links) = (
                &mut self.reports,
                &mut self.downlink,
                &mut self.estops,
                self.links,
            );
            let mut dropped = 0;
            let _ = decode_report(m, |it| match it {
                ReportItem::Link(k, r) => {
                    if let Some(slot) = reports.get_mut(usize::from(k)) {
                        *slot = r;
                    }
                }
                ReportItem::EstopSent(k) if usize::from(k) < links => {
                    estops.push_back(usize::from(k));
                }
                ReportItem::Downlink(k, f) if usize::from(k) < links => {
                    if downlink.len() < DOWNLINK_QUEUE {
                        downlink.push_back((usize::from(k), f));
                    } else {
                        dropped += 1;
                    }
                }
                _ => {}
            });
            self.counters.downlink_dropped += dropped;
            self.counters.reports += 1;
            self.counters.reports_missed += missed_before(&mut self.seq_in, head.seq);
            if self.estop.as_ref().is_some_and(|e| e.seq == head.estop_seq) {
                self.estop = None;
            }
            self.node_alive = head.alive;
            self.node_can_broadcast = head.can_broadcast;
            self.uplink_silent = Duration::from_micros(u64::from(head.uplink_silent_us));
            self.failovers = head.failovers;
            self.counters.node_errors += u64::from(head.errors);
            self.last_report = Some(now);
        }
        self.inbuf = msg;
        any
    }

    fn node_silent(&self, now: Instant) -> Option<Duration> {
        self.last_report.map(|t| now - t)
    }

    /// Why the node's links cannot be trusted now, if they cannot.
    fn node_fault(&self, now: Instant) -> Option<&'static str> {
        match self.node_silent(now) {
            None => Some("no report from the radio node yet"),
            Some(s) if s >= self.node_timeout => Some("the radio node stopped reporting"),
            Some(_) if self.uplink_silent >= self.node_timeout => {
                Some("the radio node does not hear the daemon")
            }
            Some(_) if !self.node_alive => Some("the radio node's dongle is gone"),
            Some(_) if self.can_broadcast && !self.node_can_broadcast => Some(
                "the radio node's dongle cannot broadcast but the config declares one that can",
            ),
            Some(_) => None,
        }
    }

    fn log_counters(&mut self, now: Instant) {
        let fault = self.node_fault(now);
        if fault != self.fault {
            match fault {
                Some(why) if self.last_report.is_some() => {
                    tracing::warn!(
                        fault = why,
                        links = self.links,
                        "radio-node lane: its links are lost"
                    )
                }
                Some(_) => {}
                None => tracing::info!(links = self.links, "radio-node lane: the node reports"),
            }
            self.fault = fault;
        }
        if self.next_log.is_some_and(|t| now < t) {
            return;
        }
        self.next_log = Some(now + LOG_PERIOD);
        let c = self.counters;
        let l = self.logged;
        let bad = c.send_failures > l.send_failures
            || c.reports_missed > l.reports_missed
            || c.malformed > l.malformed
            || c.foreign > l.foreign
            || c.downlink_dropped > l.downlink_dropped
            || c.node_errors > l.node_errors;
        if bad {
            tracing::warn!(counters = ?c, fault = ?self.node_fault(now), "radio-node lane: losses or errors since the last report");
        }
        if c.foreign > l.foreign {
            tracing::error!(
                "radio node reports for another lane fingerprint: it numbers its links from another config (run it with the daemon's config file)"
            );
        }
        self.logged = c;
    }
}

impl<T: NodeTransport> CrtpLink for RemoteLane<T> {
    fn links(&self) -> usize {
        self.links
    }

    fn send(&mut self, link: usize, class: Class, frame: &Frame) -> Result<(), LinkError> {
        let l = u8::try_from(link)
            .ok()
            .filter(|_| link < self.links)
            .ok_or(LinkError::NoSuchLink(link))?;
        // Setpoints and poses are latest-value: a newer one replaces an unsent one.
        if matches!(class, Class::Setpoint | Class::Pose) {
            if let Some(it) = self.pending.iter_mut().find(
                |it| matches!(it, Item::Unicast { link, class: c, .. } if *link == l && *c == class),
            ) {
                *it = Item::Unicast {
                    link: l,
                    class,
                    frame: *frame,
                };
                return Ok(());
            }
        }
        if self.pending.len() >= self.pending.capacity() {
            return Err(LinkError::QueueFull {
                capacity: self.pending.capacity(),
            });
        }
        self.pending.push(Item::Unicast {
            link: l,
            class,
            frame: *frame,
        });
        Ok(())
    }

    fn can_broadcast(&self) -> bool {
        self.can_broadcast
    }

    fn broadcast(&mut self, frames: &[Frame]) -> Result<(), LinkError> {
        if !self.can_broadcast {
            return Err(LinkError::BroadcastUnsupported);
        }
        self.pending.retain(|it| !matches!(it, Item::Broadcast(_)));
        for f in frames {
            if self.pending.len() >= self.pending.capacity() {
                return Err(LinkError::QueueFull {
                    capacity: self.pending.capacity(),
                });
            }
            self.pending.push(Item::Broadcast(*f));
        }
        Ok(())
    }

    /// Sent at once, then again every [`ESTOP_RESEND_PERIOD`] (from the polls) until the node
    /// reports it sent each link's e-stop, for up to [`ESTOP_RESEND_FOR`].
    fn emergency_stop(
        &mut self,
        unicast: &[Frame],
        broadcast: &Frame,
        motors_off: Option<&Frame>,
    ) -> Result<(), LinkError> {
        let Some(&first) = unicast.first() else {
            return Err(LinkError::NoSuchLink(0));
        };
        // Queued traffic is dropped; every link gets its own form (the first for the rest).
        self.pending.clear();
        // Stopped Crazyflies get no will (the node drops its own at the e-stop too).
        self.will.clear();
        let mut forms = [first; MAX_LANE_LINKS];
        for (k, f) in forms.iter_mut().enumerate().take(self.links) {
            *f = unicast.get(k).copied().unwrap_or(first);
        }
        self.seq_out = self.seq_out.wrapping_add(1);
        let forms = forms.get(..self.links).unwrap_or(&[]);
        let sent_us = self.now_us();
        let mut msg = vec![0u8; MAX_MESSAGE].into_boxed_slice();
        let n = encode_estop(
            &mut msg,
            self.seq_out,
            sent_us,
            self.lane_id,
            forms,
            broadcast,
            motors_off,
        )
        .map_err(|_| LinkError::NodeUnreachable)?;
        let ok = msg.get(..n).is_some_and(|m| self.transport.send(m));
        if ok {
            self.counters.sent += 1;
        } else {
            self.counters.send_failures += 1;
        }
        self.estop = Some(EstopOwed {
            msg,
            len: n,
            seq: self.seq_out,
            first: None,
            last: None,
        });
        if ok {
            Ok(())
        } else {
            Err(LinkError::NodeUnreachable)
        }
    }

    fn poll(&mut self, now: Instant) -> Polled {
        let mut out = Polled {
            worked: self.resend_estop(now),
            ..Polled::default()
        };
        out.worked |= self.flush(now);
        out.worked |= self.send_will(now);
        out.worked |= self.take_reports(now);
        if let Some(d) = self.downlink.pop_front() {
            out.downlink = Some(d);
            out.worked = true;
        }
        if let Some(k) = self.estops.pop_front() {
            out.estop_sent = Some(k);
            out.worked = true;
        }
        self.log_counters(now);
        out
    }

    fn health(&self, link: usize, now: Instant) -> LinkReport {
        let r = self.reports.get(link).copied().unwrap_or_default();
        let silent = self.node_silent(now).unwrap_or(Duration::ZERO);
        match self.node_fault(now) {
            // Never heard from the node: not up.
            Some(_) if self.last_report.is_none() => LinkReport {
                up: false,
                lost: true,
                quality: 0.0,
                ..r
            },
            Some(_) => LinkReport {
                lost: true,
                quality: 0.0,
                silent: r.silent + silent.max(self.uplink_silent),
                ..r
            },
            None => LinkReport {
                silent: r.silent + silent,
                ..r
            },
        }
    }

    /// The lane itself stays serviceable whatever the node says (a node restarted with a
    /// working dongle is read again); a node's lost dongle makes its links lost instead.
    fn alive(&self) -> bool {
        true
    }

    fn failovers(&self) -> u32 {
        self.failovers
    }

    fn set_will(&mut self, link: usize, will: Option<Will>) {
        self.will.set(link, will);
    }
}

/// Counters of a [`NodeServer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NodeCounters {
    /// Messages applied.
    pub applied: u64,
    /// Messages that did not decode (dropped whole).
    pub malformed: u64,
    /// Messages missing by their sequence numbers.
    pub missed: u64,
    /// Frames the local lane refused.
    pub refused: u64,
    /// Reports sent.
    pub reports: u64,
    /// Reports that could not be sent.
    pub report_failures: u64,
    /// Messages for another lane fingerprint (a daemon with another config), refused.
    pub foreign: u64,
    /// E-stop messages received again (resends of one already applied).
    pub estop_repeats: u64,
    /// Will tables received.
    pub wills: u64,
    /// Times the will fired (the central daemon silent in flight).
    pub wills_fired: u64,
    /// Times the central daemon fell silent with a stale will table (not carried out).
    pub wills_stale: u64,
}

/// Messages missing between the last sequence number `last` and `seq` (wrapping; a step back, a
/// repeat or a restart counts none), and `seq` becomes the last. Both ends count their losses so.
fn missed_before(last: &mut Option<u32>, seq: u32) -> u64 {
    let gap = last.map_or(0, |prev| seq.wrapping_sub(prev).wrapping_sub(1));
    *last = Some(seq);
    if gap < u32::MAX / 2 {
        u64::from(gap)
    } else {
        0
    }
}

/// How often a node reports with nothing new (its heartbeat).
pub const REPORT_PERIOD: Duration = Duration::from_millis(5);
/// Broadcast frames one message carries to the lane at most (packed poses and group landings).
const MAX_BROADCASTS: usize = 32;
/// Downlink packets one report carries at most (the rest go in the next).
const REPORT_DOWNLINKS: usize = 64;

/// The node's side of one lane: applies the central daemon's messages to `lane`, polls it, and
/// reports its links' state, downlink and e-stops.
pub struct NodeServer<L: CrtpLink, T: NodeTransport> {
    lane: L,
    transport: T,
    seq_in: Option<u32>,
    seq_out: u32,
    last_report: Option<Instant>,
    downlinks: Vec<(u8, Frame)>,
    estops: Vec<u8>,
    errors: u16,
    health: Vec<LinkReport>,
    msg: Box<[u8]>,
    out: Box<[u8]>,
    counters: NodeCounters,
    stamp: Option<StampFn>,
    /// The last [`DELAYS`] transport delays (sender's stamp → applied here), µs.
    delays_us: Box<[u32]>,
    delays_n: usize,
    lane_id: u32,
    last_uplink: Option<Instant>,
    estop_seq: u32,
    report_now: bool,
    /// The will: what its Crazyflies get if the central daemon falls silent.
    deputy: Deputy,
}

/// The silence from the central daemon after which a node carries out the will, unless
/// [`NodeServer::with_will_after`] sets it (the daemon's `failsafe.onboard_landing_after_ms`
/// default: the same rule as for a failing link).
pub const WILL_AFTER: Duration = Duration::from_millis(100);

/// Transport delays a node keeps for [`NodeServer::delay_percentiles`].
pub const DELAYS: usize = 8192;

impl<L: CrtpLink, T: NodeTransport> std::fmt::Debug for NodeServer<L, T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NodeServer")
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl<L: CrtpLink, T: NodeTransport> NodeServer<L, T> {
    /// Serve `lane`, whose fingerprint is `lane_id` ([`super::node_wire::lane_id`]: messages
    /// for another are refused), over `transport`.
    pub fn new(lane: L, transport: T, lane_id: u32) -> Self {
        let n = lane.links();
        NodeServer {
            lane,
            transport,
            seq_in: None,
            seq_out: 0,
            last_report: None,
            downlinks: Vec::with_capacity(REPORT_DOWNLINKS),
            estops: Vec::with_capacity(n.max(1)),
            errors: 0,
            health: vec![LinkReport::default(); n],
            msg: vec![0u8; MAX_MESSAGE].into_boxed_slice(),
            out: vec![0u8; MAX_MESSAGE].into_boxed_slice(),
            counters: NodeCounters::default(),
            stamp: None,
            delays_us: vec![0u32; DELAYS].into_boxed_slice(),
            delays_n: 0,
            lane_id,
            last_uplink: None,
            estop_seq: 0,
            report_now: false,
            deputy: Deputy::new(n, WILL_AFTER),
        }
    }

    /// Carry out the will after `after` of silence from the central daemon.
    pub fn with_will_after(mut self, after: Duration) -> Self {
        self.deputy = Deputy::new(self.lane.links(), after);
        self
    }

    /// The will as last received.
    pub fn deputy(&self) -> &Deputy {
        &self.deputy
    }

    /// Stamp reports with `stamp`'s wall clock and measure each frames message's transport
    /// delay against it.
    pub fn with_stamp(mut self, stamp: StampFn) -> Self {
        self.stamp = Some(stamp);
        self
    }

    /// Transport delay of the frames messages (their sender's stamp → applied here) over the
    /// last [`DELAYS`]: (count, p50 µs, p99 µs, max µs); `None` before the first stamped one.
    /// Sorts a copy: call it for a summary, not per message.
    pub fn delay_percentiles(&self) -> Option<(usize, u32, u32, u32)> {
        let n = self.delays_n.min(DELAYS);
        let mut v: Vec<u32> = self.delays_us.get(..n)?.to_vec();
        if v.is_empty() {
            return None;
        }
        v.sort_unstable();
        let at = |q: f64| {
            let i = ((v.len() - 1) as f64 * q).round() as usize;
            v.get(i).copied().unwrap_or(0)
        };
        Some((self.delays_n, at(0.5), at(0.99), at(1.0)))
    }

    /// The lane.
    pub fn lane(&self) -> &L {
        &self.lane
    }

    /// The lane, mutably.
    pub fn lane_mut(&mut self) -> &mut L {
        &mut self.lane
    }

    /// Counters.
    pub fn counters(&self) -> NodeCounters {
        self.counters
    }

    fn apply(&mut self, n: usize, now: Instant) {
        let Some(m) = self.msg.get(..n) else { return };
        let head = match decode_uplink(m, |_| {}) {
            Ok(h) => h,
            Err(_) => {
                self.counters.malformed += 1;
                return;
            }
        };
        if head.lane != self.lane_id {
            self.counters.foreign += 1;
            return;
        }
        self.last_uplink = Some(now);
        if self.deputy.heard() {
            tracing::warn!(
                lane = self.lane_id,
                "radio node: the central daemon is back (its setpoints take over again)"
            );
        }
        if head.kind == UplinkKind::Will {
            // Decoded once already: the second pass cannot fail half-way.
            let deputy = &mut self.deputy;
            deputy.begin();
            let decoded = decode_uplink(m, |it| {
                if let Item::Unicast { link, frame, .. } = it {
                    deputy.add(link, frame);
                }
            });
            if decoded.is_ok() {
                self.counters.refused += deputy.end(now);
                self.counters.wills += 1;
                self.counters.applied += 1;
                self.note_seq(head.seq);
            }
            return;
        }
        if head.kind == UplinkKind::Estop && head.seq == self.estop_seq {
            // A resend of the e-stop already applied: confirm it again, do not redo it.
            self.counters.estop_repeats += 1;
            self.report_now = true;
            return;
        }
        let mut bcast: [Option<Frame>; MAX_BROADCASTS] = [None; MAX_BROADCASTS];
        let mut nb = 0;
        let mut estop_forms: Vec<Frame> = Vec::new();
        let (mut estop_bcast, mut motors_off) = (None, None);
        let mut refused = 0;
        let lane = &mut self.lane;
        let kind = decode_uplink(m, |it| match it {
            Item::Unicast {
                link,
                class: Class::EmergencyStop,
                frame,
            } if link == MOTORS_OFF_LINK => motors_off = Some(frame),
            Item::Unicast { link, class, frame } => {
                if class == Class::EmergencyStop && head.kind == UplinkKind::Estop {
                    estop_forms.push(frame);
                } else if lane.send(usize::from(link), class, &frame).is_err() {
                    refused += 1;
                }
            }
            Item::Broadcast(f) => {
                estop_bcast = Some(f);
                match bcast.get_mut(nb) {
                    Some(slot) => {
                        *slot = Some(f);
                        nb += 1;
                    }
                    None => refused += 1,
                }
            }
        });
        let Ok(head) = kind else { return };
        let (kind, seq) = (head.kind, head.seq);
        if let (Some(f), true) = (self.stamp.as_ref(), head.sent_us > 0) {
            if kind == UplinkKind::Frames {
                let d = f().saturating_sub(head.sent_us);
                if let Some(slot) = self.delays_us.get_mut(self.delays_n % DELAYS) {
                    *slot = u32::try_from(d).unwrap_or(u32::MAX);
                }
                self.delays_n += 1;
            }
        }
        match kind {
            UplinkKind::Estop => {
                if let Some(b) = estop_bcast {
                    if self
                        .lane
                        .emergency_stop(&estop_forms, &b, motors_off.as_ref())
                        .is_err()
                    {
                        refused += 1;
                    }
                }
                self.estop_seq = seq;
                self.report_now = true;
                // Stopped: nothing may land (spin up) them later.
                self.deputy.clear();
            }
            UplinkKind::Frames if nb > 0 => {
                let mut frames = [Frame::default(); MAX_BROADCASTS];
                for (d, s) in frames.iter_mut().zip(bcast.iter().flatten()) {
                    *d = *s;
                }
                if self
                    .lane
                    .broadcast(frames.get(..nb).unwrap_or(&[]))
                    .is_err()
                {
                    refused += 1;
                }
            }
            UplinkKind::Frames | UplinkKind::Will => {}
        }
        self.counters.refused += refused;
        self.counters.applied += 1;
        self.note_seq(seq);
    }

    /// Count the messages missing before `seq`.
    fn note_seq(&mut self, seq: u32) {
        self.counters.missed += missed_before(&mut self.seq_in, seq);
    }

    /// The central daemon has been silent for the will's timeout in flight: every Crazyflie
    /// with a will gets its frames (its onboard landing), [`WILL_REPEATS`] times.
    fn carry_out_will(&mut self, now: Instant) {
        let (deputy, lane) = (&self.deputy, &mut self.lane);
        let mut refused = 0;
        for _ in 0..WILL_REPEATS {
            for (k, will) in deputy.table().iter() {
                for f in will {
                    refused += u64::from(lane.send(k, Class::Param, f).is_err());
                }
            }
        }
        self.counters.refused += refused;
        self.counters.wills_fired += 1;
        let silent_ms = self.last_uplink.map_or(0, |t| (now - t).as_millis());
        tracing::error!(
            lane = self.lane_id,
            silent_ms,
            crazyflies = deputy.table().len(),
            refused,
            "failsafe: nothing from the central daemon for {silent_ms} ms in flight: this node handed its Crazyflies to their onboard high-level commanders (they land on their own estimate)"
        );
    }

    fn report(&mut self, now: Instant) {
        for (k, h) in self.health.iter_mut().enumerate() {
            *h = self.lane.health(k, now);
        }
        self.seq_out = self.seq_out.wrapping_add(1);
        let uplink_silent_us = self.last_uplink.map_or(u32::MAX, |t| {
            u32::try_from((now - t).as_micros()).unwrap_or(u32::MAX)
        });
        let head = ReportHead {
            seq: self.seq_out,
            sent_us: self.stamp.as_ref().map_or(0, |f| f()),
            lane: self.lane_id,
            can_broadcast: self.lane.can_broadcast(),
            uplink_silent_us,
            estop_seq: self.estop_seq,
            alive: self.lane.alive(),
            failovers: self.lane.failovers(),
            errors: self.errors,
        };
        let r = encode_report(
            &mut self.out,
            &head,
            &self.health,
            &self.estops,
            &self.downlinks,
        );
        let sent = r.is_ok_and(|n| self.out.get(..n).is_some_and(|m| self.transport.send(m)));
        if sent {
            self.counters.reports += 1;
        } else {
            self.counters.report_failures += 1;
        }
        self.downlinks.clear();
        self.estops.clear();
        self.errors = 0;
        self.last_report = Some(now);
    }

    /// One step at `now`: apply what the central daemon sent, carry out one poll of the lane
    /// (one transfer on a dongle), and report when there is downlink, an e-stop went out, or
    /// [`REPORT_PERIOD`] has passed. Returns true if the lane transferred something.
    pub fn step(&mut self, now: Instant) -> bool {
        let mut msg = std::mem::take(&mut self.msg);
        while let Some(n) = self.transport.recv(&mut msg) {
            self.msg = msg;
            self.apply(n, now);
            msg = std::mem::take(&mut self.msg);
        }
        self.msg = msg;
        match self.deputy.fire(now, self.last_uplink) {
            Some(Firing::Carry) => self.carry_out_will(now),
            Some(Firing::Stale(age)) => {
                self.counters.wills_stale += 1;
                let age_ms = age.as_millis();
                tracing::error!(
                    lane = self.lane_id,
                    age_ms,
                    crazyflies = self.deputy.table().len(),
                    "the central daemon fell silent, but it had stopped refreshing this node's wills {age_ms} ms before (a lost landing message?): not carried out"
                );
            }
            None => {}
        }
        let polled = self.lane.poll(now);
        if let Some((k, f)) = polled.downlink {
            if let Ok(k) = u8::try_from(k) {
                self.downlinks.push((k, f));
            }
        }
        if let Some(k) = polled.estop_sent.and_then(|k| u8::try_from(k).ok()) {
            self.estops.push(k);
        }
        if polled.error.is_some() {
            self.errors = self.errors.saturating_add(1);
        }
        let due = self.last_report.map_or(true, |t| now - t >= REPORT_PERIOD);
        if due
            || std::mem::take(&mut self.report_now)
            || !self.estops.is_empty()
            || self.downlinks.len() >= REPORT_DOWNLINKS
            || (!self.downlinks.is_empty()
                && self
                    .last_report
                    .is_some_and(|t| now - t >= Duration::from_millis(1)))
        {
            self.report(now);
        }
        polled.worked
    }

    /// How long the node may wait before its next step (the lane's idle wait, at most until
    /// the next report is due).
    pub fn idle_wait(&self, now: Instant) -> Duration {
        let report_in = self.last_report.map_or(Duration::ZERO, |t| {
            (t + REPORT_PERIOD).saturating_duration_since(now)
        });
        self.lane
            .idle_wait(now)
            .unwrap_or(Duration::from_millis(1))
            .min(report_in)
    }
}
