//! Issue 15 item 4: the Python API (`python/`, installed into `target/pyenv` by
//! `tests/dev/pyenv.sh`) flies `flockd run --no-script` against `flockd world` (two processes
//! over loopback: the world on ephemeral ports, its fake Vicon sending to a port this test bound
//! and released) through the control socket's JSON-lines protocol:
//! take off, consensus, a go-to outside the flight volume (refused with the reason), a go-to of
//! cf1 0.3 m up (flown: it gets there, the others stay), cf2 landed alone (the swarm flies on),
//! land, quit. Skipped, saying so, without that venv.

use std::process::Command;

#[test]
fn r15_the_python_api_flies_the_live_daemon() {
    let root = super::dev_python::root();
    let Some(python) = super::dev_python::python() else {
        return;
    };
    let mut live = super::live_world::start("r15-api", "");
    let out = Command::new(&python)
        .arg(root.join("tests/dev/api_flight.py"))
        .arg(&live.sock)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        live.fail(&stderr);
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
    let st = live.finish();
    assert!(st.success(), "{st:?}");
}
