//! `flockd run CONFIG`: fly the swarm live (`crate::operator::run_live`: radio threads, control
//! loop, failsafes, keys, control socket) and write how it ended. The caller picks the writer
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
    match report.panicked {
        Some(t) => Err(Error::Panicked(t)),
        None => Ok(()),
    }
}
