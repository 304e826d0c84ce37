//! The flockd command line: parses arguments (clap), sets up tracing (stderr, `RUST_LOG`, default
//! `info`), and hands off to the library. Errors are printed with their whole chain and exit 1.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use flockd::config::Config;

/// Ground-station daemon for Crazyflie formations (trust-weighted sliding-mode consensus).
#[derive(Debug, Parser)]
#[command(name = "flockd", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Validate a config file and print what it means (robots, graph, eig(L+G), gains).
    Check {
        /// The flockd YAML config.
        config: PathBuf,
    },
    /// List Crazyradio dongles and, with --channels, the Crazyflies that answer.
    Scan {
        /// Channels to probe, e.g. `0-125` or `80`; omit to only list dongles.
        #[arg(long, value_parser = flockd::scan::parse_channels)]
        channels: Option<std::ops::RangeInclusive<u8>>,
        /// Data rates to probe (repeatable).
        #[arg(long = "rate", value_parser = flockd::scan::parse_rate, default_values = ["2M"])]
        rates: Vec<radio::dongle::RateCode>,
        /// Addresses to probe, hex (repeatable).
        #[arg(long = "address", value_parser = flockd::scan::parse_address, default_values = ["E7E7E7E7E7"])]
        addresses: Vec<[u8; 5]>,
    },
}

fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // A second init (never in this binary) would fail; ignoring that is harmless.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

fn check(path: &PathBuf) -> anyhow::Result<()> {
    let config =
        Config::load(path).with_context(|| format!("config {} is invalid", path.display()))?;
    tracing::debug!(robots = config.robots.len(), "config loaded");
    print!(
        "{}",
        flockd::check::report(&config, &path.display().to_string())
    );
    Ok(())
}

fn scan(req: flockd::scan::ScanRequest) -> anyhow::Result<()> {
    let out = flockd::scan::run(&req).context("scan failed")?;
    print!("{out}");
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_tracing();
    let result = match &cli.command {
        Command::Check { config } => check(config),
        Command::Scan {
            channels,
            rates,
            addresses,
        } => scan(flockd::scan::ScanRequest {
            channels: channels.clone(),
            rates: rates.clone(),
            addresses: addresses.clone(),
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
