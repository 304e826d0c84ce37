//! Issue 15 item 3 (built with `--features zenoh`; `.ci/run` lints it, the default build has no
//! Zenoh): `flockd run` against `flockd world` with `zenoh: {listen: [tcp/127.0.0.1:PORT]}`;
//! an independent client (PyPI `eclipse-zenoh` 1.10.2, `tests/dev/pyenv.sh zenoh`) receives
//! `cf*/pose` at the configured 50 Hz and `cf*/status`, `all/status` at 5 Hz, is refused
//! `all/takeoff` (`zenoh.commands: safety`, the default) with the reason, and lands the swarm
//! with an `all/land` query. Skipped, saying so, without that venv or its zenoh module.
#![cfg(feature = "zenoh")]

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

#[test]
fn r15_zenoh_publishes_poses_and_a_land_query_lands_the_swarm() {
    let root = super::dev_python::root();
    let Some(python) = super::dev_python::python() else {
        return;
    };
    let has_zenoh = Command::new(&python)
        .args(["-c", "import zenoh"])
        .status()
        .is_ok_and(|s| s.success());
    if !has_zenoh {
        println!("skipped: no eclipse-zenoh in the venv (run tests/dev/pyenv.sh zenoh)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("flockd-r15-zenoh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A port for the daemon's Vicon receiver: bound here (port 0), then released for it.
    let vicon = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let mut world = Command::new(env!("CARGO_BIN_EXE_flockd"))
        .arg("world")
        .arg(root.join("config/world.yaml"))
        .args(["--port", "0", "--seconds", "150", "--vicon-dest"])
        .arg(vicon.to_string())
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // `cf1: udp://127.0.0.1:PORT` per Crazyflie, then the fake Vicon line.
    let mut lines = BufReader::new(world.stdout.take().unwrap()).lines();
    let mut text = std::fs::read_to_string(root.join("config/world.yaml")).unwrap();
    loop {
        let line = lines
            .next()
            .expect("the world prints its addresses")
            .unwrap();
        if line.starts_with("fake Vicon") {
            break;
        }
        if let Some((name, uri)) = line.split_once(": udp://") {
            let k: u16 = name.trim_start_matches("cf").parse().unwrap();
            let fixed = format!("uri: udp://127.0.0.1:{}", 19849 + k);
            text = text.replace(&fixed, &format!("uri: udp://{uri}"));
        }
    }
    let drain = std::thread::spawn(move || for _ in lines {});
    let text = text
        .replace("bind: 127.0.0.1:51001", &format!("bind: {vicon}"))
        .replace("out_dir: runs", &format!("out_dir: {}", dir.display()));
    // Zenoh on loopback only, a port bound here (port 0) and released for the daemon.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let text = format!(
        "{text}\nzenoh:\n  listen: [{endpoint}]\n  pose_rate_hz: 50\n  status_rate_hz: 5\n"
    );
    let cfg = dir.join("world.yaml");
    std::fs::write(&cfg, text).unwrap();
    let sock = dir.join("flockd.sock");
    let mut child = Command::new(env!("CARGO_BIN_EXE_flockd"))
        .arg("run")
        .arg(&cfg)
        .args(["--headless", "--no-script", "--socket"])
        .arg(&sock)
        .arg("--record-dir")
        .arg(dir.join("run"))
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t = std::time::Instant::now();
    while !sock.exists() {
        assert!(
            t.elapsed() < std::time::Duration::from_secs(20),
            "no socket"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let out = Command::new(&python)
        .arg(root.join("tests/dev/zenoh_flight.py"))
        .arg(&sock)
        .arg(&endpoint)
        .arg("2")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        let _ = child.kill();
        let _ = world.kill();
        panic!("{stderr}");
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    println!("{v}");
    for uav in ["cf1", "cf2", "cf3"] {
        let r = v["rate_hz"][format!("{uav}/pose")].as_f64().unwrap();
        assert!((40.0..=52.0).contains(&r), "{uav}/pose at {r} Hz");
        let s = v["rate_hz"][format!("{uav}/status")].as_f64().unwrap();
        assert!((4.0..=5.5).contains(&s), "{uav}/status at {s} Hz");
    }
    assert!(v["rate_hz"]["all/status"].as_f64().is_some());
    let pose = &v["pose_cf1"];
    assert_eq!(pose["header"]["frame_id"], "world");
    assert!(
        (pose["pose"]["position"]["z"].as_f64().unwrap() - 0.7).abs() < 0.1,
        "{pose}"
    );
    assert_eq!(v["encoding"], "application/json");
    let t = &v["takeoff_reply"][0];
    assert_eq!(t["ok"], false);
    assert!(
        t["error"]
            .as_str()
            .unwrap()
            .contains("takeoff over Zenoh is off (zenoh.commands: safety)"),
        "{t}"
    );
    let wild = v["wildcard_replies"].as_array().unwrap();
    assert!(wild.len() >= 7, "{wild:?}");
    for r in wild {
        let status = r.get("status").is_some();
        assert!(
            status
                || r["error"]
                    .as_str()
                    .unwrap()
                    .contains("must name its key exactly"),
            "{r}"
        );
    }
    assert_eq!(v["state_after_wildcard"], "consensus", "nothing ran");
    assert_eq!(v["land_reply"][0]["ok"], true, "{}", v["land_reply"]);
    assert_eq!(v["final"]["state"], "idle", "landed: {}", v["final"]);
    for u in v["final"]["uavs"].as_array().unwrap() {
        assert!(u["pos_m"][2].as_f64().unwrap() < 0.1, "on the ground: {u}");
    }
    // Quit through the control socket (the script ended with the swarm down).
    let _ = Command::new(env!("CARGO_BIN_EXE_flockd"))
        .args(["ctl", "quit", "--socket"])
        .arg(&sock)
        .output();
    let st = child.wait().unwrap();
    assert!(st.success(), "{st:?}");
    let _ = world.kill();
    let _ = world.wait();
    drain.join().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
