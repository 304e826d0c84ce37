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

#[test]
fn r12_successive_faults_on_one_link_stack_in_time_order() {
    use flockd::runtime::DaemonOptions;
    use flockd::sim::session::Session;
    use flocktime::Instant;
    let base = std::fs::read_to_string(root().join("config/experiment-3.yaml")).unwrap();
    // A drone leaving range: 50 %, 80 %, 95 %, then 100 %; plus a short 30 % fault from 11 s to
    // 13 s: it acts from 11 s (started last) until the 80 % one starts, and its end does not
    // reset the link to perfect.
    let text = format!(
        "{base}  faults:\n\
         \x20   - {{ at_s: 10, uav: cf3, kind: link-loss, loss: 0.5 }}\n\
         \x20   - {{ at_s: 12, uav: cf3, kind: link-loss, loss: 0.8 }}\n\
         \x20   - {{ at_s: 11, uav: cf3, kind: link-loss, loss: 0.3, duration_s: 2 }}\n\
         \x20   - {{ at_s: 14, uav: cf3, kind: link-loss, loss: 0.95 }}\n\
         \x20   - {{ at_s: 16, uav: cf3, kind: link-outage }}\n"
    );
    let cfg = Config::from_yaml_str(&text, root().join("config")).unwrap();
    let mut s = Session::new(&cfg, 1, DaemonOptions::default()).unwrap();
    let mut seen = Vec::new();
    for t in [9.5, 10.5, 11.5, 12.5, 13.5, 14.5, 16.5] {
        s.run_until(Instant::from_secs_f64(t));
        let m = s.world.link_model(2).unwrap();
        seen.push((t, m.uplink_loss, m.ack_loss));
    }
    println!("{seen:?}");
    let loss: Vec<f64> = seen.iter().map(|x| x.1).collect();
    assert_eq!(loss, [0.0, 0.5, 0.3, 0.8, 0.8, 0.95, 1.0]);
    assert!(seen.iter().all(|x| x.1 == x.2));
}

/// Issue 13 item 5: `mocap: {kind: replay, file: …}` runs in `flockd sim` from a capture file
/// (here 6 s of the three experiment-3 bodies standing at their start positions, 200 Hz, as
/// `flockd capture` writes it): every frame after the stream's 4-frame probation reaches the
/// controller, through the live receiver's pipeline.
#[test]
fn r13_a_capture_replays_through_flockd_sim() {
    use vicon::capture::{CaptureWriter, Protocol};
    use vicon::udp::wire::{emit, ObjectItem};
    let dir = std::env::temp_dir().join(format!("flockd-replay-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cap = dir.join("capture.fvcap");
    let mut w = CaptureWriter::new(Vec::new(), Protocol::UdpObjectStream).unwrap();
    let start = [("cf1", -0.5, 0.5), ("cf2", 0.5, 0.5), ("cf3", -0.5, -0.5)];
    let mut buf = [0u8; 1024];
    let frames = 1200u32;
    for k in 0..frames {
        let items: Vec<ObjectItem<'_>> = start
            .iter()
            .map(|(n, x, y)| ObjectItem {
                name: n,
                trans_mm: [x * 1e3, y * 1e3, 10.0],
                rot_xyz_rad: [0.0; 3],
            })
            .collect();
        let n = emit(5000 + k, &items, None, &mut buf).unwrap();
        let t = flocktime::Instant::from_micros(3_000_000 + 5000 * u64::from(k));
        w.record(t, &buf[..n]).unwrap();
    }
    std::fs::write(&cap, w.finish().unwrap()).unwrap();
    let base = std::fs::read_to_string(root().join("config/experiment-3.yaml")).unwrap();
    let text = base
        .replace(
            "mocap:\n  kind: sim\n",
            &format!("mocap:\n  kind: replay\n  file: {}\n", cap.display()),
        )
        .replace("duration_s: 35", "duration_s: 12");
    assert!(text.contains("kind: replay"));
    let cfg = Config::from_yaml_str(&text, root().join("config")).unwrap();
    let out = dir.join("run");
    run(
        &cfg,
        &text,
        "replay",
        &SimOptions {
            out_dir: Some(out.clone()),
            progress: false,
            ..Default::default()
        },
    )
    .unwrap();
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let q = &s["mocap"]["quality"];
    println!(
        "replayed {frames} captured frames: summary mocap {}",
        s["mocap"]
    );
    // Delivered: all but the probation. Accepted: the control tick reads the newest frame, so
    // a frame overtaken within one tick is not ingested (as live).
    let believed = u64::from(frames) - 4;
    assert_eq!(s["mocap"]["delivered"].as_u64(), Some(believed));
    let accepted = q["frames_accepted"].as_u64().unwrap();
    assert!(
        accepted * 100 >= believed * 99 && accepted <= believed,
        "{accepted}"
    );
    assert_eq!(q["bodies"]["cf1"]["accepted"].as_u64(), Some(accepted));
    let _ = std::fs::remove_dir_all(&dir);
}
