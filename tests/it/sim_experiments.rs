//! The simulator against the paper's three flight tests (issue 6): determinism, exact replay, the
//! pinned record format, and the summary comparisons between graphs and trust on/off.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::path::{Path, PathBuf};

use flockd::config::Config;
use flockd::record::TICKS_HEADER;
use flockd::sim::run::{run, SimOptions, SimResult};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flockd-it-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn sim(config: &str, out: &Path, seed: Option<u64>) -> SimResult {
    let path = root().join("config").join(config);
    let text = std::fs::read_to_string(&path).unwrap();
    let cfg = Config::from_yaml_str(&text, root().join("config")).unwrap();
    run(
        &cfg,
        &text,
        config,
        &SimOptions {
            out_dir: Some(out.to_path_buf()),
            seed,
            progress: false,
            ..Default::default()
        },
    )
    .unwrap()
}

#[test]
fn same_seed_gives_byte_identical_ticks_and_replay_matches_exactly() {
    let a = tmp("det-a");
    let b = tmp("det-b");
    let ra = sim("experiment-1.yaml", &a, Some(7));
    sim("experiment-1.yaml", &b, Some(7));
    let ta = std::fs::read(a.join("ticks.csv")).unwrap();
    let tb = std::fs::read(b.join("ticks.csv")).unwrap();
    assert!(ta.len() > 100_000);
    assert!(ta == tb, "ticks.csv differs between two runs with seed 7");
    assert_eq!(
        std::fs::read(a.join("trust.csv")).unwrap(),
        std::fs::read(b.join("trust.csv")).unwrap()
    );
    assert_eq!(ra.final_state, "consensus");

    let rep = flockd::replay::replay(&a).unwrap();
    assert!(rep.exact(), "{rep:?}");
    assert_eq!(rep.ticks, ra.ticks);

    // A tampered recording is caught.
    let text = String::from_utf8(ta).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let k = lines.len() / 2;
    let mut f: Vec<String> = lines[k].split(',').map(str::to_owned).collect();
    f[18] = format!("{}", f[18].parse::<f64>().unwrap() + 1e-9);
    lines[k] = f.join(",");
    std::fs::write(a.join("ticks.csv"), lines.join("\n") + "\n").unwrap();
    let rep = flockd::replay::replay(&a).unwrap();
    assert_eq!(rep.mismatches, 1, "{rep:?}");
    assert!(rep.first_mismatch.unwrap().contains("roll_deg"));

    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn run_folder_has_every_file_and_the_pinned_headers() {
    let d = tmp("files");
    sim("experiment-3.yaml", &d, None);
    for f in [
        "config.yaml",
        "config.resolved.yaml",
        "ticks.csv",
        "trust.csv",
        "events.jsonl",
        "summary.json",
        "inputs.bin",
        "positions_x.png",
        "positions_y.png",
        "positions_z.png",
        "trust.png",
    ] {
        assert!(d.join(f).is_file(), "{f} missing");
    }
    let ticks = std::fs::read_to_string(d.join("ticks.csv")).unwrap();
    assert_eq!(ticks.lines().next().unwrap(), TICKS_HEADER);
    let trust = std::fs::read_to_string(d.join("trust.csv")).unwrap();
    assert_eq!(trust.lines().next().unwrap(), "t_s,i,j,tau,d");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
    assert!((summary["bound_58"]["rho"].as_f64().unwrap() - 4.41).abs() < 0.01);
    assert_eq!(summary["uavs"].as_array().unwrap().len(), 3);
    let events = std::fs::read_to_string(d.join("events.jsonl")).unwrap();
    for state in ["taking_off", "hover", "consensus"] {
        assert!(
            events.contains(&format!("\"to\":\"{state}\"")),
            "no {state} in events"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

struct Exp {
    followers_rms_m: f64,
    uav3_peak_m: f64,
    uav1_peak_m: f64,
}

fn exp(config: &str) -> Exp {
    let d = tmp(config);
    let r = sim(config, &d, None);
    let _ = std::fs::remove_dir_all(&d);
    Exp {
        followers_rms_m: r.followers_rms_after_push_m.unwrap(),
        uav3_peak_m: r.uavs[2].peak_while_pushed_m.unwrap(),
        uav1_peak_m: r.uavs[0].peak_while_pushed_m.unwrap(),
    }
}

#[test]
fn graphs_and_trust_compare_as_in_the_paper() {
    let e: Vec<Exp> = [
        "experiment-1.yaml",
        "experiment-2.yaml",
        "experiment-3.yaml",
    ]
    .iter()
    .map(|c| exp(c))
    .collect();
    let nt: Vec<Exp> = [
        "experiment-1-notrust.yaml",
        "experiment-2-notrust.yaml",
        "experiment-3-notrust.yaml",
    ]
    .iter()
    .map(|c| exp(c))
    .collect();
    for (k, x) in e.iter().enumerate() {
        // The push moves UAV 1 more than 0.5 m off its slot.
        assert!(
            x.uav1_peak_m > 0.5,
            "exp {}: UAV 1 peak {}",
            k + 1,
            x.uav1_peak_m
        );
        // Trust keeps UAV 3 from following UAV 1 as far.
        assert!(
            x.uav3_peak_m < nt[k].uav3_peak_m,
            "exp {}: UAV 3 peak with trust {} >= without {}",
            k + 1,
            x.uav3_peak_m,
            nt[k].uav3_peak_m
        );
    }
    // Followers' formation error after the push: lowest in Exp 3, and lower in Exp 2 than Exp 1.
    assert!(e[2].followers_rms_m < e[1].followers_rms_m);
    assert!(e[2].followers_rms_m < e[0].followers_rms_m);
    assert!(e[1].followers_rms_m < e[0].followers_rms_m);
}
