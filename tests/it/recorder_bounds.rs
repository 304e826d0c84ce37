//! The run recorder's memory stays bounded on a daemon left running for hours (plot series thin).

use std::path::PathBuf;

use flockd::config::Config;
use flockd::control::tick::{TickRecord, UavRecord};
use flockd::mission::{Actions, MissionState};
use flockd::record::run::{RunRecorder, MAX_PLOT_POINTS};
use flockd::runtime::emulated::emulated_dongles;
use flockd::runtime::{Daemon, DaemonOptions};
use flockd_core::station::inputs::StationInputs;
use flocktime::{Duration, SimClock};

#[test]
fn an_hour_long_idle_run_holds_a_bounded_plot_that_spans_it() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut c = Config::load(root.join("config/lab.yaml")).unwrap();
    c.mission.script.clear();
    let clock = SimClock::new();
    let daemon = Daemon::build(
        &c,
        std::sync::Arc::new(clock),
        emulated_dongles(&c, 1).unwrap(),
        None,
        &DaemonOptions::default(),
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("flockd-recbound-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let meta = daemon.meta().clone();
    let t0 = meta.t0;
    let n = meta.names.len();
    let edges = meta.edges.len();
    let mut rec = RunRecorder::create(&dir, "", meta, daemon.setup()).unwrap();
    let inputs = StationInputs::with_uavs(n);
    let mut tick = TickRecord {
        now: t0,
        state: MissionState::Idle,
        uavs: vec![UavRecord::default(); n],
        edge_tau: vec![0.0; edges],
        edge_d: vec![1.0; edges],
        actions: Actions::new(),
    };
    // An hour, one tick per plot interval (the recorder's cost, not the 200 Hz rate, is what
    // makes a debug-build test slow; the plot sees the same samples).
    let ticks = 3600 * 50u32;
    let mut peak = 0;
    for k in 0..ticks {
        tick.now = t0 + Duration::from_micros(20_000 * u64::from(k));
        rec.write_tick(&tick, &inputs, &[], None, &[]).unwrap();
        peak = peak.max(rec.plot_points());
    }
    let series = 3 * n + edges;
    println!(
        "{ticks} ticks: {} plot points held at the end, peak {peak} (cap {} per series x {series})",
        rec.plot_points(),
        MAX_PLOT_POINTS
    );
    assert!(peak <= MAX_PLOT_POINTS * series, "peak {peak}");
    // Still spans the run: the last point is within a few sampling intervals of the end.
    let s = rec.plot_span_s();
    assert!(s.0 <= 0.0 + 1e-9 && s.1 > 3599.0, "span {s:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
