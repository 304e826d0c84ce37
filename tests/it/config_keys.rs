//! Issue #10, "every config key changes a run or is rejected": one test per key that used to be
//! silent and now acts. Each flies a short lock-step simulation (`flockd::sim::run::run`, the
//! daemon's own shells over the simulated world) and reads the run folder: what the daemon sent
//! from `uplink.bin` (the radio batches of every lane, per control tick; format in
//! `flockd::record::inputs`), the mission states from `events.jsonl`.
//!
//! - `radio.pose_streaming: unicast` was accepted, shown by `flockd check` and counted in the
//!   radio budget, but neither the live daemon nor the simulator streamed any pose in that mode;
//!   the control core's uplink (Step 5) now builds one external-pose packet per Crazyflie.
//! - `failsafe.link_lost_action: uav` only acted in the live control thread; the old simulator
//!   landed the swarm on any lost link. The link gate is now in the control core, which the
//!   simulator flies too.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::path::{Path, PathBuf};

use flockd::config::Config;
use flockd::record::inputs::{UPLINK_MAGIC, UPLINK_VERSION};
use flockd::sim::run::{run, SimOptions};

/// Three Crazyflies on one Crazyradio 2.0 (experiment 3's complete graph), with `extra` YAML
/// sections appended.
fn config_text(extra: &str) -> String {
    // The dongle's kind declared (an undeclared one is budgeted as a PA 0.53, which three
    // Crazyflies at 100 Hz overload), unless the test's own radio section says.
    let radio = if extra.contains("radio:") {
        ""
    } else {
        "radio:\n  dongles: [{ dongle: 0, kind: crazyradio2, inline_mode: true }]\n"
    };
    let extra = format!("{radio}{extra}");
    format!(
        "\
robots:
  cf1: {{ uri: radio://0/80/2M/E7E7E7E7E1, initial_position_m: [-0.5, 0.5, 0], offset_m: [-0.5, 0.5, 0] }}
  cf2: {{ uri: radio://0/80/2M/E7E7E7E7E2, initial_position_m: [0.5, 0.5, 0], offset_m: [0.5, 0.5, 0] }}
  cf3: {{ uri: radio://0/80/2M/E7E7E7E7E3, initial_position_m: [-0.5, -0.5, 0], offset_m: [-0.5, -0.5, 0] }}
mocap: {{ kind: sim }}
graph:
  adjacency: [[0, 1, 1], [1, 0, 1], [1, 1, 0]]
  pinning: [1, 1, 1]
  leader_m: [0, 0, 0.7]
{extra}"
    )
}

/// Standing still for 2 s (the script only takes off at 5 s, after the run ends), poses at
/// 50 Hz of the 200 Hz loop, streamed as `pose_streaming`.
fn standing(pose_streaming: &str) -> String {
    config_text(&format!(
        "\
radio:
  dongles: [{{ dongle: 0, kind: crazyradio2, inline_mode: true }}]
  setpoint_rate_hz: 100
  pose_rate_hz: 50
  pose_streaming: {pose_streaming}
mission:
  script:
    - {{ at_s: 5, do: takeoff }}
scenario:
  seed: 3
  duration_s: 2
"
    ))
}

/// One radio batch as `RadioBatch::encode_into` writes it.
#[derive(Debug, Default)]
struct Batch {
    setpoints: Vec<Option<Vec<u8>>>,
    poses: Vec<Option<Vec<u8>>>,
    commands: Vec<Option<Vec<u8>>>,
    broadcasts: Vec<Vec<u8>>,
}

fn take<'a>(b: &mut &'a [u8], n: usize) -> &'a [u8] {
    let (head, rest) = b.split_at(n);
    *b = rest;
    head
}

fn frame(b: &mut &[u8]) -> Option<Vec<u8>> {
    let len = usize::from(take(b, 1)[0]);
    (len > 0).then(|| take(b, len).to_vec())
}

/// Every tick of `dir/uplink.bin`, each as its lanes' batches.
fn uplink_ticks(dir: &Path) -> Vec<Vec<Batch>> {
    let bytes = std::fs::read(dir.join("uplink.bin")).unwrap();
    let mut b = bytes.as_slice();
    assert_eq!(take(&mut b, 14), UPLINK_MAGIC);
    assert_eq!(
        u32::from_le_bytes(take(&mut b, 4).try_into().unwrap()),
        UPLINK_VERSION
    );
    let mut ticks = Vec::new();
    while !b.is_empty() {
        let n = u32::from_le_bytes(take(&mut b, 4).try_into().unwrap()) as usize;
        let mut t = take(&mut b, n);
        let mut lanes = Vec::new();
        while !t.is_empty() {
            let _kill_epoch = take(&mut t, 8);
            let links = usize::from(take(&mut t, 1)[0]);
            let mut batch = Batch::default();
            for _ in 0..links {
                batch.setpoints.push(frame(&mut t));
                batch.poses.push(frame(&mut t));
                batch.commands.push(frame(&mut t));
            }
            let nb = usize::from(take(&mut t, 1)[0]);
            for _ in 0..nb {
                batch.broadcasts.push(frame(&mut t).unwrap());
            }
            lanes.push(batch);
        }
        ticks.push(lanes);
    }
    ticks
}

fn f32_at(f: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(f[at..at + 4].try_into().unwrap())
}

/// Fly `text`; the run folder and the final mission state.
fn fly(name: &str, text: &str) -> (PathBuf, Config, &'static str) {
    let cfg = Config::from_yaml_str(text, ".").unwrap();
    let dir = std::env::temp_dir().join(format!("flockd-keys-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let r = run(
        &cfg,
        text,
        name,
        &SimOptions {
            out_dir: Some(dir.clone()),
            seed: None,
            progress: false,
            ..Default::default()
        },
    )
    .unwrap();
    (dir, cfg, r.final_state)
}

/// The mission state changes of a run folder, as (t_s, to).
fn states(dir: &Path) -> Vec<(f64, String)> {
    let events = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    let mut out = Vec::new();
    for line in events.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        if v["kind"] == "state" {
            out.push((
                v["t_s"].as_f64().unwrap(),
                v["to"].as_str().unwrap().to_owned(),
            ));
        }
    }
    out
}

#[test]
fn radio_pose_streaming_unicast_sends_one_ext_pose_per_crazyflie_and_no_broadcast() {
    let (dir, cfg, _) = fly("unicast", &standing("unicast"));
    let ticks = uplink_ticks(&dir);
    // 3 s at 200 Hz (1 s warm-up + 2 s), one lane (dongle 0) with three links.
    assert!(ticks.len() >= 590, "{} ticks", ticks.len());
    assert!(ticks.iter().all(|t| t.len() == 1 && t[0].poses.len() == 3));

    let broadcasts: usize = ticks.iter().map(|t| t[0].broadcasts.len()).sum();
    assert_eq!(broadcasts, 0, "unicast mode must not broadcast poses");

    // Poses at pose_rate_hz 50 of a 200 Hz loop: on every 4th tick, all three CFs together.
    let pose_ticks: Vec<usize> = ticks
        .iter()
        .enumerate()
        .filter(|(_, t)| t[0].poses.iter().any(Option::is_some))
        .map(|(k, _)| k)
        .collect();
    assert!(pose_ticks.len() >= 140, "{} pose ticks", pose_ticks.len());
    assert!(
        pose_ticks.iter().all(|k| (k - pose_ticks[0]) % 4 == 0),
        "{pose_ticks:?}"
    );

    for &k in &pose_ticks {
        for (i, p) in ticks[k][0].poses.iter().enumerate() {
            let Some(p) = p else { continue };
            // Localization port 6 channel 1 (link bits set), type 8 = external pose:
            // x, y, z, qx, qy, qz, qw as f32.
            assert_eq!(p[0] & 0xF3, 0x61, "tick {k} link {i}: header {:#04x}", p[0]);
            assert_eq!(p[1], 8, "tick {k} link {i}: not an external pose");
            assert_eq!(p.len(), 2 + 7 * 4);
            let at = cfg.robots[i].initial_position_m;
            for (axis, want) in at.iter().enumerate() {
                let got = f64::from(f32_at(p, 2 + 4 * axis));
                assert!(
                    (got - want).abs() < 0.01,
                    "tick {k} {}: axis {axis} is {got}, stands at {want}",
                    cfg.robots[i].name
                );
            }
        }
    }
    // Once mocap has locked on, every pose tick carries every CF.
    let full = pose_ticks
        .iter()
        .filter(|&&k| ticks[k][0].poses.iter().all(Option::is_some))
        .count();
    assert!(
        full + 5 >= pose_ticks.len(),
        "{full} of {}",
        pose_ticks.len()
    );

    // The recording replays byte for byte (replay compares uplink.bin too).
    let rep = flockd::replay::replay(&dir).unwrap();
    assert!(rep.exact(), "{rep:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn radio_pose_streaming_packed_broadcast_packs_two_poses_per_broadcast_and_no_unicast() {
    let (dir, _, _) = fly("packed", &standing("packed-broadcast"));
    let ticks = uplink_ticks(&dir);
    let unicast: usize = ticks
        .iter()
        .map(|t| t[0].poses.iter().filter(|p| p.is_some()).count())
        .sum();
    assert_eq!(unicast, 0, "packed mode must not send unicast poses");

    let pose_ticks: Vec<&Vec<Batch>> = ticks
        .iter()
        .filter(|t| !t[0].broadcasts.is_empty())
        .collect();
    assert!(pose_ticks.len() >= 140, "{} pose ticks", pose_ticks.len());
    for t in &pose_ticks {
        for b in &t[0].broadcasts {
            // Port 6 channel 1, type 9 = packed external poses, 11 bytes per pose.
            assert_eq!(b[0] & 0xF3, 0x61);
            assert_eq!(b[1], 9);
            assert!(b.len() == 2 + 11 || b.len() == 2 + 22, "{}", b.len());
        }
    }
    // Three CFs: one packet with two poses and one with the third, ids = last address byte.
    let t = pose_ticks.last().unwrap();
    let ids: Vec<u8> = t[0]
        .broadcasts
        .iter()
        .flat_map(|b| b[2..].chunks(11).map(|c| c[0]).collect::<Vec<_>>())
        .collect();
    assert_eq!(ids, [0xE1, 0xE2, 0xE3]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Take off, consensus from 4 s, cf2's radio link cut for good at 6 s; 10 s in all.
fn link_cut(action: &str) -> String {
    link_cut_with(action, true)
}

fn link_cut_with(action: &str, onboard: bool) -> String {
    link_cut_after(action, onboard, 100)
}

fn link_cut_after(action: &str, onboard: bool, after_ms: u32) -> String {
    config_text(&format!(
        "\
failsafe:
  link_lost_action: {action}
  onboard_landing: {onboard}
  onboard_landing_after_ms: {after_ms}
mission:
  script:
    - {{ at_s: 0, do: takeoff }}
    - {{ at_s: 4, do: consensus }}
scenario:
  seed: 5
  duration_s: 10
  faults:
    - {{ at_s: 6, uav: cf2, kind: link-outage }}
"
    ))
}

/// Fly a link-cut config: the state changes, `events.jsonl`, and when landing started.
fn fly_to_landing(name: &str, text: &str) -> (Vec<(f64, String)>, String, f64) {
    let (dir, _, _) = fly(name, text);
    let st = states(&dir);
    let events = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let land = st
        .iter()
        .find(|(_, s)| s == "landing")
        .map(|(t, _)| *t)
        .unwrap_or_else(|| panic!("no landing: {st:?}"));
    (st, events, land)
}

#[test]
fn failsafe_link_lost_action_swarm_lands_everyone_when_one_link_is_cut() {
    let (st, _, land) = fly_to_landing("lost-swarm", &link_cut("swarm"));
    assert!(st.iter().any(|(_, s)| s == "consensus"), "{st:?}");
    // The cut at 6 s is noticed after 100 ms of silence (cf2 is handed to its onboard
    // commander, which counts as lost for the swarm).
    assert!((6.05..=6.2).contains(&land), "landing at {land} s: {st:?}");
}

#[test]
fn failsafe_onboard_landing_false_leaves_the_lost_one_to_its_watchdog_and_lands_later() {
    let (st, events, land) = fly_to_landing("lost-no-onboard", &link_cut_with("swarm", false));
    // Noticed after radio.link_lost_timeout_ms (250 ms by default); no handover.
    assert!((6.2..=6.35).contains(&land), "landing at {land} s: {st:?}");
    assert!(!events.contains("link_failing"), "{events}");
    assert!(events.contains("\"cause\":\"link_lost\""), "{events}");
}

#[test]
fn failsafe_link_lost_action_uav_keeps_the_others_flying_when_one_link_is_cut() {
    // The same cut as above (which lands the swarm), so the fault does act here too.
    let (dir, _, fin) = fly("lost-uav", &link_cut("uav"));
    let st = states(&dir);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(st.iter().any(|(_, s)| s == "consensus"), "{st:?}");
    assert!(
        !st.iter()
            .any(|(_, s)| s == "landing" || s == "emergency_land"),
        "{st:?}"
    );
    assert_eq!(fin, "consensus", "{st:?}");
}

#[test]
fn radio_dongles_inline_mode_false_keeps_the_live_driver_in_legacy_mode() {
    use radio::uri::DongleSelector;
    let with = |inline: &str| {
        Config::from_yaml_str(
            &config_text(&format!(
                "radio:\n  setpoint_rate_hz: 20\n  pose_rate_hz: 20\n  dongles:\n    - {{ dongle: 0, kind: crazyradio2, inline_mode: {inline} }}\n"
            )),
            ".",
        )
        .unwrap()
    };
    let sel = DongleSelector::Index(0);
    assert!(!flockd::runtime::daemon::driver_config(&with("false"), &sel).use_inline);
    assert!(flockd::runtime::daemon::driver_config(&with("true"), &sel).use_inline);
}

#[test]
fn scenario_radio_faults_are_refused_in_realtime_mode() {
    let text = format!(
        "{}scenario:\n  duration_s: 5\n  faults:\n    - {{ at_s: 2, uav: cf2, kind: link-outage }}\n",
        config_text("")
    );
    let c = Config::from_yaml_str(&text, ".").unwrap();
    let opts = flockd::operator::run::OperatorOptions {
        headless: true,
        socket: std::env::temp_dir().join("flockd-never-bound.sock"),
        no_script: false,
        emulated: false,
        mocap_trigger: false,
        record_dir: None,
        no_record: false,
        foxglove: None,
        config_name: None,
    };
    let e = flockd::sim::realtime::run(&c, None, 1, &opts).unwrap_err();
    assert_eq!(
        e.to_string(),
        "scenario.faults[0]: link-outage cannot act in sim --realtime (the world serves its Crazyflies over udp://, with no emulated dongle); run it without --realtime"
    );
}

#[test]
fn the_kalman_estimator_is_set_at_connect_unless_the_config_sets_one() {
    let c = flockd::config::Config::from_yaml_str(&config_text(""), ".").unwrap();
    for r in &c.robots {
        assert!(
            r.firmware_params
                .iter()
                .any(|(n, v)| n == "stabilizer.estimator" && *v == 2.0),
            "{:?}",
            r.firmware_params
        );
    }
    let c = flockd::config::Config::from_yaml_str(
        &config_text("firmware_params:\n  stabilizer.estimator: 1\n"),
        ".",
    )
    .unwrap();
    assert!(c.robots[0]
        .firmware_params
        .iter()
        .any(|(n, v)| n == "stabilizer.estimator" && *v == 1.0));
}

#[test]
fn failsafe_onboard_landing_after_ms_sets_when_a_silent_link_is_handed_over() {
    let (st, events, land) = fly_to_landing("lost-after-200", &link_cut_after("swarm", true, 200));
    // The cut at 6 s, handed over (and so lost for the swarm) after 200 ms of silence.
    assert!((6.15..=6.3).contains(&land), "landing at {land} s: {st:?}");
    assert!(
        events.contains("link_failing cf2: link failing, no ack for 20"),
        "{events}"
    );
    let e = flockd::config::Config::from_yaml_str(&link_cut_after("swarm", true, 600), ".")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "failsafe.onboard_landing_after_ms: 600 is out of 20..=400"
    );
}
