//! Golden tests for `crtp`: every row of crtp-crazyradio.md §8 (fixtures in
//! `fixtures/crtp/`), both directions (emit gives the bytes; parse gives the value), plus the
//! never-panic run over random and truncated inputs.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::fmt::Debug;
use std::path::PathBuf;

use crtp::commander::RpytSetpoint;
use crtp::dispatch::{Downlink, Uplink};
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
use crtp::text::NamePair;
use crtp::toc::*;
use crtp::{fuzz, CrtpHeader, CrtpPacket, CrtpPort, Message, Payload, ProtocolVersion};
use rand::{Rng, SeedableRng};

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/crtp")
}

/// The packets (lines) of a fixture file.
fn fixture(name: &str) -> Vec<Vec<u8>> {
    let text = std::fs::read_to_string(dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            l.split_whitespace()
                .map(|b| u8::from_str_radix(b, 16).unwrap())
                .collect()
        })
        .collect()
}

fn one(name: &str) -> Vec<u8> {
    let f = fixture(name);
    assert_eq!(f.len(), 1, "{name}");
    f.into_iter().next().unwrap()
}

fn bytes(p: &CrtpPacket) -> Vec<u8> {
    let mut buf = [0u8; 31];
    let n = p.emit(&mut buf).unwrap();
    buf[..n].to_vec()
}

/// Both directions for a fixed-endpoint message.
fn check<M: Message + PartialEq + Debug>(frame: &[u8], expected: &M) {
    assert_eq!(
        bytes(&expected.to_packet().unwrap()),
        frame,
        "emit of {expected:?}"
    );
    assert_eq!(expected.buffer_len() + 1, frame.len());
    let p = CrtpPacket::parse(frame).unwrap();
    assert_eq!(
        &p.to_message::<M>().unwrap(),
        expected,
        "parse of {frame:02X?}"
    );
    assert_eq!(bytes(&p), frame);
}

fn check_packet(frame: &[u8], p: Result<CrtpPacket, crtp::CrtpError>) {
    assert_eq!(bytes(&p.unwrap()), frame);
}

const P7: ProtocolVersion = ProtocolVersion(7);
const P8: ProtocolVersion = ProtocolVersion(8);
const P9: ProtocolVersion = ProtocolVersion(9);
const P11: ProtocolVersion = ProtocolVersion(11);
const P12: ProtocolVersion = ProtocolVersion(12);

#[test]
fn row01_rpyt_cflib_sign_mapping() {
    // cflib send_setpoint(roll=1.5, pitch=-2.25, yawrate=10.0, thrust=40000) is, in our
    // firmware-meaning convention: pitch +2.25 (cflib negates pitch; we send it unchanged) and
    // yaw rate -10 deg/s CCW-positive (the wire carries -yaw_rate_dps = +10; the firmware
    // negates it again, so the CF turns clockwise at 10 deg/s).
    let sp = RpytSetpoint {
        roll_deg: 1.5,
        pitch_deg: 2.25,
        yaw_rate_dps: -10.0,
        thrust_pwm: 40000,
    };
    let f = one("row01_rpyt.hex");
    check(&f, &sp);
    check_packet(&f, SetpointIntent::Rpyt(sp).encode(P12));
    check_packet(&f, SetpointIntent::Rpyt(sp).encode(P7));
}

#[test]
fn row02_rpyt_zero_and_negative_zero() {
    let f = fixture("row02_rpyt_zero.hex");
    // Integer cflib call: all zero. Our ZERO (yaw negation maps 0 to +0.0) is byte-exact.
    check(&f[0], &RpytSetpoint::ZERO);
    // Float cflib call: pitch is -0.0 on the wire. We carry pitch unchanged, so it parses to
    // -0.0 (bitwise) and re-emits the same bytes.
    let p = CrtpPacket::parse(&f[1])
        .unwrap()
        .to_message::<RpytSetpoint>()
        .unwrap();
    assert_eq!(p.pitch_deg.to_bits(), (-0.0f32).to_bits());
    assert_eq!(bytes(&p.to_packet().unwrap()), f[1]);
    // A -0.0 in the negated yaw field is the one non-byte-preserving case: it parses to
    // +0.0 and re-emits as 00 00 00 00. Likewise a physical -0.0 yaw rate emits +0.0.
    let mut neg_yaw = f[0].clone();
    neg_yaw[12] = 0x80;
    let p = CrtpPacket::parse(&neg_yaw)
        .unwrap()
        .to_message::<RpytSetpoint>()
        .unwrap();
    assert_eq!(p.yaw_rate_dps.to_bits(), 0.0f32.to_bits());
    assert_eq!(bytes(&p.to_packet().unwrap()), f[0]);
    let sp = RpytSetpoint {
        yaw_rate_dps: -0.0,
        ..RpytSetpoint::ZERO
    };
    assert_eq!(bytes(&sp.to_packet().unwrap()), f[0]);
}

#[test]
fn row03_stop() {
    let f = one("row03_generic_stop.hex");
    check(&f, &GenericSetpoint::Stop);
    check_packet(&f, SetpointIntent::Stop.encode(P12));
}

#[test]
fn rows04_to_08_yaw_rate_by_protocol() {
    // The same physical yaw rate (+15 deg/s CCW) gives type 8 with +15 (proto 12) and type 1
    // with -15 (proto 8), as cflib does.
    let v = VelocityWorldSetpoint {
        vx_mps: 0.1,
        vy_mps: -0.2,
        vz_mps: 0.3,
        yaw_rate_dps: 15.0,
    };
    let f4 = one("row04_velocity_world_p12.hex");
    let f5 = one("row05_velocity_world_p8.hex");
    check(
        &f4,
        &GenericSetpoint::VelocityWorld(SetpointForm::Current, v),
    );
    check(
        &f5,
        &GenericSetpoint::VelocityWorld(SetpointForm::Legacy, v),
    );
    check_packet(&f4, SetpointIntent::VelocityWorld(v).encode(P12));
    check_packet(&f4, SetpointIntent::VelocityWorld(v).encode(P9));
    check_packet(&f5, SetpointIntent::VelocityWorld(v).encode(P8));

    let h = HoverSetpoint {
        vx_mps: 0.2,
        vy_mps: -0.1,
        yaw_rate_dps: 30.0,
        z_m: 0.5,
    };
    let f6 = one("row06_hover_p12.hex");
    let f7 = one("row07_hover_p8.hex");
    check(&f6, &GenericSetpoint::Hover(SetpointForm::Current, h));
    check(&f7, &GenericSetpoint::Hover(SetpointForm::Legacy, h));
    check_packet(&f6, SetpointIntent::Hover(h).encode(P12));
    check_packet(&f7, SetpointIntent::Hover(h).encode(P8));

    let z = ZDistanceSetpoint {
        roll_deg: 1.0,
        pitch_deg: 2.0,
        yaw_rate_dps: 3.0,
        z_m: 0.4,
    };
    let f8 = one("row08_zdistance_p12.hex");
    check(&f8, &GenericSetpoint::ZDistance(SetpointForm::Current, z));
    check_packet(&f8, SetpointIntent::ZDistance(z).encode(P12));
    // Legacy form negates the yaw rate on the wire (type 2).
    let legacy = SetpointIntent::ZDistance(z).encode(P8).unwrap();
    assert_eq!(legacy.data()[0], 2);
    assert_eq!(&legacy.data()[9..13], &(-3.0f32).to_le_bytes());
}

#[test]
fn row09_position() {
    let p = PositionSetpoint {
        x_m: 1.0,
        y_m: 2.0,
        z_m: 0.5,
        yaw_deg: 90.0,
    };
    let f = one("row09_position.hex");
    check(&f, &GenericSetpoint::Position(p));
    check_packet(&f, SetpointIntent::Position(p).encode(P8));
}

#[test]
fn row10_full_state() {
    let s = FullStateSetpoint {
        pos_mm: MilliVec3::from_si(1.0, 2.0, 0.5),
        vel_mmps: MilliVec3::from_si(0.1, 0.0, 0.0),
        acc_mmps2: MilliVec3::default(),
        attitude: CompressedQuat::compress(Quat::IDENTITY),
        rate_mradps: MilliVec3::default(),
    };
    assert_eq!(
        s.pos_mm,
        MilliVec3 {
            x: 1000,
            y: 2000,
            z: 500
        }
    );
    assert_eq!(s.vel_mmps.x, 100);
    let f = one("row10_full_state.hex");
    check(&f, &GenericSetpoint::FullState(s));
    check_packet(&f, SetpointIntent::FullState(s).encode(P12));
}

#[test]
fn row11_manual() {
    // cflib send_setpoint_manual(1, 2, 3, 50.0, False) negates pitch: our pitch_deg is -2.
    let m = ManualSetpoint {
        roll_deg: 1.0,
        pitch_deg: -2.0,
        yaw_rate_dps: 3.0,
        thrust_pwm: ManualSetpoint::thrust_from_percent(50.0),
        rate_mode: false,
    };
    assert_eq!(m.thrust_pwm, 35000);
    let f = one("row11_manual_p12.hex");
    check(&f, &GenericSetpoint::Manual(m));
    check_packet(&f, SetpointIntent::Manual(m).encode(ProtocolVersion(10)));
    assert!(SetpointIntent::Manual(m).encode(P9).is_err());
}

#[test]
fn rows12_13_notify_stop() {
    for (file, ms) in [
        ("row12_notify_stop_0.hex", 0),
        ("row13_notify_stop_100.hex", 100),
    ] {
        let n = NotifySetpointStop {
            remain_valid_ms: ms,
        };
        let f = one(file);
        check(&f, &n);
        check_packet(&f, SetpointIntent::NotifyStop(n).encode(P12));
    }
}

#[test]
fn rows14_to_17_takeoff_land_stop() {
    let t = |yaw| TakeoffLand {
        group_mask: 0,
        height_m: 0.5,
        yaw_rad: yaw,
        duration_s: 2.0,
    };
    let f14 = one("row14_takeoff2_yaw0.hex");
    check_packet(&f14, HlIntent::Takeoff(t(Some(0.0))).encode(P12));
    check(
        &f14,
        &HlCommand::Takeoff2(TakeoffLand2 {
            group_mask: 0,
            height_m: 0.5,
            yaw_rad: 0.0,
            use_current_yaw: false,
            duration_s: 2.0,
        }),
    );
    let f15 = one("row15_takeoff2_current_yaw.hex");
    check_packet(&f15, HlIntent::Takeoff(t(None)).encode(P7));
    check(
        &f15,
        &HlCommand::Takeoff2(TakeoffLand2 {
            group_mask: 0,
            height_m: 0.5,
            yaw_rad: 0.0,
            use_current_yaw: true,
            duration_s: 2.0,
        }),
    );
    let land = TakeoffLand {
        group_mask: 0,
        height_m: 0.0,
        yaw_rad: Some(0.0),
        duration_s: 2.0,
    };
    let f16 = one("row16_land2.hex");
    check_packet(&f16, HlIntent::Land(land).encode(P12));
    assert!(matches!(
        HlCommand::parse(&f16[1..]).unwrap(),
        HlCommand::Land2(_)
    ));
    let f17 = one("row17_hl_stop.hex");
    check(&f17, &HlCommand::Stop { group_mask: 0 });
    check_packet(&f17, HlIntent::Stop { group_mask: 0 }.encode(P12));
}

#[test]
fn rows18_19_go_to() {
    let g = GoTo {
        group_mask: 0,
        relative: false,
        linear: false,
        x_m: 1.0,
        y_m: -1.0,
        z_m: 0.5,
        yaw_rad: 0.0,
        duration_s: 3.0,
    };
    let f18 = one("row18_go_to2_p12.hex");
    let f19 = one("row19_go_to_p7.hex");
    check(&f18, &HlCommand::GoTo(HlForm::V2, g));
    check(&f19, &HlCommand::GoTo(HlForm::Old, g));
    check_packet(&f18, HlIntent::GoTo(g).encode(P12));
    check_packet(&f18, HlIntent::GoTo(g).encode(P8));
    check_packet(&f19, HlIntent::GoTo(g).encode(P7));
    assert!(HlIntent::GoTo(GoTo { linear: true, ..g })
        .encode(P7)
        .is_err());
}

#[test]
fn rows20_to_23_group_mask_and_trajectories() {
    let f20 = one("row20_group_mask.hex");
    check(&f20, &HlCommand::SetGroupMask { group_mask: 3 });
    check_packet(&f20, HlIntent::SetGroupMask { group_mask: 3 }.encode(P12));
    let d = DefineTrajectory {
        trajectory_id: 1,
        location: TrajectoryLocation::Memory,
        kind: TrajectoryKind::Poly4d,
        offset_bytes: 0,
        n_pieces: 5,
    };
    let f21 = one("row21_define_trajectory.hex");
    check(&f21, &HlCommand::DefineTrajectory(d));
    check_packet(&f21, HlIntent::DefineTrajectory(d).encode(P12));
    let s = StartTrajectory {
        group_mask: 0,
        relative_position: false,
        relative_yaw: false,
        reversed: false,
        trajectory_id: 1,
        time_scale: 1.0,
    };
    let f22 = one("row22_start_trajectory2_p12.hex");
    let f23 = one("row23_start_trajectory_p9.hex");
    check(&f22, &HlCommand::StartTrajectory(HlForm::V2, s));
    check(&f23, &HlCommand::StartTrajectory(HlForm::Old, s));
    check_packet(&f22, HlIntent::StartTrajectory(s).encode(P12));
    check_packet(&f23, HlIntent::StartTrajectory(s).encode(P9));
    let rel_yaw = StartTrajectory {
        relative_yaw: true,
        ..s
    };
    assert!(HlIntent::StartTrajectory(rel_yaw).encode(P9).is_err());
}

#[test]
fn rows24_25_ext_position_and_pose() {
    check(
        &one("row24_ext_position.hex"),
        &ExtPosition {
            x_m: 1.0,
            y_m: 2.0,
            z_m: 0.5,
        },
    );
    let pose = ExtPose {
        x_m: 1.0,
        y_m: 2.0,
        z_m: 0.5,
        quat: Quat::IDENTITY,
    };
    check(&one("row25_ext_pose.hex"), &LocGeneric::ExtPose(pose));
}

#[test]
fn rows26_to_30_safety_by_protocol() {
    let f26 = one("row26_estop_p12.hex");
    let f27 = one("row27_estop_p11.hex");
    check(&f26, &SupervisorCommand::EmergencyStop);
    check(&f27, &LocGeneric::EmergencyStop);
    check_packet(&f26, SafetyIntent::EmergencyStop.encode(P12));
    check_packet(&f27, SafetyIntent::EmergencyStop.encode(P11));
    let f28 = fixture("row28_estop_watchdog_p12_p11.hex");
    check(&f28[0], &SupervisorCommand::EmergencyStopWatchdog);
    check(&f28[1], &LocGeneric::EmergencyStopWatchdog);
    check_packet(&f28[0], SafetyIntent::EmergencyStopWatchdog.encode(P12));
    check_packet(&f28[1], SafetyIntent::EmergencyStopWatchdog.encode(P11));
    let f29 = one("row29_arm_p12.hex");
    let f30 = one("row30_arm_p11.hex");
    check(&f29, &SupervisorCommand::Arm { arm: true });
    check(&f30, &PlatformCommand::Arm { arm: true });
    check_packet(&f29, SafetyIntent::Arm(true).encode(P12));
    check_packet(&f30, SafetyIntent::Arm(true).encode(P11));
}

#[test]
fn rows31_32_queries() {
    check(
        &one("row31_supervisor_bitfield_req.hex"),
        &SupervisorInfoRequest {
            query: SupervisorQuery::StateBitfield,
        },
    );
    let f = fixture("row32_link_source_then_protocol_version.hex");
    check(&f[0], &LinkSourceRequest);
    check(
        &f[1],
        &VersionRequest {
            query: VersionQuery::ProtocolVersion,
        },
    );
}

#[test]
fn rows33_to_35_toc_requests() {
    let f33 = one("row33_param_toc_info.hex");
    let f34 = one("row34_log_toc_info.hex");
    check_packet(&f33, TocPort::Param.packet(&TocRequest::Info));
    check_packet(&f34, TocPort::Log.packet(&TocRequest::Info));
    let f35 = fixture("row35_toc_items.hex");
    check_packet(
        &f35[0],
        TocPort::Param.packet(&TocRequest::Item { index: 300 }),
    );
    check_packet(&f35[1], TocPort::Log.packet(&TocRequest::Item { index: 5 }));
    for (f, port, req) in [
        (&f33, TocPort::Param, TocRequest::Info),
        (&f34, TocPort::Log, TocRequest::Info),
        (&f35[0], TocPort::Param, TocRequest::Item { index: 300 }),
        (&f35[1], TocPort::Log, TocRequest::Item { index: 5 }),
    ] {
        let p = CrtpPacket::parse(f).unwrap();
        assert_eq!(Uplink::decode(&p).unwrap(), Uplink::Toc(port, req));
    }
}

#[test]
fn rows36_to_39_params() {
    let w = ParamWrite {
        id: 42,
        value: RawValue::from_value(ParamValue::U8(1)),
    };
    check(&one("row36_param_write_u8.hex"), &w);
    let w = ParamWrite {
        id: 77,
        value: RawValue::from_value(ParamValue::F32(0.001)),
    };
    let f37 = one("row37_param_write_f32.hex");
    check(&f37, &w);
    let parsed = CrtpPacket::parse(&f37)
        .unwrap()
        .to_message::<ParamWrite>()
        .unwrap();
    assert_eq!(
        parsed.value.decode(ParamValueType::F32).unwrap(),
        ParamValue::F32(0.001)
    );
    check(&one("row38_param_read.hex"), &ParamReadRequest { id: 77 });
    let s = ParamSetByName {
        names: NamePair::new(b"commander", b"enHighLevel").unwrap(),
        type_byte: ParamTypeByte(0x08),
        value: RawValue::from_value(ParamValue::U8(1)),
    };
    check(&one("row39_param_set_by_name.hex"), &s);
}

#[test]
fn rows40_41_log_control() {
    let vars = LogVarList::new(&[
        LogVar::toc(10, LogType::F32),
        LogVar::toc(11, LogType::F32),
        LogVar::toc(300, LogType::U16),
    ])
    .unwrap();
    check(
        &one("row40_log_create_v2.hex"),
        &LogControl::CreateV2 { block_id: 1, vars },
    );
    let f = fixture("row41_log_start_stop_delete_reset.hex");
    check(
        &f[0],
        &LogControl::Start {
            block_id: 1,
            period_10ms: 10,
        },
    );
    check(&f[1], &LogControl::Stop { block_id: 1 });
    check(&f[2], &LogControl::Delete { block_id: 1 });
    check(&f[3], &LogControl::Reset);
}

/// Issue 11 item 7: cflib 0.1.34's 10-variable, 1-byte-each block. The CREATE is 30 data
/// bytes: 9 whole records and the tenth variable's type byte, which the firmware never reads
/// (`(size - 2) / 3` records, log.c @2026.04 ~l.339-342); the APPEND carries the tenth.
#[test]
fn r11_cflib_ten_variable_log_create_with_a_trailing_partial_record() {
    let f = fixture("r11_log_create_cflib_ten_u8.hex");
    assert_eq!(f.len(), 2);
    assert_eq!(
        &f[0][..9],
        &[0x5D, 0x06, 0x03, 0x44, 0x05, 0x00, 0x11, 0x0B, 0x00]
    );
    assert_eq!((f[0].len() - 1, f[0].last()), (30, Some(&0x11)));
    let mut nine = vec![LogVar::toc(5, LogType::I8)];
    nine.extend((11..=18).map(|id| LogVar::toc(id, LogType::U8)));
    let vars = LogVarList::new(&nine).unwrap().with_stray(&[0x11]).unwrap();
    let create = LogControl::CreateV2 { block_id: 3, vars };
    check(&f[0], &create);
    match CrtpPacket::parse(&f[0])
        .unwrap()
        .to_message::<LogControl>()
        .unwrap()
    {
        LogControl::CreateV2 { block_id: 3, vars } => {
            assert_eq!(vars.vars().len(), 9, "the firmware creates 9 variables");
            assert_eq!(
                vars.stray(),
                &[0x11],
                "the stray type byte is kept, not a variable"
            );
        }
        other => panic!("{other:?}"),
    }
    let tenth = LogVarList::new(&[LogVar::toc(19, LogType::U8)]).unwrap();
    check(
        &f[1],
        &LogControl::AppendV2 {
            block_id: 3,
            vars: tenth,
        },
    );
    // The same through the uplink dispatcher, as the emulated Crazyflie decodes it.
    let u = Uplink::decode(&CrtpPacket::parse(&f[0]).unwrap()).unwrap();
    assert_eq!(u, Uplink::LogControl(create));
    // Two stray bytes are a partial record too; three would be a record.
    let two = LogVarList::new(&nine[..8])
        .unwrap()
        .with_stray(&[0x11, 0x13]);
    assert!(two.is_ok());
    assert!(LogVarList::new(&nine).unwrap().with_stray(&[1, 2]).is_err());
    assert!(LogVarList::new(&[])
        .unwrap()
        .with_stray(&[1, 2, 3])
        .is_err());
    let mut truncated = f[0].clone();
    truncated.pop();
    truncated.pop();
    let p = CrtpPacket::parse(&truncated).unwrap();
    match p.to_message::<LogControl>().unwrap() {
        LogControl::CreateV2 { vars, .. } => {
            assert_eq!((vars.vars().len(), vars.stray()), (8, &[0x11, 0x12][..]));
        }
        other => panic!("{other:?}"),
    }
}

fn pose_items() -> [PackedPoseItem; 2] {
    let yaw_m45 = Quat {
        x: 0.0,
        y: 0.0,
        z: -0.382_683_4,
        w: 0.923_879_5,
    };
    assert_eq!(
        CompressedQuat::compress(Quat::from_yaw_rad(-std::f32::consts::FRAC_PI_4)),
        CompressedQuat::compress(yaw_m45)
    );
    [
        PackedPoseItem {
            id: 5,
            pos_mm: MilliVec3::from_si(1.0, 2.0, 0.5),
            quat: CompressedQuat::compress(Quat::IDENTITY),
        },
        PackedPoseItem {
            id: 7,
            pos_mm: MilliVec3::from_si(-1.234, 0.0, 1.5),
            quat: CompressedQuat::compress(yaw_m45),
        },
    ]
}

#[test]
fn rows42_43_packed() {
    let items = pose_items();
    assert_eq!(items[1].quat, CompressedQuat(0xC000_0315));
    let poses = ExtPosePacked::new(&items).unwrap();
    check(
        &one("row42_ext_pose_packed_2.hex"),
        &LocGeneric::ExtPosePacked(poses),
    );
    let pos: Vec<_> = items
        .iter()
        .map(|i| PackedPositionItem {
            id: i.id,
            pos_mm: i.pos_mm,
        })
        .collect();
    check(
        &one("row43_ext_position_packed_2.hex"),
        &ExtPositionPacked::new(&pos).unwrap(),
    );
}

#[test]
fn row44_two_packed_position_packets() {
    let f = one("row44_pa_two_packet_broadcast_positions.hex");
    assert_eq!(f.len(), 58);
    let mut out = Vec::new();
    for base in [1u8, 5] {
        let items: Vec<_> = (base..base + 4)
            .map(|k| PackedPositionItem {
                id: k,
                pos_mm: MilliVec3 {
                    x: 100 * i16::from(k),
                    y: -100 * i16::from(k),
                    z: 1000,
                },
            })
            .collect();
        let m = ExtPositionPacked::new(&items).unwrap();
        check(&f[out.len()..out.len() + 29], &m);
        out.extend(bytes(&m.to_packet().unwrap()));
    }
    assert_eq!(out, f);
}

#[test]
fn row45_inline_payload_is_packed_pose() {
    let f = one("row45_cr2_inline_packed_pose.hex");
    assert_eq!(usize::from(f[0]), f.len()); // inline length byte (dongle's), consistency only
    let poses = ExtPosePacked::new(&pose_items()[..1]).unwrap();
    check(&f[8..], &LocGeneric::ExtPosePacked(poses));
}

#[test]
fn row46_link_layer() {
    let f = fixture("row46_link_poll_safelink.hex");
    assert_eq!(bytes(&CrtpPacket::poll()), f[0]);
    check(&f[0], &LinkControl::Empty);
    check(&f[1], &LinkControl::Safelink { enable: true });
    check(&f[2], &LinkControl::Safelink { enable: false });
    for frame in &f {
        assert!(CrtpPacket::parse(frame).unwrap().header().is_null());
    }
    // The empty acks 0xF3 / 0xF7 are null packets too; both decode as `Empty`.
    for b in [0xF3u8, 0xF7, 0xFB, 0xFF] {
        let p = CrtpPacket::parse(&[b]).unwrap();
        assert!(p.header().is_null());
        assert_eq!(
            Downlink::decode(&p).unwrap(),
            Downlink::Link(LinkControl::Empty)
        );
    }
    assert!(!CrtpHeader::from_byte(0xF2).is_null());
}

#[test]
fn log_data_downlink_example() {
    let f = one("log_data_downlink.hex");
    let types = [LogType::F32, LogType::F32, LogType::U16];
    let d = LogData::new(
        1,
        123_456,
        &[
            LogValue::F32(1.25),
            LogValue::F32(-0.5),
            LogValue::U16(3900),
        ],
    )
    .unwrap();
    let p = CrtpPacket::from_payload(CrtpHeader::new(CrtpPort::Log, 2).with_link_bits(0), &d);
    check_packet(&f, p);
    let parsed = CrtpPacket::parse(&f)
        .unwrap()
        .to_message::<LogData>()
        .unwrap();
    assert_eq!(parsed, d);
    assert_eq!(parsed.timestamp_ms, 123_456);
    assert!(parsed.matches_layout(&types));
    let vals: Vec<_> = parsed.values(&types).map(Result::unwrap).collect();
    assert_eq!(
        vals,
        [
            LogValue::F32(1.25),
            LogValue::F32(-0.5),
            LogValue::U16(3900)
        ]
    );
    // With bit 2 set by safelink (0x56) the same message decodes.
    let mut f2 = f.clone();
    f2[0] = 0x56;
    assert_eq!(
        CrtpPacket::parse(&f2)
            .unwrap()
            .to_message::<LogData>()
            .unwrap(),
        d
    );
    assert!(matches!(
        Downlink::decode(&CrtpPacket::parse(&f).unwrap()).unwrap(),
        Downlink::LogData(_)
    ));
}

fn all_fixtures() -> Vec<(String, Vec<u8>)> {
    let mut names: Vec<_> = std::fs::read_dir(dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".hex"))
        .collect();
    names.sort();
    names
        .into_iter()
        .flat_map(|n| fixture(&n).into_iter().map(move |b| (n.clone(), b)))
        .collect()
}

#[test]
fn every_fixture_decodes_by_endpoint() {
    let all = all_fixtures();
    assert_eq!(
        all.iter()
            .map(|(n, _)| n.clone())
            .collect::<std::collections::BTreeSet<_>>()
            .len(),
        48
    );
    for (name, b) in all {
        let frames: Vec<&[u8]> = match name.as_str() {
            n if n.starts_with("row44") => vec![&b[..29], &b[29..]],
            n if n.starts_with("row45") => vec![&b[8..]],
            _ => vec![&b[..]],
        };
        for fr in frames {
            let p = CrtpPacket::parse(fr).unwrap();
            let ok = Uplink::decode(&p).is_ok() || Downlink::decode(&p).is_ok();
            assert!(ok, "{name}: {fr:02X?}");
        }
    }
}

#[test]
fn fuzz_truncations_of_every_fixture() {
    let mut runs = 0;
    for (_, b) in all_fixtures() {
        for end in 0..=b.len() {
            for start in 0..end.min(9) {
                fuzz::parse_any(&b[start..end]);
                runs += 1;
            }
        }
    }
    assert!(runs > 1000);
}

#[test]
fn fuzz_100k_random_inputs() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x00C0_FFEE);
    let seeds: Vec<Vec<u8>> = all_fixtures().into_iter().map(|(_, b)| b).collect();
    let mut accepted = 0usize;
    for i in 0..100_000 {
        let len = rng.gen_range(0..=40);
        let mut buf: Vec<u8> = (0..len).map(|_| rng.gen()).collect();
        if i % 2 == 0 {
            // Mutate a fixture: keeps headers and type bytes plausible, so deep paths run.
            let s = &seeds[rng.gen_range(0..seeds.len())];
            buf = s.clone();
            for _ in 0..rng.gen_range(0..4) {
                if buf.is_empty() {
                    break;
                }
                let k = rng.gen_range(0..buf.len());
                buf[k] = rng.gen();
            }
            buf.truncate(rng.gen_range(0..=buf.len()));
        }
        accepted += fuzz::parse_any(&buf);
    }
    assert!(
        accepted > 10_000,
        "fuzz inputs reached few parsers: {accepted}"
    );
}
