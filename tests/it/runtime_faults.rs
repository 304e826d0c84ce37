//! Failsafes of the live daemon's cores under simulated time (lock-step over emulated Crazyradio
//! 2.0 dongles with safelink Crazyflies and a synthetic mocap feed): link cut → landing within
//! 300 ms; Vicon stopped → hold, then land; dongle unplugged → the rest land; kill → every
//! Crazyflie hears an emergency stop within 20 ms, also with the control thread stuck; battery
//! low → land; preflight refusal lists every reason.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use crate::runtime_support::*;
use flockd::control::tick::UavStatus;
use flockd::mission::{MissionState, OperatorCommand};

#[test]
fn link_cut_at_20s_starts_landing_within_300ms() {
    let c = config(3, |_| 0);
    let mut rig = Rig::new(&c, 1, |_| 0);
    rig.fly_consensus();
    rig.run_to(at(20.0));
    assert_eq!(rig.ls.control.state(), MissionState::Consensus);
    rig.cfs[1].lock().unwrap().cf.silent = true;
    let cut = rig.now();
    let landing = rig
        .run_until(at(21.0), |r| r.ls.control.state() == MissionState::Landing)
        .expect("landing starts");
    let dt = landing - cut;
    println!(
        "link cut at {cut}, landing at {landing} (+{} ms)",
        dt.as_millis()
    );
    assert!(dt.as_millis() <= 300, "landing after {dt:?}");
    // The other two keep receiving setpoints while landing.
    let before: Vec<u64> = rig
        .cfs
        .iter()
        .map(|c| c.lock().unwrap().setpoints)
        .collect();
    rig.run_to(at(21.5));
    for i in [0, 2] {
        assert!(rig.cfs[i].lock().unwrap().setpoints > before[i] + 20);
    }
}

#[test]
fn r10_link_lost_action_uav_keeps_the_others_flying() {
    let mut c = config(3, |_| 0);
    c.failsafe.link_lost_action = flockd::config::LinkLostAction::Uav;
    let mut rig = Rig::new(&c, 1, |_| 0);
    rig.fly_consensus();
    rig.run_to(at(20.0));
    rig.cfs[1].lock().unwrap().cf.silent = true;
    let before: Vec<u64> = rig
        .cfs
        .iter()
        .map(|c| c.lock().unwrap().setpoints)
        .collect();
    let left = rig.run_until(at(21.0), |r| {
        r.ls.control.state() != MissionState::Consensus
    });
    assert_eq!(left, None, "the swarm stays in consensus");
    assert!(
        !rig.ls.radios[0].core().link(1).unwrap().link_ok,
        "cf2 is lost"
    );
    for i in [0, 2] {
        assert!(
            rig.cfs[i].lock().unwrap().setpoints > before[i] + 50,
            "cf{} keeps flying under control",
            i + 1
        );
    }
}

#[test]
fn vicon_stopped_holds_then_lands() {
    let c = config(3, |_| 0);
    let mut rig = Rig::new(&c, 1, |_| 0);
    rig.fly_consensus();
    rig.run_to(at(20.0));
    rig.mocap.running = false;
    let stop = rig.now();
    let hold = rig
        .run_until(at(21.0), |r| {
            r.ls.control.ground().tick_stage().len() == 3
                && r.ls
                    .control
                    .ground()
                    .last_inputs()
                    .mocap
                    .iter()
                    .all(|m| !m.valid)
        })
        .expect("poses go stale");
    assert_eq!(
        rig.ls.control.state(),
        MissionState::Consensus,
        "holds first"
    );
    let landing = rig
        .run_until(at(21.0), |r| r.ls.control.state() == MissionState::Landing)
        .expect("then lands");
    println!(
        "vicon stopped at {stop}: stale at +{} ms (hold), landing at +{} ms",
        (hold - stop).as_millis(),
        (landing - stop).as_millis()
    );
    assert!(landing > hold);
    let hold_ms = c.failsafe.mocap_stale_hold.as_millis();
    assert!((landing - stop).as_millis() <= hold_ms + 100);
    let _ = UavStatus::Holding;
}

#[test]
fn dongle_unplugged_loses_its_links_and_the_rest_land() {
    let c = config(3, |i| usize::from(i == 2));
    let mut rig = Rig::new(&c, 2, |i| usize::from(i == 2));
    rig.fly_consensus();
    rig.run_to(at(20.0));
    rig.ls.radios[1]
        .radio_mut()
        .backend_mut()
        .set_plugged(false);
    let t = rig.now();
    let landing = rig
        .run_until(at(21.0), |r| r.ls.control.state() == MissionState::Landing)
        .expect("landing starts");
    println!(
        "dongle 1 unplugged at {t}: landing at +{} ms",
        (landing - t).as_millis()
    );
    assert!((landing - t).as_millis() <= 300);
    assert!(!rig.ls.radios[1].dongle_ok());
    let before: Vec<u64> = rig
        .cfs
        .iter()
        .map(|c| c.lock().unwrap().setpoints)
        .collect();
    rig.run_to(at(21.5));
    for i in [0, 1] {
        assert!(
            rig.cfs[i].lock().unwrap().setpoints > before[i] + 20,
            "cf{} landed under control",
            i + 1
        );
    }
}

fn kill_reaches_everyone(stalled: bool) {
    let c = config(3, |_| 0);
    let mut rig = Rig::new(&c, 1, |_| 0);
    rig.fly_consensus();
    rig.run_to(at(20.0));
    rig.ls.life().set_control_stalled(stalled);
    let t = rig.now();
    rig.ls.operator().command(OperatorCommand::Kill);
    rig.run_to(at(20.1));
    for (i, cf) in rig.cfs.iter().enumerate() {
        let got = cf.lock().unwrap().estop_at.expect("e-stop heard");
        let dt = got - t;
        println!(
            "stalled={stalled}: cf{} heard the e-stop after {} us",
            i + 1,
            dt.as_micros()
        );
        assert!(dt.as_millis() < 20);
    }
    if !stalled {
        assert_eq!(rig.ls.control.state(), MissionState::Killed);
    }
}

#[test]
fn kill_reaches_every_crazyflie_within_20ms() {
    kill_reaches_everyone(false);
}

#[test]
fn kill_reaches_every_crazyflie_within_20ms_with_control_stuck() {
    kill_reaches_everyone(true);
}

#[test]
fn battery_low_lands() {
    let c = config(3, |_| 0);
    let mut rig = Rig::new(&c, 1, |_| 0);
    rig.fly_consensus();
    rig.run_to(at(20.0));
    // Telemetry log block: [block][ts 3 bytes][vbat f32][supervisor u16] on port 5 ch 2.
    let pkt = telemetry_packet(3.0, 0);
    rig.cfs[0]
        .lock()
        .unwrap()
        .cf
        .device_mut()
        .push_downlink(&pkt)
        .unwrap();
    let t = rig.now();
    let landing = rig
        .run_until(at(21.0), |r| r.ls.control.state() == MissionState::Landing)
        .expect("landing starts");
    println!(
        "battery 3.0 V reported at {t}: landing at +{} ms",
        (landing - t).as_millis()
    );
}

#[test]
fn preflight_refusal_lists_every_reason() {
    let c = config(3, |_| 0);
    let mut rig = Rig::new(&c, 1, |_| 0);
    rig.cfs[2].lock().unwrap().cf.silent = true;
    rig.mocap.running = false;
    rig.run_to(at(0.5));
    rig.ls.operator().command(OperatorCommand::TakeOff);
    rig.run_to(at(1.0));
    assert_eq!(rig.ls.control.state(), MissionState::Idle);
    let reasons = rig.ls.control.last_refusal().to_vec();
    println!("refused: {reasons:?}");
    assert!(reasons.iter().any(|r| r == "cf3: not connected"));
    assert!(reasons.iter().any(|r| r == "cf1: not seen by mocap"));
}

/// Three UAVs on one dongle, `mend` applied to their test Crazyflies, a take-off at 2 s: the rig
/// 0.5 s later, still idle, and the refusal's reasons.
fn refused_take_off(mend: impl FnOnce(&[Cf])) -> (Rig, Vec<String>) {
    let c = config(3, |_| 0);
    let mut rig = Rig::new(&c, 1, |_| 0);
    mend(&rig.cfs);
    rig.run_to(at(2.0));
    rig.ls.operator().command(OperatorCommand::TakeOff);
    rig.run_to(at(2.5));
    assert_eq!(rig.ls.control.state(), MissionState::Idle);
    let reasons = rig.ls.control.last_refusal().to_vec();
    println!("refused: {reasons:?}");
    (rig, reasons)
}

#[test]
fn r11_a_crazyflie_whose_protocol_version_is_unknown_is_refused_at_preflight() {
    let (rig, reasons) = refused_take_off(|cfs| cfs[1].lock().unwrap().answer_version = false);
    assert_eq!(
        reasons,
        ["cf2: CRTP protocol version unknown (no answer to the version request at connect)"]
    );
    assert_eq!(rig.ls.radios[0].core().link(0).unwrap().proto, Some(12));
}

#[test]
fn a_crazyflie_whose_telemetry_never_came_is_refused_at_preflight() {
    // Connected, tracked, its protocol version answered, but no battery or supervisor reading:
    // it could be flat or locked, so it does not take off (until 2026-12-24 it did).
    let (rig, reasons) = refused_take_off(|cfs| cfs[2].lock().unwrap().report_telemetry = false);
    assert_eq!(
        reasons,
        ["cf3: no battery reading yet (its telemetry log block has not reported)"]
    );
    // The other two did report.
    for k in 0..2 {
        assert_eq!(
            rig.ls.radios[0].core().link(k).unwrap().battery_v,
            Some(4.0)
        );
    }
}

/// `failsafe.loop_overrun_count` (10): the control thread stalls for `stall_ms` in consensus.
/// Returns the mission state 0.5 s after it resumes.
fn after_stall(stall_ms: u64) -> MissionState {
    let c = config(3, |_| 0);
    let mut rig = Rig::new(&c, 1, |_| 0);
    rig.fly_consensus();
    rig.run_to(at(20.0));
    rig.ls.life().set_control_stalled(true);
    rig.run_to(at(20.0) + flocktime::Duration::from_millis(stall_ms));
    rig.ls.life().set_control_stalled(false);
    rig.run_to(at(20.5) + flocktime::Duration::from_millis(stall_ms));
    rig.ls.control.state()
}

#[test]
fn r12_loop_overrun_lands_after_ten_missed_deadlines_in_a_row_not_fewer() {
    // 40 ms = 8 periods missed (then on time again): the rule is 10 in a row.
    let short = after_stall(40);
    // 60 ms = 12 periods: lands.
    let long = after_stall(60);
    println!("stall 40 ms -> {short:?}; stall 60 ms -> {long:?}");
    assert_eq!(short, MissionState::Consensus);
    assert_eq!(long, MissionState::Landing);
}

#[test]
fn r12_a_lost_link_is_a_failsafe_with_its_cause_uav_and_value_until_acknowledged() {
    use flockd_core::station::{Cause, Response};
    let c = config(3, |_| 0);
    let mut rig = Rig::new(&c, 1, |_| 0);
    rig.fly_consensus();
    rig.run_to(at(20.0));
    assert!(rig.ls.control.core().failsafes_active().is_empty());
    rig.cfs[2].lock().unwrap().cf.silent = true;
    rig.run_until(at(21.0), |r| r.ls.control.state() == MissionState::Landing)
        .expect("landing starts");
    let fs = rig.ls.control.core().failsafes_active().to_vec();
    let names = rig.ls.control.core().config().names.clone();
    for f in &fs {
        println!("{}", f.message(&names));
    }
    let f = fs
        .iter()
        .find(|f| f.cause == Cause::LinkFailing)
        .expect("a link_failing failsafe (the handover)");
    assert_eq!(f.uav, Some(2));
    assert_eq!(f.response, Response::LandsOnItsOwn);
    assert_eq!(f.others, Some(Response::SwarmLands));
    assert!(f.value >= 100.0, "no ack for {} ms", f.value);
    assert!(f
        .message(&names)
        .starts_with("link_failing cf3: link failing, no ack for "));

    // Kept until acknowledged; the link is declared lost later, while landing.
    rig.run_to(at(22.0));
    let fs = rig.ls.control.core().failsafes_active().to_vec();
    let lost = fs
        .iter()
        .find(|f| f.cause == Cause::LinkLost)
        .expect("then a link_lost failsafe");
    println!("{}", lost.message(&names));
    assert_eq!(lost.response, Response::AlreadyLanding);
    rig.ls.operator().command(OperatorCommand::Acknowledge);
    rig.run_to(at(22.1));
    assert!(rig.ls.control.core().failsafes_active().is_empty());
}

#[test]
fn r13_accepting_any_mocap_sender_is_warned_in_the_status_view() {
    let mut c = config(3, |_| 0);
    c.mocap.source = flockd::config::MocapSource::ViconUdp {
        bind: "127.0.0.1:0".parse().unwrap(),
        allowed_sender: None,
        allowed_port: None,
    };
    let mut rig = Rig::new(&c, 1, |_| 0);
    rig.run_to(at(0.5));
    let view = flockd::operator::view::render(
        &rig.ls.operator().status(),
        flockd::operator::view::LOG_WIDTH,
    );
    let w = view
        .iter()
        .find(|l| l.starts_with("WARNING mocap accepts datagrams from ANY sender"))
        .unwrap_or_else(|| panic!("{view:?}"));
    println!("{w}");
}

#[test]
fn r13_bit_identical_repeated_poses_are_not_a_fault() {
    let c = config(3, |_| 0);
    let mut rig = Rig::new(&c, 1, |_| 0);
    rig.mocap.dither = false;
    rig.run_to(at(1.0));
    let m = &rig.ls.control.ground().last_inputs().mocap;
    assert!(m.iter().all(|m| m.valid), "{m:?}");
    assert_eq!(rig.ls.control.ground().quality().stats().frozen, 0);
    // And it takes off on them.
    rig.fly_consensus();
}
