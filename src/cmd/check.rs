//! `flockd check CONFIG`: load a config and write what it means (the report itself is
//! `crate::check::report`; this module only loads, reports and writes).

use std::io::Write;
use std::path::PathBuf;

use super::{load_config, InvalidConfig};

/// The arguments of `flockd check`.
#[derive(Debug, Clone)]
pub struct CheckArgs {
    /// The flockd YAML config.
    pub config: PathBuf,
}

/// Why `flockd check` failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The config does not load.
    #[error(transparent)]
    Config(#[from] InvalidConfig),
    /// The report could not be written.
    #[error("cannot write the report")]
    Output(#[from] std::io::Error),
    /// No radio plan.
    #[error("radio plan: {0}")]
    Plan(String),
}

/// `flockd check CONFIG --plan`: the radio plan for the config's swarm on dongles of `kind`
/// (`crate::plan`), its fragment to `out`, and with `file` the whole planned config, loaded again.
pub fn plan(
    config: &std::path::Path,
    kind: Option<&str>,
    file: Option<&std::path::Path>,
    out: &mut dyn Write,
) -> Result<(), Error> {
    use radio::link::budget::DongleProtocol as P;
    let (c, text) = crate::config::Config::load_for_plan(config).map_err(|e| {
        Error::Config(InvalidConfig {
            path: config.to_path_buf(),
            source: e,
        })
    })?;
    let kind = match kind {
        None => c
            .radio
            .dongles
            .first()
            .map_or(P::Cr2Inline, |d| d.protocol()),
        Some("cr2-inline") => P::Cr2Inline,
        Some("cr2") => P::Cr2Legacy,
        Some("pa-99.55") => P::PaMaster,
        Some("pa-0.53") => P::PaRelease,
        Some(other) => {
            return Err(Error::Plan(format!(
                "unknown dongle kind `{other}`: cr2-inline, cr2, pa-99.55 or pa-0.53"
            )))
        }
    };
    let p = crate::plan::plan(&c, kind).map_err(|e| Error::Plan(e.to_string()))?;
    writeln!(out, "{}", p.summary(&c))?;
    for d in &p.dongles {
        writeln!(
            out,
            "  dongle {} on channel {}: {:.0}% busy, {}",
            d.index,
            d.channel,
            d.utilisation * 100.0,
            d.robots.join(" ")
        )?;
    }
    writeln!(out)?;
    out.write_all(p.fragment().as_bytes())?;
    if let Some(f) = file {
        if std::fs::canonicalize(f).ok() == std::fs::canonicalize(config).ok() {
            return Err(Error::Plan(format!(
                "--out {} is the config itself: write the planned config to a new file",
                f.display()
            )));
        }
        let planned = p
            .apply(&text)
            .map_err(|e| Error::Plan(format!("cannot apply the plan: {e}")))?;
        // What is written must validate (budget included), with its relative paths read as the
        // input's: checked before anything is written.
        let dir_of = |p: &std::path::Path| {
            p.parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or_else(|| std::path::Path::new("."))
                .to_path_buf()
        };
        let base = dir_of(config);
        crate::config::Config::from_yaml_str(&planned, &base).map_err(|e| {
            Error::Plan(format!(
                "the planned config does not validate ({e}); nothing written"
            ))
        })?;
        std::fs::write(f, planned)?;
        if std::fs::canonicalize(dir_of(f)).ok() != std::fs::canonicalize(&base).ok() {
            writeln!(
                out,
                "\nnote: {} is in another folder than {}: its relative paths (robots_from, replay files) are read from its own folder",
                f.display(),
                config.display()
            )?;
        }
        if text.contains("spare_for") {
            writeln!(
                out,
                "\nnote: radio.dongles was replaced: re-add your spare dongles (spare_for)"
            )?;
        }
        writeln!(
            out,
            "\nwrote {} (it validates: flockd check {})",
            f.display(),
            f.display()
        )?;
    }
    Ok(())
}

/// Validate `args.config` and write its report to `out`.
pub fn run(args: &CheckArgs, out: &mut dyn Write) -> Result<(), Error> {
    let config = load_config(&args.config)?;
    tracing::debug!(robots = config.robots.len(), "config loaded");
    let report = crate::check::report(&config, &args.config.display().to_string());
    out.write_all(report.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(rel: &str) -> CheckArgs {
        CheckArgs {
            config: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel),
        }
    }

    #[test]
    fn writes_the_report_of_a_good_config() {
        let mut out = Vec::new();
        run(&at("config/experiment-1.yaml"), &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(
            text.contains("eig(L+G): {0.5624, 3.6365, 8.8011}"),
            "{text}"
        );
    }

    #[test]
    fn a_bad_config_names_the_file_and_keeps_the_cause() {
        let mut out = Vec::new();
        let e = run(&at("fixtures/config/bad/bad-channel.yaml"), &mut out).unwrap_err();
        assert!(out.is_empty());
        assert!(e.to_string().starts_with("config "), "{e}");
        assert!(
            e.to_string().ends_with("bad-channel.yaml is invalid"),
            "{e}"
        );
        let cause = std::error::Error::source(&e).map(ToString::to_string);
        assert!(
            cause.is_some_and(|c| c.contains("channel 130 is out of 0..=125")),
            "{e:?}"
        );
    }
}
