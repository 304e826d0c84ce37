//! The emulated Crazyflie's CRTP services, one handler per port: decoding setpoints, HL
//! commands and localization into [`FirmwareInput`] (firmware meaning, protocol notes §4), and
//! answering supervisor, platform, link, memory, TOC, param and log requests with the firmware's
//! replies, as the configured [`crate::FirmwareProfile`]'s release does (which ports and
//! commands exist, reply lengths; facts and sources in `profile.rs`). Wire sign conventions are
//! already undone by `radio::crtp`'s parsers.

use super::toc::{self, ParamEffect, PARAM_GROUPMASK};
use super::{CfRxError, EmulatedCrazyflie};
use crate::firmware::FirmwareInput;
use flocktime::{Duration, Instant};
use nalgebra::Vector3;
use radio::crtp::dispatch::Uplink;
use radio::crtp::generic::{GenericSetpoint, SetpointForm};
use radio::crtp::hl::{HlCode, HlCommand, HlForm, HlReply};
use radio::crtp::link::{Echo, LinkSourceReply};
use radio::crtp::localization::LocGeneric;
use radio::crtp::platform::{VersionQuery, VersionReply};
use radio::crtp::supervisor::{
    SupervisorCommand, SupervisorCommandReply, SupervisorInfoReply, SupervisorQuery,
    SupervisorState,
};
use radio::crtp::text::Bytes30;
use radio::crtp::toc::{TocPort, TocRequest};
use radio::crtp::{CrtpError, CrtpPacket, CrtpPort, FwStatus};

/// The link-source reply text; the reply is zero-padded to 30 bytes.
pub const LINK_SOURCE_TEXT: &[u8] = b"Bitcraze Crazyflie";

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
            // Below protocol 12 nothing listens on port 9: acked by the nRF51, then dropped by
            // `crtpRxTask` (profile.rs `has_supervisor_port`).
            (CrtpPort::Supervisor, _) if !self.cfg.profile.has_supervisor_port() => {
                return Err(unsupported(pkt));
            }
            (CrtpPort::Platform, 0) => return self.platform(pkt),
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
            Uplink::SupervisorInfo(q) => self.supervisor_info(now, pkt, q.query)?,
            Uplink::Platform(_) => return self.platform(pkt),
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
        let p = self.cfg.profile;
        let input = match g {
            GenericSetpoint::Stop => FirmwareInput::Stop,
            // A type this release does not know decodes to an all-zero setpoint that is still
            // applied: motors off (profile.rs `has_current_setpoint_types`).
            GenericSetpoint::VelocityWorld(SetpointForm::Current, _)
            | GenericSetpoint::ZDistance(SetpointForm::Current, _)
            | GenericSetpoint::Hover(SetpointForm::Current, _)
                if !p.has_current_setpoint_types() =>
            {
                FirmwareInput::Stop
            }
            GenericSetpoint::Manual(_) if !p.has_manual_setpoint() => FirmwareInput::Stop,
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
        // The planner's last setpoint z (`pos.z`), which the velocity forms start from
        // (@2026.04:crtp_commander_high_level.c ~l.533-560, 601-627).
        let z = self.firmware.hl_reference_z_m();
        let p = self.cfg.profile;
        let missing = match c {
            HlCommand::GoTo(HlForm::V2, _) | HlCommand::Spiral(_) => !p.has_go_to_2(),
            HlCommand::StartTrajectory(HlForm::V2, _) => !p.has_start_trajectory_2(),
            _ => false,
        };
        if missing {
            // `handleCommand`'s default: ENOEXEC (profile.rs `has_go_to_2`).
            self.counters.rx_unsupported += 1;
            self.hl_reply(pkt, ENOEXEC);
            return;
        }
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
                let taking_off = matches!(c, HlCommand::TakeoffWithVelocity(_));
                let mut height_m = f64::from(t.height_m);
                if t.height_is_relative {
                    // Take-off: up from pos.z; land: down from it.
                    height_m = if taking_off {
                        z + height_m
                    } else {
                        z - height_m
                    };
                }
                let v = f64::from(t.velocity_mps);
                let v = if v > 0.0 {
                    v
                } else {
                    crate::planner::DEFAULT_VELOCITY_MPS
                };
                let duration_s = (height_m - z).abs() / v;
                let yaw_rad = (!t.use_current_yaw).then_some(f64::from(t.yaw_rad));
                if taking_off {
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

    /// Port 9 ch 1 (protocol 12 only; @2026.04:crtp_supervisor.c ~l.139-190).
    fn supervisor(&mut self, now: Instant, c: SupervisorCommand) {
        match c {
            SupervisorCommand::Arm { arm } => {
                let (success, is_armed) = self.firmware.request_arming(arm);
                self.send(&SupervisorCommandReply::Arm { success, is_armed });
            }
            SupervisorCommand::Recover => {
                // No crash model: never crashed, so recovery succeeds; it never unlocks.
                let (success, recovered) = self.firmware.request_recovery();
                self.send(&SupervisorCommandReply::Recover { success, recovered });
            }
            SupervisorCommand::EmergencyStop => {
                self.apply(now, &FirmwareInput::EmergencyStop);
            }
            SupervisorCommand::EmergencyStopWatchdog => {
                self.apply(now, &FirmwareInput::EmergencyStopWatchdog);
            }
        }
    }

    /// Port 9 ch 0 (@2026.04:crtp_supervisor.c ~l.101-136).
    fn supervisor_info(
        &mut self,
        now: Instant,
        pkt: &CrtpPacket,
        q: SupervisorQuery,
    ) -> Result<(), CfRxError> {
        let bits = self.firmware.state_bitfield(now);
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

    /// Port 13 ch 0, from the raw bytes as `platformCommandProcess` reads them: the known
    /// commands of the release rewrite the packet, and every ch 0 packet goes back, so an
    /// unknown command is echoed unchanged (@2026.04:platformservice.c ~l.104-176; reply
    /// lengths per release in profile.rs `platform_arm_reply_len`).
    fn platform(&mut self, pkt: &CrtpPacket) -> Result<(), CfRxError> {
        let p = self.cfg.profile;
        let d = pkt.data();
        let arg = d.get(1).copied();
        let (reply, len) = match (d.first().copied(), p.platform_arm_reply_len()) {
            (Some(1), Some(len)) => {
                let r = match arg {
                    // @2026.04 ~l.139-145: no argument → [01][0][isArmed]. Older releases read
                    // a stale buffer byte; the emulation reads 0 (disarm) there.
                    None if len == 3 => [1, 0, u8::from(self.firmware.is_armed())],
                    a => {
                        let (ok, armed) = self.firmware.request_arming(a.unwrap_or(0) != 0);
                        [1, u8::from(ok), u8::from(armed)]
                    }
                };
                (r, len)
            }
            (Some(2), _) if p.platform_recover_reply_len().is_some() => {
                let (ok, recovered) = self.firmware.request_recovery();
                let len = p.platform_recover_reply_len().unwrap_or(3);
                ([2, u8::from(ok), u8::from(recovered)], len)
            }
            (Some(3), _) if p.has_user_notification() => ([0; 3], 0),
            _ => {
                // Continuous wave (forwarded to the nRF51) and unknown commands: echoed.
                self.send_raw(CrtpPort::Platform, 0, d);
                return Ok(());
            }
        };
        self.send_raw(CrtpPort::Platform, 0, reply.get(..len).unwrap_or(&reply));
        Ok(())
    }

    fn version(&mut self, pkt: &CrtpPacket, q: VersionQuery) -> Result<(), CfRxError> {
        let text = |t: &[u8]| Bytes30::new(t).map_err(CfRxError::Malformed);
        let reply = match q {
            // @2026.04:platformservice.c ~l.194-214: `[00][int32 version]`, `V_STAG`, the
            // platform's device type name.
            VersionQuery::ProtocolVersion => VersionReply::ProtocolVersion {
                version: self.cfg.protocol_version().into(),
            },
            VersionQuery::FirmwareVersion => {
                VersionReply::FirmwareVersion(text(self.cfg.profile.release_tag().as_bytes())?)
            }
            VersionQuery::DeviceType => {
                VersionReply::DeviceType(text(self.cfg.profile.device_type_name().as_bytes())?)
            }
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
            (TocPort::Log, TocRequest::Info) => {
                toc::log_info(toc::log_toc(self.profile()), self.log_crc)
            }
            (TocPort::Param, TocRequest::Info) => toc::param_info(self.param_crc),
            (TocPort::Log, TocRequest::Item { index }) => {
                toc::log_item(toc::log_toc(self.profile()), index)
            }
            (TocPort::Param, TocRequest::Item { index }) => toc::param_item(index),
        };
        if let Ok(mut p) = port.packet(&reply) {
            p.set_header(p.header().with_link_bits(0));
            self.push_downlink(p);
        }
    }

    fn param_effect(&mut self, now: Instant, (effect, value): (ParamEffect, f64)) {
        match effect {
            ParamEffect::EmergencyStop => {
                self.apply(now, &FirmwareInput::ParamStop(value != 0.0));
            }
            ParamEffect::GroupMask => {
                self.apply(now, &FirmwareInput::SetGroupMask(value as u8));
            }
            ParamEffect::Estimator => {
                self.apply(now, &FirmwareInput::SetEstimator(value as u8));
            }
            ParamEffect::EchoDelay | ParamEffect::None => {}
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
