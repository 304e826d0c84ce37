//! Issue 12 in the lock-step world (the daemon's thread cores over emulated dongles and the
//! emulated Crazyflie firmware): a daemon stopped for 2.5 s (as by SIGSTOP) and resumed records
//! the Crazyflies that locked meanwhile and leaves consensus; every failsafe carries its cause.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flockd::config::Config;
use flockd::mission::MissionState;
use flockd::runtime::DaemonOptions;
use flockd::sim::session::Session;
use flockd_core::station::Cause;
use flocktime::{Duration, Instant};

fn config() -> Config {
    let text = "\
robots:
  cf1: { uri: radio://0/80/2M/E7E7E7E7E1, initial_position_m: [-0.5, 0.0, 0.0], offset_m: [-0.5, 0.0, 0.0] }
  cf2: { uri: radio://0/80/2M/E7E7E7E7E2, initial_position_m: [0.5, 0.0, 0.0], offset_m: [0.5, 0.0, 0.0] }
  cf3: { uri: radio://0/80/2M/E7E7E7E7E3, initial_position_m: [0.0, 0.7, 0.0], offset_m: [0.0, 0.7, 0.0] }
radio:
  dongles:
    - { dongle: 0, kind: crazyradio2, inline_mode: true }
mocap: { kind: sim }
graph:
  adjacency: [[0, 1, 1], [1, 0, 1], [1, 1, 0]]
  pinning: [1, 1, 1]
  leader_m: [0, 0, 0.6]
mission:
  takeoff_duration_s: 2
  land_duration_s: 2
  script:
    - { at_s: 0, do: takeoff }
    - { at_s: 3, do: consensus }
scenario:
  noise: { sigma_pos_m: 0.002 }
";
    Config::from_yaml_str(text, ".").unwrap()
}

fn session(c: &Config) -> Session {
    let opts = DaemonOptions {
        quality: Some(flockd::sim::run::quality_config(c)),
        script_start: Some(Instant::from_secs_f64(1.0)),
        script_trigger: flockd_core::pipeline::ScriptTrigger::WhenReady,
        ..DaemonOptions::default()
    };
    Session::new(c, 1, opts).unwrap()
}

fn state(s: &Session) -> MissionState {
    s.daemon.as_ref().unwrap().control.state()
}

#[test]
fn r12_a_daemon_stalled_2_5_s_records_the_locked_crazyflies_and_leaves_consensus_within_0_5_s() {
    let c = config();
    let mut s = session(&c);
    s.run_until(Instant::from_secs_f64(8.0));
    assert_eq!(state(&s), MissionState::Consensus);
    let stopped = s.now();
    s.freeze_daemon_until(stopped + Duration::from_millis(2500));
    let resumed = s.now();
    let locked_in_world: Vec<String> = s
        .world
        .crazyflies()
        .iter()
        .map(|cf| {
            format!(
                "{:?}",
                cf.lock().unwrap().device().firmware().supervisor_state()
            )
        })
        .collect();
    println!("after 2.5 s without the daemon, the Crazyflies are {locked_in_world:?}");
    let left = s
        .run_while_not(
            resumed + Duration::from_millis(500),
            Duration::from_millis(5),
            |s| state(s) != MissionState::Consensus,
        )
        .expect("leaves consensus");
    s.run_until(resumed + Duration::from_millis(500));
    let core = s.daemon.as_ref().unwrap().control.core();
    let names = core.config().names.clone();
    let fs = core.failsafes_active().to_vec();
    for f in &fs {
        println!("+{} ms {}", (f.at - resumed).as_millis(), f.message(&names));
    }
    println!(
        "left consensus +{} ms, state 0.5 s after resuming: {:?}",
        (left - resumed).as_millis(),
        state(&s)
    );
    for (i, name) in names.iter().enumerate() {
        let f = fs
            .iter()
            .find(|f| f.uav == Some(i) && matches!(f.cause, Cause::Locked | Cause::Crashed))
            .unwrap_or_else(|| panic!("{name} recorded locked"));
        assert!(f.at - resumed <= Duration::from_millis(500));
    }
    assert!(fs.iter().any(|f| f.cause == Cause::LoopOverrun));
}
