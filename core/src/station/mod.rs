//! The control core: one control tick of the ground station, Steps 1–5 of the paper, as a pure
//! stage that the simulator, the live control thread and replay all drive. [`ControlCore`]
//! ingests mocap frames ([`ControlCore::on_mocap_frame`], stamped with their receive time), and
//! [`ControlCore::tick`] takes `now` and the tick's other inputs ([`TickIn`]: each UAV's link
//! status from the radio lanes, operator commands, the kill epoch, a loop overrun) and runs
//! Step 1 (the link-health gate, with `link_lost_action`), Steps 2–4 and 6–7 (the
//! [`GroundStation`] pipeline: measurements, trust, mission, consensus) and Step 5 (the
//! [`uplink`]: the radio batch of every lane). It returns [`TickOut`]: the batches, the tick
//! record, what the shell must do (kill, exit) and the refusal reasons of a refused take-off.
//! Every input is also kept as a [`StationInputs`] record, so a recorded run can be fed through
//! the same core again and compared byte for byte. No clock reads, no I/O, no allocation per
//! tick.

pub mod failsafe;
pub mod inputs;
pub mod onboard;
pub mod uplink;

pub use failsafe::{Cause, Failsafe, FailsafeWatch, Response};

pub use inputs::{FrameHeader, StationInputs};
pub use uplink::{
    OneOff, PoseStream, RadioBatch, Route, SetpointMode, Uplink, UplinkConfig, UplinkError,
};

use flocktime::Instant;

use crate::control::tick::TickRecord;
use crate::mission::{Action, Event, MissionState, OperatorCommand};
use crate::pipeline::{preflight_reasons, GroundStation, TickInputsRecord, UavHealth};

/// Most operator commands one tick takes (more wait for the next tick).
pub const MAX_COMMANDS_PER_TICK: usize = 16;

/// After a stall (the loop-overrun rule fired), a Crazyflie gets no setpoint until its
/// supervisor state has been read again — a telemetry packet the Crazyflie stamped after the
/// stall, not one it queued during it — at most this long.
pub const RECHECK_MAX: flocktime::Duration = flocktime::Duration::from_millis(300);

/// Most Crazyflies handed to their onboard commander in one tick (the rest follow next tick).
pub const MAX_HANDOVERS_PER_TICK: usize = 16;

/// During the first part of a take-off, arm requests go out this long…
pub const ARMING_WINDOW: flocktime::Duration = flocktime::Duration::from_millis(500);
/// …this often (to every Crazyflie whose build requires arming; see `uplink::OneOff::arm`).
pub const ARMING_REPEAT: flocktime::Duration = flocktime::Duration::from_millis(100);

/// How long after a flight ends (motors off) notify-setpoint-stop is sent, and an exit the
/// mission asks for is held back: long enough for a lossy link to deliver it many times.
pub const HANDOVER: flocktime::Duration = flocktime::Duration::from_millis(500);

/// One UAV's radio link as the radio lanes report it (latest value).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkStatus {
    /// The link has completed its handshake at least once.
    pub connected: bool,
    /// Connected and not lost (acks within the link-lost timeout).
    pub link_ok: bool,
    /// Link quality in [0, 1].
    pub quality: f32,
    /// Mean RSSI of recent acks, dBm.
    pub rssi_dbm: Option<f32>,
    /// Battery voltage from the telemetry log block, V.
    pub battery_v: Option<f64>,
    /// Supervisor state bits from the telemetry log block.
    pub supervisor: Option<u16>,
    /// E-stop-priority packets delivered to this UAV (its e-stop forms and the motors-off
    /// setpoint that follows them).
    pub estops_acked: u32,
    /// Its CRTP protocol version, once it answered the version request at connect.
    pub proto: Option<u8>,
    /// Time since it last answered, ms (saturating).
    pub silent_ms: u32,
    /// Its radio (dongle) is gone: nothing can reach this Crazyflie.
    pub radio_gone: bool,
    /// Its dongle failed and its link runs over the spare dongle now.
    pub on_spare: bool,
    /// Telemetry packets received so far (wrapping).
    pub telemetry: u32,
    /// The Crazyflie's own timestamp of the last telemetry packet, ms (its clock, 24 bits).
    pub telemetry_ts_ms: u32,
}

/// Who lands when one UAV's link is lost in flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LinkLostAction {
    /// The whole swarm lands.
    #[default]
    Swarm,
    /// Only that UAV is left to its firmware's watchdog; the others keep flying.
    Uav,
}

/// Fixed settings of the control core.
#[derive(Debug, Clone, PartialEq)]
pub struct StationConfig {
    /// Robot names (config order), for messages.
    pub names: Vec<String>,
    /// Step 5.
    pub uplink: UplinkConfig,
    /// Who lands when a link is lost.
    pub link_lost_action: LinkLostAction,
    /// When set, every take-off is refused with this reason (e.g. the radio budget does not fit
    /// the dongles actually found).
    pub takeoff_refusal: Option<String>,
    /// Land after this many missed control deadlines with no on-time tick between them
    /// (`failsafe.loop_overrun_count`).
    pub overrun_limit: u32,
    /// Hand a Crazyflie whose link fails or whose poses are lost in flight to its onboard HL
    /// commander for a landing (`failsafe.onboard_landing`)…
    pub onboard_landing: bool,
    /// …after this long without an ack, ms (`failsafe.onboard_landing_after_ms`).
    pub onboard_silence_ms: u32,
}

/// One tick's inputs besides the mocap frames ingested since the last tick.
#[derive(Debug, Clone, Copy)]
pub struct TickIn<'a> {
    /// Per UAV link status (missing entries count as not connected).
    pub links: &'a [LinkStatus],
    /// Operator commands since the last tick, in order (at most [`MAX_COMMANDS_PER_TICK`] are
    /// taken; `Kill` arrives through `kill_epoch`, a `Kill` here is ignored).
    pub commands: &'a [OperatorCommand],
    /// The kill epoch (bumped by every kill; 0 = never killed).
    pub kill_epoch: u64,
    /// Control deadlines missed since the previous tick: 1 if this tick started a whole period
    /// late, plus the deadlines the loop skipped to catch up before it (0 on time).
    pub missed_deadlines: u32,
}

/// What one tick produced.
#[derive(Debug)]
pub struct TickOut<'a> {
    /// One radio batch per lane.
    pub batches: &'a [RadioBatch],
    /// The tick record.
    pub record: &'a TickRecord,
    /// The mission decided an emergency stop the kill epoch does not carry yet: the shell must
    /// bump it (the radio lanes send the stop).
    pub kill: bool,
    /// The mission asks the daemon to exit (quit after landing).
    pub exit: bool,
    /// Mission state after the tick.
    pub state: MissionState,
    /// The failsafes that fired in this tick (cause, UAV, value, response).
    pub failsafes: &'a [Failsafe],
}

/// The control core.
pub struct ControlCore {
    ground: GroundStation,
    uplink: Uplink,
    cfg: StationConfig,
    health: Vec<UavHealth>,
    links: Vec<LinkStatus>,
    ticks: u64,
    kill_seen: u64,
    last_state: MissionState,
    refusal: Vec<String>,
    record: StationInputs,
    frames_seen: u64,
    /// The mocap stream's conflict counters last seen, and conflicts to note at the next tick.
    conflicts: failsafe::ConflictWatch,
    /// Per UAV, samples the outlier gate rejected, to note.
    jumps: failsafe::JumpWatch,
    /// Until when the end-of-flight handover runs.
    handover_until: Option<Instant>,
    /// The mission asked to exit during a handover.
    exit_deferred: bool,
    /// Arm requests go out until then (the first part of a take-off)…
    arm_until: Option<Instant>,
    /// …every [`ARMING_REPEAT`], next at this time.
    next_arm: Instant,
    /// Missed deadlines since the last on-time tick.
    missed_in_a_row: u32,
    /// Failsafe onsets, and those not yet acknowledged.
    watch: FailsafeWatch,
    /// After a stall: per UAV the Crazyflie timestamp a telemetry packet must reach (held until
    /// one does), and until when at most.
    recheck: Vec<Option<u32>>,
    recheck_until: Instant,
    /// The previous tick's time (a stall's length is the gap).
    prev_tick_at: Option<Instant>,
    /// Per UAV: landed alone on the operator's command this flight (its onboard landing is not
    /// a failure: the swarm flies on).
    operator_landed: Vec<bool>,
    /// The wills are set (the swarm flies), next refreshed then.
    wills_until: Option<Instant>,
}

/// How often the wills (a radio node's landing of each Crazyflie if this ground station falls
/// silent) are rebuilt in flight: the landing's duration follows the height.
pub const WILL_REFRESH: flocktime::Duration = flocktime::Duration::from_millis(250);

impl std::fmt::Debug for ControlCore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControlCore")
            .field("ticks", &self.ticks)
            .field("state", &self.last_state)
            .finish()
    }
}

impl ControlCore {
    /// The control core around `ground`.
    pub fn new(ground: GroundStation, cfg: StationConfig) -> Result<Self, UplinkError> {
        let n = cfg.names.len();
        let uplink = Uplink::new(cfg.uplink.clone())?;
        Ok(ControlCore {
            ground,
            uplink,
            health: vec![UavHealth::default(); n],
            links: vec![LinkStatus::default(); n],
            ticks: 0,
            kill_seen: 0,
            last_state: MissionState::Idle,
            refusal: Vec::new(),
            record: StationInputs::with_uavs(n),
            frames_seen: 0,
            conflicts: failsafe::ConflictWatch::default(),
            jumps: failsafe::JumpWatch::new(n),
            handover_until: None,
            exit_deferred: false,
            arm_until: None,
            next_arm: Instant::ZERO,
            missed_in_a_row: 0,
            watch: FailsafeWatch::new(n),
            recheck: vec![None; n],
            recheck_until: Instant::ZERO,
            prev_tick_at: None,
            operator_landed: vec![false; n],
            wills_until: None,
            cfg,
        })
    }

    /// Step 2, ingest: one mocap frame, stamped with its receive time. Kept for the record.
    pub fn on_mocap_frame(&mut self, frame: &vicon::MocapFrame) {
        self.ground.on_mocap_frame(frame.rx_time, frame);
        self.conflicts.see(frame.rx_time, &frame.integrity);
        // Tracks 0..N are the UAVs' bodies (`PoseQuality::with_bodies`); the watch zips to N.
        self.jumps
            .see(frame.rx_time, self.ground.quality().estimates());
        self.record.push_frame(frame);
        self.frames_seen += 1;
    }

    /// One control tick at `now`.
    pub fn tick(&mut self, now: Instant, inp: &TickIn<'_>) -> TickOut<'_> {
        self.record.set_tick(now, inp);
        // Step 1: link health. A Crazyflie whose supervisor reports it locked, crashed or
        // tumbled in flight counts as lost too (it no longer obeys). With `link_lost_action:
        // uav` a UAV lost in flight does not count as lost for the swarm (the others keep
        // flying; its firmware takes over).
        let before = self.last_state;
        let flying = before.is_flying();
        // A Crazyflie whose link is failing (or whose poses are lost) in flight is handed to
        // its onboard high-level commander for a landing, latched for the flight.
        let mut handovers = [None; MAX_HANDOVERS_PER_TICK];
        let mut nh = 0;
        for i in 0..self.health.len() {
            let l = inp.links.get(i).copied().unwrap_or_default();
            if !self.cfg.onboard_landing
                || self.uplink.is_onboard(i)
                || nh >= MAX_HANDOVERS_PER_TICK
                || failsafe::supervisor_fault(l.supervisor).is_some()
                || inp.kill_epoch != self.kill_seen
            {
                continue;
            }
            let (proto, ground, group) = self.handover_target(i, &l);
            let rec = self.ground.last_output().record.uavs.get(i);
            let silence = self.cfg.onboard_silence_ms;
            if let Some(h) = onboard::check(now, i, flying, &l, rec, ground, proto, group, silence)
            {
                self.uplink.set_onboard(i, Some(h.landing));
                if let Some(slot) = handovers.get_mut(nh) {
                    *slot = Some(h);
                    nh += 1;
                }
            }
        }
        for (i, h) in self.health.iter_mut().enumerate() {
            let l = inp.links.get(i).copied().unwrap_or_default();
            let by_operator = self.operator_landed.get(i).copied().unwrap_or(false);
            let failed = !l.link_ok
                || (self.uplink.is_onboard(i) && !by_operator)
                || (flying && failsafe::supervisor_fault(l.supervisor).is_some());
            let masked = failed && flying && self.cfg.link_lost_action == LinkLostAction::Uav;
            *h = UavHealth {
                link_ok: !failed || masked,
                battery_v: l.battery_v,
                supervisor: l.supervisor,
                proto: l.proto,
            };
            if let Some(dst) = self.links.get_mut(i) {
                *dst = l;
            }
        }
        if inp.kill_epoch != self.kill_seen {
            self.kill_seen = inp.kill_epoch;
            self.ground
                .push_event(Event::Operator(OperatorCommand::Kill));
        }
        for &cmd in inp.commands.iter().take(MAX_COMMANDS_PER_TICK) {
            match cmd {
                OperatorCommand::Kill => {} // carried by the kill epoch
                OperatorCommand::Acknowledge => self.watch.acknowledge(),
                OperatorCommand::LandUav { uav } => self.land_one(now, usize::from(uav), inp),
                OperatorCommand::TakeOff if self.cfg.takeoff_refusal.is_some() => {
                    if let Some(why) = &self.cfg.takeoff_refusal {
                        tracing::warn!(reason = %why, "take-off refused");
                        self.refusal.clear();
                        self.refusal.push(why.clone());
                    }
                }
                c => self.ground.push_event(Event::Operator(c)),
            }
        }
        let mut overrun = None;
        if inp.missed_deadlines == 0 {
            self.missed_in_a_row = 0;
        } else {
            self.missed_in_a_row = self.missed_in_a_row.saturating_add(inp.missed_deadlines);
            if self.missed_in_a_row >= self.cfg.overrun_limit.max(1) {
                overrun = Some(self.missed_in_a_row);
                self.missed_in_a_row = 0;
                self.ground.push_event(Event::LoopOverrun);
                // The loop stalled: read every Crazyflie's state again before commanding it
                // (one may have locked or levelled out meanwhile). Packets it queued during the
                // stall are stale: wait for one stamped after it.
                let stall_ms = self.prev_tick_at.map_or(0, |t| {
                    u32::try_from(now.saturating_duration_since(t).as_millis()).unwrap_or(u32::MAX)
                });
                for (i, r) in self.recheck.iter_mut().enumerate() {
                    let l = inp.links.get(i).copied().unwrap_or_default();
                    *r = (l.connected && l.telemetry > 0)
                        .then(|| l.telemetry_ts_ms.wrapping_add(stall_ms.saturating_sub(50)));
                }
                self.recheck_until = now + RECHECK_MAX;
                tracing::warn!(
                    "control loop stalled: re-reading every Crazyflie before commanding it"
                );
            }
        }
        for (i, r) in self.recheck.iter_mut().enumerate() {
            let l = inp.links.get(i).copied().unwrap_or_default();
            // Stamped at or after the target (24-bit Crazyflie clock: compare by difference).
            let fresh = r.is_some_and(|t| l.telemetry_ts_ms.wrapping_sub(t) & 0x80_0000 == 0);
            if r.is_some() && !fresh && now >= self.recheck_until {
                // Say why it is commanded anyway.
                tracing::warn!(
                    uav = self.cfg.names.get(i).map(String::as_str),
                    waited_ms = RECHECK_MAX.as_millis(),
                    "after the stall no fresh telemetry came: commanding it without a re-read"
                );
            }
            if fresh || now >= self.recheck_until {
                *r = None;
            }
            self.uplink.set_hold(i, r.is_some());
        }
        self.prev_tick_at = Some(now);
        self.ground.step(now, &self.health);
        let out = self.ground.last_output();
        let state = out.record.state;
        let actions = out.record.actions;
        self.watch.observe(&failsafe::Observation {
            now,
            before,
            after: state,
            links: &self.links,
            uavs: &out.record.uavs,
            inputs: self.ground.last_inputs(),
            overrun,
            policy: self.cfg.link_lost_action,
        });
        self.conflicts.note_into(now, &mut self.watch);
        self.jumps.note_into(now, &mut self.watch);
        for h in handovers.iter().flatten() {
            self.watch.handed_over(now, h);
            tracing::warn!(
                uav = self.cfg.names.get(h.uav).map(String::as_str),
                from_z_m = h.from_z_m,
                duration_s = h.duration_s,
                "handed to its onboard high-level commander for a landing"
            );
        }
        if actions.contains(Action::StartTakeoff) {
            // A new flight: every Crazyflie is the ground station's again, each in its own HL
            // group (so an onboard landing can be broadcast to it alone).
            for i in 0..self.cfg.names.len() {
                self.uplink.set_onboard(i, None);
            }
            self.operator_landed.fill(false);
            self.uplink.assign_groups();
        }
        for f in self.watch.fired() {
            tracing::warn!(
                cause = f.cause.name(),
                uav = f
                    .uav
                    .and_then(|i| self.cfg.names.get(i))
                    .map(String::as_str),
                value = f.value,
                unit = f.unit(),
                response = f.response.name(),
                "failsafe: {}",
                f.message(&self.cfg.names)
            );
        }
        if actions.contains(Action::StartTakeoff) {
            // A take-off that goes ahead ends the last refusal (it no longer applies).
            self.refusal.clear();
            self.arm_until = Some(now + ARMING_WINDOW);
            self.next_arm = now;
        }
        let arm = state == MissionState::TakingOff
            && self.arm_until.is_some_and(|t| now < t)
            && now >= self.next_arm;
        if arm {
            self.next_arm = now + ARMING_REPEAT;
        }
        let one_off = OneOff {
            hl_stop: actions.contains(Action::MotorsOff),
            arm,
        };
        if actions.contains(Action::MotorsOff) {
            self.handover_until = Some(now + HANDOVER);
        }
        let handing_over = self.handover_until.is_some_and(|t| now < t);
        let mode = match state {
            MissionState::Idle | MissionState::Preflight if handing_over => SetpointMode::Handover,
            MissionState::Idle | MissionState::Preflight | MissionState::Killed => {
                SetpointMode::Silent
            }
            _ => SetpointMode::Commands,
        };
        self.uplink.build(
            self.ticks,
            now,
            self.kill_seen,
            mode,
            one_off,
            out.commands,
            &out.record.uavs,
            self.ground.attitudes(),
            &self.links,
        );
        // The next tick's batches carry them (a node also drops its wills at an e-stop).
        self.refresh_wills(now, state.is_flying() && inp.kill_epoch == self.kill_seen);
        let mut kill = false;
        let mut exit = false;
        if self.exit_deferred && !handing_over {
            self.exit_deferred = false;
            exit = true;
        }
        for a in actions.iter() {
            match a {
                Action::EmergencyStop if self.kill_seen == 0 => kill = true,
                // Quit after a landing: finish the handover first.
                Action::Exit if handing_over => self.exit_deferred = true,
                Action::Exit => exit = true,
                Action::PreflightFailed(why) => {
                    let last = self.ground.last_inputs();
                    self.refusal =
                        preflight_reasons(&last.mocap, &last.links, &self.health, &self.cfg.names);
                    if self.refusal.is_empty() {
                        self.refusal.push(why.describe(&self.cfg.names));
                    }
                    tracing::warn!(reasons = %self.refusal.join("; "), "take-off refused by preflight");
                }
                Action::StartLanding | Action::StartEmergencyLand | Action::MotorsOff => {
                    tracing::info!(action = %a.name(), state = state.name(), "mission action");
                }
                _ => {}
            }
        }
        if state != self.last_state {
            tracing::info!(
                from = self.last_state.name(),
                to = state.name(),
                "mission state"
            );
            self.last_state = state;
        }
        self.ticks += 1;
        TickOut {
            batches: self.uplink.batches(),
            record: self.ground.last_output().record,
            kill,
            exit,
            state,
            failsafes: self.watch.fired(),
        }
    }

    /// The wills while the swarm flies (`flying`), rebuilt every [`WILL_REFRESH`]; none at once
    /// when it stops (landed, killed): a radio node never lands a Crazyflie that is not flying.
    /// A Crazyflie already landing onboard, or with onboard landings off, has none.
    fn refresh_wills(&mut self, now: Instant, flying: bool) {
        if !flying {
            if self.wills_until.take().is_some() {
                for i in 0..self.cfg.names.len() {
                    self.uplink.set_will(i, None);
                }
            }
            return;
        }
        if self.wills_until.is_some_and(|t| now < t) {
            return;
        }
        self.wills_until = Some(now + WILL_REFRESH);
        for i in 0..self.cfg.names.len() {
            let l = self.links.get(i).copied().unwrap_or_default();
            let land = if self.cfg.onboard_landing && !self.uplink.is_onboard(i) {
                let (proto, ground, _) = self.handover_target(i, &l);
                let rec = self.ground.last_output().record.uavs.get(i);
                onboard::will_land(rec, ground, proto)
            } else {
                None
            };
            self.uplink.set_will(i, land);
        }
    }

    /// What UAV `i`'s onboard landing is built from: the wire form its firmware takes (by its
    /// protocol version, the config's until it answered), its ground level, its HL group bit.
    fn handover_target(
        &self,
        i: usize,
        l: &LinkStatus,
    ) -> (crtp::intent::ProtocolVersion, f64, u8) {
        let proto = l
            .proto
            .map_or(self.uplink.config().proto, crtp::intent::ProtocolVersion);
        let ground = self
            .ground
            .state()
            .ground_z()
            .get(i)
            .copied()
            .unwrap_or(0.0);
        let ucfg = self.uplink.config();
        let group = ucfg.routes.get(i).map_or(0, |r| {
            uplink::group_bit(
                r.link,
                ucfg.links_per_lane.get(r.lane).copied().unwrap_or(0),
            )
        });
        (proto, ground, group)
    }

    /// The operator's landing of UAV `i` alone: handed to its onboard high-level commander,
    /// which lands it where it is, while the swarm flies on. Only in flight, once per flight.
    fn land_one(&mut self, now: Instant, i: usize, inp: &TickIn<'_>) {
        let name = self.cfg.names.get(i).map(String::as_str);
        if !self.last_state.is_flying() || self.uplink.is_onboard(i) || name.is_none() {
            tracing::info!(
                uav = name,
                "land one UAV: ignored (not flying, or already landing alone)"
            );
            return;
        }
        let l = inp.links.get(i).copied().unwrap_or_default();
        let (proto, ground, group) = self.handover_target(i, &l);
        let rec = self.ground.last_output().record.uavs.get(i);
        let why = onboard::Why::Operator;
        if let Some(h) = onboard::handover(now, i, why, rec, ground, proto, group) {
            self.uplink.set_onboard(i, Some(h.landing));
            if let Some(o) = self.operator_landed.get_mut(i) {
                *o = true;
            }
            tracing::info!(
                uav = name,
                from_z_m = h.from_z_m,
                duration_s = h.duration_s,
                "landing alone on the operator's command (its onboard high-level commander)"
            );
        }
    }

    /// The failsafes that fired in the last tick.
    pub fn failsafes_fired(&self) -> &[Failsafe] {
        self.watch.fired()
    }

    /// The failsafes since the operator last acknowledged (newest last).
    pub fn failsafes_active(&self) -> &[Failsafe] {
        self.watch.active()
    }

    /// Unacknowledged failsafes pushed out of [`ControlCore::failsafes_active`] by newer ones.
    pub fn failsafes_unacked_dropped(&self) -> u64 {
        self.watch.unacked_dropped()
    }

    /// The shell bumped the kill epoch for a kill this core asked for (`TickOut::kill`): the
    /// core must not take it as a new kill.
    pub fn kill_acted(&mut self, epoch: u64) {
        self.kill_seen = epoch;
    }

    /// The pipeline (mission state, trust weights, pose-quality counters).
    pub fn ground(&self) -> &GroundStation {
        &self.ground
    }

    /// Give the control tick a [`Fork`](crate::control::tick::Fork): from
    /// [`PARALLEL_MIN_UAVS`](crate::control::tick::PARALLEL_MIN_UAVS) UAVs its Consensus passes
    /// run over two halves at once.
    pub fn set_tick_fork(&mut self, fork: Option<std::sync::Arc<dyn crate::control::tick::Fork>>) {
        self.ground.set_tick_fork(fork);
    }

    /// The uplink (its batches and settings).
    pub fn uplink(&self) -> &Uplink {
        &self.uplink
    }

    /// The settings.
    pub fn config(&self) -> &StationConfig {
        &self.cfg
    }

    /// Per UAV link status as of the last tick.
    pub fn links(&self) -> &[LinkStatus] {
        &self.links
    }

    /// The mission state after the last tick.
    pub fn state(&self) -> MissionState {
        self.last_state
    }

    /// Ticks run.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Mocap frames ingested.
    pub fn frames_seen(&self) -> u64 {
        self.frames_seen
    }

    /// The reasons of the last take-off refusal (empty if none).
    pub fn refusal(&self) -> &[String] {
        &self.refusal
    }

    /// The pipeline-level inputs of the last tick (measurements, link gate, events).
    pub fn last_tick_inputs(&self) -> &TickInputsRecord {
        self.ground.last_inputs()
    }

    /// The last tick's inputs as this core received them (the replay record).
    pub fn inputs_record(&self) -> &StationInputs {
        &self.record
    }
}
