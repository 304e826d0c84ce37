//! `flockd sim`: the lock-step harness. The ground station's own stages (`ground::GroundStation`:
//! pose quality, mission, trust, consensus) fly the simulated [`World`] tick by tick in simulated
//! time — deterministic for a seed and much faster than real time — and every run leaves a run
//! folder (see README "Record format").

use std::path::{Path, PathBuf};

use flocktime::{Duration, Instant};
use serde_json::json;

use super::world::{World, WorldError};
use crate::config::{Config, DisturbanceEffect};
use crate::ground::{GroundError, UavHealth};
use crate::mission::Action;
use crate::record::run::{RunMeta, RunRecorder};
use crate::record::summary::{PushWindow, UavSummary};
use crate::record::RecordError;

/// Default scenario length when the config gives none, s.
pub const DEFAULT_DURATION_S: f64 = 35.0;
/// Simulated time before the mission starts, for links to connect and mocap to lock on (as an
/// operator waits for the status view before pressing take-off).
pub const WARMUP: Duration = Duration::from_secs(1);

/// Options of one simulated run.
#[derive(Debug, Clone, Default)]
pub struct SimOptions {
    /// Run folder; default `<recording.out_dir>/<config stem>-seed<seed>`.
    pub out_dir: Option<PathBuf>,
    /// Seed; default the scenario's, else 1.
    pub seed: Option<u64>,
    /// Print progress to stderr.
    pub progress: bool,
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The world could not be built.
    #[error("world: {0}")]
    World(#[from] WorldError),
    /// The stages could not be built.
    #[error("ground station: {0}")]
    Ground(#[from] GroundError),
    /// The run folder could not be written.
    #[error("recording: {0}")]
    Record(#[from] RecordError),
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct SimResult {
    /// The run folder.
    pub dir: PathBuf,
    /// Per-UAV summary.
    pub uavs: Vec<UavSummary>,
    /// Joint RMS slot error of the UAVs that were not pushed, from the push start on, m.
    pub followers_rms_after_push_m: Option<f64>,
    /// Ticks simulated.
    pub ticks: u64,
    /// Wall time taken.
    pub wall: std::time::Duration,
    /// Final mission state.
    pub final_state: &'static str,
}

/// The pose-quality settings the simulator's ground station uses: those of the config, at the
/// simulated Vicon's rate, frozen-tracker detection off when the scenario adds no position noise.
pub fn quality_config(c: &Config) -> vicon::QualityConfig {
    let rate = c.scenario.as_ref().map_or(100, |s| s.mocap_rate_hz).max(1);
    let noisy = c
        .scenario
        .as_ref()
        .and_then(|s| s.noise.as_ref())
        .is_some_and(|n| n.sigma_pos_m.unwrap_or(0.0) > 0.0 || n.bounded_m > 0.0);
    crate::ground::quality_config(c, Duration::from_secs_f64(1.0 / f64::from(rate)), noisy)
}

/// The first scripted push (what the summary reports on).
pub fn push_window(c: &Config) -> Option<PushWindow> {
    c.scenario.as_ref().and_then(|s| {
        s.disturbances
            .iter()
            .find(|d| matches!(d.effect, DisturbanceEffect::Push { .. }))
            .map(|d| PushWindow {
                uav: d.uav,
                start_s: d.at.as_secs_f64(),
                end_s: (d.at + d.duration).as_secs_f64(),
            })
    })
}

/// Run `c` (whose YAML text is `config_text`, named `name`) in lock-step simulated time.
pub fn run(
    c: &Config,
    config_text: &str,
    name: &str,
    opts: &SimOptions,
) -> Result<SimResult, SimError> {
    let wall0 = std::time::Instant::now();
    let seed = opts
        .seed
        .or(c.scenario.as_ref().and_then(|s| s.seed))
        .unwrap_or(1);
    let duration = c
        .scenario
        .as_ref()
        .and_then(|s| s.duration)
        .unwrap_or(Duration::from_secs_f64(DEFAULT_DURATION_S));
    let period = c.controller.rate_hz.period();
    let n_ticks = ((duration + WARMUP).as_micros() / period.as_micros().max(1)) as u64;
    let t0 = Instant::ZERO + WARMUP;
    // `recording.out_dir` is relative to the working directory (as lab.yaml documents).
    let dir = opts
        .out_dir
        .clone()
        .unwrap_or_else(|| c.recording.out_dir.join(format!("{name}-seed{seed}")));

    let mut world = World::new(c, seed, t0)?;
    let mut gs = crate::ground::ground_station(c, quality_config(c), Instant::ZERO)?;
    gs.set_script_start(t0);
    let csr = gs.tick_stage().csr();
    let mut edges = Vec::new();
    for i in 0..gs.tick_stage().len() {
        for k in csr.row(i) {
            if let Some(&j) = csr.col.get(k) {
                edges.push((i, j));
            }
        }
    }
    let leader = c.graph.leader_m();
    let meta = RunMeta {
        names: c.robots.iter().map(|r| r.name.clone()).collect(),
        edges,
        offsets_xy_m: c
            .robots
            .iter()
            .map(|r| [r.offset_m.x, r.offset_m.y])
            .collect(),
        leader_xy_m: [leader.x, leader.y],
        push: push_window(c),
        title: name.to_owned(),
        t0,
    };
    let mut rec = RunRecorder::create(&dir, config_text, meta)?;
    rec.write_resolved(&format!("{c:#?}\n"))?;
    rec.event(
        0.0,
        "run",
        json!({"mode": "sim", "seed": seed, "config": name, "duration_s": duration.as_secs_f64()}),
    )?;

    let n = c.robots.len();
    let mut frames = Vec::with_capacity(8);
    let mut health: Vec<UavHealth> = Vec::with_capacity(n);
    let mut quality = Vec::with_capacity(n);
    let mut truth = Vec::with_capacity(n);
    let progress_every = (n_ticks / 20).max(1);
    let mut killed = false;
    for k in 0..n_ticks {
        let now = Instant::ZERO + period * u32::try_from(k).unwrap_or(u32::MAX);
        world.take_mocap(&mut frames);
        for f in &frames {
            gs.on_mocap_frame(f.rx_time, f);
        }
        world.health_into(now, &mut health, &mut quality);
        gs.step(now, &health);
        let out = gs.last_output();
        if !killed && out.record.actions.contains(Action::EmergencyStop) {
            killed = true;
            world.emergency_stop();
            rec.event(
                crate::record::run::rel_s(now, t0),
                "emergency_stop",
                json!({}),
            )?;
        }
        world.send_commands(out.commands);
        world.truth_into(&mut truth);
        rec.write_tick(out.record, gs.last_inputs(), Some(&truth), &quality)?;
        world.advance_to(now + period);
        if opts.progress && k % progress_every == 0 {
            eprint!(
                "\rsim {name}: {:5.1} / {:.1} s  [{}]   ",
                crate::record::run::rel_s(now, t0),
                duration.as_secs_f64(),
                out.record.state.name()
            );
        }
    }
    if opts.progress {
        eprintln!();
    }
    let final_state = gs.state().mission.state().name();
    let stability = crate::config::analysis::stability(c).ok();
    let bound = stability
        .as_ref()
        .and_then(|s| s.bound_lemma1.as_ref().ok());
    let counters = world.counters();
    let q = gs.quality().stats();
    let wall = wall0.elapsed();
    let extra = json!({
        "config": name,
        "seed": seed,
        "duration_s": duration.as_secs_f64(),
        "ticks": n_ticks,
        "warmup_s": WARMUP.as_secs_f64(),
        "final_state": final_state,
        "bound_58": bound.map(|b| json!({
            "c0": b.c0, "c1": b.c1, "c2": b.c2, "c3": b.c3, "rho": b.rho,
            "r_ult": b.r_ult, "e_ult_m": b.e_ult_m, "delta_ult_m": b.delta_ult_m,
        })),
        "loop": {
            "mode": "lock-step",
            "period_us": period.as_micros(),
            "deadline_misses": 0,
            "wall_s": wall.as_secs_f64(),
        },
        "radio": {
            "transfers": counters.radio_transfers,
            "errors": counters.radio_errors,
            "setpoints": counters.setpoints,
        },
        "mocap": {
            "frames": counters.mocap_frames,
            "codec_errors": counters.mocap_codec_errors,
            "gaps": q.gaps,
            "rejected_speed": q.outlier_speed,
            "rejected_volume": q.outlier_volume,
        },
    });
    let (uavs, followers_rms_after_push_m) = rec.finish(extra)?;
    Ok(SimResult {
        dir,
        uavs,
        followers_rms_after_push_m,
        ticks: n_ticks,
        wall,
        final_state,
    })
}

/// Where a run folder for `config_path` goes by default.
pub fn default_name(config_path: &Path) -> String {
    config_path
        .file_stem()
        .map_or_else(|| "run".to_owned(), |s| s.to_string_lossy().into_owned())
}

/// The human-readable result of a run, as `flockd sim` prints it.
pub fn report(name: &str, r: &SimResult) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "sim {name}: {} ticks in {:.2} s wall, final state {}, run folder {}",
        r.ticks,
        r.wall.as_secs_f64(),
        r.final_state,
        r.dir.display()
    );
    let opt = |v: Option<f64>, unit: &str| v.map_or("-".to_owned(), |v| format!("{v:.3} {unit}"));
    for u in &r.uavs {
        let _ = writeln!(
            o,
            "  {}: rms (consensus) {:.3} m, after push {}, peak while pushed {}, settling {}, final {:.3} m",
            u.name,
            u.rms_consensus_m,
            opt(u.rms_after_push_m, "m"),
            opt(u.peak_while_pushed_m, "m"),
            u.settling_time_s
                .map_or("never".to_owned(), |v| format!("{v:.2} s")),
            u.final_error_m
        );
    }
    if let Some(f) = r.followers_rms_after_push_m {
        let _ = writeln!(
            o,
            "  followers (not pushed), joint rms after the push: {f:.4} m"
        );
    }
    o
}
