//! Issue 15 item 1: a simulator run with `recording.mcap: true` writes `run.mcap`; the PyPI `mcap`
//! package (an independent reader, in `target/pyenv` from `tests/dev/pyenv.sh`) finds every
//! channel with Foxglove's schema names where one fits and the message counts the run folder's
//! other files imply. Skipped, saying so, without that venv.

use std::process::Command;

#[test]
fn r15_run_mcap_has_every_channel_with_the_right_counts() {
    let root = super::dev_python::root();
    let Some(python) = super::dev_python::python() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("flockd-r15-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // config/sim.yaml (mcap: true), 12 s, the Vicon stopping at 8 s: a failsafe in the record.
    let text = std::fs::read_to_string(root.join("config/sim.yaml"))
        .unwrap()
        .replace("duration_s: 30", "duration_s: 12")
        + "  faults:\n    - { at_s: 8, kind: mocap-stop }\n";
    assert!(text.contains("mcap: true"));
    let cfg = dir.join("sim.yaml");
    std::fs::write(&cfg, text).unwrap();
    let run = dir.join("run");
    let out = Command::new(env!("CARGO_BIN_EXE_flockd"))
        .arg("sim")
        .arg(&cfg)
        .arg("--out")
        .arg(&run)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read = Command::new(&python)
        .arg(root.join("tests/dev/mcap_read.py"))
        .arg(&run)
        .output()
        .unwrap();
    assert!(
        read.status.success(),
        "{}",
        String::from_utf8_lossy(&read.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    println!("{}", serde_json::to_string_pretty(&v).unwrap());
    let ch = &v["channels"];
    let count = |topic: &str| ch[topic]["messages"].as_u64().unwrap_or(0);
    let ticks = v["ticks_from_zero"].as_u64().unwrap();
    assert!(ticks > 2000, "{ticks} ticks");
    for (topic, schema) in [
        ("/tf", "foxglove.FrameTransforms"),
        ("/truth/tf", "foxglove.FrameTransforms"),
        ("/scene", "foxglove.SceneUpdate"),
        ("/log", "foxglove.Log"),
        ("/setpoints", "flockd.Setpoints"),
        ("/trust", "flockd.Trust"),
        ("/mission", "flockd.MissionState"),
        ("/links", "flockd.Links"),
        ("/mocap", "flockd.MocapCounters"),
        ("/events", "flockd.Event"),
        ("/firmware_log", "flockd.FirmwareLog"),
    ] {
        assert_eq!(ch[topic]["schema"], schema, "{topic}");
        assert_eq!(ch[topic]["encoding"], "json", "{topic}");
    }
    // Every tick from the mission start: true poses, setpoints, trust.
    for topic in ["/truth/tf", "/setpoints", "/trust"] {
        assert_eq!(count(topic), ticks, "{topic}");
    }
    // Measured poses at the mocap rate (the simulated Vicon's 100 Hz) until it stops at 8 s.
    let tf = &ch["/tf"]["span_s"];
    let (t0, t1) = (tf[0].as_f64().unwrap(), tf[1].as_f64().unwrap());
    let rate = (count("/tf") - 1) as f64 / (t1 - t0);
    assert!((t1 - 8.0).abs() < 0.2, "poses until the Vicon stops: {t1}");
    assert!((rate - 100.0).abs() < 5.0, "/tf at {rate} Hz");
    // 10 Hz at the 200 Hz loop: every 20th tick.
    for topic in ["/links", "/mocap", "/scene"] {
        assert_eq!(count(topic), ticks.div_ceil(20), "{topic}");
    }
    assert_eq!(count("/events"), v["events"].as_u64().unwrap());
    let failsafes = v["failsafes"].as_u64().unwrap();
    assert!(failsafes >= 3, "the stopped Vicon is in the record");
    // A state change from the mission start on is a /mission message and an INFO log line;
    // each failsafe a WARNING line.
    let states = count("/mission");
    assert!(states >= 4 && states <= v["state_events"].as_u64().unwrap());
    assert_eq!(count("/log"), states + failsafes);
    // Issue 15 item 5: sim.yaml's `height` topic (stateEstimate.z, pm.vbat at 50 Hz) from each of
    // the three Crazyflies: every CSV row from the mission start is a /firmware_log message.
    let fw = count("/firmware_log");
    assert_eq!(fw, v["firmware_log_rows_from_zero"].as_u64().unwrap());
    let fw_span = &ch["/firmware_log"]["span_s"];
    let fw_rate = fw as f64 / (fw_span[1].as_f64().unwrap() - fw_span[0].as_f64().unwrap()) / 3.0;
    assert!((fw_rate - 50.0).abs() < 2.0, "{fw_rate} Hz per UAV");
    let last = &v["last_firmware_log"];
    assert_eq!(last["topic"], "height");
    let z = last["values"]["stateEstimate"]["z"].as_f64().unwrap();
    let vbat = last["values"]["pm"]["vbat"].as_f64().unwrap();
    // The swarm landed after the Vicon stopped: on the floor at the end, near 0.7 m before.
    assert!(z.abs() < 0.05 && (3.0..4.3).contains(&vbat), "{last}");
    let csv = std::fs::read_to_string(run.join("firmware_log/cf1.height.csv")).unwrap();
    assert!(csv.starts_with("t_s,fw_time_ms,stateEstimate.z,pm.vbat\n"));
    let z_max = csv
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').nth(2)?.parse::<f64>().ok())
        .fold(f64::MIN, f64::max);
    assert!((z_max - 0.7).abs() < 0.1, "cf1 flew at {z_max} m");
    let span = v["span_s"].as_array().unwrap();
    assert!(span[0].as_f64().unwrap() >= 0.0 && span[1].as_f64().unwrap() > 11.0);
    let _ = std::fs::remove_dir_all(&dir);
}
