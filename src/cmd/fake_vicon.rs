//! `flockd fake-vicon`: stream scripted bodies (circles) with seeded noise as the Tracker UDP
//! object stream, or serve them as a DataStream server, then write the frame counts (the fake
//! itself is `vicon::fake`).

use std::io::Write;
use std::net::SocketAddr;
use std::sync::atomic::AtomicBool;

use vicon::fake::{FakeProtocol, FakeViconArgs, NoiseModel, Scripted};

use super::Protocol;

/// The arguments of `flockd fake-vicon`.
#[derive(Debug, Clone)]
pub struct FakeArgs {
    /// `Udp`: send to `dest`; `DataStream`: listen on `listen`.
    pub protocol: Protocol,
    /// UDP receiver address.
    pub dest: SocketAddr,
    /// DataStream listen address.
    pub listen: SocketAddr,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Number of bodies (cf1, cf2, ... flying circles).
    pub bodies: usize,
    /// Gaussian position noise sigma, m (finite, >= 0).
    pub noise_m: f64,
    /// Probability that a frame is dropped (0..=1).
    pub drop: f64,
    /// Stop after this many seconds (finite, >= 0); `None`: until interrupted.
    pub seconds: Option<f64>,
    /// RNG seed.
    pub seed: u64,
}

/// Why `flockd fake-vicon` failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// `drop` or `noise_m` is out of range.
    #[error("--drop must be in 0..=1 and --noise-m finite and >= 0")]
    Noise,
    /// The fake could not bind or send.
    #[error("fake Vicon failed")]
    Fake(#[source] vicon::Error),
    /// The summary could not be written.
    #[error("cannot write the summary")]
    Output(#[from] std::io::Error),
}

/// Run the fake Vicon as `args` says; write the frame counts to `out` when it stops.
pub fn run(args: &FakeArgs, out: &mut dyn Write) -> Result<(), Error> {
    let protocol = match args.protocol {
        Protocol::Udp => FakeProtocol::Udp {
            bind: SocketAddr::from(([127, 0, 0, 1], 0)),
            dest: args.dest,
        },
        Protocol::DataStream => FakeProtocol::DataStream {
            listen: args.listen,
            ignore_push: false,
        },
    };
    if !(0.0..=1.0).contains(&args.drop) || !args.noise_m.is_finite() || args.noise_m < 0.0 {
        return Err(Error::Noise);
    }
    let fake = FakeViconArgs {
        protocol,
        rate_hz: args.rate_hz,
        duration: args.seconds.map(std::time::Duration::from_secs_f64),
        bodies: Scripted::circles(args.bodies),
        noise: NoiseModel {
            gaussian_sigma_m: args.noise_m,
            frame_drop_prob: args.drop,
            ..NoiseModel::default()
        },
        seed: args.seed,
    };
    let stop = AtomicBool::new(false);
    let stats = vicon::fake::run_fake_vicon(&fake, &stop).map_err(Error::Fake)?;
    writeln!(
        out,
        "fake Vicon: {} frames generated, {} sent, {} dropped",
        stats.frames, stats.sent, stats.dropped
    )?;
    Ok(())
}
