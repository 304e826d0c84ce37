//! Issue 10, "One pipeline, three drivers": the simulator, the live daemon's thread bodies and
//! replay run the same control core and Step 5.
//! - Experiment 3 through the lock-step simulator and through the live thread shells (real OS
//!   threads, virtual time): every emulated dongle receives the same USB OUT bytes at the same
//!   simulated instants.
//! - The simulator streams the *measured* poses (what the controller used), not the true ones.
//! - Replay reproduces the radio batches byte for byte and catches a one-bit change in a
//!   recorded mocap pose.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::path::{Path, PathBuf};

use flockd::config::Config;
use flockd::sim::run::{run, SimDriver, SimOptions, SimResult};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flockd-r10-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Experiment 3 (seed 3), shortened to `duration_s` when given.
fn exp3(duration_s: Option<f64>) -> (Config, String) {
    let mut text = std::fs::read_to_string(root().join("config/experiment-3.yaml")).unwrap();
    if let Some(d) = duration_s {
        text = text.replace("duration_s: 35", &format!("duration_s: {d}"));
        assert!(
            text.contains(&format!("duration_s: {d}")),
            "exp 3 has a duration"
        );
    }
    let cfg = Config::from_yaml_str(&text, root().join("config")).unwrap();
    (cfg, text)
}

fn sim(cfg: &Config, text: &str, out: &Path, driver: SimDriver) -> SimResult {
    run(
        cfg,
        text,
        "experiment-3",
        &SimOptions {
            out_dir: Some(out.to_path_buf()),
            seed: Some(3),
            progress: false,
            driver,
            record_usb_out: true,
        },
    )
    .unwrap()
}

#[test]
fn r10_lockstep_simulator_and_thread_shells_send_identical_usb_bytes() {
    let (cfg, text) = exp3(None);
    let (a, b) = (tmp("lockstep"), tmp("threads"));
    let ls = sim(&cfg, &text, &a, SimDriver::LockStep);
    let th = sim(&cfg, &text, &b, SimDriver::Threads);
    assert_eq!(ls.final_state, th.final_state);
    assert_eq!(ls.usb_out.len(), th.usb_out.len(), "dongles");
    let period_us = cfg.controller.rate_hz.period().as_micros() as u64;
    for (d, (x, y)) in ls.usb_out.iter().zip(&th.usb_out).enumerate() {
        assert!(x.len() > 10_000, "dongle {d}: {} transfers", x.len());
        if let Some(k) = x.iter().zip(y).position(|(p, q)| p != q) {
            panic!(
                "dongle {d}: transfer {k} differs at tick {} ({}): lock-step {:02X?}, threads {:02X?}",
                x[k].0.as_micros() / period_us,
                x[k].0,
                x[k].1,
                y.get(k).map(|t| &t.1)
            );
        }
        assert_eq!(x.len(), y.len(), "dongle {d}: transfer count");
        let ticks = x.last().unwrap().0.as_micros() / period_us;
        println!(
            "dongle {d}: {} USB OUT transfers over {ticks} control ticks, identical",
            x.len()
        );
    }
    // Same run folder, byte for byte.
    for f in ["ticks.csv", "trust.csv", "inputs.bin", "uplink.bin"] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

/// The packed pose items (id, x, y, z in mm) of every tick in `uplink.bin`.
fn pose_items(dir: &Path) -> Vec<Vec<(u8, [i16; 3])>> {
    let bytes = std::fs::read(dir.join("uplink.bin")).unwrap();
    assert_eq!(&bytes[..14], b"FLOCKD-UPLINK\0");
    let mut p = 18;
    let mut ticks = Vec::new();
    while p < bytes.len() {
        let n = u32::from_le_bytes(bytes[p..p + 4].try_into().unwrap()) as usize;
        p += 4;
        let end = p + n;
        let mut items = Vec::new();
        while p < end {
            p += 8; // kill epoch
            let links = bytes[p] as usize;
            p += 1;
            for _ in 0..3 * links {
                p += 1 + bytes[p] as usize;
            }
            let nb = bytes[p] as usize;
            p += 1;
            for _ in 0..nb {
                let len = bytes[p] as usize;
                let f = &bytes[p + 1..p + 1 + len];
                assert_eq!(&f[..2], &[0x6D, 9], "packed ext-pose broadcast");
                for it in f[2..].chunks(11) {
                    let mm = |k: usize| i16::from_le_bytes([it[k], it[k + 1]]);
                    items.push((it[0], [mm(1), mm(3), mm(5)]));
                }
                p += 1 + len;
            }
        }
        ticks.push(items);
    }
    ticks
}

#[test]
fn r10_the_simulator_streams_measured_not_true_poses() {
    let (cfg, text) = exp3(Some(12.0));
    let dir = tmp("measured");
    sim(&cfg, &text, &dir, SimDriver::LockStep);
    let items = pose_items(&dir);
    let csv = std::fs::read_to_string(dir.join("ticks.csv")).unwrap();
    let rows: Vec<Vec<String>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    let n = cfg.robots.len();
    assert_eq!(rows.len(), items.len() * n);
    let ids: Vec<u8> = cfg
        .robots
        .iter()
        .map(|r| match &r.uri {
            radio::uri::Uri::Radio(u) => u.address.cf_id(),
            _ => panic!("radio robots"),
        })
        .collect();
    let mm = |s: &str| (s.parse::<f64>().unwrap() * 1000.0).round() as i16;
    let (mut streamed, mut equal_measured, mut equal_true) = (0, 0, 0);
    for (k, tick) in items.iter().enumerate() {
        for (id, pos) in tick {
            let uav = ids.iter().position(|i| i == id).unwrap();
            let row = &rows[k * n + uav];
            let measured = [mm(&row[3]), mm(&row[4]), mm(&row[5])];
            let truth = [mm(&row[9]), mm(&row[10]), mm(&row[11])];
            streamed += 1;
            equal_measured += usize::from(*pos == measured);
            equal_true += usize::from(*pos == truth);
        }
    }
    println!(
        "{streamed} poses streamed: {equal_measured} equal the measured pose, {equal_true} the true one"
    );
    assert!(streamed > 1000);
    assert_eq!(
        equal_measured, streamed,
        "every pose sent is the measured one"
    );
    assert!(
        equal_true * 4 < streamed,
        "5 mm noise: most measured poses differ from the truth"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn r10_replay_matches_the_radio_batches_and_catches_a_one_bit_pose_change() {
    let (cfg, text) = exp3(Some(12.0));
    let dir = tmp("replay");
    let r = sim(&cfg, &text, &dir, SimDriver::LockStep);
    let rep = flockd::replay::replay(&dir).unwrap();
    assert!(rep.exact(), "{rep:?}");
    assert_eq!(rep.batches, r.ticks, "every tick's radio batches compared");

    // Flip the lowest bit of one recorded mocap position: the x of cf1 measured at a tick in
    // consensus (it appears in inputs.bin as the body's f64 bits).
    let csv = std::fs::read_to_string(dir.join("ticks.csv")).unwrap();
    let row = csv
        .lines()
        .skip(1)
        .filter(|l| l.contains(",consensus,"))
        .nth(300)
        .unwrap()
        .to_owned();
    let x: f64 = row.split(',').nth(3).unwrap().parse().unwrap();
    let mut inputs = std::fs::read(dir.join("inputs.bin")).unwrap();
    let needle = x.to_bits().to_le_bytes();
    let at = inputs
        .windows(8)
        .position(|w| w == needle)
        .expect("the measured x is in inputs.bin");
    inputs[at] ^= 1;
    std::fs::write(dir.join("inputs.bin"), &inputs).unwrap();
    let rep = flockd::replay::replay(&dir).unwrap();
    println!("{rep:?}");
    assert!(!rep.exact());
    let first = rep.first_mismatch.unwrap();
    assert!(
        first.contains("x_m") || first.contains("radio batches"),
        "{first}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Experiment 3 with cf2's link cut for good at 20 s, under `action`; returns the state changes
/// after 19 s and each UAV's true height at the end (25 s).
fn link_cut(action: &str) -> (Vec<(f64, String)>, Vec<f64>, Vec<serde_json::Value>) {
    let (_, text) = exp3(Some(25.0));
    let text = format!(
        "{text}  faults:\n    - {{ at_s: 20, uav: cf2, kind: link-outage }}\nfailsafe:\n  link_lost_action: {action}\n"
    );
    let cfg = Config::from_yaml_str(&text, root().join("config")).unwrap();
    assert_eq!(
        format!("{:?}", cfg.failsafe.link_lost_action).to_lowercase(),
        action
    );
    let dir = tmp(&format!("link-{action}"));
    sim(&cfg, &text, &dir, SimDriver::LockStep);
    let mut states = Vec::new();
    let mut failsafes = Vec::new();
    for line in std::fs::read_to_string(dir.join("events.jsonl"))
        .unwrap()
        .lines()
    {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        if v["kind"] == "failsafe" {
            failsafes.push(v.clone());
        }
        if v["kind"] == "state" && v["t_s"].as_f64().unwrap() > 19.0 {
            states.push((
                v["t_s"].as_f64().unwrap(),
                v["to"].as_str().unwrap().to_owned(),
            ));
        }
    }
    let csv = std::fs::read_to_string(dir.join("ticks.csv")).unwrap();
    let last: Vec<f64> = csv
        .lines()
        .rev()
        .take(3)
        .map(|l| l.split(',').nth(11).unwrap().parse().unwrap())
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    (states, last.into_iter().rev().collect(), failsafes)
}

/// The one `link_failing` failsafe of cf2 in `fs` (its handover to the onboard commander),
/// checked for its fields; returns what the others did.
fn link_lost_response(fs: &[serde_json::Value]) -> String {
    for f in fs {
        println!("{f}");
    }
    let lost: Vec<_> = fs.iter().filter(|f| f["cause"] == "link_failing").collect();
    assert_eq!(lost.len(), 1, "one link_failing failsafe: {fs:?}");
    let f = lost[0];
    assert_eq!(f["uav"], "cf2");
    assert_eq!(f["unit"], "ms");
    assert_eq!(f["response"], "lands_on_its_own");
    assert!(f["value"].as_f64().unwrap() >= 100.0);
    assert!(f["message"]
        .as_str()
        .unwrap()
        .starts_with("link_failing cf2: link failing, no ack for "));
    f["others"].as_str().unwrap().to_owned()
}

#[test]
fn r10_link_lost_action_swarm_lands_everyone_in_the_simulator() {
    let (states, z, fs) = link_cut("swarm");
    println!("swarm: {states:?}, final true z {z:?}");
    assert_eq!(link_lost_response(&fs), "swarm_lands");
    let landing = states.iter().find(|s| s.1 == "landing").expect("lands");
    assert!(landing.0 - 20.0 <= 0.3, "landing at {}", landing.0);
    assert!(z[0] < 0.1 && z[2] < 0.1, "cf1 and cf3 landed: {z:?}");
}

#[test]
fn r10_link_lost_action_uav_keeps_the_others_flying_in_the_simulator() {
    let (states, z, fs) = link_cut("uav");
    println!("uav: {states:?}, final true z {z:?}");
    assert_eq!(link_lost_response(&fs), "others_keep_flying");
    assert!(states.is_empty(), "no state change: {states:?}");
    assert!(
        z[0] > 0.6 && z[2] > 0.6,
        "cf1 and cf3 still at altitude: {z:?}"
    );
    assert!(z[1] < 0.1, "cf2's firmware cut its motors: {z:?}");
}

#[test]
fn r10_a_live_run_through_the_real_threads_replays_exactly() {
    use flockd::mission::OperatorCommand;
    use flockd::runtime::emulated::{emulated_dongles, StandingMocap};
    use flockd::runtime::{Daemon, DaemonOptions};
    use std::sync::Arc;

    let mut c = Config::load(root().join("config/lab.yaml")).unwrap();
    c.mission.script.clear();
    let dir = tmp("live");
    let clock = flocktime::SystemClock::new();
    let opts = DaemonOptions {
        record_dir: Some(dir.clone()),
        config_text: Some(std::fs::read_to_string(root().join("config/lab.yaml")).unwrap()),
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
    std::thread::sleep(std::time::Duration::from_millis(1200));
    op.command(OperatorCommand::Quit);
    let t = std::time::Instant::now();
    while !op.exit_requested() && t.elapsed() < std::time::Duration::from_secs(10) {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let dropped = handle
        .counters()
        .records_dropped
        .load(std::sync::atomic::Ordering::Relaxed);
    let report = handle.shutdown();
    println!("{report:?}, {dropped} records dropped");
    assert_eq!(dropped, 0, "the recorder kept up");
    let rep = flockd::replay::replay(&dir).unwrap();
    println!("{rep:?}");
    assert!(rep.exact(), "{rep:?}");
    assert!(rep.ticks > 200 && rep.batches == rep.ticks);
    let events = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    assert!(events.contains("taking_off"), "it took off: {events}");
    // Issue 13: the live summary carries the mocap counters.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    println!("live summary mocap: {}", summary["mocap"]);
    assert!(summary["mocap"]["frames_accepted"].as_u64().unwrap() > 200);
    assert!(summary["mocap"]["receiver"]["bad_sender"].is_u64());
    let _ = std::fs::remove_dir_all(&dir);
}
