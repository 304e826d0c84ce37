//! `udp://` peers as a radio lane: [`UdpLane`] implements [`CrtpLink`] over
//! [`super::udp::UdpLink`]s (cflib's SITL format, one CRTP packet per datagram). Sends go out at
//! once (without acks there is nothing to schedule), a broadcast goes to every peer (UDP has no
//! broadcast address), each poll sends the null packets that are due and takes at most one
//! datagram, and a peer is lost after the link-lost timeout without a datagram from it.

use flocktime::Duration;

use super::lane::{CrtpLink, LaneError, LinkReport, Polled};
use super::scheduler::Class;
use super::udp::UdpLink;
use super::{Frame, LinkError};

/// How often a [`UdpLane`] sends each peer a null packet, so a peer that answers polls shows
/// life (setpoints get no answer over UDP: there are no acks).
pub const UDP_POLL_PERIOD: Duration = Duration::from_millis(10);

/// How many times an emergency stop is sent to each peer (UDP has no acks).
pub const UDP_ESTOP_REPEATS: usize = 3;

/// `udp://` peers as a radio lane.
#[derive(Debug)]
pub struct UdpLane {
    peers: Vec<UdpLink>,
    last_rx: Vec<Option<flocktime::Instant>>,
    last_poll: Vec<Option<flocktime::Instant>>,
    next_rx: usize,
    link_lost_after: Duration,
    send_errors: u64,
}

impl UdpLane {
    /// A lane over `peers`.
    pub fn new(peers: Vec<UdpLink>, link_lost_after: Duration) -> Self {
        let n = peers.len();
        UdpLane {
            peers,
            last_rx: vec![None; n],
            last_poll: vec![None; n],
            next_rx: 0,
            link_lost_after,
            send_errors: 0,
        }
    }

    /// The peers.
    pub fn peers(&self) -> &[UdpLink] {
        &self.peers
    }

    /// Datagrams that could not be sent (they show up as a silent link).
    pub fn send_errors(&self) -> u64 {
        self.send_errors
    }

    fn send_to(&mut self, link: usize, frame: &[u8]) -> Result<(), LinkError> {
        let p = self.peers.get(link).ok_or(LinkError::NoSuchLink(link))?;
        if p.send(frame).is_err() {
            self.send_errors += 1;
        }
        Ok(())
    }
}

impl CrtpLink for UdpLane {
    fn links(&self) -> usize {
        self.peers.len()
    }

    fn send(&mut self, link: usize, _class: Class, frame: &Frame) -> Result<(), LinkError> {
        self.send_to(link, frame.bytes())
    }

    fn can_broadcast(&self) -> bool {
        false // no broadcast address: `broadcast` sends each frame to every peer
    }

    fn broadcast(&mut self, frames: &[Frame]) -> Result<(), LinkError> {
        for k in 0..self.peers.len() {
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
            for k in 0..self.peers.len() {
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
        for (k, p) in self.peers.iter().enumerate() {
            let due = self
                .last_poll
                .get(k)
                .copied()
                .flatten()
                .map_or(true, |t| now - t >= UDP_POLL_PERIOD);
            if due {
                if p.send(&[0xFF]).is_ok() {
                    out.worked = true;
                } else {
                    self.send_errors += 1;
                }
                if let Some(t) = self.last_poll.get_mut(k) {
                    *t = Some(now);
                }
            }
        }
        let n = self.peers.len();
        for step in 0..n {
            let k = (self.next_rx + step) % n;
            let Some(p) = self.peers.get(k) else { continue };
            match p.recv(Duration::ZERO) {
                Ok(Some(f)) => {
                    if let Some(t) = self.last_rx.get_mut(k) {
                        *t = Some(now);
                    }
                    self.next_rx = (k + 1) % n;
                    out.worked = true;
                    out.downlink = Some((k, f));
                    return out;
                }
                Ok(None) => {}
                Err(e) => out.error = Some(LaneError::Udp(e)),
            }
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
}
