//! `udp://` peers as a radio lane: [`UdpLane`] implements [`CrtpLink`] over a
//! [`super::udp::UdpHub`] (cflib's SITL format, one CRTP packet per datagram, every peer on one
//! socket). Sends are queued and go out together at the next poll, one `sendmmsg` for the lot
//! (without acks there is nothing to schedule; the radio core polls right after every batch it
//! hands over, and a dropped lane flushes what is left), a broadcast goes to every peer (UDP has
//! no broadcast address), each poll probes the peers that have been silent for
//! [`UDP_POLL_PERIOD`] and takes at most one datagram (one read, whatever the number of peers),
//! and a peer is lost after the link-lost timeout without a datagram from it.

use flocktime::Duration;

use super::lane::{CrtpLink, LaneError, LinkReport, Polled};
use super::scheduler::Class;
use super::udp::{Flushed, HubRead, UdpHub};
use super::{Frame, LinkError};

/// How long a peer may be silent before a [`UdpLane`] sends it a null packet (then at most one
/// per period), so a peer that answers probes shows life (setpoints get no answer over UDP:
/// there are no acks): a fifth of the link-lost timeout, within
/// [`UDP_POLL_PERIOD`]..=[`UDP_POLL_PERIOD_MAX`]. A peer that streams telemetry faster is never
/// probed.
pub fn probe_period(link_lost_after: Duration) -> Duration {
    (link_lost_after / 5).clamp(UDP_POLL_PERIOD, UDP_POLL_PERIOD_MAX)
}

/// The shortest probe period.
pub const UDP_POLL_PERIOD: Duration = Duration::from_millis(10);
/// The longest probe period (at a link-lost timeout of 250 ms or more).
pub const UDP_POLL_PERIOD_MAX: Duration = Duration::from_millis(50);

/// The longest an idle [`UdpLane`] waits before it reads its socket again.
pub const UDP_IDLE_WAIT_MAX: Duration = Duration::from_millis(20);

/// How many times an emergency stop is sent to each peer (UDP has no acks).
pub const UDP_ESTOP_REPEATS: usize = 3;

/// `udp://` peers as a radio lane.
#[derive(Debug)]
pub struct UdpLane {
    hub: UdpHub,
    last_rx: Vec<Option<flocktime::Instant>>,
    last_poll: Vec<Option<flocktime::Instant>>,
    link_lost_after: Duration,
    probe_period: Duration,
    send_errors: u64,
    dropped: u64,
    sent: u64,
    send_calls: u64,
}

impl UdpLane {
    /// A lane over the hub's peers (link k is peer k).
    pub fn new(hub: UdpHub, link_lost_after: Duration) -> Self {
        let n = hub.peers().len();
        UdpLane {
            hub,
            last_rx: vec![None; n],
            last_poll: vec![None; n],
            link_lost_after,
            probe_period: probe_period(link_lost_after),
            send_errors: 0,
            dropped: 0,
            sent: 0,
            send_calls: 0,
        }
    }

    /// The peers.
    pub fn hub(&self) -> &UdpHub {
        &self.hub
    }

    /// Datagrams that could not be sent (they show up as a silent link).
    pub fn send_errors(&self) -> u64 {
        self.send_errors
    }

    /// Datagrams read and dropped: not a CRTP frame, or from an address that is no peer.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Datagrams sent, and the system calls that sent them (`sendmmsg` batches).
    pub fn sent(&self) -> (u64, u64) {
        (self.sent, self.send_calls)
    }

    fn send_to(&mut self, link: usize, frame: &[u8]) -> Result<(), LinkError> {
        if link >= self.hub.peers().len() {
            return Err(LinkError::NoSuchLink(link));
        }
        match self.hub.queue(link, frame) {
            Ok(Some(f)) => self.count(f),
            Ok(None) => {}
            Err(_) => self.send_errors += 1,
        }
        Ok(())
    }

    /// Send what is queued now.
    pub fn flush(&mut self) {
        if self.hub.pending() > 0 {
            let f = self.hub.flush();
            self.count(f);
        }
    }

    fn count(&mut self, f: Flushed) {
        self.sent += f.sent as u64;
        self.send_errors += f.failed as u64;
        self.send_calls += f.calls as u64;
    }
}

impl Drop for UdpLane {
    /// What the last service queued (a final e-stop or landing) still goes out; then the lane's
    /// counters are logged once (a send the kernel refused is otherwise only counted).
    fn drop(&mut self) {
        self.flush();
        let (peers, sent, calls) = (self.hub.peers().len(), self.sent, self.send_calls);
        let (send_errors, dropped) = (self.send_errors, self.dropped);
        if send_errors > 0 || dropped > 0 {
            tracing::warn!(peers, sent, calls, send_errors, dropped, "udp:// lane closed: {send_errors} datagrams could not be sent, {dropped} read and dropped (not CRTP, or from a stranger)");
        } else {
            tracing::info!(peers, sent, calls, "udp:// lane closed");
        }
    }
}

impl CrtpLink for UdpLane {
    fn links(&self) -> usize {
        self.hub.peers().len()
    }

    fn send(&mut self, link: usize, _class: Class, frame: &Frame) -> Result<(), LinkError> {
        self.send_to(link, frame.bytes())
    }

    fn can_broadcast(&self) -> bool {
        false // no broadcast address: `broadcast` sends each frame to every peer
    }

    fn broadcast(&mut self, frames: &[Frame]) -> Result<(), LinkError> {
        for k in 0..self.hub.peers().len() {
            for f in frames {
                self.send_to(k, f.bytes())?;
            }
        }
        Ok(())
    }

    fn emergency_stop(
        &mut self,
        unicast: &[Frame],
        broadcast: &Frame,
        motors_off: Option<&Frame>,
    ) -> Result<(), LinkError> {
        let Some(&first) = unicast.first() else {
            return Err(LinkError::NoSuchLink(0));
        };
        for _ in 0..UDP_ESTOP_REPEATS {
            for k in 0..self.hub.peers().len() {
                // Its own form, then the broadcast form (UDP has no broadcast address).
                let own = unicast.get(k).copied().unwrap_or(first);
                self.send_to(k, own.bytes())?;
                if own != *broadcast {
                    self.send_to(k, broadcast.bytes())?;
                }
                if let Some(m) = motors_off {
                    self.send_to(k, m.bytes())?;
                }
            }
        }
        Ok(())
    }

    fn poll(&mut self, now: flocktime::Instant) -> Polled {
        let mut out = Polled::default();
        for k in 0..self.hub.peers().len() {
            let period = self.probe_period;
            let silent = |t: Option<&Option<flocktime::Instant>>| {
                t.copied().flatten().map_or(true, |t| now - t >= period)
            };
            if !(silent(self.last_rx.get(k)) && silent(self.last_poll.get(k))) {
                continue;
            }
            match self.hub.queue(k, &[0xFF]) {
                Ok(f) => {
                    if let Some(f) = f {
                        self.count(f);
                    }
                    out.worked = true;
                }
                Err(_) => self.send_errors += 1,
            }
            if let Some(t) = self.last_poll.get_mut(k) {
                *t = Some(now);
            }
        }
        // Everything queued since the last poll (the batch, services, probes) in one go.
        self.flush();
        match self.hub.recv() {
            Ok(HubRead::Frame(k, f)) => {
                if let Some(t) = self.last_rx.get_mut(k) {
                    *t = Some(now);
                }
                out.worked = true;
                out.downlink = Some((k, f));
            }
            Ok(HubRead::Malformed | HubRead::Foreign) => {
                self.dropped += 1;
                out.worked = true;
            }
            Ok(HubRead::Empty) => {}
            Err(e) => out.error = Some(LaneError::Udp(e)),
        }
        out
    }

    fn health(&self, link: usize, now: flocktime::Instant) -> LinkReport {
        let rx = self.last_rx.get(link).copied().flatten();
        let alive = rx.is_some_and(|t| now - t < self.link_lost_after);
        LinkReport {
            up: rx.is_some(),
            lost: !alive,
            quality: if alive { 1.0 } else { 0.0 },
            rssi_dbm: None,
            silent: rx.map_or(Duration::ZERO, |t| now - t),
            usb_resyncs: 0,
        }
    }

    fn alive(&self) -> bool {
        true
    }

    /// Until the next probe is due, at most [`UDP_IDLE_WAIT_MAX`]: the peers push their
    /// downlink, which waits in the socket until then (in flight every batch wakes the thread
    /// sooner).
    fn idle_wait(&self, now: flocktime::Instant) -> Option<Duration> {
        if self.hub.pending() > 0 {
            return Some(Duration::ZERO); // queued datagrams go out at the next poll
        }
        let mut wait = UDP_IDLE_WAIT_MAX;
        for (rx, poll) in self.last_rx.iter().zip(&self.last_poll) {
            let Some(last) = rx.max(poll) else {
                return Some(Duration::ZERO);
            };
            let due = *last + self.probe_period;
            wait = wait.min(if due > now { due - now } else { Duration::ZERO });
        }
        Some(wait)
    }
}
