//! Config loading for flockd: YAML (serde_yaml) → `raw` serde structs (unknown keys are errors)
//! → `validate` → the typed, cross-checked [`Config`] in `types`. A Crazyswarm2 `crazyflies.yaml`
//! can supply the robot list (`robots_from:`, see `crazyswarm`). Errors name the key path
//! (`error`). The graph type and its Assumption 1–2 checks live in `graph`.

pub mod analysis;
pub mod crazyswarm;
mod defaults;
pub mod dongle;
pub mod error;
mod fields;
pub mod fwlog;
pub mod graph;
pub mod limits;
mod mission;
pub mod raw;
mod robots;
pub mod types;
mod validate;
pub mod zenoh;

use std::path::Path;

pub use defaults::*;
pub use error::{ConfigError, Problem};
pub use graph::Graph;
pub use robots::{node_lane_key, valid_node_name, DEFAULT_MASS_KG, MIN_SLOT_SEPARATION_M};
pub use types::*;

impl Config {
    /// Read and validate a config file; relative paths inside are relative to its directory.
    pub fn load(path: impl AsRef<Path>) -> Result<Config, ConfigError> {
        let path = path.as_ref();
        let text = Config::read(path)?;
        let base_dir = path.parent().unwrap_or_else(|| Path::new("."));
        Config::from_yaml_str(&text, base_dir)
    }

    /// [`Config::load`] without the radio budget check (for `flockd check --plan`, which
    /// proposes the dongles of a swarm that does not fit its current ones), and the text read.
    pub fn load_for_plan(path: impl AsRef<Path>) -> Result<(Config, String), ConfigError> {
        let path = path.as_ref();
        let text = Config::read(path)?;
        let base_dir = path.parent().unwrap_or_else(|| Path::new("."));
        limits::check(&text, "the config text")?;
        let raw: raw::RawConfig = serde_yaml::from_str(&text)?;
        Ok((validate::validate(raw, base_dir, false)?, text))
    }

    /// A config file's text, read up to the size limit.
    pub fn read(path: &Path) -> Result<String, ConfigError> {
        let io = |source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        };
        // Never read more than the limit (a huge file is refused by its size, not slurped).
        let f = std::fs::File::open(path).map_err(io)?;
        let len = f.metadata().map_err(io)?.len();
        if len > limits::MAX_CONFIG_BYTES {
            return Err(limits::LimitError::TooLarge {
                what: path.display().to_string(),
                bytes: len,
                max: limits::MAX_CONFIG_BYTES,
            }
            .into());
        }
        let mut text = String::new();
        std::io::Read::read_to_string(
            &mut std::io::Read::take(f, limits::MAX_CONFIG_BYTES + 1),
            &mut text,
        )
        .map_err(io)?;
        Ok(text)
    }

    /// Parse and validate YAML text; relative paths are resolved against `base_dir`.
    pub fn from_yaml_str(text: &str, base_dir: impl AsRef<Path>) -> Result<Config, ConfigError> {
        limits::check(text, "the config text")?;
        let raw: raw::RawConfig = serde_yaml::from_str(text)?;
        validate::validate(raw, base_dir.as_ref(), true)
    }
}
