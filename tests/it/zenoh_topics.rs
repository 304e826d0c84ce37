//! Issue 15 item 3 (built with `--features zenoh`; `.ci/run` lints it, the default build has no
//! Zenoh): `flockd run` against `flockd world` with `zenoh: {listen: [tcp/127.0.0.1:PORT]}`;
//! an independent client (PyPI `eclipse-zenoh` 1.10.2, `tests/dev/pyenv.sh zenoh`) receives
//! `cf*/pose` at the configured 50 Hz and `cf*/status`, `all/status` at 5 Hz, is refused
//! `all/takeoff` (`zenoh.commands: safety`, the default) with the reason, and lands the swarm
//! with an `all/land` query. Skipped, saying so, without that venv or its zenoh module.
#![cfg(feature = "zenoh")]

use std::process::Command;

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
    // Zenoh on loopback only, a port bound here (port 0) and released for the daemon.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut live = super::live_world::start(
        "r15-zenoh",
        &format!("\nzenoh:\n  listen: [{endpoint}]\n  pose_rate_hz: 50\n  status_rate_hz: 5\n"),
    );
    let out = Command::new(&python)
        .arg(root.join("tests/dev/zenoh_flight.py"))
        .arg(&live.sock)
        .arg(&endpoint)
        .arg("2")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        live.fail(&stderr);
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
        .arg(&live.sock)
        .output();
    let st = live.finish();
    assert!(st.success(), "{st:?}");
}
