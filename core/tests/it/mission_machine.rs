//! Table tests of the mission state machine: every (state, event) pair, kill reachability,
//! the preflight gate, and that Landing always ends in Idle.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flockd_core::mission::{
    Action, Event, Mission, MissionParams, MissionState as S, OperatorCommand as Op,
    PreflightFailure, Task,
};
use flocktime::{Duration, Instant};
use proptest::prelude::*;

const T0: Instant = Instant::from_millis(1000);

/// A machine driven into `target` through legitimate events, and the time it got there.
fn machine_in(target: S) -> (Mission, Instant) {
    let mut m = Mission::new(MissionParams::default(), Instant::ZERO);
    let t = T0;
    let path: &[Event] = match target {
        S::Idle => &[],
        S::Preflight => &[Event::Operator(Op::TakeOff)],
        S::TakingOff => &[Event::Operator(Op::TakeOff), Event::PreflightPassed],
        S::Hover | S::WaypointTracking | S::Consensus | S::Landing | S::EmergencyLand => {
            &[Event::Operator(Op::TakeOff), Event::PreflightPassed]
        }
        S::Killed => &[Event::Operator(Op::Kill)],
    };
    for &e in path {
        m.step(t, e);
    }
    let mut t = t;
    if matches!(
        target,
        S::Hover | S::WaypointTracking | S::Consensus | S::Landing | S::EmergencyLand
    ) {
        t = t + Duration::from_millis(3500);
        m.step(t, Event::Tick);
        assert_eq!(m.state(), S::Hover);
        match target {
            S::WaypointTracking => {
                m.step(t, Event::Operator(Op::SwitchTask(Task::Waypoint)));
            }
            S::Consensus => {
                m.step(t, Event::Operator(Op::SwitchTask(Task::Consensus)));
            }
            S::Landing => {
                m.step(t, Event::Operator(Op::Land));
            }
            S::EmergencyLand => {
                m.step(t, Event::Operator(Op::EmergencyLand));
            }
            _ => {}
        }
    }
    assert_eq!(m.state(), target, "setup failed");
    (m, t)
}

fn all_events() -> Vec<Event> {
    vec![
        Event::Tick,
        Event::Operator(Op::TakeOff),
        Event::Operator(Op::Land),
        Event::Operator(Op::EmergencyLand),
        Event::Operator(Op::Kill),
        Event::Operator(Op::SwitchTask(Task::Waypoint)),
        Event::Operator(Op::SwitchTask(Task::Consensus)),
        Event::Operator(Op::Quit),
        Event::Operator(Op::Reset),
        Event::LinkLost,
        Event::LinkRestored,
        Event::MocapStale,
        Event::MocapFresh,
        Event::BatteryLow,
        Event::LoopOverrun,
        Event::PreflightPassed,
        Event::PreflightFailed(PreflightFailure::NotConnected(1)),
    ]
}

/// The expected next state for (state, event), applied immediately (no timeout elapsed).
fn expected(from: S, ev: Event) -> S {
    let airborne = matches!(
        from,
        S::TakingOff | S::Hover | S::WaypointTracking | S::Consensus
    );
    match (from, ev) {
        (S::Killed, Event::Operator(Op::Reset)) => S::Idle,
        (_, Event::Operator(Op::Kill)) => S::Killed,
        (S::Killed, _) => S::Killed,
        (S::Idle, Event::Operator(Op::TakeOff)) => S::Preflight,
        (S::Preflight, Event::PreflightPassed) => S::TakingOff,
        (S::Preflight, Event::PreflightFailed(_)) => S::Idle,
        (S::Preflight, Event::Operator(Op::Land | Op::Quit)) => S::Idle,
        (S::Preflight, Event::LinkLost | Event::MocapStale | Event::BatteryLow) => S::Idle,
        (S::Hover | S::Consensus, Event::Operator(Op::SwitchTask(Task::Waypoint))) => {
            S::WaypointTracking
        }
        (S::Hover | S::WaypointTracking, Event::Operator(Op::SwitchTask(Task::Consensus))) => {
            S::Consensus
        }
        (_, Event::Operator(Op::Land | Op::Quit)) if airborne => S::Landing,
        (_, Event::Operator(Op::EmergencyLand)) if airborne || from == S::Landing => {
            S::EmergencyLand
        }
        (_, Event::LinkLost | Event::MocapStale | Event::BatteryLow) if airborne => S::Landing,
        (s, _) => s,
    }
}

#[test]
fn table_of_every_transition() {
    let mut n = 0;
    for &from in &S::ALL {
        for ev in all_events() {
            let (mut m, t) = machine_in(from);
            let (to, acts) = m.step(t, ev);
            assert_eq!(to, expected(from, ev), "{from:?} --{ev:?}-->");
            assert!(!acts.overflowed());
            // Entry actions.
            if to != from {
                let entry = match to {
                    S::Preflight => Some(Action::RunPreflight),
                    S::TakingOff => Some(Action::StartTakeoff),
                    S::Hover => Some(Action::HoldPosition),
                    S::Consensus => Some(Action::ResetTrust),
                    S::Landing => Some(Action::StartLanding),
                    S::EmergencyLand => Some(Action::StartEmergencyLand),
                    S::Killed => Some(Action::EmergencyStop),
                    S::Idle | S::WaypointTracking => None,
                };
                if let Some(a) = entry {
                    assert!(acts.contains(a), "{from:?} --{ev:?}--> {to:?}: {acts:?}");
                }
            }
            n += 1;
        }
    }
    assert_eq!(n, 9 * 17);
}

#[test]
fn timeouts() {
    // (state, time in state, expected state, action)
    let p = MissionParams::default();
    let rows = [
        (
            S::Preflight,
            p.preflight_timeout,
            S::Idle,
            Action::PreflightFailed(PreflightFailure::Timeout),
        ),
        (
            S::TakingOff,
            p.takeoff_duration,
            S::Hover,
            Action::HoldPosition,
        ),
        (S::Landing, p.landing_duration, S::Idle, Action::MotorsOff),
        (
            S::EmergencyLand,
            p.emergency_land_duration,
            S::Idle,
            Action::MotorsOff,
        ),
    ];
    for (from, d, to, act) in rows {
        let (mut m, t) = machine_in(from);
        let (s, _) = m.step(
            (t + d).saturating_sub(Duration::from_millis(1)),
            Event::Tick,
        );
        assert_eq!(s, from, "{from:?} left early");
        let (s, acts) = m.step(t + d, Event::Tick);
        assert_eq!(s, to, "{from:?} timeout");
        assert!(acts.contains(act), "{acts:?}");
    }
    // No timeouts in the other states.
    for from in [
        S::Idle,
        S::Hover,
        S::WaypointTracking,
        S::Consensus,
        S::Killed,
    ] {
        let (mut m, t) = machine_in(from);
        let (s, _) = m.step(t + Duration::from_secs(3600), Event::Tick);
        assert_eq!(s, from);
    }
}

#[test]
fn kill_reachable_from_every_state_and_terminal() {
    for &from in &S::ALL {
        let (mut m, t) = machine_in(from);
        let (s, acts) = m.step(t, Event::Operator(Op::Kill));
        assert_eq!(s, S::Killed);
        assert!(acts.contains(Action::EmergencyStop));
        // Nothing but Reset leaves Killed, not even after an hour.
        for ev in all_events() {
            if ev == Event::Operator(Op::Reset) {
                continue;
            }
            let (s, _) = m.step(t + Duration::from_secs(3600), ev);
            assert_eq!(s, S::Killed, "{ev:?} left Killed");
        }
        let (s, _) = m.step(t + Duration::from_secs(3601), Event::Operator(Op::Reset));
        assert_eq!(s, S::Idle);
    }
}

#[test]
fn preflight_gate_and_faults() {
    // PreflightPassed while a fault is known → Idle with a reason.
    let (mut m, t) = machine_in(S::Preflight);
    m.step(t, Event::LinkLost); // → Idle (fault during preflight)
    assert_eq!(m.state(), S::Idle);
    m.step(t, Event::Operator(Op::TakeOff));
    let (s, acts) = m.step(t, Event::PreflightPassed);
    assert_eq!(s, S::Idle);
    assert!(acts.contains(Action::PreflightFailed(
        PreflightFailure::FaultDuringPreflight
    )));
    m.step(t, Event::LinkRestored);
    m.step(t, Event::Operator(Op::TakeOff));
    assert_eq!(m.step(t, Event::PreflightPassed).0, S::TakingOff);
    // Repeated overruns: 2 within the window are tolerated, the 3rd lands.
    let (mut m, t) = machine_in(S::Consensus);
    assert_eq!(m.step(t, Event::LoopOverrun).0, S::Consensus);
    assert_eq!(
        m.step(t + Duration::from_millis(2000), Event::LoopOverrun)
            .0,
        S::Consensus
    );
    assert_eq!(
        m.step(t + Duration::from_millis(2100), Event::LoopOverrun)
            .0,
        S::Consensus
    );
    assert_eq!(
        m.step(t + Duration::from_millis(2200), Event::LoopOverrun)
            .0,
        S::Landing
    );
}

#[test]
fn quit_lands_first_then_exits() {
    let (mut m, t) = machine_in(S::Consensus);
    let (s, acts) = m.step(t, Event::Operator(Op::Quit));
    assert_eq!(s, S::Landing);
    assert!(!acts.contains(Action::Exit));
    assert!(m.quit_pending());
    let (s, acts) = m.step(t + MissionParams::default().landing_duration, Event::Tick);
    assert_eq!(s, S::Idle);
    assert!(acts.contains(Action::MotorsOff) && acts.contains(Action::Exit));
    let (mut m, t) = machine_in(S::Idle);
    assert!(m
        .step(t, Event::Operator(Op::Quit))
        .1
        .contains(Action::Exit));
}

fn event_strategy() -> impl Strategy<Value = Event> {
    let evs = all_events();
    (0..evs.len()).prop_map(move |i| evs[i])
}

proptest! {
    /// Nothing flies unless the last transition into TakingOff came from Preflight via
    /// PreflightPassed, for any event sequence with any time steps.
    #[test]
    fn nothing_flies_without_preflight(seq in prop::collection::vec((event_strategy(), 0u64..3000), 1..60)) {
        let mut m = Mission::new(MissionParams::default(), Instant::ZERO);
        let mut t = T0;
        for (ev, dt_ms) in seq {
            t = t + Duration::from_millis(dt_ms);
            let before = m.state();
            let (after, _) = m.step(t, ev);
            if after.is_flying() && !before.is_flying() {
                prop_assert_eq!(before, S::Preflight);
                prop_assert_eq!(after, S::TakingOff);
                prop_assert_eq!(ev, Event::PreflightPassed);
            }
        }
    }

    /// From Landing, any events except Kill and EmergencyLand keep Landing until the landing
    /// timeout, which then ends in Idle; EmergencyLand also ends in Idle.
    #[test]
    fn landing_always_ends_in_idle(seq in prop::collection::vec(event_strategy(), 0..30)) {
        let (mut m, t) = machine_in(S::Landing);
        for ev in seq {
            if ev == Event::Operator(Op::Kill) {
                continue;
            }
            let s = m.step(t, ev).0;
            prop_assert!(s == S::Landing || s == S::EmergencyLand, "{:?}", s);
        }
        let s = m.step(t + Duration::from_secs(10), Event::Tick).0;
        prop_assert_eq!(s, S::Idle);
    }
}
