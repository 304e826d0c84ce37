//! Issue 15 item 2: `flockd sim --realtime --foxglove 127.0.0.1:0` serves the live view; an
//! independent Foxglove WebSocket client (PyPI `websockets`, in `target/pyenv` from
//! `tests/dev/pyenv.sh`) sees every channel advertised, subscribes to `/tf` and receives the poses
//! at the mocap rate (the simulated Vicon's 100 Hz; ≥ 80 Hz on a loaded machine). Skipped, saying
//! so, without that venv.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

#[test]
fn r15_a_foxglove_client_receives_poses_at_the_mocap_rate() {
    let root = super::dev_python::root();
    let Some(python) = super::dev_python::python() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("flockd-r15-live-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root.join("config/sim.yaml"))
        .unwrap()
        .replace("duration_s: 30", "duration_s: 10");
    let cfg = dir.join("sim.yaml");
    std::fs::write(&cfg, text).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_flockd"))
        .arg("sim")
        .arg(&cfg)
        .args([
            "--realtime",
            "--headless",
            "--foxglove",
            "127.0.0.1:0",
            "--out",
        ])
        .arg(dir.join("run"))
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The daemon binds port 0 and logs the address it got.
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let addr = loop {
        let line = lines
            .next()
            .expect("the daemon logs its live-view address")
            .unwrap();
        if let Some(at) = line.find("ws://") {
            let rest = &line[at + 5..];
            break rest.split_whitespace().next().unwrap().to_owned();
        }
    };
    // Keep draining stderr so the daemon never blocks on a full pipe.
    let drain = std::thread::spawn(move || for _ in lines {});
    // The independent client on `topic` for `secs` seconds: its JSON summary.
    let client = |topic: &str, secs: &str| -> serde_json::Value {
        let out = Command::new(&python)
            .arg(root.join("tests/dev/foxglove_client.py"))
            .args([addr.as_str(), topic, secs])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        println!("{v}");
        v
    };
    let v = client("/tf", "2");
    assert_eq!(v["server"], "flockd");
    assert_eq!(v["schema"], "foxglove.FrameTransforms");
    for t in [
        "/tf",
        "/scene",
        "/setpoints",
        "/trust",
        "/log",
        "/events",
        "/firmware_log",
    ] {
        assert!(
            v["topics"].as_array().unwrap().iter().any(|x| x == t),
            "{t}"
        );
    }
    // One message per control tick that took a new frame: 100 Hz idle; on a loaded machine two
    // frames can land in one tick (the newest is used), so a little less (93.7 Hz seen in CI).
    let rate = v["rate_hz_log_time"].as_f64().unwrap();
    assert!((80.0..=105.0).contains(&rate), "poses at {rate} Hz");
    assert!(v["messages"].as_u64().unwrap() >= 150);
    assert_eq!(v["last"]["transforms"].as_array().unwrap().len(), 3);
    // sim.yaml's `height` firmware_logging topic, live: 3 Crazyflies at 50 Hz each.
    let v = client("/firmware_log", "1");
    assert_eq!(v["schema"], "flockd.FirmwareLog");
    let rate = v["rate_hz_log_time"].as_f64().unwrap();
    assert!((120.0..=165.0).contains(&rate), "firmware_log at {rate} Hz");
    assert_eq!(v["last"]["topic"], "height");
    assert!(v["last"]["values"]["stateEstimate"]["z"].as_f64().is_some());
    assert!(child.wait().unwrap().success());
    drain.join().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
