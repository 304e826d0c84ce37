//! The emulated Crazyflie's firmware behaviour driven through CRTP bytes in simulated time:
//! thrust lock, 0.5 s / 2 s setpoint watchdog, emergency-stop latches (supervisor, localization,
//! param, watchdog), HL take-off seen in `stateEstimate.z`, supervisor/platform/link replies,
//! packed localization by id, malformed input and the bounded downlink queue.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use cfsim::firmware::SupervisorState;
use cfsim::{toc, CfConfig, CfRxError, EmulatedCrazyflie};
use flocktime::Instant;
use nalgebra::Vector3;
use radio::crtp::commander::RpytSetpoint;
use radio::crtp::dispatch::Downlink;
use radio::crtp::generic::{GenericSetpoint, MilliVec3, PositionSetpoint};
use radio::crtp::hl::{HlCode, HlCommand, TakeoffLand2};
use radio::crtp::localization::{ExtPositionPacked, LocGeneric, PackedPositionItem};
use radio::crtp::log::{LogControl, LogType, LogVar, LogVarList};
use radio::crtp::param::{ParamWrite, RawValue};
use radio::crtp::platform::{VersionQuery, VersionReply, VersionRequest};
use radio::crtp::supervisor::SupervisorQuery;
use radio::crtp::supervisor::{SupervisorCommand, SupervisorInfoReply, SupervisorInfoRequest};
use radio::crtp::{CrtpPacket, FwStatus, Message};

fn boot() -> EmulatedCrazyflie {
    EmulatedCrazyflie::new(CfConfig::default(), Instant::ZERO)
}

fn send(cf: &mut EmulatedCrazyflie, t_ms: u64, p: &CrtpPacket) {
    let mut b = [0u8; 32];
    let n = p.emit(&mut b).unwrap();
    cf.receive_crtp(Instant::from_millis(t_ms), &b[..n])
        .unwrap();
}

fn rpyt(roll_deg: f32, thrust: u16) -> CrtpPacket {
    RpytSetpoint {
        roll_deg,
        pitch_deg: 0.0,
        yaw_rate_dps: 0.0,
        thrust_pwm: thrust,
    }
    .to_packet()
    .unwrap()
}

/// Run 1 ms ticks from `t_ms` for `dur_ms`, sending `p` every 10 ms if given. Returns the end.
fn run(cf: &mut EmulatedCrazyflie, t_ms: u64, dur_ms: u64, p: Option<&CrtpPacket>) -> u64 {
    for k in 0..dur_ms {
        let t = t_ms + k;
        if let Some(p) = p {
            if k % 10 == 0 {
                send(cf, t, p);
            }
        }
        cf.step(Instant::from_millis(t + 1), 0.001, Vector3::zeros());
    }
    t_ms + dur_ms
}

fn drain(cf: &mut EmulatedCrazyflie) -> Vec<Downlink> {
    std::iter::from_fn(|| cf.pop_downlink())
        .map(|p| Downlink::decode(&p).unwrap())
        .collect()
}

fn console_text(d: &[Downlink]) -> String {
    d.iter()
        .filter_map(|m| match m {
            Downlink::Console(c) => Some(String::from_utf8_lossy(c.text.as_bytes()).into_owned()),
            _ => None,
        })
        .collect()
}

fn bitfield(cf: &mut EmulatedCrazyflie, t_ms: u64) -> u16 {
    drain(cf);
    let q = SupervisorInfoRequest {
        query: SupervisorQuery::StateBitfield,
    };
    send(cf, t_ms, &q.to_packet().unwrap());
    match drain(cf).as_slice() {
        [Downlink::SupervisorInfo(SupervisorInfoReply::State(s))] => s.bits,
        other => panic!("{other:?}"),
    }
}

#[test]
fn no_thrust_before_the_zero_thrust_unlock() {
    let mut cf = boot();
    let t = run(&mut cf, 0, 1000, Some(&rpyt(0.0, 50_000)));
    assert_eq!(cf.firmware().last_output().thrust_pwm, 0.0);
    assert_eq!(cf.truth().pos_m.z, 0.0);
    let t = run(&mut cf, t, 20, Some(&rpyt(0.0, 0)));
    run(&mut cf, t, 500, Some(&rpyt(0.0, 50_000)));
    assert_eq!(cf.firmware().last_output().thrust_pwm, 50_000.0);
    assert!(cf.truth().pos_m.z > 0.05, "{}", cf.truth().pos_m.z);
}

#[test]
fn setpoint_silence_levels_at_half_a_second_and_locks_at_two() {
    let mut cf = boot();
    let t = run(&mut cf, 0, 20, Some(&rpyt(0.0, 0)));
    let t = run(&mut cf, t, 1000, Some(&rpyt(3.0, 42_000)));
    let t = run(&mut cf, t, 600, None);
    assert_eq!(
        cf.firmware().supervisor_state(),
        SupervisorState::WarningLevelOut
    );
    assert_eq!(cf.firmware().last_output().roll_deg, 0.0);
    assert!(cf.firmware().last_output().thrust_pwm > 0.0);
    let bits = bitfield(&mut cf, t);
    assert_ne!(bits & 1 << 4, 0, "still flying: {bits:#06x}");
    let t = run(&mut cf, t, 1500, None);
    assert_eq!(cf.firmware().supervisor_state(), SupervisorState::Locked);
    assert_eq!(cf.firmware().last_output().thrust_pwm, 0.0);
    let bits = bitfield(&mut cf, t);
    assert_ne!(bits & 1 << 6, 0, "locked bit: {bits:#06x}");
    assert_eq!(bits & 1 << 3, 0, "cannot fly: {bits:#06x}");
    // Setpoints no longer spin the motors: a reboot is needed.
    run(&mut cf, t, 300, Some(&rpyt(0.0, 45_000)));
    assert_eq!(cf.firmware().last_output().thrust_pwm, 0.0);
}

#[test]
fn watchdog_lock_and_level_out_are_announced_on_the_console() {
    let mut cf = boot();
    let boot_text = console_text(&drain(&mut cf));
    assert!(
        boot_text.contains("SYS: flockd emulated Crazyflie booted\n"),
        "{boot_text}"
    );
    let t = run(&mut cf, 0, 20, Some(&rpyt(0.0, 0)));
    let t = run(&mut cf, t, 500, Some(&rpyt(0.0, 42_000)));
    run(&mut cf, t, 2200, None);
    let text = console_text(&drain(&mut cf));
    assert!(text.contains("levelling out"), "{text}");
    assert!(text.contains("commander watchdog"), "{text}");
    assert!(text.contains("locked until reboot"), "{text}");
}

fn takeoff(group_mask: u8, height_m: f32) -> CrtpPacket {
    HlCommand::Takeoff2(TakeoffLand2 {
        group_mask,
        height_m,
        yaw_rad: 0.0,
        use_current_yaw: true,
        duration_s: 2.0,
    })
    .to_packet()
    .unwrap()
}

fn hl_status(d: &[Downlink]) -> Vec<(HlCode, FwStatus)> {
    d.iter()
        .filter_map(|m| match m {
            Downlink::Hl(r) => Some((r.code, r.status)),
            _ => None,
        })
        .collect()
}

#[test]
fn emergency_stop_on_the_supervisor_port_latches_until_reboot() {
    let mut cf = boot();
    let t = run(&mut cf, 0, 20, Some(&rpyt(0.0, 0)));
    let t = run(&mut cf, t, 300, Some(&rpyt(0.0, 45_000)));
    assert!(cf.firmware().is_flying());
    let estop = SupervisorCommand::EmergencyStop.to_packet().unwrap();
    assert_eq!(estop.header().to_byte(), 0x9D);
    send(&mut cf, t, &estop);
    let t = run(&mut cf, t, 300, Some(&rpyt(0.0, 45_000)));
    assert_eq!(cf.firmware().supervisor_state(), SupervisorState::Locked);
    assert_eq!(cf.firmware().last_output().thrust_pwm, 0.0);
    let text = console_text(&drain(&mut cf));
    assert!(
        text.contains("SYS: emergency stop: locked until reboot"),
        "{text}"
    );
    send(&mut cf, t, &takeoff(0, 0.5));
    let d = drain(&mut cf);
    assert_eq!(hl_status(&d), vec![(HlCode::Takeoff2, FwStatus::Busy)]);
    // A reboot (a new emulated CF) flies again.
    let mut cf = boot();
    let t = run(&mut cf, 0, 20, Some(&rpyt(0.0, 0)));
    run(&mut cf, t, 300, Some(&rpyt(0.0, 45_000)));
    assert!(cf.firmware().is_flying());
}

#[test]
fn emergency_stop_by_localization_param_and_watchdog() {
    // Localization generic type 3 (the pre-protocol-12 path).
    let mut cf = boot();
    // The supervisor acts on its 25 Hz tick, and from boot it first leaves "not initialised":
    // free fall at the second tick (80 ms), Locked at the third.
    send(&mut cf, 0, &LocGeneric::EmergencyStop.to_packet().unwrap());
    run(&mut cf, 0, 119, None);
    assert_eq!(
        cf.firmware().supervisor_state(),
        SupervisorState::ExceptFreeFall
    );
    run(&mut cf, 119, 1, None);
    assert_eq!(cf.firmware().supervisor_state(), SupervisorState::Locked);
    // Param stabilizer.stop ≠ 0.
    let mut cf = boot();
    let id = toc::find_param_full("stabilizer.stop").unwrap();
    let w = ParamWrite {
        id,
        value: RawValue::new(&[1]).unwrap(),
    };
    send(&mut cf, 0, &w.to_packet().unwrap());
    run(&mut cf, 0, 200, None);
    assert_eq!(cf.firmware().supervisor_state(), SupervisorState::Locked);
    assert_eq!(cf.param("stabilizer.stop"), Some(1.0));
    // The e-stop watchdog: off until the first packet, then a gap > 1 s trips it.
    let mut cf = boot();
    run(&mut cf, 0, 3000, None);
    assert!(cf.firmware().can_fly());
    let wdt = SupervisorCommand::EmergencyStopWatchdog
        .to_packet()
        .unwrap();
    send(&mut cf, 3000, &wdt);
    let t = run(&mut cf, 3000, 900, None);
    send(&mut cf, t, &wdt);
    let t = run(&mut cf, t, 900, None);
    assert!(cf.firmware().can_fly(), "fed in time");
    run(&mut cf, t, 200, None);
    assert_eq!(cf.firmware().supervisor_state(), SupervisorState::Locked);
    assert_eq!(cf.firmware().lock_reason(), Some("emergency-stop watchdog"));
}

#[test]
fn hl_takeoff_to_half_a_metre_shows_in_the_state_estimate_log() {
    let mut cf = boot();
    drain(&mut cf);
    // A real Crazyflie boots with HL group mask 0: it belongs to no group, so a command for
    // group 1 is acknowledged but ignored (`isInGroup`).
    assert_eq!(cf.param("hlCommander.groupmask"), Some(0.0));
    let t = run(&mut cf, 0, 300, None);
    send(&mut cf, t, &takeoff(0b01, 0.5));
    assert_eq!(
        hl_status(&drain(&mut cf)),
        vec![(HlCode::Takeoff2, FwStatus::Ok)]
    );
    let t = run(&mut cf, t, 500, None);
    assert_eq!(cf.truth().pos_m.z, 0.0);
    // Join group 1; then a group-2 command is still ignored.
    let mask = HlCommand::SetGroupMask { group_mask: 0b01 };
    send(&mut cf, t, &mask.to_packet().unwrap());
    assert_eq!(cf.param("hlCommander.groupmask"), Some(1.0));
    send(&mut cf, t, &takeoff(0b10, 0.5));
    let t = run(&mut cf, t, 500, None);
    assert_eq!(cf.truth().pos_m.z, 0.0);
    let z = toc::find_log("stateEstimate.z").unwrap();
    let create = LogControl::CreateV2 {
        block_id: 3,
        vars: LogVarList::new(&[LogVar::toc(z, LogType::F32)]).unwrap(),
    };
    send(&mut cf, t, &create.to_packet().unwrap());
    let start = LogControl::Start {
        block_id: 3,
        period_10ms: 10,
    };
    send(&mut cf, t, &start.to_packet().unwrap());
    send(&mut cf, t, &takeoff(0b01, 0.5));
    drain(&mut cf);
    let t = run(&mut cf, t, 4000, None);
    let zs: Vec<(u32, f64)> = drain(&mut cf)
        .into_iter()
        .filter_map(|m| match m {
            Downlink::LogData(d) => {
                let v = d.values(&[LogType::F32]).next().unwrap().unwrap();
                Some((d.timestamp_ms, v.as_f64()))
            }
            _ => None,
        })
        .collect();
    assert_eq!(zs.len(), 40, "10 Hz for 4 s: {zs:?}");
    assert!(zs.windows(2).all(|w| w[1].0 - w[0].0 == 100));
    let (ts, z_end) = *zs.last().unwrap();
    assert_eq!(u64::from(ts), t);
    assert!((z_end - 0.5).abs() < 0.05, "{zs:?}");
    assert!((cf.log_value("stateEstimate.z").unwrap() - z_end).abs() < 0.01);
    let bits = bitfield(&mut cf, t);
    assert_ne!(bits & 1 << 8, 0, "HL flying: {bits:#06x}");
}

#[test]
fn position_setpoints_fly_and_notify_stop_hands_over_to_hl() {
    let mut cf = boot();
    let pos = GenericSetpoint::Position(PositionSetpoint {
        x_m: 0.2,
        y_m: -0.1,
        z_m: 0.4,
        yaw_deg: 0.0,
    })
    .to_packet()
    .unwrap();
    let t = run(&mut cf, 0, 4000, Some(&pos));
    let p = cf.truth().pos_m;
    assert!((p - Vector3::new(0.2, -0.1, 0.4)).norm() < 0.05, "{p:?}");
    let notify = radio::crtp::generic::NotifySetpointStop { remain_valid_ms: 0 }
        .to_packet()
        .unwrap();
    send(&mut cf, t, &notify);
    let land = HlCommand::Land2(TakeoffLand2 {
        group_mask: 0,
        height_m: 0.0,
        yaw_rad: 0.0,
        use_current_yaw: true,
        duration_s: 2.0,
    })
    .to_packet()
    .unwrap();
    send(&mut cf, t, &land);
    // No setpoint stream any more, yet no watchdog lock: HL has the priority.
    run(&mut cf, t, 3500, None);
    assert!(cf.firmware().can_fly());
    assert!(cf.truth().pos_m.z < 0.06, "{}", cf.truth().pos_m.z);
}

#[test]
fn packed_positions_take_the_item_with_our_id() {
    let mut cf = EmulatedCrazyflie::new(
        CfConfig {
            address: 0xE7_E7E7_E705,
            ..CfConfig::default()
        },
        Instant::ZERO,
    );
    let items = [
        PackedPositionItem {
            id: 7,
            pos_mm: MilliVec3::from_si(-1.0, 0.0, 1.5),
        },
        PackedPositionItem {
            id: 5,
            pos_mm: MilliVec3::from_si(1.0, 2.0, 0.5),
        },
    ];
    let p = ExtPositionPacked::new(&items).unwrap().to_packet().unwrap();
    send(&mut cf, 10, &p);
    let (t, pos) = cf.firmware().last_ext_pos().unwrap();
    assert_eq!(t, Instant::from_millis(10));
    assert!((pos - Vector3::new(1.0, 2.0, 0.5)).norm() < 1e-6);
    assert_eq!(cf.counters().peer_positions, 1);
}

#[test]
fn link_platform_and_echo_replies() {
    let mut cf = boot();
    drain(&mut cf);
    send(&mut cf, 0, &CrtpPacket::parse(&[0xFD, 0x00]).unwrap());
    match drain(&mut cf).as_slice() {
        [Downlink::LinkSource(s)] => {
            assert!(s.is_crazyflie());
            assert_eq!(s.text.len(), 30);
            assert!(s.text.as_bytes()[18..].iter().all(|&b| b == 0));
        }
        other => panic!("{other:?}"),
    }
    for (q, want) in [
        (VersionQuery::ProtocolVersion, None),
        (VersionQuery::FirmwareVersion, Some("2026.04")),
        (VersionQuery::DeviceType, Some("Crazyflie")),
    ] {
        send(
            &mut cf,
            0,
            &VersionRequest { query: q }.to_packet().unwrap(),
        );
        match (drain(&mut cf).as_slice(), want) {
            ([Downlink::Version(VersionReply::ProtocolVersion { version })], None) => {
                assert_eq!(*version, 12)
            }
            ([Downlink::Version(VersionReply::FirmwareVersion(t))], Some(w))
            | ([Downlink::Version(VersionReply::DeviceType(t))], Some(w)) => {
                assert!(t.to_str().unwrap().contains(w))
            }
            (other, _) => panic!("{other:?}"),
        }
    }
    // Echo immediately, then with crtpsrv.echoDelay = 20 ms.
    let echo = CrtpPacket::parse(&[0xFC, 1, 2, 3]).unwrap();
    send(&mut cf, 0, &echo);
    assert_eq!(cf.pop_downlink().unwrap().data(), &[1, 2, 3]);
    let id = toc::find_param_full("crtpsrv.echoDelay").unwrap();
    let w = ParamWrite {
        id,
        value: RawValue::new(&20u16.to_le_bytes()).unwrap(),
    };
    send(&mut cf, 0, &w.to_packet().unwrap());
    drain(&mut cf);
    send(&mut cf, 0, &echo);
    let t = run(&mut cf, 0, 19, None);
    assert_eq!(cf.downlink_len(), 0);
    run(&mut cf, t, 2, None);
    assert_eq!(cf.pop_downlink().unwrap().data(), &[1, 2, 3]);
    // Memory count (cflib's connect sequence): no memories.
    send(&mut cf, 0, &CrtpPacket::parse(&[0x4C, 0x01]).unwrap());
    let m = cf.pop_downlink().unwrap();
    assert_eq!((m.header().to_byte(), m.data()), (0x40, &[1u8, 0][..]));
}

#[test]
fn malformed_and_unsupported_input_is_counted_never_fatal() {
    let mut cf = boot();
    let now = Instant::ZERO;
    assert!(matches!(
        cf.receive_crtp(now, &[]),
        Err(CfRxError::Malformed(_))
    ));
    assert!(matches!(
        cf.receive_crtp(now, &[0x3C; 32]),
        Err(CfRxError::Malformed(_))
    ));
    assert!(matches!(
        cf.receive_crtp(now, &[0x3C, 0, 0]),
        Err(CfRxError::Malformed(_))
    ));
    assert!(matches!(
        cf.receive_crtp(now, &[0x1C, 0]),
        Err(CfRxError::Unsupported { port: 1, .. })
    ));
    assert_eq!(cf.receive_crtp(now, &[0xFF]), Ok(()));
    // Unknown HL command: refused with ENOEXEC, like the firmware.
    drain(&mut cf);
    assert!(cf.receive_crtp(now, &[0x8C, 0x7F, 1, 2]).is_err());
    assert_eq!(
        hl_status(&drain(&mut cf)),
        vec![(HlCode::Unknown(0x7F), FwStatus::NoExec)]
    );
    let c = cf.counters();
    assert_eq!((c.rx_malformed, c.rx_unsupported, c.rx_null), (3, 2, 1));
}

#[test]
fn the_downlink_queue_is_bounded_and_counts_drops() {
    let mut cf = EmulatedCrazyflie::new(
        CfConfig {
            downlink_capacity: 4,
            ..CfConfig::default()
        },
        Instant::ZERO,
    );
    drain(&mut cf);
    let dropped0 = cf.counters().tx_dropped;
    for _ in 0..10 {
        send(&mut cf, 0, &CrtpPacket::parse(&[0xFD, 0x00]).unwrap());
    }
    assert_eq!(cf.downlink_len(), 4);
    assert_eq!(cf.counters().tx_dropped - dropped0, 6);
}
