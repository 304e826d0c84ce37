//! Simulator speed bench: `flockd sim` on the paper's experiments through both drivers of the
//! daemon's shells — the lock-step executor (the default) and the live thread bodies under
//! virtual time — and the wall time of each, as the real-time factor (simulated seconds per
//! wall second). The whole daemon runs: control core, radio lanes with their schedulers over
//! emulated dongles, Crazyflie services, the world's physics and fake Vicon, the run folder.
//! Run with `cargo bench -p flockd --bench sim` (env `REPEAT`, default 3: the best of the runs).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::path::PathBuf;

use flockd::config::Config;
use flockd::sim::run::{run, SimDriver, SimOptions};

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let repeat: usize = std::env::var("REPEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    println!("| config | driver | UAVs | ticks | simulated s | wall s (best of {repeat}) | × real time |");
    println!("|---|---|---:|---:|---:|---:|---:|");
    for name in ["experiment-1", "experiment-3"] {
        let path = root.join("config").join(format!("{name}.yaml"));
        let text = std::fs::read_to_string(&path).unwrap();
        let cfg = Config::from_yaml_str(&text, root.join("config")).unwrap();
        for (driver, label) in [
            (SimDriver::LockStep, "lock-step"),
            (SimDriver::Threads, "threads (virtual time)"),
        ] {
            let mut best = f64::INFINITY;
            let mut ticks = 0;
            for k in 0..repeat {
                let out = std::env::temp_dir().join(format!(
                    "flockd-bench-sim-{}-{name}-{k}",
                    std::process::id()
                ));
                let r = run(
                    &cfg,
                    &text,
                    name,
                    &SimOptions {
                        out_dir: Some(out.clone()),
                        driver,
                        ..SimOptions::default()
                    },
                )
                .unwrap();
                best = best.min(r.wall.as_secs_f64());
                ticks = r.ticks;
                let _ = std::fs::remove_dir_all(&out);
            }
            let period_s = cfg.controller.rate_hz.period().as_secs_f64();
            let sim_s = ticks as f64 * period_s;
            println!(
                "| {name} | {label} | {} | {ticks} | {sim_s:.1} | {best:.3} | {:.0} |",
                cfg.robots.len(),
                sim_s / best
            );
        }
    }
}
