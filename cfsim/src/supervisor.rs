//! The supervisor of firmware ≥ 2023.06 (`supervisor.c`, `supervisor_state_machine.c`): its
//! states, the condition bits it samples at 25 Hz, the per-release transition tables, the
//! actions after a transition (auto-arm, disarm, arming/landing timestamps), the motors-allowed
//! rule and the `supervisor.info` bitfield. It does not own the setpoint (see `firmware.rs`)
//! nor the HL planner (`planner.rs`). Tumble and crash detection are not modelled (the
//! airframe never reports a tumble), so `Crashed` and the tumbled bit never occur.
//!
//! Sources: `bitcraze/crazyflie-firmware` at tags 2023.06 (7d40b54) and 2025.12 (2c63913,
//! identical state machine in 2026.04 992fe7c); line numbers are those of the tags.

use crate::profile::{FirmwareProfile, StateTable};
use flocktime::{Duration, Instant};

/// Supervisor states, in the firmware's order (`supervisorState_t`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SupervisorState {
    /// Before the first supervisor tick after boot.
    NotInitialized,
    /// Pre-flight checks not passed (also the state after Reset).
    PreFlChecksNotPassed,
    /// Pre-flight checks passed: arming is possible (auto-armed builds arm here).
    PreFlChecksPassed,
    /// Armed; motors may run.
    ReadyToFly,
    /// Motors above idle thrust within the last 2 s.
    Flying,
    /// Was flying, thrust at idle for 2 s (≥ 2024.10: motors may still run for 3 s).
    Landed,
    /// Passed through on the way back to pre-flight checks (disarms).
    Reset,
    /// Setpoint older than 500 ms while flying: roll/pitch levelled, z mode kept.
    WarningLevelOut,
    /// Motors cut; becomes Locked at the next supervisor tick.
    ExceptFreeFall,
    /// Terminal: motors stopped, HL blocked, a reboot is needed.
    Locked,
    /// Tumbled while flying (not reached in the emulation: no tumble model).
    Crashed,
}

impl SupervisorState {
    /// The firmware's state name (`stateNames`, @2025.12:supervisor_state_machine.c ~l.39-51).
    pub fn name(self) -> &'static str {
        match self {
            Self::NotInitialized => "Not initialized",
            Self::PreFlChecksNotPassed => "Pre-flight checks not passed",
            Self::PreFlChecksPassed => "Pre-flight checks passed",
            Self::ReadyToFly => "Ready to fly",
            Self::Flying => "Flying",
            Self::Landed => "Landed",
            Self::Reset => "Reset",
            Self::WarningLevelOut => "Warning, level out",
            Self::ExceptFreeFall => "Exception, free fall",
            Self::Locked => "Locked",
            Self::Crashed => "Crashed",
        }
    }
}

/// Supervisor tick period: `RATE_SUPERVISOR` = 25 Hz of the 1 kHz stabilizer loop
/// (@2025.12:src/modules/interface/stabilizer_types.h ~l.373; `RATE_DO_EXECUTE`).
pub const SUPERVISOR_PERIOD_STEPS: u64 = 40;
/// `IS_FLYING_HYSTERESIS_THRESHOLD` (@2025.12:supervisor.c ~l.55).
pub const IS_FLYING_HYSTERESIS: Duration = Duration::from_millis(2000);
/// `COMMANDER_WDT_TIMEOUT_STABILIZE` (@2025.12:supervisor.c ~l.57).
pub const WDT_LEVEL_OUT: Duration = Duration::from_millis(500);
/// `COMMANDER_WDT_TIMEOUT_SHUTDOWN` (@2025.12:supervisor.c ~l.58).
pub const WDT_SHUTDOWN: Duration = Duration::from_millis(2000);
/// `DEFAULT_EMERGENCY_STOP_WATCHDOG_TIMEOUT` (@2025.12:supervisor.c ~l.52).
pub const ESTOP_WDT_TIMEOUT: Duration = Duration::from_millis(1000);

/// The condition bits of one supervisor tick (`updateAndPopulateConditions`,
/// @2023.06:supervisor.c ~l.244-282, @2025.12 ~l.319-372).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Conditions {
    pub armed: bool,
    pub is_flying: bool,
    pub wdt_warning: bool,
    pub wdt_timeout: bool,
    pub emergency_stop: bool,
    pub preflight_timeout: bool,
    pub landing_timeout: bool,
}

/// What the supervisor does to the setpoint after its update (`supervisorOverrideSetpoint`,
/// @2023.06:supervisor.c ~l.334-360, @2025.12 ~l.443-471).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Override {
    /// Ready to fly, flying (and landed ≥ 2024.10): untouched.
    None,
    /// Warning, level out: x/y disabled, roll/pitch 0, yaw rate 0, the z mode kept.
    LevelOut,
    /// Every other state: the null setpoint.
    Null,
}

/// One transition's outcome, first match wins, as the firmware's `findTransition` walks the
/// state's list in order.
fn next_state(table: StateTable, s: SupervisorState, c: &Conditions) -> SupervisorState {
    use SupervisorState as S;
    // Tumble is never set (see the module doc), so the tumble triggers and blockers drop out.
    match (table, s) {
        (StateTable::None, s) => s,
        (_, S::NotInitialized) => S::PreFlChecksNotPassed,
        (_, S::PreFlChecksNotPassed) if c.emergency_stop => S::ExceptFreeFall,
        (_, S::PreFlChecksNotPassed) => S::PreFlChecksPassed,
        (_, S::PreFlChecksPassed) if c.emergency_stop => S::ExceptFreeFall,
        (_, S::PreFlChecksPassed) if c.armed => S::ReadyToFly,
        (_, S::PreFlChecksPassed) => s,
        (_, S::ReadyToFly) if c.emergency_stop => S::ExceptFreeFall,
        // @2023.06 ~l.141-149: tumbled, or not armed. @2025.12 ~l.139-147: + pre-flight timeout.
        (_, S::ReadyToFly) if !c.armed || c.preflight_timeout => S::PreFlChecksNotPassed,
        (_, S::ReadyToFly) if c.is_flying => S::Flying,
        (_, S::ReadyToFly) => s,
        // @2023.06 ~l.161-189: timeout, tumble, e-stop or *not armed* → free fall; warning →
        // level out; not flying → landed.
        (StateTable::V2023_06, S::Flying) if c.wdt_timeout || c.emergency_stop || !c.armed => {
            S::ExceptFreeFall
        }
        // @2025.12 ~l.159-205: timeout or e-stop → free fall; tumble → crashed; not armed →
        // reset (disarming in flight, commit 6e1dc30); warning → level out; not flying → landed.
        (StateTable::V2025, S::Flying) if c.wdt_timeout || c.emergency_stop => S::ExceptFreeFall,
        (StateTable::V2025, S::Flying) if !c.armed => S::Reset,
        (_, S::Flying) if c.wdt_warning => S::WarningLevelOut,
        (_, S::Flying) if !c.is_flying => S::Landed,
        (_, S::Flying) => s,
        // @2023.06 ~l.191-199: always reset.
        (StateTable::V2023_06, S::Landed) => S::Reset,
        // @2025.12 ~l.207-226: landing timeout or not armed → reset; flying again → flying.
        (StateTable::V2025, S::Landed) if c.landing_timeout || !c.armed => S::Reset,
        (StateTable::V2025, S::Landed) if c.is_flying => S::Flying,
        (StateTable::V2025, S::Landed) => s,
        (_, S::Reset) => S::PreFlChecksNotPassed,
        // @2023.06 ~l.211-230 (+ not armed → free fall), @2025.12 ~l.238-257. Level-out has no
        // exit to Landed: only fresh setpoints (back to flying) or the 2 s timeout.
        (StateTable::V2023_06, S::WarningLevelOut)
            if c.wdt_timeout || c.emergency_stop || !c.armed =>
        {
            S::ExceptFreeFall
        }
        (StateTable::V2025, S::WarningLevelOut) if c.wdt_timeout || c.emergency_stop => {
            S::ExceptFreeFall
        }
        (_, S::WarningLevelOut) if !c.wdt_warning && !c.wdt_timeout => S::Flying,
        (_, S::WarningLevelOut) => s,
        (_, S::ExceptFreeFall) => S::Locked,
        (_, S::Locked) => S::Locked,
        // @2025.12 ~l.280-299: leaves only on recovery (not modelled) or e-stop.
        (_, S::Crashed) if c.emergency_stop => S::Locked,
        (_, S::Crashed) => s,
    }
}

/// The supervisor's memory (`SupervisorMem_t`).
#[derive(Debug, Clone)]
pub(crate) struct Supervisor {
    profile: FirmwareProfile,
    state: SupervisorState,
    armed: bool,
    latest_thrust: Option<Instant>,
    latest_arming: Option<Instant>,
    latest_landing: Option<Instant>,
    conditions: Conditions,
}

impl Supervisor {
    pub fn new(profile: FirmwareProfile) -> Self {
        Supervisor {
            profile,
            state: SupervisorState::NotInitialized,
            armed: false,
            latest_thrust: None,
            latest_arming: None,
            latest_landing: None,
            conditions: Conditions::default(),
        }
    }

    pub fn state(&self) -> SupervisorState {
        self.state
    }

    pub fn is_armed(&self) -> bool {
        self.armed
    }

    /// `supervisorCanArm`: only in pre-flight checks passed (@2025.12:supervisor.c ~l.115-117).
    pub fn can_arm(&self) -> bool {
        self.state == SupervisorState::PreFlChecksPassed
    }

    fn auto_arming(&self) -> bool {
        !self.profile.requires_arming()
    }

    /// `supervisorRequestArming` (@2023.06:supervisor.c ~l.114-125, @2025.12 ~l.172-183):
    /// asking for the current state succeeds; arming needs pre-flight checks passed.
    pub fn request_arming(&mut self, arm: bool) -> bool {
        if arm == self.armed {
            return true;
        }
        if arm && !self.can_arm() {
            return false;
        }
        self.armed = arm;
        true
    }

    /// `supervisorAreMotorsAllowedToRun` (@2023.06 ~l.362-367, @2025.12 ~l.473-479).
    pub fn motors_allowed(&self) -> bool {
        use SupervisorState as S;
        match self.state {
            S::ReadyToFly | S::Flying | S::WarningLevelOut => true,
            S::Landed => self.profile.motors_allowed_when_landed(),
            _ => false,
        }
    }

    pub fn override_kind(&self) -> Override {
        use SupervisorState as S;
        match self.state {
            S::ReadyToFly | S::Flying => Override::None,
            S::Landed if self.profile.motors_allowed_when_landed() => Override::None,
            S::WarningLevelOut => Override::LevelOut,
            _ => Override::Null,
        }
    }

    /// Flying = any motor above idle thrust within the last 2 s (`isFlyingCheck`,
    /// @2025.12:supervisor.c ~l.188-211).
    fn is_flying_check(&mut self, now: Instant, motor_thrust_pwm: f64) -> bool {
        if motor_thrust_pwm > self.profile.idle_thrust_pwm() {
            self.latest_thrust = Some(now);
        }
        self.latest_thrust
            .is_some_and(|t| now.saturating_duration_since(t) < IS_FLYING_HYSTERESIS)
    }

    /// One supervisor tick (`supervisorUpdate`). `setpoint_age` is the age of the setpoint the
    /// stabilizer just read; `emergency_stop` is the OR of the e-stop sources. Returns the
    /// transition taken, if any.
    pub fn update(
        &mut self,
        now: Instant,
        motor_thrust_pwm: f64,
        setpoint_age: Duration,
        emergency_stop: bool,
    ) -> Option<(SupervisorState, SupervisorState)> {
        let since = |t: Option<Instant>| t.map(|t| now.saturating_duration_since(t));
        let c = Conditions {
            armed: self.armed,
            is_flying: self.is_flying_check(now, motor_thrust_pwm),
            wdt_warning: setpoint_age > WDT_LEVEL_OUT,
            wdt_timeout: setpoint_age > WDT_SHUTDOWN,
            emergency_stop,
            // @2025.12:supervisor.c ~l.139-146: only in ReadyToFly, since the arming time.
            preflight_timeout: self.state == SupervisorState::ReadyToFly
                && self
                    .profile
                    .preflight_timeout()
                    .zip(since(self.latest_arming))
                    .is_some_and(|(limit, t)| t > limit),
            // ~l.148-155: since the last entry to Landed (never cleared).
            landing_timeout: self
                .profile
                .landing_timeout()
                .zip(since(self.latest_landing))
                .is_some_and(|(limit, t)| t > limit),
        };
        self.conditions = c;
        let new = next_state(self.profile.state_table(), self.state, &c);
        if new == self.state {
            return None;
        }
        let prev = self.state;
        self.state = new;
        self.post_transition(now);
        Some((prev, new))
    }

    /// The conditions of the last tick.
    pub fn conditions(&self) -> &Conditions {
        &self.conditions
    }

    /// `postTransitionActions` (@2023.06:supervisor.c ~l.214-242, @2025.12 ~l.272-315).
    fn post_transition(&mut self, now: Instant) {
        use SupervisorState as S;
        let s = self.state;
        if s == S::ReadyToFly {
            self.latest_arming = Some(now);
        }
        if s == S::Landed {
            self.latest_landing = Some(now);
        }
        let keeps_arming = match s {
            S::ReadyToFly | S::Flying | S::WarningLevelOut => true,
            S::Landed => self.profile.motors_allowed_when_landed(),
            _ => false,
        };
        if !keeps_arming {
            self.request_arming(false);
        }
        if self.auto_arming() && s == S::PreFlChecksPassed {
            self.request_arming(true);
        }
    }

    /// `supervisor.info` without the HL bits (`updateLogData`, @2025.12:supervisor.c
    /// ~l.374-406): 0 can be armed, 1 armed, 2 auto-arm, 3 can fly, 4 flying, 6 locked.
    pub fn info_bits(&self) -> u16 {
        use SupervisorState as S;
        let mut b = 0u16;
        if self.can_arm() {
            b |= 1 << 0;
        }
        if self.armed {
            b |= 1 << 1;
        }
        if self.auto_arming() {
            b |= 1 << 2;
        }
        if self.motors_allowed() {
            b |= 1 << 3;
        }
        if matches!(self.state, S::Flying | S::WarningLevelOut) {
            b |= 1 << 4;
        }
        if self.state == S::Locked {
            b |= 1 << 6;
        }
        b & self.profile.info_bits_mask()
    }
}
