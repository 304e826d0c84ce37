//! Issue 15 item 4: the Python API (`python/`, installed into `target/pyenv` by
//! `tests/dev/pyenv.sh`) flies `flockd run --no-script` against `flockd world` (two processes
//! over loopback: the world on ephemeral ports, its fake Vicon sending to a port this test bound
//! and released) through the control socket's JSON-lines protocol:
//! take off, consensus, a go-to outside the flight volume (refused with the reason), a go-to of
//! cf1 0.3 m up (flown: it gets there, the others stay), cf2 landed alone (the swarm flies on),
//! land, quit. Skipped, saying so, without that venv.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

#[test]
fn r15_the_python_api_flies_the_live_daemon() {
    let root = super::dev_python::root();
    let Some(python) = super::dev_python::python() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("flockd-r15-api-{}", std::process::id()));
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
        .arg(root.join("tests/dev/api_flight.py"))
        .arg(&sock)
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
    assert!(
        v["updates"].as_u64().unwrap() >= 20,
        "status stream at 10 Hz"
    );
    assert!(v["max_slot_err_m_last"].as_f64().unwrap() < 0.1);
    for z in v["z_m"].as_array().unwrap() {
        assert!((z.as_f64().unwrap() - 0.7).abs() < 0.1, "in the air: {z}");
    }
    assert!(v["goto_outside"]
        .as_str()
        .unwrap()
        .contains("inside the flight volume"));
    assert_eq!(v["goto"], "accepted");
    assert_eq!(v["cf1_state_during_goto"], "goto");
    let z = &v["z_after_goto_m"];
    let target = v["goto_target_m"][2].as_f64().unwrap();
    assert!(
        (z["cf1"].as_f64().unwrap() - target).abs() < 0.08,
        "cf1 at {z}, target {target}"
    );
    for other in ["cf2", "cf3"] {
        assert!(
            (z[other].as_f64().unwrap() - 0.7).abs() < 0.08,
            "{other} stays: {z}"
        );
    }
    assert!(v["formation_too_close"]
        .as_str()
        .unwrap()
        .contains("would be 0.10 m apart"));
    let f = &v["cf3_after_formation"];
    assert!(
        (f["pos_m"][1].as_f64().unwrap() + 0.9).abs() < 0.05,
        "cf3 moved: {f}"
    );
    assert!(f["slot_err_m"].as_f64().unwrap() < 0.05, "{f}");
    assert!(v["land_cf9"].as_str().unwrap().contains("no robot `cf9`"));
    assert_eq!(v["land_cf2"], "accepted");
    let after = &v["after_land_cf2"];
    assert_eq!(after["state"], "consensus", "the swarm flies on: {after}");
    assert!(
        after["z_m"]["cf2"].as_f64().unwrap() < 0.15,
        "cf2 landed: {after}"
    );
    assert_eq!(after["uav_states"]["cf2"], "onboard-land");
    assert!(
        after["z_m"]["cf3"].as_f64().unwrap() > 0.6,
        "cf3 flies on: {after}"
    );
    assert_eq!(v["final_state"], "idle");
    // `quit` ends the daemon, which lands first (already on the ground).
    let st = child.wait().unwrap();
    assert!(st.success(), "{st:?}");
    let _ = world.kill();
    let _ = world.wait();
    drain.join().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
