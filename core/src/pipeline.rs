//! The ground station's stages wired as one pure pipeline — Steps 1–4 of the paper — shared by the
//! simulator, the live daemon and replay: mocap frames → pose quality and velocity (vicon) →
//! per-UAV measurements; the mission script and operator events; the preflight gate; the control
//! [`Tick`]. It never reads a clock or does I/O: `now` is an argument.
//!
//! Mapping from the config (documented once here): the mission script's `takeoff` / `consensus`
//! / `land` become operator commands at their times; `hold` switches to waypoint tracking of the
//! static leader (each UAV holds its slot). Take-off ramps z_ref over `takeoff_duration_s` and the
//! swarm enters Hover 0.5 s after the ramp ends.

use crtp::supervisor::SupervisorState;
use flocktime::Instant;

use crate::control::tick::{LinkHealth, Tick, TickConfig, TickInputs, TickState, UavMeasurement};
use crate::control::{GraphSpec, Leader, ParamError};
use crate::mission::{
    Action, Event, MissionScript, OperatorCommand, PreflightFailure, ScriptRunner,
};

/// Most events one tick carries (script, operator, preflight answer).
pub const MAX_EVENTS_PER_TICK: usize = 16;

/// Why the stages could not be built from a config.
#[derive(Debug, thiserror::Error)]
pub enum GroundError {
    /// A controller, trust or hold parameter was refused.
    #[error("controller parameters: {0}")]
    Params(#[from] ParamError),
    /// The mission script was refused.
    #[error("mission script: {0}")]
    Script(#[from] crate::mission::ScriptError),
    /// The mission timing was refused.
    #[error("mission timing: {0}")]
    Mission(#[from] crate::mission::MissionParamError),
    /// A mocap body name cannot appear in a mocap stream.
    #[error("UAV {uav}: mocap body name {name:?} is not valid ({why})")]
    BodyName {
        /// The robot.
        uav: String,
        /// The name.
        name: String,
        /// Why.
        why: vicon::body::NameError,
    },
}

/// Everything the control stage needs, built once from a config.
#[derive(Debug, Clone)]
pub struct Stages {
    /// The graph (adjacency, pinning, offsets, leader).
    pub graph: GraphSpec,
    /// Tick configuration.
    pub tick: TickConfig,
    /// The mission script.
    pub script: MissionScript,
    /// The static leader.
    pub leader: Leader,
    /// Per UAV (config order): what the pipeline needs besides the graph.
    pub uavs: Vec<UavSpec>,
}

/// One UAV as the pipeline sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct UavSpec {
    /// Robot name (for messages).
    pub name: String,
    /// Its rigid body's name in the mocap stream.
    pub mocap_name: String,
    /// Below this battery voltage it may not take off, V.
    pub battery_low_v: f64,
}

/// What starts the mission script's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ScriptTrigger {
    /// The operator's take-off (key, `flockd ctl takeoff`, the API): the script's clock starts
    /// at that command if every UAV is connected and tracked (otherwise the take-off goes to
    /// preflight, which refuses it with the reasons, and the script stays unstarted). Nothing
    /// takes off by itself. The live daemon's default.
    #[default]
    OnTakeOff,
    /// As soon as every UAV is connected and tracked, has answered its protocol version and sent
    /// its first telemetry, and its supervisor is past its pre-flight checks (the simulator, or
    /// a live config that opts in with `mission.start: auto`).
    WhenReady,
}

/// Where the mission script stands, for the operator's view.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ScriptStatus {
    /// No script: the operator flies by hand.
    #[default]
    None,
    /// Waiting for the operator's take-off (disarmed).
    WaitingForTakeOff,
    /// Waiting for every UAV to be connected, tracked and reporting, its supervisor past its
    /// pre-flight checks (automatic start); `waiting_for`: preflight's first reason now.
    WaitingForSwarm {
        /// What the start waits for (`None` before the first tick).
        waiting_for: Option<PreflightFailure>,
    },
    /// Started: the scripted take-off comes in `takeoff_in_s` (armed, counting down).
    Countdown {
        /// Seconds to the scripted take-off.
        takeoff_in_s: f64,
    },
    /// Started `t_s` seconds ago.
    Running {
        /// Script time, s.
        t_s: f64,
    },
    /// Every entry was issued.
    Finished,
    /// Stopped by the operator (land, emergency land, kill or quit); a new take-off starts it
    /// again from 0 when the script starts on take-off.
    Cancelled,
}

impl std::fmt::Display for ScriptStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ScriptStatus::None => write!(f, "no script (manual)"),
            ScriptStatus::WaitingForTakeOff => {
                write!(f, "DISARMED: script waits for the operator's take-off")
            }
            ScriptStatus::WaitingForSwarm { waiting_for } => {
                write!(f, "AUTO START: script starts when every UAV is up")?;
                match waiting_for.and_then(|w| w.uav().map(|i| (w.name(), i))) {
                    Some((why, i)) => write!(f, " (waiting: UAV index {i}, {why})"),
                    None => Ok(()),
                }
            }
            ScriptStatus::Countdown { takeoff_in_s } => {
                write!(f, "ARMED: scripted take-off in {takeoff_in_s:.1} s")
            }
            ScriptStatus::Running { t_s } => write!(f, "script running, t = {t_s:.1} s"),
            ScriptStatus::Finished => write!(f, "script finished"),
            ScriptStatus::Cancelled => {
                write!(
                    f,
                    "script cancelled by the operator (take-off starts it again)"
                )
            }
        }
    }
}

/// The commands a full queue must never drop.
fn is_critical(e: &Event) -> bool {
    matches!(
        e,
        Event::Operator(
            OperatorCommand::Kill
                | OperatorCommand::EmergencyLand
                | OperatorCommand::Land
                | OperatorCommand::Quit
        )
    )
}

/// Yaw (rad, counter-clockwise positive about z up) of a unit quaternion.
pub fn yaw_of(q: &vicon::Quat) -> f64 {
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

/// What one UAV reports to the preflight gate besides mocap.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UavHealth {
    /// Link up and of acceptable quality.
    pub link_ok: bool,
    /// Battery voltage if known, V.
    pub battery_v: Option<f64>,
    /// The supervisor state bitfield if known (port 9 layout: bit 3 can fly, bit 6 locked,
    /// bit 7 crashed).
    pub supervisor: Option<u16>,
    /// The Crazyflie's CRTP protocol version, once it answered at connect.
    pub proto: Option<u8>,
}

/// True when a known supervisor state forbids flight (locked, crashed or cannot fly; bit names
/// in `crtp::supervisor::SupervisorState`).
pub fn supervisor_blocks(bits: Option<u16>) -> bool {
    bits.is_some_and(|b| SupervisorState::new(b).blocks_flight())
}

/// True when a known supervisor state is locked or crashed: only a reboot clears it (any other
/// blocking state may pass by itself: pre-flight checks, arming).
pub fn supervisor_needs_reboot(bits: Option<u16>) -> bool {
    bits.is_some_and(|b| {
        let s = SupervisorState::new(b);
        s.is_locked() || s.is_crashed()
    })
}

/// The inputs the control tick consumed, kept for the run record and replay. `clone_from`
/// reuses the vectors' storage (no allocation on the control path).
#[derive(Debug, PartialEq)]
pub struct TickInputsRecord {
    /// Tick time.
    pub now: Instant,
    /// Per-UAV measurements.
    pub mocap: Vec<UavMeasurement>,
    /// Per-UAV link health.
    pub links: Vec<LinkHealth>,
    /// Events of this tick.
    pub events: Vec<Event>,
    /// Leader.
    pub leader: Leader,
}

impl Clone for TickInputsRecord {
    fn clone(&self) -> Self {
        TickInputsRecord {
            now: self.now,
            mocap: self.mocap.clone(),
            links: self.links.clone(),
            events: self.events.clone(),
            leader: self.leader,
        }
    }

    fn clone_from(&mut self, o: &Self) {
        self.now = o.now;
        self.mocap.clone_from(&o.mocap);
        self.links.clone_from(&o.links);
        self.events.clone_from(&o.events);
        self.leader = o.leader;
    }
}

/// The ground-station pipeline for one swarm.
pub struct GroundStation {
    tick: Tick,
    state: TickState,
    quality: vicon::PoseQuality,
    /// Per UAV the attitude of its last valid measurement (for pose streaming).
    quats: Vec<vicon::Quat>,
    battery_low_v: Vec<f64>,
    script: MissionScript,
    /// `None` until every UAV is connected and tracked: the script's clock starts then (or at
    /// `script_origin`, whichever is later), so a scripted take-off never fires into a swarm that
    /// is not up yet.
    runner: Option<ScriptRunner>,
    script_origin: Instant,
    script_trigger: ScriptTrigger,
    script_cancelled: bool,
    /// What the automatic start waits for (preflight's first reason, the last tick).
    waiting_for: Option<PreflightFailure>,
    leader: Leader,
    inputs: TickInputsRecord,
    pending: Vec<Event>,
}

impl GroundStation {
    /// Build the pipeline from its stages, starting its clock (mission script time zero) at `now`.
    pub fn new(
        s: Stages,
        quality: vicon::QualityConfig,
        now: Instant,
    ) -> Result<Self, GroundError> {
        let tick = Tick::new(&s.graph, s.tick)?;
        let state = tick.new_state(now);
        let n = s.uavs.len();
        let mut names = Vec::with_capacity(n);
        for u in &s.uavs {
            names.push(vicon::BodyName::from_str(&u.mocap_name).map_err(|why| {
                GroundError::BodyName {
                    uav: u.name.clone(),
                    name: u.mocap_name.clone(),
                    why,
                }
            })?);
        }
        Ok(GroundStation {
            tick,
            state,
            // UAV i's body is track i: resolved once here, never by name per tick.
            quality: vicon::PoseQuality::with_bodies(quality, &names),
            quats: vec![vicon::Quat::IDENTITY; n],
            battery_low_v: s.uavs.iter().map(|u| u.battery_low_v).collect(),
            script: s.script,
            runner: None,
            script_origin: now,
            script_trigger: ScriptTrigger::default(),
            script_cancelled: false,
            waiting_for: None,
            leader: s.leader,
            inputs: TickInputsRecord {
                now,
                mocap: vec![UavMeasurement::default(); n],
                links: vec![LinkHealth::default(); n],
                events: Vec::with_capacity(MAX_EVENTS_PER_TICK),
                leader: s.leader,
            },
            pending: Vec::with_capacity(MAX_EVENTS_PER_TICK),
        })
    }

    /// Start the mission script's clock at `t` instead of at construction (the simulator lets
    /// links and mocap settle first, as an operator would before pressing take-off).
    pub fn set_script_start(&mut self, t: Instant) {
        self.script_origin = t;
        self.runner = None;
    }

    /// What starts the script's clock (default: the operator's take-off).
    pub fn set_script_trigger(&mut self, t: ScriptTrigger) {
        self.script_trigger = t;
    }

    /// What starts the script's clock.
    pub fn script_trigger(&self) -> ScriptTrigger {
        self.script_trigger
    }

    /// Where the script stands at `now`.
    pub fn script_status(&self, now: Instant) -> ScriptStatus {
        if self.script.entries().is_empty() {
            return ScriptStatus::None;
        }
        if self.script_cancelled {
            return ScriptStatus::Cancelled;
        }
        let Some(runner) = &self.runner else {
            return match self.script_trigger {
                ScriptTrigger::OnTakeOff => ScriptStatus::WaitingForTakeOff,
                ScriptTrigger::WhenReady => ScriptStatus::WaitingForSwarm {
                    waiting_for: self.waiting_for,
                },
            };
        };
        if runner.finished(&self.script) {
            return ScriptStatus::Finished;
        }
        let t_s = now
            .saturating_duration_since(self.script_origin)
            .as_secs_f64();
        let takeoff_at = self
            .script
            .entries()
            .iter()
            .find(|e| e.command == OperatorCommand::TakeOff)
            .map(|e| e.at_s);
        match takeoff_at {
            Some(at) if at > t_s => ScriptStatus::Countdown {
                takeoff_in_s: at - t_s,
            },
            _ => ScriptStatus::Running { t_s },
        }
    }

    /// The script clock's origin once it has started (`None` while waiting for the swarm).
    pub fn script_started_at(&self) -> Option<Instant> {
        self.runner.as_ref().map(|_| self.script_origin)
    }

    /// Step 2, ingest: digest one mocap frame.
    pub fn on_mocap_frame(&mut self, now: Instant, frame: &vicon::MocapFrame) {
        self.quality.step(now, frame);
    }

    /// Queue an operator event for the next tick. When the queue is full, an ordinary event is
    /// dropped, but a kill, emergency land, land or quit replaces the newest queued event that is
    /// not one of those instead: the safety commands are never lost.
    pub fn push_event(&mut self, e: Event) {
        if self.pending.len() < MAX_EVENTS_PER_TICK {
            self.pending.push(e);
            return;
        }
        if is_critical(&e) {
            if let Some(slot) = self.pending.iter_mut().rev().find(|q| !is_critical(q)) {
                *slot = e;
            }
        }
    }

    /// The control tick's stage (graph, config).
    pub fn tick_stage(&self) -> &Tick {
        &self.tick
    }

    /// Give the control tick a [`Fork`](crate::control::tick::Fork) (see
    /// [`Tick::set_fork`]).
    pub fn set_tick_fork(&mut self, fork: Option<std::sync::Arc<dyn crate::control::tick::Fork>>) {
        self.tick.set_fork(fork);
    }

    /// The mutable control state (mission, trust weights).
    pub fn state(&self) -> &TickState {
        &self.state
    }

    /// Pose-quality counters.
    pub fn quality(&self) -> &vicon::PoseQuality {
        &self.quality
    }

    /// The output of the last tick.
    pub fn last_output(&self) -> crate::control::tick::TickOutput<'_> {
        self.tick.last_output()
    }

    /// The inputs of the last tick.
    pub fn last_inputs(&self) -> &TickInputsRecord {
        &self.inputs
    }

    /// Per UAV the attitude of its last valid measurement (identity before the first).
    pub fn attitudes(&self) -> &[vicon::Quat] {
        &self.quats
    }

    /// Start, hold or cancel the script's clock from this tick's operator events (in
    /// `self.inputs.events`, before the script releases its own).
    fn gate_script(&mut self, now: Instant, health: &[UavHealth]) {
        if self.script.entries().is_empty() {
            return;
        }
        let stop = self.inputs.events.iter().any(|e| {
            matches!(
                e,
                Event::Operator(
                    OperatorCommand::Land
                        | OperatorCommand::EmergencyLand
                        | OperatorCommand::Kill
                        | OperatorCommand::Quit
                )
            )
        });
        if stop && (self.runner.is_some() || self.script_trigger == ScriptTrigger::WhenReady) {
            // The operator took over: no later entry may fire (e.g. a countdown's take-off).
            self.runner = None;
            self.script_cancelled = true;
            return;
        }
        if self.runner.is_some() {
            return;
        }
        // Ready: preflight passes, or fails for a reason that does not pass by itself after
        // connect (a low battery, a locked supervisor: the take-off then says so).
        let (ready, waiting_for) = match preflight(
            &self.inputs.mocap,
            &self.inputs.links,
            health,
            &self.battery_low_v,
        ) {
            Event::PreflightFailed(f) if f.passes_by_itself() => (false, Some(f)),
            _ => (true, None),
        };
        self.waiting_for = waiting_for;
        match self.script_trigger {
            ScriptTrigger::WhenReady => {
                if ready && !self.script_cancelled {
                    self.script_origin = self.script_origin.max(now);
                    self.runner = Some(ScriptRunner::new(self.script_origin));
                }
            }
            ScriptTrigger::OnTakeOff => {
                let takeoff = self
                    .inputs
                    .events
                    .iter()
                    .position(|e| *e == Event::Operator(OperatorCommand::TakeOff));
                let scripted_takeoff = self
                    .script
                    .entries()
                    .iter()
                    .any(|e| e.command == OperatorCommand::TakeOff);
                if let (Some(k), true, true) = (takeoff, ready, scripted_takeoff) {
                    // The operator's take-off starts the script; its own take-off entry is
                    // the one that flies (released below, at its time).
                    self.inputs.events.remove(k);
                    self.script_origin = now;
                    self.script_cancelled = false;
                    self.runner = Some(ScriptRunner::new(now));
                }
            }
        }
    }

    /// Steps 1–4 at `now`: measurements from the latest mocap, link health, script and operator
    /// events, the preflight gate, then the control tick. Returns the tick's output.
    pub fn step(
        &mut self,
        now: Instant,
        health: &[UavHealth],
    ) -> crate::control::tick::TickOutput<'_> {
        let est = self.quality.tick(now);
        for (i, (slot, q)) in self
            .inputs
            .mocap
            .iter_mut()
            .zip(self.quats.iter_mut())
            .enumerate()
        {
            *slot = match est.get(i) {
                Some(b) if b.status.is_valid() => {
                    *q = b.quat;
                    UavMeasurement {
                        pos_m: b.pos_m.into(),
                        vel_mps: b.vel_mps.into(),
                        yaw_rad: yaw_of(&b.quat),
                        valid: true,
                    }
                }
                _ => UavMeasurement::default(),
            };
        }
        for (i, slot) in self.inputs.links.iter_mut().enumerate() {
            let h = health.get(i).copied().unwrap_or_default();
            let low = self.battery_low_v.get(i).copied().unwrap_or(0.0);
            *slot = LinkHealth {
                link_ok: h.link_ok,
                battery_low: h.battery_v.is_some_and(|v| v < low),
            };
        }
        self.inputs.now = now;
        self.inputs.leader = self.leader;
        self.inputs.events.clear();
        self.inputs.events.append(&mut self.pending);
        self.gate_script(now, health);
        if let Some(runner) = self.runner.as_mut() {
            // Release at most what fits this tick; the rest waits for the next one.
            while self.inputs.events.len() < MAX_EVENTS_PER_TICK {
                match runner.next_due(&self.script, now) {
                    Some(cmd) => self.inputs.events.push(Event::Operator(cmd)),
                    None => break,
                }
            }
        }
        let out = self.tick.step(
            now,
            &TickInputs {
                mocap: &self.inputs.mocap,
                links: &self.inputs.links,
                events: &self.inputs.events,
                leader: self.inputs.leader,
            },
            &mut self.state,
        );
        if out.record.actions.contains(Action::RunPreflight) {
            let verdict = preflight(
                &self.inputs.mocap,
                &self.inputs.links,
                health,
                &self.battery_low_v,
            );
            if self.pending.len() < MAX_EVENTS_PER_TICK {
                self.pending.push(verdict);
            }
        }
        out
    }
}

/// The preflight gate: every enabled UAV connected, seen by mocap, its battery reported and
/// above its threshold, its supervisor (when the firmware has one) ready, its protocol version
/// known (the radio budget was checked when the config loaded). The first failure is reported.
pub fn preflight(
    mocap: &[UavMeasurement],
    links: &[LinkHealth],
    health: &[UavHealth],
    battery_low_v: &[f64],
) -> Event {
    for (i, l) in links.iter().enumerate() {
        if !l.link_ok {
            return Event::PreflightFailed(PreflightFailure::NotConnected(i));
        }
        if !mocap.get(i).is_some_and(|m| m.valid) {
            return Event::PreflightFailed(PreflightFailure::NotTracked(i));
        }
        let low = battery_low_v.get(i).copied().unwrap_or(0.0);
        let battery_v = health.get(i).and_then(|h| h.battery_v);
        if battery_v.is_some_and(|v| v < low) || l.battery_low {
            return Event::PreflightFailed(PreflightFailure::BatteryLow(i));
        }
        // Unknown is not good: a Crazyflie whose telemetry never came could be flat or locked.
        // (The supervisor bits come in the same log packet; a firmware without
        // `supervisor.info` reports the battery alone, and its supervisor stays unknown.)
        if battery_v.is_none() {
            return Event::PreflightFailed(PreflightFailure::NoTelemetry(i));
        }
        let bits = health.get(i).and_then(|h| h.supervisor);
        if supervisor_blocks(bits) {
            return Event::PreflightFailed(if supervisor_needs_reboot(bits) {
                PreflightFailure::Locked(i)
            } else {
                PreflightFailure::NotReady(i)
            });
        }
        if health.get(i).and_then(|h| h.proto).is_none() {
            return Event::PreflightFailed(PreflightFailure::UnknownProtocol(i));
        }
    }
    Event::PreflightPassed
}

/// Every reason preflight fails, for the operator (the state machine takes the first).
pub fn preflight_reasons(
    mocap: &[UavMeasurement],
    links: &[LinkHealth],
    health: &[UavHealth],
    names: &[String],
) -> Vec<String> {
    let mut out = Vec::new();
    for (i, l) in links.iter().enumerate() {
        let name = names.get(i).map_or("?", String::as_str);
        let h = health.get(i).copied().unwrap_or_default();
        if !l.link_ok {
            out.push(format!("{name}: not connected"));
        }
        if !mocap.get(i).is_some_and(|m| m.valid) {
            out.push(format!("{name}: not seen by mocap"));
        }
        if l.battery_low {
            out.push(format!("{name}: battery low"));
        }
        if l.link_ok && h.battery_v.is_none() {
            out.push(format!(
                "{name}: no battery reading yet (its telemetry log block has not reported)"
            ));
        }
        if supervisor_blocks(h.supervisor) {
            out.push(if supervisor_needs_reboot(h.supervisor) {
                format!(
                    "{name}: its supervisor reports it locked or crashed; it stays so until \
                     rebooted (power-cycle it, then take off again)"
                )
            } else {
                format!(
                    "{name}: its supervisor says it cannot fly yet (bits {:#06x}: pre-flight \
                     checks not passed or not armed); wait a second and take off again",
                    h.supervisor.unwrap_or(0)
                )
            });
        }
        if l.link_ok && h.proto.is_none() {
            out.push(format!(
                "{name}: CRTP protocol version unknown (no answer to the version request at connect)"
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One UAV, tracked and connected.
    fn tracked_and_connected() -> ([UavMeasurement; 1], [LinkHealth; 1]) {
        let m = [UavMeasurement {
            valid: true,
            ..Default::default()
        }];
        let l = [LinkHealth {
            link_ok: true,
            battery_low: false,
        }];
        (m, l)
    }

    #[test]
    fn preflight_refuses_a_locked_or_crashed_crazyflie() {
        let (m, l) = tracked_and_connected();
        let h = |sup| {
            [UavHealth {
                link_ok: true,
                battery_v: Some(4.0),
                supervisor: sup,
                proto: Some(12),
            }]
        };
        let ready = SupervisorState::CAN_BE_ARMED
            | SupervisorState::IS_ARMED
            | SupervisorState::AUTO_ARMED
            | SupervisorState::CAN_FLY;
        assert_eq!(
            preflight(&m, &l, &h(Some(ready)), &[3.3]),
            Event::PreflightPassed
        );
        // A firmware without `supervisor.info` reports its battery alone: it may fly.
        assert_eq!(preflight(&m, &l, &h(None), &[3.3]), Event::PreflightPassed);
        for bad in [
            SupervisorState::AUTO_ARMED | SupervisorState::IS_LOCKED,
            ready | SupervisorState::IS_CRASHED,
        ] {
            assert_eq!(
                preflight(&m, &l, &h(Some(bad)), &[3.3]),
                Event::PreflightFailed(PreflightFailure::Locked(0)),
                "{bad:#x}"
            );
        }
        // Not locked, but not allowed to fly either (pre-flight checks, or the moment between
        // pre-flight checks passed and ready to fly): refused as not ready, not as locked.
        for not_yet in [0, ready & !SupervisorState::CAN_FLY] {
            assert_eq!(
                preflight(&m, &l, &h(Some(not_yet)), &[3.3]),
                Event::PreflightFailed(PreflightFailure::NotReady(0)),
                "{not_yet:#x}"
            );
        }
        assert_eq!(
            preflight(&m, &l, &h(Some(ready)), &[4.1]),
            Event::PreflightFailed(PreflightFailure::BatteryLow(0))
        );
    }

    #[test]
    fn preflight_refuses_a_crazyflie_whose_telemetry_never_came() {
        let (m, l) = tracked_and_connected();
        let silent = [UavHealth {
            link_ok: true,
            battery_v: None,
            supervisor: None,
            proto: Some(12),
        }];
        assert_eq!(
            preflight(&m, &l, &silent, &[3.3]),
            Event::PreflightFailed(PreflightFailure::NoTelemetry(0))
        );
        let names = ["cf1".to_owned()];
        let why = preflight_reasons(&m, &l, &silent, &names);
        assert_eq!(why.len(), 1, "{why:?}");
        assert!(why[0].starts_with("cf1: no battery reading yet"), "{why:?}");
        let text = PreflightFailure::NoTelemetry(0).describe(&names);
        assert!(text.starts_with("cf1: no battery reading yet"), "{text}");
        // The automatic start waits for it; not for what only the operator can mend.
        assert!(PreflightFailure::NoTelemetry(0).passes_by_itself());
        assert!(PreflightFailure::NotReady(0).passes_by_itself());
        assert!(!PreflightFailure::Locked(0).passes_by_itself());
        assert!(!PreflightFailure::BatteryLow(0).passes_by_itself());
    }
}
