//! The flockd command line, as clap sees it: every subcommand, its flags, defaults and help text,
//! and the value parsers that only the CLI needs. Binary-private; `main.rs` maps these onto the
//! typed arguments of `flockd::cmd`.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

/// Ground-station daemon for Crazyflie formations (trust-weighted sliding-mode consensus).
#[derive(Debug, Parser)]
#[command(name = "flockd", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

// The subcommands; their doc comments are the help text.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate a config file and print what it means (robots, graph, eig(L+G), gains).
    Check {
        /// The flockd YAML config.
        config: PathBuf,
        /// Propose dongles, channels and addresses that carry the swarm (radio budget), and
        /// print them as a config fragment.
        #[arg(long)]
        plan: bool,
        /// With --plan: the dongle kind (cr2-inline, cr2, pa-99.55, pa-0.53; default: the
        /// config's first declared dongle, else cr2-inline).
        #[arg(long, requires = "plan")]
        kind: Option<String>,
        /// With --plan: also write the whole config with the plan applied here (it is loaded
        /// again, so what is written validates).
        #[arg(long, requires = "plan")]
        out: Option<PathBuf>,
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
        /// Fly the world through the live daemon's real threads in real time (over loopback);
        /// on a terminal it shows the operator's status view (keys as in `flockd run`).
        #[arg(long)]
        realtime: bool,
        /// With --realtime: no status view even on a terminal (status goes to the log).
        #[arg(long, requires = "realtime")]
        headless: bool,
        /// With --realtime and the status view: the log file.
        #[arg(long, default_value = "flockd.log")]
        log: PathBuf,
        /// With --realtime: ignore the config's mission script (keys or the control socket fly).
        #[arg(long, requires = "realtime")]
        no_script: bool,
        /// With --realtime: the daemon's control socket (default: a per-process one in $TMPDIR).
        #[arg(long, requires = "realtime")]
        socket: Option<PathBuf>,
        /// With --realtime: serve the live Foxglove view on ADDR (default 127.0.0.1:8765).
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765", requires = "realtime")]
        foxglove: Option<std::net::SocketAddr>,
    },
    /// Feed a run folder's recorded inputs through the controller and mission again and report
    /// whether every output matches the recording exactly.
    Replay {
        /// The run folder (from `flockd sim` or `flockd run`).
        run_dir: PathBuf,
    },
    /// Serve this machine's dongles (or udp:// peers) to a central `flockd run` over Zenoh: the
    /// robots whose `node` is NAME in the same config (needs a build with `--features zenoh`).
    /// Stopping it in flight is a link loss for its Crazyflies: the central daemon lands them
    /// per its link-lost policy.
    RadioNode {
        /// The flockd YAML config (the central daemon's).
        config: PathBuf,
        /// The node's name (`robots.<name>.node`).
        #[arg(long)]
        node: String,
        /// Emulated dongles (no hardware; the Crazyflies do not fly).
        #[arg(long)]
        emulated: bool,
        /// Zenoh endpoint to connect to (repeatable; default: the config's zenoh.listen).
        #[arg(long)]
        connect: Vec<String>,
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
        /// Write every Crazyflie's true position to this CSV every 20 ms
        /// (`t_s,vicon_frame_no,name,x_m,y_m,z_m`), to judge a live run from outside.
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Every this many seconds, write each Crazyflie's datagram counts so far (`stats t=…`
        /// lines), to judge a client's traffic from outside.
        #[arg(long, value_parser = parse_positive_seconds)]
        stats_every: Option<f64>,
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
        /// DataStream server (the default is `flockd fake-vicon`'s; a Vicon PC listens on 801:
        /// `--server VICON_PC:801`).
        #[arg(long, default_value = "127.0.0.1:8801")]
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
        /// Control socket path (default $XDG_RUNTIME_DIR/flockd.sock, else flockd.sock in a private $TMPDIR/flockd-<uid>/).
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
        /// Run folder (default: recording.out_dir/<config>-<YYYYMMDD>-<HHMMSS>, UTC).
        #[arg(long, conflicts_with = "no_record")]
        record_dir: Option<PathBuf>,
        /// Fly without recording (otherwise a run folder that cannot be written stops the start).
        #[arg(long)]
        no_record: bool,
        /// Serve the live Foxglove view (WebSocket, view only) on ADDR (default 127.0.0.1:8765).
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
        foxglove: Option<std::net::SocketAddr>,
        /// Log file while the terminal view is shown.
        #[arg(long, default_value = "flockd.log")]
        log: PathBuf,
    },
    /// Send one command to a running `flockd run` over its control socket.
    Ctl {
        /// takeoff | land [ROBOT] | emergency-land | kill | waypoint | consensus | quit | reset | ack | status
        #[arg(num_args = 1..=2, required = true)]
        command: Vec<String>,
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

/// A period in seconds: 0.1..=1e6.
fn parse_positive_seconds(s: &str) -> Result<f64, String> {
    let v = parse_seconds(s)?;
    if v >= 0.1 {
        Ok(v)
    } else {
        Err(format!("{v} s is too short (at least 0.1)"))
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
