//! Endpoint dispatch: decode any packet into the message it carries, per direction
//! ([`Uplink`] host→CF, [`Downlink`] CF→host). Used by the emulated Crazyflie, the link
//! layer and the fuzz bodies. Memory (port 4) and the app channel are not decoded.

use super::commander::RpytSetpoint;
use super::console::ConsoleText;
use super::generic::{GenericSetpoint, NotifySetpointStop};
use super::hl::{HlCommand, HlReply};
use super::link::{Echo, LinkControl, LinkSourceReply, LinkSourceRequest};
use super::localization::{ExtPosition, ExtPositionPacked, LocGeneric};
use super::log::{LogControl, LogControlReply, LogData};
use super::param::{
    ParamReadReply, ParamReadRequest, ParamSetByName, ParamSetByNameReply, ParamValueUpdated,
    ParamWrite, MISC_VALUE_UPDATED,
};
use super::platform::{PlatformCommand, PlatformReply, VersionReply, VersionRequest};
use super::supervisor::{
    SupervisorCommand, SupervisorCommandReply, SupervisorInfoReply, SupervisorInfoRequest,
};
use super::toc::{TocPort, TocReply, TocRequest};
use super::{CrtpError, CrtpPacket, CrtpPort, Payload};

/// Any host→CF message this codec models.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Uplink {
    /// Port 3 ch 0.
    Rpyt(RpytSetpoint),
    /// Port 7 ch 0.
    Generic(GenericSetpoint),
    /// Port 7 ch 1.
    NotifyStop(NotifySetpointStop),
    /// Port 8 ch 0.
    Hl(HlCommand),
    /// Port 6 ch 0.
    ExtPosition(ExtPosition),
    /// Port 6 ch 1.
    Loc(LocGeneric),
    /// Port 6 ch 2.
    ExtPositionPacked(ExtPositionPacked),
    /// Port 9 ch 1.
    Supervisor(SupervisorCommand),
    /// Port 9 ch 0.
    SupervisorInfo(SupervisorInfoRequest),
    /// Port 13 ch 0.
    Platform(PlatformCommand),
    /// Port 13 ch 1.
    Version(VersionRequest),
    /// Port 15 ch 0.
    Echo(Echo),
    /// Port 15 ch 1.
    LinkSource(LinkSourceRequest),
    /// Port 15 ch 3 (null packets).
    Link(LinkControl),
    /// Port 2 or 5, ch 0.
    Toc(TocPort, TocRequest),
    /// Port 2 ch 1.
    ParamRead(ParamReadRequest),
    /// Port 2 ch 2.
    ParamWrite(ParamWrite),
    /// Port 2 ch 3, code 0.
    ParamSetByName(ParamSetByName),
    /// Port 5 ch 1.
    LogControl(LogControl),
}

fn wrong(p: &CrtpPacket) -> CrtpError {
    let h = p.header();
    CrtpError::WrongEndpoint {
        port: u8::from(h.port),
        channel: h.channel,
    }
}

impl Uplink {
    /// Decode by endpoint (link bits ignored).
    pub fn decode(p: &CrtpPacket) -> Result<Self, CrtpError> {
        use CrtpPort as P;
        let d = p.data();
        Ok(match (p.header().port, p.header().channel) {
            (P::Commander, 0) => Self::Rpyt(Payload::parse(d)?),
            (P::GenericSetpoint, 0) => Self::Generic(Payload::parse(d)?),
            (P::GenericSetpoint, 1) => Self::NotifyStop(Payload::parse(d)?),
            (P::HighLevel, 0) => Self::Hl(Payload::parse(d)?),
            (P::Localization, 0) => Self::ExtPosition(Payload::parse(d)?),
            (P::Localization, 1) => Self::Loc(Payload::parse(d)?),
            (P::Localization, 2) => Self::ExtPositionPacked(Payload::parse(d)?),
            (P::Supervisor, 0) => Self::SupervisorInfo(Payload::parse(d)?),
            (P::Supervisor, 1) => Self::Supervisor(Payload::parse(d)?),
            (P::Platform, 0) => Self::Platform(Payload::parse(d)?),
            (P::Platform, 1) => Self::Version(Payload::parse(d)?),
            (P::Link, 0) => Self::Echo(Payload::parse(d)?),
            (P::Link, 1) => Self::LinkSource(Payload::parse(d)?),
            (P::Link, 3) => Self::Link(Payload::parse(d)?),
            (P::Param, 0) => Self::Toc(TocPort::Param, Payload::parse(d)?),
            (P::Param, 1) => Self::ParamRead(Payload::parse(d)?),
            (P::Param, 2) => Self::ParamWrite(Payload::parse(d)?),
            (P::Param, 3) => Self::ParamSetByName(Payload::parse(d)?),
            (P::Log, 0) => Self::Toc(TocPort::Log, Payload::parse(d)?),
            (P::Log, 1) => Self::LogControl(Payload::parse(d)?),
            _ => return Err(wrong(p)),
        })
    }
}

/// Any CF→host message this codec models.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Downlink {
    /// Port 0 ch 0.
    Console(ConsoleText),
    /// Port 2 or 5, ch 0.
    Toc(TocPort, TocReply),
    /// Port 2 ch 1.
    ParamRead(ParamReadReply),
    /// Write echo (or `[id][ENOENT]`, see [`ParamWrite`]).
    ParamWrite(ParamWrite),
    /// Port 2 ch 3, code 0.
    ParamSetByName(ParamSetByNameReply),
    /// Port 2 ch 3, code 1.
    ParamUpdated(ParamValueUpdated),
    /// Port 5 ch 1.
    LogControl(LogControlReply),
    /// Port 5 ch 2.
    LogData(LogData),
    /// Port 8 ch 0.
    Hl(HlReply),
    /// Port 9 ch 0.
    SupervisorInfo(SupervisorInfoReply),
    /// Port 9 ch 1.
    Supervisor(SupervisorCommandReply),
    /// Port 13 ch 0.
    Platform(PlatformReply),
    /// Port 13 ch 1.
    Version(VersionReply),
    /// Port 15 ch 0.
    Echo(Echo),
    /// Port 15 ch 1.
    LinkSource(LinkSourceReply),
    /// Port 15 ch 3 (null packets).
    Link(LinkControl),
}

impl Downlink {
    /// Decode by endpoint (link bits ignored).
    pub fn decode(p: &CrtpPacket) -> Result<Self, CrtpError> {
        use CrtpPort as P;
        let d = p.data();
        Ok(match (p.header().port, p.header().channel) {
            (P::Console, 0) => Self::Console(Payload::parse(d)?),
            (P::Param, 0) => Self::Toc(TocPort::Param, Payload::parse(d)?),
            (P::Param, 1) => Self::ParamRead(Payload::parse(d)?),
            (P::Param, 2) => Self::ParamWrite(Payload::parse(d)?),
            (P::Param, 3) if d.first() == Some(&MISC_VALUE_UPDATED) => {
                Self::ParamUpdated(Payload::parse(d)?)
            }
            (P::Param, 3) => Self::ParamSetByName(Payload::parse(d)?),
            (P::Log, 0) => Self::Toc(TocPort::Log, Payload::parse(d)?),
            (P::Log, 1) => Self::LogControl(Payload::parse(d)?),
            (P::Log, 2) => Self::LogData(Payload::parse(d)?),
            (P::HighLevel, 0) => Self::Hl(Payload::parse(d)?),
            (P::Supervisor, 0) => Self::SupervisorInfo(Payload::parse(d)?),
            (P::Supervisor, 1) => Self::Supervisor(Payload::parse(d)?),
            (P::Platform, 0) => Self::Platform(Payload::parse(d)?),
            (P::Platform, 1) => Self::Version(Payload::parse(d)?),
            (P::Link, 0) => Self::Echo(Payload::parse(d)?),
            (P::Link, 1) => Self::LinkSource(Payload::parse(d)?),
            (P::Link, 3) => Self::Link(Payload::parse(d)?),
            _ => return Err(wrong(p)),
        })
    }
}
