//! `flockd sim --realtime`: the live daemon's real threads (mocap, 200 Hz control, radio, recorder,
//! operator) fly the simulated world in one process, over loopback: the world serves each
//! emulated Crazyflie on an ephemeral `udp://` port and streams the fake Vicon as Tracker UDP
//! datagrams; the daemon runs a copy of the config whose robots point at those ports and whose
//! mocap listens on loopback. After the scenario's duration it is told to quit (it lands first).

use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use radio::uri::{UdpUri, Uri};

use super::serve::{serve, WorldOptions};
use crate::config::{Config, MocapSource};
use crate::operator::run::{run_live_config, OperatorOptions};
use crate::runtime::daemon::DaemonReport;

/// Why a real-time simulation could not run.
#[derive(Debug, thiserror::Error)]
pub enum RealtimeError {
    /// The world thread failed before it was ready.
    #[error("world: {0}")]
    World(String),
    /// A loopback port could not be found.
    #[error("no free loopback port: {0}")]
    Port(std::io::Error),
    /// The daemon failed.
    #[error("daemon: {0}")]
    Daemon(#[from] crate::operator::OperatorError),
    /// A scripted fault that cannot act in real time (the world serves its Crazyflies over UDP,
    /// without emulated dongles).
    #[error("scenario.faults[{index}]: {kind} cannot act in sim --realtime (the world serves its Crazyflies over udp://, with no emulated dongle); run it without --realtime")]
    UnsupportedFault {
        /// The fault's index.
        index: usize,
        /// Its kind.
        kind: &'static str,
    },
}

/// The config the daemon flies: robots on the world's UDP ports, mocap on `vicon`.
pub fn live_config(c: &Config, cf_addrs: &[SocketAddr], vicon: SocketAddr) -> Config {
    let mut live = c.clone();
    for (r, a) in live.robots.iter_mut().zip(cf_addrs) {
        r.uri = Uri::Udp(UdpUri {
            host: a.ip().to_string(),
            port: a.port(),
        });
    }
    live.mocap.source = MocapSource::ViconUdp {
        bind: vicon,
        allowed_sender: Some(IpAddr::V4(Ipv4Addr::LOCALHOST)),
        allowed_port: None,
    };
    // The daemon expects the simulated Vicon's rate.
    live.mocap.rate_hz = c.scenario.as_ref().map_or(100, |s| s.mocap_rate_hz);
    // The simulator starts its script by itself (no operator at `flockd sim --realtime`).
    live.mission.start = crate::config::types::MissionStart::Auto;
    live
}

/// Run `c` in real time through the live threads; the run folder goes to `opts.record_dir`.
pub fn run(
    c: &Config,
    config_text: Option<String>,
    seed: u64,
    opts: &OperatorOptions,
) -> Result<DaemonReport, RealtimeError> {
    for (index, f) in c.scenario.iter().flat_map(|s| s.faults.iter()).enumerate() {
        let kind = match f.effect {
            crate::config::FaultEffect::LinkOutage => "link-outage",
            crate::config::FaultEffect::LinkLoss { .. } => "link-loss",
            crate::config::FaultEffect::DongleUnplug => "dongle-unplug",
            _ => continue,
        };
        return Err(RealtimeError::UnsupportedFault { index, kind });
    }
    // The daemon binds the Vicon receiver; find it a free loopback port.
    let vicon = UdpSocket::bind(SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), 0))
        .and_then(|s| s.local_addr())
        .map_err(RealtimeError::Port)?;
    let duration =
        c.scenario
            .as_ref()
            .and_then(|s| s.duration)
            .unwrap_or(flocktime::Duration::from_secs_f64(
                super::run::DEFAULT_DURATION_S,
            ));
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = crossbeam::channel::bounded::<Vec<SocketAddr>>(1);
    let world_cfg = c.clone();
    let world_stop = Arc::clone(&stop);
    let world = std::thread::Builder::new()
        .name("flockd-world".into())
        .spawn(move || {
            let wopts = WorldOptions {
                base_port: 0,
                vicon_dest: Some(vicon),
                seed,
                ..WorldOptions::default()
            };
            serve(
                &world_cfg,
                &wopts,
                &world_stop,
                |addrs, _, _| {
                    let _ = tx.send(addrs.to_vec());
                },
                |_, _| {},
            )
            .map_err(|e| e.to_string())
        })
        .map_err(|e| RealtimeError::World(e.to_string()))?;
    let addrs = rx
        .recv_timeout(std::time::Duration::from_secs(5))
        .map_err(|_| RealtimeError::World("the world did not start".into()))?;
    let live = live_config(c, &addrs, vicon);
    // Quit (land, then exit) after the scenario's duration, through the control socket.
    let socket = opts.socket.clone();
    let timer_stop = Arc::clone(&stop);
    let _timer = std::thread::Builder::new()
        .name("flockd-sim-timer".into())
        .spawn(move || {
            let end = std::time::Instant::now() + duration;
            while std::time::Instant::now() < end {
                if timer_stop.load(Ordering::Relaxed) {
                    return;
                }
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
            let _ = crate::operator::socket::ctl(Path::new(&socket), "quit");
        });
    let report = run_live_config(live, config_text, opts);
    stop.store(true, Ordering::Relaxed);
    let _ = world.join();
    Ok(report?)
}
