//! Protocol-version-dependent encoding: [`ProtocolVersion`] and the "intent" types whose
//! wire form depends on it ([`SetpointIntent`], [`HlIntent`], [`SafetyIntent`]). The choice is
//! an explicit input; parsing (in the per-port modules) accepts every wire form.

use super::commander::RpytSetpoint;
use super::generic::{
    FullStateSetpoint, GenericSetpoint, HoverSetpoint, ManualSetpoint, NotifySetpointStop,
    PositionSetpoint, SetpointForm, VelocityWorldSetpoint, ZDistanceSetpoint,
};
use super::hl::{
    DefineTrajectory, GoTo, HlCommand, HlForm, StartTrajectory, TakeoffLand2, TakeoffLandOld,
};
use super::localization::LocGeneric;
use super::platform::PlatformCommand;
use super::supervisor::SupervisorCommand;
use super::{CrtpError, CrtpPacket, Message};

/// The Crazyflie's CRTP protocol version (port 13 ch 1 query; 12 for firmware 2026.04+).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ProtocolVersion(pub u8);

impl ProtocolVersion {
    /// The newest version this codec knows (firmware 2026.08).
    pub const LATEST: ProtocolVersion = ProtocolVersion(12);

    /// From the firmware's i32 reply (negative → 0, > 255 → 255).
    pub fn from_reply(version: i32) -> Self {
        ProtocolVersion(version.clamp(0, 255) as u8)
    }
    /// ≥ 4: TOC v2, and (our choice, matching cflib, which always sends them) the
    /// take-off/land `_2` codes 7/8. Below 4 the old codes 1/2 are used.
    pub fn has_toc_v2(self) -> bool {
        self.0 >= 4
    }
    /// ≥ 8: GO_TO_2 (12) and spiral; below, GO_TO (4).
    pub fn has_go_to_2(self) -> bool {
        self.0 >= 8
    }
    /// ≥ 9: generic types 8/9/10 (yaw rate not negated); below, 1/2/5.
    pub fn has_new_setpoint_types(self) -> bool {
        self.0 >= 9
    }
    /// ≥ 10: manual setpoint (11) and START_TRAJECTORY_2 (13).
    pub fn has_manual_and_trajectory_2(self) -> bool {
        self.0 >= 10
    }
    /// ≥ 12: the supervisor port 9; below, the platform/localization fallbacks.
    pub fn has_supervisor_port(self) -> bool {
        self.0 >= 12
    }
    fn unsupported(self) -> CrtpError {
        CrtpError::UnsupportedByProtocol { version: self.0 }
    }
}

/// A low-level setpoint as the daemon means it (firmware-sign values; see [`crate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SetpointIntent {
    /// Port 3 legacy RPYT (same bytes in every version).
    Rpyt(RpytSetpoint),
    /// Generic type 0.
    Stop,
    /// Type 8 (≥ 9) or 1 (yaw rate negated on the wire).
    VelocityWorld(VelocityWorldSetpoint),
    /// Type 9 (≥ 9) or 2 (yaw rate negated).
    ZDistance(ZDistanceSetpoint),
    /// Type 10 (≥ 9) or 5 (yaw rate negated).
    Hover(HoverSetpoint),
    /// Type 7.
    Position(PositionSetpoint),
    /// Type 6.
    FullState(FullStateSetpoint),
    /// Type 11; `UnsupportedByProtocol` below 10.
    Manual(ManualSetpoint),
    /// Port 7 ch 1 notify-setpoint-stop.
    NotifyStop(NotifySetpointStop),
}

impl SetpointIntent {
    /// The packet for `proto`.
    pub fn encode(&self, proto: ProtocolVersion) -> Result<CrtpPacket, CrtpError> {
        let form = if proto.has_new_setpoint_types() {
            SetpointForm::Current
        } else {
            SetpointForm::Legacy
        };
        let g = match *self {
            Self::Rpyt(s) => return s.to_packet(),
            Self::NotifyStop(n) => return n.to_packet(),
            Self::Stop => GenericSetpoint::Stop,
            Self::VelocityWorld(s) => GenericSetpoint::VelocityWorld(form, s),
            Self::ZDistance(s) => GenericSetpoint::ZDistance(form, s),
            Self::Hover(s) => GenericSetpoint::Hover(form, s),
            Self::Position(s) => GenericSetpoint::Position(s),
            Self::FullState(s) => GenericSetpoint::FullState(s),
            Self::Manual(_) if !proto.has_manual_and_trajectory_2() => {
                return Err(proto.unsupported())
            }
            Self::Manual(s) => GenericSetpoint::Manual(s),
        };
        g.to_packet()
    }
}

/// Take-off or land as the daemon means it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TakeoffLand {
    /// Group mask (0 = all).
    pub group_mask: u8,
    /// Absolute target height, m.
    pub height_m: f32,
    /// Target yaw, rad; `None` keeps the current yaw (`use_current_yaw = 1`, yaw bytes 0).
    pub yaw_rad: Option<f32>,
    /// Duration, s.
    pub duration_s: f32,
}

impl TakeoffLand {
    fn v2(&self) -> TakeoffLand2 {
        TakeoffLand2 {
            group_mask: self.group_mask,
            height_m: self.height_m,
            yaw_rad: self.yaw_rad.unwrap_or(0.0),
            use_current_yaw: self.yaw_rad.is_none(),
            duration_s: self.duration_s,
        }
    }
    fn old(&self, proto: ProtocolVersion) -> Result<TakeoffLandOld, CrtpError> {
        if self.yaw_rad.is_some() {
            return Err(proto.unsupported());
        }
        Ok(TakeoffLandOld {
            group_mask: self.group_mask,
            height_m: self.height_m,
            duration_s: self.duration_s,
        })
    }
}

/// A high-level command as the daemon means it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HlIntent {
    /// Set the group mask.
    SetGroupMask {
        /// Mask.
        group_mask: u8,
    },
    /// TAKEOFF_2 (≥ 4) or TAKEOFF (yaw must be `None`).
    Takeoff(TakeoffLand),
    /// LAND_2 (≥ 4) or LAND (yaw must be `None`).
    Land(TakeoffLand),
    /// STOP.
    Stop {
        /// Group mask.
        group_mask: u8,
    },
    /// GO_TO_2 (≥ 8) or GO_TO (`linear` must be false).
    GoTo(GoTo),
    /// START_TRAJECTORY_2 (≥ 10) or START_TRAJECTORY (`relative_yaw` must be false).
    StartTrajectory(StartTrajectory),
    /// DEFINE_TRAJECTORY.
    DefineTrajectory(DefineTrajectory),
}

impl HlIntent {
    /// The port-8 command for `proto`.
    pub fn command(&self, proto: ProtocolVersion) -> Result<HlCommand, CrtpError> {
        Ok(match *self {
            Self::SetGroupMask { group_mask } => HlCommand::SetGroupMask { group_mask },
            Self::Stop { group_mask } => HlCommand::Stop { group_mask },
            Self::Takeoff(t) if proto.has_toc_v2() => HlCommand::Takeoff2(t.v2()),
            Self::Takeoff(t) => HlCommand::TakeoffOld(t.old(proto)?),
            Self::Land(t) if proto.has_toc_v2() => HlCommand::Land2(t.v2()),
            Self::Land(t) => HlCommand::LandOld(t.old(proto)?),
            Self::GoTo(g) if proto.has_go_to_2() => HlCommand::GoTo(HlForm::V2, g),
            Self::GoTo(g) if g.linear => return Err(proto.unsupported()),
            Self::GoTo(g) => HlCommand::GoTo(HlForm::Old, g),
            Self::StartTrajectory(s) if proto.has_manual_and_trajectory_2() => {
                HlCommand::StartTrajectory(HlForm::V2, s)
            }
            Self::StartTrajectory(s) if s.relative_yaw => return Err(proto.unsupported()),
            Self::StartTrajectory(s) => HlCommand::StartTrajectory(HlForm::Old, s),
            Self::DefineTrajectory(d) => HlCommand::DefineTrajectory(d),
        })
    }
    /// The packet for `proto`.
    pub fn encode(&self, proto: ProtocolVersion) -> Result<CrtpPacket, CrtpError> {
        self.command(proto)?.to_packet()
    }
}

/// Arming and emergency stop as the daemon means them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SafetyIntent {
    /// Arm (true) / disarm. ≥ 12: port 9 ch 1 `[01][a]`; below: platform port 13 ch 0 `[01][a]`.
    Arm(bool),
    /// Crash recovery. ≥ 12: port 9 `[02]`; below: platform `[02]`.
    Recover,
    /// Emergency stop. ≥ 12: port 9 ch 1 `[03]`; below: localization port 6 ch 1 type 3.
    EmergencyStop,
    /// E-stop watchdog feed. ≥ 12: port 9 ch 1 `[04]`; below: localization type 4.
    EmergencyStopWatchdog,
}

impl SafetyIntent {
    /// The packet for `proto`.
    pub fn encode(&self, proto: ProtocolVersion) -> Result<CrtpPacket, CrtpError> {
        if proto.has_supervisor_port() {
            let c = match *self {
                Self::Arm(arm) => SupervisorCommand::Arm { arm },
                Self::Recover => SupervisorCommand::Recover,
                Self::EmergencyStop => SupervisorCommand::EmergencyStop,
                Self::EmergencyStopWatchdog => SupervisorCommand::EmergencyStopWatchdog,
            };
            return c.to_packet();
        }
        match *self {
            Self::Arm(arm) => PlatformCommand::Arm { arm }.to_packet(),
            Self::Recover => PlatformCommand::Recover.to_packet(),
            Self::EmergencyStop => LocGeneric::EmergencyStop.to_packet(),
            Self::EmergencyStopWatchdog => LocGeneric::EmergencyStopWatchdog.to_packet(),
        }
    }
}
