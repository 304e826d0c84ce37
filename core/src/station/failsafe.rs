//! Failsafe notes: every time a safety rule of the control core fires — a link lost, a UAV's
//! poses gone stale, a battery low, the control loop overrunning, a Crazyflie's supervisor
//! reporting it locked, crashed or tumbled in flight — one [`Failsafe`] with the cause, the UAV,
//! the measured value and what the mission did about it. [`FailsafeWatch`] finds them by edge
//! (once per onset) from each tick's inputs and record; the shell logs them at WARN, the
//! recorder writes them to `events.jsonl` and the status view keeps them until the operator
//! acknowledges them. No allocation per tick (messages are formatted only when one fires).

use crtp::supervisor::SupervisorState;
use flocktime::Instant;

use super::{LinkLostAction, LinkStatus};
use crate::control::tick::{UavRecord, UavStatus};
use crate::mission::MissionState;
use crate::pipeline::TickInputsRecord;

/// Most failsafe notes kept for the status view until acknowledged (the oldest go first).
pub const MAX_ACTIVE: usize = 16;

/// What fired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cause {
    /// A UAV's link stopped answering (value: ms since its last ack).
    LinkLost,
    /// A UAV has had no valid pose for longer than the hold timeout (value: ms since the last).
    MocapStale,
    /// A UAV's battery is below its threshold (value: volts).
    BatteryLow,
    /// The control loop missed its deadlines in a row (value: how many).
    LoopOverrun,
    /// A UAV's supervisor reports it locked in flight (value: the state bits).
    Locked,
    /// A UAV's supervisor reports it crashed in flight (value: the state bits).
    Crashed,
    /// A UAV's supervisor reports it tumbled in flight (value: the state bits).
    Tumbled,
    /// A UAV was handed to its onboard high-level commander for a landing because its link is
    /// failing (value: ms since its last ack; `from_z_m`: the height it lands from).
    LinkFailing,
    /// A UAV was handed to its onboard high-level commander for a landing because its poses
    /// are lost (value: the height it lands from, m).
    PosesLost,
    /// A UAV's radio (dongle) is gone in flight: nothing can reach it, so it cannot be landed;
    /// its firmware levels out after 0.5 s without setpoints and stops its motors at 2 s
    /// (value: its height, m).
    Unreachable,
    /// A UAV's dongle failed and its link moved to the spare dongle (value: its height, m).
    SpareDongle,
    /// Mocap datagrams from a second sender while the established stream runs were ignored
    /// (value: how many so far).
    MocapSecondSender,
    /// Mocap datagrams whose frame numbers do not fit the established stream were ignored
    /// (value: how many so far).
    MocapFrameNumbers,
    /// Two different poses of one body under one frame number: the body was withheld from the
    /// controller for that frame (value: how many so far).
    MocapBodyConflict,
    /// A UAV's measured pose jumped faster than `mocap.max_speed_mps` allows (or left the flight
    /// volume): the sample was rejected (value: rejected samples of it so far).
    MocapBodyJump,
}

impl Cause {
    /// Short name for records and logs.
    pub fn name(self) -> &'static str {
        match self {
            Cause::LinkLost => "link_lost",
            Cause::MocapStale => "mocap_stale",
            Cause::BatteryLow => "battery_low",
            Cause::LoopOverrun => "loop_overrun",
            Cause::Locked => "supervisor_locked",
            Cause::Crashed => "supervisor_crashed",
            Cause::Tumbled => "supervisor_tumbled",
            Cause::LinkFailing => "link_failing",
            Cause::PosesLost => "poses_lost",
            Cause::Unreachable => "unreachable",
            Cause::SpareDongle => "spare_dongle",
            Cause::MocapSecondSender => "mocap_second_sender",
            Cause::MocapFrameNumbers => "mocap_frame_numbers",
            Cause::MocapBodyConflict => "mocap_body_conflict",
            Cause::MocapBodyJump => "mocap_body_jump",
        }
    }
}

/// What the mission did about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Response {
    /// The swarm started landing.
    SwarmLands,
    /// The swarm was already landing (or descending).
    AlreadyLanding,
    /// Only that UAV is given up (`link_lost_action: uav`); the others keep flying.
    OthersKeepFlying,
    /// Preflight refused the take-off.
    TakeOffRefused,
    /// Nothing changed (e.g. the mission was not airborne).
    None,
    /// The UAV lands on its own (onboard high-level commander, its own estimate).
    LandsOnItsOwn,
    /// The flight goes on (the fault was handled without landing).
    FlightGoesOn,
}

impl Response {
    /// Short name for records and logs.
    pub fn name(self) -> &'static str {
        match self {
            Response::SwarmLands => "swarm_lands",
            Response::AlreadyLanding => "already_landing",
            Response::OthersKeepFlying => "others_keep_flying",
            Response::TakeOffRefused => "take_off_refused",
            Response::None => "none",
            Response::LandsOnItsOwn => "lands_on_its_own",
            Response::FlightGoesOn => "flight_goes_on",
        }
    }
}

/// One failsafe firing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Failsafe {
    /// Tick time.
    pub at: Instant,
    /// What fired.
    pub cause: Cause,
    /// The UAV (config order), if it concerns one.
    pub uav: Option<usize>,
    /// The measured value (unit by cause, see [`Cause`] and [`Failsafe::unit`]).
    pub value: f64,
    /// Link quality in [0, 1] at the time (link loss only).
    pub quality: Option<f32>,
    /// What the mission did.
    pub response: Response,
    /// For a handover: what the rest of the swarm does.
    pub others: Option<Response>,
}

impl Failsafe {
    /// The unit of [`Failsafe::value`].
    pub fn unit(&self) -> &'static str {
        match self.cause {
            Cause::LinkLost | Cause::MocapStale | Cause::LinkFailing => "ms",
            Cause::PosesLost | Cause::Unreachable | Cause::SpareDongle => "m",
            Cause::BatteryLow => "V",
            Cause::LoopOverrun => "deadlines",
            Cause::Locked | Cause::Crashed | Cause::Tumbled => "state_bits",
            Cause::MocapSecondSender | Cause::MocapFrameNumbers => "datagrams",
            Cause::MocapBodyConflict | Cause::MocapBodyJump => "samples",
        }
    }

    /// One line for people, e.g. `link_lost cf3: no ack for 180 ms, quality 0.12 → swarm lands`.
    pub fn message(&self, names: &[String]) -> String {
        let who = self.uav.map(|i| {
            names
                .get(i)
                .map_or_else(|| format!("uav {i}"), String::clone)
        });
        let what = match self.cause {
            Cause::LinkLost => format!(
                "no ack for {:.0} ms, quality {:.2}",
                self.value,
                self.quality.unwrap_or(0.0)
            ),
            Cause::MocapStale => format!("no valid pose for {:.0} ms", self.value),
            Cause::BatteryLow => format!("battery {:.2} V, below its threshold", self.value),
            Cause::LoopOverrun => {
                format!("{:.0} control deadlines missed in a row", self.value)
            }
            Cause::LinkFailing => format!(
                "link failing, no ack for {:.0} ms, quality {:.2}: handed to its onboard \
                 high-level commander",
                self.value,
                self.quality.unwrap_or(0.0)
            ),
            Cause::PosesLost => format!(
                "poses lost: handed to its onboard high-level commander at {:.2} m",
                self.value
            ),
            Cause::SpareDongle => format!(
                "its dongle failed at {:.2} m: its link moved to the spare dongle",
                self.value
            ),
            Cause::Unreachable => format!(
                "its radio is gone at {:.2} m: nothing can reach it to land it (its firmware \
                 levels out at 0.5 s and stops the motors at 2 s: it falls)",
                self.value
            ),
            Cause::MocapSecondSender => format!(
                "{:.0} mocap datagrams from a second sender ignored (the established stream is \
                 kept; see the log for the addresses)",
                self.value
            ),
            Cause::MocapFrameNumbers => format!(
                "{:.0} mocap datagrams with frame numbers that do not fit the stream ignored",
                self.value
            ),
            Cause::MocapBodyConflict => format!(
                "{:.0} body samples conflicting with another sample of the same frame withheld \
                 from the controller",
                self.value
            ),
            Cause::MocapBodyJump => format!(
                "{:.0} of its mocap samples rejected: they jump faster than mocap.max_speed_mps \
                 allows or leave the flight volume (its last good pose is held)",
                self.value
            ),
            Cause::Locked | Cause::Crashed | Cause::Tumbled => format!(
                "supervisor reports {} in flight (state 0x{:04x})",
                match self.cause {
                    Cause::Locked => "locked",
                    Cause::Crashed => "crashed",
                    _ => "tumbled",
                },
                self.value as u32
            ),
        };
        let says = |r: Response| match r {
            Response::SwarmLands => "the swarm lands",
            Response::AlreadyLanding => "already landing",
            Response::OthersKeepFlying => "out of the formation, the others keep flying",
            Response::TakeOffRefused => "take-off refused",
            Response::None => "no action",
            Response::LandsOnItsOwn => "it lands on its own estimate",
            Response::FlightGoesOn => "the flight goes on",
        };
        let then = match self.others {
            Some(o) => format!("{}; {}", says(self.response), says(o)),
            None => says(self.response).to_owned(),
        };
        match who {
            Some(w) => format!("{} {w}: {what} -> {then}", self.cause.name()),
            None => format!("{}: {what} -> {then}", self.cause.name()),
        }
    }
}

/// The supervisor condition that takes a Crazyflie out of the formation in flight, if any.
pub fn supervisor_fault(bits: Option<u16>) -> Option<Cause> {
    let s = SupervisorState::new(bits?);
    if s.is_crashed() {
        Some(Cause::Crashed)
    } else if s.is_locked() {
        Some(Cause::Locked)
    } else if s.is_tumbled() {
        Some(Cause::Tumbled)
    } else {
        None
    }
}

/// Quiet time after which a new conflict of the same kind is noted again.
pub const CONFLICT_RENOTE: flocktime::Duration = flocktime::Duration::from_secs(2);

/// Turns the mocap stream's cumulative conflict counters ([`vicon::integrity::Integrity`],
/// carried by every frame) into failsafe notes: one at the onset of each kind, again after
/// [`CONFLICT_RENOTE`] without one. Noted at the next control tick (≤ one period after the
/// frame that carried the count).
#[derive(Debug, Clone, Copy, Default)]
pub struct ConflictWatch {
    seen: [u64; 3],
    last_at: [Option<Instant>; 3],
    pending: [Option<u64>; 3],
}

impl ConflictWatch {
    /// Look at the counters a frame received at `at` carries.
    pub fn see(&mut self, at: Instant, i: &vicon::integrity::Integrity) {
        let now = [i.second_sender, i.frame_jumps, i.body_conflicts];
        for k in 0..3 {
            let (Some(seen), Some(n), Some(last), Some(p)) = (
                self.seen.get_mut(k),
                now.get(k),
                self.last_at.get_mut(k),
                self.pending.get_mut(k),
            ) else {
                continue;
            };
            if *n > *seen {
                let quiet =
                    last.map_or(true, |t| at.saturating_duration_since(t) >= CONFLICT_RENOTE);
                if quiet || p.is_some() {
                    *p = Some(*n);
                }
                *last = Some(at);
            }
            *seen = *n;
        }
    }

    /// Fire the pending notes into `watch` at tick time `now`.
    pub fn note_into(&mut self, now: Instant, watch: &mut FailsafeWatch) {
        let causes = [
            Cause::MocapSecondSender,
            Cause::MocapFrameNumbers,
            Cause::MocapBodyConflict,
        ];
        for (p, c) in self.pending.iter_mut().zip(causes) {
            if let Some(n) = p.take() {
                watch.fire(now, c, None, n as f64, None, Response::FlightGoesOn);
            }
        }
    }
}

/// Notes, per UAV, mocap samples rejected by the outlier gate (speed or volume): at the onset
/// and again after [`CONFLICT_RENOTE`] without one. No allocation after construction.
#[derive(Debug, Clone, Default)]
pub struct JumpWatch {
    seen: Vec<u64>,
    last_at: Vec<Option<Instant>>,
    pending: Vec<Option<u64>>,
}

impl JumpWatch {
    /// For `n` UAVs (tracks `0..n` of the quality stage).
    pub fn new(n: usize) -> Self {
        JumpWatch {
            seen: vec![0; n],
            last_at: vec![None; n],
            pending: vec![None; n],
        }
    }

    /// Look at the quality stage's estimates after a frame received at `at`.
    pub fn see(&mut self, at: Instant, est: &[vicon::quality::BodyEstimate]) {
        for (((e, seen), last), p) in est
            .iter()
            .zip(self.seen.iter_mut())
            .zip(self.last_at.iter_mut())
            .zip(self.pending.iter_mut())
        {
            let n = e.counters.outlier_speed + e.counters.outlier_volume;
            if n > *seen {
                let quiet =
                    last.map_or(true, |t| at.saturating_duration_since(t) >= CONFLICT_RENOTE);
                if quiet || p.is_some() {
                    *p = Some(n);
                }
                *last = Some(at);
            }
            *seen = n;
        }
    }

    /// Fire the pending notes into `watch` at tick time `now`.
    pub fn note_into(&mut self, now: Instant, watch: &mut FailsafeWatch) {
        for (uav, p) in self.pending.iter_mut().enumerate() {
            if let Some(n) = p.take() {
                watch.fire(
                    now,
                    Cause::MocapBodyJump,
                    Some(uav),
                    n as f64,
                    None,
                    Response::FlightGoesOn,
                );
            }
        }
    }
}

/// Finds failsafe onsets tick by tick.
#[derive(Debug, Clone)]
pub struct FailsafeWatch {
    link_ok: Vec<bool>,
    stale: Vec<bool>,
    battery_low: Vec<bool>,
    sup: Vec<Option<Cause>>,
    gone: Vec<bool>,
    spare: Vec<bool>,
    fresh_at: Vec<Option<Instant>>,
    fired: Vec<Failsafe>,
    active: Vec<Failsafe>,
    unacked_dropped: u64,
    /// What the swarm did in the last observed tick, and the policy.
    swarm_response: Response,
    policy: LinkLostAction,
}

/// What [`FailsafeWatch::observe`] looks at.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Tick time.
    pub now: Instant,
    /// Mission state before this tick's events.
    pub before: MissionState,
    /// Mission state after them.
    pub after: MissionState,
    /// Per UAV link status.
    pub links: &'a [LinkStatus],
    /// Per UAV record of this tick (data health).
    pub uavs: &'a [UavRecord],
    /// The pipeline's inputs (battery-low flags).
    pub inputs: &'a TickInputsRecord,
    /// `Some(n)` when the loop-overrun rule fired this tick after `n` missed deadlines.
    pub overrun: Option<u32>,
    /// The link-lost policy.
    pub policy: LinkLostAction,
}

impl FailsafeWatch {
    /// For `n` UAVs.
    pub fn new(n: usize) -> Self {
        FailsafeWatch {
            link_ok: vec![false; n],
            stale: vec![true; n],
            battery_low: vec![false; n],
            sup: vec![None; n],
            gone: vec![false; n],
            spare: vec![false; n],
            fresh_at: vec![None; n],
            fired: Vec::with_capacity(7 * n + 1),
            active: Vec::with_capacity(MAX_ACTIVE),
            unacked_dropped: 0,
            swarm_response: Response::None,
            policy: LinkLostAction::Swarm,
        }
    }

    /// Look at one tick; afterwards [`FailsafeWatch::fired`] holds what fired in it.
    pub fn observe(&mut self, o: &Observation<'_>) {
        self.fired.clear();
        let watching = o.before.is_flying() || o.before == MissionState::Preflight;
        let swarm_response = if o.before == MissionState::Preflight {
            Response::TakeOffRefused
        } else if o.before.is_airborne_controlled() && !o.after.is_airborne_controlled() {
            Response::SwarmLands
        } else if o.before.is_flying() && !o.before.is_airborne_controlled() {
            Response::AlreadyLanding
        } else {
            Response::None
        };
        self.swarm_response = swarm_response;
        self.policy = o.policy;
        if let Some(n) = o.overrun {
            self.fire(
                o.now,
                Cause::LoopOverrun,
                None,
                f64::from(n),
                None,
                swarm_response,
            );
        }
        for i in 0..self.link_ok.len() {
            let l = o.links.get(i).copied().unwrap_or_default();
            let uav_response = |cause_is_link: bool| {
                if o.policy == LinkLostAction::Uav
                    && cause_is_link
                    && o.after.is_airborne_controlled()
                {
                    Response::OthersKeepFlying
                } else {
                    swarm_response
                }
            };
            // Link: a lost link after it was up once.
            let was_ok = self.link_ok.get(i).copied().unwrap_or(false);
            if was_ok && !l.link_ok && watching {
                let r = uav_response(true);
                self.fire(
                    o.now,
                    Cause::LinkLost,
                    Some(i),
                    f64::from(l.silent_ms),
                    Some(l.quality),
                    r,
                );
            }
            if let Some(s) = self.link_ok.get_mut(i) {
                *s = l.link_ok;
            }
            // Mocap: Lost after it was fresh once.
            let status = o.uavs.get(i).map_or(UavStatus::Lost, |u| u.status);
            if status == UavStatus::Fresh {
                if let Some(t) = self.fresh_at.get_mut(i) {
                    *t = Some(o.now);
                }
            }
            let stale = status == UavStatus::Lost;
            let was_stale = self.stale.get(i).copied().unwrap_or(true);
            if stale && !was_stale && watching {
                let since_ms = self
                    .fresh_at
                    .get(i)
                    .copied()
                    .flatten()
                    .map_or(0.0, |t| (o.now - t).as_secs_f64() * 1e3);
                self.fire(
                    o.now,
                    Cause::MocapStale,
                    Some(i),
                    since_ms,
                    None,
                    swarm_response,
                );
            }
            if let Some(s) = self.stale.get_mut(i) {
                *s = stale;
            }
            // Battery.
            let low = o.inputs.links.get(i).is_some_and(|h| h.battery_low);
            let was_low = self.battery_low.get(i).copied().unwrap_or(false);
            if low && !was_low && watching {
                let v = l.battery_v.unwrap_or(f64::NAN);
                self.fire(o.now, Cause::BatteryLow, Some(i), v, None, swarm_response);
            }
            if let Some(s) = self.battery_low.get_mut(i) {
                *s = low;
            }
            // Moved to the spare dongle.
            let spare = l.on_spare;
            let was_spare = self.spare.get(i).copied().unwrap_or(false);
            if spare && !was_spare {
                let z = o.uavs.get(i).map_or(f64::NAN, |u| u.pos_m.z);
                self.fire(
                    o.now,
                    Cause::SpareDongle,
                    Some(i),
                    z,
                    None,
                    Response::FlightGoesOn,
                );
            }
            if let Some(s) = self.spare.get_mut(i) {
                *s = spare;
            }
            // Radio gone in flight: nothing can reach it.
            let gone = l.radio_gone && l.connected;
            let was_gone = self.gone.get(i).copied().unwrap_or(false);
            if gone && !was_gone && o.before.is_flying() {
                let z = o.uavs.get(i).map_or(f64::NAN, |u| u.pos_m.z);
                self.fire(o.now, Cause::Unreachable, Some(i), z, None, swarm_response);
            }
            if let Some(s) = self.gone.get_mut(i) {
                *s = gone;
            }
            // Supervisor, in flight only (on the ground, preflight refuses a locked one).
            let sup = if o.before.is_flying() {
                supervisor_fault(l.supervisor)
            } else {
                None
            };
            let was = self.sup.get(i).copied().flatten();
            if let (Some(c), true) = (sup, sup != was) {
                let bits = f64::from(l.supervisor.unwrap_or(0));
                let r = uav_response(true);
                self.fire(o.now, c, Some(i), bits, None, r);
            }
            if let Some(s) = self.sup.get_mut(i) {
                *s = sup;
            }
        }
    }

    /// A UAV was handed to its onboard HL commander this tick (called after [`Self::observe`]).
    pub fn handed_over(&mut self, at: Instant, h: &super::onboard::Handover) {
        let (cause, value, quality) = match h.why {
            super::onboard::Why::LinkFailing { silent_ms, quality } => {
                (Cause::LinkFailing, f64::from(silent_ms), Some(quality))
            }
            super::onboard::Why::MocapLost => (Cause::PosesLost, h.from_z_m, None),
            // Not a failsafe: the station never hands these to the watch.
            super::onboard::Why::Operator => return,
        };
        self.fire(
            at,
            cause,
            Some(h.uav),
            value,
            quality,
            Response::LandsOnItsOwn,
        );
        let others = match self.policy {
            LinkLostAction::Uav => Response::OthersKeepFlying,
            LinkLostAction::Swarm => self.swarm_response,
        };
        if let Some(f) = self.active.last_mut() {
            f.others = Some(others);
        }
        if let Some(f) = self.fired.last_mut() {
            f.others = Some(others);
        }
    }

    fn fire(
        &mut self,
        at: Instant,
        cause: Cause,
        uav: Option<usize>,
        value: f64,
        quality: Option<f32>,
        response: Response,
    ) {
        let f = Failsafe {
            at,
            cause,
            uav,
            value,
            quality,
            response,
            others: None,
        };
        if self.fired.len() < self.fired.capacity() {
            self.fired.push(f);
        }
        if self.active.len() >= MAX_ACTIVE {
            self.active.remove(0);
            self.unacked_dropped += 1;
        }
        self.active.push(f);
    }

    /// What fired in the last observed tick.
    pub fn fired(&self) -> &[Failsafe] {
        &self.fired
    }

    /// Every failsafe since the operator last acknowledged (at most [`MAX_ACTIVE`], newest last).
    pub fn active(&self) -> &[Failsafe] {
        &self.active
    }

    /// Unacknowledged failsafes pushed out of [`FailsafeWatch::active`] by newer ones.
    pub fn unacked_dropped(&self) -> u64 {
        self.unacked_dropped
    }

    /// The operator acknowledged: clear the active list.
    pub fn acknowledge(&mut self) {
        self.active.clear();
        self.unacked_dropped = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_names_the_cause_the_uav_and_the_value() {
        let f = Failsafe {
            at: Instant::ZERO,
            cause: Cause::LinkLost,
            uav: Some(2),
            value: 180.0,
            quality: Some(0.12),
            response: Response::SwarmLands,
            others: None,
        };
        let names = ["cf1".to_string(), "cf2".into(), "cf3".into()];
        assert_eq!(
            f.message(&names),
            "link_lost cf3: no ack for 180 ms, quality 0.12 -> the swarm lands"
        );
    }

    #[test]
    fn supervisor_faults_by_priority() {
        assert_eq!(supervisor_fault(None), None);
        assert_eq!(supervisor_fault(Some(SupervisorState::CAN_FLY)), None);
        assert_eq!(
            supervisor_fault(Some(SupervisorState::IS_LOCKED)),
            Some(Cause::Locked)
        );
        assert_eq!(
            supervisor_fault(Some(
                SupervisorState::IS_LOCKED | SupervisorState::IS_CRASHED
            )),
            Some(Cause::Crashed)
        );
    }

    #[test]
    fn a_mocap_conflict_is_noted_at_its_onset_and_again_after_a_quiet_spell() {
        let mut w = FailsafeWatch::new(3);
        let mut c = ConflictWatch::default();
        let ms = |t: u64| Instant::from_micros(t * 1000);
        let mut i = vicon::integrity::Integrity::default();
        let mut notes = Vec::new();
        // A second sender from 1 s to 3 s (one datagram per 5 ms), again at 6 s; frame-number
        // conflicts at 2 s.
        for t in (0..8000).step_by(5) {
            if (1000..3000).contains(&t) || (6000..6100).contains(&t) {
                i.second_sender += 1;
            }
            if t == 2000 {
                i.frame_jumps += 10;
            }
            c.see(ms(t), &i);
            c.note_into(ms(t), &mut w);
            for f in w.active() {
                if !notes.contains(&(f.at, f.cause, f.value)) {
                    notes.push((f.at, f.cause, f.value));
                }
            }
        }
        let got: Vec<_> = notes
            .iter()
            .map(|(at, c, v)| (at.as_micros() / 1000, c.name(), *v))
            .collect();
        assert_eq!(
            got,
            [
                (1000, "mocap_second_sender", 1.0),
                (2000, "mocap_frame_numbers", 10.0),
                (6000, "mocap_second_sender", 401.0),
            ]
        );
        assert!(w
            .active()
            .iter()
            .all(|f| f.response == Response::FlightGoesOn));
    }

    #[test]
    fn a_uav_whose_samples_jump_is_noted_by_name() {
        let mut w = FailsafeWatch::new(2);
        let mut j = JumpWatch::new(2);
        let mut est = [vicon::quality::BodyEstimate::default(); 3];
        let ms = |t: u64| Instant::from_micros(t * 1000);
        for t in (0..3000).step_by(5) {
            if t == 500 || t == 600 {
                est[1].counters.outlier_speed += 1;
            }
            // A third body (not a UAV) is ignored.
            est[2].counters.outlier_volume += 1;
            j.see(ms(t), &est);
            j.note_into(ms(t), &mut w);
        }
        let names = ["cf1".to_string(), "cf2".into()];
        let got: Vec<String> = w.active().iter().map(|f| f.message(&names)).collect();
        assert_eq!(got.len(), 1, "{got:?}");
        assert!(got[0].starts_with("mocap_body_jump cf2: 1 of its mocap samples rejected"));
    }
}
