//! `flockd world CONFIG`: serve the simulated world alone, paced to the wall clock
//! (`crate::sim::serve`), and write where each Crazyflie and the fake Vicon are, then how long it
//! ran and each Crazyflie's datagram counts. A write failure stops the world.

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::sim::serve::{ServeError, WorldOptions};

use super::{load_config, InvalidConfig};

/// The arguments of `flockd world`.
#[derive(Debug, Clone)]
pub struct WorldArgs {
    /// The flockd YAML config.
    pub config: PathBuf,
    /// First UDP port (Crazyflie i is on `port + i`).
    pub port: u16,
    /// Where the fake Vicon sends (default: the config's mocap bind address).
    pub vicon_dest: Option<SocketAddr>,
    /// Stop after this many seconds (finite, >= 0); `None`: until interrupted.
    pub seconds: Option<f64>,
    /// RNG seed.
    pub seed: u64,
    /// Write the true positions to this CSV file.
    pub truth: Option<PathBuf>,
    /// Write the datagram counts every this many seconds.
    pub stats_every: Option<f64>,
}

/// Why `flockd world` failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The config does not load.
    #[error(transparent)]
    Config(#[from] InvalidConfig),
    /// The world could not be built or served.
    #[error("world failed")]
    Serve(#[source] ServeError),
    /// The addresses or the summary could not be written.
    #[error("cannot write the output")]
    Output(#[from] std::io::Error),
}

/// Serve the world as `args` says; write its addresses once bound and a summary when it stops.
pub fn run(args: &WorldArgs, out: &mut dyn Write) -> Result<(), Error> {
    let config = load_config(&args.config)?;
    let opts = WorldOptions {
        base_port: args.port,
        vicon_dest: args.vicon_dest,
        duration: args.seconds.map(flocktime::Duration::from_secs_f64),
        seed: args.seed,
        truth: args.truth.clone(),
        stats_every: args.stats_every.map(flocktime::Duration::from_secs_f64),
        ..Default::default()
    };
    let stop = AtomicBool::new(false);
    let names: Vec<String> = config.robots.iter().map(|r| r.name.clone()).collect();
    let mut ready: std::io::Result<()> = Ok(());
    let out = std::cell::RefCell::new(out);
    let stats = crate::sim::serve::serve(
        &config,
        &opts,
        &stop,
        |addrs, dest, from| {
            ready = write_addresses(&mut **out.borrow_mut(), &names, addrs, dest, from);
            if ready.is_err() {
                stop.store(true, Ordering::Relaxed);
            }
        },
        |t_s, ports| {
            if write_counts(&mut **out.borrow_mut(), &names, t_s, ports).is_err() {
                stop.store(true, Ordering::Relaxed);
            }
        },
    )
    .map_err(Error::Serve)?;
    ready?;
    let out = out.into_inner();
    writeln!(
        out,
        "world stopped after {:.1} s, {} Vicon datagrams sent",
        stats.seconds, stats.vicon_sent
    )?;
    write_counts(out, &names, stats.seconds, &stats.ports)?;
    Ok(())
}

/// One `stats` line per Crazyflie: its datagram counts since the world started.
fn write_counts(
    out: &mut dyn Write,
    names: &[String],
    t_s: f64,
    ports: &[crate::sim::udp_server::UdpPortStats],
) -> std::io::Result<()> {
    for (name, p) in names.iter().zip(ports) {
        writeln!(
            out,
            "stats t={t_s:.3} {name}: {} datagrams received ({} null probes, {} malformed), {} sent",
            p.rx_datagrams, p.probes, p.malformed, p.tx_datagrams
        )?;
    }
    out.flush()
}

fn write_addresses(
    out: &mut dyn Write,
    names: &[String],
    addrs: &[SocketAddr],
    dest: SocketAddr,
    from: SocketAddr,
) -> std::io::Result<()> {
    for (name, a) in names.iter().zip(addrs) {
        writeln!(out, "{name}: udp://{a}")?;
    }
    writeln!(out, "fake Vicon {from} -> {dest}")?;
    out.flush()
}
