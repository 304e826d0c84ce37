//! The bodies of the `flockd` subcommands, one module per command (mini-redis's `cmd/*`). Each
//! takes already-parsed, typed arguments, writes its human output to a `&mut dyn Write` and
//! returns its own typed error; the CLI (flags, clap, anyhow, exit codes) stays in `main.rs`.
//! The work itself lives in the modules named by each command (`check`, `sim`, `replay`, ...).

use std::path::{Path, PathBuf};

use crate::config::{Config, ConfigError};
use crate::runtime::stats::LoopSummary;

pub mod capture;
pub mod check;
pub mod ctl;
pub mod fake_vicon;
pub mod radio_node;
pub mod replay;
pub mod run;
pub mod scan;
pub mod sim;
pub mod world;

/// A config file that does not load (shared by the commands that take `CONFIG`). A file that
/// cannot be read says so (not "invalid") with the OS reason and what to check; an invalid one
/// names the key and the problem through its source.
#[derive(Debug)]
pub struct InvalidConfig {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub source: ConfigError,
}

impl std::fmt::Display for InvalidConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.source {
            ConfigError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
                write!(
                    f,
                    "config {} not found (check the path; the examples are in config/)",
                    self.path.display()
                )
            }
            ConfigError::Io { source, .. } => {
                write!(f, "config {} cannot be read: {source}", self.path.display())
            }
            _ => write!(f, "config {} is invalid", self.path.display()),
        }
    }
}

impl std::error::Error for InvalidConfig {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.source {
            ConfigError::Io { .. } => None,
            other => Some(other),
        }
    }
}

/// Load the config at `path`.
pub fn load_config(path: &Path) -> Result<Config, InvalidConfig> {
    Config::load(path).map_err(|source| InvalidConfig {
        path: path.to_path_buf(),
        source,
    })
}

/// The one-line control loop summary that `run` and `sim --realtime` print at the end.
pub fn loop_line(l: &LoopSummary) -> String {
    format!(
        "control loop: {} ticks, period p50 {} us p99 {} us, jitter p99 {} us max {} us, {} deadline misses",
        l.ticks, l.period.p50_us, l.period.p99_us, l.jitter.p99_us, l.jitter.max_us, l.deadline_misses
    )
}

/// The `--protocol` of `fake-vicon` and `capture`: Tracker UDP or DataStream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// The Tracker UDP object stream.
    Udp,
    /// The DataStream (TCP) protocol.
    DataStream,
}

/// A `--protocol` that is neither `udp` nor `datastream`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--protocol {0}: expected udp or datastream")]
pub struct UnknownProtocol(pub String);

impl std::str::FromStr for Protocol {
    type Err = UnknownProtocol;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "udp" => Ok(Protocol::Udp),
            "datastream" => Ok(Protocol::DataStream),
            other => Err(UnknownProtocol(other.to_owned())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn protocol_parses_the_two_names_and_names_the_bad_one() {
        assert_eq!("udp".parse(), Ok(Protocol::Udp));
        assert_eq!("datastream".parse(), Ok(Protocol::DataStream));
        let e = "tcp".parse::<Protocol>().unwrap_err();
        assert_eq!(e.to_string(), "--protocol tcp: expected udp or datastream");
    }
}
