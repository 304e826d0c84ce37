//! Scripted faults in the lock-step simulator (simulated time): the failsafes act through the real
//! stages — link statistics on the emulated dongle, pose quality on the fake Vicon, the mission
//! state machine.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::path::PathBuf;

use flockd::config::Config;
use flockd::sim::run::{run, SimOptions};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Run experiment 3 with `faults` appended to its scenario; return the state-change events as
/// (t_s, to) pairs and the final state.
fn fly(name: &str, faults: &str) -> (Vec<(f64, String)>, String) {
    let base = std::fs::read_to_string(root().join("config/experiment-3.yaml")).unwrap();
    let text = format!("{base}  faults:\n{faults}");
    let cfg = Config::from_yaml_str(&text, root().join("config")).unwrap();
    let dir = std::env::temp_dir().join(format!("flockd-fault-{}-{name}", std::process::id()));
    let r = run(
        &cfg,
        &text,
        name,
        &SimOptions {
            out_dir: Some(dir.clone()),
            seed: None,
            progress: false,
            ..Default::default()
        },
    )
    .unwrap();
    let events = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    let mut states = Vec::new();
    for line in events.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        if v["kind"] == "state" {
            states.push((
                v["t_s"].as_f64().unwrap(),
                v["to"].as_str().unwrap().to_owned(),
            ));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    (states, r.final_state.to_owned())
}

fn first(states: &[(f64, String)], to: &str) -> Option<f64> {
    states.iter().find(|(_, s)| s == to).map(|(t, _)| *t)
}

#[test]
fn r7_link_cut_on_uav2_lands_the_swarm_within_300_ms() {
    let (states, fin) = fly("link", "    - { at_s: 20, uav: cf2, kind: link-outage }\n");
    let land = first(&states, "landing").expect("no landing");
    eprintln!("landing starts at {land:.3} s");
    assert!(
        (20.0..=20.3).contains(&land),
        "landing started at {land} s: {states:?}"
    );
    assert!(fin == "idle" || fin == "landing", "{fin}");
}

#[test]
fn r7_vicon_stop_holds_then_lands() {
    let (states, _) = fly("vicon", "    - { at_s: 20, kind: mocap-stop }\n");
    let land = first(&states, "landing").expect("no landing");
    eprintln!("landing starts at {land:.3} s");
    // Hold for the measurement timeout (100 ms), then land: never before the stop.
    assert!(
        (20.0..=20.5).contains(&land),
        "landing at {land}: {states:?}"
    );
}

#[test]
fn r7_dongle_unplug_loses_every_link_and_lands() {
    let (states, _) = fly(
        "unplug",
        "    - { at_s: 15, uav: cf1, kind: dongle-unplug }\n",
    );
    let land = first(&states, "landing").expect("no landing");
    eprintln!("landing starts at {land:.3} s");
    assert!(
        (15.0..=15.3).contains(&land),
        "landing at {land}: {states:?}"
    );
}

#[test]
fn a_lossy_link_alone_does_not_land() {
    let (states, fin) = fly(
        "lossy",
        "    - { at_s: 10, uav: cf2, kind: link-loss, loss: 0.3, duration_s: 10 }\n",
    );
    assert_eq!(first(&states, "landing"), None, "{states:?}");
    assert_eq!(fin, "consensus");
}
