//! End-to-end tests of `flockd check CONFIG`: the shipped configs succeed and print the graph and
//! eig(L+G); a bad config exits non-zero with the key-path message on stderr.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::path::PathBuf;
use std::process::{Command, Output};

fn flockd_check(rel: &str) -> Output {
    check_path(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel))
}

/// `flockd check` on any file (the tests' temporary configs).
fn check_path(path: &std::path::Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flockd"))
        .arg("check")
        .arg(path)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap()
}

fn stdout_of(rel: &str) -> String {
    let out = flockd_check(rel);
    assert!(
        out.status.success(),
        "{rel}: exit {:?}, stderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn check_prints_graph_and_spectrum_for_each_experiment() {
    for (rel, eig) in [
        (
            "config/experiment-1.yaml",
            "eig(L+G): {0.5624, 3.6365, 8.8011}",
        ),
        (
            "config/experiment-2.yaml",
            "eig(L+G): {0.7675, 6.2909, 9.9416}",
        ),
        (
            "config/experiment-3.yaml",
            "eig(L+G): {1.0000, 4.0000, 4.0000}",
        ),
    ] {
        let out = stdout_of(rel);
        assert!(out.contains(eig), "{rel}:\n{out}");
        assert!(out.contains("graph: adjacency a_ij"), "{rel}:\n{out}");
        assert!(
            out.contains("leader x_0: (0.000, 0.000, 0.700) m"),
            "{rel}:\n{out}"
        );
        assert!(out.contains("radio://0/80/2M/E7E7E7E7E1"), "{rel}:\n{out}");
        assert!(out.contains("(-0.500, 0.500, 0.000)"), "{rel}:\n{out}");
        assert!(out.contains("lambda = 1 1/s"), "{rel}:\n{out}");
    }
}

#[test]
fn check_accepts_lab_and_sim_configs() {
    let lab = stdout_of("config/lab.yaml");
    assert!(lab.contains("mocap: vicon-udp on 127.0.0.1:51001"), "{lab}");
    assert!(lab.contains("eig(L+G)"), "{lab}");
    let sim = stdout_of("config/sim.yaml");
    assert!(sim.contains("udp://127.0.0.1:19850"), "{sim}");
    assert!(sim.contains("eig(L+G)"), "{sim}");
}

#[test]
fn r11_check_reports_unicast_poses_on_a_pa_053() {
    let out = stdout_of("fixtures/config/ok/pa-053-unicast-poses.yaml");
    assert!(
        out.contains("dongle 0: crazyradio-pa, firmware 0.53"),
        "{out}"
    );
    let budget = out
        .lines()
        .find(|l| l.contains("budget, dongle 0"))
        .unwrap_or_else(|| panic!("no budget line:\n{out}"));
    assert!(
        budget.contains("Crazyradio PA (firmware 0.53), firmware 0.53"),
        "{budget}"
    );
    assert!(budget.contains("radio budget fits"), "{budget}");
    assert!(
        budget.contains("poses unicast, 50 acked packets/s per UAV"),
        "{budget}"
    );
    assert!(budget.contains("cannot broadcast"), "{budget}");
    // A Crazyradio 2.0 in inline mode broadcasts: no unicast note.
    let lab = stdout_of("config/lab.yaml");
    assert!(lab.contains("firmware 5.4"), "{lab}");
    assert!(!lab.contains("poses unicast"), "{lab}");
    // (An undeclared kind is budgeted as a PA 0.53: r14_an_undeclared_dongle_kind….)
    // A 1M Crazyflie on an inline Crazyradio 2.0: budgeted in legacy mode, and said.
    let ds = stdout_of("fixtures/config/ok/datastream-cr2.yaml");
    assert!(ds.contains("(Crazyradio 2.0 (legacy mode)"), "{ds}");
    assert!(ds.contains("inline mode reaches only 2M"), "{ds}");
}

#[test]
fn check_rejects_a_bad_config_with_the_key_path() {
    let out = flockd_check("fixtures/config/bad/bad-channel.yaml");
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.starts_with("error: config "), "{err}");
    assert!(
        err.contains("is invalid: robots.cf2.uri: channel 130 is out of 0..=125"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}

#[test]
fn check_reports_a_missing_file() {
    let out = flockd_check("config/does-not-exist.yaml");
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    // Not "invalid", and the OS reason once: what is wrong and what to check.
    assert!(
        err.contains("config/does-not-exist.yaml not found (check the path"),
        "{err}"
    );
    assert!(
        !err.contains("invalid") && !err.contains("os error"),
        "{err}"
    );
}

/// Issue 13 ("config input limits"): a 400 KB file of nested brackets is refused at once, a 50 MB
/// key by its size without being read, and a long key inside the limit yields a short error.
#[test]
fn r13_check_refuses_huge_or_deeply_nested_configs_quickly_with_a_short_message() {
    let dir = std::env::temp_dir().join(format!("flockd-r13-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let nested = dir.join("nested.yaml");
    std::fs::write(
        &nested,
        format!("robots: {}{}\n", "[".repeat(200_000), "]".repeat(200_000)),
    )
    .unwrap();
    let t = std::time::Instant::now();
    let e = flockd::config::Config::load(&nested)
        .unwrap_err()
        .to_string();
    println!("{e} ({:?})", t.elapsed());
    assert!(e.contains("nesting depth"), "{e}");
    let big = dir.join("big.yaml");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(50 << 20).unwrap();
    let e = flockd::config::Config::load(&big).unwrap_err().to_string();
    println!("{e}");
    assert!(e.contains("a config may have at most 1048576 bytes"), "{e}");
    let key = dir.join("key.yaml");
    std::fs::write(&key, format!("{}: 1\n", "k".repeat(900 << 10))).unwrap();
    let e = flockd::config::Config::load(&key).unwrap_err().to_string();
    println!("{} bytes: {}", e.len(), &e[..80]);
    assert!(e.len() < 1000, "{} bytes", e.len());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 13: `flockd capture` that records nothing fails and says why (it used to exit 0).
#[test]
fn r13_a_capture_that_records_nothing_is_an_error() {
    let out = std::env::temp_dir().join(format!("flockd-r13-cap-{}.bin", std::process::id()));
    let args = flockd::cmd::capture::CaptureArgs {
        protocol: flockd::cmd::Protocol::Udp,
        bind: "127.0.0.1:0".parse().unwrap(),
        sender: "127.0.0.1".parse().unwrap(),
        server: "127.0.0.1:8801".parse().unwrap(),
        out: out.clone(),
        seconds: Some(0.2),
    };
    let mut text = Vec::new();
    let e = flockd::cmd::capture::run(&args, &mut text).unwrap_err();
    println!("{}{e}", String::from_utf8_lossy(&text));
    assert!(
        e.to_string().starts_with("nothing was captured into"),
        "{e}"
    );
    let _ = std::fs::remove_file(&out);
}

/// Issue 14 item 3: a scripted run that never takes off exits non-zero with the reason, and the
/// smallest config (starts omitted: each under its slot) flies. Also: two Crazyflies may not
/// start at the same place.
#[test]
fn r14_a_sim_that_never_takes_off_fails_with_the_reason() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("flockd-r14-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let minimal = std::fs::read_to_string(root.join("fixtures/config/ok/minimal.yaml")).unwrap();
    let sim = |name: &str, text: &str| {
        let cfg = dir.join(format!("{name}.yaml"));
        std::fs::write(&cfg, text).unwrap();
        Command::new(env!("CARGO_BIN_EXE_flockd"))
            .arg("sim")
            .arg(&cfg)
            .arg("--out")
            .arg(dir.join(name))
            .env("RUST_LOG", "warn")
            .output()
            .unwrap()
    };
    let ok = sim("minimal", &minimal);
    let out = String::from_utf8_lossy(&ok.stdout);
    assert!(
        ok.status.success() && out.contains("final state consensus"),
        "{out}"
    );
    // cf1 exactly at the origin, no noise: its pose is six exact zeros, Tracker's "not tracked".
    let origin = minimal.replace("offset_m: [-0.5, 0.5, 0]", "offset_m: [0, 0, 0]");
    let bad = sim("origin", &origin);
    let err = String::from_utf8_lossy(&bad.stderr);
    println!("{err}");
    assert!(!bad.status.success());
    assert!(
        err.contains("never took off")
            && err.contains("cf1 (cf1): reported occluded in every frame"),
        "{err}"
    );
    let same = minimal
        .replace(
            "offset_m: [-0.5, 0.5, 0] }",
            "offset_m: [-0.5, 0.5, 0], initial_position_m: [0, 0, 0] }",
        )
        .replace(
            "offset_m: [0.5, 0.5, 0] }",
            "offset_m: [0.5, 0.5, 0], initial_position_m: [0.1, 0, 0] }",
        );
    let cfg = dir.join("same.yaml");
    std::fs::write(&cfg, same).unwrap();
    let o = check_path(&cfg);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("robots.cf2.initial_position_m: starts 0.100 m from cf1's start"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 14 item 4: a dongle whose kind is not declared is budgeted as the slowest (a PA 0.53);
/// over that, `check` exits non-zero and says to declare the kind (it printed OK before).
#[test]
fn r14_an_undeclared_dongle_kind_over_the_worst_case_budget_is_refused() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let minimal = std::fs::read_to_string(root.join("fixtures/config/ok/minimal.yaml")).unwrap();
    let cut = minimal.find("\nradio:").unwrap() + 1;
    let dir = std::env::temp_dir().join(format!("flockd-r14b-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("undeclared.yaml");
    std::fs::write(&cfg, &minimal[..cut]).unwrap();
    let o = check_path(&cfg);
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!o.status.success());
    assert!(
        err.contains("radio budget exceeded")
            && err.contains("its kind is not declared, so the slowest, a Crazyradio PA (firmware 0.53), is assumed"),
        "{err}"
    );
}

/// Issue 14 item 4: `check` lists what it will set on each Crazyflie at connect (imported from
/// crazyflies.yaml, configured, and flockd's own estimator choice), and labels a bound that is
/// larger than the flight volume as uninformative.
#[test]
fn r14_check_lists_the_firmware_parameters_and_labels_uninformative_bounds() {
    let out = stdout_of("fixtures/config/ok/robots-from-crazyswarm.yaml");
    assert!(
        out.contains("sets on cf3 at connect: stabilizer.estimator = 2, stabilizer.controller = 1, kalman.pNAcc_xy = 1"),
        "{out}"
    );
    assert!(
        out.contains("slot error <= 140.6709 m (uninformative: larger than the flight volume's"),
        "{out}"
    );
    let e3 = stdout_of("config/experiment-3.yaml");
    assert!(!e3.contains("uninformative"), "{e3}");
}

/// Issue 14 item 3: a live `flockd run` whose script takes off, quit before any take-off, exits
/// non-zero naming why; the same run with `--no-script` (operator-driven) exits 0.
#[test]
fn r14_a_live_run_that_never_takes_off_fails_with_the_reason() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("flockd-r14-live-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let live = |name: &str, extra: &[&str]| {
        let sock = dir.join(format!("{name}.sock"));
        let child = Command::new(env!("CARGO_BIN_EXE_flockd"))
            .arg("run")
            .arg(root.join("config/lab.yaml"))
            .args(["--emulated", "--headless", "--socket"])
            .arg(&sock)
            .arg("--record-dir")
            .arg(dir.join(name))
            .args(extra)
            .env("RUST_LOG", "warn")
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Quit as soon as the daemon answers (long before the script's 3 s countdown could
        // matter: it waits for an operator's take-off that never comes).
        let t = std::time::Instant::now();
        while flockd::operator::socket::ctl(&sock, "quit").is_err() {
            assert!(
                t.elapsed() < std::time::Duration::from_secs(20),
                "no daemon"
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        child.wait_with_output().unwrap()
    };
    let scripted = live("scripted", &[]);
    let err = String::from_utf8_lossy(&scripted.stderr);
    println!("{err}");
    assert_eq!(scripted.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the swarm never took off")
            && err.contains("waits for the operator's take-off"),
        "{err}"
    );
    let manual = live("manual", &["--no-script"]);
    let err = String::from_utf8_lossy(&manual.stderr);
    assert!(manual.status.success(), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
