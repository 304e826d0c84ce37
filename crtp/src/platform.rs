//! Platform port 13 (§4.7): ch 0 commands (continuous wave, the pre-protocol-12 arm and
//! recover, user notification) and their replies; ch 1 version queries (protocol version,
//! firmware tag, device type) and their replies. The app channel (ch 2) is opaque and not here.

use super::text::Bytes30;
use super::wire::{Reader, Writer};
use super::{CrtpError, CrtpPort, Payload};

total_enum! {
    /// Byte 0 on port 13 ch 0.
    pub enum PlatformCode {
        /// 0: continuous-wave radio test.
        ContinuousWave = 0,
        /// 1: arm/disarm (deprecated in protocol 12).
        Arm = 1,
        /// 2: crash recovery (deprecated in protocol 12).
        Recover = 2,
        /// 3: user notification (LED sequence).
        UserNotification = 3,
    }
}

/// Port 13 ch 0 host→CF commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlatformCommand {
    /// `[00][enable]`.
    ContinuousWave {
        /// On when true.
        enable: bool,
    },
    /// `[01][arm]`.
    Arm {
        /// Arm when true.
        arm: bool,
    },
    /// `[02]`.
    Recover,
    /// `[03][0 fail / 1 success]`.
    UserNotification {
        /// Success pattern when true.
        success: bool,
    },
}

impl Payload for PlatformCommand {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        let v = match PlatformCode::from(code) {
            PlatformCode::ContinuousWave => Self::ContinuousWave { enable: r.bool()? },
            PlatformCode::Arm => Self::Arm { arm: r.bool()? },
            PlatformCode::Recover => Self::Recover,
            PlatformCode::UserNotification => Self::UserNotification { success: r.bool()? },
            PlatformCode::Unknown(_) => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        match *self {
            Self::ContinuousWave { enable } => {
                w.u8(0)?;
                w.bool(enable)?;
            }
            Self::Arm { arm } => {
                w.u8(1)?;
                w.bool(arm)?;
            }
            Self::Recover => w.u8(2)?,
            Self::UserNotification { success } => {
                w.u8(3)?;
                w.bool(success)?;
            }
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        match self {
            Self::Recover => 1,
            _ => 2,
        }
    }
}
impl_message!(PlatformCommand, CrtpPort::Platform, 0);

/// Port 13 ch 0 CF→host replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlatformReply {
    /// Echo of `[00][enable]`.
    ContinuousWave {
        /// Echoed flag.
        enable: bool,
    },
    /// `[01][success][is_armed]`.
    Arm {
        /// Accepted.
        success: bool,
        /// Armed now.
        is_armed: bool,
    },
    /// `[02][success][recovered]`.
    Recover {
        /// Accepted.
        success: bool,
        /// Recovered now.
        recovered: bool,
    },
    /// The empty packet answering a user notification.
    NotificationAck,
}

impl Payload for PlatformReply {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let Some(&code) = payload.first() else {
            return Ok(Self::NotificationAck);
        };
        r.u8()?;
        let v = match PlatformCode::from(code) {
            PlatformCode::ContinuousWave => Self::ContinuousWave { enable: r.bool()? },
            PlatformCode::Arm => Self::Arm {
                success: r.bool()?,
                is_armed: r.bool()?,
            },
            PlatformCode::Recover => Self::Recover {
                success: r.bool()?,
                recovered: r.bool()?,
            },
            _ => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        match *self {
            Self::ContinuousWave { enable } => {
                w.u8(0)?;
                w.bool(enable)?;
            }
            Self::Arm { success, is_armed } => {
                w.u8(1)?;
                w.bool(success)?;
                w.bool(is_armed)?;
            }
            Self::Recover { success, recovered } => {
                w.u8(2)?;
                w.bool(success)?;
                w.bool(recovered)?;
            }
            Self::NotificationAck => {}
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        match self {
            Self::ContinuousWave { .. } => 2,
            Self::Arm { .. } | Self::Recover { .. } => 3,
            Self::NotificationAck => 0,
        }
    }
}
impl_message!(PlatformReply, CrtpPort::Platform, 0);

total_enum! {
    /// Byte 0 on port 13 ch 1.
    pub enum VersionQuery {
        /// 0: CRTP protocol version.
        ProtocolVersion = 0,
        /// 1: firmware tag string.
        FirmwareVersion = 1,
        /// 2: device type name.
        DeviceType = 2,
    }
}

/// Port 13 ch 1 request `[code]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct VersionRequest {
    /// What to ask.
    pub query: VersionQuery,
}

impl Payload for VersionRequest {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let v = VersionRequest {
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
impl_message!(VersionRequest, CrtpPort::Platform, 1);

/// Port 13 ch 1 replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VersionReply {
    /// `[00][i32 LE version]`. A 2-byte `[00][u8]` reply (what cflib reads) also parses;
    /// emit always writes the 5-byte firmware form.
    ProtocolVersion {
        /// The CRTP protocol version (−1 = not a Crazyflie, by cflib's convention).
        version: i32,
    },
    /// `[01]` + tag string (≤ 29 bytes).
    FirmwareVersion(Bytes30),
    /// `[02]` + device type name (≤ 29 bytes).
    DeviceType(Bytes30),
}

impl Payload for VersionReply {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        let v = match VersionQuery::from(code) {
            VersionQuery::ProtocolVersion if payload.len() == 2 => Self::ProtocolVersion {
                version: i32::from(r.u8()?),
            },
            VersionQuery::ProtocolVersion => Self::ProtocolVersion { version: r.i32()? },
            VersionQuery::FirmwareVersion => Self::FirmwareVersion(Bytes30::new(r.rest())?),
            VersionQuery::DeviceType => Self::DeviceType(Bytes30::new(r.rest())?),
            VersionQuery::Unknown(_) => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        match self {
            Self::ProtocolVersion { version } => {
                w.u8(0)?;
                w.i32(*version)?;
            }
            Self::FirmwareVersion(t) => {
                w.u8(1)?;
                w.put(t.as_bytes())?;
            }
            Self::DeviceType(t) => {
                w.u8(2)?;
                w.put(t.as_bytes())?;
            }
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        match self {
            Self::ProtocolVersion { .. } => 5,
            Self::FirmwareVersion(t) | Self::DeviceType(t) => 1 + t.len(),
        }
    }
}
impl_message!(VersionReply, CrtpPort::Platform, 1);
