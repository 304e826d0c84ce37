//! Firmware profiles: which crazyflie-firmware release (and build) an emulated Crazyflie
//! reproduces, and every release-dependent fact the emulation branches on. Each fact names the
//! real source it follows as `repo@tag:path ~line` (repo = `bitcraze/crazyflie-firmware`, tags
//! read from the repository itself; commit hashes are those of the tags). The behaviour that
//! uses these facts lives in `firmware.rs`, `supervisor.rs`, `planner.rs` and `services.rs`.
//!
//! Tag commits: 2023.02 = 0f2f0f0, 2023.06 = 7d40b54, 2025.12 = 2c63913, 2026.04 = 992fe7c.

use flocktime::Duration;

/// A crazyflie-firmware release as flashed on a lab's Crazyflie.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FirmwareProfile {
    /// Release 2023.02, CRTP protocol 5: no supervisor state machine; the commander's own
    /// watchdog (level out, then a motors-off setpoint, never a lock) and a re-locking thrust
    /// lock; e-stop only on the localization port and it can be cleared.
    V2023_02,
    /// Release 2023.06, protocol 6: the supervisor state machine (Locked after a 2 s setpoint
    /// timeout while flying), arming on the platform port, low-level setpoints *disable* the
    /// HL planner (so notify-setpoint-stop alone leaves no setpoint source).
    V2023_06,
    /// Release 2025.12, protocol 10 (the last release before the supervisor port; protocols
    /// 7-11 span 2023.11-2025.12): low-level setpoints *stop* the HL planner, 3 s landed
    /// timeout, 30 s pre-flight timeout, setpoint types 8-11 and GO_TO_2.
    V2025,
    /// Release 2026.04, protocol 12, brushed Crazyflie 2.x (auto-armed): the supervisor
    /// port 9 (e-stop, arming, state queries).
    V2026_04,
    /// Release 2026.04 built for the brushless Crazyflie 2.1 / Bolt (`cf21bl_defconfig`,
    /// `bolt_defconfig`): `CONFIG_MOTORS_REQUIRE_ARMING=y`, so it flies only after an arm
    /// request, and armed motors spin at the idle thrust.
    Brushless2026,
}

impl Default for FirmwareProfile {
    /// The newest brushed release.
    fn default() -> Self {
        Self::V2026_04
    }
}

impl FirmwareProfile {
    /// Every profile, oldest first.
    pub const ALL: [FirmwareProfile; 5] = [
        Self::V2023_02,
        Self::V2023_06,
        Self::V2025,
        Self::V2026_04,
        Self::Brushless2026,
    ];

    /// The release tag, as `V_STAG` reports it on port 13 ch 1.
    pub fn release_tag(self) -> &'static str {
        match self {
            Self::V2023_02 => "2023.02",
            Self::V2023_06 => "2023.06",
            Self::V2025 => "2025.12",
            Self::V2026_04 | Self::Brushless2026 => "2026.04",
        }
    }

    /// The CRTP protocol version answered to "get protocol version" (port 13 ch 1 `[00]`).
    pub fn protocol_version(self) -> u8 {
        match self {
            // @2023.02:src/config/config.h ~l.49 `PROTOCOL_VERSION 5`
            Self::V2023_02 => 5,
            // @2023.06:src/config/config.h ~l.49 `PROTOCOL_VERSION 6`
            Self::V2023_06 => 6,
            // @2025.12:src/modules/interface/crtp.h ~l.33 `CRTP_PROTOCOL_VERSION 10`
            Self::V2025 => 10,
            // @2026.04:src/modules/interface/crtp.h ~l.33 `CRTP_PROTOCOL_VERSION 12`
            Self::V2026_04 | Self::Brushless2026 => 12,
        }
    }

    /// The device type name (port 13 ch 1 `[02]`): `platformConfigGetDeviceTypeName`
    /// (@2026.04:src/platform/src/platform_cf2.c ~l.49, platform_cf21bl.c ~l.40).
    pub fn device_type_name(self) -> &'static str {
        match self {
            Self::Brushless2026 => "Crazyflie 2.1 Brushless",
            _ => "Crazyflie 2.1",
        }
    }

    /// True for 2023.06 and later: `supervisor.c` + `supervisor_state_machine.c` run the
    /// state machine (Locked, Landed, …). 2023.02's `supervisor.c` only computes canFly /
    /// isFlying / isTumbled and the watchdog lives in `commander.c` (@2023.02 ~l.101-126).
    pub fn has_supervisor_state_machine(self) -> bool {
        self != Self::V2023_02
    }

    /// True for 2023.06 and later: the log variable `supervisor.info` exists
    /// (@2023.06:src/modules/src/supervisor.c ~l.434-445); 2023.02 logs only `sys.canfly`,
    /// `sys.isFlying`, `sys.isTumbled` (@2023.02 ~l.133-146).
    pub fn has_supervisor_info(self) -> bool {
        self != Self::V2023_02
    }

    /// True from protocol 12 (2026.04): the supervisor port 9 exists
    /// (@2026.04:src/modules/src/crtp_supervisor.c). Older firmware has no handler for port 9:
    /// `crtpRxTask` hands a packet only to a registered queue or callback and otherwise drops
    /// it (@2025.12:src/modules/src/crtp.c ~l.170-193), after the nRF51 has acked it.
    pub fn has_supervisor_port(self) -> bool {
        self.protocol_version() >= 12
    }

    /// True for builds with `CONFIG_MOTORS_REQUIRE_ARMING=y` (@2026.04:configs/cf21bl_defconfig
    /// l.3, configs/bolt_defconfig l.6); `AUTO_ARMING` is its negation
    /// (@2026.04:src/modules/src/supervisor.c ~l.60-64).
    pub fn requires_arming(self) -> bool {
        self == Self::Brushless2026
    }

    /// Idle thrust of armed motors, PWM: `CONFIG_MOTORS_DEFAULT_IDLE_THRUST` defaults to 7000
    /// where arming is required (@2026.04:src/modules/src/Kconfig ~l.177-181), and 0 otherwise
    /// (@2026.04:src/modules/src/power_distribution_quadrotor.c ~l.43-49); the cap keeps every
    /// motor at or above it (same file, `capMinThrust`).
    pub fn idle_thrust_pwm(self) -> f64 {
        if self.requires_arming() {
            7000.0
        } else {
            0.0
        }
    }

    /// True up to 2023.06: a setpoint above HL priority calls `crtpCommanderHighLevelDisable()`
    /// (planner DISABLED: it then writes no setpoint at all) (@2023.06:src/modules/src/commander.c
    /// ~l.86-90). From 2023.07 (commit 8c77356) it calls `crtpCommanderHighLevelStop()`
    /// (planner IDLE: it writes motors-off setpoints) (@2025.12:commander.c ~l.85-89).
    pub fn low_level_disables_planner(self) -> bool {
        matches!(self, Self::V2023_02 | Self::V2023_06)
    }

    /// True from 2023.06: HL commands return EBUSY while the motors are not allowed to run
    /// (`isBlocked`, set by `crtpCommanderBlock` from the stabilizer loop)
    /// (@2023.06:src/modules/src/crtp_commander_high_level.c ~l.100, 775-793;
    /// @2023.06:src/modules/src/stabilizer.c ~l.286).
    pub fn hl_blocks_when_motors_not_allowed(self) -> bool {
        self.has_supervisor_state_machine()
    }

    /// Time in Landed before Reset (and disarm), from 2024.10 (commit 3675729):
    /// `LANDING_TIMEOUT_MS` 3000 (@2025.12:src/platform/interface/platform_defaults.h ~l.180;
    /// supervisor.c ~l.148-155). In 2023.06 Landed always goes straight to Reset
    /// (@2023.06:src/modules/src/supervisor_state_machine.c ~l.191-199).
    pub fn landing_timeout(self) -> Option<Duration> {
        match self {
            Self::V2023_02 | Self::V2023_06 => None,
            _ => Some(Duration::from_millis(3000)),
        }
    }

    /// Time armed in ReadyToFly without flying before the supervisor disarms, from 2025.02
    /// (commit b2fcd10): `PREFLIGHT_TIMEOUT_MS` 30000 (@2025.12:platform_defaults.h ~l.175;
    /// supervisor.c ~l.139-146).
    pub fn preflight_timeout(self) -> Option<Duration> {
        match self {
            Self::V2023_02 | Self::V2023_06 => None,
            _ => Some(Duration::from_millis(30_000)),
        }
    }

    /// True from 2024.10: Landed is a state where the motors may run
    /// (`supervisorAreMotorsAllowedToRun`, @2025.12:supervisor.c ~l.473-479; absent in
    /// @2023.06:supervisor.c ~l.362-367).
    pub fn motors_allowed_when_landed(self) -> bool {
        !matches!(self, Self::V2023_02 | Self::V2023_06)
    }

    /// Which transition table the supervisor uses.
    pub(crate) fn state_table(self) -> StateTable {
        match self {
            Self::V2023_02 => StateTable::None,
            Self::V2023_06 => StateTable::V2023_06,
            _ => StateTable::V2025,
        }
    }

    /// The reply length of platform ch 0 "arm" (`[01][success][isArmed]` truncated to
    /// `p->size`), or `None` when the command does not exist and the packet is echoed as is.
    /// Arming was added in 2023.06 (commit 449b246) with `p->size = 2`, so `isArmed` never
    /// left the Crazyflie (@2023.06:src/modules/src/platformservice.c ~l.129-136,
    /// @2025.12 ~l.134-141); 2026.04 sends all 3 bytes (@2026.04 ~l.137-152). 2023.02 echoes
    /// every ch 0 packet it does not know (@2023.02:platformservice.c ~l.96-99, 115-128).
    pub fn platform_arm_reply_len(self) -> Option<usize> {
        match self {
            Self::V2023_02 => None,
            Self::V2023_06 | Self::V2025 => Some(2),
            Self::V2026_04 | Self::Brushless2026 => Some(3),
        }
    }

    /// Like [`Self::platform_arm_reply_len`] for "recover" (added in 2024.10, commit 971eeb2;
    /// @2025.12:platformservice.c ~l.143-149, @2026.04 ~l.154-162).
    pub fn platform_recover_reply_len(self) -> Option<usize> {
        match self {
            Self::V2023_02 | Self::V2023_06 => None,
            Self::V2025 => Some(2),
            Self::V2026_04 | Self::Brushless2026 => Some(3),
        }
    }

    /// True when platform ch 0 "user notification" exists (2025.09, commit 4841884;
    /// @2025.12:platformservice.c ~l.151-159); older firmware echoes the request.
    pub fn has_user_notification(self) -> bool {
        matches!(self, Self::V2025 | Self::V2026_04 | Self::Brushless2026)
    }

    /// True when the generic setpoint types 8/9/10 (velocity world, z-distance, hover without
    /// the yaw negation) exist: protocol ≥ 9 (2025.02). Older firmware zeroes the setpoint
    /// and decodes nothing for an unknown type, then still applies it at CRTP priority: an
    /// all-zero, motors-off setpoint (@2023.06:src/modules/src/crtp_commander_generic.c
    /// ~l.414-431; crtp_commander.c `commanderCrtpCB`).
    pub fn has_current_setpoint_types(self) -> bool {
        self.protocol_version() >= 9
    }

    /// True when generic type 11 (manual) exists: protocol ≥ 10 (2025.09).
    pub fn has_manual_setpoint(self) -> bool {
        self.protocol_version() >= 10
    }

    /// True when HL commands 11 (SPIRAL) and 12 (GO_TO_2) exist: protocol ≥ 8 (2024.10);
    /// older firmware answers ENOEXEC (@2023.06:crtp_commander_high_level.c ~l.130-142, the
    /// `default:` of `handleCommand`).
    pub fn has_go_to_2(self) -> bool {
        self.protocol_version() >= 8
    }

    /// True when HL command 13 (START_TRAJECTORY_2) exists: protocol ≥ 10.
    pub fn has_start_trajectory_2(self) -> bool {
        self.protocol_version() >= 10
    }

    /// Which `supervisor.info` bits this release fills (`updateLogData`): bits 0-5 in 2023.06
    /// (@2023.06:supervisor.c ~l.284-308), + bit 6 locked from 2023.11 (commit d843555), + bit 7
    /// crashed from 2024.10, + bits 8-10 HL state from 2025.09 (commit b05695e)
    /// (@2025.12:supervisor.c ~l.374-417).
    pub fn info_bits_mask(self) -> u16 {
        match self {
            Self::V2023_02 | Self::V2023_06 => 0x003F,
            _ => 0x07FF,
        }
    }
}

/// The supervisor transition table of a release.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum StateTable {
    /// 2023.02: no state machine.
    None,
    /// @2023.06:src/modules/src/supervisor_state_machine.c ~l.70-250.
    V2023_06,
    /// @2025.12 (= @2026.04):src/modules/src/supervisor_state_machine.c ~l.68-299.
    V2025,
}
