//! The high-level commander's planner (`crtp_commander_high_level.c`, `planner.c`): planner
//! states (idle, flying, landing, disabled), the HL commands' acceptance rules and result
//! codes, the group mask (0 at boot), the "last setpoint" it plans from, the supervisor's
//! block, and the 100 Hz setpoint it hands the commander. Trajectory shapes are a smooth
//! cosine blend instead of the firmware's 7th-order polynomials (same end points and
//! durations); uploaded trajectories and spirals are not emulated. Priorities and the watchdog
//! are in `firmware.rs`.
//!
//! Sources: `bitcraze/crazyflie-firmware` tags 2023.02 (0f2f0f0), 2023.06 (7d40b54),
//! 2025.12 (2c63913), 2026.04 (992fe7c).

use crate::controller::Setpoint;
use crate::plant::{wrap_pi, AirframeState};
use nalgebra::Vector3;

/// HL commander tick: `RATE_HL_COMMANDER` = 100 Hz of the 1 kHz loop
/// (@2025.12:src/modules/interface/stabilizer_types.h ~l.372).
pub const HL_PERIOD_STEPS: u64 = 10;
/// `plan_takeoff` / `plan_land` refusal: they return 1 (@2026.04:src/modules/src/planner.c
/// ~l.154-181).
pub const PLAN_REFUSED: u8 = 1;
/// errno EBUSY: the supervisor blocks the HL commander (`isBlocked`).
pub const EBUSY: u8 = 16;
/// The default take-off and landing velocities, m/s (`hlCommander.vtoff` / `vland`,
/// @2026.04:crtp_commander_high_level.c ~l.110-112).
pub const DEFAULT_VELOCITY_MPS: f64 = 0.5;

/// `enum trajectory_state` (@2026.04:src/modules/interface/planner.h ~l.47-57).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlannerState {
    /// Motors off: emits the null setpoint every tick.
    Idle,
    /// Following a plan, then hovering at its end.
    Flying,
    /// Following a plan, motors off (idle) when it ends.
    Landing,
    /// Writing no setpoint at all.
    Disabled,
}

#[derive(Debug, Clone, Copy)]
struct Plan {
    start_s: f64,
    duration_s: f64,
    from_m: Vector3<f64>,
    to_m: Vector3<f64>,
    from_yaw: f64,
    to_yaw: f64,
}

impl Plan {
    /// Position, velocity, yaw at `t_s`.
    fn at(&self, t_s: f64) -> (Vector3<f64>, Vector3<f64>, f64) {
        let d = self.duration_s.max(1e-3);
        let s = ((t_s - self.start_s) / d).clamp(0.0, 1.0);
        let pi = std::f64::consts::PI;
        let blend = 0.5 - 0.5 * (pi * s).cos();
        let dblend = if s > 0.0 && s < 1.0 {
            0.5 * pi * (pi * s).sin() / d
        } else {
            0.0
        };
        let pos = self.from_m + (self.to_m - self.from_m) * blend;
        let vel = (self.to_m - self.from_m) * dblend;
        let yaw = self.from_yaw + wrap_pi(self.to_yaw - self.from_yaw) * blend;
        (pos, vel, yaw)
    }
    fn finished(&self, t_s: f64) -> bool {
        t_s >= self.start_s + self.duration_s
    }
}

/// The planner and the HL commander's own state.
#[derive(Debug, Clone)]
pub(crate) struct Planner {
    state: PlannerState,
    plan: Option<Plan>,
    /// Last known setpoint position / velocity / yaw (`pos`, `vel`, `yaw`).
    last_pos_m: Vector3<f64>,
    last_vel_mps: Vector3<f64>,
    last_yaw_rad: f64,
    group_mask: u8,
    blocked: bool,
    /// True when the firmware has `isBlocked` (≥ 2023.06).
    can_block: bool,
}

impl Planner {
    /// `plan_init` leaves the planner idle (@2026.04:planner.c `plan_init`); the group mask is
    /// a zero-initialised static (@2026.04:crtp_commander_high_level.c ~l.99).
    pub fn new(group_mask: u8, can_block: bool) -> Self {
        Planner {
            state: PlannerState::Idle,
            plan: None,
            last_pos_m: Vector3::zeros(),
            last_vel_mps: Vector3::zeros(),
            last_yaw_rad: 0.0,
            group_mask,
            blocked: false,
            can_block,
        }
    }

    pub fn state(&self) -> PlannerState {
        self.state
    }

    pub fn group_mask(&self) -> u8 {
        self.group_mask
    }

    /// `set_group_mask` / param `hlCommander.groupmask`.
    pub fn set_group_mask(&mut self, m: u8) {
        self.group_mask = m;
    }

    /// The z the planner would start a take-off or landing from (its last setpoint).
    pub fn reference_z_m(&self) -> f64 {
        self.last_pos_m.z
    }

    /// `isInGroup`: mask 0 addresses everyone; otherwise it must share a bit with the CF's
    /// mask, so a CF whose mask is still 0 obeys only mask-0 commands
    /// (@2026.04:crtp_commander_high_level.c ~l.298-300).
    pub fn in_group(&self, mask: u8) -> bool {
        mask == 0 || mask & self.group_mask != 0
    }

    /// `crtpCommanderHighLevelDisable` → `plan_disable`.
    pub fn disable(&mut self) {
        self.state = PlannerState::Disabled;
    }

    /// `crtpCommanderHighLevelStop` / `stop` → `plan_stop`.
    pub fn stop(&mut self) {
        self.state = PlannerState::Idle;
    }

    /// `crtpCommanderHighLevelTellState` (from `commanderRelaxPriority`).
    pub fn tell_state(&mut self, truth: &AirframeState) {
        self.last_pos_m = truth.pos_m;
        self.last_vel_mps = truth.vel_mps;
        self.last_yaw_rad = truth.yaw_rad;
    }

    /// `crtpCommanderBlock` (@2026.04:crtp_commander_high_level.c ~l.929-949): blocking stops
    /// an active plan.
    pub fn block(&mut self, block: bool) {
        if !self.can_block {
            return;
        }
        if block
            && !self.blocked
            && !matches!(self.state, PlannerState::Disabled | PlannerState::Idle)
        {
            self.state = PlannerState::Idle;
        }
        self.blocked = block;
    }

    /// True while a plan is executing (the `0x0100` info bit: `state & FLYING`).
    pub fn is_active(&self) -> bool {
        matches!(self.state, PlannerState::Flying | PlannerState::Landing)
    }

    /// `crtpCommanderHighLevelIsTrajectoryFinished`.
    pub fn trajectory_finished(&self, t_s: f64) -> bool {
        self.plan.is_some_and(|p| p.finished(t_s))
    }

    /// One HL tick (`crtpCommanderHighLevelGetSetpoint`, @2026.04 ~l.345-412): idle → the null
    /// setpoint; disabled → nothing; a plan → its setpoint (a finished landing turns idle).
    pub fn tick(&mut self, t_s: f64, truth: &AirframeState) -> Option<Setpoint> {
        if self.state == PlannerState::Landing && self.trajectory_finished(t_s) {
            // `plan_current_goal` (@2026.04:planner.c ~l.111-124): idle, but this tick still
            // evaluates the plan.
            self.state = PlannerState::Idle;
            return self.eval(t_s);
        }
        match self.state {
            PlannerState::Idle | PlannerState::Disabled => {
                self.tell_state(truth);
                (self.state == PlannerState::Idle).then_some(Setpoint::Null)
            }
            PlannerState::Flying | PlannerState::Landing => self.eval(t_s),
        }
    }

    fn eval(&mut self, t_s: f64) -> Option<Setpoint> {
        let (pos_m, vel_mps, yaw_rad) = self.plan?.at(t_s);
        self.last_pos_m = pos_m;
        self.last_vel_mps = vel_mps;
        self.last_yaw_rad = yaw_rad;
        Some(Setpoint::Position {
            pos_m,
            vel_mps,
            yaw_rad,
        })
    }

    fn start(&mut self, t_s: f64, to_m: Vector3<f64>, to_yaw: f64, duration_s: f64) {
        self.plan = Some(Plan {
            start_s: t_s,
            duration_s: if duration_s.is_finite() && duration_s > 0.0 {
                duration_s
            } else {
                1e-3
            },
            from_m: self.last_pos_m,
            to_m,
            from_yaw: self.last_yaw_rad,
            to_yaw,
        });
    }

    /// Take-off (`takeoff2`, @2026.04 ~l.511-530; `plan_takeoff` needs an idle planner).
    pub fn takeoff(&mut self, t_s: f64, cmd: &HlMove) -> u8 {
        if self.can_block && self.blocked {
            return EBUSY;
        }
        if !self.in_group(cmd.group_mask) {
            return 0;
        }
        if self.state != PlannerState::Idle {
            return PLAN_REFUSED;
        }
        let to = Vector3::new(self.last_pos_m.x, self.last_pos_m.y, cmd.height_m);
        let yaw = cmd.yaw_rad.unwrap_or(self.last_yaw_rad);
        self.start(t_s, to, yaw, cmd.duration_s);
        self.state = PlannerState::Flying;
        0
    }

    /// Land (`land2`, @2026.04 ~l.579-598; `plan_land` refuses only while already landing).
    pub fn land(&mut self, t_s: f64, cmd: &HlMove) -> u8 {
        if self.can_block && self.blocked {
            return EBUSY;
        }
        if !self.in_group(cmd.group_mask) {
            return 0;
        }
        if self.state == PlannerState::Landing {
            return PLAN_REFUSED;
        }
        let to = Vector3::new(self.last_pos_m.x, self.last_pos_m.y, cmd.height_m);
        let yaw = cmd.yaw_rad.unwrap_or(self.last_yaw_rad);
        self.start(t_s, to, yaw, cmd.duration_s);
        self.state = PlannerState::Landing;
        0
    }

    /// Go-to (`go_to` / `go_to2`, @2026.04 ~l.641-701): from the last setpoint when idle or
    /// disabled, else from the current plan; always accepted.
    pub fn go_to(
        &mut self,
        t_s: f64,
        group_mask: u8,
        relative: bool,
        pos_m: Vector3<f64>,
        yaw_rad: f64,
        duration_s: f64,
    ) -> u8 {
        if self.can_block && self.blocked {
            return EBUSY;
        }
        if !self.in_group(group_mask) {
            return 0;
        }
        if self.is_active() {
            // `plan_go_to` evaluates the current goal first.
            let _ = self.eval(t_s);
        }
        let (to, yaw) = if relative {
            (self.last_pos_m + pos_m, self.last_yaw_rad + yaw_rad)
        } else {
            (pos_m, yaw_rad)
        };
        self.start(t_s, to, yaw, duration_s);
        self.state = PlannerState::Flying;
        0
    }

    /// HL stop (`stop`, @2026.04 ~l.630-639): not blocked by the supervisor.
    pub fn stop_cmd(&mut self, group_mask: u8) -> u8 {
        if self.in_group(group_mask) {
            self.stop();
        }
        0
    }
}

/// A take-off or landing request in firmware terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HlMove {
    /// Group mask of the command.
    pub group_mask: u8,
    /// Target height, m (absolute).
    pub height_m: f64,
    /// Target yaw, rad, or `None` for the current yaw.
    pub yaw_rad: Option<f64>,
    /// Duration, s.
    pub duration_s: f64,
}
