//! The emulated Crazyflie's CRTP services, one handler per port: decoding setpoints, HL
//! commands and localization into [`FirmwareInput`] (firmware meaning, protocol notes §4), and
//! answering supervisor, platform, link, memory, TOC, param and log requests with the firmware's
//! replies. Wire sign conventions are already undone by `radio::crtp`'s parsers.

use super::toc::{self, ParamEffect, PARAM_GROUPMASK};
use super::{CfRxError, EmulatedCrazyflie};
use crate::firmware::FirmwareInput;
use flocktime::{Duration, Instant};
use nalgebra::Vector3;
use radio::crtp::dispatch::Uplink;
use radio::crtp::generic::GenericSetpoint;
use radio::crtp::hl::{HlCode, HlCommand, HlReply};
use radio::crtp::link::{Echo, LinkSourceReply};
use radio::crtp::localization::LocGeneric;
use radio::crtp::platform::{PlatformCommand, PlatformReply, VersionQuery, VersionReply};
use radio::crtp::supervisor::{
    SupervisorCommand, SupervisorCommandReply, SupervisorInfoReply, SupervisorQuery,
    SupervisorState,
};
use radio::crtp::text::Bytes30;
use radio::crtp::toc::{TocPort, TocRequest};
use radio::crtp::{CrtpError, CrtpPacket, CrtpPort, FwStatus};

/// The link-source reply text; the reply is zero-padded to 30 bytes.
pub const LINK_SOURCE_TEXT: &[u8] = b"Bitcraze Crazyflie";
/// The firmware tag reported on port 13 ch 1.
pub const FIRMWARE_TAG: &[u8] = b"2026.04+flockd-sim";
/// The device type name reported on port 13 ch 1.
pub const DEVICE_TYPE: &[u8] = b"Crazyflie 2.1 (emulated)";

const ENOEXEC: u8 = 8;

fn unsupported(p: &CrtpPacket) -> CfRxError {
    CfRxError::Unsupported {
        port: u8::from(p.header().port),
        channel: p.header().channel,
    }
}

fn yaw_of(q: radio::crtp::quat::Quat) -> f64 {
    let (x, y, z, w) = (
        f64::from(q.x),
        f64::from(q.y),
        f64::from(q.z),
        f64::from(q.w),
    );
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

fn v3(a: [f32; 3]) -> Vector3<f64> {
    Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]))
}

impl EmulatedCrazyflie {
    /// Route one non-null packet.
    pub(super) fn dispatch(&mut self, now: Instant, pkt: &CrtpPacket) -> Result<(), CfRxError> {
        let h = pkt.header();
        match (h.port, h.channel) {
            (CrtpPort::Memory, _) => return self.memory(pkt),
            (CrtpPort::Link, 2) => return Ok(()), // sink
            _ => {}
        }
        let u = match Uplink::decode(pkt) {
            Ok(u) => u,
            Err(CrtpError::WrongEndpoint { .. }) => return Err(unsupported(pkt)),
            Err(CrtpError::UnexpectedCode { .. }) if h.port == CrtpPort::HighLevel => {
                self.hl_reply(pkt, ENOEXEC);
                return Err(unsupported(pkt));
            }
            Err(CrtpError::UnexpectedCode { .. }) => return Err(unsupported(pkt)),
            Err(e) => return Err(CfRxError::Malformed(e)),
        };
        match u {
            Uplink::Rpyt(s) => {
                self.apply(
                    now,
                    &FirmwareInput::Rpyt {
                        roll_deg: s.roll_deg.into(),
                        pitch_deg: s.pitch_deg.into(),
                        yaw_rate_dps: s.yaw_rate_dps.into(),
                        thrust_raw: s.thrust_pwm,
                    },
                );
            }
            Uplink::Generic(g) => self.generic(now, pkt, g)?,
            Uplink::NotifyStop(_) => {
                self.apply(now, &FirmwareInput::NotifySetpointStop);
            }
            Uplink::Hl(c) => self.hl(now, pkt, c),
            Uplink::ExtPosition(p) => {
                let pos = v3([p.x_m, p.y_m, p.z_m]);
                self.apply(now, &FirmwareInput::ExtPos(pos));
            }
            Uplink::Loc(l) => self.localization(now, l),
            Uplink::ExtPositionPacked(p) => {
                let id = self.id();
                for it in p.items() {
                    if it.id == id {
                        self.apply(now, &FirmwareInput::ExtPos(v3(it.pos_mm.to_si())));
                    } else {
                        self.counters.peer_positions += 1;
                    }
                }
            }
            Uplink::Supervisor(c) => self.supervisor(now, c),
            Uplink::SupervisorInfo(q) => self.supervisor_info(pkt, q.query)?,
            Uplink::Platform(c) => self.platform(c),
            Uplink::Version(q) => self.version(pkt, q.query)?,
            Uplink::Echo(e) => self.echo(now, e),
            Uplink::LinkSource(_) => {
                let mut text = [0u8; 30];
                if let Some(d) = text.get_mut(..LINK_SOURCE_TEXT.len()) {
                    d.copy_from_slice(LINK_SOURCE_TEXT);
                }
                if let Ok(text) = Bytes30::new(&text) {
                    self.send(&LinkSourceReply { text });
                }
            }
            Uplink::Link(_) => {}
            Uplink::Toc(port, req) => self.toc(port, req),
            Uplink::ParamRead(r) => {
                let reply = self.params.read(r.id);
                self.send(&reply);
            }
            Uplink::ParamWrite(w) => {
                let (reply, effect) = self.params.write(&w);
                if let Some(r) = reply {
                    self.send(&r);
                }
                if let Some(e) = effect {
                    self.param_effect(now, e);
                }
            }
            Uplink::ParamSetByName(s) => {
                let (reply, effect) = self.params.set_by_name(&s);
                self.send(&reply);
                if let Some(e) = effect {
                    self.param_effect(now, e);
                }
            }
            Uplink::LogControl(c) => {
                let reply = self.logs.control(&c, self.ms_since_boot(now));
                self.send(&reply);
            }
        }
        Ok(())
    }

    fn generic(
        &mut self,
        now: Instant,
        pkt: &CrtpPacket,
        g: GenericSetpoint,
    ) -> Result<(), CfRxError> {
        let input = match g {
            GenericSetpoint::Stop => FirmwareInput::Stop,
            GenericSetpoint::VelocityWorld(_, v) => FirmwareInput::VelocityWorld {
                vel_mps: v3([v.vx_mps, v.vy_mps, v.vz_mps]),
                yaw_rate_dps: v.yaw_rate_dps.into(),
            },
            GenericSetpoint::Position(p) => FirmwareInput::Position {
                pos_m: v3([p.x_m, p.y_m, p.z_m]),
                yaw_deg: p.yaw_deg.into(),
            },
            GenericSetpoint::FullState(f) => FirmwareInput::Position {
                pos_m: v3(f.pos_mm.to_si()),
                yaw_deg: yaw_of(f.attitude.decompress()).to_degrees(),
            },
            GenericSetpoint::ZDistance(..)
            | GenericSetpoint::Hover(..)
            | GenericSetpoint::Manual(_) => return Err(unsupported(pkt)),
        };
        self.apply(now, &input);
        Ok(())
    }

    fn hl_reply(&mut self, pkt: &CrtpPacket, status: u8) {
        let d = pkt.data();
        let b = |i: usize| d.get(i).copied().unwrap_or(0);
        self.send(&HlReply {
            code: HlCode::from(b(0)),
            echo: [b(1), b(2)],
            status: FwStatus::from(status),
        });
    }

    fn hl(&mut self, now: Instant, pkt: &CrtpPacket, c: HlCommand) {
        let z = self.airframe.state().pos_m.z;
        let input = match c {
            HlCommand::SetGroupMask { group_mask } => {
                self.params
                    .set_internal(PARAM_GROUPMASK as u16, group_mask.into());
                FirmwareInput::SetGroupMask(group_mask)
            }
            HlCommand::TakeoffOld(t) => FirmwareInput::Takeoff {
                group_mask: t.group_mask,
                height_m: t.height_m.into(),
                yaw_rad: None,
                duration_s: t.duration_s.into(),
            },
            HlCommand::LandOld(t) => FirmwareInput::Land {
                group_mask: t.group_mask,
                height_m: t.height_m.into(),
                yaw_rad: None,
                duration_s: t.duration_s.into(),
            },
            HlCommand::Takeoff2(t) | HlCommand::Land2(t) => {
                let yaw_rad = (!t.use_current_yaw).then_some(f64::from(t.yaw_rad));
                let (group_mask, height_m, duration_s) =
                    (t.group_mask, t.height_m.into(), t.duration_s.into());
                if matches!(c, HlCommand::Takeoff2(_)) {
                    FirmwareInput::Takeoff {
                        group_mask,
                        height_m,
                        yaw_rad,
                        duration_s,
                    }
                } else {
                    FirmwareInput::Land {
                        group_mask,
                        height_m,
                        yaw_rad,
                        duration_s,
                    }
                }
            }
            HlCommand::TakeoffWithVelocity(t) | HlCommand::LandWithVelocity(t) => {
                let mut height_m = f64::from(t.height_m);
                if t.height_is_relative {
                    height_m += z;
                }
                let v = f64::from(t.velocity_mps).abs();
                let duration_s = if v > 1e-3 {
                    (height_m - z).abs() / v
                } else {
                    1.0
                };
                let yaw_rad = (!t.use_current_yaw).then_some(f64::from(t.yaw_rad));
                if matches!(c, HlCommand::TakeoffWithVelocity(_)) {
                    FirmwareInput::Takeoff {
                        group_mask: t.group_mask,
                        height_m,
                        yaw_rad,
                        duration_s,
                    }
                } else {
                    FirmwareInput::Land {
                        group_mask: t.group_mask,
                        height_m,
                        yaw_rad,
                        duration_s,
                    }
                }
            }
            HlCommand::Stop { group_mask } => FirmwareInput::HlStop { group_mask },
            HlCommand::GoTo(_, g) => FirmwareInput::GoTo {
                group_mask: g.group_mask,
                relative: g.relative,
                pos_m: v3([g.x_m, g.y_m, g.z_m]),
                yaw_rad: g.yaw_rad.into(),
                duration_s: g.duration_s.into(),
            },
            HlCommand::StartTrajectory(..)
            | HlCommand::DefineTrajectory(_)
            | HlCommand::Spiral(_) => {
                // Trajectories and spirals are not emulated: refuse like an unknown command.
                self.counters.rx_unsupported += 1;
                self.hl_reply(pkt, ENOEXEC);
                return;
            }
        };
        let status = self.apply(now, &input).unwrap_or(0);
        self.hl_reply(pkt, status);
    }

    fn localization(&mut self, now: Instant, l: LocGeneric) {
        match l {
            LocGeneric::EmergencyStop => {
                self.apply(now, &FirmwareInput::EmergencyStop);
            }
            LocGeneric::EmergencyStopWatchdog => {
                self.apply(now, &FirmwareInput::EmergencyStopWatchdog);
            }
            LocGeneric::ExtPose(p) => {
                self.apply(now, &FirmwareInput::ExtPos(v3([p.x_m, p.y_m, p.z_m])));
            }
            LocGeneric::ExtPosePacked(p) => {
                let id = self.id();
                for it in p.items() {
                    if it.id == id {
                        self.apply(now, &FirmwareInput::ExtPos(v3(it.pos_mm.to_si())));
                    } else {
                        self.counters.peer_positions += 1;
                    }
                }
            }
        }
    }

    fn supervisor(&mut self, now: Instant, c: SupervisorCommand) {
        match c {
            SupervisorCommand::Arm { .. } => {
                // Auto-armed build: arming is a no-op that succeeds while the CF can fly.
                let ok = self.firmware.can_fly();
                self.send(&SupervisorCommandReply::Arm {
                    success: ok,
                    is_armed: ok,
                });
            }
            SupervisorCommand::Recover => {
                // No crash model: nothing to recover from; a lock is never recovered.
                let ok = self.firmware.can_fly();
                self.send(&SupervisorCommandReply::Recover {
                    success: ok,
                    recovered: ok,
                });
            }
            SupervisorCommand::EmergencyStop => {
                self.apply(now, &FirmwareInput::EmergencyStop);
            }
            SupervisorCommand::EmergencyStopWatchdog => {
                self.apply(now, &FirmwareInput::EmergencyStopWatchdog);
            }
        }
    }

    fn supervisor_info(&mut self, pkt: &CrtpPacket, q: SupervisorQuery) -> Result<(), CfRxError> {
        let bits = self.firmware.state_bitfield();
        let reply = match q {
            SupervisorQuery::StateBitfield => SupervisorInfoReply::State(SupervisorState { bits }),
            SupervisorQuery::Unknown(_) => return Err(unsupported(pkt)),
            flag => {
                let n = u8::from(flag).saturating_sub(1);
                SupervisorInfoReply::Flag {
                    query: flag,
                    value: bits >> n & 1 == 1,
                }
            }
        };
        self.send(&reply);
        Ok(())
    }

    fn platform(&mut self, c: PlatformCommand) {
        let ok = self.firmware.can_fly();
        match c {
            PlatformCommand::ContinuousWave { enable } => {
                self.send(&PlatformReply::ContinuousWave { enable })
            }
            PlatformCommand::Arm { .. } => self.send(&PlatformReply::Arm {
                success: ok,
                is_armed: ok,
            }),
            PlatformCommand::Recover => self.send(&PlatformReply::Recover {
                success: ok,
                recovered: ok,
            }),
            PlatformCommand::UserNotification { .. } => {
                self.send_raw(CrtpPort::Platform, 0, &[]);
            }
        }
    }

    fn version(&mut self, pkt: &CrtpPacket, q: VersionQuery) -> Result<(), CfRxError> {
        let text = |t: &[u8]| Bytes30::new(t).map_err(CfRxError::Malformed);
        let reply = match q {
            VersionQuery::ProtocolVersion => VersionReply::ProtocolVersion {
                version: self.cfg.protocol_version.into(),
            },
            VersionQuery::FirmwareVersion => VersionReply::FirmwareVersion(text(FIRMWARE_TAG)?),
            VersionQuery::DeviceType => VersionReply::DeviceType(text(DEVICE_TYPE)?),
            VersionQuery::Unknown(_) => return Err(unsupported(pkt)),
        };
        self.send(&reply);
        Ok(())
    }

    fn echo(&mut self, now: Instant, e: Echo) {
        let delay_ms = self.param("crtpsrv.echoDelay").unwrap_or(0.0);
        if delay_ms <= 0.0 {
            self.send(&e);
            return;
        }
        let due = now + Duration::from_millis(delay_ms as u64);
        let Ok(p) = CrtpPacket::from_payload(super::down_header(CrtpPort::Link, 0), &e) else {
            return;
        };
        if let Some(slot) = self.echoes.iter_mut().find(|s| s.is_none()) {
            *slot = Some((due, p));
        } else {
            self.counters.tx_dropped += 1;
        }
    }

    fn toc(&mut self, port: TocPort, req: TocRequest) {
        let reply = match (port, req) {
            (TocPort::Log, TocRequest::Info) => toc::log_info(self.log_crc),
            (TocPort::Param, TocRequest::Info) => toc::param_info(self.param_crc),
            (TocPort::Log, TocRequest::Item { index }) => toc::log_item(index),
            (TocPort::Param, TocRequest::Item { index }) => toc::param_item(index),
        };
        if let Ok(mut p) = port.packet(&reply) {
            p.set_header(p.header().with_link_bits(0));
            self.push_downlink(p);
        }
    }

    fn param_effect(&mut self, now: Instant, (effect, value): (ParamEffect, f64)) {
        match effect {
            ParamEffect::EmergencyStop if value != 0.0 => {
                self.apply(now, &FirmwareInput::EmergencyStop);
            }
            ParamEffect::GroupMask => {
                self.apply(now, &FirmwareInput::SetGroupMask(value as u8));
            }
            ParamEffect::EmergencyStop | ParamEffect::EchoDelay | ParamEffect::None => {}
        }
    }

    /// Memory port 4: only the memory count is answered (0 memories).
    fn memory(&mut self, pkt: &CrtpPacket) -> Result<(), CfRxError> {
        match (pkt.header().channel, pkt.data()) {
            (0, [1]) => {
                self.send_raw(CrtpPort::Memory, 0, &[1, 0]);
                Ok(())
            }
            _ => Err(unsupported(pkt)),
        }
    }
}
