//! `flockd world CONFIG`: the simulated world alone, paced to the wall clock — each emulated
//! Crazyflie served on `udp://127.0.0.1:<base>+i` (cflib's SITL format) and the fake Vicon
//! streaming Tracker UDP datagrams to the config's mocap address — so any client (`flockd run`
//! in another process, cflib, cfclient) can fly it. Sockets for the Vicon side live here.

use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};

use flocktime::{Clock, Duration, SystemClock};

use super::udp_server::{UdpCfServer, UdpServerConfig};
use super::world::{UdpFacing, World, WorldError};
use crate::config::{Config, MocapSource, Robot};

/// Options of `flockd world`.
#[derive(Debug, Clone)]
pub struct WorldOptions {
    /// First UDP port (Crazyflie i is on `base_port + i`).
    pub base_port: u16,
    /// Address to serve on.
    pub bind_ip: IpAddr,
    /// Where the fake Vicon sends; default the config's `mocap.bind` (for `vicon-udp`).
    pub vicon_dest: Option<SocketAddr>,
    /// Stop after this long (`None`: until interrupted).
    pub duration: Option<Duration>,
    /// RNG seed.
    pub seed: u64,
    /// Write the true positions here (CSV, every 20 ms), for judging a live run from outside.
    pub truth: Option<std::path::PathBuf>,
    /// Report the ports' counters this often (`serve`'s `on_stats`).
    pub stats_every: Option<Duration>,
}

impl Default for WorldOptions {
    fn default() -> Self {
        WorldOptions {
            base_port: 19850,
            bind_ip: IpAddr::V4(Ipv4Addr::LOCALHOST),
            vicon_dest: None,
            duration: None,
            seed: 1,
            truth: None,
            stats_every: None,
        }
    }
}

/// Why the world could not be served.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Building the world failed.
    #[error("{0}")]
    World(#[from] WorldError),
    /// A socket could not be opened.
    #[error("{what}: {source}")]
    Socket {
        /// Which socket.
        what: String,
        /// Why.
        source: std::io::Error,
    },
    /// The UDP server failed.
    #[error("{0}")]
    Server(#[from] super::udp_server::UdpServerError),
    /// The `--truth` file could not be written.
    #[error("cannot write the truth file {path}: {source}")]
    Truth {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
}

/// What `serve` reports when it stops.
#[derive(Debug, Clone, Default)]
pub struct ServeStats {
    /// Wall seconds served.
    pub seconds: f64,
    /// Vicon datagrams sent.
    pub vicon_sent: u64,
    /// Vicon datagrams that failed to send.
    pub vicon_errors: u64,
    /// Each Crazyflie's UDP port counters, in config order.
    pub ports: Vec<crate::sim::udp_server::UdpPortStats>,
}

/// Where the fake Vicon sends by default: the config's receiver address (a wildcard bind becomes
/// loopback).
pub fn default_vicon_dest(c: &Config) -> SocketAddr {
    match &c.mocap.source {
        MocapSource::ViconUdp { bind, .. } => {
            let ip = if bind.ip().is_unspecified() {
                IpAddr::V4(Ipv4Addr::LOCALHOST)
            } else {
                bind.ip()
            };
            SocketAddr::new(ip, bind.port())
        }
        _ => SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), 51001),
    }
}

/// Serve the world until `stop` is set (or the duration ends); `on_ready` gets the UDP addresses
/// of the Crazyflies and the Vicon destination once the sockets are bound, `on_stats` the
/// seconds served and every port's counters each `opts.stats_every`.
pub fn serve(
    c: &Config,
    opts: &WorldOptions,
    stop: &AtomicBool,
    on_ready: impl FnOnce(&[SocketAddr], SocketAddr, SocketAddr),
    mut on_stats: impl FnMut(f64, &[crate::sim::udp_server::UdpPortStats]),
) -> Result<ServeStats, ServeError> {
    let mut world = World::standalone(c, opts.seed)?;
    let devices: Vec<UdpFacing> = world.crazyflies().iter().cloned().map(UdpFacing).collect();
    let mut server = UdpCfServer::bind(
        UdpServerConfig {
            bind_ip: opts.bind_ip,
            base_port: opts.base_port,
        },
        devices,
    )?;
    let dest = opts.vicon_dest.unwrap_or_else(|| default_vicon_dest(c));
    let vicon =
        UdpSocket::bind(SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), 0)).map_err(|e| {
            ServeError::Socket {
                what: "fake Vicon socket".into(),
                source: e,
            }
        })?;
    let mut truth = TruthLog::open(opts.truth.as_deref())?;
    let from = vicon.local_addr().map_err(|e| ServeError::Socket {
        what: "fake Vicon socket".into(),
        source: e,
    })?;
    on_ready(&server.local_addrs(), dest, from);
    let clock = SystemClock::new();
    let mut stats = ServeStats::default();
    let mut datagrams = Vec::new();
    let mut ports = Vec::new();
    let mut next_stats = opts.stats_every.map(|d| clock.now() + d);
    while !stop.load(Ordering::Relaxed) {
        let now = clock.now();
        if let (Some(at), Some(every)) = (next_stats, opts.stats_every) {
            if now >= at {
                ports.clear();
                ports.extend((0..server.len()).filter_map(|i| server.stats(i)));
                on_stats(now.as_secs_f64(), &ports);
                next_stats = Some(at + every);
            }
        }
        if opts
            .duration
            .is_some_and(|d| now - flocktime::Instant::ZERO >= d)
        {
            break;
        }
        server.pump(now);
        world.advance_to(now);
        world.take_datagrams(&mut datagrams);
        if let Some(t) = truth.as_mut() {
            t.write(now, &world, &datagrams, &c.robots)?;
        }
        for d in &datagrams {
            match vicon.send_to(d, dest) {
                Ok(_) => stats.vicon_sent += 1,
                Err(_) => stats.vicon_errors += 1,
            }
        }
        server.pump(clock.now());
        clock.sleep_until(now + Duration::from_millis(1));
    }
    stats.seconds = clock.now().as_secs_f64();
    stats.ports = (0..server.len()).filter_map(|i| server.stats(i)).collect();
    if let Some(t) = truth.as_mut() {
        t.flush()?;
    }
    Ok(stats)
}

/// The `--truth` CSV: `t_s,vicon_frame_no,name,x_m,y_m,z_m`, one row per Crazyflie every
/// 20 ms (the frame number is the fake Vicon's latest, so an outside judge can line up
/// attacks with the real stream).
struct TruthLog {
    out: std::io::BufWriter<std::fs::File>,
    path: std::path::PathBuf,
    next: flocktime::Instant,
    frame_no: u32,
    pos: Vec<nalgebra::Vector3<f64>>,
}

impl TruthLog {
    fn open(path: Option<&std::path::Path>) -> Result<Option<Self>, ServeError> {
        let Some(path) = path else {
            return Ok(None);
        };
        let fail = |e| ServeError::Truth {
            path: path.display().to_string(),
            source: e,
        };
        let f = std::fs::File::create(path).map_err(fail)?;
        let mut out = std::io::BufWriter::new(f);
        std::io::Write::write_all(&mut out, b"t_s,vicon_frame_no,name,x_m,y_m,z_m\n")
            .map_err(fail)?;
        Ok(Some(TruthLog {
            out,
            path: path.to_owned(),
            next: flocktime::Instant::ZERO,
            frame_no: 0,
            pos: Vec::new(),
        }))
    }

    fn write(
        &mut self,
        now: flocktime::Instant,
        world: &World,
        datagrams: &[Vec<u8>],
        robots: &[Robot],
    ) -> Result<(), ServeError> {
        if let Some(n) = datagrams
            .last()
            .and_then(|d| d.get(..4))
            .and_then(|b| <[u8; 4]>::try_from(b).ok())
        {
            self.frame_no = u32::from_le_bytes(n);
        }
        if now < self.next {
            return Ok(());
        }
        self.next = now + Duration::from_millis(20);
        world.truth_into(&mut self.pos);
        let fail = |e| ServeError::Truth {
            path: self.path.display().to_string(),
            source: e,
        };
        for (r, p) in robots.iter().zip(&self.pos) {
            std::io::Write::write_fmt(
                &mut self.out,
                format_args!(
                    "{:.3},{},{},{:.4},{:.4},{:.4}\n",
                    now.as_secs_f64(),
                    self.frame_no,
                    r.name,
                    p.x,
                    p.y,
                    p.z
                ),
            )
            .map_err(fail)?;
        }
        std::io::Write::flush(&mut self.out).map_err(fail)
    }

    fn flush(&mut self) -> Result<(), ServeError> {
        std::io::Write::flush(&mut self.out).map_err(|e| ServeError::Truth {
            path: self.path.display().to_string(),
            source: e,
        })
    }
}
