//! The radio node's will (issue 16): what a node sends its Crazyflies when the central daemon
//! falls silent in flight. The central daemon keeps, per flying Crazyflie on a node's lane, the
//! frames of its onboard landing (an HL land to below its ground level, then the
//! notify-setpoint-stop that hands the commander to the HL planner: `core::station::onboard`
//! builds them as for its own link-failing handover) and sends the node the whole table
//! ([`CentralWill`]) when it changes and every [`WILL_RESEND`]. The node ([`Deputy`]) keeps the
//! latest table and, once nothing has come from the central daemon for its timeout
//! (`failsafe.onboard_landing_after_ms`, well under the firmware's 500 ms setpoint watchdog that
//! levels the Crazyflie out and its 2 s one that stops the motors and locks it:
//! bitcraze/crazyflie-firmware `src/modules/src/supervisor.c`, `COMMANDER_WDT_TIMEOUT_*`, in
//! `src/modules/src/commander.c` up to 2023.02; `cfsim/src/supervisor.rs` models both), sends
//! every Crazyflie its frames, once per silence. Without a table (not flying) it sends nothing: a
//! landed Crazyflie is never told to land. Pure: time is an argument.

use flocktime::{Duration, Instant};

use super::node_wire::{FramesWriter, Item, WireError};
use super::scheduler::Class;
use super::Frame;

/// Frames in one Crazyflie's will at most (its HL land, then the notify-setpoint-stop).
pub const WILL_FRAMES: usize = 2;

/// How often the central daemon sends an unchanged will table again (a lost message is
/// replaced this soon).
pub const WILL_RESEND: Duration = Duration::from_millis(250);

/// A node carries out only a table the central daemon refreshed this recently before it fell
/// silent: an empty table (the landing) is sent once, so if that message was lost the node
/// would otherwise keep the flight's wills and land Crazyflies already on the floor when the
/// daemon later stops. Three resend periods: one lost refresh does not disarm the will.
pub const WILL_STALE: Duration = Duration::from_millis(750);

/// How many times a node sends each Crazyflie its will when it fires (a `udp://` link has no
/// acks; on a dongle the frames are acked and retried anyway).
pub const WILL_REPEATS: usize = 2;

/// One Crazyflie's will: its frames in sending order.
pub type Will = [Frame; WILL_FRAMES];

/// Per link its will, if any.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WillTable {
    wills: Vec<Option<Will>>,
}

impl WillTable {
    /// A table for `links` links, none with a will.
    pub fn new(links: usize) -> Self {
        WillTable {
            wills: vec![None; links],
        }
    }

    /// Set link `link`'s will; true if that changed the table.
    pub fn set(&mut self, link: usize, will: Option<Will>) -> bool {
        match self.wills.get_mut(link) {
            Some(w) if *w != will => {
                *w = will;
                true
            }
            _ => false,
        }
    }

    /// No link has a will.
    pub fn is_empty(&self) -> bool {
        self.wills.iter().all(Option::is_none)
    }

    /// Links with a will.
    pub fn len(&self) -> usize {
        self.wills.iter().flatten().count()
    }

    /// `(link, will)` for every link with one.
    pub fn iter(&self) -> impl Iterator<Item = (usize, &Will)> {
        self.wills
            .iter()
            .enumerate()
            .filter_map(|(k, w)| w.as_ref().map(|w| (k, w)))
    }
}

/// The central daemon's side: the table for one node lane and when to send it.
#[derive(Debug, Clone)]
pub struct CentralWill {
    table: WillTable,
    changed: bool,
    last_sent: Option<Instant>,
}

impl CentralWill {
    /// For a lane of `links` links.
    pub fn new(links: usize) -> Self {
        CentralWill {
            table: WillTable::new(links),
            changed: false,
            last_sent: None,
        }
    }

    /// Set link `link`'s will (`None`: it has none, e.g. not flying).
    pub fn set(&mut self, link: usize, will: Option<Will>) {
        self.changed |= self.table.set(link, will);
    }

    /// Forget every will (after an emergency stop); the empty table goes out at the next send.
    pub fn clear(&mut self) {
        for k in 0..self.table.wills.len() {
            self.set(k, None);
        }
    }

    /// The table.
    pub fn table(&self) -> &WillTable {
        &self.table
    }

    /// Whether the table is to be sent at `now`: it changed, or it has wills and was last sent
    /// [`WILL_RESEND`] ago. An empty table is sent once, when it becomes empty.
    pub fn due(&self, now: Instant) -> bool {
        self.changed
            || (!self.table.is_empty() && self.last_sent.map_or(true, |t| now - t >= WILL_RESEND))
    }

    /// Encode the table as a will message into `buf` and note it as sent at `now`.
    pub fn encode(
        &mut self,
        buf: &mut [u8],
        seq: u32,
        sent_us: u64,
        lane: u32,
        now: Instant,
    ) -> Result<usize, WireError> {
        let mut w = FramesWriter::will(buf, seq, sent_us, lane);
        for (k, will) in self.table.iter() {
            let link = u8::try_from(k).map_err(|_| WireError::Overflow)?;
            for frame in will {
                w.item(&Item::Unicast {
                    link,
                    class: Class::Param,
                    frame: *frame,
                });
            }
        }
        let n = w.finish()?;
        self.changed = false;
        self.last_sent = Some(now);
        Ok(n)
    }
}

/// What a node does when the central daemon has fallen silent ([`Deputy::fire`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Firing {
    /// Send every will now.
    Carry,
    /// The table was last refreshed this long before the silence (more than [`WILL_STALE`]):
    /// the daemon had stopped sending it, so it is not carried out (and the node says so).
    Stale(Duration),
}

/// The node's side: the latest table and whether it has fired for the current silence.
#[derive(Debug, Clone)]
pub struct Deputy {
    table: WillTable,
    after: Duration,
    fired: bool,
    /// When the table was last received.
    received: Option<Instant>,
    /// Per link the frames of a will being decoded (scratch of [`Deputy::replace`]).
    scratch: Vec<(usize, Will)>,
    refused: u64,
}

impl Deputy {
    /// For a lane of `links` links, firing after `after` of silence from the central daemon.
    pub fn new(links: usize, after: Duration) -> Self {
        Deputy {
            table: WillTable::new(links),
            after,
            fired: false,
            received: None,
            scratch: vec![(0, [Frame::default(); WILL_FRAMES]); links],
            refused: 0,
        }
    }

    /// The table.
    pub fn table(&self) -> &WillTable {
        &self.table
    }

    /// Replace the table by a will message's items, in order (`WILL_FRAMES` per link, a link's
    /// frames in sending order); returns the items refused (a link out of range, a link with
    /// other than `WILL_FRAMES` frames, or more than that).
    pub fn replace(&mut self, now: Instant, items: impl IntoIterator<Item = (u8, Frame)>) -> u64 {
        self.begin();
        for (link, frame) in items {
            self.add(link, frame);
        }
        self.end(now)
    }

    /// Start decoding a will message ([`Deputy::add`] its items, then [`Deputy::end`]).
    pub fn begin(&mut self) {
        for (n, _) in self.scratch.iter_mut() {
            *n = 0;
        }
        self.refused = 0;
    }

    /// One item of the message being decoded.
    pub fn add(&mut self, link: u8, frame: Frame) {
        match self.scratch.get_mut(usize::from(link)) {
            Some((n, will)) if *n < WILL_FRAMES => {
                if let Some(slot) = will.get_mut(*n) {
                    *slot = frame;
                }
                *n += 1;
            }
            // Out of range, or a frame too many (counted once per extra frame).
            _ => self.refused += 1,
        }
    }

    /// The decoded message, received at `now`, becomes the table; returns the items refused.
    pub fn end(&mut self, now: Instant) -> u64 {
        self.received = Some(now);
        for (k, (n, will)) in self.scratch.iter().enumerate() {
            let complete = *n == WILL_FRAMES;
            if *n > 0 && !complete {
                self.refused += *n as u64;
            }
            self.table.set(k, complete.then_some(*will));
        }
        self.refused
    }

    /// Forget every will (after an emergency stop: a stopped Crazyflie is never told to land).
    pub fn clear(&mut self) {
        self.table.wills.fill(None);
    }

    /// The central daemon was heard (at `now`): a later silence may fire again.
    pub fn heard(&mut self) -> bool {
        std::mem::take(&mut self.fired)
    }

    /// Whether the will fires at `now`, the central daemon last heard at `last_heard` (`None`:
    /// never): once per silence of at least the timeout, only with a non-empty table; carried
    /// out only if that table was refreshed within [`WILL_STALE`] of the daemon's last message.
    pub fn fire(&mut self, now: Instant, last_heard: Option<Instant>) -> Option<Firing> {
        let heard = last_heard?;
        if self.fired || now - heard < self.after || self.table.is_empty() {
            return None;
        }
        self.fired = true;
        let age = self
            .received
            .map_or(Duration::MAX, |r| heard.saturating_duration_since(r));
        Some(if age > WILL_STALE {
            Firing::Stale(age)
        } else {
            Firing::Carry
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(b: u8) -> Frame {
        Frame::new(&[0x8C, b]).unwrap_or_default()
    }

    #[test]
    fn the_central_side_sends_on_change_and_then_every_resend_period() {
        let t0 = Instant::ZERO;
        let mut c = CentralWill::new(3);
        assert!(!c.due(t0), "an empty table that never changed is not sent");
        c.set(1, Some([f(1), f(2)]));
        assert!(c.due(t0));
        let mut buf = [0u8; 256];
        c.encode(&mut buf, 7, 0, 42, t0).unwrap_or_default();
        assert!(!c.due(t0 + Duration::from_millis(249)));
        assert!(c.due(t0 + WILL_RESEND));
        c.set(1, Some([f(1), f(2)]));
        assert!(
            !c.due(t0 + Duration::from_millis(10)),
            "the same will is no change"
        );
        c.set(1, None);
        assert!(c.due(t0 + Duration::from_millis(10)), "cleared: sent once");
        c.encode(&mut buf, 8, 0, 42, t0 + Duration::from_millis(10))
            .unwrap_or_default();
        assert!(!c.due(t0 + Duration::from_secs(5)));
    }

    #[test]
    fn the_deputy_fires_once_per_silence_and_only_with_wills() {
        let t0 = Instant::ZERO;
        let after = Duration::from_millis(100);
        let mut d = Deputy::new(4, after);
        assert!(
            d.fire(t0 + Duration::from_secs(1), Some(t0)).is_none(),
            "no wills"
        );
        assert_eq!(
            d.replace(t0, [(2, f(1)), (0, f(3)), (2, f(2)), (0, f(4))]),
            0
        );
        assert_eq!(d.table().len(), 2);
        assert!(
            d.fire(t0 + Duration::from_secs(1), None).is_none(),
            "never heard"
        );
        assert!(d.fire(t0 + Duration::from_millis(99), Some(t0)).is_none());
        assert_eq!(d.fire(t0 + after, Some(t0)), Some(Firing::Carry));
        assert!(
            d.fire(t0 + Duration::from_secs(1), Some(t0)).is_none(),
            "once per silence"
        );
        assert!(d.heard());
        // A later silence fires again; heard 1 s after the table came (its refreshes had
        // stopped), it is stale and not carried out.
        assert_eq!(
            d.fire(
                t0 + Duration::from_secs(2),
                Some(t0 + Duration::from_secs(1))
            ),
            Some(Firing::Stale(Duration::from_secs(1)))
        );
        assert!(d.heard());
        assert_eq!(
            d.fire(t0 + Duration::from_secs(2), Some(t0 + WILL_STALE)),
            Some(Firing::Carry),
            "refreshed within the stale limit"
        );
        let w: Vec<_> = d.table().iter().map(|(k, w)| (k, *w)).collect();
        assert_eq!(w, vec![(0, [f(3), f(4)]), (2, [f(1), f(2)])]);
        // Out of range, too many, too few: refused; an empty message clears the table.
        assert_eq!(
            d.replace(t0, [(9, f(1)), (1, f(1)), (1, f(2)), (1, f(3)), (3, f(1))]),
            3
        );
        assert_eq!(d.table().iter().map(|(k, _)| k).collect::<Vec<_>>(), [1]);
        assert_eq!(d.replace(t0, []), 0);
        assert!(d.table().is_empty());
    }
}
