//! Issue 15 item 5: `firmware_logging` (as Crazyswarm2's) — topics checked against each emulated
//! Crazyflie's log TOC at connect (a missing name or an oversized block is refused in words and
//! the other topics still run), samples in `firmware_log/<robot>.<topic>.csv`; rates and the
//! downlink budget refused by `flockd check`; a Crazyswarm2 file's `all`/type/robot layers merged
//! per topic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flockd-fwlog-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn flockd(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flockd"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap()
}

/// config/sim.yaml with its `firmware_logging` section replaced by `section`.
fn sim_yaml_with(section: &str) -> String {
    let text = std::fs::read_to_string(root().join("config/sim.yaml")).unwrap();
    let start = text.find("firmware_logging:").unwrap();
    let end = start + text[start..].find("\nmocap:").unwrap();
    format!("{}{section}\n{}", &text[..start], &text[end..])
}

fn check(path: &Path) -> Output {
    flockd(&["check".as_ref(), path.as_os_str()])
}

#[test]
fn r15_a_missing_variable_or_an_oversized_block_is_refused_and_the_rest_still_logs() {
    let dir = tmp("refused");
    let text = sim_yaml_with(
        "firmware_logging:
  custom_topics:
    height: { frequency: 25, vars: [stateEstimate.z] }
    ghost: { frequency: 1, vars: [pm.vbat, pm.notAVariable] }
    wide: { frequency: 1, vars: [stateEstimate.x, stateEstimate.y, stateEstimate.z, stateEstimate.vx, stateEstimate.vy, stateEstimate.vz, stateEstimate.roll] }",
    )
    .replace("duration_s: 30", "duration_s: 7");
    let cfg = dir.join("sim.yaml");
    std::fs::write(&cfg, text).unwrap();
    let run = dir.join("run");
    let out = flockd(&[
        "sim".as_ref(),
        cfg.as_os_str(),
        "--out".as_ref(),
        run.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let events = std::fs::read_to_string(run.join("events.jsonl")).unwrap();
    let refused: Vec<serde_json::Value> = events
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|e| e["kind"] == "firmware_log_refused")
        .collect();
    assert_eq!(refused.len(), 6, "two topics on three Crazyflies: {events}");
    let text_of = |topic: &str| {
        refused
            .iter()
            .find(|e| e["topic"] == topic && e["uav"] == "cf1")
            .and_then(|e| e["message"].as_str().map(str::to_owned))
            .unwrap()
    };
    let ghost = text_of("ghost");
    assert!(
        ghost.contains("cf1: firmware_logging topic `ghost` not started: `pm.notAVariable` is not in this Crazyflie's log TOC"),
        "{ghost}"
    );
    let wide = text_of("wide");
    assert!(
        wide.contains(
            "its variables take 28 bytes, a log packet carries 26: split it into two topics"
        ),
        "{wide}"
    );
    let started = events.matches("\"kind\":\"firmware_log_started\"").count();
    assert_eq!(started, 3, "height on each Crazyflie");
    let logs = run.join("firmware_log");
    let mut files: Vec<String> = std::fs::read_dir(&logs)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        ["cf1.height.csv", "cf2.height.csv", "cf3.height.csv"]
    );
    let rows = std::fs::read_to_string(logs.join("cf2.height.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    // 7 s + the ~0.8 s of warm-up after connect, at 25 Hz.
    assert!((185..=200).contains(&rows), "{rows} rows");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["firmware_log_rows"]["cf2"]["height"], rows as u64);
    assert_eq!(summary["firmware_log_rows"]["cf2"]["ghost"], 0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn r15_rates_the_firmware_cannot_run_and_an_overfull_downlink_are_refused_by_check() {
    let dir = tmp("check");
    let cases = [
        (
            "firmware_logging:\n  custom_topics:\n    t: { frequency: 30, vars: [pm.vbat] }",
            "firmware_logging.custom_topics.t.frequency: 30 Hz is not a rate the firmware can log at",
        ),
        (
            "firmware_logging:\n  custom_topics:\n    a: { frequency: 50, vars: [pm.vbat] }\n    b: { frequency: 50, vars: [stateEstimate.z] }",
            "robots.cf1.firmware_logging: needs 110 log packets/s (10 Hz of flockd's telemetry + the topics) but the Crazyflie is polled only 100 times/s (radio.setpoint_rate_hz)",
        ),
        (
            "firmware_logging:\n  custom_topics:\n    t: { frequency: 10, vars: [pm.vbat], rate: 3 }",
            "unknown field `rate`",
        ),
    ];
    for (k, (section, want)) in cases.iter().enumerate() {
        let cfg = dir.join(format!("c{k}.yaml"));
        std::fs::write(&cfg, sim_yaml_with(section)).unwrap();
        let out = check(&cfg);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(want),
            "{section}\n→ {err}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn r15_a_crazyswarm2_files_logging_layers_merge_per_topic() {
    let dir = tmp("cs2");
    let cf = std::fs::read_to_string(root().join("fixtures/config/crazyflies/crazyflies.yaml"))
        .unwrap()
        .replace(
            "  firmware_logging:\n    enabled: true\n",
            "  firmware_logging:
    enabled: true
    default_topics:
      pose: { frequency: 10 }
    custom_topics:
      power: { frequency: 2, vars: [pm.vbat] }
      height: { frequency: 10, vars: [stateEstimate.z] }
",
        )
        .replace(
            "    role: follower ",
            "    firmware_logging:
      custom_topics:
        power: { frequency: 5, vars: [pm.vbat, pm.state] }
    role: follower ",
        );
    assert!(cf.contains("power: { frequency: 5"));
    std::fs::create_dir_all(dir.join("crazyflies")).unwrap();
    std::fs::create_dir_all(dir.join("ok")).unwrap();
    std::fs::write(dir.join("crazyflies/crazyflies.yaml"), cf).unwrap();
    let flockd_cfg =
        std::fs::read_to_string(root().join("fixtures/config/ok/robots-from-crazyswarm.yaml"))
            .unwrap();
    let cfg = dir.join("ok/from-cs2.yaml");
    std::fs::write(&cfg, flockd_cfg).unwrap();
    let out = check(&cfg);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("logs from cf1 (firmware_logging, 22 log packets/s with flockd's telemetry): power at 2 Hz (pm.vbat); height at 10 Hz (stateEstimate.z)"),
        "{text}"
    );
    assert!(
        text.contains("logs from cf3 (firmware_logging, 25 log packets/s with flockd's telemetry): power at 5 Hz (pm.vbat, pm.state); height at 10 Hz (stateEstimate.z)"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
