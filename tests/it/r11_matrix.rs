//! Issue 11, "real hardware on day one": every dongle profile × every Crazyflie firmware profile
//! flies a full mission in the lock-step world — connect (protocol version), preflight, take-off,
//! consensus, land, quit — then the daemon is started again on the same, not rebooted,
//! Crazyflies and takes off a second time; in that flight a kill stops every Crazyflie. The test
//! prints the matrix (copied into BENCHMARKS.md).
//!
//! The end of a flight is the point: real firmware ≥ 2023.06 locks a Crazyflie whose setpoints
//! stop within 2 s of motors-off (crtp-crazyradio.md §0.3), so the daemon hands each one over to
//! its high-level commander before it quits.

use flockd::config::Config;
use flockd::mission::{MissionState, OperatorCommand};
use flockd::runtime::DaemonOptions;
use flockd::sim::session::Session;
use flocktime::{Duration, Instant};

/// (label, YAML of the dongle entry) — the four dongle firmware profiles.
const DONGLES: [(&str, &str); 4] = [
    (
        "PA 0.53",
        "{ dongle: 0, kind: crazyradio-pa, firmware: \"0.53\" }",
    ),
    (
        "PA 99.55",
        "{ dongle: 0, kind: crazyradio-pa, firmware: \"99.55\" }",
    ),
    (
        "CR2 1.x legacy",
        "{ dongle: 0, kind: crazyradio2, firmware: \"1.x\" }",
    ),
    (
        "CR2 5.4 inline",
        "{ dongle: 0, kind: crazyradio2, firmware: \"5.4\", inline_mode: true }",
    ),
];

/// The Crazyflie firmware profiles (`scenario.firmware`).
const FIRMWARES: [&str; 5] = [
    "2023.02",
    "2023.06",
    "2025.12",
    "2026.04",
    "2026.04-brushless",
];

fn config(dongle: &str, firmware: &str) -> Config {
    let text = format!(
        "\
robots:
  cf1: {{ uri: radio://0/80/2M/E7E7E7E7E1, initial_position_m: [-0.5, 0.0, 0.0], offset_m: [-0.5, 0.0, 0.0] }}
  cf2: {{ uri: radio://0/80/2M/E7E7E7E7E2, initial_position_m: [0.5, 0.0, 0.0], offset_m: [0.5, 0.0, 0.0] }}
radio:
  dongles:
    - {dongle}
  setpoint_rate_hz: 50
  pose_rate_hz: 50
mocap: {{ kind: sim }}
graph:
  adjacency: [[0, 1], [1, 0]]
  pinning: [1, 1]
  leader_m: [0, 0, 0.6]
mission:
  takeoff_duration_s: 2
  land_duration_s: 2
  script:
    - {{ at_s: 0, do: takeoff }}
    - {{ at_s: 3, do: consensus }}
    - {{ at_s: 6, do: land }}
scenario:
  firmware: \"{firmware}\"
  noise: {{ sigma_pos_m: 0.002 }}
"
    );
    Config::from_yaml_str(&text, ".").unwrap()
}

#[derive(Debug)]
struct Outcome {
    first_flight: bool,
    quit_after_s: f64,
    locked_after_quit: Vec<bool>,
    second_takeoff: bool,
    delivered_ms: Option<f64>,
    motors_off_ms: Option<f64>,
    locked_ms: Option<f64>,
    estop_form: String,
}

fn at(s: &Session, dt_s: f64) -> Instant {
    s.now() + Duration::from_secs_f64(dt_s)
}

fn state(s: &Session) -> Option<MissionState> {
    s.daemon.as_ref().map(|d| d.control.state())
}

fn max_z(s: &Session) -> f64 {
    let mut t = Vec::new();
    s.world.truth_into(&mut t);
    t.iter().map(|p| p.z).fold(f64::MIN, f64::max)
}

fn fly(dongle: &str, firmware: &str) -> Outcome {
    let c = config(dongle, firmware);
    let opts = DaemonOptions {
        quality: Some(flockd::sim::run::quality_config(&c)),
        script_start: Some(Instant::from_secs_f64(1.0)),
        script_trigger: flockd_core::pipeline::ScriptTrigger::WhenReady,
        ..DaemonOptions::default()
    };
    let mut s = Session::new(&c, 1, opts).unwrap();
    let step = Duration::from_millis(5);
    // Flight 1: the script takes off at 1 s, consensus at 4 s, lands at 7 s.
    let mut peak: f64 = 0.0;
    s.run_while_not(at(&s, 6.0), step, |s| {
        peak = peak.max(max_z(s));
        state(s) == Some(MissionState::Landing)
    });
    let landed = s
        .run_while_not(at(&s, 6.0), step, |s| state(s) == Some(MissionState::Idle))
        .is_some();
    let first_flight = landed && peak > 0.45;
    // Quit right after the landing, as an operator would: the daemon exits when it may.
    let op = s.operator().unwrap();
    op.command(OperatorCommand::Quit);
    let t_quit = s.now();
    s.run_while_not(at(&s, 5.0), Duration::from_millis(1), |s| {
        s.daemon.as_ref().is_some_and(|d| d.life().exit_requested())
    });
    let quit_after_s = (s.now() - t_quit).as_secs_f64();
    s.stop();
    // The process is gone; the Crazyflies run on for 4 s (past every firmware watchdog).
    s.run_until(at(&s, 4.0));
    let locked_after_quit: Vec<bool> = s
        .world
        .crazyflies()
        .iter()
        .map(|cf| {
            let g = cf.lock().unwrap();
            g.device().firmware().supervisor_state() == cfsim::supervisor::SupervisorState::Locked
        })
        .collect();
    // Flight 2: a new daemon on the same Crazyflies; its script takes off once they are up.
    s.start().unwrap();
    let up = s.run_while_not(at(&s, 6.0), step, |s| {
        state(s) == Some(MissionState::Hover) && max_z(s) > 0.45
    });
    let second_takeoff = up.is_some();
    // Kill in flight.
    let port_count = |s: &Session, port: usize| -> Vec<u64> {
        s.world
            .crazyflies()
            .iter()
            .map(|cf| cf.lock().unwrap().device().counters().rx_by_port[port])
            .collect()
    };
    let (p6, p9) = (port_count(&s, 6), port_count(&s, 9));
    let proto = s
        .daemon
        .as_ref()
        .and_then(|d| d.radios[0].core().link(0).and_then(|l| l.proto));
    let can_broadcast = {
        use radio::link::CrtpLink;
        s.daemon
            .as_ref()
            .is_some_and(|d| d.radios[0].core().lane().can_broadcast())
    };
    let estop_form = format!(
        "{} unicast, localization {}",
        if proto.is_some_and(|p| p >= 12) {
            "supervisor port 9"
        } else {
            "localization"
        },
        if can_broadcast {
            "broadcast"
        } else {
            "also unicast (no broadcast)"
        }
    );
    let t_kill = s.now();
    op_kill(&s);
    let n = s.world.crazyflies().len();
    let (mut delivered, mut off, mut locked) = (vec![None; n], vec![None; n], vec![None; n]);
    let legacy = firmware == "2023.02";
    while s.now() < t_kill + Duration::from_millis(300) {
        s.run_until(at(&s, 0.001));
        let dt = (s.now() - t_kill).as_secs_f64() * 1000.0;
        let (q6, q9) = (port_count(&s, 6), port_count(&s, 9));
        for (i, cf) in s.world.crazyflies().iter().enumerate() {
            let g = cf.lock().unwrap();
            let fw = g.device().firmware();
            if delivered[i].is_none() && (q6[i] > p6[i] || q9[i] > p9[i]) {
                delivered[i] = Some(dt);
            }
            if off[i].is_none() && fw.last_output().thrust_pwm == 0.0 {
                off[i] = Some(dt);
            }
            if locked[i].is_none() && (fw.emergency_stopped() && !legacy) {
                locked[i] = Some(dt);
            }
        }
    }
    let worst = |v: &[Option<f64>]| v.iter().try_fold(0.0_f64, |m, x| x.map(|x| m.max(x)));
    Outcome {
        first_flight,
        quit_after_s,
        locked_after_quit,
        second_takeoff,
        delivered_ms: worst(&delivered),
        motors_off_ms: worst(&off),
        locked_ms: if legacy { None } else { worst(&locked) },
        estop_form,
    }
}

fn op_kill(s: &Session) {
    s.operator().unwrap().command(OperatorCommand::Kill);
}

#[test]
fn r11_every_dongle_and_firmware_flies_quits_unlocked_flies_again_and_is_killed() {
    let ms = |v: Option<f64>| v.map_or("—".to_owned(), |v| format!("{v:.0}"));
    println!("| dongle | Crazyflie firmware | flight 1 | quit after | locked after quit | flight 2 (no reboot) | kill: e-stop delivered / motors off / Locked, ms | e-stop form | result |");
    println!("|---|---|---|---:|---|---|---|---|---|");
    let mut failures = Vec::new();
    for (dl, dy) in DONGLES {
        for fw in FIRMWARES {
            let o = fly(dy, fw);
            let ok = o.first_flight
                && o.locked_after_quit.iter().all(|l| !l)
                && o.second_takeoff
                && o.delivered_ms.is_some_and(|d| d <= 20.0)
                // Motors off within 20 ms: the zero-thrust setpoint after each e-stop reaches
                // the 1 kHz stabilizer. A brushless build idles its motors at zero thrust
                // (`powerDist.idleThrust` > 0), so only the supervisor's stop (25 Hz: one
                // 40 ms period after the e-stop arrives) cuts them.
                && o.motors_off_ms.is_some_and(|m| {
                    m <= if fw.ends_with("brushless") {
                        20.0 + 40.0
                    } else {
                        20.0
                    }
                })
                && (fw == "2023.02" || o.locked_ms.is_some());
            println!(
                "| {dl} | {fw} | {} | {:.2} s | {} | {} | {} / {} / {} | {} | {} |",
                if o.first_flight { "yes" } else { "NO" },
                o.quit_after_s,
                if o.locked_after_quit.iter().any(|l| *l) {
                    "LOCKED"
                } else {
                    "no"
                },
                if o.second_takeoff { "yes" } else { "NO" },
                ms(o.delivered_ms),
                ms(o.motors_off_ms),
                if fw == "2023.02" {
                    "no lock state".to_owned()
                } else {
                    ms(o.locked_ms)
                },
                o.estop_form,
                if ok { "pass" } else { "FAIL" }
            );
            if !ok {
                failures.push(format!("{dl} × {fw}: {o:?}"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The control experiment: a daemon whose process ends when the motors stopped, before its
/// handover, leaves a ≥ 2023.06 Crazyflie Locked (it needs a reboot) — the emulation is as
/// unkind as the firmware, so the matrix above shows that the handover works.
#[test]
fn r11_a_daemon_gone_at_motors_off_leaves_the_crazyflies_locked() {
    let c = config(DONGLES[3].1, "2026.04");
    let opts = DaemonOptions {
        quality: Some(flockd::sim::run::quality_config(&c)),
        script_start: Some(Instant::from_secs_f64(1.0)),
        script_trigger: flockd_core::pipeline::ScriptTrigger::WhenReady,
        ..DaemonOptions::default()
    };
    let step = Duration::from_millis(1);
    let landed =
        |s: &Session| state(s) == Some(MissionState::Idle) && s.now() > Instant::from_secs_f64(2.0);
    // The run is deterministic: find when the landing ends (motors off), then fly it again and
    // end the daemon's process 10 ms before that — as the daemon did before the handover, when
    // an operator quit right after touchdown (the setpoints stopped with the supervisor still
    // counting the Crazyflie as flying).
    let mut probe = Session::new(&c, 1, opts.clone()).unwrap();
    let t_off = probe
        .run_while_not(Instant::from_secs_f64(14.0), step, landed)
        .expect("lands");
    let mut s = Session::new(&c, 1, opts).unwrap();
    s.run_until(t_off.saturating_sub(Duration::from_millis(10)));
    assert_eq!(
        state(&s),
        Some(MissionState::Landing),
        "before the handover"
    );
    s.stop();
    s.run_until(at(&s, 4.0));
    for cf in s.world.crazyflies() {
        let g = cf.lock().unwrap();
        let fw = g.device().firmware();
        assert_eq!(
            fw.supervisor_state(),
            cfsim::supervisor::SupervisorState::Locked,
            "{:?}",
            fw.lock_reason()
        );
        println!("without the handover: Locked ({:?})", fw.lock_reason());
    }
}

/// cf2's link cut for 0.6 s in consensus (`link_lost_action: uav`, so the swarm flies on, and
/// `onboard_landing: false`: this shows what the firmware itself does when setpoints stop):
/// returns cf2's lowest true height in the 3 s after the cut and the run's link events.
fn outage(firmware: &str) -> (f64, Vec<serde_json::Value>) {
    use flockd::sim::run::{run, SimOptions};
    let dir = std::env::temp_dir().join(format!(
        "flockd-r11-outage-{}-{firmware}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let mut text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/experiment-3.yaml"),
    )
    .unwrap();
    text = text.replace("duration_s: 35", "duration_s: 16");
    text.push_str(&format!(
        "  firmware: \"{firmware}\"\n  faults:\n    - {{ at_s: 12, uav: cf2, kind: link-outage, duration_s: 0.6 }}\nfailsafe:\n  link_lost_action: uav\n  onboard_landing: false\n"
    ));
    let c = Config::from_yaml_str(
        &text,
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config"),
    )
    .unwrap();
    run(
        &c,
        &text,
        "outage",
        &SimOptions {
            out_dir: Some(dir.clone()),
            ..SimOptions::default()
        },
    )
    .unwrap();
    let csv = std::fs::read_to_string(dir.join("ticks.csv")).unwrap();
    let low = csv
        .lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let t: f64 = f[0].parse().ok()?;
            (f[1] == "1" && (12.0..15.0).contains(&t)).then(|| f[11].parse::<f64>().ok())?
        })
        .fold(f64::MAX, f64::min);
    let events = std::fs::read_to_string(dir.join("events.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|v| v["kind"] == "link_lost" || v["kind"] == "link_restored")
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    (low, events)
}

#[test]
fn r11_a_short_outage_relocks_the_thrust_on_2023_02_and_keeps_it_from_2023_06() {
    let (low_old, ev_old) = outage("2023.02");
    let (low_new, ev_new) = outage("2026.04");
    println!("2023.02: lowest z {low_old:.2} m, {ev_old:?}");
    println!("2026.04: lowest z {low_new:.2} m, {ev_new:?}");
    assert!(
        low_old < 0.05,
        "2023.02: the thrust lock re-engages and cf2 falls ({low_old} m)"
    );
    assert!(
        low_new > 0.3,
        "2026.04: the last thrust is kept while levelling ({low_new} m)"
    );
    let restored = |ev: &[serde_json::Value]| {
        ev.iter()
            .find(|v| v["kind"] == "link_restored" && v["uav"] == "cf2")
            .cloned()
            .expect("the link comes back")
    };
    assert!(ev_old
        .iter()
        .any(|v| v["kind"] == "link_lost" && v["uav"] == "cf2"));
    assert!(
        restored(&ev_old)["thrust_relocked"].is_string(),
        "the record says why"
    );
    assert!(restored(&ev_new).get("thrust_relocked").is_none());
}
