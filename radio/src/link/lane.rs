//! The CRTP link seam: [`CrtpLink`], one radio *lane* — a set of Crazyflie links served by one
//! transport — with `send`, `poll(now)` and `health(now)`. Two implementations: [`DongleLane`]
//! (a Crazyradio and its [`Scheduler`]: acked unicasts with safelink, no-ack broadcasts, polls
//! for the downlink; one USB transfer per poll) and `udp_lane::UdpLane` (`udp://` peers, one
//! CRTP packet per datagram). The daemon's radio core drives either through this trait, so kill
//! handling, batches, services, console, relink and link state exist once.
//!
//! A lane says whether it can broadcast ([`CrtpLink::can_broadcast`]). A `DongleLane` whose
//! dongle cannot (a Crazyradio PA before 99.55) refuses [`CrtpLink::broadcast`] with
//! [`LinkError::BroadcastUnsupported`] instead of letting poses vanish, and sends the broadcast
//! e-stop form unicast to every link, acked, right after the unicast form.

use std::sync::Arc;

use flocktime::{Clock, Instant};

use super::scheduler::{execute, Class, Scheduler, Transfer};
use super::udp::UdpError;
use super::{Frame, LinkError, LinkState};
use crate::dongle::{Crazyradio, Error as DongleError, ErrorKind, UsbBackend};

/// What one poll did.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Polled {
    /// Something was transferred (the caller may poll again at once).
    pub worked: bool,
    /// A downlink packet arrived from link `.0`.
    pub downlink: Option<(usize, Frame)>,
    /// An emergency stop went out to link `.0`.
    pub estop_sent: Option<usize>,
    /// The transfer failed (already counted against the link).
    pub error: Option<LaneError>,
    /// The dongle failed and the lane moved its links to its spare in this poll.
    pub failover: bool,
}

/// Why a lane's transfer failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LaneError {
    /// The Crazyradio driver failed.
    #[error("{0}")]
    Dongle(DongleError),
    /// A UDP socket call failed.
    #[error("{0}")]
    Udp(UdpError),
}

impl LaneError {
    /// True when the transport is gone for good (the dongle was unplugged): its links are lost.
    pub fn is_gone(&self) -> bool {
        match self {
            LaneError::Dongle(e) => {
                matches!(e.kind(), ErrorKind::Disconnected | ErrorKind::NotFound)
            }
            LaneError::Udp(_) => false,
        }
    }
}

/// One link's state as its lane sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkReport {
    /// The link has answered at least once and is set up (handshake done).
    pub up: bool,
    /// No answer within the link-lost timeout.
    pub lost: bool,
    /// Link quality in [0, 1].
    pub quality: f32,
    /// Mean RSSI of recent acks, dBm.
    pub rssi_dbm: Option<f32>,
    /// Time since the Crazyflie last answered (an ack, or a datagram over UDP).
    pub silent: flocktime::Duration,
    /// USB resynchronisations of the lane's dongle since open (stale replies discarded after
    /// bulk timeouts, `Crazyradio::resyncs`); the same for every link of the lane, 0 over UDP.
    pub usb_resyncs: u64,
}

/// One radio lane.
pub trait CrtpLink {
    /// Number of links.
    fn links(&self) -> usize;
    /// Queue `frame` for `link` in traffic class `class`: setpoints and unicast poses are
    /// latest-value (a newer one replaces an unsent one), params/logs a bounded FIFO.
    fn send(&mut self, link: usize, class: Class, frame: &Frame) -> Result<(), LinkError>;
    /// Whether [`Self::broadcast`] reaches every Crazyflie with one no-ack packet each. False for
    /// a Crazyradio PA before 99.55 (`broadcast` then fails: send poses unicast with
    /// [`Self::send`] and `Class::Pose`) and for UDP (each broadcast is sent to every peer).
    fn can_broadcast(&self) -> bool;
    /// Pose broadcasts to every Crazyflie of the lane (replace any unsent ones).
    fn broadcast(&mut self, frames: &[Frame]) -> Result<(), LinkError>;
    /// Emergency stop, ahead of everything else: `unicast[k]` to link `k` (each Crazyflie in the
    /// form its firmware obeys; the first one for links beyond the slice), `broadcast` to all (on
    /// a lane that cannot broadcast, `broadcast` goes unicast to every link too), then
    /// `motors_off` (when given) to every link. Queued setpoints, poses and params are dropped.
    fn emergency_stop(
        &mut self,
        unicast: &[Frame],
        broadcast: &Frame,
        motors_off: Option<&Frame>,
    ) -> Result<(), LinkError>;
    /// Carry out at most one transfer at `now` and report it.
    fn poll(&mut self, now: Instant) -> Polled;
    /// Link `link`'s state at `now`.
    fn health(&self, link: usize, now: Instant) -> LinkReport;
    /// False once the transport is gone (an unplugged dongle).
    fn alive(&self) -> bool;

    /// Times the lane moved its links to a spare radio (a dongle lane with a spare; else 0).
    fn failovers(&self) -> u32 {
        0
    }

    /// Link `link`'s will (`super::will`): the frames a radio node sends its Crazyflie if the
    /// central daemon falls silent in flight (`None`: none). Only a lane served by a radio node
    /// keeps it; a local lane has no one to carry it out and ignores it.
    fn set_will(&mut self, _link: usize, _will: Option<[Frame; 2]>) {}

    /// With nothing to do at `now`, how long the lane may wait for new work (a batch or a kill
    /// rings the thread's doorbell earlier) before it must be polled again: the downlink waits
    /// that long at most. `None`: the radio core's default (1 ms).
    fn idle_wait(&self, _now: Instant) -> Option<flocktime::Duration> {
        None
    }
}

/// A Crazyradio and its scheduler as a lane. Each poll carries out one USB transfer; the time a
/// transfer completes is read from `clock` (the driver blocks, or an emulated dongle advances its
/// simulated clock).
pub struct DongleLane<B: UsbBackend> {
    radio: Crazyradio<B>,
    /// A spare Crazyradio on the same channel, opened at start and idle until `radio` fails.
    spare: Option<Crazyradio<B>>,
    failovers: u32,
    sched: Scheduler,
    clock: Arc<dyn Clock>,
    alive: bool,
}

impl<B: UsbBackend> std::fmt::Debug for DongleLane<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DongleLane")
            .field("links", &self.sched.len())
            .field("alive", &self.alive)
            .finish()
    }
}

impl<B: UsbBackend> DongleLane<B> {
    /// A lane over `radio` scheduling with `sched` (its links already added).
    pub fn new(radio: Crazyradio<B>, sched: Scheduler, clock: Arc<dyn Clock>) -> Self {
        DongleLane {
            radio,
            spare: None,
            failovers: 0,
            sched,
            clock,
            alive: true,
        }
    }

    /// With a spare dongle: when `radio` fails (unplugged, USB gone), the lane carries on over
    /// `spare` at once. The links' safelink up/down bits live here, on the host, as in
    /// `cflib:cflib/crtp/radiodriver.py` and `crazyflie-link-cpp:src/CrazyradioThread.cpp` (the
    /// Crazyradio only transmits; crtp-crazyradio.md §3.5), so the
    /// Crazyflies see the same sequence bits and nothing is lost or repeated; the spare's
    /// driver sets its channel, rate and address on its first transfer (settings cache empty).
    pub fn with_spare(mut self, spare: Crazyradio<B>) -> Self {
        self.spare = Some(spare);
        self
    }

    /// True while a spare waits.
    pub fn has_spare(&self) -> bool {
        self.spare.is_some()
    }

    /// The driver (tests reach the emulated backend through it).
    pub fn radio(&self) -> &Crazyradio<B> {
        &self.radio
    }

    /// The driver, mutably.
    pub fn radio_mut(&mut self) -> &mut Crazyradio<B> {
        &mut self.radio
    }

    /// The scheduler.
    pub fn scheduler(&self) -> &Scheduler {
        &self.sched
    }

    /// The driver back (the lane's links and queues are dropped), e.g. to start a new daemon on
    /// the same dongle.
    pub fn into_radio(self) -> Crazyradio<B> {
        self.radio
    }
}

impl<B: UsbBackend> CrtpLink for DongleLane<B> {
    fn links(&self) -> usize {
        self.sched.len()
    }

    fn send(&mut self, link: usize, class: Class, frame: &Frame) -> Result<(), LinkError> {
        match class {
            Class::Setpoint => self.sched.submit_setpoint(link, frame.bytes()),
            Class::Pose => self.sched.submit_pose_unicast(link, frame.bytes()),
            Class::Param | Class::Poll => self.sched.submit_param(link, frame.bytes()),
            Class::EmergencyStop => self.sched.emergency_stop(frame.bytes(), None),
        }
    }

    fn can_broadcast(&self) -> bool {
        self.radio.capabilities().broadcast
    }

    fn broadcast(&mut self, frames: &[Frame]) -> Result<(), LinkError> {
        if !self.can_broadcast() {
            return Err(LinkError::BroadcastUnsupported);
        }
        self.sched.submit_broadcasts(frames);
        Ok(())
    }

    fn emergency_stop(
        &mut self,
        unicast: &[Frame],
        broadcast: &Frame,
        motors_off: Option<&Frame>,
    ) -> Result<(), LinkError> {
        if unicast.is_empty() {
            return Err(LinkError::NoSuchLink(0));
        }
        let no_broadcast = !self.can_broadcast();
        self.sched
            .emergency_stop_per_link(unicast, broadcast, no_broadcast, motors_off);
        Ok(())
    }

    fn poll(&mut self, now: Instant) -> Polled {
        if !self.alive {
            return Polled::default();
        }
        let Some(t) = self.sched.next(now) else {
            return Polled::default();
        };
        let clock = &self.clock;
        let (c, err) = execute(&mut self.radio, &mut self.sched, &t, || clock.now());
        let estop_sent = match t {
            Transfer::Unicast {
                link,
                class: Class::EmergencyStop,
                ..
            } => Some(link),
            _ => None,
        };
        let error = err.map(LaneError::Dongle);
        let mut failover = false;
        if error.as_ref().is_some_and(LaneError::is_gone) {
            match self.spare.take() {
                Some(spare) => {
                    // The failed transfer's frame is still the link's pending one: it goes again
                    // over the spare (exactly once).
                    self.radio = spare;
                    self.failovers += 1;
                    failover = true;
                }
                None => self.alive = false,
            }
        }
        Polled {
            worked: true,
            downlink: c.downlink,
            estop_sent,
            error,
            failover,
        }
    }

    fn health(&self, link: usize, now: Instant) -> LinkReport {
        let Some(l) = self.sched.link(link) else {
            return LinkReport {
                lost: true,
                ..LinkReport::default()
            };
        };
        let h = l.health(now);
        let acked_once = l.stats().last_ack().is_some();
        let up = matches!(l.state(), LinkState::Up { .. }) && acked_once;
        LinkReport {
            up,
            lost: !self.alive || h.lost,
            quality: if self.alive { h.quality } else { 0.0 },
            rssi_dbm: h.rssi_dbm,
            silent: h.since_last_ack,
            usb_resyncs: self.radio.resyncs(),
        }
    }

    fn alive(&self) -> bool {
        self.alive
    }

    fn failovers(&self) -> u32 {
        self.failovers
    }
}
