//! The emulated Crazyflie's flight firmware (the STM32 side), reduced to what flockd depends on:
//! commander priorities, the legacy thrust lock, the 0.5 s / 2 s setpoint watchdog, the supervisor
//! (auto-arm, can-fly/is-flying, the emergency-stop latch and its watchdog), the high-level
//! commander (take-off, land, go-to, stop) and an onboard position controller for HL and position
//! setpoints. Semantics follow `crtp-crazyradio.md` §4 and §6; CRTP decoding, params, logs and the
//! radio link live elsewhere (`services.rs`, the radio crate).
//!
//! Simplification, stated once: the onboard state estimate is the true state (the Kalman filter
//! fed by external positions is modelled as perfect). Attitude inputs use the firmware meaning
//! (see `plant.rs`): +roll accelerates toward −y, +pitch toward −x, yaw rate counter-clockwise.

use super::plant::{wrap_pi, AirframeState, MotorCommand, GRAVITY_MPS2};
use flocktime::{Duration, Instant};
use nalgebra::Vector3;

/// Setpoint age after which the supervisor levels a flying Crazyflie out (`COMMANDER_WDT_TIMEOUT_STABILIZE`).
pub const WDT_LEVEL_OUT: Duration = Duration::from_millis(500);
/// Setpoint age after which the supervisor cuts the motors and locks (`COMMANDER_WDT_TIMEOUT_SHUTDOWN`).
pub const WDT_SHUTDOWN: Duration = Duration::from_millis(2000);
/// Gap between emergency-stop watchdog packets that trips the emergency stop, once armed.
pub const ESTOP_WDT_TIMEOUT: Duration = Duration::from_millis(1000);

/// Supervisor states (a subset of `supervisor_state_machine.c`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SupervisorState {
    /// Auto-armed and ready; motors may run.
    ReadyToFly,
    /// Motors running with thrust.
    Flying,
    /// Setpoints stopped for > 0.5 s while flying: level, hold z.
    WarningLevelOut,
    /// Motors stopped after an emergency stop or a 2 s setpoint timeout; needs a reboot.
    Locked,
}

/// Commander priority of the active setpoint source (`commander.h`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Priority {
    /// Nothing yet since boot.
    Disable,
    /// High-level commander.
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
    /// Generic "stop" setpoint: motors off.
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
    /// Emergency stop (any port): latches until reboot.
    EmergencyStop,
    /// Feed (and arm) the emergency-stop watchdog.
    EmergencyStopWatchdog,
    /// External position measurement (m).
    ExtPos(Vector3<f64>),
}

/// Result of an HL command: 0 ok, or an errno (`EBUSY` while the supervisor blocks flight).
pub type HlResult = u8;
/// errno EBUSY.
pub const EBUSY: u8 = 16;

#[derive(Debug, Clone, Copy)]
struct HlPlan {
    start_s: f64,
    duration_s: f64,
    from_m: Vector3<f64>,
    to_m: Vector3<f64>,
    from_yaw: f64,
    to_yaw: f64,
    /// Motors off when a landing plan completes.
    landing: bool,
}

impl HlPlan {
    /// Smooth (cosine) interpolation from `from` to `to`; returns position and velocity.
    fn at(&self, t_s: f64) -> (Vector3<f64>, Vector3<f64>, f64, bool) {
        let d = self.duration_s.max(1e-3);
        let s = ((t_s - self.start_s) / d).clamp(0.0, 1.0);
        let blend = 0.5 - 0.5 * (std::f64::consts::PI * s).cos();
        let dblend = if s > 0.0 && s < 1.0 {
            0.5 * std::f64::consts::PI * (std::f64::consts::PI * s).sin() / d
        } else {
            0.0
        };
        let pos = self.from_m + (self.to_m - self.from_m) * blend;
        let vel = (self.to_m - self.from_m) * dblend;
        let yaw = self.from_yaw + wrap_pi(self.to_yaw - self.from_yaw) * blend;
        (pos, vel, yaw, s >= 1.0)
    }
}

#[derive(Debug, Clone, Copy)]
enum Active {
    None,
    Rpyt(MotorCommand),
    Stop,
    Position {
        pos_m: Vector3<f64>,
        yaw_rad: f64,
    },
    Velocity {
        vel_mps: Vector3<f64>,
        yaw_rate_dps: f64,
    },
}

/// Tunables of the emulated firmware.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirmwareParams {
    /// Hover PWM the onboard controller assumes (calibrated value for the airframe).
    pub hover_pwm: f64,
    /// The CF's HL group mask.
    pub group_mask: u8,
    /// Onboard position controller natural frequency, rad/s.
    pub pos_omega: f64,
}

impl Default for FirmwareParams {
    fn default() -> Self {
        FirmwareParams {
            hover_pwm: 40_000.0,
            group_mask: 1,
            pos_omega: 2.0,
        }
    }
}

/// The emulated flight firmware of one Crazyflie.
#[derive(Debug, Clone)]
pub struct Firmware {
    params: FirmwareParams,
    state: SupervisorState,
    priority: Priority,
    thrust_locked: bool,
    active: Active,
    last_setpoint: Option<Instant>,
    hl_plan: Option<HlPlan>,
    hl_idle_motors_off: bool,
    estop_wdt_last: Option<Instant>,
    level_out_z_m: f64,
    last_output: MotorCommand,
    last_ext_pos_m: Option<(Instant, Vector3<f64>)>,
    lock_reason: Option<&'static str>,
}

impl Firmware {
    /// A freshly booted firmware: auto-armed, thrust locked, no setpoint yet.
    pub fn new(params: FirmwareParams) -> Self {
        Firmware {
            params,
            state: SupervisorState::ReadyToFly,
            priority: Priority::Disable,
            thrust_locked: true,
            active: Active::None,
            last_setpoint: None,
            hl_plan: None,
            hl_idle_motors_off: true,
            estop_wdt_last: None,
            level_out_z_m: 0.0,
            last_output: MotorCommand::default(),
            last_ext_pos_m: None,
            lock_reason: None,
        }
    }

    /// The supervisor state.
    pub fn supervisor_state(&self) -> SupervisorState {
        self.state
    }

    /// Why the firmware locked, if it did.
    pub fn lock_reason(&self) -> Option<&'static str> {
        self.lock_reason
    }

    /// True until a zero-thrust legacy setpoint has been received.
    pub fn thrust_locked(&self) -> bool {
        self.thrust_locked
    }

    /// The motor command of the last `step`.
    pub fn last_output(&self) -> MotorCommand {
        self.last_output
    }

    /// The last external position received, with its arrival time.
    pub fn last_ext_pos(&self) -> Option<(Instant, Vector3<f64>)> {
        self.last_ext_pos_m
    }

    /// Can the supervisor let it fly (ReadyToFly, Flying, WarningLevelOut)?
    pub fn can_fly(&self) -> bool {
        self.state != SupervisorState::Locked
    }

    /// Are motors producing thrust?
    pub fn is_flying(&self) -> bool {
        matches!(
            self.state,
            SupervisorState::Flying | SupervisorState::WarningLevelOut
        )
    }

    /// Supervisor state bitfield as reported on port 9 (bit 0 can-be-armed, 1 armed, 2 auto-arm,
    /// 3 can fly, 4 flying, 6 locked, 8 HL flying).
    pub fn state_bitfield(&self) -> u16 {
        use radio::crtp::supervisor::SupervisorState as Bits;
        let mut b = 0u16;
        if self.can_fly() {
            b |= Bits::CAN_BE_ARMED | Bits::IS_ARMED | Bits::CAN_FLY;
        }
        b |= Bits::AUTO_ARMED;
        if self.is_flying() {
            b |= Bits::IS_FLYING;
        }
        if self.state == SupervisorState::Locked {
            b |= Bits::IS_LOCKED;
        }
        if self.priority == Priority::HighLevel && self.hl_plan.is_some() {
            b |= Bits::HL_FLYING;
        }
        b
    }

    fn lock(&mut self, reason: &'static str) {
        self.state = SupervisorState::Locked;
        self.lock_reason.get_or_insert(reason);
        self.active = Active::None;
        self.hl_plan = None;
    }

    fn accept_low_level(&mut self, now: Instant, a: Active) {
        if self.priority < Priority::Crtp {
            self.hl_plan = None; // a higher priority stops the HL planner
        }
        self.priority = Priority::Crtp;
        self.active = a;
        self.last_setpoint = Some(now);
    }

    fn in_group(&self, mask: u8) -> bool {
        mask == 0 || mask & self.params.group_mask != 0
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
                if self.priority == Priority::Disable {
                    self.thrust_locked = true;
                }
                if thrust_raw == 0 {
                    self.thrust_locked = false;
                }
                let thrust = if self.thrust_locked || thrust_raw < 1000 {
                    0.0
                } else {
                    f64::from(thrust_raw.min(60_000))
                };
                self.accept_low_level(
                    now,
                    Active::Rpyt(MotorCommand {
                        roll_deg,
                        pitch_deg,
                        yaw_rate_dps,
                        thrust_pwm: thrust,
                    }),
                );
                None
            }
            FirmwareInput::Stop => {
                self.accept_low_level(now, Active::Stop);
                None
            }
            FirmwareInput::Position { pos_m, yaw_deg } => {
                self.accept_low_level(
                    now,
                    Active::Position {
                        pos_m,
                        yaw_rad: yaw_deg.to_radians(),
                    },
                );
                None
            }
            FirmwareInput::VelocityWorld {
                vel_mps,
                yaw_rate_dps,
            } => {
                self.accept_low_level(
                    now,
                    Active::Velocity {
                        vel_mps,
                        yaw_rate_dps,
                    },
                );
                None
            }
            FirmwareInput::NotifySetpointStop => {
                self.priority = Priority::HighLevel;
                self.active = Active::None;
                self.hl_plan = None;
                self.hl_idle_motors_off = true;
                None
            }
            FirmwareInput::Takeoff {
                group_mask,
                height_m,
                yaw_rad,
                duration_s,
            }
            | FirmwareInput::Land {
                group_mask,
                height_m,
                yaw_rad,
                duration_s,
            } => {
                if !self.can_fly() {
                    return Some(EBUSY);
                }
                if !self.in_group(group_mask) {
                    return Some(0);
                }
                let landing = matches!(input, FirmwareInput::Land { .. });
                let to = Vector3::new(truth.pos_m.x, truth.pos_m.y, height_m);
                self.start_plan(
                    t_s,
                    truth,
                    to,
                    yaw_rad.unwrap_or(truth.yaw_rad),
                    duration_s,
                    landing,
                );
                Some(0)
            }
            FirmwareInput::GoTo {
                group_mask,
                relative,
                pos_m,
                yaw_rad,
                duration_s,
            } => {
                if !self.can_fly() {
                    return Some(EBUSY);
                }
                if !self.in_group(group_mask) {
                    return Some(0);
                }
                let (to, yaw) = if relative {
                    (truth.pos_m + pos_m, truth.yaw_rad + yaw_rad)
                } else {
                    (pos_m, yaw_rad)
                };
                self.start_plan(t_s, truth, to, yaw, duration_s, false);
                Some(0)
            }
            FirmwareInput::HlStop { group_mask } => {
                if self.in_group(group_mask) {
                    self.hl_plan = None;
                    self.hl_idle_motors_off = true;
                }
                Some(0)
            }
            FirmwareInput::SetGroupMask(m) => {
                self.params.group_mask = m;
                Some(0)
            }
            FirmwareInput::EmergencyStop => {
                self.lock("emergency stop");
                None
            }
            FirmwareInput::EmergencyStopWatchdog => {
                self.estop_wdt_last = Some(now);
                None
            }
            FirmwareInput::ExtPos(p) => {
                if p.iter().all(|v| v.is_finite()) {
                    self.last_ext_pos_m = Some((now, p));
                }
                None
            }
        }
    }

    fn start_plan(
        &mut self,
        t_s: f64,
        truth: &AirframeState,
        to: Vector3<f64>,
        to_yaw: f64,
        duration_s: f64,
        landing: bool,
    ) {
        // HL commands only drive the motors while the priority is HIGHLEVEL (after boot, or after
        // a notify-setpoint-stop); otherwise they are planned but their output is ignored.
        if self.priority == Priority::Disable {
            self.priority = Priority::HighLevel;
        }
        let from = match self.hl_plan {
            Some(p) => p.at(t_s).0,
            None => truth.pos_m,
        };
        self.hl_plan = Some(HlPlan {
            start_s: t_s,
            duration_s: if duration_s.is_finite() {
                duration_s
            } else {
                1.0
            },
            from_m: from,
            to_m: to,
            from_yaw: truth.yaw_rad,
            to_yaw,
            landing,
        });
        self.hl_idle_motors_off = false;
    }

    /// Advance the firmware to `now` and produce the motor command for the plant.
    pub fn step(&mut self, now: Instant, truth: &AirframeState) -> MotorCommand {
        let t_s = now.as_secs_f64();
        if let Some(last) = self.estop_wdt_last {
            if now - last > ESTOP_WDT_TIMEOUT {
                self.lock("emergency-stop watchdog");
            }
        }
        if self.priority == Priority::Crtp && self.is_flying() {
            let age = self.last_setpoint.map_or(Duration::ZERO, |t| now - t);
            if age > WDT_SHUTDOWN {
                self.lock("commander watchdog: no setpoint for 2 s");
            } else if age > WDT_LEVEL_OUT && self.state == SupervisorState::Flying {
                self.state = SupervisorState::WarningLevelOut;
                self.level_out_z_m = truth.pos_m.z;
            }
        }
        let out = match self.state {
            SupervisorState::Locked => MotorCommand::default(),
            SupervisorState::WarningLevelOut => {
                let mut c = self.position_control(
                    truth,
                    Vector3::new(truth.pos_m.x, truth.pos_m.y, self.level_out_z_m),
                    Vector3::zeros(),
                    truth.yaw_rad,
                );
                c.roll_deg = 0.0;
                c.pitch_deg = 0.0;
                c.yaw_rate_dps = 0.0;
                c
            }
            SupervisorState::ReadyToFly | SupervisorState::Flying => self.flight_output(t_s, truth),
        };
        if self.state != SupervisorState::Locked {
            let flying = out.thrust_pwm > 0.0;
            if self.state == SupervisorState::WarningLevelOut {
                // Leaves level-out only when fresh setpoints arrive.
                let fresh = self.last_setpoint.is_some_and(|t| now - t <= WDT_LEVEL_OUT);
                if fresh {
                    self.state = SupervisorState::Flying;
                }
            } else {
                self.state = if flying {
                    SupervisorState::Flying
                } else {
                    SupervisorState::ReadyToFly
                };
            }
        }
        self.last_output = out;
        out
    }

    fn flight_output(&mut self, t_s: f64, truth: &AirframeState) -> MotorCommand {
        match self.priority {
            Priority::Disable => MotorCommand::default(),
            Priority::HighLevel => match self.hl_plan {
                None => MotorCommand::default(),
                Some(plan) => {
                    let (p, v, yaw, done) = plan.at(t_s);
                    if done && plan.landing && truth.pos_m.z < 0.05 {
                        self.hl_plan = None;
                        self.hl_idle_motors_off = true;
                        return MotorCommand::default();
                    }
                    self.position_control(truth, p, v, yaw)
                }
            },
            Priority::Crtp => match self.active {
                Active::None | Active::Stop => MotorCommand::default(),
                Active::Rpyt(c) => c,
                Active::Position { pos_m, yaw_rad } => {
                    self.position_control(truth, pos_m, Vector3::zeros(), yaw_rad)
                }
                Active::Velocity {
                    vel_mps,
                    yaw_rate_dps,
                } => {
                    let mut c = self.velocity_control(truth, vel_mps, Vector3::zeros());
                    c.yaw_rate_dps = yaw_rate_dps;
                    c
                }
            },
        }
    }

    /// Onboard cascaded position → acceleration → attitude/thrust controller.
    fn position_control(
        &self,
        truth: &AirframeState,
        pos_ref_m: Vector3<f64>,
        vel_ref_mps: Vector3<f64>,
        yaw_ref_rad: f64,
    ) -> MotorCommand {
        let w = self.params.pos_omega;
        let acc_ff = (pos_ref_m - truth.pos_m) * (w * w);
        let mut c = self.velocity_control(truth, vel_ref_mps, acc_ff);
        c.yaw_rate_dps = (-2.0 * wrap_pi(truth.yaw_rad - yaw_ref_rad))
            .to_degrees()
            .clamp(-90.0, 90.0);
        c
    }

    fn velocity_control(
        &self,
        truth: &AirframeState,
        vel_ref_mps: Vector3<f64>,
        acc_extra_mps2: Vector3<f64>,
    ) -> MotorCommand {
        let kd = 2.0 * self.params.pos_omega;
        let a = acc_extra_mps2 + (vel_ref_mps - truth.vel_mps) * kd;
        let (sy, cy) = truth.yaw_rad.sin_cos();
        let ax_h = cy * a.x + sy * a.y;
        let ay_h = -sy * a.x + cy * a.y;
        let lim = 20.0;
        let pitch_deg = (-ax_h / GRAVITY_MPS2).to_degrees().clamp(-lim, lim);
        let roll_deg = (-ay_h / GRAVITY_MPS2).to_degrees().clamp(-lim, lim);
        let az = a.z.clamp(-GRAVITY_MPS2 / 2.0, GRAVITY_MPS2 / 2.0);
        let tilt = (roll_deg.to_radians().cos() * pitch_deg.to_radians().cos()).max(0.5);
        let thrust = (self.params.hover_pwm * (GRAVITY_MPS2 + az) / (GRAVITY_MPS2 * tilt))
            .clamp(10_000.0, 60_000.0);
        MotorCommand {
            roll_deg,
            pitch_deg,
            yaw_rate_dps: 0.0,
            thrust_pwm: thrust,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{Airframe, AirframeParams};

    fn rpyt(thrust: u16) -> FirmwareInput {
        FirmwareInput::Rpyt {
            roll_deg: 0.0,
            pitch_deg: 0.0,
            yaw_rate_dps: 0.0,
            thrust_raw: thrust,
        }
    }

    /// Fly `fw` + airframe for `secs`, sending `input` every 10 ms while `feed(t)` is true.
    fn fly(
        fw: &mut Firmware,
        af: &mut Airframe,
        t0_ms: u64,
        secs: f64,
        input: FirmwareInput,
        feed: impl Fn(u64) -> bool,
    ) -> u64 {
        let steps = (secs * 1000.0) as u64;
        for k in 0..steps {
            let t_ms = t0_ms + k;
            let now = Instant::from_millis(t_ms);
            if k % 10 == 0 && feed(t_ms) {
                fw.handle(now, &input, af.state());
            }
            let cmd = fw.step(now, af.state());
            af.advance(0.001, &cmd, Vector3::zeros());
        }
        t0_ms + steps
    }

    #[test]
    fn no_thrust_before_the_zero_thrust_unlock() {
        let mut fw = Firmware::new(FirmwareParams::default());
        let mut af = Airframe::new(AirframeParams::default(), Vector3::zeros());
        let t = fly(&mut fw, &mut af, 0, 1.0, rpyt(50_000), |_| true);
        assert_eq!(fw.last_output().thrust_pwm, 0.0);
        assert!(fw.thrust_locked());
        assert_eq!(af.state().pos_m.z, 0.0);
        let t = fly(&mut fw, &mut af, t, 0.02, rpyt(0), |_| true);
        assert!(!fw.thrust_locked());
        fly(&mut fw, &mut af, t, 0.5, rpyt(50_000), |_| true);
        assert_eq!(fw.last_output().thrust_pwm, 50_000.0);
        assert!(af.state().pos_m.z > 0.05);
    }

    #[test]
    fn setpoint_silence_levels_then_locks() {
        let mut fw = Firmware::new(FirmwareParams::default());
        let mut af = Airframe::new(AirframeParams::default(), Vector3::zeros());
        let t = fly(&mut fw, &mut af, 0, 0.02, rpyt(0), |_| true);
        let tilted = FirmwareInput::Rpyt {
            roll_deg: 3.0,
            pitch_deg: 0.0,
            yaw_rate_dps: 0.0,
            thrust_raw: 42_000,
        };
        let t_last = t + 1000;
        // Stream for 1 s, then silence: 0.6 s later it is level, 2.1 s later locked.
        let t = fly(&mut fw, &mut af, t, 1.6, tilted, |t| t < t_last);
        assert_eq!(fw.supervisor_state(), SupervisorState::WarningLevelOut);
        assert_eq!(fw.last_output().roll_deg, 0.0);
        assert!(fw.last_output().thrust_pwm > 0.0);
        fly(&mut fw, &mut af, t, 1.5, tilted, |_| false); // 2.1 s of silence in all
        assert_eq!(fw.supervisor_state(), SupervisorState::Locked);
        assert_eq!(fw.last_output().thrust_pwm, 0.0);
    }

    #[test]
    fn emergency_stop_latches() {
        let mut fw = Firmware::new(FirmwareParams::default());
        let mut af = Airframe::new(AirframeParams::default(), Vector3::zeros());
        let t = fly(&mut fw, &mut af, 0, 0.02, rpyt(0), |_| true);
        let t = fly(&mut fw, &mut af, t, 0.3, rpyt(45_000), |_| true);
        fw.handle(
            Instant::from_millis(t),
            &FirmwareInput::EmergencyStop,
            af.state(),
        );
        let t = fly(&mut fw, &mut af, t, 0.3, rpyt(45_000), |_| true);
        assert_eq!(fw.supervisor_state(), SupervisorState::Locked);
        assert_eq!(fw.last_output().thrust_pwm, 0.0);
        let r = fw.handle(
            Instant::from_millis(t),
            &FirmwareInput::Takeoff {
                group_mask: 0,
                height_m: 0.5,
                yaw_rad: None,
                duration_s: 2.0,
            },
            af.state(),
        );
        assert_eq!(r, Some(EBUSY));
        assert_ne!(fw.state_bitfield() & (1 << 6), 0);
    }

    #[test]
    fn hl_takeoff_reaches_height_and_land_stops_motors() {
        let mut fw = Firmware::new(FirmwareParams::default());
        let mut af = Airframe::new(AirframeParams::default(), Vector3::new(0.3, -0.2, 0.0));
        let takeoff = FirmwareInput::Takeoff {
            group_mask: 0,
            height_m: 0.5,
            yaw_rad: None,
            duration_s: 2.0,
        };
        assert_eq!(fw.handle(Instant::ZERO, &takeoff, af.state()), Some(0));
        let t = fly(&mut fw, &mut af, 0, 4.0, takeoff, |_| false);
        assert!(
            (af.state().pos_m.z - 0.5).abs() < 0.05,
            "{}",
            af.state().pos_m.z
        );
        assert!((af.state().pos_m.x - 0.3).abs() < 0.05);
        let land = FirmwareInput::Land {
            group_mask: 0,
            height_m: 0.0,
            yaw_rad: None,
            duration_s: 2.0,
        };
        fw.handle(Instant::from_millis(t), &land, af.state());
        fly(&mut fw, &mut af, t, 4.0, land, |_| false);
        assert!(af.state().pos_m.z < 0.06, "{}", af.state().pos_m.z);
        assert_eq!(fw.last_output().thrust_pwm, 0.0);
    }
}
