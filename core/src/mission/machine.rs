//! The swarm-level mission state machine: the paper's Fig. 3 (Idle, waypoint tracking, consensus)
//! made lab-safe with Preflight, TakingOff, Hover, Landing, EmergencyLand and Killed.
//! [`Mission::step`] is pure: it takes `now` and one [`Event`] and returns the new state and a
//! fixed-capacity list of [`Action`]s for the runtime to carry out. No heap use.
//!
//! Safety rules (each has a test in `tests/mission_*.rs`):
//! * `Kill` is accepted in every state and leads to `Killed`, which is left only by the operator's
//!   `Reset` (to `Idle`).
//! * The only way into `TakingOff` is `Preflight` + `PreflightPassed`, and only while no fault
//!   (link lost, mocap stale, battery low) is known.
//! * `Landing` and `EmergencyLand` end in `Idle` after their timeouts; the only other exit is
//!   `Kill` (and Landing → EmergencyLand on the operator's request).
//! * Airborne (TakingOff, Hover, WaypointTracking, Consensus): link lost, mocap stale, battery
//!   low or `overrun_limit` loop overruns within `overrun_window` → `Landing` (the station core
//!   counts missed deadlines in a row itself and raises one overrun at its limit, so it runs this
//!   machine with `overrun_limit` 1). Landing is chosen
//!   over EmergencyLand because the tick degrades per UAV: a UAV whose own mocap has gone stale
//!   gets an open-loop level descent inside `Landing`, the others keep closed-loop landing; a UAV
//!   whose link is lost is out of reach: its firmware levels out after 0.5 s and cuts the motors at
//!   2 s, so it falls (issue 12: an onboard high-level landing at the first sign of a failing link
//!   is not built yet). EmergencyLand (open-loop level descent
//!   for all) is the operator's choice.
//! * `Quit` lands first: airborne → Landing with the quit latched; `Exit` is emitted on reaching
//!   Idle (or at once when on the ground or killed).

use flocktime::{Duration, Instant};

/// Mission state (swarm level).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MissionState {
    /// On the ground, motors off.
    Idle,
    /// Checks running (connected, seen by mocap, battery, radio budget); motors off.
    Preflight,
    /// Climbing to the flight altitude (roll = pitch = 0, altitude and yaw holds).
    TakingOff,
    /// Holding position and altitude.
    Hover,
    /// Each UAV tracks the (moving) leader plus its offset, no consensus coupling.
    WaypointTracking,
    /// The trust-weighted consensus controller.
    Consensus,
    /// Closed-loop descent to the ground, then motors off.
    Landing,
    /// Open-loop level descent, then motors off.
    EmergencyLand,
    /// Motors stopped by emergency stop; terminal until the operator resets.
    Killed,
}

impl MissionState {
    /// Every state, for tables and tests.
    pub const ALL: [MissionState; 9] = [
        MissionState::Idle,
        MissionState::Preflight,
        MissionState::TakingOff,
        MissionState::Hover,
        MissionState::WaypointTracking,
        MissionState::Consensus,
        MissionState::Landing,
        MissionState::EmergencyLand,
        MissionState::Killed,
    ];

    /// Motors may be running in this state.
    pub fn is_flying(self) -> bool {
        matches!(
            self,
            MissionState::TakingOff
                | MissionState::Hover
                | MissionState::WaypointTracking
                | MissionState::Consensus
                | MissionState::Landing
                | MissionState::EmergencyLand
        )
    }

    /// Airborne under normal control (faults send these to Landing).
    pub fn is_airborne_controlled(self) -> bool {
        matches!(
            self,
            MissionState::TakingOff
                | MissionState::Hover
                | MissionState::WaypointTracking
                | MissionState::Consensus
        )
    }

    /// Short name for records and logs.
    pub fn name(self) -> &'static str {
        match self {
            MissionState::Idle => "idle",
            MissionState::Preflight => "preflight",
            MissionState::TakingOff => "taking_off",
            MissionState::Hover => "hover",
            MissionState::WaypointTracking => "waypoint",
            MissionState::Consensus => "consensus",
            MissionState::Landing => "landing",
            MissionState::EmergencyLand => "emergency_land",
            MissionState::Killed => "killed",
        }
    }
}

/// The task the operator switches between once hovering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Task {
    /// Waypoint tracking.
    Waypoint,
    /// Consensus.
    Consensus,
}

/// Operator commands (keyboard, control socket, signals, mission script).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum OperatorCommand {
    /// Start preflight, then take off.
    TakeOff,
    /// Land normally.
    Land,
    /// Open-loop level descent.
    EmergencyLand,
    /// Emergency stop (motors off at once).
    Kill,
    /// Switch task (from Hover, WaypointTracking or Consensus).
    SwitchTask(Task),
    /// Land, then exit.
    Quit,
    /// Leave Killed for Idle.
    Reset,
    /// The operator has read the failsafe notes in the status view (clears them; no
    /// mission effect).
    Acknowledge,
    /// Fly one UAV (index) to a point (mm, world frame) over `duration_ms`, on a smooth ramp,
    /// out of the formation, until the swarm's state next changes (it then rejoins). Only while
    /// hovering, tracking waypoints or in consensus; the daemon checks the point is inside the
    /// flight volume before it is sent.
    GoTo {
        /// The UAV's index.
        uav: u16,
        /// Target, mm.
        pos_mm: [i32; 3],
        /// Ramp duration, ms.
        duration_ms: u32,
    },
    /// Land one UAV (index): it is handed to its onboard high-level commander, which lands it
    /// where it is; the others fly on. Only in flight; the station carries it out (no mission
    /// state change).
    LandUav {
        /// The UAV's index.
        uav: u16,
    },
    /// A new formation offset Δ_i for one UAV (mm, x–y): its slot becomes leader + Δ_i from the
    /// next tick (the daemon checks the slots stay inside the flight volume and apart).
    SetOffset {
        /// The UAV's index.
        uav: u16,
        /// Offset, mm.
        offset_mm: [i32; 2],
    },
}

/// Why preflight failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PreflightFailure {
    /// A UAV is not connected (index).
    NotConnected(usize),
    /// A UAV is not seen by the mocap (index).
    NotTracked(usize),
    /// A UAV's battery is below threshold (index).
    BatteryLow(usize),
    /// A UAV's supervisor reports it locked or crashed (index): it needs a reboot.
    Locked(usize),
    /// A UAV's supervisor says it cannot fly yet (pre-flight checks not passed, not armed, or
    /// between states; index): waiting and taking off again may do.
    NotReady(usize),
    /// A UAV's CRTP protocol version is not known (index): it never answered the version
    /// request at connect, so the forms of its e-stop and commands cannot be chosen.
    UnknownProtocol(usize),
    /// A UAV's battery voltage is not known (index): its telemetry log block has not reported
    /// (yet), so neither its charge nor its supervisor's state can be checked.
    NoTelemetry(usize),
    /// The radio budget does not fit.
    RadioBudget,
    /// No result within the preflight timeout.
    Timeout,
    /// A fault (link lost, mocap stale, battery low) was reported during preflight.
    FaultDuringPreflight,
}

impl PreflightFailure {
    /// For the operator: which UAV (by name), why, and what to do.
    pub fn describe(&self, names: &[String]) -> String {
        let name = |i: &usize| {
            names
                .get(*i)
                .map_or_else(|| format!("UAV {i}"), String::clone)
        };
        match self {
            PreflightFailure::NotConnected(i) => format!(
                "{}: not connected (is it on, and its radio address/channel the config's?)",
                name(i)
            ),
            PreflightFailure::NotTracked(i) => format!(
                "{}: not seen by the mocap (is its body named as in `mocap_name`, and inside the \
                 flight volume?)",
                name(i)
            ),
            PreflightFailure::BatteryLow(i) => {
                format!(
                    "{}: battery below its threshold (charge or swap it)",
                    name(i)
                )
            }
            PreflightFailure::Locked(i) => format!(
                "{}: its supervisor reports it locked or crashed; it stays so until rebooted \
                 (power-cycle it, then take off again)",
                name(i)
            ),
            PreflightFailure::NotReady(i) => format!(
                "{}: its supervisor says it cannot fly yet (pre-flight checks not passed or not \
                 armed); wait a second and take off again (if it persists: its battery, sensors \
                 or estimator)",
                name(i)
            ),
            PreflightFailure::UnknownProtocol(i) => format!(
                "{}: it never answered the CRTP version request at connect (check its link, or \
                 reboot it)",
                name(i)
            ),
            PreflightFailure::NoTelemetry(i) => format!(
                "{}: no battery reading yet (its telemetry log block has not reported since \
                 connect); wait a second and take off again (if it persists: the log says why \
                 its Crazyflie services gave up)",
                name(i)
            ),
            PreflightFailure::RadioBudget => {
                "the radio budget does not fit (see `flockd check`)".to_owned()
            }
            PreflightFailure::Timeout => {
                "preflight found no verdict in time (links or mocap not ready yet; try again)"
                    .to_owned()
            }
            PreflightFailure::FaultDuringPreflight => {
                "a link, mocap or battery fault came up during preflight (see the failsafe \
                 notes)"
                    .to_owned()
            }
        }
    }
}

/// Inputs of the state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Event {
    /// Nothing happened; only timeouts are evaluated.
    Tick,
    /// An operator command.
    Operator(OperatorCommand),
    /// A link to some UAV is lost (Step 1: link quality low).
    LinkLost,
    /// All links are healthy again.
    LinkRestored,
    /// Some UAV's mocap has been stale for longer than the hold timeout.
    MocapStale,
    /// All UAVs are tracked again.
    MocapFresh,
    /// Some UAV's battery is low.
    BatteryLow,
    /// The control loop missed a deadline.
    LoopOverrun,
    /// Landing: every UAV rests on the floor with its motors off.
    Landed,
    /// Preflight checks passed.
    PreflightPassed,
    /// Preflight checks failed.
    PreflightFailed(PreflightFailure),
}

impl PreflightFailure {
    /// Short name for records.
    pub fn name(&self) -> &'static str {
        match self {
            PreflightFailure::NotConnected(_) => "not_connected",
            PreflightFailure::NotTracked(_) => "not_tracked",
            PreflightFailure::BatteryLow(_) => "battery_low",
            PreflightFailure::Locked(_) => "locked",
            PreflightFailure::NotReady(_) => "not_ready",
            PreflightFailure::UnknownProtocol(_) => "unknown_protocol",
            PreflightFailure::NoTelemetry(_) => "no_telemetry",
            PreflightFailure::RadioBudget => "radio_budget",
            PreflightFailure::Timeout => "timeout",
            PreflightFailure::FaultDuringPreflight => "fault_during_preflight",
        }
    }

    /// True for what comes by itself after connect, so the automatic start waits for it: a
    /// link, mocap, the protocol version, the first telemetry, a supervisor finishing its
    /// pre-flight checks. A low battery, a locked or crashed supervisor, the radio budget do
    /// not: the take-off is refused with the reason.
    pub fn passes_by_itself(&self) -> bool {
        matches!(
            self,
            PreflightFailure::NotConnected(_)
                | PreflightFailure::NotTracked(_)
                | PreflightFailure::UnknownProtocol(_)
                | PreflightFailure::NoTelemetry(_)
                | PreflightFailure::NotReady(_)
        )
    }

    /// The UAV it concerns, if one.
    pub fn uav(&self) -> Option<usize> {
        match self {
            PreflightFailure::NotConnected(i)
            | PreflightFailure::NotTracked(i)
            | PreflightFailure::BatteryLow(i)
            | PreflightFailure::Locked(i)
            | PreflightFailure::NotReady(i)
            | PreflightFailure::UnknownProtocol(i)
            | PreflightFailure::NoTelemetry(i) => Some(*i),
            _ => None,
        }
    }
}

impl OperatorCommand {
    /// Short name for records (the control-socket word with `_`).
    pub fn name(&self) -> &'static str {
        match self {
            OperatorCommand::TakeOff => "takeoff",
            OperatorCommand::Land => "land",
            OperatorCommand::EmergencyLand => "emergency_land",
            OperatorCommand::Kill => "kill",
            OperatorCommand::SwitchTask(Task::Waypoint) => "waypoint",
            OperatorCommand::SwitchTask(Task::Consensus) => "consensus",
            OperatorCommand::Quit => "quit",
            OperatorCommand::Reset => "reset",
            OperatorCommand::Acknowledge => "ack",
            OperatorCommand::GoTo { .. } => "goto",
            OperatorCommand::LandUav { .. } => "land_uav",
            OperatorCommand::SetOffset { .. } => "formation",
        }
    }
}

impl Event {
    /// Short name for records.
    pub fn name(&self) -> &'static str {
        match self {
            Event::Tick => "tick",
            Event::Operator(c) => c.name(),
            Event::LinkLost => "link_lost",
            Event::LinkRestored => "link_restored",
            Event::MocapStale => "mocap_stale",
            Event::MocapFresh => "mocap_fresh",
            Event::BatteryLow => "battery_low",
            Event::LoopOverrun => "loop_overrun",
            Event::Landed => "landed",
            Event::PreflightPassed => "preflight_passed",
            Event::PreflightFailed(_) => "preflight_failed",
        }
    }
}

impl Action {
    /// Short name for records (`Ignored(e)` is `<e>_ignored`, e.g. `loop_overrun_ignored`).
    pub fn name(&self) -> std::borrow::Cow<'static, str> {
        use std::borrow::Cow;
        Cow::Borrowed(match self {
            Action::RunPreflight => "run_preflight",
            Action::PreflightFailed(_) => "preflight_failed",
            Action::StartTakeoff => "start_takeoff",
            Action::HoldPosition => "hold_position",
            Action::ResetTrust => "reset_trust",
            Action::StartLanding => "start_landing",
            Action::StartEmergencyLand => "start_emergency_land",
            Action::EmergencyStop => "emergency_stop",
            Action::MotorsOff => "motors_off",
            Action::Exit => "exit",
            Action::GoTo { .. } => "goto",
            Action::SetOffset { .. } => "formation",
            Action::Ignored(e) => return Cow::Owned(format!("{}_ignored", e.name())),
        })
    }
}

/// What the runtime must do after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Action {
    /// Run the preflight checks and report PreflightPassed/PreflightFailed.
    RunPreflight,
    /// Preflight failed (or was aborted) for this reason.
    PreflightFailed(PreflightFailure),
    /// Send the zero-thrust unlock setpoint and start the take-off ramp.
    StartTakeoff,
    /// Capture hover positions (entering Hover).
    HoldPosition,
    /// Reset every trust weight d_ij to 1 (entering Consensus).
    ResetTrust,
    /// Start the landing ramp (captures landing positions).
    StartLanding,
    /// Start the open-loop emergency descent.
    StartEmergencyLand,
    /// Send the emergency stop to every UAV now.
    EmergencyStop,
    /// Motors off (landing finished).
    MotorsOff,
    /// The process may exit now (quit was requested and the swarm is on the ground).
    Exit,
    /// The event was ignored in this state (for the event log).
    Ignored(Event),
    /// Change a UAV's formation offset ([`OperatorCommand::SetOffset`]).
    SetOffset {
        /// The UAV's index.
        uav: u16,
        /// Offset, mm.
        offset_mm: [i32; 2],
    },
    /// Start a UAV's go-to ([`OperatorCommand::GoTo`]).
    GoTo {
        /// The UAV's index.
        uav: u16,
        /// Target, mm.
        pos_mm: [i32; 3],
        /// Ramp duration, ms.
        duration_ms: u32,
    },
}

/// Capacity of [`Actions`].
pub const MAX_ACTIONS: usize = 16;

/// A fixed-capacity list of actions (no heap). Overflow drops the extra and sets `overflowed`
/// (cannot happen with the transitions defined here: at most 4 actions per step).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Actions {
    buf: [Option<Action>; MAX_ACTIONS],
    len: usize,
    overflowed: bool,
}

impl Actions {
    /// No actions.
    pub const fn new() -> Self {
        Actions {
            buf: [None; MAX_ACTIONS],
            len: 0,
            overflowed: false,
        }
    }

    /// Appends an action.
    pub fn push(&mut self, a: Action) {
        match self.buf.get_mut(self.len) {
            Some(slot) => {
                *slot = Some(a);
                self.len += 1;
            }
            None => self.overflowed = true,
        }
    }

    /// Appends every action of `other`.
    pub fn extend(&mut self, other: &Actions) {
        for a in other.iter() {
            self.push(a);
        }
    }

    /// Number of actions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// No actions.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// True if an action was dropped for lack of room.
    pub fn overflowed(&self) -> bool {
        self.overflowed
    }

    /// The actions in order.
    pub fn iter(&self) -> impl Iterator<Item = Action> + '_ {
        self.buf.iter().take(self.len).filter_map(|a| *a)
    }

    /// True if `a` is in the list.
    pub fn contains(&self, a: Action) -> bool {
        self.iter().any(|x| x == a)
    }
}

impl Default for Actions {
    fn default() -> Self {
        Self::new()
    }
}

/// Timeouts and thresholds of the state machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionParams {
    /// Preflight must report within this.
    pub preflight_timeout: Duration,
    /// TakingOff → Hover after this (the take-off ramp must end before).
    pub takeoff_duration: Duration,
    /// Landing → Idle (motors off) after this (the landing ramp must end before).
    pub landing_duration: Duration,
    /// EmergencyLand → Idle (motors off) after this.
    pub emergency_land_duration: Duration,
    /// This many loop overruns within `overrun_window` trigger Landing.
    pub overrun_limit: u32,
    /// Window for counting overruns.
    pub overrun_window: Duration,
}

/// A mission parameter that failed validation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MissionParamError {
    /// A duration must be nonzero.
    #[error("{0} must be > 0")]
    Zero(&'static str),
}

impl MissionParams {
    /// Checks that every duration and the overrun limit are nonzero.
    pub fn validate(self) -> Result<Self, MissionParamError> {
        for (name, d) in [
            ("preflight_timeout", self.preflight_timeout),
            ("takeoff_duration", self.takeoff_duration),
            ("landing_duration", self.landing_duration),
            ("emergency_land_duration", self.emergency_land_duration),
            ("overrun_window", self.overrun_window),
        ] {
            if d.is_zero() {
                return Err(MissionParamError::Zero(name));
            }
        }
        if self.overrun_limit == 0 {
            return Err(MissionParamError::Zero("overrun_limit"));
        }
        Ok(self)
    }
}

impl Default for MissionParams {
    /// Preflight 5 s, take-off 3.5 s (ramp ends at 3.0 s), landing 4 s (3 s ramp + 1 s on the
    /// ground), emergency land 3 s, 3 overruns within 1 s.
    fn default() -> Self {
        MissionParams {
            preflight_timeout: Duration::from_secs(5),
            takeoff_duration: Duration::from_millis(3500),
            landing_duration: Duration::from_secs(4),
            emergency_land_duration: Duration::from_secs(3),
            overrun_limit: 3,
            overrun_window: Duration::from_secs(1),
        }
    }
}

/// Faults currently known to the machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Faults {
    /// Some link is lost.
    pub link_lost: bool,
    /// Some UAV's mocap is stale.
    pub mocap_stale: bool,
    /// Some battery is low (latched until Idle).
    pub battery_low: bool,
}

impl Faults {
    /// Any fault.
    pub fn any(self) -> bool {
        self.link_lost || self.mocap_stale || self.battery_low
    }
}

/// The state machine.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    params: MissionParams,
    state: MissionState,
    entered_at: Instant,
    quit_pending: bool,
    faults: Faults,
    overrun_count: u32,
    overrun_window_start: Instant,
}

impl Mission {
    /// A machine in Idle at `now`.
    pub fn new(params: MissionParams, now: Instant) -> Self {
        Mission {
            params,
            state: MissionState::Idle,
            entered_at: now,
            quit_pending: false,
            faults: Faults::default(),
            overrun_count: 0,
            overrun_window_start: now,
        }
    }

    /// The current state.
    pub fn state(&self) -> MissionState {
        self.state
    }

    /// When the current state was entered.
    pub fn entered_at(&self) -> Instant {
        self.entered_at
    }

    /// Known faults.
    pub fn faults(&self) -> Faults {
        self.faults
    }

    /// Quit requested and not yet on the ground.
    pub fn quit_pending(&self) -> bool {
        self.quit_pending
    }

    /// The parameters.
    pub fn params(&self) -> &MissionParams {
        &self.params
    }

    fn go(&mut self, now: Instant, to: MissionState, acts: &mut Actions) {
        self.state = to;
        self.entered_at = now;
        match to {
            MissionState::Idle => {
                self.faults.battery_low = false;
                if self.quit_pending {
                    self.quit_pending = false;
                    acts.push(Action::Exit);
                }
            }
            MissionState::Preflight => acts.push(Action::RunPreflight),
            MissionState::TakingOff => acts.push(Action::StartTakeoff),
            MissionState::Hover => acts.push(Action::HoldPosition),
            MissionState::WaypointTracking => {}
            MissionState::Consensus => acts.push(Action::ResetTrust),
            MissionState::Landing => acts.push(Action::StartLanding),
            MissionState::EmergencyLand => acts.push(Action::StartEmergencyLand),
            MissionState::Killed => acts.push(Action::EmergencyStop),
        }
    }

    fn timeouts(&mut self, now: Instant, acts: &mut Actions) {
        let in_state = now - self.entered_at;
        let p = self.params;
        match self.state {
            MissionState::Preflight if in_state >= p.preflight_timeout => {
                acts.push(Action::PreflightFailed(PreflightFailure::Timeout));
                self.go(now, MissionState::Idle, acts);
            }
            MissionState::TakingOff if in_state >= p.takeoff_duration => {
                self.go(now, MissionState::Hover, acts);
            }
            MissionState::Landing if in_state >= p.landing_duration => {
                acts.push(Action::MotorsOff);
                self.go(now, MissionState::Idle, acts);
            }
            MissionState::EmergencyLand if in_state >= p.emergency_land_duration => {
                acts.push(Action::MotorsOff);
                self.go(now, MissionState::Idle, acts);
            }
            _ => {}
        }
    }

    /// Handles a fault that requires landing, by state.
    fn fault(&mut self, now: Instant, ev: Event, acts: &mut Actions) {
        match self.state {
            MissionState::Preflight => {
                acts.push(Action::PreflightFailed(
                    PreflightFailure::FaultDuringPreflight,
                ));
                self.go(now, MissionState::Idle, acts);
            }
            s if s.is_airborne_controlled() => self.go(now, MissionState::Landing, acts),
            _ => acts.push(Action::Ignored(ev)),
        }
    }

    /// One step: evaluates the timeouts at `now`, then applies `event`. Returns the new state and
    /// the actions, in order.
    pub fn step(&mut self, now: Instant, event: Event) -> (MissionState, Actions) {
        let mut acts = Actions::new();
        self.timeouts(now, &mut acts);
        // Fault flags are tracked in every state (also Killed), so preflight sees them later.
        match event {
            Event::LinkLost => self.faults.link_lost = true,
            Event::LinkRestored => self.faults.link_lost = false,
            Event::MocapStale => self.faults.mocap_stale = true,
            Event::MocapFresh => self.faults.mocap_stale = false,
            Event::BatteryLow => self.faults.battery_low = true,
            _ => {}
        }
        use MissionState as S;
        use OperatorCommand as Op;
        match event {
            // The station carries out a one-UAV landing; the mission state is the swarm's.
            Event::Tick | Event::Operator(Op::Acknowledge | Op::LandUav { .. }) => {}
            Event::Operator(Op::Kill) => {
                if self.state == S::Killed {
                    // Repeat the stop: cheap, and a lost packet is possible.
                    acts.push(Action::EmergencyStop);
                } else {
                    self.go(now, S::Killed, &mut acts);
                }
            }
            Event::Operator(Op::Reset) => match self.state {
                S::Killed => self.go(now, S::Idle, &mut acts),
                _ => acts.push(Action::Ignored(event)),
            },
            _ if self.state == S::Killed => match event {
                Event::Operator(Op::Quit) => acts.push(Action::Exit),
                _ => acts.push(Action::Ignored(event)),
            },
            Event::Operator(Op::TakeOff) => match self.state {
                S::Idle if !self.quit_pending => {
                    self.overrun_count = 0;
                    self.go(now, S::Preflight, &mut acts)
                }
                _ => acts.push(Action::Ignored(event)),
            },
            Event::PreflightPassed => match self.state {
                S::Preflight if !self.faults.any() => self.go(now, S::TakingOff, &mut acts),
                S::Preflight => {
                    acts.push(Action::PreflightFailed(
                        PreflightFailure::FaultDuringPreflight,
                    ));
                    self.go(now, S::Idle, &mut acts);
                }
                _ => acts.push(Action::Ignored(event)),
            },
            Event::PreflightFailed(why) => match self.state {
                S::Preflight => {
                    acts.push(Action::PreflightFailed(why));
                    self.go(now, S::Idle, &mut acts);
                }
                _ => acts.push(Action::Ignored(event)),
            },
            // In any state but Killed (handled above): the slots move with the next tick.
            Event::Operator(Op::SetOffset { uav, offset_mm }) => {
                acts.push(Action::SetOffset { uav, offset_mm })
            }
            Event::Operator(Op::GoTo {
                uav,
                pos_mm,
                duration_ms,
            }) => match self.state {
                S::Hover | S::WaypointTracking | S::Consensus => acts.push(Action::GoTo {
                    uav,
                    pos_mm,
                    duration_ms,
                }),
                _ => acts.push(Action::Ignored(event)),
            },
            Event::Operator(Op::SwitchTask(task)) => {
                let to = match task {
                    Task::Waypoint => S::WaypointTracking,
                    Task::Consensus => S::Consensus,
                };
                match self.state {
                    S::Hover | S::WaypointTracking | S::Consensus if self.state != to => {
                        self.go(now, to, &mut acts)
                    }
                    _ => acts.push(Action::Ignored(event)),
                }
            }
            Event::Operator(Op::Land) => match self.state {
                s if s.is_airborne_controlled() => self.go(now, S::Landing, &mut acts),
                S::Preflight => {
                    acts.push(Action::PreflightFailed(
                        PreflightFailure::FaultDuringPreflight,
                    ));
                    self.go(now, S::Idle, &mut acts);
                }
                _ => acts.push(Action::Ignored(event)),
            },
            Event::Operator(Op::EmergencyLand) => match self.state {
                s if s.is_airborne_controlled() || s == S::Landing => {
                    self.go(now, S::EmergencyLand, &mut acts)
                }
                _ => acts.push(Action::Ignored(event)),
            },
            Event::Operator(Op::Quit) => match self.state {
                S::Idle => acts.push(Action::Exit),
                S::Preflight => {
                    self.quit_pending = true;
                    self.go(now, S::Idle, &mut acts);
                }
                s if s.is_airborne_controlled() => {
                    self.quit_pending = true;
                    self.go(now, S::Landing, &mut acts);
                }
                _ => self.quit_pending = true, // Landing / EmergencyLand: exit on reaching Idle.
            },
            Event::LinkLost | Event::MocapStale | Event::BatteryLow => {
                self.fault(now, event, &mut acts)
            }
            Event::LinkRestored | Event::MocapFresh => {}
            Event::Landed => {
                if self.state == S::Landing {
                    acts.push(Action::MotorsOff);
                    self.go(now, S::Idle, &mut acts);
                }
            }
            Event::LoopOverrun => {
                if now - self.overrun_window_start > self.params.overrun_window {
                    self.overrun_window_start = now;
                    self.overrun_count = 0;
                }
                self.overrun_count = self.overrun_count.saturating_add(1);
                if self.overrun_count >= self.params.overrun_limit {
                    self.overrun_count = 0;
                    self.fault(now, event, &mut acts);
                }
            }
        }
        (self.state, acts)
    }
}
