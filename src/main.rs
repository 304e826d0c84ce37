//! The flockd binary: parses the command line (`cli`, clap), sets up tracing (stderr, `RUST_LOG`,
//! default `info`; a log file while `run` shows its terminal view), maps the flags onto the typed
//! arguments of `flockd::cmd` and runs the command. Errors are printed with their whole chain and
//! exit 1. anyhow lives here and nowhere else.

use std::io::IsTerminal as _;
use std::process::ExitCode;

use clap::Parser as _;
use flockd::cmd;
use flockd::operator::{socket::default_socket_path, OperatorOptions};

mod cli;

use cli::{Cli, Command};

fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // A second init (never in this binary) would fail; ignoring that is harmless.
    // Colour only on a terminal (a piped or redirected log gets plain text).
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .try_init();
}

fn init_tracing_file(path: &std::path::Path) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    match std::fs::File::create(path) {
        Ok(f) => {
            let _ = tracing_subscriber::fmt()
                .with_env_filter(filter)
                .with_ansi(false)
                .with_writer(std::sync::Mutex::new(f))
                .try_init();
        }
        Err(_) => init_tracing(),
    }
}

/// The error and its causes, each printed once: a cause whose text the message already holds
/// (an outer error that formats its source into itself) is skipped.
fn chain_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if c.is_empty() || text.contains(&c) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&c);
    }
    text
}

/// Run `command`, writing its report to stdout (`run`'s to stderr: its view owns the terminal).
fn dispatch(command: Command) -> anyhow::Result<()> {
    let out = &mut std::io::stdout();
    match command {
        Command::Check {
            config,
            plan: false,
            ..
        } => cmd::check::run(&cmd::check::CheckArgs { config }, out)?,
        Command::Check {
            config,
            kind,
            out: file,
            ..
        } => cmd::check::plan(&config, kind.as_deref(), file.as_deref(), out)?,
        Command::Sim {
            config,
            out: run_dir,
            seed,
            realtime,
            headless,
            log: _,
            foxglove,
            socket,
            no_script,
        } => {
            let args = cmd::sim::SimArgs {
                foxglove,
                socket,
                no_script,
                config,
                out: run_dir,
                seed,
                realtime,
                progress: std::io::stderr().is_terminal(),
                headless,
            };
            cmd::sim::run(&args, out)?;
        }
        Command::Replay { run_dir } => cmd::replay::run(&cmd::replay::ReplayArgs { run_dir }, out)?,
        Command::RadioNode {
            config,
            node,
            emulated,
            connect,
        } => {
            let args = cmd::radio_node::RadioNodeArgs {
                config,
                node,
                emulated,
                connect,
            };
            cmd::radio_node::run(&args, out)?;
        }
        Command::World {
            config,
            port,
            vicon_dest,
            seconds,
            seed,
            truth,
            stats_every,
        } => {
            let args = cmd::world::WorldArgs {
                config,
                port,
                vicon_dest,
                seconds,
                seed,
                truth,
                stats_every,
            };
            cmd::world::run(&args, out)?;
        }
        Command::FakeVicon {
            protocol,
            dest,
            listen,
            rate_hz,
            bodies,
            noise_m,
            drop,
            seconds,
            seed,
        } => {
            let args = cmd::fake_vicon::FakeArgs {
                protocol: protocol.parse()?,
                dest,
                listen,
                rate_hz,
                bodies,
                noise_m,
                drop,
                seconds,
                seed,
            };
            cmd::fake_vicon::run(&args, out)?;
        }
        Command::Capture {
            protocol,
            bind,
            sender,
            server,
            out: file,
            seconds,
        } => {
            let args = cmd::capture::CaptureArgs {
                protocol: protocol.parse()?,
                bind,
                sender,
                server,
                out: file,
                seconds,
            };
            cmd::capture::run(&args, out)?;
        }
        Command::Scan {
            channels,
            rates,
            addresses,
        } => {
            let req = flockd::scan::ScanRequest {
                channels,
                rates,
                addresses,
            };
            cmd::scan::run(&req, out)?;
        }
        Command::Run {
            config,
            headless,
            socket,
            no_script,
            emulated,
            mocap_trigger,
            record_dir,
            no_record,
            log: _,
            foxglove,
        } => {
            let options = OperatorOptions {
                headless,
                socket: socket.unwrap_or_else(default_socket_path),
                no_script,
                emulated,
                mocap_trigger,
                record_dir,
                no_record,
                config_name: None,
                foxglove,
            };
            cmd::run::run(
                &cmd::run::RunArgs { config, options },
                &mut std::io::stderr(),
            )?;
        }
        Command::Ctl { command, socket } => {
            let socket = socket.unwrap_or_else(default_socket_path);
            let command = command.join(" ");
            cmd::ctl::run(&cmd::ctl::CtlArgs { command, socket }, out)?;
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match &cli.command {
        Command::Run {
            headless: false,
            log,
            ..
        } => init_tracing_file(log),
        // `sim --realtime` on a terminal shows the status view: its log goes to the file.
        Command::Sim {
            realtime: true,
            headless: false,
            log,
            ..
        } if std::io::stdout().is_terminal() => init_tracing_file(log),
        _ => init_tracing(),
    }
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of stdout went away (`flockd check … | head`): nothing left to say.
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            ExitCode::from(141)
        }
        Err(e) => {
            eprintln!("error: {}", chain_text(&e));
            ExitCode::FAILURE
        }
    }
}
