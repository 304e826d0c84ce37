//! Generic setpoints on port 7 channel 0 (§4.2: stop, velocity-world, z-distance, hover,
//! position, full state, manual) and the notify-setpoint-stop meta command on channel 1
//! (§4.3). CPPM (3) and alt-hold (4) are not produced or decoded (`UnexpectedCode`).

use super::quat::CompressedQuat;
use super::wire::{neg_wire, Reader, Writer};
use super::{CrtpError, CrtpPort, Payload};

total_enum! {
    /// Byte 0 of a port-7 ch-0 setpoint.
    pub enum GenericType {
        /// 0: stop (all-zero setpoint, motors off).
        Stop = 0,
        /// 1: legacy velocity-world (firmware negates yaw rate).
        VelocityWorldLegacy = 1,
        /// 2: legacy z-distance (firmware negates yaw rate).
        ZDistanceLegacy = 2,
        /// 3: CPPM emulation (not modelled).
        Cppm = 3,
        /// 4: alt-hold (not modelled: its yaw-rate sign changed between firmware releases).
        AltHold = 4,
        /// 5: legacy hover (firmware negates yaw rate).
        HoverLegacy = 5,
        /// 6: full state.
        FullState = 6,
        /// 7: position.
        Position = 7,
        /// 8: velocity-world, protocol ≥ 9.
        VelocityWorld = 8,
        /// 9: z-distance, protocol ≥ 9.
        ZDistance = 9,
        /// 10: hover, protocol ≥ 9.
        Hover = 10,
        /// 11: manual, protocol ≥ 10.
        Manual = 11,
    }
}

/// Which type code a velocity/z-distance/hover setpoint uses on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SetpointForm {
    /// Types 1/2/5 (any protocol). The firmware negates the yaw rate, so the encoder sends
    /// `-yaw_rate_dps` and the parser negates back.
    Legacy,
    /// Types 8/9/10 (protocol ≥ 9). Yaw rate sent unchanged.
    Current,
}

/// Velocity in the world frame (types 1/8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityWorldSetpoint {
    /// World x velocity, m/s.
    pub vx_mps: f32,
    /// World y velocity, m/s.
    pub vy_mps: f32,
    /// World z velocity (up), m/s.
    pub vz_mps: f32,
    /// Yaw rate, deg/s, counter-clockwise-positive.
    pub yaw_rate_dps: f32,
}

/// Attitude plus absolute height (types 2/9).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZDistanceSetpoint {
    /// Roll, degrees, firmware sign (wire unchanged).
    pub roll_deg: f32,
    /// Pitch, degrees, firmware sign (wire unchanged; cflib does not negate here either).
    pub pitch_deg: f32,
    /// Yaw rate, deg/s, counter-clockwise-positive.
    pub yaw_rate_dps: f32,
    /// Absolute height, m.
    pub z_m: f32,
}

/// Body-frame velocity plus absolute height (types 5/10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoverSetpoint {
    /// Body x velocity (forward), m/s.
    pub vx_mps: f32,
    /// Body y velocity (left), m/s.
    pub vy_mps: f32,
    /// Yaw rate, deg/s, counter-clockwise-positive.
    pub yaw_rate_dps: f32,
    /// Absolute height, m.
    pub z_m: f32,
}

/// Absolute world position and heading (type 7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionSetpoint {
    /// World x, m.
    pub x_m: f32,
    /// World y, m.
    pub y_m: f32,
    /// World z (up), m.
    pub z_m: f32,
    /// Absolute yaw, **degrees**, counter-clockwise-positive.
    pub yaw_deg: f32,
}

/// Manual attitude + thrust (type 11, protocol ≥ 10). Pitch and yaw rate are sent
/// unchanged (the firmware negates neither here); cflib's `send_setpoint_manual(pitch=p)`
/// sends `-p`, i.e. our `pitch_deg = -p`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ManualSetpoint {
    /// Roll, degrees (deg/s when `rate_mode`), firmware sign.
    pub roll_deg: f32,
    /// Pitch, degrees (deg/s when `rate_mode`), firmware sign.
    pub pitch_deg: f32,
    /// Yaw rate, deg/s, counter-clockwise-positive.
    pub yaw_rate_dps: f32,
    /// Raw thrust.
    pub thrust_pwm: u16,
    /// True: roll/pitch are rates.
    pub rate_mode: bool,
}

impl ManualSetpoint {
    /// cflib's percent → raw mapping: `trunc(10001 + 0.01·pct·(60000 − 10001))`, pct clamped 0-100.
    pub fn thrust_from_percent(pct: f32) -> u16 {
        let p = if pct.is_finite() {
            pct.clamp(0.0, 100.0)
        } else {
            0.0
        };
        (10001.0 + 0.01 * f64::from(p) * 49999.0) as u16
    }
}

/// Three wire integers in thousandths of an SI unit (mm, mm/s, mm/s², mrad/s).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct MilliVec3 {
    /// x (or roll-rate) component.
    pub x: i16,
    /// y (or pitch-rate) component.
    pub y: i16,
    /// z (or yaw-rate) component.
    pub z: i16,
}

impl MilliVec3 {
    /// From SI units (m, m/s, m/s², rad/s): ×1000, rounded to nearest, saturating at i16
    /// (cflib truncates instead; for 0.1 m the two agree: 100).
    pub fn from_si(x: f32, y: f32, z: f32) -> MilliVec3 {
        let c = |v: f32| (v * 1000.0).round() as i16;
        MilliVec3 {
            x: c(x),
            y: c(y),
            z: c(z),
        }
    }
    /// Back to SI units (÷1000).
    pub fn to_si(self) -> [f32; 3] {
        [self.x, self.y, self.z].map(|v| f32::from(v) / 1000.0)
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, CrtpError> {
        Ok(MilliVec3 {
            x: r.i16()?,
            y: r.i16()?,
            z: r.i16()?,
        })
    }
    fn write(&self, w: &mut Writer<'_>) -> Result<(), CrtpError> {
        w.i16(self.x)?;
        w.i16(self.y)?;
        w.i16(self.z)
    }
}

/// Full state (type 6): world position/velocity/acceleration, attitude, body rates.
/// Body rates are **milliradians/s** (the firmware's unit; cflib's docstring says deg/s but
/// it multiplies its argument by 1000, so pass rad/s to `MilliVec3::from_si`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FullStateSetpoint {
    /// Position, mm (world).
    pub pos_mm: MilliVec3,
    /// Velocity, mm/s (world).
    pub vel_mmps: MilliVec3,
    /// Acceleration, mm/s² (world).
    pub acc_mmps2: MilliVec3,
    /// Attitude, compressed.
    pub attitude: CompressedQuat,
    /// Roll (x), pitch (y), yaw (z) rates, mrad/s.
    pub rate_mradps: MilliVec3,
}

/// A port-7 ch-0 setpoint, every modelled wire form. Parse accepts all of them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GenericSetpoint {
    /// Type 0.
    Stop,
    /// Types 1 (legacy) / 8.
    VelocityWorld(SetpointForm, VelocityWorldSetpoint),
    /// Types 2 (legacy) / 9.
    ZDistance(SetpointForm, ZDistanceSetpoint),
    /// Types 5 (legacy) / 10.
    Hover(SetpointForm, HoverSetpoint),
    /// Type 7.
    Position(PositionSetpoint),
    /// Type 6.
    FullState(FullStateSetpoint),
    /// Type 11.
    Manual(ManualSetpoint),
}

impl GenericSetpoint {
    /// The type byte this setpoint is sent with.
    pub fn type_code(&self) -> GenericType {
        use SetpointForm::*;
        match self {
            Self::Stop => GenericType::Stop,
            Self::VelocityWorld(Legacy, _) => GenericType::VelocityWorldLegacy,
            Self::VelocityWorld(Current, _) => GenericType::VelocityWorld,
            Self::ZDistance(Legacy, _) => GenericType::ZDistanceLegacy,
            Self::ZDistance(Current, _) => GenericType::ZDistance,
            Self::Hover(Legacy, _) => GenericType::HoverLegacy,
            Self::Hover(Current, _) => GenericType::Hover,
            Self::Position(_) => GenericType::Position,
            Self::FullState(_) => GenericType::FullState,
            Self::Manual(_) => GenericType::Manual,
        }
    }
}

/// Yaw-rate wire conversion for a form (an involution, zero → +0.0 when negating).
fn yaw_wire(form: SetpointForm, v: f32) -> f32 {
    match form {
        SetpointForm::Legacy => neg_wire(v),
        SetpointForm::Current => v,
    }
}

impl Payload for GenericSetpoint {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        use SetpointForm::*;
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        let form = match GenericType::from(code) {
            GenericType::VelocityWorldLegacy | GenericType::ZDistanceLegacy => Legacy,
            GenericType::HoverLegacy => Legacy,
            _ => Current,
        };
        let v = match GenericType::from(code) {
            GenericType::Stop => Self::Stop,
            GenericType::VelocityWorldLegacy | GenericType::VelocityWorld => {
                let (vx_mps, vy_mps, vz_mps) = (r.f32()?, r.f32()?, r.f32()?);
                let yaw_rate_dps = yaw_wire(form, r.f32()?);
                Self::VelocityWorld(
                    form,
                    VelocityWorldSetpoint {
                        vx_mps,
                        vy_mps,
                        vz_mps,
                        yaw_rate_dps,
                    },
                )
            }
            GenericType::ZDistanceLegacy | GenericType::ZDistance => {
                let (roll_deg, pitch_deg) = (r.f32()?, r.f32()?);
                let yaw_rate_dps = yaw_wire(form, r.f32()?);
                let z_m = r.f32()?;
                Self::ZDistance(
                    form,
                    ZDistanceSetpoint {
                        roll_deg,
                        pitch_deg,
                        yaw_rate_dps,
                        z_m,
                    },
                )
            }
            GenericType::HoverLegacy | GenericType::Hover => {
                let (vx_mps, vy_mps) = (r.f32()?, r.f32()?);
                let yaw_rate_dps = yaw_wire(form, r.f32()?);
                let z_m = r.f32()?;
                Self::Hover(
                    form,
                    HoverSetpoint {
                        vx_mps,
                        vy_mps,
                        yaw_rate_dps,
                        z_m,
                    },
                )
            }
            GenericType::Position => Self::Position(PositionSetpoint {
                x_m: r.f32()?,
                y_m: r.f32()?,
                z_m: r.f32()?,
                yaw_deg: r.f32()?,
            }),
            GenericType::FullState => Self::FullState(FullStateSetpoint {
                pos_mm: MilliVec3::read(&mut r)?,
                vel_mmps: MilliVec3::read(&mut r)?,
                acc_mmps2: MilliVec3::read(&mut r)?,
                attitude: CompressedQuat(r.u32()?),
                rate_mradps: MilliVec3::read(&mut r)?,
            }),
            GenericType::Manual => Self::Manual(ManualSetpoint {
                roll_deg: r.f32()?,
                pitch_deg: r.f32()?,
                yaw_rate_dps: r.f32()?,
                thrust_pwm: r.u16()?,
                rate_mode: r.bool()?,
            }),
            GenericType::Cppm | GenericType::AltHold | GenericType::Unknown(_) => {
                return Err(CrtpError::UnexpectedCode { code })
            }
        };
        r.finish()?;
        Ok(v)
    }

    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.u8(self.type_code().into())?;
        match *self {
            Self::Stop => {}
            Self::VelocityWorld(form, s) => {
                for v in [s.vx_mps, s.vy_mps, s.vz_mps, yaw_wire(form, s.yaw_rate_dps)] {
                    w.f32(v)?;
                }
            }
            Self::ZDistance(form, s) => {
                for v in [
                    s.roll_deg,
                    s.pitch_deg,
                    yaw_wire(form, s.yaw_rate_dps),
                    s.z_m,
                ] {
                    w.f32(v)?;
                }
            }
            Self::Hover(form, s) => {
                for v in [s.vx_mps, s.vy_mps, yaw_wire(form, s.yaw_rate_dps), s.z_m] {
                    w.f32(v)?;
                }
            }
            Self::Position(s) => {
                for v in [s.x_m, s.y_m, s.z_m, s.yaw_deg] {
                    w.f32(v)?;
                }
            }
            Self::FullState(s) => {
                s.pos_mm.write(&mut w)?;
                s.vel_mmps.write(&mut w)?;
                s.acc_mmps2.write(&mut w)?;
                w.u32(s.attitude.0)?;
                s.rate_mradps.write(&mut w)?;
            }
            Self::Manual(s) => {
                for v in [s.roll_deg, s.pitch_deg, s.yaw_rate_dps] {
                    w.f32(v)?;
                }
                w.u16(s.thrust_pwm)?;
                w.bool(s.rate_mode)?;
            }
        }
        Ok(w.done())
    }

    fn buffer_len(&self) -> usize {
        match self {
            Self::Stop => 1,
            Self::FullState(_) => 29,
            Self::Manual(_) => 16,
            _ => 17,
        }
    }
}
impl_message!(GenericSetpoint, CrtpPort::GenericSetpoint, 0);

/// Notify-setpoint-stop (port 7 ch 1, `[00][u32 remain_valid_ms]`): relaxes the low-level
/// setpoint priority so the high-level commander's output wins again. The firmware ignores
/// the argument.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct NotifySetpointStop {
    /// How long the last setpoint stays valid, ms (ignored by current firmware).
    pub remain_valid_ms: u32,
}

impl NotifySetpointStop {
    /// Meta-command code.
    pub const CODE: u8 = 0;
}

impl Payload for NotifySetpointStop {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        if code != Self::CODE {
            return Err(CrtpError::UnexpectedCode { code });
        }
        let v = NotifySetpointStop {
            remain_valid_ms: r.u32()?,
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, 5)?;
        w.u8(Self::CODE)?;
        w.u32(self.remain_valid_ms)?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        5
    }
}
impl_message!(NotifySetpointStop, CrtpPort::GenericSetpoint, 1);
