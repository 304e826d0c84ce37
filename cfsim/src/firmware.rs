//! The emulated Crazyflie's flight firmware (the STM32 side), per [`FirmwareProfile`], reduced
//! to what flockd depends on: the commander (setpoint priorities, the setpoint it holds and its
//! age), the legacy RPYT thrust lock, the setpoint watchdog (in `commander.c` for 2023.02, in
//! the supervisor from 2023.06), the e-stop sources, and the 1 kHz stabilizer loop that ties
//! the HL planner ([`crate::planner`]), the supervisor ([`crate::supervisor`]) and an onboard
//! position controller together. Release facts are in [`crate::profile`]; CRTP decoding,
//! params, logs and the radio link live elsewhere (`services.rs`, the radio crate).
//!
//! Sources, `bitcraze/crazyflie-firmware` at the profile's tag: `src/modules/src/stabilizer.c`
//! (loop order, @2026.04 ~l.323-357, @2023.02 ~l.284-313), `commander.c`,
//! `crtp_commander_rpyt.c`, `crtp_commander.c`, `crtp_localization_service.c`,
//! `crtp_supervisor.c`. The onboard state estimate is the true state while external positions
//! arrive and drifts once they stop ([`crate::estimator`]); the PID
//! controllers are a cascaded position → attitude/thrust law of our own. Attitude inputs use
//! the firmware meaning (see `plant.rs`): +roll accelerates toward −y, +pitch toward −x, yaw
//! rate counter-clockwise.

pub use crate::controller::Setpoint;
use crate::controller::{with_idle, Controller};
pub use crate::planner::PlannerState;
use crate::planner::{HlMove, Planner, HL_PERIOD_STEPS};
pub use crate::planner::{EBUSY, PLAN_REFUSED};
use crate::plant::{AirframeState, MotorCommand};
pub use crate::profile::FirmwareProfile;
use crate::supervisor::{Override, Supervisor, SUPERVISOR_PERIOD_STEPS};
pub use crate::supervisor::{SupervisorState, ESTOP_WDT_TIMEOUT, WDT_LEVEL_OUT, WDT_SHUTDOWN};
use flocktime::Instant;
use nalgebra::Vector3;

/// 2023.02's e-stop watchdog, in stabilizer ticks: `DEFAULT_EMERGENCY_STOP_TIMEOUT` =
/// `1 * RATE_MAIN_LOOP` (@2023.02:src/modules/src/crtp_localization_service.c ~l.62).
const LEGACY_ESTOP_TIMEOUT_TICKS: i32 = 1000;
/// 2023.02 `isFlyingCheck`: the summed motor ratios above 1000 (@2023.02:supervisor.c ~l.40,
/// 80-88); the emulation has one collective thrust for four motors.
const LEGACY_FLIGHT_THRESHOLD_PWM: f64 = 1000.0 / 4.0;
/// RPYT thrust below this is 0 (`MIN_THRUST`), above `MAX_THRUST` capped
/// (@2026.04:src/modules/src/crtp_commander_rpyt.c ~l.45-46, 132-139).
const MIN_THRUST: u16 = 1000;
const MAX_THRUST: u16 = 60_000;

/// Commander priority of the active setpoint source (`commander.h`: DISABLE 0, LOWEST =
/// HIGHLEVEL 1, CRTP 2; @2023.02:src/modules/interface/commander.h ~l.38-44).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Priority {
    /// Boot (and, in 2023.02, after every 500 ms without a setpoint).
    Disable,
    /// High-level commander (also what notify-setpoint-stop relaxes to).
    HighLevel,
    /// Low-level CRTP setpoints (ports 3 and 7).
    Crtp,
}

/// A decoded uplink command, in physical units and firmware meaning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FirmwareInput {
    /// Legacy RPYT setpoint (port 3). `yaw_rate_dps` counter-clockwise positive.
    Rpyt {
        /// Roll, deg.
        roll_deg: f64,
        /// Pitch, deg.
        pitch_deg: f64,
        /// Yaw rate, deg/s.
        yaw_rate_dps: f64,
        /// Raw thrust 0..=65535.
        thrust_raw: u16,
    },
    /// Generic "stop" setpoint, or a setpoint type this release does not know (decoded to all
    /// zeros): motors off at CRTP priority.
    Stop,
    /// Absolute position setpoint (world, m; yaw deg).
    Position {
        /// Position, m.
        pos_m: Vector3<f64>,
        /// Yaw, deg.
        yaw_deg: f64,
    },
    /// World-frame velocity setpoint.
    VelocityWorld {
        /// Velocity, m/s.
        vel_mps: Vector3<f64>,
        /// Yaw rate, deg/s counter-clockwise.
        yaw_rate_dps: f64,
    },
    /// Relax the priority to the high-level commander (port 7 ch 1).
    NotifySetpointStop,
    /// HL take-off to an absolute height.
    Takeoff {
        /// Group mask (0 = all).
        group_mask: u8,
        /// Height, m.
        height_m: f64,
        /// Yaw to reach, rad, or `None` to keep the current yaw.
        yaw_rad: Option<f64>,
        /// Duration, s.
        duration_s: f64,
    },
    /// HL land to an absolute height.
    Land {
        /// Group mask (0 = all).
        group_mask: u8,
        /// Height, m.
        height_m: f64,
        /// Yaw to reach, rad, or `None`.
        yaw_rad: Option<f64>,
        /// Duration, s.
        duration_s: f64,
    },
    /// HL go-to.
    GoTo {
        /// Group mask (0 = all).
        group_mask: u8,
        /// Relative to the current position.
        relative: bool,
        /// Target, m.
        pos_m: Vector3<f64>,
        /// Yaw, rad.
        yaw_rad: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// HL stop: planner idle, motors off.
    HlStop {
        /// Group mask (0 = all).
        group_mask: u8,
    },
    /// Set the HL group mask.
    SetGroupMask(u8),
    /// Emergency-stop request (localization type 3, or supervisor cmd 3 on protocol 12).
    EmergencyStop,
    /// Feed (and arm) the emergency-stop watchdog.
    EmergencyStopWatchdog,
    /// Param `stabilizer.stop` written.
    ParamStop(bool),
    /// External position measurement (m).
    ExtPos(Vector3<f64>),
    /// Param `stabilizer.estimator` written (2 = Kalman).
    SetEstimator(u8),
}

/// Result of an HL command: 0 ok, or an errno / planner code.
pub type HlResult = u8;

/// Tunables of the emulated firmware.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirmwareParams {
    /// Hover PWM the onboard controller assumes (calibrated value for the airframe).
    pub hover_pwm: f64,
    /// The CF's HL group mask at boot. A real Crazyflie boots with 0 (a zero-initialised
    /// static, `crtp_commander_high_level.c` ~l.99 at every tag), so only group-0 commands
    /// reach it until the mask is set.
    pub group_mask: u8,
    /// Onboard position controller natural frequency, rad/s.
    pub pos_omega: f64,
    /// The onboard estimate's acceleration error once external positions stop, m/s²
    /// (`crate::estimator`; default none, the world sets `default_drift_mps2`).
    pub drift_mps2: Vector3<f64>,
}

impl Default for FirmwareParams {
    fn default() -> Self {
        FirmwareParams {
            hover_pwm: 40_000.0,
            group_mask: 0,
            pos_omega: 2.0,
            // No drift unless asked (firmware-logic tests); the simulated world gives every
            // Crazyflie its own (`estimator::default_drift_mps2`).
            drift_mps2: Vector3::zeros(),
        }
    }
}

/// The emulated flight firmware of one Crazyflie.
#[derive(Debug, Clone)]
pub struct Firmware {
    params: FirmwareParams,
    profile: FirmwareProfile,
    /// `stabilizerStep`, starting at 1 (@2026.04:stabilizer.c ~l.306).
    step: u64,
    priority: Priority,
    setpoint: Setpoint,
    setpoint_at: Option<Instant>,
    thrust_locked: bool,
    planner: Planner,
    supervisor: Supervisor,
    /// The latched e-stop request (`isEmergencyStopRequested`, localization or supervisor port).
    estop_requested: bool,
    estop_wdt_last: Option<Instant>,
    param_stop: bool,
    /// 2023.02: the stabilizer's `emergencyStop` flag and its watchdog counter.
    legacy_estop: bool,
    legacy_estop_ticks: i32,
    legacy_level_out: bool,
    last_output: MotorCommand,
    last_ext_pos_m: Option<(Instant, Vector3<f64>)>,
    /// `stabilizer.estimator` is 2 (Kalman): external positions are fused.
    kalman: bool,
    /// The first stabilizer step (the estimate's origin when no external position was fused).
    boot_at: Option<Instant>,
    lock_reason: Option<&'static str>,
}

impl Firmware {
    /// A freshly booted firmware of the newest brushed release.
    pub fn new(params: FirmwareParams) -> Self {
        Self::with_profile(params, FirmwareProfile::default())
    }

    /// A freshly booted firmware of `profile`: thrust locked (`thrustLocked = true`,
    /// crtp_commander_rpyt.c ~l.76), priority DISABLE, planner idle, supervisor not initialised.
    pub fn with_profile(params: FirmwareParams, profile: FirmwareProfile) -> Self {
        Firmware {
            params,
            profile,
            step: 0,
            priority: Priority::Disable,
            setpoint: Setpoint::Null,
            setpoint_at: None,
            thrust_locked: true,
            planner: Planner::new(
                params.group_mask,
                profile.hl_blocks_when_motors_not_allowed(),
            ),
            supervisor: Supervisor::new(profile),
            estop_requested: false,
            estop_wdt_last: None,
            param_stop: false,
            legacy_estop: false,
            legacy_estop_ticks: -1,
            legacy_level_out: false,
            last_output: MotorCommand::default(),
            last_ext_pos_m: None,
            kalman: false,
            boot_at: None,
            lock_reason: None,
        }
    }

    /// The onboard estimate at `now` (`crate::estimator`): what the HL planner and the position
    /// controller fly by.
    pub fn estimate(&self, now: Instant, truth: &AirframeState) -> AirframeState {
        // No external position fused yet (complementary filter, or none sent): the estimate
        // has had no position reference since boot.
        let fused = self.last_ext_pos_m.filter(|_| self.kalman);
        let since = fused.map(|(t, _)| t).or(self.boot_at);
        crate::estimator::estimate(now, truth, since, self.params.drift_mps2)
    }

    fn controller(&self) -> Controller {
        Controller {
            hover_pwm: self.params.hover_pwm,
            pos_omega: self.params.pos_omega,
        }
    }

    /// The release this firmware reproduces.
    pub fn profile(&self) -> FirmwareProfile {
        self.profile
    }

    /// The supervisor state. 2023.02 has no state machine: there it is a projection (Flying
    /// while the motors sum above its flight threshold, WarningLevelOut while the commander
    /// levels out, ReadyToFly otherwise; never Locked).
    pub fn supervisor_state(&self) -> SupervisorState {
        if self.profile.has_supervisor_state_machine() {
            return self.supervisor.state();
        }
        if self.legacy_level_out && self.legacy_flying() {
            SupervisorState::WarningLevelOut
        } else if self.legacy_flying() {
            SupervisorState::Flying
        } else {
            SupervisorState::ReadyToFly
        }
    }

    fn legacy_flying(&self) -> bool {
        self.last_output.thrust_pwm > LEGACY_FLIGHT_THRESHOLD_PWM
    }

    /// Why the firmware locked, if it did.
    pub fn lock_reason(&self) -> Option<&'static str> {
        self.lock_reason
    }

    /// True while an emergency stop holds the motors: Locked by an e-stop (≥ 2023.06, until
    /// reboot) or the stabilizer's `emergencyStop` flag (2023.02, which a watchdog packet or
    /// `stabilizer.stop = 0` clears again: @2023.02:stabilizer.c ~l.340-354).
    pub fn emergency_stopped(&self) -> bool {
        if self.profile.has_supervisor_state_machine() {
            self.supervisor.state() == SupervisorState::Locked
                && self.lock_reason.is_some_and(|r| r.starts_with("emergency"))
        } else {
            self.legacy_estop
        }
    }

    /// True until a zero-thrust legacy setpoint has been received (and again, in 2023.02,
    /// after a setpoint pause that dropped the priority to DISABLE).
    pub fn thrust_locked(&self) -> bool {
        self.thrust_locked
    }

    /// The active commander priority.
    pub fn priority(&self) -> Priority {
        self.priority
    }

    /// The HL planner's state.
    pub fn planner_state(&self) -> PlannerState {
        self.planner.state()
    }

    /// The HL group mask.
    pub fn group_mask(&self) -> u8 {
        self.planner.group_mask()
    }

    /// The z the HL planner starts a take-off or landing from, m.
    pub fn hl_reference_z_m(&self) -> f64 {
        self.planner.reference_z_m()
    }

    /// Armed? (2023.02: `systemIsArmed`, true from boot, @2023.02:system.c ~l.80-88.)
    pub fn is_armed(&self) -> bool {
        !self.profile.has_supervisor_state_machine() || self.supervisor.is_armed()
    }

    /// The motor command of the last `step`.
    pub fn last_output(&self) -> MotorCommand {
        self.last_output
    }

    /// The last external position received, with its arrival time.
    pub fn last_ext_pos(&self) -> Option<(Instant, Vector3<f64>)> {
        self.last_ext_pos_m
    }

    /// May the motors run (`supervisorAreMotorsAllowedToRun`; 2023.02: not e-stopped)?
    pub fn can_fly(&self) -> bool {
        if self.profile.has_supervisor_state_machine() {
            self.supervisor.motors_allowed()
        } else {
            !self.legacy_estop
        }
    }

    /// Is the supervisor in Flying or WarningLevelOut?
    pub fn is_flying(&self) -> bool {
        matches!(
            self.supervisor_state(),
            SupervisorState::Flying | SupervisorState::WarningLevelOut
        )
    }

    /// `supervisor.info` as reported on port 9 and in the log: the supervisor bits plus, from
    /// 2025.09, bit 8 HL active, 9 trajectory finished, 10 HL disabled
    /// (@2025.12:supervisor.c ~l.374-417). 2023.02 has no such variable; it gets the 2023.06
    /// layout of its projected state (can fly, flying, auto-armed).
    pub fn state_bitfield(&self, now: Instant) -> u16 {
        if !self.profile.has_supervisor_state_machine() {
            let mut b = 1 << 1 | 1 << 2;
            if self.can_fly() {
                b |= 1 << 3;
            }
            if self.is_flying() {
                b |= 1 << 4;
            }
            return b;
        }
        let mut b = self.supervisor.info_bits();
        if self.planner.is_active() {
            b |= 1 << 8;
        }
        if self.planner.trajectory_finished(now.as_secs_f64()) {
            b |= 1 << 9;
        }
        if self.planner.state() == PlannerState::Disabled {
            b |= 1 << 10;
        }
        b & self.profile.info_bits_mask()
    }

    /// An arm or disarm request (`supervisorRequestArming`); returns (success, is armed).
    /// 2023.02 has no arming: (false, true).
    pub fn request_arming(&mut self, arm: bool) -> (bool, bool) {
        if !self.profile.has_supervisor_state_machine() {
            return (false, true);
        }
        let ok = self.supervisor.request_arming(arm);
        (ok, self.supervisor.is_armed())
    }

    /// A crash-recovery request (`supervisorRequestCrashRecovery(true)`): without a crash model
    /// it always succeeds and the CF is not crashed; it never unlocks a lock.
    pub fn request_recovery(&mut self) -> (bool, bool) {
        (true, true)
    }

    /// `commanderSetSetpoint` (@2025.12:commander.c ~l.74-91): accepted at or above the active
    /// priority, stamped now; above HL it disables (≤ 2023.06) or stops (≥ 2023.07) the planner.
    fn set_setpoint(&mut self, now: Instant, sp: Setpoint, prio: Priority) {
        if prio < self.priority {
            return;
        }
        self.setpoint = sp;
        self.setpoint_at = Some(now);
        self.priority = prio;
        if prio > Priority::HighLevel {
            if self.profile.low_level_disables_planner() {
                self.planner.disable();
            } else {
                self.planner.stop();
            }
        }
    }

    /// Handle one decoded uplink command. Returns the HL result code for HL commands.
    pub fn handle(
        &mut self,
        now: Instant,
        input: &FirmwareInput,
        truth: &AirframeState,
    ) -> Option<HlResult> {
        let t_s = now.as_secs_f64();
        match *input {
            FirmwareInput::Rpyt {
                roll_deg,
                pitch_deg,
                yaw_rate_dps,
                thrust_raw,
            } => {
                // crtpCommanderRpytDecodeSetpoint (@2026.04 ~l.125-139, same in @2023.02): the
                // lock re-engages whenever the active priority is DISABLE.
                if self.priority == Priority::Disable {
                    self.thrust_locked = true;
                }
                if thrust_raw == 0 {
                    self.thrust_locked = false;
                }
                let thrust_pwm = if self.thrust_locked || thrust_raw < MIN_THRUST {
                    0.0
                } else {
                    f64::from(thrust_raw.min(MAX_THRUST))
                };
                let sp = Setpoint::Attitude {
                    roll_deg,
                    pitch_deg,
                    yaw_rate_dps,
                    thrust_pwm,
                };
                self.set_setpoint(now, sp, Priority::Crtp);
                None
            }
            FirmwareInput::Stop => {
                self.set_setpoint(now, Setpoint::Null, Priority::Crtp);
                None
            }
            FirmwareInput::Position { pos_m, yaw_deg } => {
                let sp = Setpoint::Position {
                    pos_m,
                    vel_mps: Vector3::zeros(),
                    yaw_rad: yaw_deg.to_radians(),
                };
                self.set_setpoint(now, sp, Priority::Crtp);
                None
            }
            FirmwareInput::VelocityWorld {
                vel_mps,
                yaw_rate_dps,
            } => {
                let sp = Setpoint::Velocity {
                    vel_mps,
                    yaw_rate_dps,
                };
                self.set_setpoint(now, sp, Priority::Crtp);
                None
            }
            FirmwareInput::NotifySetpointStop => {
                // commanderRelaxPriority (@2025.12:commander.c ~l.93-98, @2023.02 ~l.94-99): the
                // planner is told the state and the priority drops to LOWEST; the planner's own
                // state (idle or disabled) is left as it is.
                let est = self.estimate(now, truth);
                self.planner.tell_state(&est);
                self.priority = Priority::HighLevel;
                None
            }
            FirmwareInput::Takeoff {
                group_mask,
                height_m,
                yaw_rad,
                duration_s,
            } => Some(self.planner.takeoff(
                t_s,
                &HlMove {
                    group_mask,
                    height_m,
                    yaw_rad,
                    duration_s,
                },
            )),
            FirmwareInput::Land {
                group_mask,
                height_m,
                yaw_rad,
                duration_s,
            } => Some(self.planner.land(
                t_s,
                &HlMove {
                    group_mask,
                    height_m,
                    yaw_rad,
                    duration_s,
                },
            )),
            FirmwareInput::GoTo {
                group_mask,
                relative,
                pos_m,
                yaw_rad,
                duration_s,
            } => Some(
                self.planner
                    .go_to(t_s, group_mask, relative, pos_m, yaw_rad, duration_s),
            ),
            FirmwareInput::HlStop { group_mask } => Some(self.planner.stop_cmd(group_mask)),
            FirmwareInput::SetGroupMask(m) => {
                self.planner.set_group_mask(m);
                Some(0)
            }
            FirmwareInput::EmergencyStop => {
                if self.profile.has_supervisor_state_machine() {
                    // A latch read by the supervisor every tick (@2023.06:
                    // crtp_localization_service.c ~l.298-300; @2026.04: crtp_supervisor.c
                    // ~l.150-152 and the localization forward ~l.327-329).
                    self.estop_requested = true;
                } else {
                    // stabilizerSetEmergencyStop (@2023.02:crtp_localization_service.c ~l.296-298).
                    self.legacy_estop = true;
                }
                None
            }
            FirmwareInput::EmergencyStopWatchdog => {
                if self.profile.has_supervisor_state_machine() {
                    self.estop_wdt_last = Some(now);
                } else {
                    // stabilizerSetEmergencyStopTimeout clears the stop and rearms the counter
                    // (@2023.02:stabilizer.c ~l.350-354).
                    self.legacy_estop = false;
                    self.legacy_estop_ticks = LEGACY_ESTOP_TIMEOUT_TICKS;
                }
                None
            }
            FirmwareInput::ParamStop(stop) => {
                if self.profile.has_supervisor_state_machine() {
                    // `paramEmergencyStop` (@2025.12:supervisor.c ~l.355-357).
                    self.param_stop = stop;
                } else {
                    // The param is the flag itself (@2023.02:stabilizer.c ~l.374).
                    self.legacy_estop = stop;
                }
                None
            }
            FirmwareInput::ExtPos(p) => {
                // Received whatever the estimator; only the Kalman filter fuses it (below).
                if p.iter().all(|v| v.is_finite()) {
                    self.last_ext_pos_m = Some((now, p));
                }
                None
            }
            FirmwareInput::SetEstimator(e) => {
                self.kalman = e == 2;
                None
            }
        }
    }

    /// The value `stabilizer.stop` reads back (2023.02: the e-stop flag itself).
    pub fn stabilizer_stop(&self) -> bool {
        if self.profile.has_supervisor_state_machine() {
            self.param_stop
        } else {
            self.legacy_estop
        }
    }

    /// Advance the firmware by one 1 kHz stabilizer step to `now` and produce the motor
    /// command for the plant.
    pub fn step(&mut self, now: Instant, truth: &AirframeState) -> MotorCommand {
        self.step += 1;
        self.boot_at.get_or_insert(now);
        // The controllers fly by the onboard estimate, not the truth (attitude-only RPYT
        // setpoints do not depend on the position part).
        let est = self.estimate(now, truth);
        let truth = &est;
        // The boot setpoint is stamped when the commander starts (@2026.04:commander.c
        // `commanderInit`): here, at the first step.
        self.setpoint_at.get_or_insert(now);
        let out = if self.profile.has_supervisor_state_machine() {
            self.step_supervised(now, truth)
        } else {
            self.step_legacy(now, truth)
        };
        self.last_output = out;
        out
    }

    fn hl_tick(&mut self, now: Instant, truth: &AirframeState) {
        if self.step % HL_PERIOD_STEPS == 0 {
            if let Some(sp) = self.planner.tick(now.as_secs_f64(), truth) {
                self.set_setpoint(now, sp, Priority::HighLevel);
            }
        }
    }

    /// ≥ 2023.06 (@2026.04:stabilizer.c ~l.327-357): block HL → HL setpoint → read setpoint →
    /// supervisor update (25 Hz) → override → controller → motors if allowed.
    fn step_supervised(&mut self, now: Instant, truth: &AirframeState) -> MotorCommand {
        let allowed = self.supervisor.motors_allowed();
        self.planner.block(!allowed);
        self.hl_tick(now, truth);
        let age = now.saturating_duration_since(self.setpoint_at.unwrap_or(now));
        if self.step % SUPERVISOR_PERIOD_STEPS == 0 {
            let estop = self.estop_condition(now);
            let t = self
                .supervisor
                .update(now, self.last_output.thrust_pwm, age, estop.is_some());
            if let Some((_, SupervisorState::ExceptFreeFall)) = t {
                let c = self.supervisor.conditions();
                let reason = estop.unwrap_or(if c.wdt_timeout {
                    WATCHDOG_LOCK_REASON
                } else {
                    "disarmed in flight"
                });
                self.lock_reason.get_or_insert(reason);
            }
        }
        let sp = self.setpoint;
        let cmd = match self.supervisor.override_kind() {
            Override::None => self.controller().control(&sp, false, truth),
            Override::LevelOut => self.controller().control(&sp, true, truth),
            Override::Null => MotorCommand::default(),
        };
        if !allowed {
            return MotorCommand::default();
        }
        with_idle(cmd, self.profile.idle_thrust_pwm())
    }

    /// Which e-stop source holds, if any (`updateAndPopulateConditions`).
    fn estop_condition(&self, now: Instant) -> Option<&'static str> {
        if self.estop_requested {
            return Some("emergency stop");
        }
        if self.param_stop {
            return Some("emergency stop (stabilizer.stop)");
        }
        // checkEmergencyStopWatchdog: off until the first notification, then `tick < last +
        // 1000 ms` (@2025.12:supervisor.c ~l.261-270).
        if self
            .estop_wdt_last
            .is_some_and(|t| now >= t + ESTOP_WDT_TIMEOUT)
        {
            return Some("emergency-stop watchdog");
        }
        None
    }

    /// 2023.02 (@2023.02:stabilizer.c ~l.287-313): HL setpoint → `commanderGetSetpoint` with
    /// its watchdog → e-stop counter → controller → motors unless e-stopped.
    fn step_legacy(&mut self, now: Instant, truth: &AirframeState) -> MotorCommand {
        self.hl_tick(now, truth);
        let at = self.setpoint_at.unwrap_or(now);
        let age = now.saturating_duration_since(at);
        // @2023.02:commander.c ~l.101-126: > 2 s a motors-off setpoint (no lock); > 0.5 s the
        // priority drops to DISABLE (so the next RPYT packet re-locks the thrust) and roll /
        // pitch are levelled, z kept as the setpoint had it.
        let (sp, level) = if age > WDT_SHUTDOWN {
            (Setpoint::Null, false)
        } else if age > WDT_LEVEL_OUT {
            self.priority = Priority::Disable;
            (self.setpoint, true)
        } else {
            (self.setpoint, false)
        };
        self.legacy_level_out = level;
        // checkEmergencyStopTimeout (@2023.02:stabilizer.c ~l.207-216).
        if self.legacy_estop_ticks >= 0 {
            self.legacy_estop_ticks -= 1;
            if self.legacy_estop_ticks == 0 {
                self.legacy_estop = true;
            }
        }
        let cmd = self.controller().control(&sp, level, truth);
        if self.legacy_estop {
            return MotorCommand::default();
        }
        cmd
    }
}

/// [`Firmware::lock_reason`] after the 2 s setpoint timeout locked it.
pub const WATCHDOG_LOCK_REASON: &str = "commander watchdog: no setpoint for 2 s";

#[cfg(test)]
#[path = "firmware_tests.rs"]
mod tests;
