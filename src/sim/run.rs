//! `flockd sim`: the lock-step harness. The live daemon itself — built by `runtime::Daemon` from
//! the same config, with the control core (Steps 1–5), the radio lanes with their schedulers and
//! Crazyflie services — flies the simulated [`World`] (its emulated dongles and fake Vicon), all
//! shells stepped by `runtime::lockstep` in simulated time: deterministic for a seed, much
//! faster than real time, and byte for byte what the daemon would send a lab. Every run leaves
//! a run folder (see README "Record format") that `flockd replay` reproduces.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use flocktime::{Duration, Instant};
use nalgebra::Vector3;

use serde_json::json;

use crate::config::Config;
use crate::mission::Action;
use crate::record::run::{RunMeta, RunRecorder};
use crate::record::summary::UavSummary;
use crate::record::RecordError;
use crate::runtime::lockstep::LockStep;
use crate::runtime::recorder::{RecordSink, TickView};
use crate::runtime::vtime::VirtualTime;
use crate::runtime::{DaemonOptions, RuntimeError};

pub use super::session::{sim_config, SimError};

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
    /// How the daemon's shells are driven (default: the lock-step executor).
    pub driver: SimDriver,
    /// Keep every USB OUT transfer each emulated dongle receives ([`SimResult::usb_out`]).
    pub record_usb_out: bool,
}

/// How `flockd sim` drives the daemon's shells in simulated time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SimDriver {
    /// Every shell stepped in this thread (`runtime::lockstep`): the fast default.
    #[default]
    LockStep,
    /// The live daemon's own thread bodies on OS threads, one step at a time in virtual time
    /// (`runtime::vtime`): slower, and step for step the same as [`SimDriver::LockStep`].
    Threads,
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
    /// Per dongle, every USB OUT transfer with its simulated time (when recorded).
    pub usb_out: Vec<Vec<(Instant, Vec<u8>)>>,
}

/// The pose-quality settings the simulator's ground station uses: those of the config, at the
/// simulated Vicon's rate.
pub fn quality_config(c: &Config) -> vicon::QualityConfig {
    let rate = c.scenario.as_ref().map_or(100, |s| s.mocap_rate_hz).max(1);
    crate::ground::quality_config(c, Duration::from_secs_f64(1.0 / f64::from(rate)))
}

pub use crate::record::summary::push_window;

/// The run folder writer as the control shell's record sink: every tick into `ticks.csv`,
/// `trust.csv`, `inputs.bin`, `uplink.bin` (with the world's true positions), in the control
/// thread's own step (simulated time has no recorder thread). The first error stops the run.
struct SimSink {
    state: Arc<Mutex<SinkState>>,
}

struct SinkState {
    rec: Option<RunRecorder>,
    truth: Arc<Mutex<Vec<Vector3<f64>>>>,
    truth_buf: Vec<Vector3<f64>>,
    uplink: Vec<u8>,
    killed: bool,
    error: Option<RecordError>,
    /// The radio shells' `firmware_logging` messages (drained every tick and at the end).
    fwlog: crossbeam::channel::Receiver<crate::runtime::fwlog::FwLogMsg>,
}

impl RecordSink for SimSink {
    fn record(&mut self, v: &TickView<'_>) {
        let Ok(mut g) = self.state.lock() else { return };
        let st = &mut *g;
        if st.error.is_some() {
            return;
        }
        let Some(rec) = st.rec.as_mut() else { return };
        if let Ok(t) = st.truth.lock() {
            st.truth_buf.clone_from(&t);
        }
        st.uplink.clear();
        for b in v.batches {
            b.encode_into(&mut st.uplink);
        }
        rec.mocap_quality(v.quality);
        for m in st.fwlog.try_iter() {
            if let Err(e) = rec.firmware_log(&m) {
                st.error = Some(e);
                return;
            }
        }
        let mut r = rec.write_tick(
            v.record,
            v.station,
            &st.uplink,
            Some(&st.truth_buf),
            v.links,
        );
        if r.is_ok() {
            r = rec.failsafes(v.failsafes);
        }
        if r.is_ok() && !st.killed && v.record.actions.contains(Action::EmergencyStop) {
            st.killed = true;
            r = rec.event(v.t_s, "emergency_stop", json!({}));
        }
        if let Err(e) = r {
            st.error = Some(e);
        }
    }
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

    let dopts = DaemonOptions {
        quality: Some(quality_config(c)),
        script_start: Some(t0),
        // The simulator has no operator: its script starts when the swarm is up.
        script_trigger: flockd_core::pipeline::ScriptTrigger::WhenReady,
        ..DaemonOptions::default()
    };
    let (mut world, mut daemon, clock, lane_clocks, _) =
        super::session::build(c, seed, t0, &dopts)?;
    let meta = RunMeta {
        push: push_window(c),
        title: name.to_owned(),
        t0,
        ..daemon.meta().clone()
    };
    let mut rec = RunRecorder::create(&dir, config_text, meta, daemon.setup())?;
    rec.write_resolved(c)?;
    rec.event(
        0.0,
        "run",
        json!({"mode": "sim", "seed": seed, "config": name, "duration_s": duration.as_secs_f64()}),
    )?;
    let state = Arc::new(Mutex::new(SinkState {
        rec: Some(rec),
        truth: world.truth_handle(),
        truth_buf: Vec::with_capacity(c.robots.len()),
        uplink: Vec::with_capacity(1024),
        killed: false,
        error: None,
        fwlog: daemon.fwlog_rx(),
    }));
    daemon.control_mut().set_sink(Box::new(SimSink {
        state: Arc::clone(&state),
    }));
    world.connect_mocap(daemon.mocap_ports());
    if let crate::config::MocapSource::Replay { file } = &c.mocap.source {
        // The capture's first frame arrives when the links are up (the warm-up's start).
        let src = vicon::capture::ReplaySource::open(file)
            .map_err(|e| SimError::Mocap(format!("replay capture {}: {e}", file.display())))?;
        world.set_mocap_replay(src, Instant::ZERO);
    }
    if opts.record_usb_out {
        world.record_usb_out();
    }
    let end = Instant::ZERO + period * u32::try_from(n_ticks).unwrap_or(u32::MAX);
    let progress_every = (n_ticks / 20).max(1);
    let failed = |st: &Arc<Mutex<SinkState>>| st.lock().map_or(true, |g| g.error.is_some());
    let (control, radios) = match opts.driver {
        SimDriver::LockStep => {
            let mut ls = LockStep::new(daemon, clock, lane_clocks)?;
            ls.run_while(end, &mut world, |ls| {
                let k = ls.control.core().ticks();
                if opts.progress && k % progress_every == 0 {
                    eprint!(
                        "\rsim {name}: {:5.1} / {:.1} s  [{}]   ",
                        crate::record::run::rel_s(ls.now(), t0),
                        duration.as_secs_f64(),
                        ls.control.state().name()
                    );
                }
                !failed(&state)
            });
            if opts.progress {
                eprintln!();
            }
            (ls.control, ls.radios)
        }
        SimDriver::Threads => {
            let vt = VirtualTime::new(clock);
            let threads = daemon.spawn_virtual(&vt, lane_clocks)?;
            vt.run(end, &mut world);
            threads.join()?
        }
    };
    let (rec, error) = match state.lock() {
        Ok(mut g) => {
            let st = &mut *g;
            if let Some(rec) = st.rec.as_mut().filter(|_| st.error.is_none()) {
                for m in st.fwlog.try_iter() {
                    if let Err(e) = rec.firmware_log(&m) {
                        st.error = Some(e);
                        break;
                    }
                }
            }
            (st.rec.take(), st.error.take())
        }
        Err(_) => (None, None),
    };
    if let Some(e) = error {
        return Err(e.into());
    }
    let Some(rec) = rec else {
        return Err(SimError::Daemon(RuntimeError::Internal(
            "run recorder lost",
        )));
    };
    let core = control.core();
    let final_state = core.state().name();
    let stability = crate::config::analysis::stability(c).ok();
    let bound = stability
        .as_ref()
        .and_then(|s| s.bound_lemma1.as_ref().ok());
    let wc = world.counters();
    let q = core.ground().quality().stats();
    let (mut transfers, mut errors, mut batches) = (0, 0, 0);
    for r in &radios {
        let rc = r.core().counters();
        transfers += rc.transfers;
        errors += rc.errors;
        batches += rc.batches;
    }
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
            "deadline_misses": control.stats().summary().deadline_misses,
            "wall_s": wall.as_secs_f64(),
        },
        "radio": {
            "transfers": transfers,
            "errors": errors,
            "batches": batches,
            "encode_errors": core.uplink().encode_errors(),
        },
        "mocap": {
            "frames": wc.mocap_frames,
            "delivered": wc.mocap_delivered,
            "codec_errors": wc.mocap_codec_errors,
            "gaps": q.gaps,
            "rejected_speed": q.outlier_speed,
            "rejected_volume": q.outlier_volume,
            "quality": crate::record::summary::mocap_counters(&q, None, core.ground().quality().estimates()),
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
        usb_out: world.take_usb_out(),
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
