//! Issue 16 item 2: `flockd check --plan` on a 7×7 swarm that does not fit its one undeclared
//! dongle proposes the fewest Crazyradio 2.0 dongles (inline mode) that carry it, a channel per
//! dongle and an address per Crazyflie (E7E7E7E7XX, Crazyswarm's convention), and writes the
//! planned config, which `flockd check` accepts.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A 7×7 grid, 0.6 m apart, grid-neighbour edges, corners and centre pinned, all on dongle 0.
pub fn grid49() -> String {
    let mut s = String::from("robots:\n");
    for i in 0..49 {
        let (r, c) = (i / 7, i % 7);
        let (x, y) = ((c as f64 - 3.0) * 0.6, (r as f64 - 3.0) * 0.6);
        s.push_str(&format!(
            "  cf{}: {{ uri: radio://0/80/2M/E7E7E7E7{:02X}, offset_m: [{x:.1}, {y:.1}, 0.0] }}\n",
            i + 1,
            i + 1
        ));
    }
    s.push_str("mocap:\n  kind: sim\n  flight_volume: { min_m: [-3.0, -3.0, 0.0], max_m: [3.0, 3.0, 2.0] }\ngraph:\n  edges:\n");
    for i in 0..49 {
        if i % 7 < 6 {
            s.push_str(&format!("    - [cf{}, cf{}]\n", i + 1, i + 2));
        }
        if i / 7 < 6 {
            s.push_str(&format!("    - [cf{}, cf{}]\n", i + 1, i + 8));
        }
    }
    s.push_str(
        "  pinning: { cf1: 1, cf7: 1, cf25: 1, cf43: 1, cf49: 1 }\n  leader_m: [0.0, 0.0, 0.7]\n",
    );
    s.push_str("scenario:\n  seed: 7\n  duration_s: 35\n");
    s
}

fn flockd(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flockd"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap()
}

fn check(path: &Path, extra: &[&str]) -> Output {
    let mut args: Vec<&std::ffi::OsStr> = vec!["check".as_ref(), path.as_os_str()];
    args.extend(extra.iter().map(|a| std::ffi::OsStr::new(*a)));
    flockd(&args)
}

#[test]
fn r16_check_plan_proposes_dongles_channels_and_addresses_that_validate() {
    let dir: PathBuf = std::env::temp_dir().join(format!("flockd-r16-plan-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("grid49.yaml");
    std::fs::write(&cfg, grid49()).unwrap();
    let before = check(&cfg, &[]);
    assert!(
        !before.status.success(),
        "49 UAVs on one dongle must not fit"
    );
    assert!(String::from_utf8_lossy(&before.stderr).contains("radio budget exceeded: 49 UAVs"));
    let planned = dir.join("planned.yaml");
    let out = check(&cfg, &["--plan", "--out", planned.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{text}");
    assert!(
        text.contains("radio plan: 49 UAVs at 100 Hz setpoints, poses packed-broadcast at 100 Hz: 9 × Crazyradio 2.0 (inline mode) (6/5/6/5/6/5/6/5/5 UAVs each)"),
        "{text}"
    );
    assert!(text.contains("it validates"), "{text}");
    let ok = check(&planned, &[]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    // One channel per dongle, every address unique, every URI on its dongle's channel.
    let c = flockd::config::Config::load(&planned).unwrap();
    let mut per_dongle: std::collections::BTreeMap<String, std::collections::BTreeSet<u8>> =
        Default::default();
    let mut ids = std::collections::BTreeSet::new();
    for r in &c.robots {
        let radio::uri::Uri::Radio(u) = &r.uri else {
            panic!("{}", r.name)
        };
        per_dongle
            .entry(u.dongle.to_string())
            .or_default()
            .insert(u.channel.get());
        assert!(ids.insert(u.address.cf_id()), "{} reuses an id", r.name);
    }
    assert_eq!(per_dongle.len(), 9);
    let channels: std::collections::BTreeSet<u8> = per_dongle
        .values()
        .map(|s| *s.iter().next().unwrap())
        .collect();
    assert!(per_dongle.values().all(|s| s.len() == 1));
    assert_eq!(channels.len(), 9, "a channel per dongle");
    // A slower kind: 49 PAs at 100 Hz would need more than a channel each; at 20 Hz they fit.
    let pa = check(&cfg, &["--plan", "--kind", "pa-99.55"]);
    assert!(!pa.status.success());
    let why = String::from_utf8_lossy(&pa.stderr);
    assert!(
        why.contains("49 UAVs need more than 21 Crazyradio PA (firmware 99.55) dongles"),
        "{why}"
    );
    let slow = dir.join("slow.yaml");
    std::fs::write(
        &slow,
        grid49()
            + "radio: { setpoint_rate_hz: 20, pose_rate_hz: 20 }\ncontroller: { rate_hz: 100 }\n",
    )
    .unwrap();
    let pa = check(
        &slow,
        &[
            "--plan",
            "--kind",
            "pa-99.55",
            "--out",
            dir.join("slow-planned.yaml").to_str().unwrap(),
        ],
    );
    let text = String::from_utf8_lossy(&pa.stdout);
    assert!(
        pa.status.success()
            && text.contains("× Crazyradio PA (firmware 99.55)")
            && text.contains("it validates"),
        "{text}{}",
        String::from_utf8_lossy(&pa.stderr)
    );
    let bad = check(&cfg, &["--plan", "--kind", "cr3"]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown dongle kind `cr3`"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 16's first acceptance point in the simulator (shortened to 12 s here; the full 35 s run
/// and its wall time are in BENCHMARKS.md): config/grid-49.yaml, as `check --plan` wrote it.
#[test]
fn r16_the_planned_49_uav_grid_flies_in_the_simulator() {
    let root = super::dev_python::root();
    let Some(python) = super::dev_python::python() else {
        return;
    };
    let dir: PathBuf = std::env::temp_dir().join(format!("flockd-r16-grid-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root.join("config/grid-49.yaml"))
        .unwrap()
        .replace("duration_s: 35", "duration_s: 12");
    assert!(text.contains("duration_s: 12"));
    let cfg = dir.join("grid.yaml");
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
    let check = Command::new(&python)
        .arg(root.join("tests/dev/swarm_check.py"))
        .arg(&run)
        .arg("7")
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&check.stdout).unwrap();
    println!("{v}");
    assert_eq!(v["took_off"], 49);
    assert!(v["median_slot_err_m"].as_f64().unwrap() < 0.05, "{v}");
    assert!(v["closest_pair_m"].as_f64().unwrap() > 0.25, "{v}");
    assert!(v["mean_link_quality"].as_f64().unwrap() >= 0.9, "{v}");
    let _ = std::fs::remove_dir_all(&dir);
}
