//! High-level commander commands on port 8 channel 0 (§4.4: group mask, take-off/land in
//! all three forms, stop, go-to old/`_2`, spiral, define/start trajectory old/`_2`) and the
//! firmware's 4-byte reply. Which form to send for a protocol version is [`super::intent`]'s job.
//! Angles are radians, counter-clockwise-positive; positions metres in the world frame.

use super::wire::{Reader, Writer};
use super::{CrtpError, CrtpPort, FwStatus, Payload};

total_enum! {
    /// Byte 0 of a port-8 command (and of its reply).
    pub enum HlCode {
        /// 0.
        SetGroupMask = 0,
        /// 1 (deprecated, still handled).
        TakeoffOld = 1,
        /// 2 (deprecated, still handled).
        LandOld = 2,
        /// 3.
        Stop = 3,
        /// 4 (protocol < 8).
        GoToOld = 4,
        /// 5 (protocol < 10).
        StartTrajectoryOld = 5,
        /// 6.
        DefineTrajectory = 6,
        /// 7.
        Takeoff2 = 7,
        /// 8.
        Land2 = 8,
        /// 9.
        TakeoffWithVelocity = 9,
        /// 10.
        LandWithVelocity = 10,
        /// 11 (protocol ≥ 8).
        Spiral = 11,
        /// 12 (protocol ≥ 8).
        GoTo2 = 12,
        /// 13 (protocol ≥ 10).
        StartTrajectory2 = 13,
    }
}

total_enum! {
    /// Where a trajectory is stored.
    pub enum TrajectoryLocation {
        /// 0: invalid.
        Invalid = 0,
        /// 1: trajectory memory.
        Memory = 1,
    }
}

total_enum! {
    /// Trajectory encoding.
    pub enum TrajectoryKind {
        /// 0: poly4d pieces (132 bytes each).
        Poly4d = 0,
        /// 1: compressed.
        Compressed = 1,
    }
}

/// Old take-off/land (codes 1/2): `[mask][f32 height][f32 duration]`; keeps the current yaw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TakeoffLandOld {
    /// Group mask (0 = all).
    pub group_mask: u8,
    /// Absolute target height, m.
    pub height_m: f32,
    /// Duration, s.
    pub duration_s: f32,
}

/// Take-off/land `_2` (codes 7/8): `[mask][f32 height][f32 yaw][u8 use_current_yaw][f32 duration]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TakeoffLand2 {
    /// Group mask (0 = all).
    pub group_mask: u8,
    /// Absolute target height, m.
    pub height_m: f32,
    /// Target yaw, rad (ignored when `use_current_yaw`).
    pub yaw_rad: f32,
    /// Keep the current yaw.
    pub use_current_yaw: bool,
    /// Duration, s.
    pub duration_s: f32,
}

/// Take-off/land with velocity (codes 9/10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TakeoffLandVelocity {
    /// Group mask (0 = all).
    pub group_mask: u8,
    /// Target height, m (relative to current if `height_is_relative`).
    pub height_m: f32,
    /// Height is relative.
    pub height_is_relative: bool,
    /// Target yaw, rad.
    pub yaw_rad: f32,
    /// Keep the current yaw.
    pub use_current_yaw: bool,
    /// Vertical speed, m/s.
    pub velocity_mps: f32,
}

/// Go-to. `linear` exists only in the `_2` form (code 12); the old form (code 4) has no such
/// byte and parses with `linear = false`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoTo {
    /// Group mask (0 = all).
    pub group_mask: u8,
    /// Target is relative to the current position/yaw.
    pub relative: bool,
    /// Linear (not smooth) interpolation; `_2` form only.
    pub linear: bool,
    /// Target x, m.
    pub x_m: f32,
    /// Target y, m.
    pub y_m: f32,
    /// Target z, m.
    pub z_m: f32,
    /// Target yaw, rad.
    pub yaw_rad: f32,
    /// Duration, s.
    pub duration_s: f32,
}

/// Spiral (code 11).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spiral {
    /// Group mask (0 = all).
    pub group_mask: u8,
    /// Sideways.
    pub sideways: bool,
    /// Clockwise.
    pub clockwise: bool,
    /// Swept angle, rad.
    pub phi_rad: f32,
    /// Start radius, m.
    pub r0_m: f32,
    /// End radius, m.
    pub rf_m: f32,
    /// Height change, m.
    pub dz_m: f32,
    /// Duration, s.
    pub duration_s: f32,
}

/// Start trajectory. The old form (code 5) has one `relative` byte, which shifts position
/// only: it maps to `relative_position` (parsed with `relative_yaw = false`; emitting the old
/// form with `relative_yaw` is an error). The `_2` form (code 13) has both flags.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartTrajectory {
    /// Group mask (0 = all).
    pub group_mask: u8,
    /// Shift the trajectory to the current position.
    pub relative_position: bool,
    /// Shift the trajectory to the current yaw.
    pub relative_yaw: bool,
    /// Fly it backwards.
    pub reversed: bool,
    /// Trajectory id (< 31).
    pub trajectory_id: u8,
    /// Time scale (1 = as defined).
    pub time_scale: f32,
}

/// Define trajectory (code 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct DefineTrajectory {
    /// Trajectory id (< 31, else the firmware answers ENOEXEC).
    pub trajectory_id: u8,
    /// Where it is stored.
    pub location: TrajectoryLocation,
    /// Encoding.
    pub kind: TrajectoryKind,
    /// Byte offset into trajectory memory.
    pub offset_bytes: u32,
    /// Number of pieces.
    pub n_pieces: u8,
}

/// Which wire form a go-to / start-trajectory uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HlForm {
    /// Old code (4 / 5).
    Old,
    /// `_2` code (12 / 13).
    V2,
}

/// Every port-8 host→CF command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HlCommand {
    /// 0: set the group mask.
    SetGroupMask {
        /// New mask.
        group_mask: u8,
    },
    /// 1.
    TakeoffOld(TakeoffLandOld),
    /// 2.
    LandOld(TakeoffLandOld),
    /// 3: stop (planner idle → motors-off setpoint).
    Stop {
        /// Group mask.
        group_mask: u8,
    },
    /// 4 / 12.
    GoTo(HlForm, GoTo),
    /// 5 / 13.
    StartTrajectory(HlForm, StartTrajectory),
    /// 6.
    DefineTrajectory(DefineTrajectory),
    /// 7.
    Takeoff2(TakeoffLand2),
    /// 8.
    Land2(TakeoffLand2),
    /// 9.
    TakeoffWithVelocity(TakeoffLandVelocity),
    /// 10.
    LandWithVelocity(TakeoffLandVelocity),
    /// 11.
    Spiral(Spiral),
}

impl HlCommand {
    /// The command byte.
    pub fn code(&self) -> HlCode {
        match self {
            Self::SetGroupMask { .. } => HlCode::SetGroupMask,
            Self::TakeoffOld(_) => HlCode::TakeoffOld,
            Self::LandOld(_) => HlCode::LandOld,
            Self::Stop { .. } => HlCode::Stop,
            Self::GoTo(HlForm::Old, _) => HlCode::GoToOld,
            Self::GoTo(HlForm::V2, _) => HlCode::GoTo2,
            Self::StartTrajectory(HlForm::Old, _) => HlCode::StartTrajectoryOld,
            Self::StartTrajectory(HlForm::V2, _) => HlCode::StartTrajectory2,
            Self::DefineTrajectory(_) => HlCode::DefineTrajectory,
            Self::Takeoff2(_) => HlCode::Takeoff2,
            Self::Land2(_) => HlCode::Land2,
            Self::TakeoffWithVelocity(_) => HlCode::TakeoffWithVelocity,
            Self::LandWithVelocity(_) => HlCode::LandWithVelocity,
            Self::Spiral(_) => HlCode::Spiral,
        }
    }
}

fn read_tlo(r: &mut Reader<'_>) -> Result<TakeoffLandOld, CrtpError> {
    Ok(TakeoffLandOld {
        group_mask: r.u8()?,
        height_m: r.f32()?,
        duration_s: r.f32()?,
    })
}
fn read_tl2(r: &mut Reader<'_>) -> Result<TakeoffLand2, CrtpError> {
    Ok(TakeoffLand2 {
        group_mask: r.u8()?,
        height_m: r.f32()?,
        yaw_rad: r.f32()?,
        use_current_yaw: r.bool()?,
        duration_s: r.f32()?,
    })
}
fn read_tlv(r: &mut Reader<'_>) -> Result<TakeoffLandVelocity, CrtpError> {
    Ok(TakeoffLandVelocity {
        group_mask: r.u8()?,
        height_m: r.f32()?,
        height_is_relative: r.bool()?,
        yaw_rad: r.f32()?,
        use_current_yaw: r.bool()?,
        velocity_mps: r.f32()?,
    })
}

impl Payload for HlCommand {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        let v = match HlCode::from(code) {
            HlCode::SetGroupMask => Self::SetGroupMask {
                group_mask: r.u8()?,
            },
            HlCode::TakeoffOld => Self::TakeoffOld(read_tlo(&mut r)?),
            HlCode::LandOld => Self::LandOld(read_tlo(&mut r)?),
            HlCode::Stop => Self::Stop {
                group_mask: r.u8()?,
            },
            HlCode::GoToOld | HlCode::GoTo2 => {
                let v2 = HlCode::from(code) == HlCode::GoTo2;
                let group_mask = r.u8()?;
                let relative = r.bool()?;
                let linear = if v2 { r.bool()? } else { false };
                let form = if v2 { HlForm::V2 } else { HlForm::Old };
                Self::GoTo(
                    form,
                    GoTo {
                        group_mask,
                        relative,
                        linear,
                        x_m: r.f32()?,
                        y_m: r.f32()?,
                        z_m: r.f32()?,
                        yaw_rad: r.f32()?,
                        duration_s: r.f32()?,
                    },
                )
            }
            HlCode::StartTrajectoryOld => {
                let group_mask = r.u8()?;
                let relative = r.bool()?;
                Self::StartTrajectory(
                    HlForm::Old,
                    StartTrajectory {
                        group_mask,
                        relative_position: relative,
                        relative_yaw: false,
                        reversed: r.bool()?,
                        trajectory_id: r.u8()?,
                        time_scale: r.f32()?,
                    },
                )
            }
            HlCode::StartTrajectory2 => Self::StartTrajectory(
                HlForm::V2,
                StartTrajectory {
                    group_mask: r.u8()?,
                    relative_position: r.bool()?,
                    relative_yaw: r.bool()?,
                    reversed: r.bool()?,
                    trajectory_id: r.u8()?,
                    time_scale: r.f32()?,
                },
            ),
            HlCode::DefineTrajectory => Self::DefineTrajectory(DefineTrajectory {
                trajectory_id: r.u8()?,
                location: r.u8()?.into(),
                kind: r.u8()?.into(),
                offset_bytes: r.u32()?,
                n_pieces: r.u8()?,
            }),
            HlCode::Takeoff2 => Self::Takeoff2(read_tl2(&mut r)?),
            HlCode::Land2 => Self::Land2(read_tl2(&mut r)?),
            HlCode::TakeoffWithVelocity => Self::TakeoffWithVelocity(read_tlv(&mut r)?),
            HlCode::LandWithVelocity => Self::LandWithVelocity(read_tlv(&mut r)?),
            HlCode::Spiral => Self::Spiral(Spiral {
                group_mask: r.u8()?,
                sideways: r.bool()?,
                clockwise: r.bool()?,
                phi_rad: r.f32()?,
                r0_m: r.f32()?,
                rf_m: r.f32()?,
                dz_m: r.f32()?,
                duration_s: r.f32()?,
            }),
            HlCode::Unknown(_) => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(v)
    }

    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.u8(self.code().into())?;
        match *self {
            Self::SetGroupMask { group_mask } | Self::Stop { group_mask } => w.u8(group_mask)?,
            Self::TakeoffOld(t) | Self::LandOld(t) => {
                w.u8(t.group_mask)?;
                w.f32(t.height_m)?;
                w.f32(t.duration_s)?;
            }
            Self::GoTo(form, g) => {
                w.u8(g.group_mask)?;
                w.bool(g.relative)?;
                match form {
                    HlForm::V2 => w.bool(g.linear)?,
                    HlForm::Old if g.linear => {
                        return Err(CrtpError::InvalidField {
                            field: "linear go-to in old form",
                        })
                    }
                    HlForm::Old => {}
                }
                for v in [g.x_m, g.y_m, g.z_m, g.yaw_rad, g.duration_s] {
                    w.f32(v)?;
                }
            }
            Self::StartTrajectory(form, s) => {
                w.u8(s.group_mask)?;
                match form {
                    HlForm::Old if s.relative_yaw => {
                        return Err(CrtpError::InvalidField {
                            field: "relative yaw in old start-trajectory",
                        })
                    }
                    HlForm::Old => w.bool(s.relative_position)?,
                    HlForm::V2 => {
                        w.bool(s.relative_position)?;
                        w.bool(s.relative_yaw)?;
                    }
                }
                w.bool(s.reversed)?;
                w.u8(s.trajectory_id)?;
                w.f32(s.time_scale)?;
            }
            Self::DefineTrajectory(d) => {
                w.u8(d.trajectory_id)?;
                w.u8(d.location.into())?;
                w.u8(d.kind.into())?;
                w.u32(d.offset_bytes)?;
                w.u8(d.n_pieces)?;
            }
            Self::Takeoff2(t) | Self::Land2(t) => {
                w.u8(t.group_mask)?;
                w.f32(t.height_m)?;
                w.f32(t.yaw_rad)?;
                w.bool(t.use_current_yaw)?;
                w.f32(t.duration_s)?;
            }
            Self::TakeoffWithVelocity(t) | Self::LandWithVelocity(t) => {
                w.u8(t.group_mask)?;
                w.f32(t.height_m)?;
                w.bool(t.height_is_relative)?;
                w.f32(t.yaw_rad)?;
                w.bool(t.use_current_yaw)?;
                w.f32(t.velocity_mps)?;
            }
            Self::Spiral(s) => {
                w.u8(s.group_mask)?;
                w.bool(s.sideways)?;
                w.bool(s.clockwise)?;
                for v in [s.phi_rad, s.r0_m, s.rf_m, s.dz_m, s.duration_s] {
                    w.f32(v)?;
                }
            }
        }
        Ok(w.done())
    }

    fn buffer_len(&self) -> usize {
        match self {
            Self::SetGroupMask { .. } | Self::Stop { .. } => 2,
            Self::TakeoffOld(_) | Self::LandOld(_) => 10,
            Self::GoTo(HlForm::Old, _) => 23,
            Self::GoTo(HlForm::V2, _) => 24,
            Self::StartTrajectory(HlForm::Old, _) => 9,
            Self::StartTrajectory(HlForm::V2, _) => 10,
            Self::DefineTrajectory(_) => 9,
            Self::Takeoff2(_) | Self::Land2(_) => 15,
            Self::TakeoffWithVelocity(_) | Self::LandWithVelocity(_) => 16,
            Self::Spiral(_) => 24,
        }
    }
}
impl_message!(HlCommand, CrtpPort::HighLevel, 0);

/// The firmware's answer to every HL command (port 8 ch 0, 4 bytes): the first three
/// request bytes echoed, then the result (0 ok, EBUSY 16 while the supervisor blocks flight,
/// ENOEXEC 8, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct HlReply {
    /// Echoed command byte.
    pub code: HlCode,
    /// Echoed request bytes 1 and 2.
    pub echo: [u8; 2],
    /// Result.
    pub status: FwStatus,
}

impl Payload for HlReply {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let v = HlReply {
            code: r.u8()?.into(),
            echo: r.array()?,
            status: r.u8()?.into(),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, 4)?;
        w.u8(self.code.into())?;
        w.put(&self.echo)?;
        w.u8(self.status.into())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        4
    }
}
impl_message!(HlReply, CrtpPort::HighLevel, 0);
