//! Integration tests for `flockd::config`: every `fixtures/config/bad/*.yaml` fails with the exact
//! message in its `.expected` file (set `FLOCKD_BLESS=1` to rewrite them, then review the diff),
//! every `fixtures/config/ok/*.yaml` and `config/*.yaml` loads, and the loaded values mean what
//! the paper says (eig(L+G) of experiments 1–3, offsets, defaults, crazyflies.yaml precedence).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::path::{Path, PathBuf};
use std::time::Duration;

use flockd::config::{
    Config, ConfigError, DisturbanceEffect, LinkLostAction, MissionAction, MocapSource, Problem,
};
use nalgebra::Vector3;
use radio::uri::{DataRate, Uri};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn yaml_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    files.sort();
    files
}

fn load(rel: &str) -> Config {
    let path = root().join(rel);
    Config::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn bad_fixtures_fail_with_pinned_messages() {
    let dir = root().join("fixtures/config/bad");
    let bless = std::env::var_os("FLOCKD_BLESS").is_some();
    let files = yaml_files(&dir);
    assert!(files.len() >= 15, "only {} bad fixtures", files.len());
    let mut failures = Vec::new();
    for file in files {
        let msg = match Config::load(&file) {
            Ok(_) => {
                failures.push(format!("{}: loaded but must fail", file.display()));
                continue;
            }
            Err(e) => e.to_string(),
        };
        let expected_path = file.with_extension("expected");
        if bless {
            std::fs::write(&expected_path, format!("{msg}\n")).unwrap();
            continue;
        }
        let expected = std::fs::read_to_string(&expected_path)
            .unwrap_or_else(|_| panic!("missing {}", expected_path.display()));
        if msg != expected.trim_end() {
            failures.push(format!(
                "{}:\n  expected: {}\n  got:      {msg}",
                file.display(),
                expected.trim_end()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_bad_message_names_a_key_or_location() {
    for file in yaml_files(&root().join("fixtures/config/bad")) {
        let msg = Config::load(&file).unwrap_err().to_string();
        let has_key = msg.split_once(": ").is_some_and(|(k, _)| !k.contains(' '));
        let has_location = msg.contains(" at line ");
        assert!(
            has_key
                || has_location
                || msg.starts_with("duplicate field")
                || msg.starts_with("missing field"),
            "{}: message names no key path: {msg}",
            file.display()
        );
    }
}

#[test]
fn ok_fixtures_and_shipped_configs_load() {
    let mut files = yaml_files(&root().join("fixtures/config/ok"));
    files.extend(yaml_files(&root().join("config")));
    assert!(files.len() >= 9);
    for file in files {
        if let Err(e) = Config::load(&file) {
            panic!("{}: {e}", file.display());
        }
    }
}

fn assert_eigs(rel: &str, expected: [f64; 3]) {
    let c = load(rel);
    assert!(c.graph.is_symmetric());
    let eig = c.graph.eigenvalues();
    assert_eq!(eig.len(), 3);
    for (got, want) in eig.iter().zip(expected) {
        assert!(got.im.abs() < 1e-12, "{rel}: {got}");
        assert!((got.re - want).abs() < 0.006, "{rel}: {got} vs {want}");
    }
}

#[test]
fn paper_graphs_have_the_documented_spectra() {
    // controller-math §9: exp1 {0.56, 3.64, 8.80}, exp2 {0.77, 6.29, 9.94}, exp3 {1, 4, 4}
    assert_eigs("config/experiment-1.yaml", [0.56, 3.64, 8.80]);
    assert_eigs("config/experiment-2.yaml", [0.77, 6.29, 9.94]);
    assert_eigs("config/experiment-3.yaml", [1.0, 4.0, 4.0]);
}

#[test]
fn experiment_1_matches_section_7() {
    let c = load("config/experiment-1.yaml");
    let names: Vec<&str> = c.robots.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(names, ["cf1", "cf2", "cf3"]);
    assert_eq!(c.graph.weight(0, 2), 2.0);
    assert_eq!(c.graph.weight(2, 1), 3.0);
    assert_eq!(c.graph.weight(0, 1), 0.0);
    assert_eq!(c.graph.pin(1), 3.0);
    assert_eq!(c.graph.pinning().sum(), 3.0);
    assert_eq!(c.graph.leader_m(), Vector3::new(0.0, 0.0, 0.7));
    assert_eq!(c.robots[0].offset_m, Vector3::new(-0.5, 0.5, 0.0));
    assert_eq!(c.robots[1].offset_m, Vector3::new(0.5, 0.5, 0.0));
    assert_eq!(c.robots[2].offset_m, Vector3::new(-0.5, -0.5, 0.0));
    assert!(c.trust.enabled);
    assert_eq!(c.trust.theta_default_m, 0.1);
    assert_eq!(c.trust.eta_per_s, 2.0);
    assert_eq!(c.controller.lambda_per_s, 1.0);
    assert_eq!(c.controller.q, nalgebra::Matrix2::identity() * 0.16);
    assert_eq!(c.controller.rate_hz.period(), Duration::from_millis(5));
    let consensus = c
        .mission
        .script
        .iter()
        .find(|s| s.action == MissionAction::Consensus)
        .unwrap();
    assert_eq!(consensus.at, Duration::from_secs(5));
    let s = c.scenario.as_ref().unwrap();
    assert_eq!(s.duration, Some(Duration::from_secs(35)));
    assert_eq!(s.disturbances.len(), 1);
    assert_eq!(s.disturbances[0].uav, 0);
    assert_eq!(s.disturbances[0].at, Duration::from_secs(9));
    assert!(matches!(
        s.disturbances[0].effect,
        DisturbanceEffect::Push { .. }
    ));
    let noise = s.noise.unwrap();
    assert_eq!(noise.sigma_pos_m, Some(0.005));
}

#[test]
fn minimal_config_gets_safe_defaults() {
    let c = load("fixtures/config/ok/minimal.yaml");
    assert_eq!(c.controller.rate_hz.get(), 200);
    assert_eq!(c.radio.link_lost_timeout, Duration::from_millis(250));
    assert_eq!(c.mocap.stale_frames, 3);
    assert_eq!(c.failsafe.link_lost_action, LinkLostAction::Swarm);
    assert_eq!(c.failsafe.mocap_stale_hold, Duration::from_millis(100));
    assert!(c.trust.enabled);
    assert_eq!(c.trust.theta_default_m, 0.1);
    assert_eq!(
        c.mission.takeoff_height_m, 0.7,
        "defaults to the leader height"
    );
    assert_eq!(c.mission.script[0].action, MissionAction::Takeoff);
    assert_eq!(c.mission.script[1].at, Duration::from_secs(5));
    assert!(c.recording.enabled);
    assert!(c.scenario.is_none());
    assert_eq!(c.robots[0].mocap_name, "cf1");
    let b = c.controller.noise.bounds(c.robots.len());
    assert!(
        (b.mu1_m - 3.0 * 0.005 * 2.0).abs() < 1e-12,
        "3σ√(Nn) with N = n = 2"
    );
}

#[test]
fn crazyflies_yaml_supplies_robots_with_precedence() {
    let c = load("fixtures/config/ok/robots-from-crazyswarm.yaml");
    let names: Vec<&str> = c.robots.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(names, ["cf1", "cf2", "cf3"], "file order, cf9 disabled");
    assert_eq!(c.disabled_robots, ["cf9"]);
    let [cf1, cf2, cf3] = &c.robots[..] else {
        panic!()
    };
    assert_eq!(cf1.initial_position_m, Vector3::new(-0.5, 0.5, 0.0));
    assert_eq!(cf1.mocap_name, "cf1_body");
    assert_eq!(cf2.mocap_name, "cf2");
    // battery: robot (cf2: 3.4) > type (cf21_mocap_deck: 3.7) > all (3.1)
    assert_eq!(cf1.battery_low_v, 3.7);
    assert_eq!(cf2.battery_low_v, 3.4);
    assert_eq!(cf3.battery_low_v, 3.1);
    // flockd robot_types add physical data to the Crazyswarm type of the same name
    assert_eq!(cf1.robot_type.hover_thrust_pwm, 42000);
    assert_eq!(cf1.robot_type.mass_kg, 0.034);
    assert_eq!(cf3.robot_type.name, "cf21_big");
    assert_eq!(cf3.robot_type.hover_thrust_pwm, 40000);
    // the flockd overlay wins over the file
    match &cf3.uri {
        Uri::Radio(r) => assert_eq!(r.rate, DataRate::Dr1M),
        other => panic!("{other:?}"),
    }
    match &cf2.uri {
        Uri::Radio(r) => assert_eq!(r.address.cf_id(), 0x02),
        other => panic!("{other:?}"),
    }
    match c.mocap.source {
        MocapSource::ViconUdp {
            bind,
            allowed_sender,
            ..
        } => {
            assert_eq!(bind.port(), 51001);
            assert_eq!(allowed_sender.unwrap().to_string(), "192.168.10.1");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn directed_graph_has_complex_spectrum_and_edge_overrides() {
    let c = load("fixtures/config/ok/directed-cycle.yaml");
    assert!(!c.graph.is_symmetric());
    let eig = c.graph.eigenvalues();
    assert_eq!(eig.len(), 3);
    assert!(eig.iter().any(|z| z.im.abs() > 0.1), "{eig:?}");
    assert!(eig.iter().all(|z| z.re > 0.0), "M-matrix: {eig:?}");
    assert_eq!(c.trust.theta_m[(2, 0)], 0.25);
    assert_eq!(c.trust.theta_m[(0, 1)], 0.1);
    assert_eq!(c.disabled_robots, ["d"]);
    assert!(matches!(c.mocap.source, MocapSource::Replay { .. }));
}

#[test]
fn unreachable_uavs_are_named_in_the_problem() {
    let err = Config::load(root().join("fixtures/config/bad/unreachable-uav.yaml")).unwrap_err();
    match err.problem() {
        Some(Problem::Unreachable { names }) => assert_eq!(names, &["cf2", "cf3"]),
        other => panic!("{other:?}"),
    }
}

#[test]
fn from_yaml_str_resolves_relative_paths_against_base_dir() {
    let text =
        std::fs::read_to_string(root().join("fixtures/config/ok/robots-from-crazyswarm.yaml"))
            .unwrap();
    let c = Config::from_yaml_str(&text, root().join("fixtures/config/ok")).unwrap();
    assert_eq!(c.robots.len(), 3);
    let err = Config::from_yaml_str(&text, root()).unwrap_err();
    assert!(matches!(
        err,
        ConfigError::Invalid {
            problem: Problem::RobotsFromIo { .. },
            ..
        }
    ));
}

#[test]
fn yaml_errors_carry_line_and_column() {
    let err = Config::load(root().join("fixtures/config/bad/yaml-syntax.yaml")).unwrap_err();
    assert!(matches!(err, ConfigError::Yaml(_)), "{err}");
    assert!(err.to_string().contains("line "), "{err}");
}

#[test]
fn r10_each_uav_gets_its_own_types_hover_thrust() {
    // Issue #10: the hover thrust is no longer the first robot's for the whole swarm.
    let c = load("fixtures/config/ok/mixed-robot-types.yaml");
    let s = flockd::ground::stages(&c).unwrap();
    let hover: Vec<f64> = s.tick.uav_thrust.iter().map(|t| t.hover_pwm).collect();
    let descent: Vec<f64> = s.tick.uav_thrust.iter().map(|t| t.descent_pwm).collect();
    // cf21, cf21_brushless, and the untyped cf3 on controller.hover_thrust_pwm.
    assert_eq!(hover, [40000.0, 48000.0, 38000.0]);
    assert_eq!(descent, [0.85 * 40000.0, 0.85 * 48000.0, 0.85 * 38000.0]);
    // The swarm-wide hold carries the controller fallback, not the first robot's type.
    assert_eq!(s.tick.hold.hover_pwm, 38000.0);
    assert_eq!(s.tick.hold.descent_pwm, 0.85 * 38000.0);
    // The core takes them: each UAV's resolved holds use its own thrust.
    let tick = flockd::control::Tick::new(&s.graph, s.tick.clone()).unwrap();
    for (i, want) in hover.iter().enumerate() {
        assert_eq!(tick.hold(i).unwrap().hover_pwm, *want);
        assert_eq!(tick.hold(i).unwrap().descent_pwm, 0.85 * want);
    }

    // A crazyflies.yaml import: cf1 and cf2 are cf21_mocap_deck (42000 from flockd's
    // robot_types), cf3's cf21_big has no flockd data and uses the default 40000.
    let c = load("fixtures/config/ok/robots-from-crazyswarm.yaml");
    let s = flockd::ground::stages(&c).unwrap();
    let hover: Vec<f64> = s.tick.uav_thrust.iter().map(|t| t.hover_pwm).collect();
    assert_eq!(hover, [42000.0, 42000.0, 40000.0]);
}

/// Issue 14 item 4: the setpoint rate `check` advises for a config over its radio budget is one
/// the validator accepts, and with it the config fits (advice → config → check, over swarm sizes
/// and dongle kinds).
#[test]
fn r14_the_advised_setpoint_rate_validates_and_fits() {
    let mut tried = 0;
    for (kind, extra) in [
        ("crazyradio-pa", ", firmware: \"0.53\""),
        ("crazyradio-pa", ", firmware: \"99.55\""),
        ("crazyradio2", ", firmware: \"1.x\""),
        ("crazyradio2", ", inline_mode: true"),
    ] {
        for n in 2..=12 {
            let mut robots = String::from("robots:\n");
            for i in 0..n {
                let x = (i % 4) as f64 * 0.5 - 0.75;
                let y = (i / 4) as f64 * 0.5 - 0.5;
                robots.push_str(&format!(
                    "  cf{i}: {{ uri: radio://0/80/2M/E7E7E7E7{:02X}, offset_m: [{x}, {y}, 0] }}\n",
                    i + 1
                ));
            }
            let adj: Vec<String> = (0..n)
                .map(|i| {
                    let row: Vec<&str> = (0..n).map(|j| if i == j { "0" } else { "1" }).collect();
                    format!("    - [{}]\n", row.join(", "))
                })
                .collect();
            let pin: Vec<&str> = (0..n).map(|i| if i == 0 { "1" } else { "0" }).collect();
            let text = |rate: &str| {
                format!(
                    "{robots}mocap: {{ kind: sim }}\ngraph:\n  adjacency:\n{}  pinning: [{}]\n  leader_m: [0, 0, 0.7]\nradio:\n{rate}  dongles:\n    - {{ dongle: 0, kind: {kind}{extra} }}\n",
                    adj.concat(),
                    pin.join(", ")
                )
            };
            let Err(e) = Config::from_yaml_str(&text(""), ".") else {
                continue;
            };
            let msg = e.to_string();
            let Some(at) = msg.find("lower the setpoint rate to ") else {
                continue;
            };
            let hz: u32 = msg[at + 27..].split(' ').next().unwrap().parse().unwrap();
            let fixed = text(&format!("  setpoint_rate_hz: {hz}\n"));
            let c = Config::from_yaml_str(&fixed, ".");
            assert!(
                c.is_ok(),
                "{kind}{extra}, {n} UAVs: advised {hz} Hz: {:?}",
                c.err()
            );
            tried += 1;
        }
    }
    assert!(tried >= 10, "only {tried} advice cases");
}

/// Issue 14 item 5: the graph and the pinning by robot name. The experiment configs use named
/// edges; disabling a robot in a copy needs no other edit (its edges and pinning entry drop);
/// a directed edge is one way; an unknown name, both forms at once and duplicates are refused.
#[test]
fn r14_the_graph_by_robot_name() {
    let text = std::fs::read_to_string(root().join("config/experiment-3.yaml")).unwrap();
    assert!(text.contains("edges:") && !text.contains("adjacency:\n    -"));
    let full = Config::from_yaml_str(&text, root().join("config")).unwrap();
    assert_eq!(full.robots.len(), 3);
    // Disable cf3 (its push and faults in the scenario name it: drop the scenario too).
    let cut = text.find("\nscenario:").map_or(text.len(), |i| i + 1);
    let disabled = text[..cut].replacen("  cf3:\n", "  cf3:\n    enabled: false\n", 1);
    let c = Config::from_yaml_str(&disabled, root().join("config"))
        .unwrap_or_else(|e| panic!("{e}\n{disabled}"));
    assert_eq!(c.robots.len(), 2);
    assert_eq!(c.disabled_robots, ["cf3"]);
    let a = c.graph.adjacency();
    assert_eq!((a.nrows(), a[(0, 1)], a[(1, 0)]), (2, 1.0, 1.0));
    // The matrix form gives the same graph as the named one.
    let named = &full.graph;
    let matrix = Config::from_yaml_str(
        &text.replace(
            "  edges:\n    - [cf1, cf2]\n    - [cf1, cf3]\n    - [cf2, cf3]\n  pinning: { cf1: 1, cf2: 1, cf3: 1 }",
            "  adjacency: [[0, 1, 1], [1, 0, 1], [1, 1, 0]]\n  pinning: [1, 1, 1]",
        ),
        root().join("config"),
    )
    .unwrap();
    assert_eq!(matrix.graph.adjacency(), named.adjacency());
    let g = |graph: &str| {
        let t = format!(
            "robots:\n  a: {{ uri: udp://127.0.0.1:19901, offset_m: [-0.5, 0, 0] }}\n  b: {{ uri: udp://127.0.0.1:19902, offset_m: [0.5, 0, 0] }}\nmocap: {{ kind: sim }}\ngraph:\n{graph}  leader_m: [0, 0, 0.7]\n"
        );
        Config::from_yaml_str(&t, ".").map_err(|e| e.to_string())
    };
    let d = g("  directed_edges: [[b, a, 2]]\n  pinning: { a: 1 }\n").unwrap();
    assert_eq!(
        (d.graph.adjacency()[(1, 0)], d.graph.adjacency()[(0, 1)]),
        (2.0, 0.0)
    );
    let e = g("  edges: [[a, c]]\n  pinning: { a: 1 }\n").unwrap_err();
    assert!(e.contains("graph.edges[0]: unknown robot `c`"), "{e}");
    let e = g("  edges: [[a, b]]\n  adjacency: [[0, 1], [1, 0]]\n  pinning: [1, 1]\n").unwrap_err();
    assert!(e.contains("either as `adjacency`"), "{e}");
    let e = g("  edges: [[a, b], [b, a]]\n  pinning: { a: 1 }\n").unwrap_err();
    assert!(e.contains("graph.edges[1]: edge"), "{e}");
    let e = g("  edges: [[a, b]]\n  pinning: { z: 1 }\n").unwrap_err();
    assert!(e.contains("graph.pinning.z: unknown robot `z`"), "{e}");
}
