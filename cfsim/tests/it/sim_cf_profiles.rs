//! Issue 11 (`r11_…`): the emulated Crazyflie per firmware profile, driven through CRTP bytes
//! in simulated time. Per profile: the protocol version it answers; what stopping the setpoints
//! right after motors-off does (Locked from 2023.06, never in 2023.02); notify-setpoint-stop
//! at the end of a flight and a second take-off without a reboot; level-out keeping the last
//! RPYT thrust (≥ 2023.06) or re-locking it (2023.02); which e-stop it obeys; arming on the
//! brushless build; the HL group mask 0 at boot. The firmware sources behind each expectation
//! are cited in `cfsim/src/profile.rs`, `supervisor.rs`, `planner.rs` and `firmware.rs`.

use cfsim::firmware::{FirmwareProfile, PlannerState, Priority, SupervisorState, PLAN_REFUSED};
use cfsim::{CfConfig, CfRxError, EmulatedCrazyflie};
use flocktime::Instant;
use nalgebra::Vector3;
use radio::crtp::commander::RpytSetpoint;
use radio::crtp::dispatch::Downlink;
use radio::crtp::generic::NotifySetpointStop;
use radio::crtp::hl::{HlCommand, TakeoffLand2};
use radio::crtp::localization::LocGeneric;
use radio::crtp::platform::{PlatformCommand, VersionQuery, VersionReply, VersionRequest};
use radio::crtp::supervisor::{SupervisorCommand, SupervisorCommandReply};
use radio::crtp::{CrtpPacket, Message};

use FirmwareProfile as P;

/// One emulated Crazyflie and its clock (ms since boot).
struct Sim {
    cf: EmulatedCrazyflie,
    t_ms: u64,
}

impl Sim {
    fn boot(profile: FirmwareProfile) -> Self {
        let cfg = CfConfig {
            profile,
            ..CfConfig::default()
        };
        Sim {
            cf: EmulatedCrazyflie::new(cfg, Instant::ZERO),
            t_ms: 0,
        }
    }
    fn try_send(&mut self, p: &CrtpPacket) -> Result<(), CfRxError> {
        let mut b = [0u8; 32];
        let n = p.emit(&mut b).unwrap();
        self.cf
            .receive_crtp(Instant::from_millis(self.t_ms), &b[..n])
    }
    fn send(&mut self, p: &CrtpPacket) {
        self.try_send(p).unwrap();
    }
    /// Run `ms` 1 ms ticks, sending `p` every 10 ms if given.
    fn run(&mut self, ms: u64, p: Option<&CrtpPacket>) {
        for k in 0..ms {
            if let Some(p) = p {
                if k % 10 == 0 {
                    self.send(p);
                }
            }
            self.t_ms += 1;
            self.cf
                .step(Instant::from_millis(self.t_ms), 0.001, Vector3::zeros());
        }
    }
    fn drain(&mut self) -> Vec<Downlink> {
        std::iter::from_fn(|| self.cf.pop_downlink())
            .filter_map(|p| Downlink::decode(&p).ok())
            .collect()
    }
    fn raw_replies(&mut self, port: u8, channel: u8) -> Vec<Vec<u8>> {
        std::iter::from_fn(|| self.cf.pop_downlink())
            .filter(|p| u8::from(p.header().port) == port && p.header().channel == channel)
            .map(|p| p.data().to_vec())
            .collect()
    }
    fn state(&self) -> SupervisorState {
        self.cf.firmware().supervisor_state()
    }
    fn z(&self) -> f64 {
        self.cf.truth().pos_m.z
    }
    fn thrust(&self) -> f64 {
        self.cf.firmware().last_output().thrust_pwm
    }
    fn console(&mut self) -> String {
        self.drain()
            .iter()
            .filter_map(|m| match m {
                Downlink::Console(c) => {
                    Some(String::from_utf8_lossy(c.text.as_bytes()).into_owned())
                }
                _ => None,
            })
            .collect()
    }
    /// Boot to ready without sending a setpoint: wait out the supervisor's boot ticks and arm
    /// if the build needs it (on the supervisor port, protocol 12).
    fn ready_for_hl(&mut self) {
        self.run(200, None);
        if self.cf.profile().requires_arming() {
            self.send(&arm(true));
            self.run(100, None);
        }
    }
    /// [`Self::ready_for_hl`], then unlock the thrust with zero-thrust setpoints.
    fn ready(&mut self) {
        self.ready_for_hl();
        self.run(20, Some(&rpyt(0)));
    }
    /// Climb on RPYT thrust, then cut the thrust (zero-thrust setpoints) for `off_ms`: the
    /// airframe drops back to the floor. Returns the time the thrust dropped.
    fn hop(&mut self, off_ms: u64) -> u64 {
        self.run(800, Some(&rpyt(45_000)));
        assert!(
            self.z() > 0.1,
            "{:?} airborne: z {}",
            self.cf.profile(),
            self.z()
        );
        let t_off = self.t_ms;
        self.run(off_ms, Some(&rpyt(0)));
        t_off
    }
}

fn rpyt(thrust_pwm: u16) -> CrtpPacket {
    RpytSetpoint {
        roll_deg: 0.0,
        pitch_deg: 0.0,
        yaw_rate_dps: 0.0,
        thrust_pwm,
    }
    .to_packet()
    .unwrap()
}

fn arm(arm: bool) -> CrtpPacket {
    SupervisorCommand::Arm { arm }.to_packet().unwrap()
}

fn notify() -> CrtpPacket {
    NotifySetpointStop { remain_valid_ms: 0 }
        .to_packet()
        .unwrap()
}

fn hl_takeoff(group_mask: u8) -> CrtpPacket {
    HlCommand::Takeoff2(TakeoffLand2 {
        group_mask,
        height_m: 0.5,
        yaw_rad: 0.0,
        use_current_yaw: true,
        duration_s: 2.0,
    })
    .to_packet()
    .unwrap()
}

fn hl_status(d: &[Downlink]) -> Vec<u8> {
    d.iter()
        .filter_map(|m| match m {
            Downlink::Hl(r) => Some(u8::from(r.status)),
            _ => None,
        })
        .collect()
}

#[test]
fn r11_each_profile_answers_its_protocol_version_tag_and_device_type() {
    for (p, proto, tag) in [
        (P::V2023_02, 5, "2023.02"),
        (P::V2023_06, 6, "2023.06"),
        (P::V2025, 10, "2025.12"),
        (P::V2026_04, 12, "2026.04"),
        (P::Brushless2026, 12, "2026.04"),
    ] {
        let mut s = Sim::boot(p);
        assert_eq!(s.cf.profile(), p);
        assert_eq!(s.cf.config().protocol_version(), proto);
        s.drain();
        // cflib's probe: link source first, then the protocol version (§4.7).
        s.send(&CrtpPacket::parse(&[0xFD, 0x00]).unwrap());
        for q in [
            VersionQuery::ProtocolVersion,
            VersionQuery::FirmwareVersion,
            VersionQuery::DeviceType,
        ] {
            s.send(&VersionRequest { query: q }.to_packet().unwrap());
        }
        let mut raw = Vec::new();
        while let Some(pkt) = s.cf.pop_downlink() {
            raw.push(pkt);
        }
        let d: Vec<Downlink> = raw.iter().map(|p| Downlink::decode(p).unwrap()).collect();
        assert!(matches!(d[0], Downlink::LinkSource(ref l) if l.is_crazyflie()));
        // `[00][int32 LE]`, 5 bytes (platformservice.c `getProtocolVersion`).
        assert_eq!(raw[1].data(), &[0, proto, 0, 0, 0], "{p:?}");
        assert_eq!(
            d[1],
            Downlink::Version(VersionReply::ProtocolVersion {
                version: proto.into()
            })
        );
        match (&d[2], &d[3]) {
            (
                Downlink::Version(VersionReply::FirmwareVersion(t)),
                Downlink::Version(VersionReply::DeviceType(n)),
            ) => {
                assert_eq!(t.to_str().unwrap(), tag);
                let want = if p == P::Brushless2026 {
                    "Crazyflie 2.1 Brushless"
                } else {
                    "Crazyflie 2.1"
                };
                assert_eq!(n.to_str().unwrap(), want);
            }
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn r11_stopping_setpoints_right_after_motors_off_locks_from_2023_06() {
    for p in FirmwareProfile::ALL {
        let mut s = Sim::boot(p);
        s.ready();
        // Land (thrust 0 for 1 s, back on the floor), then the daemon quits: no more packets.
        let t_off = s.hop(1000);
        assert!(s.z() < 0.01, "{p:?} landed: {}", s.z());
        s.drain();
        s.run(600, None);
        if p == P::V2023_02 {
            // No state machine: the commander levels out and drops the priority; there is no
            // lock (commander.c @2023.02 ~l.101-126).
            assert_eq!(s.cf.firmware().priority(), Priority::Disable, "{p:?}");
            s.run(3000, None);
            assert!(s.cf.firmware().can_fly());
            assert_ne!(s.state(), SupervisorState::Locked);
            continue;
        }
        // Still "flying" (thrust dropped < 2 s ago), setpoint 500 ms old: level-out...
        assert_eq!(s.state(), SupervisorState::WarningLevelOut, "{p:?}");
        // ...which has no exit to Landed: at 2 s, free fall, then Locked.
        s.run(1500, None);
        assert_eq!(s.state(), SupervisorState::Locked, "{p:?}");
        assert!(s.t_ms - t_off < 4000);
        let text = s.console();
        assert!(text.contains("SUP: Locked, reboot required"), "{text}");
        assert!(text.contains("commander watchdog"), "{text}");
        // A reboot is needed: setpoints no longer spin the motors.
        s.run(500, Some(&rpyt(45_000)));
        assert_eq!(s.thrust(), 0.0);
        assert!(!s.cf.firmware().can_fly());
    }
}

#[test]
fn r11_zero_setpoints_for_more_than_two_seconds_then_stopping_does_not_lock() {
    for p in FirmwareProfile::ALL {
        let mut s = Sim::boot(p);
        s.ready();
        s.hop(2500);
        s.run(6000, None);
        assert_ne!(s.state(), SupervisorState::Locked, "{p:?}");
        if p.has_supervisor_state_machine() {
            // Landed → Reset → pre-flight checks → (auto-)armed → ready (3 s landed timeout
            // from 2024.10).
            let want = if p.requires_arming() {
                SupervisorState::PreFlChecksPassed
            } else {
                SupervisorState::ReadyToFly
            };
            assert_eq!(s.state(), want, "{p:?}");
        }
    }
}

#[test]
fn r11_notify_setpoint_stop_after_landing_then_a_second_take_off_without_reboot() {
    for p in [P::V2025, P::V2026_04, P::Brushless2026] {
        let mut s = Sim::boot(p);
        s.ready();
        s.hop(100);
        // Hand over to the HL commander right after motors-off, then go quiet.
        s.send(&notify());
        s.run(6000, None);
        assert_eq!(s.cf.firmware().priority(), Priority::HighLevel);
        assert_eq!(s.cf.firmware().planner_state(), PlannerState::Idle);
        if p.requires_arming() {
            // Landed for 3 s → Reset disarms: arm again for the next flight.
            assert_eq!(s.state(), SupervisorState::PreFlChecksPassed, "{p:?}");
            s.run(500, Some(&rpyt(45_000)));
            assert_eq!(s.thrust(), 0.0, "disarmed: motors stopped");
            // The commander holds that 45000 and would apply it the moment the arming lands:
            // leave a zero-thrust setpoint behind first.
            s.run(20, Some(&rpyt(0)));
            s.send(&arm(true));
            s.run(100, None);
        }
        assert_eq!(s.state(), SupervisorState::ReadyToFly, "{p:?}");
        // The thrust lock stays open (the priority never returns to DISABLE after boot), so
        // the second take-off needs no zero-thrust packet.
        assert!(!s.cf.firmware().thrust_locked());
        s.run(800, Some(&rpyt(45_000)));
        assert!(s.z() > 0.1, "{p:?} second flight: z {}", s.z());
        // And the HL commander flies it too, after another clean hand-over.
        s.run(1500, Some(&rpyt(0)));
        s.send(&notify());
        s.run(100, None);
        s.drain();
        s.send(&hl_takeoff(0));
        assert_eq!(hl_status(&s.drain()), vec![0]);
        s.run(4000, None);
        assert!((s.z() - 0.5).abs() < 0.05, "{p:?} HL take-off: z {}", s.z());
    }
}

#[test]
fn r11_notify_alone_is_not_enough_on_2023_06_the_planner_is_disabled() {
    // Up to 2023.06 a low-level setpoint *disables* the planner, and a disabled planner
    // writes no setpoint: after the hand-over nothing refreshes the setpoint and the
    // watchdog locks the Crazyflie as if the daemon had just gone quiet.
    let mut s = Sim::boot(P::V2023_06);
    s.ready();
    s.hop(100);
    s.send(&notify());
    assert_eq!(s.cf.firmware().planner_state(), PlannerState::Disabled);
    s.run(3000, None);
    assert_eq!(s.state(), SupervisorState::Locked);
    // Notify plus an HL stop (planner idle → motors-off setpoints) ends the flight cleanly,
    // and the Crazyflie flies again without a reboot.
    let mut s = Sim::boot(P::V2023_06);
    s.ready();
    s.hop(100);
    s.send(&notify());
    s.send(&HlCommand::Stop { group_mask: 0 }.to_packet().unwrap());
    s.run(3000, None);
    assert_eq!(s.state(), SupervisorState::ReadyToFly);
    s.run(800, Some(&rpyt(45_000)));
    assert!(s.z() > 0.1, "second flight: z {}", s.z());
}

#[test]
fn r11_on_2023_02_notify_never_locks_but_the_next_flight_needs_a_zero_thrust_unlock() {
    let mut s = Sim::boot(P::V2023_02);
    s.ready();
    s.hop(100);
    s.send(&notify());
    s.run(3000, None);
    assert!(s.cf.firmware().can_fly());
    // The disabled planner refuses a take-off (`plan_takeoff` needs an idle planner) …
    s.drain();
    s.send(&hl_takeoff(0));
    assert_eq!(hl_status(&s.drain()), vec![PLAN_REFUSED]);
    // … and the commander's watchdog dropped the priority to DISABLE, so RPYT re-locks.
    s.run(500, Some(&rpyt(45_000)));
    assert!(s.cf.firmware().thrust_locked());
    assert_eq!(s.z(), 0.0);
    s.run(20, Some(&rpyt(0)));
    s.run(800, Some(&rpyt(45_000)));
    assert!(s.z() > 0.1, "z {}", s.z());
}

#[test]
fn r11_level_out_keeps_the_last_rpyt_thrust_from_2023_06() {
    for p in [P::V2023_06, P::V2025, P::V2026_04, P::Brushless2026] {
        let mut s = Sim::boot(p);
        s.ready();
        s.run(1000, Some(&rpyt(42_000)));
        let z0 = s.z();
        assert!(z0 > 0.1, "{p:?} airborne");
        // A 0.6 s link outage.
        s.run(550, None);
        assert_eq!(s.state(), SupervisorState::WarningLevelOut, "{p:?}");
        assert_eq!(
            s.thrust(),
            42_000.0,
            "{p:?}: the last thrust, no altitude hold"
        );
        assert_eq!(s.cf.firmware().last_output().roll_deg, 0.0);
        s.run(50, None);
        let vz = s.cf.truth().vel_mps.z;
        assert!(s.z() > z0 && vz > 0.1, "{p:?} still climbing: vz {vz}");
        // The link returns: back to flying on the new setpoints, no re-lock.
        s.run(100, Some(&rpyt(38_000)));
        assert_eq!(s.state(), SupervisorState::Flying, "{p:?}");
        assert_eq!(s.thrust(), 38_000.0, "{p:?}");
    }
}

#[test]
fn r11_link_outage_relocks_the_thrust_on_2023_02_and_it_falls_though_the_link_returns() {
    let mut s = Sim::boot(P::V2023_02);
    s.ready();
    s.run(1000, Some(&rpyt(42_000)));
    assert!(s.z() > 0.1);
    s.run(550, None);
    // Levelled, thrust kept, but the priority is back to DISABLE.
    assert_eq!(s.thrust(), 42_000.0);
    assert_eq!(s.cf.firmware().priority(), Priority::Disable);
    s.run(50, None);
    // The link returns with the same thrust: the RPYT decoder re-locks, the motors stop.
    s.run(1500, Some(&rpyt(42_000)));
    assert!(s.cf.firmware().thrust_locked());
    assert_eq!(s.thrust(), 0.0);
    assert_eq!(s.z(), 0.0, "fell to the floor");
    // Only a zero-thrust setpoint unlocks it.
    s.run(20, Some(&rpyt(0)));
    s.run(800, Some(&rpyt(45_000)));
    assert!(s.z() > 0.1);
}

#[test]
fn r11_supervisor_port_estop_is_dropped_below_protocol_12() {
    for p in FirmwareProfile::ALL {
        let mut s = Sim::boot(p);
        s.ready();
        s.run(500, Some(&rpyt(45_000)));
        let before = s.cf.counters().rx_unsupported;
        let r = s.try_send(&SupervisorCommand::EmergencyStop.to_packet().unwrap());
        s.run(300, Some(&rpyt(45_000)));
        if p.protocol_version() < 12 {
            assert!(
                matches!(r, Err(CfRxError::Unsupported { port: 9, .. })),
                "{p:?}"
            );
            assert_eq!(s.cf.counters().rx_unsupported, before + 1);
            assert_eq!(s.thrust(), 45_000.0, "{p:?} ignored the e-stop");
            assert!(!s.cf.firmware().emergency_stopped());
        } else {
            assert_eq!(r, Ok(()));
            assert_eq!(s.state(), SupervisorState::Locked, "{p:?}");
            assert_eq!(s.thrust(), 0.0);
            assert!(s.cf.firmware().emergency_stopped());
        }
    }
}

#[test]
fn r11_localization_estop_is_obeyed_by_every_profile() {
    for p in FirmwareProfile::ALL {
        let mut s = Sim::boot(p);
        s.ready();
        s.run(500, Some(&rpyt(45_000)));
        s.send(&LocGeneric::EmergencyStop.to_packet().unwrap());
        s.run(100, Some(&rpyt(45_000)));
        assert_eq!(s.thrust(), 0.0, "{p:?}");
        assert!(s.cf.firmware().emergency_stopped(), "{p:?}");
        if p.has_supervisor_state_machine() {
            assert_eq!(s.state(), SupervisorState::Locked, "{p:?}");
        } else {
            // 2023.02: a stabilizer flag, not a lock; the param reads it back, and an e-stop
            // watchdog packet clears it again (stabilizer.c @2023.02 ~l.340-354).
            assert_eq!(s.cf.param("stabilizer.stop"), Some(1.0));
            s.send(&LocGeneric::EmergencyStopWatchdog.to_packet().unwrap());
            s.run(100, Some(&rpyt(45_000)));
            assert!(!s.cf.firmware().emergency_stopped());
            assert_eq!(s.thrust(), 45_000.0);
        }
    }
}

#[test]
fn r11_brushless_flies_only_after_an_arm_request() {
    let mut s = Sim::boot(P::Brushless2026);
    s.run(200, None);
    s.run(20, Some(&rpyt(0)));
    s.run(800, Some(&rpyt(45_000)));
    assert_eq!(s.z(), 0.0);
    assert_eq!(s.thrust(), 0.0);
    assert_eq!(s.state(), SupervisorState::PreFlChecksPassed);
    // (The commander keeps that last setpoint: arming now would apply its 45000 at once, as
    // the real one does. Leave a zero-thrust setpoint behind first.)
    s.run(20, Some(&rpyt(0)));
    let now = Instant::from_millis(s.t_ms);
    let bits = s.cf.firmware().state_bitfield(now);
    assert_eq!(
        bits & 0b1111,
        0b0001,
        "can be armed, not armed, no auto-arm: {bits:#06x}"
    );
    s.drain();
    s.send(&hl_takeoff(0));
    assert_eq!(hl_status(&s.drain()), vec![16], "EBUSY while not armed");
    // Arm on the supervisor port (protocol 12).
    s.send(&arm(true));
    assert_eq!(
        s.drain(),
        vec![Downlink::Supervisor(SupervisorCommandReply::Arm {
            success: true,
            is_armed: true
        })]
    );
    s.run(100, None);
    assert_eq!(s.state(), SupervisorState::ReadyToFly);
    let bits = s.cf.firmware().state_bitfield(Instant::from_millis(s.t_ms));
    assert_eq!(bits & 0b1111, 0b1010, "armed, can fly: {bits:#06x}");
    // Armed motors idle at 7000 on the floor.
    assert_eq!(s.thrust(), 7000.0);
    assert_eq!(s.z(), 0.0);
    s.run(800, Some(&rpyt(45_000)));
    assert!(s.z() > 0.1);
    // The deprecated platform-port arm works too (3-byte reply from 2026.04).
    let mut s = Sim::boot(P::Brushless2026);
    s.run(200, None);
    s.drain();
    s.send(&PlatformCommand::Arm { arm: true }.to_packet().unwrap());
    assert_eq!(s.raw_replies(13, 0), vec![vec![1, 1, 1]]);
    s.run(100, None);
    assert_eq!(s.state(), SupervisorState::ReadyToFly);
}

#[test]
fn r11_platform_arm_reply_per_release() {
    for (p, want) in [
        // 2023.02 has no arm command: the packet comes back unchanged.
        (P::V2023_02, vec![1, 1]),
        // 2023.06-2025.12 truncate the reply to `[01][success]`.
        (P::V2023_06, vec![1, 1]),
        (P::V2025, vec![1, 1]),
        (P::V2026_04, vec![1, 1, 1]),
    ] {
        let mut s = Sim::boot(p);
        s.run(200, None);
        s.drain();
        s.send(&PlatformCommand::Arm { arm: true }.to_packet().unwrap());
        assert_eq!(s.raw_replies(13, 0), vec![want], "{p:?}");
        let bits = s.cf.firmware().state_bitfield(Instant::from_millis(s.t_ms));
        assert_ne!(bits & 1 << 2, 0, "{p:?} brushed builds are auto-armed");
    }
}

#[test]
fn r11_hl_group_mask_is_0_at_boot_on_every_profile() {
    for p in FirmwareProfile::ALL {
        let mut s = Sim::boot(p);
        // No low-level setpoint first: up to 2023.06 it would disable the planner.
        s.ready_for_hl();
        assert_eq!(s.cf.firmware().group_mask(), 0, "{p:?}");
        assert_eq!(s.cf.param("hlCommander.groupmask"), Some(0.0));
        // Group 1: acknowledged, ignored (a CF with mask 0 is in no group).
        s.drain();
        s.send(&hl_takeoff(0b01));
        assert_eq!(hl_status(&s.drain()), vec![0]);
        s.run(1000, None);
        assert_eq!(s.z(), 0.0, "{p:?}");
        // Group 0 addresses every Crazyflie.
        s.send(&hl_takeoff(0));
        s.run(4000, None);
        assert!((s.z() - 0.5).abs() < 0.05, "{p:?}: z {}", s.z());
    }
}

#[test]
fn r11_brushless_arming_applies_the_setpoint_the_commander_still_holds() {
    // Disarmed, the supervisor replaces the setpoint with the null one, but the commander keeps
    // the last one received; once armed (ready to fly, no override) it is applied as it is.
    let mut s = Sim::boot(P::Brushless2026);
    s.run(200, None);
    s.run(20, Some(&rpyt(0)));
    s.run(100, Some(&rpyt(45_000)));
    assert_eq!(s.thrust(), 0.0);
    s.send(&arm(true));
    s.run(100, None);
    assert_eq!(s.thrust(), 45_000.0, "the stale setpoint spins the motors");
    // No fresh setpoint follows, so once airborne the watchdog levels it out and locks it.
    s.run(2500, None);
    assert_eq!(s.state(), SupervisorState::Locked);
}

#[test]
fn r11_thirty_seconds_armed_on_the_ground_disarms_from_2025() {
    // Pre-flight timeout (2025.02+): ready to fly for 30 s without flying → pre-flight checks
    // not passed, disarmed. Auto-armed builds re-arm at once; the brushless one must be armed
    // again. 2023.06 has no such timeout.
    for (p, want) in [
        (P::V2023_06, SupervisorState::ReadyToFly),
        (P::V2025, SupervisorState::ReadyToFly),
        (P::V2026_04, SupervisorState::ReadyToFly),
        (P::Brushless2026, SupervisorState::PreFlChecksPassed),
    ] {
        let mut s = Sim::boot(p);
        s.ready_for_hl();
        assert_eq!(s.state(), SupervisorState::ReadyToFly, "{p:?}");
        s.run(31_000, None);
        assert_eq!(s.state(), want, "{p:?}");
        assert_eq!(s.cf.firmware().is_armed(), !p.requires_arming(), "{p:?}");
    }
}

#[test]
fn r11_estop_takes_effect_at_the_next_25_hz_supervisor_tick() {
    // The e-stop only sets a latch; the supervisor acts on it at its 25 Hz tick (free fall:
    // motors cut) and enters Locked one tick later. 2023.02's stabilizer flag cuts the
    // motors on the next 1 kHz step.
    for p in FirmwareProfile::ALL {
        let mut s = Sim::boot(p);
        s.ready();
        s.run(505, Some(&rpyt(45_000)));
        s.send(&LocGeneric::EmergencyStop.to_packet().unwrap());
        let t0 = s.t_ms;
        let (mut off, mut locked) = (None, None);
        for _ in 0..100 {
            s.run(1, None);
            if off.is_none() && s.thrust() == 0.0 {
                off = Some(s.t_ms - t0);
            }
            if locked.is_none() && s.state() == SupervisorState::Locked {
                locked = Some(s.t_ms - t0);
            }
        }
        if p.has_supervisor_state_machine() {
            let (off, locked) = (off.unwrap(), locked.unwrap());
            // Brushless: on the free-fall step the motors were still allowed when the step
            // began, so they get the idle thrust once more (stabilizer.c reads
            // `supervisorAreMotorsAllowedToRun` before the supervisor update).
            let idle_step = u64::from(p.idle_thrust_pwm() > 0.0);
            assert!(
                (1..=40 + idle_step).contains(&off),
                "{p:?} motors off after {off} ms"
            );
            assert_eq!(locked, off + 40 - idle_step, "{p:?}");
        } else {
            assert_eq!((off, locked), (Some(1), None), "{p:?}");
        }
    }
}
