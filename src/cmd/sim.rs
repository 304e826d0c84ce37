//! `flockd sim CONFIG`: fly the config's swarm in lock-step simulated time (`crate::sim::run`),
//! or with `realtime` through the live daemon's threads (`crate::sim::realtime`), and write the
//! run's summary. This module only resolves defaults, loads the config and writes.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use crate::config::{Config, ConfigError};
use crate::operator::OperatorOptions;
use crate::sim::realtime::RealtimeError;
use crate::sim::run::{SimError, SimOptions};

use super::{load_config, InvalidConfig};

/// The arguments of `flockd sim`.
#[derive(Debug, Clone)]
pub struct SimArgs {
    /// The flockd YAML config.
    pub config: PathBuf,
    /// Run folder (default: `<recording.out_dir>/<config name>-seed<seed>`).
    pub out: Option<PathBuf>,
    /// RNG seed (default: the scenario's, else 1).
    pub seed: Option<u64>,
    /// Fly through the live daemon's real threads in real time.
    pub realtime: bool,
    /// Show progress on stderr (lock-step only).
    pub progress: bool,
    /// `--realtime` without the status view even on a terminal.
    pub headless: bool,
    /// `--realtime`: serve the live Foxglove view here.
    pub foxglove: Option<std::net::SocketAddr>,
    /// `--realtime`: the control socket (default: `flockd-sim-<pid>.sock` in the temp dir).
    pub socket: Option<PathBuf>,
    /// `--realtime`: ignore the config's mission script (the operator, keys or the control
    /// socket, flies).
    pub no_script: bool,
}

/// Why `flockd sim` failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The config file cannot be read.
    #[error("cannot read config {}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The config does not load.
    #[error(transparent)]
    Config(#[from] InvalidConfig),
    /// The lock-step simulation failed.
    #[error("simulation failed")]
    Sim(#[source] SimError),
    /// The real-time simulation failed.
    #[error("real-time simulation failed")]
    Realtime(#[source] RealtimeError),
    /// A thread of the real-time run panicked.
    #[error("thread {0} panicked")]
    Panicked(String),
    /// The summary could not be written.
    #[error("cannot write the summary")]
    Output(#[from] std::io::Error),
    /// The run did not do what its script says (it never took off, or never reached
    /// consensus).
    #[error("the run did not do what its script says (run folder {})", .dir.display())]
    Shortfall {
        /// The run folder.
        dir: PathBuf,
        /// What was not done and why.
        #[source]
        source: crate::record::outcome::Shortfall,
    },
}

fn scripted(config: &Config, dir: &Path) -> Result<(), Error> {
    crate::record::outcome::check(config, dir).map_err(|source| Error::Shortfall {
        dir: dir.to_path_buf(),
        source,
    })
}

/// Run the simulation `args` asks for and write its summary to `out`.
pub fn run(args: &SimArgs, out: &mut dyn Write) -> Result<(), Error> {
    if args.realtime {
        realtime(args, out)
    } else {
        lockstep(args, out)
    }
}

fn lockstep(args: &SimArgs, out: &mut dyn Write) -> Result<(), Error> {
    let path = &args.config;
    let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
        path: path.clone(),
        source,
    })?;
    let base = path.parent().unwrap_or_else(|| Path::new("."));
    let config = Config::from_yaml_str(&text, base).map_err(|source| invalid(path, source))?;
    let name = crate::sim::run::default_name(path);
    let opts = SimOptions {
        out_dir: args.out.clone(),
        seed: args.seed,
        progress: args.progress,
        ..SimOptions::default()
    };
    let r = crate::sim::run::run(&config, &text, &name, &opts).map_err(Error::Sim)?;
    out.write_all(crate::sim::run::report(&name, &r).as_bytes())?;
    scripted(&config, &r.dir)
}

fn realtime(args: &SimArgs, out: &mut dyn Write) -> Result<(), Error> {
    let path = &args.config;
    let config = load_config(path)?;
    let seed = args
        .seed
        .or(config.scenario.as_ref().and_then(|s| s.seed))
        .unwrap_or(1);
    let name = crate::sim::run::default_name(path);
    // The operator's status view (and keys: land, kill …) when run on a terminal; the log
    // otherwise.
    let opts = OperatorOptions {
        headless: args.headless || !std::io::stdout().is_terminal(),
        socket: args.socket.clone().unwrap_or_else(|| {
            std::env::temp_dir().join(format!("flockd-sim-{}.sock", std::process::id()))
        }),
        no_script: args.no_script,
        emulated: false,
        mocap_trigger: false,
        record_dir: Some(args.out.clone().unwrap_or_else(|| {
            config
                .recording
                .out_dir
                .join(format!("{name}-realtime-seed{seed}"))
        })),
        no_record: false,
        foxglove: args.foxglove,
        config_name: Some(name.clone()),
    };
    let text = std::fs::read_to_string(path).ok();
    let dir = opts.record_dir.clone();
    let report = crate::sim::realtime::run(&config, text, seed, &opts).map_err(Error::Realtime)?;
    writeln!(out, "flockd sim --realtime ended: {}", report.reason)?;
    if let Some(l) = report.loop_stats {
        writeln!(out, "{}", super::loop_line(&l))?;
    }
    if let Some(d) = &dir {
        writeln!(out, "run folder: {}", d.display())?;
    }
    if let Some(t) = report.panicked {
        return Err(Error::Panicked(t));
    }
    match &dir {
        Some(d) if !args.no_script => scripted(&config, d),
        _ => Ok(()),
    }
}

fn invalid(path: &Path, source: ConfigError) -> InvalidConfig {
    InvalidConfig {
        path: path.to_path_buf(),
        source,
    }
}
