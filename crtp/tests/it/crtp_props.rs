//! Property tests for `crtp`: `parse(emit(x)) == x` (and byte-stable re-emit) for every
//! message type, truncations never panic, the quaternion codec is accurate, and the
//! protocol-version encoders always produce something the dispatcher decodes back.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::fmt::Debug;

use crtp::commander::RpytSetpoint;
use crtp::console::ConsoleText;
use crtp::dispatch::Uplink;
use crtp::generic::*;
use crtp::hl::*;
use crtp::intent::*;
use crtp::link::*;
use crtp::localization::*;
use crtp::log::*;
use crtp::param::*;
use crtp::platform::*;
use crtp::quat::{CompressedQuat, Quat};
use crtp::supervisor::*;
use crtp::text::{Bytes30, NamePair};
use crtp::toc::*;
use crtp::{CrtpPacket, FwStatus, Message, Payload, ProtocolVersion};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Finite floats only (normal, subnormal, ±0).
fn f() -> impl Strategy<Value = f32> {
    use proptest::num::f32 as s;
    s::POSITIVE | s::NEGATIVE | s::NORMAL | s::SUBNORMAL | s::ZERO
}

fn check_payload<P: Payload + PartialEq + Debug>(x: &P) -> Result<(), TestCaseError> {
    let mut buf = [0u8; 64];
    let n = x.emit(&mut buf).unwrap();
    prop_assert_eq!(n, x.buffer_len());
    let y = P::parse(&buf[..n]).unwrap();
    prop_assert_eq!(&y, x);
    let mut buf2 = [0u8; 64];
    let n2 = y.emit(&mut buf2).unwrap();
    prop_assert_eq!(&buf[..n], &buf2[..n2], "re-emit not byte-identical");
    for k in 0..n {
        let _ = P::parse(&buf[..k]);
    }
    if n > 0 {
        prop_assert!(x.emit(&mut buf[..n - 1]).is_err());
    }
    Ok(())
}

fn check_msg<M: Message + PartialEq + Debug>(x: &M) -> Result<(), TestCaseError> {
    check_payload(x)?;
    let p = x.to_packet().unwrap();
    let mut buf = [0u8; 31];
    let n = p.emit(&mut buf).unwrap();
    let q = CrtpPacket::parse(&buf[..n]).unwrap();
    prop_assert_eq!(q, p);
    prop_assert_eq!(&q.to_message::<M>().unwrap(), x);
    Ok(())
}

fn bytes30(max: usize) -> impl Strategy<Value = Bytes30> {
    prop::collection::vec(any::<u8>(), 0..=max).prop_map(|v| Bytes30::new(&v).unwrap())
}
fn ident(lo: usize, hi: usize) -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(prop::sample::select(b"abcXYZ019_".to_vec()), lo..=hi)
}
fn names() -> impl Strategy<Value = NamePair> {
    (ident(1, 8), ident(1, 10)).prop_map(|(g, n)| NamePair::new(&g, &n).unwrap())
}
fn raw(max: usize) -> impl Strategy<Value = RawValue> {
    prop::collection::vec(any::<u8>(), 0..=max).prop_map(|v| RawValue::new(&v).unwrap())
}
fn status() -> impl Strategy<Value = FwStatus> {
    any::<u8>().prop_map(FwStatus::from)
}
fn mv() -> impl Strategy<Value = MilliVec3> {
    any::<(i16, i16, i16)>().prop_map(|(x, y, z)| MilliVec3 { x, y, z })
}
fn form() -> impl Strategy<Value = SetpointForm> {
    prop_oneof![Just(SetpointForm::Legacy), Just(SetpointForm::Current)]
}
fn hlform() -> impl Strategy<Value = HlForm> {
    prop_oneof![Just(HlForm::Old), Just(HlForm::V2)]
}

fn rpyt() -> impl Strategy<Value = RpytSetpoint> {
    (f(), f(), f(), any::<u16>()).prop_map(|(a, b, c, t)| RpytSetpoint {
        roll_deg: a,
        pitch_deg: b,
        yaw_rate_dps: c,
        thrust_pwm: t,
    })
}
fn f4() -> impl Strategy<Value = (f32, f32, f32, f32)> {
    (f(), f(), f(), f())
}

fn generic() -> impl Strategy<Value = GenericSetpoint> {
    prop_oneof![
        Just(GenericSetpoint::Stop),
        (form(), f4()).prop_map(|(fm, (a, b, c, d))| GenericSetpoint::VelocityWorld(
            fm,
            VelocityWorldSetpoint {
                vx_mps: a,
                vy_mps: b,
                vz_mps: c,
                yaw_rate_dps: d
            }
        )),
        (form(), f4()).prop_map(|(fm, (a, b, c, d))| GenericSetpoint::ZDistance(
            fm,
            ZDistanceSetpoint {
                roll_deg: a,
                pitch_deg: b,
                yaw_rate_dps: c,
                z_m: d
            }
        )),
        (form(), f4()).prop_map(|(fm, (a, b, c, d))| GenericSetpoint::Hover(
            fm,
            HoverSetpoint {
                vx_mps: a,
                vy_mps: b,
                yaw_rate_dps: c,
                z_m: d
            }
        )),
        f4().prop_map(|(a, b, c, d)| GenericSetpoint::Position(PositionSetpoint {
            x_m: a,
            y_m: b,
            z_m: c,
            yaw_deg: d
        })),
        (mv(), mv(), mv(), any::<u32>(), mv()).prop_map(|(p, v, a, q, r)| {
            GenericSetpoint::FullState(FullStateSetpoint {
                pos_mm: p,
                vel_mmps: v,
                acc_mmps2: a,
                attitude: CompressedQuat(q),
                rate_mradps: r,
            })
        }),
        (f(), f(), f(), any::<u16>(), any::<bool>()).prop_map(|(a, b, c, t, r)| {
            GenericSetpoint::Manual(ManualSetpoint {
                roll_deg: a,
                pitch_deg: b,
                yaw_rate_dps: c,
                thrust_pwm: t,
                rate_mode: r,
            })
        }),
    ]
}

fn goto() -> impl Strategy<Value = GoTo> {
    (any::<u8>(), any::<bool>(), any::<bool>(), f4(), f()).prop_map(|(m, r, l, (x, y, z, w), d)| {
        GoTo {
            group_mask: m,
            relative: r,
            linear: l,
            x_m: x,
            y_m: y,
            z_m: z,
            yaw_rad: w,
            duration_s: d,
        }
    })
}
fn start_traj() -> impl Strategy<Value = StartTrajectory> {
    (any::<u8>(), any::<[bool; 3]>(), any::<u8>(), f()).prop_map(|(m, [p, y, r], id, ts)| {
        StartTrajectory {
            group_mask: m,
            relative_position: p,
            relative_yaw: y,
            reversed: r,
            trajectory_id: id,
            time_scale: ts,
        }
    })
}
fn tl2() -> impl Strategy<Value = TakeoffLand2> {
    (any::<u8>(), f(), f(), any::<bool>(), f()).prop_map(|(m, h, y, u, d)| TakeoffLand2 {
        group_mask: m,
        height_m: h,
        yaw_rad: y,
        use_current_yaw: u,
        duration_s: d,
    })
}
fn tlv() -> impl Strategy<Value = TakeoffLandVelocity> {
    (any::<u8>(), f(), any::<bool>(), f(), any::<bool>(), f()).prop_map(|(m, h, hr, y, u, v)| {
        TakeoffLandVelocity {
            group_mask: m,
            height_m: h,
            height_is_relative: hr,
            yaw_rad: y,
            use_current_yaw: u,
            velocity_mps: v,
        }
    })
}
fn tlo() -> impl Strategy<Value = TakeoffLandOld> {
    (any::<u8>(), f(), f()).prop_map(|(m, h, d)| TakeoffLandOld {
        group_mask: m,
        height_m: h,
        duration_s: d,
    })
}

fn hl() -> impl Strategy<Value = HlCommand> {
    prop_oneof![
        any::<u8>().prop_map(|m| HlCommand::SetGroupMask { group_mask: m }),
        any::<u8>().prop_map(|m| HlCommand::Stop { group_mask: m }),
        tlo().prop_map(HlCommand::TakeoffOld),
        tlo().prop_map(HlCommand::LandOld),
        tl2().prop_map(HlCommand::Takeoff2),
        tl2().prop_map(HlCommand::Land2),
        tlv().prop_map(HlCommand::TakeoffWithVelocity),
        tlv().prop_map(HlCommand::LandWithVelocity),
        (hlform(), goto()).prop_map(|(fm, g)| {
            let linear = g.linear && fm == HlForm::V2;
            HlCommand::GoTo(fm, GoTo { linear, ..g })
        }),
        (hlform(), start_traj()).prop_map(|(fm, s)| {
            let relative_yaw = s.relative_yaw && fm == HlForm::V2;
            HlCommand::StartTrajectory(fm, StartTrajectory { relative_yaw, ..s })
        }),
        (any::<[u8; 4]>(), any::<u32>()).prop_map(|([id, l, k, n], off)| {
            HlCommand::DefineTrajectory(DefineTrajectory {
                trajectory_id: id,
                location: l.into(),
                kind: k.into(),
                offset_bytes: off,
                n_pieces: n,
            })
        }),
        (any::<u8>(), any::<[bool; 2]>(), f4(), f()).prop_map(|(m, [s, c], (a, b, d, e), g)| {
            HlCommand::Spiral(Spiral {
                group_mask: m,
                sideways: s,
                clockwise: c,
                phi_rad: a,
                r0_m: b,
                rf_m: d,
                dz_m: e,
                duration_s: g,
            })
        }),
    ]
}

fn pose_item() -> impl Strategy<Value = PackedPoseItem> {
    (any::<u8>(), mv(), any::<u32>()).prop_map(|(id, p, q)| PackedPoseItem {
        id,
        pos_mm: p,
        quat: CompressedQuat(q),
    })
}
fn quat() -> impl Strategy<Value = Quat> {
    f4().prop_map(|(x, y, z, w)| Quat { x, y, z, w })
}
fn loc() -> impl Strategy<Value = LocGeneric> {
    prop_oneof![
        Just(LocGeneric::EmergencyStop),
        Just(LocGeneric::EmergencyStopWatchdog),
        (f(), f(), f(), quat()).prop_map(|(x, y, z, q)| LocGeneric::ExtPose(ExtPose {
            x_m: x,
            y_m: y,
            z_m: z,
            quat: q
        })),
        prop::collection::vec(pose_item(), 0..=2)
            .prop_map(|v| LocGeneric::ExtPosePacked(ExtPosePacked::new(&v).unwrap())),
    ]
}

fn log_type() -> impl Strategy<Value = LogType> {
    (0u8..16).prop_map(LogType::from)
}
fn log_var() -> impl Strategy<Value = LogVar> {
    let src = prop_oneof![
        (0u16..0xFFFF).prop_map(|id| LogVarSource::Toc { id }),
        any::<u32>().prop_map(|address| LogVarSource::Memory { address }),
    ];
    (log_type(), log_type(), src).prop_map(|(s, f, source)| LogVar {
        storage: s,
        fetch_as: f,
        source,
    })
}
fn log_vars() -> impl Strategy<Value = LogVarList> {
    (
        prop::collection::vec(log_var(), 0..=9),
        prop::collection::vec(any::<u8>(), 0..=LogVarList::MAX_STRAY),
    )
        .prop_map(|(v, stray)| {
            let mut total = 0;
            let fit: Vec<_> = v
                .into_iter()
                .take_while(|x| {
                    total += if matches!(x.source, LogVarSource::Toc { .. }) {
                        3
                    } else {
                        7
                    };
                    total <= LogVarList::MAX_BYTES
                })
                .collect();
            let l = LogVarList::new(&fit).unwrap();
            // A trailing partial record (cflib's stray type byte) where it still fits.
            l.with_stray(&stray).unwrap_or(l)
        })
}
fn log_control() -> impl Strategy<Value = LogControl> {
    prop_oneof![
        any::<u8>().prop_map(|b| LogControl::Delete { block_id: b }),
        any::<u8>().prop_map(|b| LogControl::Stop { block_id: b }),
        any::<(u8, u8)>().prop_map(|(b, p)| LogControl::Start {
            block_id: b,
            period_10ms: p
        }),
        Just(LogControl::Reset),
        (any::<u8>(), log_vars()).prop_map(|(b, vars)| LogControl::CreateV2 { block_id: b, vars }),
        (any::<u8>(), log_vars()).prop_map(|(b, vars)| LogControl::AppendV2 { block_id: b, vars }),
        any::<(u8, u16)>().prop_map(|(b, p)| LogControl::StartV2 {
            block_id: b,
            period_ms: p
        }),
    ]
}
fn log_value() -> impl Strategy<Value = LogValue> {
    prop_oneof![
        any::<u8>().prop_map(LogValue::U8),
        any::<u16>().prop_map(LogValue::U16),
        any::<u32>().prop_map(LogValue::U32),
        any::<i8>().prop_map(LogValue::I8),
        any::<i16>().prop_map(LogValue::I16),
        any::<i32>().prop_map(LogValue::I32),
        f().prop_map(LogValue::F32),
        any::<u16>().prop_map(LogValue::Fp16),
    ]
}

proptest! {
    #[test]
    fn rt_rpyt(x in rpyt()) { check_msg(&x)?; }

    #[test]
    fn rt_generic(x in generic()) { check_msg(&x)?; }

    #[test]
    fn rt_notify_stop(ms in any::<u32>()) {
        check_msg(&NotifySetpointStop { remain_valid_ms: ms })?;
    }

    #[test]
    fn rt_hl(x in hl()) { check_msg(&x)?; }

    #[test]
    fn rt_hl_reply(c in any::<u8>(), e in any::<[u8; 2]>(), s in status()) {
        check_msg(&HlReply { code: c.into(), echo: e, status: s })?;
    }

    #[test]
    fn rt_localization(x in loc(), p in (f(), f(), f()),
                       items in prop::collection::vec(
                           (any::<u8>(), mv()).prop_map(|(id, pos_mm)| PackedPositionItem { id, pos_mm }),
                           0..=4)) {
        check_msg(&x)?;
        check_msg(&ExtPosition { x_m: p.0, y_m: p.1, z_m: p.2 })?;
        check_msg(&ExtPositionPacked::new(&items).unwrap())?;
    }

    #[test]
    fn rt_supervisor(arm in any::<bool>(), a in any::<bool>(), b in any::<bool>(),
                     q in any::<u8>(), flag in (0u8..0x80).prop_filter("not 12", |c| *c != 12),
                     bits in any::<u16>()) {
        for c in [SupervisorCommand::Arm { arm }, SupervisorCommand::Recover,
                  SupervisorCommand::EmergencyStop, SupervisorCommand::EmergencyStopWatchdog] {
            check_msg(&c)?;
        }
        check_msg(&SupervisorCommandReply::Arm { success: a, is_armed: b })?;
        check_msg(&SupervisorCommandReply::Recover { success: a, recovered: b })?;
        check_msg(&SupervisorInfoRequest { query: q.into() })?;
        check_msg(&SupervisorInfoReply::Flag { query: flag.into(), value: a })?;
        check_msg(&SupervisorInfoReply::State(SupervisorState { bits }))?;
    }

    #[test]
    fn rt_platform(a in any::<bool>(), b in any::<bool>(), q in any::<u8>(),
                   v in any::<i32>(), t in bytes30(29)) {
        for c in [PlatformCommand::ContinuousWave { enable: a }, PlatformCommand::Arm { arm: a },
                  PlatformCommand::Recover, PlatformCommand::UserNotification { success: b }] {
            check_msg(&c)?;
        }
        for r in [PlatformReply::ContinuousWave { enable: a },
                  PlatformReply::Arm { success: a, is_armed: b },
                  PlatformReply::Recover { success: a, recovered: b },
                  PlatformReply::NotificationAck] {
            check_msg(&r)?;
        }
        check_msg(&VersionRequest { query: q.into() })?;
        check_msg(&VersionReply::ProtocolVersion { version: v })?;
        check_msg(&VersionReply::FirmwareVersion(t))?;
        check_msg(&VersionReply::DeviceType(t))?;
    }

    #[test]
    fn rt_link(d in bytes30(30), en in any::<bool>(), c in any::<u8>(), v in any::<u8>()) {
        check_msg(&Echo { data: d })?;
        check_msg(&LinkSourceReply { text: d })?;
        check_msg(&LinkSourceRequest)?;
        check_msg(&LinkControl::Empty)?;
        check_msg(&LinkControl::Safelink { enable: en })?;
        check_msg(&LinkControl::RadioControl { command: c.into(), value: v })?;
        check_msg(&ConsoleText { text: d })?;
    }

    #[test]
    fn rt_toc(index in any::<u16>(), count in any::<u16>(), crc in any::<u32>(),
              lim in prop::option::of(any::<(u8, u8)>()), ty in any::<u8>(), n in names()) {
        check_payload(&TocRequest::Info)?;
        check_payload(&TocRequest::Item { index })?;
        let log_limits = lim.map(|(max_blocks, max_ops)| LogLimits { max_blocks, max_ops });
        check_payload(&TocReply::Info(TocInfo { count, crc32: crc, log_limits }))?;
        check_payload(&TocReply::Item(TocItem { index, type_byte: ty, names: n }))?;
        check_payload(&TocReply::ItemOutOfRange)?;
        for port in [TocPort::Param, TocPort::Log] {
            let p = port.packet(&TocRequest::Item { index }).unwrap();
            prop_assert_eq!(TocPort::of(p.header()), Some(port));
        }
    }

    #[test]
    fn rt_param(id in any::<u16>(), s in status(), v8 in raw(8), n in names(), ty in any::<u8>()) {
        check_msg(&ParamReadRequest { id })?;
        check_msg(&ParamReadReply { id, status: s, value: v8 })?;
        check_msg(&ParamWrite { id, value: v8 })?;
        check_msg(&ParamValueUpdated { id, value: v8 })?;
        check_msg(&ParamSetByName { names: n, type_byte: ParamTypeByte(ty), value: v8 })?;
        check_msg(&ParamSetByNameReply { names: n, status: s })?;
    }

    #[test]
    fn rt_param_values(x in prop_oneof![
        any::<i8>().prop_map(ParamValue::I8), any::<i16>().prop_map(ParamValue::I16),
        any::<i32>().prop_map(ParamValue::I32), any::<i64>().prop_map(ParamValue::I64),
        any::<u16>().prop_map(ParamValue::Fp16), f().prop_map(ParamValue::F32),
        (-1e300f64..1e300).prop_map(ParamValue::F64), any::<u8>().prop_map(ParamValue::U8),
        any::<u16>().prop_map(ParamValue::U16), any::<u32>().prop_map(ParamValue::U32),
        any::<u64>().prop_map(ParamValue::U64)]) {
        let r = RawValue::from_value(x);
        prop_assert_eq!(r.decode(x.value_type()).unwrap(), x);
        let tb = ParamTypeByte(u8::from(x.value_type()));
        prop_assert_eq!(tb.size(), r.as_bytes().len());
    }

    #[test]
    fn rt_log(c in log_control(), cmd in any::<u8>(), b in any::<u8>(), s in status(),
              ts in 0u32..=0x00FF_FFFF, vals in prop::collection::vec(log_value(), 0..=26)) {
        check_msg(&c)?;
        check_msg(&LogControlReply { command: cmd.into(), block_id: b, status: s })?;
        let mut total = 0;
        let fit: Vec<_> = vals.into_iter().take_while(|v| {
            total += v.log_type().size().unwrap();
            total <= LogData::MAX_VALUES
        }).collect();
        let d = LogData::new(b, ts, &fit).unwrap();
        check_msg(&d)?;
        let types: Vec<_> = fit.iter().map(LogValue::log_type).collect();
        prop_assert!(d.matches_layout(&types));
        let back: Vec<_> = d.values(&types).map(Result::unwrap).collect();
        prop_assert_eq!(back, fit);
    }

    #[test]
    fn rt_packet(h in any::<u8>(), data in prop::collection::vec(any::<u8>(), 0..=30)) {
        let mut frame = vec![h];
        frame.extend(&data);
        let p = CrtpPacket::parse(&frame).unwrap();
        prop_assert_eq!(p.header().to_byte(), h);
        prop_assert_eq!(p.data(), &data[..]);
        let mut buf = [0u8; 31];
        let n = p.emit(&mut buf).unwrap();
        prop_assert_eq!(&buf[..n], &frame[..]);
        frame.push(0);
        if frame.len() > 31 {
            prop_assert!(CrtpPacket::parse(&frame).is_err());
        }
    }

    #[test]
    fn quat_compression_accurate(yaw in -3.2f32..3.2, roll in -1.5f32..1.5, pitch in -1.5f32..1.5) {
        // q = Rz(yaw)·Ry(pitch)·Rx(roll), unit length.
        let (cy, sy) = ((yaw / 2.0).cos(), (yaw / 2.0).sin());
        let (cp, sp) = ((pitch / 2.0).cos(), (pitch / 2.0).sin());
        let (cr, sr) = ((roll / 2.0).cos(), (roll / 2.0).sin());
        let q = Quat {
            x: sr * cp * cy - cr * sp * sy,
            y: cr * sp * cy + sr * cp * sy,
            z: cr * cp * sy - sr * sp * cy,
            w: cr * cp * cy + sr * sp * sy,
        };
        let c = CompressedQuat::compress(q);
        let d = c.decompress();
        let dot = q.x * d.x + q.y * d.y + q.z * d.z + q.w * d.w;
        prop_assert!(dot.abs() > 0.9999, "dot {dot}");
        // Re-compressing the decoded value gives the same rotation (q and -q are the same
        // rotation, and a zero magnitude may flip its sign bit, so words can differ).
        let e = CompressedQuat::compress(d).decompress();
        let dot2 = d.x * e.x + d.y * e.y + d.z * e.z + d.w * e.w;
        prop_assert!(dot2.abs() > 0.9999, "re-compress dot {dot2}");
    }

    #[test]
    fn intents_decode_for_every_protocol(v in 0u8..=12, s in rpyt(), g in goto(), st in start_traj(),
                                         a in any::<bool>(), w in f4(), h in any::<bool>()) {
        let proto = ProtocolVersion(v);
        let vw = VelocityWorldSetpoint { vx_mps: w.0, vy_mps: w.1, vz_mps: w.2, yaw_rate_dps: w.3 };
        let p = SetpointIntent::VelocityWorld(vw).encode(proto).unwrap();
        match Uplink::decode(&p).unwrap() {
            Uplink::Generic(GenericSetpoint::VelocityWorld(_, got)) => prop_assert_eq!(got, vw),
            other => prop_assert!(false, "{other:?}"),
        }
        let p = SetpointIntent::Rpyt(s).encode(proto).unwrap();
        prop_assert_eq!(Uplink::decode(&p).unwrap(), Uplink::Rpyt(s));
        for intent in [HlIntent::GoTo(g), HlIntent::StartTrajectory(st),
                       HlIntent::Takeoff(TakeoffLand { group_mask: 1, height_m: w.0,
                           yaw_rad: if h { Some(w.1) } else { None }, duration_s: w.2 })] {
            match intent.encode(proto) {
                Ok(p) => prop_assert!(matches!(Uplink::decode(&p).unwrap(), Uplink::Hl(_))),
                Err(e) => prop_assert_eq!(e, crtp::CrtpError::UnsupportedByProtocol { version: v }),
            }
        }
        for s in [SafetyIntent::Arm(a), SafetyIntent::Recover, SafetyIntent::EmergencyStop,
                  SafetyIntent::EmergencyStopWatchdog] {
            let p = s.encode(proto).unwrap();
            prop_assert!(Uplink::decode(&p).is_ok());
        }
    }
}
