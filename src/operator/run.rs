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
    /// Run folder override (default: the config's `recording.out_dir`/`<config>-<date>-<time>`).
    pub record_dir: Option<PathBuf>,
    /// The config's name (its file stem), for the default run folder name.
    pub config_name: Option<String>,
    /// Fly unrecorded (`--no-record`): the operator's explicit choice, warned about.
    pub no_record: bool,
    /// Serve the live Foxglove view on this address (`--foxglove`).
    pub foxglove: Option<std::net::SocketAddr>,
}

/// Run the operator side around a running daemon until it should exit; then stop and join it.
pub fn supervise(
    handle: DaemonHandle,
    opts: &OperatorOptions,
    live: Option<super::foxglove::LiveView>,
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
        let viewer = live.map(|v| tokio::spawn(v.serve()));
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
                for l in render(&shared.status(), super::view::LOG_WIDTH) {
                    tracing::info!("{l}");
                }
            }
        }
        server.abort();
        signals.abort();
        if let Some(v) = viewer {
            v.abort();
        }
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
    let name = opts.config_name.as_deref().unwrap_or("run");
    Some(c.recording.out_dir.join(run_folder_name(name, secs)))
}

/// `<config>-<YYYYMMDD>-<HHMMSS>` (UTC) for a run started `unix_s` seconds after the epoch.
pub fn run_folder_name(config: &str, unix_s: u64) -> String {
    let days = i64::try_from(unix_s / 86_400).unwrap_or(0);
    let s = unix_s % 86_400;
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{config}-{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        s / 3600,
        s % 3600 / 60,
        s % 60
    )
}

/// `flockd run <config>`.
pub fn run_live(config_path: &Path, opts: &OperatorOptions) -> Result<DaemonReport, OperatorError> {
    let c = Config::load(config_path).map_err(|source| OperatorError::Config {
        path: config_path.to_path_buf(),
        source,
    })?;
    let text = std::fs::read_to_string(config_path).ok();
    let mut opts = opts.clone();
    if opts.config_name.is_none() {
        opts.config_name = config_path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned());
    }
    run_live_config(c, text, &opts)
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
    #[cfg(not(feature = "zenoh"))]
    if c.zenoh.is_some() {
        return Err(OperatorError::ZenohNotBuilt);
    }
    let run_dir = record_dir(&c, opts);
    if run_dir.is_none() && c.robots.iter().any(|r| !r.firmware_logging.is_empty()) {
        tracing::warn!("firmware_logging topics are streamed but not recorded: this flight is not recorded (--no-record or recording.enabled: false)");
    }
    let live = match opts.foxglove {
        None => None,
        Some(_) if run_dir.is_none() => return Err(OperatorError::LiveNeedsRecording),
        Some(addr) => {
            let v = super::foxglove::LiveView::bind(addr)?;
            if !v.addr().ip().is_loopback() {
                tracing::warn!(addr = %v.addr(), "the live Foxglove view is reachable from the network (view only)");
            }
            tracing::info!(
                "foxglove live view on ws://{} (Foxglove: Open connection -> Foxglove WebSocket)",
                v.addr()
            );
            Some(v)
        }
    };
    // Robots on radio nodes: their lanes ride the config's Zenoh session, opened first.
    #[cfg(feature = "zenoh")]
    let session = match &c.zenoh {
        Some(z) => Some(super::zenoh_bridge::open_session(z)?),
        None => None,
    };
    #[cfg(feature = "zenoh")]
    let nodes = match (&session, &c.zenoh) {
        (Some(s), Some(z)) if c.robots.iter().any(|r| r.node.is_some()) => Some(
            super::zenoh_node::connector(s.clone(), z.clone(), super::zenoh_node::Side::Central),
        ),
        _ => None,
    };
    #[cfg(not(feature = "zenoh"))]
    let nodes = None;
    let dopts = DaemonOptions {
        nodes,
        live: live.as_ref().map(super::foxglove::LiveView::tx),
        script_trigger,
        trigger: if opts.mocap_trigger {
            Trigger::MocapOrDeadline
        } else {
            Trigger::Deadline
        },
        record_dir: run_dir.clone(),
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
    #[cfg(feature = "zenoh")]
    let _zenoh = match (&c.zenoh, session) {
        (Some(z), Some(session)) => {
            let names: Vec<String> = c.robots.iter().map(|r| r.name.clone()).collect();
            match super::zenoh_bridge::ZenohBridge::start_on(
                session,
                z,
                &names,
                handle.operator().clone(),
            ) {
                Ok(b) => Some(b),
                Err(e) => {
                    // Nothing has taken off yet: stop the daemon and say why.
                    let _ = handle.shutdown();
                    return Err(e.into());
                }
            }
        }
        _ => None,
    };
    let mut report = supervise(handle, opts, live)?;
    report.run_dir = run_dir;
    Ok(report)
}

#[cfg(test)]
mod tests {
    #[test]
    fn run_folders_are_named_by_config_and_utc_date() {
        assert_eq!(
            super::run_folder_name("lab", 1_797_360_391),
            "lab-20261215-184631"
        );
        // A leap day.
        assert_eq!(
            super::run_folder_name("world", 951_782_400),
            "world-20000229-000000"
        );
        assert_eq!(super::run_folder_name("x", 0), "x-19700101-000000");
    }
}
