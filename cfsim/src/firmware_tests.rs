//! Unit tests of `firmware.rs`: thrust lock, watchdog, e-stop and HL flight driven directly
//! through [`Firmware::handle`] and [`Firmware::step`] (no CRTP).

use super::*;
use crate::plant::{Airframe, AirframeParams};

fn rpyt(thrust: u16) -> FirmwareInput {
    FirmwareInput::Rpyt {
        roll_deg: 0.0,
        pitch_deg: 0.0,
        yaw_rate_dps: 0.0,
        thrust_raw: thrust,
    }
}

/// Fly `fw` + airframe for `secs`, sending `input` every 10 ms while `feed(t)` is true.
fn fly(
    fw: &mut Firmware,
    af: &mut Airframe,
    t0_ms: u64,
    secs: f64,
    input: FirmwareInput,
    feed: impl Fn(u64) -> bool,
) -> u64 {
    let steps = (secs * 1000.0) as u64;
    for k in 0..steps {
        let t_ms = t0_ms + k;
        let now = Instant::from_millis(t_ms);
        if k % 10 == 0 && feed(t_ms) {
            fw.handle(now, &input, af.state());
        }
        let cmd = fw.step(now, af.state());
        af.advance(0.001, &cmd, Vector3::zeros());
    }
    t0_ms + steps
}

fn boot(profile: FirmwareProfile) -> (Firmware, Airframe) {
    (
        Firmware::with_profile(FirmwareParams::default(), profile),
        Airframe::new(AirframeParams::default(), Vector3::zeros()),
    )
}

#[test]
fn boots_through_the_preflight_states_to_ready() {
    let (mut fw, mut af) = boot(FirmwareProfile::V2026_04);
    assert_eq!(fw.supervisor_state(), SupervisorState::NotInitialized);
    fly(&mut fw, &mut af, 0, 0.2, rpyt(0), |_| false);
    assert_eq!(fw.supervisor_state(), SupervisorState::ReadyToFly);
    assert!(fw.is_armed());
    let (mut fw, mut af) = boot(FirmwareProfile::Brushless2026);
    fly(&mut fw, &mut af, 0, 0.5, rpyt(0), |_| false);
    assert_eq!(fw.supervisor_state(), SupervisorState::PreFlChecksPassed);
    assert!(!fw.is_armed());
}

#[test]
fn no_thrust_before_the_zero_thrust_unlock() {
    for p in FirmwareProfile::ALL {
        let (mut fw, mut af) = boot(p);
        fw.request_arming(true);
        let t = fly(&mut fw, &mut af, 0, 1.0, rpyt(50_000), |_| true);
        assert!(fw.last_output().thrust_pwm <= p.idle_thrust_pwm(), "{p:?}");
        assert!(fw.thrust_locked());
        assert_eq!(af.state().pos_m.z, 0.0);
        let t = fly(&mut fw, &mut af, t, 0.02, rpyt(0), |_| true);
        assert!(!fw.thrust_locked());
        fw.request_arming(true);
        fly(&mut fw, &mut af, t, 0.5, rpyt(50_000), |_| true);
        assert_eq!(fw.last_output().thrust_pwm, 50_000.0, "{p:?}");
        assert!(af.state().pos_m.z > 0.05);
    }
}

#[test]
fn setpoint_silence_levels_then_locks() {
    let (mut fw, mut af) = boot(FirmwareProfile::V2026_04);
    let t = fly(&mut fw, &mut af, 0, 0.2, rpyt(0), |_| true);
    let tilted = FirmwareInput::Rpyt {
        roll_deg: 3.0,
        pitch_deg: 0.0,
        yaw_rate_dps: 0.0,
        thrust_raw: 42_000,
    };
    let t_last = t + 1000;
    let t = fly(&mut fw, &mut af, t, 1.6, tilted, |t| t < t_last);
    assert_eq!(fw.supervisor_state(), SupervisorState::WarningLevelOut);
    assert_eq!(fw.last_output().roll_deg, 0.0);
    assert_eq!(
        fw.last_output().thrust_pwm,
        42_000.0,
        "the last thrust is kept"
    );
    fly(&mut fw, &mut af, t, 1.5, tilted, |_| false);
    assert_eq!(fw.supervisor_state(), SupervisorState::Locked);
    assert_eq!(fw.last_output().thrust_pwm, 0.0);
    assert_eq!(fw.lock_reason(), Some(WATCHDOG_LOCK_REASON));
}

#[test]
fn legacy_watchdog_never_locks() {
    let (mut fw, mut af) = boot(FirmwareProfile::V2023_02);
    let t = fly(&mut fw, &mut af, 0, 0.02, rpyt(0), |_| true);
    let t_last = t + 1000;
    let t = fly(&mut fw, &mut af, t, 3.5, rpyt(42_000), |t| t < t_last);
    assert_eq!(fw.last_output().thrust_pwm, 0.0);
    assert_eq!(fw.priority(), Priority::Disable);
    assert!(fw.can_fly());
    // The lock re-engaged: thrust needs a zero-thrust packet first.
    let t = fly(&mut fw, &mut af, t, 0.2, rpyt(42_000), |_| true);
    assert!(fw.thrust_locked());
    assert_eq!(fw.last_output().thrust_pwm, 0.0);
    let t = fly(&mut fw, &mut af, t, 0.02, rpyt(0), |_| true);
    fly(&mut fw, &mut af, t, 0.2, rpyt(42_000), |_| true);
    assert_eq!(fw.last_output().thrust_pwm, 42_000.0);
}

#[test]
fn emergency_stop_latches() {
    let (mut fw, mut af) = boot(FirmwareProfile::V2026_04);
    let t = fly(&mut fw, &mut af, 0, 0.2, rpyt(0), |_| true);
    let t = fly(&mut fw, &mut af, t, 0.3, rpyt(45_000), |_| true);
    fw.handle(
        Instant::from_millis(t),
        &FirmwareInput::EmergencyStop,
        af.state(),
    );
    let t = fly(&mut fw, &mut af, t, 0.3, rpyt(45_000), |_| true);
    assert_eq!(fw.supervisor_state(), SupervisorState::Locked);
    assert!(fw.emergency_stopped());
    assert_eq!(fw.last_output().thrust_pwm, 0.0);
    let r = fw.handle(
        Instant::from_millis(t),
        &FirmwareInput::Takeoff {
            group_mask: 0,
            height_m: 0.5,
            yaw_rad: None,
            duration_s: 2.0,
        },
        af.state(),
    );
    assert_eq!(r, Some(EBUSY));
    assert_ne!(fw.state_bitfield(Instant::from_millis(t)) & (1 << 6), 0);
}

#[test]
fn hl_takeoff_reaches_height_and_land_stops_motors() {
    // A perfect estimate (no drift): this is about the planner, not the estimator.
    let params = FirmwareParams {
        drift_mps2: Vector3::zeros(),
        ..FirmwareParams::default()
    };
    let mut fw = Firmware::with_profile(params, FirmwareProfile::V2026_04);
    let mut af = Airframe::new(AirframeParams::default(), Vector3::new(0.3, -0.2, 0.0));
    let t = fly(&mut fw, &mut af, 0, 0.2, rpyt(0), |_| false);
    let takeoff = FirmwareInput::Takeoff {
        group_mask: 0,
        height_m: 0.5,
        yaw_rad: None,
        duration_s: 2.0,
    };
    assert_eq!(
        fw.handle(Instant::from_millis(t), &takeoff, af.state()),
        Some(0)
    );
    // A second take-off while flying is refused by the planner.
    let t = fly(&mut fw, &mut af, t, 0.5, takeoff, |_| false);
    assert_eq!(
        fw.handle(Instant::from_millis(t), &takeoff, af.state()),
        Some(PLAN_REFUSED)
    );
    let t = fly(&mut fw, &mut af, t, 3.5, takeoff, |_| false);
    assert!(
        (af.state().pos_m.z - 0.5).abs() < 0.05,
        "{}",
        af.state().pos_m.z
    );
    assert!((af.state().pos_m.x - 0.3).abs() < 0.05);
    let land = FirmwareInput::Land {
        group_mask: 0,
        height_m: 0.0,
        yaw_rad: None,
        duration_s: 2.0,
    };
    fw.handle(Instant::from_millis(t), &land, af.state());
    fly(&mut fw, &mut af, t, 4.0, land, |_| false);
    assert!(af.state().pos_m.z < 0.06, "{}", af.state().pos_m.z);
    assert_eq!(fw.last_output().thrust_pwm, 0.0);
    assert_eq!(fw.planner_state(), PlannerState::Idle);
}

#[test]
fn external_positions_count_only_with_the_kalman_estimator() {
    let params = FirmwareParams {
        drift_mps2: Vector3::new(0.0, 0.0, -0.02),
        ..FirmwareParams::default()
    };
    let af = Airframe::new(AirframeParams::default(), Vector3::new(0.0, 0.0, 0.0));
    let truth = *af.state();
    let t = |ms: u64| Instant::from_millis(ms);
    // Booted with the default (complementary): positions are received, not fused.
    let mut fw = Firmware::with_profile(params, FirmwareProfile::V2026_04);
    fw.step(t(0), &truth);
    fw.handle(t(2000), &FirmwareInput::ExtPos(Vector3::zeros()), &truth);
    let e = fw.estimate(t(2100), &truth);
    assert!(e.pos_m.z < -0.03, "drifts from boot: {}", e.pos_m.z);
    // Kalman: fused, no drift while they arrive.
    fw.handle(t(2100), &FirmwareInput::SetEstimator(2), &truth);
    fw.handle(t(2100), &FirmwareInput::ExtPos(Vector3::zeros()), &truth);
    assert_eq!(fw.estimate(t(2150), &truth).pos_m, truth.pos_m);
}
