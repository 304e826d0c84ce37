//! `flockd run`: load the config, build the real seams (dongles over USB — a clear error without
//! them — and the configured Vicon source) or, with `--emulated`, emulated ones; spawn the daemon
//! threads; then [`supervise`] them from a tokio current-thread runtime: the control socket,
//! Ctrl-C / SIGTERM (first: land, then exit; second: kill), the terminal (unless headless), until
//! the mission says exit (quit after landing) or the control thread died.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use flockd_core::pipeline::ScriptTrigger;
use flocktime::SystemClock;

// Re-exported at its old path; it lives in `interrupt` because `term` needs it too.
pub use super::interrupt::Interrupts;
use super::socket::ControlSocket;
use super::view::render;
use super::OperatorError;
use crate::config::types::MissionStart;
use crate::config::Config;
use crate::mission::OperatorCommand;
use crate::runtime::daemon::{mocap_source, open_dongles};
use crate::runtime::emulated::{emulated_dongles, StandingMocap};
use crate::runtime::{Daemon, DaemonHandle, DaemonOptions, DaemonReport, Trigger};

/// Options of `flockd run`.
#[derive(Debug, Clone)]
pub struct OperatorOptions {
    /// No terminal: status goes to the log every few seconds.
    pub headless: bool,
    /// The control socket path.
    pub socket: PathBuf,
    /// Ignore the config's mission script (operator-driven flight).
    pub no_script: bool,
    /// Emulated dongles and mocap instead of USB and Vicon.
    pub emulated: bool,
    /// Wake the control loop on each mocap frame.
    pub mocap_trigger: bool,
    /// Run folder override (default: the config's `recording.out_dir`/run-<unix time>).
    pub record_dir: Option<PathBuf>,
    /// Fly unrecorded (`--no-record`): the operator's explicit choice, warned about.
    pub no_record: bool,
}

/// Run the operator side around a running daemon until it should exit; then stop and join it.
pub fn supervise(
    handle: DaemonHandle,
    opts: &OperatorOptions,
) -> Result<DaemonReport, OperatorError> {
    let shared = Arc::new(handle.operator().clone());
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(OperatorError::Tokio)?;
    let ints = Arc::new(Interrupts::default());
    let res: Result<Option<std::thread::JoinHandle<()>>, OperatorError> = rt.block_on(async {
        let sock = ControlSocket::bind(&opts.socket)?;
        tracing::info!(socket = %sock.path().display(), "control socket ready (mode 0600)");
        let server = tokio::spawn(sock.serve(Arc::clone(&shared)));
        let (sh, it) = (Arc::clone(&shared), Arc::clone(&ints));
        let signals = tokio::spawn(async move {
            let mut term =
                match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                    Ok(s) => s,
                    Err(e) => {
                        tracing::error!(error = %e, "no SIGTERM handler");
                        return;
                    }
                };
            loop {
                tokio::select! {
                    r = tokio::signal::ctrl_c() => { if r.is_err() { return; } }
                    _ = term.recv() => {}
                }
                it.interrupt(&sh);
            }
        });
        let term = if opts.headless {
            None
        } else {
            Some(super::term::start(Arc::clone(&shared), Arc::clone(&ints))?)
        };
        let mut ticks = 0u64;
        loop {
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
            ticks += 1;
            if shared.exit_requested() {
                tracing::info!("mission done: exiting");
                break;
            }
            if shared.panicked().is_some_and(|t| t == "flockd-control") {
                tokio::time::sleep(std::time::Duration::from_millis(300)).await;
                break;
            }
            if opts.headless && ticks % 100 == 0 {
                for l in render(&shared.status()) {
                    tracing::info!("{l}");
                }
            }
        }
        server.abort();
        signals.abort();
        Ok(term)
    });
    let term = match res {
        Ok(t) => t,
        Err(e) => {
            // Never leave the swarm flying without an operator: land, wait, stop.
            shared.command(OperatorCommand::Land);
            super::term::restore_terminal();
            let _ = handle.shutdown();
            return Err(e);
        }
    };
    let report = handle.shutdown();
    if let Some(t) = term {
        let _ = t.join();
    }
    super::term::restore_terminal();
    Ok(report)
}

fn record_dir(c: &Config, opts: &OperatorOptions) -> Option<PathBuf> {
    if opts.no_record {
        tracing::warn!("--no-record: this flight is NOT recorded (no run folder, no replay)");
        return None;
    }
    if let Some(d) = &opts.record_dir {
        return Some(d.clone());
    }
    if !c.recording.enabled {
        tracing::warn!("recording.enabled: false -- this flight is NOT recorded");
        return None;
    }
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    Some(c.recording.out_dir.join(format!("run-{secs}")))
}

/// `flockd run <config>`.
pub fn run_live(config_path: &Path, opts: &OperatorOptions) -> Result<DaemonReport, OperatorError> {
    let c = Config::load(config_path).map_err(|source| OperatorError::Config {
        path: config_path.to_path_buf(),
        source,
    })?;
    let text = std::fs::read_to_string(config_path).ok();
    run_live_config(c, text, opts)
}

/// [`run_live`] for an already loaded config (`config_text` is copied into the run folder).
pub fn run_live_config(
    mut c: Config,
    config_text: Option<String>,
    opts: &OperatorOptions,
) -> Result<DaemonReport, OperatorError> {
    if opts.no_script {
        c.mission.script.clear();
    }
    let script_trigger = match c.mission.start {
        MissionStart::Operator => ScriptTrigger::OnTakeOff,
        MissionStart::Auto => {
            tracing::warn!(
                "mission.start: auto -- THE SWARM TAKES OFF BY ITSELF as soon as every Crazyflie \
                 is connected and tracked, with no operator action (remove the key to require \
                 a take-off command)"
            );
            ScriptTrigger::WhenReady
        }
    };
    let dopts = DaemonOptions {
        script_trigger,
        trigger: if opts.mocap_trigger {
            Trigger::MocapOrDeadline
        } else {
            Trigger::Deadline
        },
        record_dir: record_dir(&c, opts),
        config_text,
        // TOCs cached on disk by CRC, so reconnecting a swarm skips the item fetch.
        toc_cache_dir: crate::runtime::toc_cache::default_cache_dir(),
        ..DaemonOptions::default()
    };
    let clock = SystemClock::new();
    let handle = if opts.emulated {
        let dongles = emulated_dongles(&c, 1)?;
        // A replayed capture is a real input even with emulated dongles; otherwise the bodies
        // stand where the config puts them.
        let mocap: Box<dyn vicon::MocapSource + Send> =
            if matches!(c.mocap.source, crate::config::MocapSource::Replay { .. }) {
                mocap_source(&c, clock.clone())?
            } else {
                Box::new(StandingMocap::new(&c, clock.clone(), 200))
            };
        Daemon::build(&c, Arc::new(clock), dongles, Some(mocap), &dopts)?.spawn()?
    } else {
        let dongles = open_dongles(&c)?;
        let mocap = mocap_source(&c, clock.clone())?;
        Daemon::build(&c, Arc::new(clock), dongles, Some(mocap), &dopts)?.spawn()?
    };
    supervise(handle, opts)
}
