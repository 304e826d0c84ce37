//! Issue 12, "nothing flies by itself": the mission script starts at the operator's take-off
//! (`mission.start: operator`, the default), counts down to its scripted take-off, and is
//! cancelled by land / kill; `ScriptTrigger::WhenReady` (the simulator, `mission.start: auto`)
//! starts it when the swarm is up. Lock-step world, the daemon's own shells.

use flockd::config::Config;
use flockd::mission::{MissionState, OperatorCommand};
use flockd::runtime::DaemonOptions;
use flockd::sim::session::Session;
use flockd_core::pipeline::{ScriptStatus, ScriptTrigger};
use flocktime::{Duration, Instant};

/// lab.yaml's script shape: take-off 3 s after the start, consensus at 8 s.
fn config() -> Config {
    config_with_script("    - { at_s: 3, do: takeoff }\n    - { at_s: 8, do: consensus }\n")
}

/// Two UAVs on one dongle, with `script` (YAML list items) as the mission script.
fn config_with_script(script: &str) -> Config {
    let text = format!(
        "\
robots:
  cf1: {{ uri: radio://0/80/2M/E7E7E7E7E1, initial_position_m: [-0.5, 0.0, 0.0], offset_m: [-0.5, 0.0, 0.0] }}
  cf2: {{ uri: radio://0/80/2M/E7E7E7E7E2, initial_position_m: [0.5, 0.0, 0.0], offset_m: [0.5, 0.0, 0.0] }}
mocap: {{ kind: sim }}
radio:
  dongles: [{{ dongle: 0, kind: crazyradio2, inline_mode: true }}]
graph:
  adjacency: [[0, 1], [1, 0]]
  pinning: [1, 1]
  leader_m: [0, 0, 0.6]
mission:
  takeoff_duration_s: 2
  script:
{script}"
    );
    Config::from_yaml_str(&text, ".").unwrap()
}

fn session(trigger: ScriptTrigger) -> Session {
    session_of(&config(), trigger)
}

fn session_of(c: &Config, trigger: ScriptTrigger) -> Session {
    let opts = DaemonOptions {
        quality: Some(flockd::sim::run::quality_config(c)),
        script_trigger: trigger,
        ..DaemonOptions::default()
    };
    Session::new(c, 1, opts).unwrap()
}

fn at(s: &Session, dt_s: f64) -> Instant {
    s.now() + Duration::from_secs_f64(dt_s)
}

fn state(s: &Session) -> MissionState {
    s.daemon
        .as_ref()
        .map_or(MissionState::Idle, |d| d.control.state())
}

fn script(s: &Session) -> ScriptStatus {
    s.operator().unwrap().status().script
}

fn max_z(s: &Session) -> f64 {
    let mut t = Vec::new();
    s.world.truth_into(&mut t);
    t.iter().map(|p| p.z).fold(f64::MIN, f64::max)
}

#[test]
fn r12_nothing_leaves_the_ground_for_20_s_without_the_operator_then_take_off_counts_down_and_flies()
{
    let mut s = session(ScriptTrigger::OnTakeOff);
    let mut peak: f64 = 0.0;
    s.run_while_not(at(&s, 20.0), Duration::from_millis(10), |s| {
        peak = peak.max(max_z(s));
        state(s) != MissionState::Idle
    });
    println!(
        "20 s with every Crazyflie up and no operator action: state {:?}, highest z {peak:.3} m, view: {}",
        state(&s),
        script(&s)
    );
    assert_eq!(state(&s), MissionState::Idle);
    assert!(peak < 0.02, "nothing left the ground: {peak}");
    assert_eq!(script(&s), ScriptStatus::WaitingForTakeOff);

    s.operator().unwrap().command(OperatorCommand::TakeOff);
    let t_cmd = s.now();
    s.run_until(at(&s, 1.0));
    let ScriptStatus::Countdown { takeoff_in_s } = script(&s) else {
        panic!("counting down: {:?}", script(&s));
    };
    println!(
        "1 s after `takeoff`: {} (state {:?})",
        script(&s),
        state(&s)
    );
    assert!((1.5..=2.1).contains(&takeoff_in_s), "{takeoff_in_s}");
    assert_eq!(state(&s), MissionState::Idle, "still on the ground");
    let up = s.run_while_not(at(&s, 6.0), Duration::from_millis(5), |s| {
        state(s) == MissionState::TakingOff
    });
    let t_up = up.map(|t| t.saturating_duration_since(t_cmd).as_secs_f64());
    println!("take-off began {t_up:?} s after the command");
    assert!(t_up.is_some_and(|t| (2.9..=3.2).contains(&t)), "{t_up:?}");
    s.run_until(at(&s, 4.0));
    println!(
        "then: state {:?}, z {:.2} m, {}",
        state(&s),
        max_z(&s),
        script(&s)
    );
    assert!(max_z(&s) > 0.45);
}

#[test]
fn r12_land_during_the_countdown_cancels_the_scripted_take_off() {
    let mut s = session(ScriptTrigger::OnTakeOff);
    s.run_until(at(&s, 3.0));
    s.operator().unwrap().command(OperatorCommand::TakeOff);
    s.run_until(at(&s, 1.0));
    assert!(matches!(script(&s), ScriptStatus::Countdown { .. }));
    s.operator().unwrap().command(OperatorCommand::Land);
    let mut peak: f64 = 0.0;
    s.run_while_not(at(&s, 10.0), Duration::from_millis(10), |s| {
        peak = peak.max(max_z(s));
        state(s) != MissionState::Idle
    });
    println!(
        "land at countdown: {}, state {:?}, highest z {peak:.3} m",
        script(&s),
        state(&s)
    );
    assert_eq!(script(&s), ScriptStatus::Cancelled);
    assert_eq!(state(&s), MissionState::Idle);
    assert!(peak < 0.02);
}

#[test]
fn r12_the_simulator_trigger_starts_the_script_when_the_swarm_is_up() {
    let mut s = session(ScriptTrigger::WhenReady);
    let up = s.run_while_not(at(&s, 10.0), Duration::from_millis(5), |s| {
        state(s) == MissionState::TakingOff
    });
    println!("WhenReady: take-off at {up:?}");
    assert!(up.is_some());
}

#[test]
fn the_simulator_trigger_waits_for_telemetry_and_a_supervisor_past_its_checks() {
    // A script that takes off at 0 s: the trigger is all that stands between the take-off and a
    // swarm whose telemetry is not in yet, or whose supervisors have not passed their pre-flight
    // checks (2026-12-24: `flockd sim --realtime`'s take-off at 0 s was refused, "cannot fly yet",
    // once preflight stopped passing an unknown battery).
    let c = config_with_script("    - { at_s: 0, do: takeoff }\n");
    let mut s = session_of(&c, ScriptTrigger::WhenReady);
    let up = s.run_while_not(at(&s, 10.0), Duration::from_millis(5), |s| {
        state(s) == MissionState::TakingOff
    });
    let v = s.operator().unwrap().status();
    println!("take-off at {up:?}; refused: {:?}", v.last_refusal);
    assert!(up.is_some(), "refused: {:?}", v.last_refusal);
    assert!(v.last_refusal.is_empty(), "{:?}", v.last_refusal);
}
