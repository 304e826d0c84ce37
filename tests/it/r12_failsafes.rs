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
    config_with("")
}

/// The 3-UAV config with `extra` appended (after the script entries).
fn config_with(extra: &str) -> Config {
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
"
    .to_owned()
        + extra
        + "\
scenario:
  noise: { sigma_pos_m: 0.002 }
";
    Config::from_yaml_str(&text, ".").unwrap()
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
    // Nothing is commanded to a Crazyflie before its state has been read again.
    let base: Vec<u32> = s
        .daemon
        .as_ref()
        .unwrap()
        .control
        .core()
        .links()
        .iter()
        .map(|l| l.telemetry)
        .collect();
    let mut fresh_at = [None; 3];
    let mut first_setpoint = [None; 3];
    while s.now() < resumed + Duration::from_millis(400) {
        let next = s.now() + Duration::from_millis(1);
        s.run_until(next);
        let core = s.daemon.as_ref().unwrap().control.core();
        for k in 0..3 {
            if fresh_at[k].is_none() && core.links()[k].telemetry != base[k] {
                fresh_at[k] = Some(s.now());
            }
            if first_setpoint[k].is_none() && core.uplink().batches()[0].setpoints[k].is_some() {
                first_setpoint[k] = Some(s.now());
            }
        }
    }
    for k in 0..3 {
        let (f, sp) = (
            fresh_at[k].expect("telemetry"),
            first_setpoint[k].expect("setpoint"),
        );
        println!(
            "cf{}: state read again +{} ms, first setpoint +{} ms",
            k + 1,
            (f - resumed).as_millis(),
            (sp - resumed).as_millis()
        );
        assert!(
            sp >= f,
            "cf{} commanded before its state was read again",
            k + 1
        );
    }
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
        // Its first setpoint after the stall came only once its (locked) state was known:
        // telemetry it queued during the stall does not count.
        assert!(
            first_setpoint[i].unwrap() >= f.at,
            "{name} commanded before its lock was read"
        );
    }
    assert!(fs.iter().any(|f| f.cause == Cause::LoopOverrun));
}

/// A run folder whose `ticks.csv` is `/dev/full`: every write past the first buffer fails with
/// ENOSPC, as a full disk does, while the daemon's real threads fly on the wall clock.
#[test]
fn r12_disk_full_in_flight_keeps_flying_and_counts_what_was_not_written() {
    use flockd::mission::OperatorCommand;
    use flockd::runtime::emulated::{emulated_dongles, StandingMocap};
    use flockd::runtime::Daemon;
    use std::sync::atomic::Ordering;
    use std::sync::Arc;

    if !std::path::Path::new("/dev/full").exists() {
        println!("no /dev/full here: skipped");
        return;
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut c = Config::load(root.join("config/lab.yaml")).unwrap();
    c.mission.script.clear();
    let dir = std::env::temp_dir().join(format!("flockd-r12-full-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::os::unix::fs::symlink("/dev/full", dir.join("ticks.csv")).unwrap();
    let clock = flocktime::SystemClock::new();
    let opts = DaemonOptions {
        record_dir: Some(dir.clone()),
        config_text: Some("# test\n".to_owned()),
        ..DaemonOptions::default()
    };
    let dongles = emulated_dongles(&c, 1).unwrap();
    let mocap = Box::new(StandingMocap::new(&c, clock.clone(), 200));
    let handle = Daemon::build(&c, Arc::new(clock), dongles, Some(mocap), &opts)
        .unwrap()
        .spawn()
        .unwrap();
    let op = handle.operator().clone();
    std::thread::sleep(std::time::Duration::from_millis(400));
    op.command(OperatorCommand::TakeOff);
    // Wait (bounded) until the recorder has failed, then a little more.
    let t = std::time::Instant::now();
    while handle.counters().records_unwritten.load(Ordering::Relaxed) == 0
        && t.elapsed() < std::time::Duration::from_secs(20)
    {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    let status = op.status();
    let unwritten = handle.counters().records_unwritten.load(Ordering::Relaxed);
    println!(
        "state {} with {unwritten} ticks unwritten; view: {:?}",
        status.state,
        flockd::operator::view::render(&status, flockd::operator::view::LOG_WIDTH)
            .iter()
            .find(|l| l.starts_with("RECORDING FAILED"))
    );
    assert!(unwritten > 0, "the recorder failed");
    assert!(
        matches!(status.state, "taking_off" | "hover"),
        "still flying: {}",
        status.state
    );
    assert!(status
        .recording_error
        .as_deref()
        .is_some_and(|e| e.contains("No space left on device")));
    op.command(OperatorCommand::Quit);
    let t = std::time::Instant::now();
    while !op.exit_requested() && t.elapsed() < std::time::Duration::from_secs(15) {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let report = handle.shutdown();
    println!("{report:?}");
    assert!(op.exit_requested(), "landed and exited");
    let events = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    let failed = events
        .lines()
        .find(|l| l.contains("recording_failed"))
        .expect("a recording_failed event");
    println!("{failed}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn r12_a_run_folder_that_cannot_be_written_stops_the_start_with_a_clear_error() {
    use flockd::runtime::emulated::{emulated_dongles, StandingMocap};
    use flockd::runtime::Daemon;
    use std::sync::Arc;

    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let c = Config::load(root.join("config/lab.yaml")).unwrap();
    let clock = flocktime::SystemClock::new();
    let opts = DaemonOptions {
        // A path below a file: no user, root included, can create it.
        record_dir: Some("/dev/null/run".into()),
        ..DaemonOptions::default()
    };
    let dongles = emulated_dongles(&c, 1).unwrap();
    let mocap = Box::new(StandingMocap::new(&c, clock.clone(), 200));
    let Err(e) = Daemon::build(&c, Arc::new(clock), dongles, Some(mocap), &opts) else {
        panic!("refused");
    };
    let chain = format!("{}: {}", e, std::error::Error::source(&e).unwrap());
    println!("{chain}");
    assert_eq!(
        chain,
        "cannot record the flight (fix the folder, recording.out_dir or --record-dir, or pass \
         --no-record to fly unrecorded): /dev/null/run: Not a directory (os error 20)"
    );
}

/// Per Crazyflie: its true vertical speed when it first touched the floor, and its true height
/// when its motors stopped, sampled every 1 ms until `until`.
fn touchdowns(s: &mut Session, until: Instant) -> Vec<(Option<f64>, Option<f64>)> {
    touchdowns_and_descent(s, until)
        .into_iter()
        .map(|t| (t.0, t.1))
        .collect()
}

/// [`touchdowns`] plus the fastest true descent (m/s, positive down) while airborne.
fn touchdowns_and_descent(s: &mut Session, until: Instant) -> Vec<(Option<f64>, Option<f64>, f64)> {
    let n = s.world.crazyflies().len();
    let mut out = vec![(None, None, 0.0_f64); n];
    let mut prev: Vec<(bool, f64, f64)> = vec![(true, 0.0, 0.0); n];
    let mut first = true;
    while s.now() < until {
        let next = s.now() + Duration::from_millis(1);
        s.run_until(next);
        for (i, cf) in s.world.crazyflies().iter().enumerate() {
            let g = cf.lock().unwrap();
            let t = g.device().truth();
            let (was_ground, vz_before, thrust_before) = prev[i];
            if !first && t.on_ground && !was_ground && out[i].0.is_none() {
                out[i].0 = Some(vz_before);
            }
            if !t.on_ground && t.pos_m.z > 0.02 {
                out[i].2 = out[i].2.max(-t.vel_mps.z);
            }
            // The motors spin down with their time constant: "stopped" = below 0.02 N.
            if !first && thrust_before >= 0.02 && t.thrust_n < 0.02 && out[i].1.is_none() {
                out[i].1 = Some(t.pos_m.z);
            }
            prev[i] = (t.on_ground, t.vel_mps.z, t.thrust_n);
        }
        first = false;
    }
    out
}

#[test]
fn r12_a_normal_landing_touches_down_at_walking_pace_and_stops_the_motors_on_the_floor() {
    let c = config_with("    - { at_s: 6, do: land }\n");
    let mut s = session(&c);
    // The script starts at 1 s: land at 7 s; the 2 s ramp, then settling.
    s.run_until(Instant::from_secs_f64(6.9));
    let td = touchdowns(&mut s, Instant::from_secs_f64(12.0));
    println!("(touchdown vz m/s, z at motors off m) per Crazyflie: {td:?}");
    println!("state {:?}", state(&s));
    for (i, (vz, z_off)) in td.iter().enumerate() {
        let vz = vz.unwrap_or_else(|| panic!("cf{} touched down", i + 1));
        assert!(vz.abs() <= 0.5, "cf{} touched down at {vz:.2} m/s", i + 1);
        let z = z_off.unwrap_or_else(|| panic!("cf{} motors stopped", i + 1));
        assert!(z <= 0.005, "cf{} motors stopped at {z:.3} m", i + 1);
    }
    assert_eq!(state(&s), MissionState::Idle);
}

fn exp3_session(faults: &str) -> Session {
    exp3_session_with(|t| t, faults)
}

/// Experiment 3, its text changed by `edit`, with `faults` appended to its scenario.
fn exp3_session_with(edit: impl FnOnce(String) -> String, faults: &str) -> Session {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = edit(std::fs::read_to_string(root.join("config/experiment-3.yaml")).unwrap())
        + &format!("  faults:\n{faults}");
    let c = Config::from_yaml_str(&text, root.join("config")).unwrap();
    session(&c)
}

/// Experiment 3's text with a second dongle entry `entry` after dongle 0's.
fn with_second_dongle(text: String, entry: &str) -> String {
    assert!(
        text.contains("      inline_mode: true\n"),
        "experiment-3.yaml changed"
    );
    text.replace(
        "      inline_mode: true\n",
        &format!("      inline_mode: true\n    - {entry}\n"),
    )
}

fn failsafe_lines(s: &Session) -> Vec<String> {
    let core = s.daemon.as_ref().unwrap().control.core();
    let names = core.config().names.clone();
    core.failsafes_active()
        .iter()
        .map(|f| format!("t={:.3}s {}", f.at.as_secs_f64(), f.message(&names)))
        .collect()
}

/// Experiment 3 with UAV 3's link degrading as a drone leaving range does: 50 %, 80 %, 95 %
/// lost, then nothing gets through. UAV 3 is handed to its onboard commander while packets
/// still get through and lands on its own; it never falls (no contact above 0.5 m/s, no motor
/// stop above the floor).
#[test]
fn r12_a_link_degrading_like_a_drone_leaving_range_lands_it_softly_on_its_own() {
    let mut s = exp3_session(
        "    - { at_s: 10, uav: cf3, kind: link-loss, loss: 0.5 }\n\
         \x20   - { at_s: 12, uav: cf3, kind: link-loss, loss: 0.8 }\n\
         \x20   - { at_s: 14, uav: cf3, kind: link-loss, loss: 0.95 }\n\
         \x20   - { at_s: 16, uav: cf3, kind: link-outage }\n",
    );
    s.run_until(Instant::from_secs_f64(9.0));
    assert_eq!(state(&s), MissionState::Consensus);
    let td = touchdowns_and_descent(&mut s, Instant::from_secs_f64(30.0));
    for l in failsafe_lines(&s) {
        println!("{l}");
    }
    println!("(touchdown vz m/s, z at motors off m, fastest descent m/s) per UAV: {td:?}");
    let (vz, z_off, descent) = td[2];
    let vz = vz.expect("cf3 touched down");
    assert!(vz.abs() <= 0.5, "cf3 touchdown {vz:.2} m/s");
    assert!(descent <= 0.5, "cf3 descended at {descent:.2} m/s");
    let z_off = z_off.expect("cf3's motors stopped");
    assert!(z_off <= 0.02, "cf3's motors stopped at {z_off:.3} m");
    let core = s.daemon.as_ref().unwrap().control.core();
    assert!(core
        .failsafes_active()
        .iter()
        .any(|f| f.uav == Some(2) && f.cause == Cause::LinkFailing));
}

/// Vicon stops in flight: every UAV is handed to its onboard commander and lands on its own
/// drifting estimate, descending at most 0.5 m/s and touching down at most 0.6 m/s.
#[test]
fn r12_mocap_stopped_in_flight_every_uav_lands_softly_on_its_own() {
    let mut s = exp3_session("    - { at_s: 12, kind: mocap-stop }\n");
    s.run_until(Instant::from_secs_f64(11.0));
    assert_eq!(state(&s), MissionState::Consensus);
    let td = touchdowns_and_descent(&mut s, Instant::from_secs_f64(24.0));
    for l in failsafe_lines(&s) {
        println!("{l}");
    }
    println!("(touchdown vz m/s, z at motors off m, fastest descent m/s) per UAV: {td:?}");
    for (i, (vz, z_off, descent)) in td.iter().enumerate() {
        let vz = vz.unwrap_or_else(|| panic!("cf{} touched down", i + 1));
        assert!(vz.abs() <= 0.6, "cf{} touchdown {vz:.2} m/s", i + 1);
        assert!(*descent <= 0.5, "cf{} descended at {descent:.2} m/s", i + 1);
        let z = z_off.unwrap_or_else(|| panic!("cf{} motors stopped", i + 1));
        assert!(z <= 0.02, "cf{} motors stopped at {z:.3} m", i + 1);
    }
}

/// Experiment 3 with cf3 on a second dongle that is unplugged in flight, no spare: nothing can
/// reach cf3, so it falls; the record says so and why; cf1 and cf2 land softly.
#[test]
fn r12_a_dongle_unplugged_without_a_spare_records_who_fell_and_why_and_the_others_land_softly() {
    let mut s = exp3_session_with(
        |t| {
            with_second_dongle(
                t.replace("radio://0/80/2M/E7E7E7E7E3", "radio://1/80/2M/E7E7E7E7E3"),
                "{ dongle: 1, kind: crazyradio2, inline_mode: true }",
            )
        },
        "    - { at_s: 12, uav: cf3, kind: dongle-unplug }\n",
    );
    s.run_until(Instant::from_secs_f64(11.0));
    assert_eq!(state(&s), MissionState::Consensus);
    let td = touchdowns_and_descent(&mut s, Instant::from_secs_f64(24.0));
    for l in failsafe_lines(&s) {
        println!("{l}");
    }
    println!("(touchdown vz m/s, z at motors off m, fastest descent m/s) per UAV: {td:?}");
    for (i, (vz, _, descent)) in td.iter().take(2).enumerate() {
        let vz = vz.unwrap_or_else(|| panic!("cf{} touched down", i + 1));
        assert!(vz.abs() <= 0.5, "cf{} touchdown {vz:.2} m/s", i + 1);
        assert!(*descent <= 0.5, "cf{} descended at {descent:.2} m/s", i + 1);
    }
    let core = s.daemon.as_ref().unwrap().control.core();
    let names = core.config().names.clone();
    let f = core
        .failsafes_active()
        .iter()
        .find(|f| f.cause == Cause::Unreachable)
        .expect("an unreachable failsafe");
    assert_eq!(f.uav, Some(2));
    assert!(f.message(&names).contains("nothing can reach it"));
}

/// Experiment 3 with a spare dongle for dongle 0; dongle 0 is unplugged at 12 s. The lane moves
/// its links to the spare at once: no UAV lands or falls, and every link answers again within
/// 50 ms.
#[test]
fn r12_a_dongle_unplugged_with_a_spare_moves_its_links_there_within_50_ms_and_nobody_lands() {
    let mut s = exp3_session_with(
        |t| {
            with_second_dongle(
                t,
                "{ dongle: 1, kind: crazyradio2, inline_mode: true, spare_for: 0 }",
            )
        },
        "    - { at_s: 12, uav: cf1, kind: dongle-unplug }\n",
    );
    s.run_until(Instant::from_secs_f64(11.9));
    assert_eq!(state(&s), MissionState::Consensus);
    let mut worst_silence_ms = 0;
    let mut lowest_z = f64::MAX;
    while s.now() < Instant::from_secs_f64(16.0) {
        let next = s.now() + Duration::from_millis(1);
        s.run_until(next);
        let core = s.daemon.as_ref().unwrap().control.core();
        for l in core.links() {
            worst_silence_ms = worst_silence_ms.max(l.silent_ms);
        }
        for cf in s.world.crazyflies() {
            lowest_z = lowest_z.min(cf.lock().unwrap().device().truth().pos_m.z);
        }
        assert_eq!(
            state(&s),
            MissionState::Consensus,
            "at {}: {:?}",
            s.now(),
            failsafe_lines(&s)
        );
    }
    let lane = &s.daemon.as_ref().unwrap().radios[0];
    let failovers = radio::link::CrtpLink::failovers(lane.core().lane());
    println!(
        "failovers {failovers}, longest silence of any link {worst_silence_ms} ms, lowest z \
         {lowest_z:.2} m, failsafes {:?}",
        failsafe_lines(&s)
    );
    assert_eq!(failovers, 1);
    assert!(worst_silence_ms <= 50, "silent for {worst_silence_ms} ms");
    let spare_notes = s
        .daemon
        .as_ref()
        .unwrap()
        .control
        .core()
        .failsafes_active()
        .iter()
        .filter(|f| f.cause == Cause::SpareDongle)
        .count();
    assert_eq!(spare_notes, 3, "each UAV's move is recorded");
    assert!(lowest_z > 0.4, "someone sank to {lowest_z:.2} m");
}

/// Each Crazyflie gets its own HL group at take-off, and the onboard landing's group broadcast
/// reaches the handed-over one only: the others' planners stay idle.
#[test]
fn r12_the_group_broadcast_of_an_onboard_landing_reaches_only_that_crazyflie() {
    let mut s = exp3_session(
        "    - { at_s: 10, uav: cf3, kind: link-loss, loss: 0.95 }\n\
         \x20   - { at_s: 11, uav: cf3, kind: link-outage }\n",
    );
    s.run_until(Instant::from_secs_f64(9.0));
    let masks: Vec<u8> = s
        .world
        .crazyflies()
        .iter()
        .map(|cf| cf.lock().unwrap().device().firmware().group_mask())
        .collect();
    assert_eq!(masks, [1, 2, 4], "one group per Crazyflie");
    s.run_until(Instant::from_secs_f64(11.5));
    let planners: Vec<String> = s
        .world
        .crazyflies()
        .iter()
        .map(|cf| {
            format!(
                "{:?}",
                cf.lock().unwrap().device().firmware().planner_state()
            )
        })
        .collect();
    println!("{:?}; planners {planners:?}", failsafe_lines(&s));
    assert_eq!(planners, ["Idle", "Idle", "Landing"]);
}
