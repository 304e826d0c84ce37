//! `flockd run CONFIG`: fly the swarm live (`crate::operator::run_live`: radio threads, control
//! loop, failsafes, keys, control socket) and write how it ended; a recorded run whose script
//! takes off (or switches to consensus) and never did fails with the reason. The caller picks the writer
//! (the binary passes stderr, since the terminal view owns stdout).

use std::io::Write;
use std::path::PathBuf;

use crate::operator::{OperatorError, OperatorOptions};

/// The arguments of `flockd run`.
#[derive(Debug, Clone)]
pub struct RunArgs {
    /// The flockd YAML config.
    pub config: PathBuf,
    /// How the operator side runs (view, socket, script, emulation, record folder).
    pub options: OperatorOptions,
}

/// Why `flockd run` failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The daemon could not start, or its operator side failed.
    #[error("flockd run {} failed", .config.display())]
    Live {
        /// The config file.
        config: PathBuf,
        /// Why.
        #[source]
        source: Box<OperatorError>,
    },
    /// A daemon thread panicked.
    #[error("thread {0} panicked")]
    Panicked(String),
    /// The end report could not be written.
    #[error("cannot write the end report")]
    Output(#[from] std::io::Error),
    /// The config scripts a take-off or consensus the run never reached.
    #[error("the run did not do what its script says (run folder {})", .dir.display())]
    Shortfall {
        /// The run folder.
        dir: PathBuf,
        /// What was not done and why.
        #[source]
        source: crate::record::outcome::Shortfall,
    },
}

/// Run the live daemon until it exits; write why it ended and the loop statistics to `out`.
pub fn run(args: &RunArgs, out: &mut dyn Write) -> Result<(), Error> {
    let report =
        crate::operator::run_live(&args.config, &args.options).map_err(|source| Error::Live {
            config: args.config.clone(),
            source: Box::new(source),
        })?;
    writeln!(out, "flockd run ended: {}", report.reason)?;
    match &report.run_dir {
        Some(d) => writeln!(
            out,
            "run folder: {} (replay it: flockd replay {})",
            d.display(),
            d.display()
        )?,
        None => writeln!(
            out,
            "not recorded (--no-record or recording.enabled: false)"
        )?,
    }
    if let Some(l) = report.loop_stats {
        writeln!(out, "{}", super::loop_line(&l))?;
    }
    if let Some(t) = report.panicked {
        return Err(Error::Panicked(t));
    }
    // A scripted run that never took off (or never reached consensus) is a failure, with the
    // reason from its run folder (an unrecorded run has nothing to judge by).
    if let (false, Some(dir)) = (args.options.no_script, &report.run_dir) {
        if let Ok(c) = crate::config::Config::load(&args.config) {
            crate::record::outcome::check(&c, dir).map_err(|source| Error::Shortfall {
                dir: dir.clone(),
                source,
            })?;
        }
    }
    Ok(())
}
