//! Supervisor port 9 (§4.5, CRTP protocol ≥ 12): ch 1 commands (arm, recover, emergency
//! stop, e-stop watchdog) and their replies; ch 0 state queries and replies, including the
//! u16 state bitfield. The fallback to older ports is [`super::intent::SafetyIntent`]'s job.

use super::wire::{Reader, Writer};
use super::{CrtpError, CrtpPort, Payload};

total_enum! {
    /// Byte 0 of a port-9 ch-1 command.
    pub enum SupervisorCode {
        /// 1.
        Arm = 1,
        /// 2.
        Recover = 2,
        /// 3.
        EmergencyStop = 3,
        /// 4.
        EmergencyStopWatchdog = 4,
    }
}

/// Port 9 ch 1 host→CF commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SupervisorCommand {
    /// `[01][0/1]`: arm (true) or disarm.
    Arm {
        /// Arm when true.
        arm: bool,
    },
    /// `[02]`: crash recovery.
    Recover,
    /// `[03]`: emergency stop (latches until reboot; no reply).
    EmergencyStop,
    /// `[04]`: arm/feed the 1000 ms emergency-stop watchdog (no reply).
    EmergencyStopWatchdog,
}

impl Payload for SupervisorCommand {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        let v = match SupervisorCode::from(code) {
            SupervisorCode::Arm => Self::Arm { arm: r.bool()? },
            SupervisorCode::Recover => Self::Recover,
            SupervisorCode::EmergencyStop => Self::EmergencyStop,
            SupervisorCode::EmergencyStopWatchdog => Self::EmergencyStopWatchdog,
            SupervisorCode::Unknown(_) => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        match *self {
            Self::Arm { arm } => {
                w.u8(SupervisorCode::Arm.into())?;
                w.bool(arm)?;
            }
            Self::Recover => w.u8(SupervisorCode::Recover.into())?,
            Self::EmergencyStop => w.u8(SupervisorCode::EmergencyStop.into())?,
            Self::EmergencyStopWatchdog => w.u8(SupervisorCode::EmergencyStopWatchdog.into())?,
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        match self {
            Self::Arm { .. } => 2,
            _ => 1,
        }
    }
}
impl_message!(SupervisorCommand, CrtpPort::Supervisor, 1);

/// Replies on port 9 ch 1 (CF→host): `[0x81][success][is_armed]`, `[0x82][success][recovered]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SupervisorCommandReply {
    /// Answer to `Arm`.
    Arm {
        /// Request accepted.
        success: bool,
        /// Armed now.
        is_armed: bool,
    },
    /// Answer to `Recover`.
    Recover {
        /// Request accepted.
        success: bool,
        /// Recovered now.
        recovered: bool,
    },
}

impl Payload for SupervisorCommandReply {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        let (a, b) = match code {
            0x81 | 0x82 => (r.bool()?, r.bool()?),
            _ => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(if code == 0x81 {
            Self::Arm {
                success: a,
                is_armed: b,
            }
        } else {
            Self::Recover {
                success: a,
                recovered: b,
            }
        })
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, 3)?;
        let (c, a, b) = match *self {
            Self::Arm { success, is_armed } => (0x81, success, is_armed),
            Self::Recover { success, recovered } => (0x82, success, recovered),
        };
        w.u8(c)?;
        w.bool(a)?;
        w.bool(b)?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        3
    }
}
impl_message!(SupervisorCommandReply, CrtpPort::Supervisor, 1);

total_enum! {
    /// Port 9 ch 0 query codes.
    pub enum SupervisorQuery {
        /// 1.
        CanBeArmed = 1,
        /// 2.
        IsArmed = 2,
        /// 3.
        IsAutoArmed = 3,
        /// 4.
        CanFly = 4,
        /// 5.
        IsFlying = 5,
        /// 6.
        IsTumbled = 6,
        /// 7.
        IsLocked = 7,
        /// 8.
        IsCrashed = 8,
        /// 9.
        HlActive = 9,
        /// 10.
        HlTrajectoryFinished = 10,
        /// 11.
        HlDisabled = 11,
        /// 12: the whole state as a u16 bitfield.
        StateBitfield = 12,
    }
}

/// Port 9 ch 0 request: `[code]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SupervisorInfoRequest {
    /// What to ask.
    pub query: SupervisorQuery,
}

impl Payload for SupervisorInfoRequest {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let v = SupervisorInfoRequest {
            query: r.u8()?.into(),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, 1)?;
        w.u8(self.query.into())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        1
    }
}
impl_message!(SupervisorInfoRequest, CrtpPort::Supervisor, 0);

/// The supervisor state bitfield (`updateLogData` bit order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SupervisorState {
    /// Raw bits.
    pub bits: u16,
}

impl SupervisorState {
    /// Bit 0: can be armed.
    pub const CAN_BE_ARMED: u16 = 1 << 0;
    /// Bit 1: armed.
    pub const IS_ARMED: u16 = 1 << 1;
    /// Bit 2: auto-arm build.
    pub const AUTO_ARMED: u16 = 1 << 2;
    /// Bit 3: can fly.
    pub const CAN_FLY: u16 = 1 << 3;
    /// Bit 4: flying.
    pub const IS_FLYING: u16 = 1 << 4;
    /// Bit 5: tumbled.
    pub const IS_TUMBLED: u16 = 1 << 5;
    /// Bit 6: locked until reboot.
    pub const IS_LOCKED: u16 = 1 << 6;
    /// Bit 7: crashed.
    pub const IS_CRASHED: u16 = 1 << 7;
    /// Bit 8: high-level commander flying.
    pub const HL_FLYING: u16 = 1 << 8;
    /// Bit 9: high-level trajectory finished.
    pub const HL_TRAJECTORY_FINISHED: u16 = 1 << 9;
    /// Bit 10: high-level commander disabled.
    pub const HL_DISABLED: u16 = 1 << 10;
    /// Bit 11: deck fault (unnamed in cflib).
    pub const DECK_FAULT: u16 = 1 << 11;

    /// The bits of a state, named by the constants above (the one place they are defined; the
    /// firmware's `supervisor.c` `updateLogData` order).
    pub fn new(bits: u16) -> Self {
        SupervisorState { bits }
    }
    fn has(self, bit: u16) -> bool {
        self.bits & bit != 0
    }
    /// Bit 0: can be armed.
    pub fn can_be_armed(self) -> bool {
        self.has(Self::CAN_BE_ARMED)
    }
    /// Bit 1: armed.
    pub fn is_armed(self) -> bool {
        self.has(Self::IS_ARMED)
    }
    /// Bit 2: auto-arm build.
    pub fn is_auto_armed(self) -> bool {
        self.has(Self::AUTO_ARMED)
    }
    /// Bit 3: can fly.
    pub fn can_fly(self) -> bool {
        self.has(Self::CAN_FLY)
    }
    /// Bit 4: flying.
    pub fn is_flying(self) -> bool {
        self.has(Self::IS_FLYING)
    }
    /// Bit 5: tumbled.
    pub fn is_tumbled(self) -> bool {
        self.has(Self::IS_TUMBLED)
    }
    /// Bit 6: locked until reboot.
    pub fn is_locked(self) -> bool {
        self.has(Self::IS_LOCKED)
    }
    /// Bit 7: crashed.
    pub fn is_crashed(self) -> bool {
        self.has(Self::IS_CRASHED)
    }
    /// Bit 8: high-level commander flying.
    pub fn hl_flying(self) -> bool {
        self.has(Self::HL_FLYING)
    }
    /// Bit 9: high-level trajectory finished.
    pub fn hl_trajectory_finished(self) -> bool {
        self.has(Self::HL_TRAJECTORY_FINISHED)
    }
    /// Bit 10: high-level commander disabled.
    pub fn hl_disabled(self) -> bool {
        self.has(Self::HL_DISABLED)
    }
    /// Bit 11: deck fault (unnamed in cflib).
    pub fn deck_fault(self) -> bool {
        self.has(Self::DECK_FAULT)
    }
    /// True when this state forbids a take-off: locked, crashed, or not able to fly — unless it
    /// only waits for an arm request (a build that requires arming, can be armed, is not yet:
    /// the daemon arms it at take-off).
    pub fn blocks_flight(self) -> bool {
        let waits_for_arming = self.can_be_armed() && !self.is_armed() && !self.is_auto_armed();
        self.is_locked() || self.is_crashed() || (!self.can_fly() && !waits_for_arming)
    }
}

/// Port 9 ch 0 reply: `[code|0x80][u8 0/1]`, or `[0x8C][u16 bitfield]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SupervisorInfoReply {
    /// A single-bit answer. `query` must not be `StateBitfield`.
    Flag {
        /// Which query.
        query: SupervisorQuery,
        /// Its value.
        value: bool,
    },
    /// Answer to `StateBitfield`.
    State(SupervisorState),
}

impl Payload for SupervisorInfoReply {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        if code & 0x80 == 0 {
            return Err(CrtpError::UnexpectedCode { code });
        }
        let query = SupervisorQuery::from(code & 0x7F);
        let v = if query == SupervisorQuery::StateBitfield {
            Self::State(SupervisorState { bits: r.u16()? })
        } else {
            Self::Flag {
                query,
                value: r.bool()?,
            }
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        match *self {
            Self::Flag { query, value } => {
                let q = u8::from(query);
                if query == SupervisorQuery::StateBitfield || q & 0x80 != 0 || q == 0x0C {
                    return Err(CrtpError::InvalidField {
                        field: "flag query code",
                    });
                }
                w.u8(q | 0x80)?;
                w.bool(value)?;
            }
            Self::State(s) => {
                w.u8(0x8C)?;
                w.u16(s.bits)?;
            }
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        match self {
            Self::Flag { .. } => 2,
            Self::State(_) => 3,
        }
    }
}
impl_message!(SupervisorInfoReply, CrtpPort::Supervisor, 0);
