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
    /// Fly the config's swarm in the built-in simulator (lock-step simulated time) and write a
    /// run folder (ticks.csv, trust.csv, events.jsonl, summary.json, plots).
    Sim {
        /// The flockd YAML config (e.g. config/experiment-1.yaml).
        config: PathBuf,
        /// Run folder (default: <recording.out_dir>/<config name>-seed<seed>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// RNG seed (default: the scenario's, else 1).
        #[arg(long)]
        seed: Option<u64>,
        /// Fly the world through the live daemon's real threads in real time (over loopback).
        #[arg(long)]
        realtime: bool,
    },
    /// Feed a run folder's recorded inputs through the controller and mission again and report
    /// whether every output matches the recording exactly.
    Replay {
        /// The run folder (from `flockd sim` or `flockd run`).
        run_dir: PathBuf,
    },
    /// Serve the simulated world alone, paced to the wall clock: each emulated Crazyflie on
    /// udp://127.0.0.1:<port>+i (cflib's SITL format) and the fake Vicon streaming to the config's
    /// mocap address. Fly it with `flockd run` from another process, or cflib.
    World {
        /// The flockd YAML config.
        config: PathBuf,
        /// First UDP port.
        #[arg(long, default_value_t = 19850)]
        port: u16,
        /// Where the fake Vicon sends (default: the config's mocap bind address).
        #[arg(long)]
        vicon_dest: Option<std::net::SocketAddr>,
        /// Stop after this many seconds (default: until interrupted).
        #[arg(long, value_parser = parse_seconds)]
        seconds: Option<f64>,
        /// RNG seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// A fake Vicon: stream scripted bodies (circles) with seeded noise as the Tracker UDP object
    /// stream, or serve them as a DataStream server.
    FakeVicon {
        /// `udp` (send to --dest) or `datastream` (listen on --listen).
        #[arg(long, default_value = "udp")]
        protocol: String,
        /// UDP receiver address.
        #[arg(long, default_value = "127.0.0.1:51001")]
        dest: std::net::SocketAddr,
        /// DataStream listen address.
        #[arg(long, default_value = "127.0.0.1:8801")]
        listen: std::net::SocketAddr,
        /// Frame rate, Hz.
        #[arg(long, default_value_t = 200.0, value_parser = parse_rate_hz)]
        rate_hz: f64,
        /// Number of bodies (cf1, cf2, ... flying circles).
        #[arg(long, default_value_t = 3)]
        bodies: usize,
        /// Gaussian position noise sigma, m.
        #[arg(long, default_value_t = 0.0)]
        noise_m: f64,
        /// Probability that a frame is dropped.
        #[arg(long, default_value_t = 0.0)]
        drop: f64,
        /// Stop after this many seconds.
        #[arg(long, value_parser = parse_seconds)]
        seconds: Option<f64>,
        /// RNG seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Record raw Vicon datagrams (UDP) or packets (DataStream) with receive times, for replay.
    Capture {
        /// `udp` (listen on --bind) or `datastream` (connect to --server).
        #[arg(long, default_value = "udp")]
        protocol: String,
        /// UDP bind address.
        #[arg(long, default_value = "127.0.0.1:51001")]
        bind: std::net::SocketAddr,
        /// Accept UDP datagrams only from this IP.
        #[arg(long, default_value = "127.0.0.1")]
        sender: std::net::IpAddr,
        /// DataStream server.
        #[arg(long, default_value = "127.0.0.1:801")]
        server: std::net::SocketAddr,
        /// Output file.
        #[arg(long)]
        out: PathBuf,
        /// Stop after this many seconds.
        #[arg(long, value_parser = parse_seconds)]
        seconds: Option<f64>,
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
    /// Fly the swarm live: radio threads, 200 Hz control loop, failsafes, keys, control socket.
    Run {
        /// The flockd YAML config.
        config: PathBuf,
        /// No terminal view; status goes to the log (stderr).
        #[arg(long)]
        headless: bool,
        /// Control socket path (default $XDG_RUNTIME_DIR/flockd.sock or /tmp/flockd.sock).
        #[arg(long)]
        socket: Option<PathBuf>,
        /// Ignore the config's mission script: only the operator's keys/commands fly.
        #[arg(long)]
        no_script: bool,
        /// Emulated dongles and mocap (no hardware; the Crazyflies do not fly).
        #[arg(long)]
        emulated: bool,
        /// Run the control tick as soon as a mocap frame arrives (deadlines still apply).
        #[arg(long)]
        mocap_trigger: bool,
        /// Run folder (default: recording.out_dir/run-<unix time>).
        #[arg(long)]
        record_dir: Option<PathBuf>,
        /// Log file while the terminal view is shown.
        #[arg(long, default_value = "flockd.log")]
        log: PathBuf,
    },
    /// Send one command to a running `flockd run` over its control socket.
    Ctl {
        /// takeoff | land | emergency-land | kill | waypoint | consensus | quit | reset | status
        command: String,
        /// Control socket path.
        #[arg(long)]
        socket: Option<PathBuf>,
    },
}

/// A duration in seconds: finite and >= 0 (anything else would panic `Duration::from_secs_f64`).
fn parse_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() && (0.0..=1e9).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} s is not a duration (0..=1e9)"))
    }
}

/// A frame rate in Hz: 1..=10000.
fn parse_rate_hz(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() && (1.0..=10_000.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} Hz is out of 1..=10000"))
    }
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

fn sim(
    path: &PathBuf,
    out: Option<PathBuf>,
    seed: Option<u64>,
    realtime: bool,
) -> anyhow::Result<()> {
    if realtime {
        let config =
            Config::load(path).with_context(|| format!("config {} is invalid", path.display()))?;
        let seed = seed
            .or(config.scenario.as_ref().and_then(|s| s.seed))
            .unwrap_or(1);
        let name = flockd::sim::run::default_name(path);
        let opts = flockd::operator::OperatorOptions {
            headless: true,
            socket: std::env::temp_dir().join(format!("flockd-sim-{}.sock", std::process::id())),
            no_script: false,
            emulated: false,
            mocap_trigger: false,
            record_dir: Some(out.unwrap_or_else(|| {
                config
                    .recording
                    .out_dir
                    .join(format!("{name}-realtime-seed{seed}"))
            })),
        };
        let text = std::fs::read_to_string(path).ok();
        let report = flockd::sim::realtime::run(&config, text, seed, &opts)
            .context("real-time simulation failed")?;
        println!("flockd sim --realtime ended: {:?}", report.reason);
        if let Some(l) = report.loop_stats {
            println!(
                "control loop: {} ticks, period p50 {} us p99 {} us, jitter p99 {} us max {} us, {} deadline misses",
                l.ticks, l.period.p50_us, l.period.p99_us, l.jitter.p99_us, l.jitter.max_us, l.deadline_misses
            );
        }
        return match report.panicked {
            Some(t) => anyhow::bail!("thread {t} panicked"),
            None => Ok(()),
        };
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read config {}", path.display()))?;
    let base = path.parent().unwrap_or_else(|| std::path::Path::new("."));
    let config = Config::from_yaml_str(&text, base)
        .with_context(|| format!("config {} is invalid", path.display()))?;
    let name = flockd::sim::run::default_name(path);
    let opts = flockd::sim::run::SimOptions {
        out_dir: out,
        seed,
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
        ..Default::default()
    };
    let r = flockd::sim::run::run(&config, &text, &name, &opts).context("simulation failed")?;
    print!("{}", flockd::sim::run::report(&name, &r));
    Ok(())
}

fn replay(dir: &std::path::Path) -> anyhow::Result<()> {
    let r =
        flockd::replay::replay(dir).with_context(|| format!("cannot replay {}", dir.display()))?;
    println!(
        "replay {}: {} ticks, {} tick rows and {} trust rows compared, {} mismatches",
        dir.display(),
        r.ticks,
        r.rows,
        r.trust_rows,
        r.mismatches
    );
    if let Some(m) = &r.first_mismatch {
        println!("  first mismatch: {m}");
    }
    if r.exact() {
        println!("  EXACT MATCH");
        Ok(())
    } else {
        anyhow::bail!("replay does not match the recording")
    }
}

fn world(
    path: &std::path::Path,
    port: u16,
    vicon_dest: Option<std::net::SocketAddr>,
    seconds: Option<f64>,
    seed: u64,
) -> anyhow::Result<()> {
    let config =
        Config::load(path).with_context(|| format!("config {} is invalid", path.display()))?;
    let opts = flockd::sim::serve::WorldOptions {
        base_port: port,
        vicon_dest,
        duration: seconds.map(flocktime::Duration::from_secs_f64),
        seed,
        ..Default::default()
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let names: Vec<String> = config.robots.iter().map(|r| r.name.clone()).collect();
    let stats = flockd::sim::serve::serve(&config, &opts, &stop, |addrs, dest| {
        for (name, a) in names.iter().zip(addrs) {
            println!("{name}: udp://{a}");
        }
        println!("fake Vicon -> {dest}");
    })
    .context("world failed")?;
    println!(
        "world stopped after {:.1} s, {} Vicon datagrams sent",
        stats.seconds, stats.vicon_sent
    );
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn fake_vicon(
    protocol: &str,
    dest: std::net::SocketAddr,
    listen: std::net::SocketAddr,
    rate_hz: f64,
    bodies: usize,
    noise_m: f64,
    drop: f64,
    seconds: Option<f64>,
    seed: u64,
) -> anyhow::Result<()> {
    use vicon::fake::{FakeProtocol, FakeViconArgs, NoiseModel, Scripted};
    let protocol = match protocol {
        "udp" => FakeProtocol::Udp {
            bind: std::net::SocketAddr::from(([127, 0, 0, 1], 0)),
            dest,
        },
        "datastream" => FakeProtocol::DataStream {
            listen,
            ignore_push: false,
        },
        other => anyhow::bail!("--protocol {other}: expected udp or datastream"),
    };
    if !(0.0..=1.0).contains(&drop) || !noise_m.is_finite() || noise_m < 0.0 {
        anyhow::bail!("--drop must be in 0..=1 and --noise-m finite and >= 0");
    }
    let args = FakeViconArgs {
        protocol,
        rate_hz,
        duration: seconds.map(std::time::Duration::from_secs_f64),
        bodies: Scripted::circles(bodies),
        noise: NoiseModel {
            gaussian_sigma_m: noise_m,
            frame_drop_prob: drop,
            ..NoiseModel::default()
        },
        seed,
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let stats = vicon::fake::run_fake_vicon(&args, &stop).context("fake Vicon failed")?;
    println!(
        "fake Vicon: {} frames generated, {} sent, {} dropped",
        stats.frames, stats.sent, stats.dropped
    );
    Ok(())
}

fn capture(
    protocol: &str,
    bind: std::net::SocketAddr,
    sender: std::net::IpAddr,
    server: std::net::SocketAddr,
    out: &std::path::Path,
    seconds: Option<f64>,
) -> anyhow::Result<()> {
    use vicon::capture::{CaptureArgs, CaptureInput};
    let input = match protocol {
        "udp" => CaptureInput::Udp(vicon::udp::source::UdpSourceConfig {
            bind,
            sender_ip: sender,
            sender_port: None,
        }),
        "datastream" => CaptureInput::DataStream(vicon::ds::client::DataStreamConfig {
            server,
            ..Default::default()
        }),
        other => anyhow::bail!("--protocol {other}: expected udp or datastream"),
    };
    let args = CaptureArgs {
        input,
        out: out.to_path_buf(),
        duration: seconds.map(std::time::Duration::from_secs_f64),
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let stats = vicon::capture::run_capture(&args, &stop).context("capture failed")?;
    println!("capture: {stats:?} -> {}", out.display());
    Ok(())
}

fn scan(req: flockd::scan::ScanRequest) -> anyhow::Result<()> {
    let out = flockd::scan::run(&req).context("scan failed")?;
    print!("{out}");
    Ok(())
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

fn run(config: &std::path::Path, opts: flockd::operator::OperatorOptions) -> anyhow::Result<()> {
    let report = flockd::operator::run_live(config, &opts)
        .with_context(|| format!("flockd run {} failed", config.display()))?;
    eprintln!("flockd run ended: {:?}", report.reason);
    if let Some(l) = report.loop_stats {
        eprintln!(
            "control loop: {} ticks, period p50 {} us p99 {} us, jitter p99 {} us max {} us, {} deadline misses",
            l.ticks, l.period.p50_us, l.period.p99_us, l.jitter.p99_us, l.jitter.max_us, l.deadline_misses
        );
    }
    match report.panicked {
        Some(t) => anyhow::bail!("thread {t} panicked"),
        None => Ok(()),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match &cli.command {
        Command::Run {
            headless: false,
            log,
            ..
        } => init_tracing_file(log),
        _ => init_tracing(),
    }
    let result = match &cli.command {
        Command::Check { config } => check(config),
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
        } => fake_vicon(
            protocol, *dest, *listen, *rate_hz, *bodies, *noise_m, *drop, *seconds, *seed,
        ),
        Command::Capture {
            protocol,
            bind,
            sender,
            server,
            out,
            seconds,
        } => capture(protocol, *bind, *sender, *server, out, *seconds),
        Command::World {
            config,
            port,
            vicon_dest,
            seconds,
            seed,
        } => world(config, *port, *vicon_dest, *seconds, *seed),
        Command::Replay { run_dir } => replay(run_dir),
        Command::Sim {
            config,
            out,
            seed,
            realtime,
        } => sim(config, out.clone(), *seed, *realtime),
        Command::Scan {
            channels,
            rates,
            addresses,
        } => scan(flockd::scan::ScanRequest {
            channels: channels.clone(),
            rates: rates.clone(),
            addresses: addresses.clone(),
        }),
        Command::Run {
            config,
            headless,
            socket,
            no_script,
            emulated,
            mocap_trigger,
            record_dir,
            log: _,
        } => run(
            config,
            flockd::operator::OperatorOptions {
                headless: *headless,
                socket: socket
                    .clone()
                    .unwrap_or_else(flockd::operator::socket::default_socket_path),
                no_script: *no_script,
                emulated: *emulated,
                mocap_trigger: *mocap_trigger,
                record_dir: record_dir.clone(),
            },
        ),
        Command::Ctl { command, socket } => {
            let path = socket
                .clone()
                .unwrap_or_else(flockd::operator::socket::default_socket_path);
            flockd::operator::socket::ctl(&path, command)
                .map(|r| print!("{r}"))
                .with_context(|| format!("flockd ctl {command} ({})", path.display()))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
