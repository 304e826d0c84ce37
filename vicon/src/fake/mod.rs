//! The fake Vicon: scripted trajectories (or any [`PoseProvider`], e.g. the simulator), seeded
//! measurement-noise models, the frame generator [`FakeVicon`] (pure), and the `flockd fake-vicon`
//! entry point [`run_fake_vicon`]. The sockets are in [`udp`] (object-stream sender) and
//! [`ds_server`] (DataStream server).

pub mod ds_server;
pub mod udp;

use crate::body::{Bodies, Body, BodyName, Quat};
use crate::rot::quat_from_euler_xyz;
use crate::Error;
use flocktime::{Clock, Duration, Instant, SystemClock};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};

/// A scripted body motion. Orientation is yaw only (roll = pitch = 0) unless stated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trajectory {
    /// At rest.
    Static {
        /// Position, m.
        pos_m: [f64; 3],
        /// Yaw, rad.
        yaw_rad: f64,
    },
    /// Horizontal circle at constant speed, facing along the motion.
    Circle {
        /// Centre, m.
        center_m: [f64; 3],
        /// Radius, m.
        radius_m: f64,
        /// Time per revolution, s (negative = clockwise).
        period_s: f64,
        /// Angle at t = 0, rad.
        phase_rad: f64,
    },
    /// Back and forth between two points (triangle wave), constant yaw.
    Line {
        /// One end, m.
        from_m: [f64; 3],
        /// Other end, m.
        to_m: [f64; 3],
        /// Time for one full there-and-back, s.
        period_s: f64,
        /// Yaw, rad.
        yaw_rad: f64,
    },
}

impl Trajectory {
    /// Position (m) and orientation at `t_s` seconds.
    pub fn pose_at(&self, t_s: f64) -> ([f64; 3], Quat) {
        match *self {
            Trajectory::Static { pos_m, yaw_rad } => {
                (pos_m, quat_from_euler_xyz(0.0, 0.0, yaw_rad))
            }
            Trajectory::Circle {
                center_m: c,
                radius_m,
                period_s,
                phase_rad,
            } => {
                let w = if period_s != 0.0 {
                    std::f64::consts::TAU / period_s
                } else {
                    0.0
                };
                let a = phase_rad + w * t_s;
                let pos = [c[0] + radius_m * a.cos(), c[1] + radius_m * a.sin(), c[2]];
                let yaw = a + std::f64::consts::FRAC_PI_2 * w.signum();
                (pos, quat_from_euler_xyz(0.0, 0.0, yaw))
            }
            Trajectory::Line {
                from_m: a,
                to_m: b,
                period_s,
                yaw_rad,
            } => {
                let u = if period_s > 0.0 {
                    (t_s / period_s).rem_euclid(1.0)
                } else {
                    0.0
                };
                let s = if u < 0.5 { 2.0 * u } else { 2.0 - 2.0 * u };
                let pos = [
                    a[0] + s * (b[0] - a[0]),
                    a[1] + s * (b[1] - a[1]),
                    a[2] + s * (b[2] - a[2]),
                ];
                (pos, quat_from_euler_xyz(0.0, 0.0, yaw_rad))
            }
        }
    }
}

/// Gives the true body poses at a time; the simulator implements this later.
pub trait PoseProvider {
    /// Fill `out` with the bodies' poses at `t` since the start.
    fn poses(&mut self, t: Duration, out: &mut Bodies);
}

/// A fixed set of named scripted trajectories.
#[derive(Debug, Clone, PartialEq)]
pub struct Scripted {
    /// The bodies.
    pub bodies: Vec<(BodyName, Trajectory)>,
}

impl Scripted {
    /// `n` bodies `cf1..cfn` on concentric circles (radius 0.5 m + 0.3 m·i, 4 s period, 1 m high).
    pub fn circles(n: usize) -> Self {
        let bodies = (0..n)
            .filter_map(|i| {
                let name = BodyName::from_str(&format!("cf{}", i + 1)).ok()?;
                let traj = Trajectory::Circle {
                    center_m: [0.0, 0.0, 1.0],
                    radius_m: 0.5 + 0.3 * i as f64,
                    period_s: 4.0,
                    phase_rad: i as f64,
                };
                Some((name, traj))
            })
            .collect();
        Scripted { bodies }
    }
}

impl PoseProvider for Scripted {
    fn poses(&mut self, t: Duration, out: &mut Bodies) {
        out.clear();
        for (name, traj) in &self.bodies {
            let (pos_m, quat) = traj.pose_at(t.as_secs_f64());
            if out
                .push(Body {
                    name: *name,
                    pos_m,
                    quat,
                    occluded: false,
                })
                .is_err()
            {
                break;
            }
        }
    }
}

/// Seeded measurement-noise and fault model. All probabilities are per frame (or per body per
/// frame) in 0..=1; the default is noise-free.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NoiseModel {
    /// Gaussian position noise σ per axis, m.
    pub gaussian_sigma_m: f64,
    /// Uniform position noise in ±this per axis, m.
    pub bounded_m: f64,
    /// Probability that a body's sample is an outlier.
    pub outlier_prob: f64,
    /// Size of an outlier jump per axis (random sign), m.
    pub outlier_m: f64,
    /// Probability that a body is left out of a frame (occlusion dropout).
    pub dropout_prob: f64,
    /// Probability that a whole frame is not sent.
    pub frame_drop_prob: f64,
    /// Probability that a frame is held back and sent after `delay_frames` later frames.
    pub delay_prob: f64,
    /// How many frames a delayed frame is held back.
    pub delay_frames: u32,
}

/// Counters of the generator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FakeStats {
    /// Frame numbers generated.
    pub frames: u64,
    /// Frames dropped by `frame_drop_prob`.
    pub dropped: u64,
    /// Frames delayed (sent out of order).
    pub delayed: u64,
    /// Frames actually sent.
    pub sent: u64,
    /// Bodies left out by dropout.
    pub dropouts: u64,
    /// Outlier samples injected.
    pub outliers: u64,
}

/// One frame to put on the wire.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutFrame {
    /// Frame number.
    pub frame_no: u32,
    /// Bodies (noisy; dropouts omitted).
    pub bodies: Bodies,
}

/// The pure, seeded frame generator behind both fake senders.
#[derive(Debug)]
pub struct FakeVicon<P: PoseProvider> {
    provider: P,
    noise: NoiseModel,
    rng: ChaCha8Rng,
    period: Duration,
    next_frame_no: u32,
    k: u64,
    held: Vec<(u64, OutFrame)>,
    truth: Bodies,
    stats: FakeStats,
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller.
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl<P: PoseProvider> FakeVicon<P> {
    /// A generator at `rate_hz` starting at frame number `first_frame_no`, seeded with `seed`.
    pub fn new(
        provider: P,
        noise: NoiseModel,
        rate_hz: f64,
        first_frame_no: u32,
        seed: u64,
    ) -> Self {
        let period = Duration::from_secs_f64(1.0 / rate_hz.clamp(1.0, 10_000.0));
        FakeVicon {
            provider,
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed),
            period,
            next_frame_no: first_frame_no,
            k: 0,
            held: Vec::new(),
            truth: Bodies::new(),
            stats: FakeStats::default(),
        }
    }

    /// Frame period.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// Counters so far.
    pub fn stats(&self) -> FakeStats {
        self.stats
    }

    /// The noise-free poses of the latest generated frame.
    pub fn truth(&self) -> &Bodies {
        &self.truth
    }

    /// Generate the next frame number; `out` receives the frames to send now (none if dropped or
    /// delayed, two when a delayed frame is released). Returns the frame number generated.
    pub fn step(&mut self, out: &mut Vec<OutFrame>) -> u32 {
        out.clear();
        let frame_no = self.next_frame_no;
        self.next_frame_no = frame_no.wrapping_add(1);
        let t = self.period * u32::try_from(self.k).unwrap_or(u32::MAX);
        self.k += 1;
        self.stats.frames += 1;
        self.provider.poses(t, &mut self.truth);
        let n = self.noise;
        let mut bodies = Bodies::new();
        for b in self.truth.as_slice() {
            if n.dropout_prob > 0.0 && self.rng.gen_bool(n.dropout_prob.min(1.0)) {
                self.stats.dropouts += 1;
                continue;
            }
            let mut b = *b;
            for p in b.pos_m.iter_mut() {
                if n.gaussian_sigma_m > 0.0 {
                    *p += n.gaussian_sigma_m * gaussian(&mut self.rng);
                }
                if n.bounded_m > 0.0 {
                    *p += self.rng.gen_range(-n.bounded_m..=n.bounded_m);
                }
            }
            if n.outlier_prob > 0.0 && self.rng.gen_bool(n.outlier_prob.min(1.0)) {
                self.stats.outliers += 1;
                for p in b.pos_m.iter_mut() {
                    *p += if self.rng.gen_bool(0.5) {
                        n.outlier_m
                    } else {
                        -n.outlier_m
                    };
                }
            }
            let _ = bodies.push(b);
        }
        let frame = OutFrame { frame_no, bodies };
        // Release held frames whose time has come (they go out after this one: out of order).
        let k = self.k;
        let dropped = n.frame_drop_prob > 0.0 && self.rng.gen_bool(n.frame_drop_prob.min(1.0));
        let delayed = !dropped && n.delay_prob > 0.0 && self.rng.gen_bool(n.delay_prob.min(1.0));
        if dropped {
            self.stats.dropped += 1;
        } else if delayed {
            self.stats.delayed += 1;
            self.held.push((k + u64::from(n.delay_frames), frame));
        } else {
            out.push(frame);
        }
        let mut i = 0;
        while let Some((due, f)) = self.held.get(i).copied() {
            if due <= k {
                out.push(f);
                self.held.remove(i);
            } else {
                i += 1;
            }
        }
        self.stats.sent += out.len() as u64;
        frame_no
    }
}

/// Which fake server to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FakeProtocol {
    /// Send the Tracker UDP object stream from `bind` to `dest`.
    Udp {
        /// Local address to send from (port 0 = any).
        bind: SocketAddr,
        /// Receiver address.
        dest: SocketAddr,
    },
    /// Serve DataStream on `listen` (one client at a time).
    DataStream {
        /// Listen address (default port 801; use a high port without privileges).
        listen: SocketAddr,
        /// Ignore ServerPush requests (exercises the client's ClientPull fallback).
        ignore_push: bool,
    },
}

/// Arguments of `flockd fake-vicon`.
#[derive(Debug, Clone, PartialEq)]
pub struct FakeViconArgs {
    /// Output protocol and addresses.
    pub protocol: FakeProtocol,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Stop after this long (else only when `stop` is set).
    pub duration: Option<Duration>,
    /// The bodies and their trajectories.
    pub bodies: Scripted,
    /// Noise model.
    pub noise: NoiseModel,
    /// RNG seed.
    pub seed: u64,
}

impl Default for FakeViconArgs {
    fn default() -> Self {
        FakeViconArgs {
            protocol: FakeProtocol::Udp {
                bind: SocketAddr::from(([127, 0, 0, 1], 0)),
                dest: SocketAddr::from(([127, 0, 0, 1], crate::udp::source::DEFAULT_PORT)),
            },
            rate_hz: 200.0,
            duration: None,
            bodies: Scripted::circles(3),
            noise: NoiseModel::default(),
            seed: 1,
        }
    }
}

/// Run the fake Vicon in real time (absolute deadlines `t0 + k·period`) until `stop` is set or the
/// duration ends. Blocking; run it on its own thread. (`flockd fake-vicon …` calls this.)
pub fn run_fake_vicon(args: &FakeViconArgs, stop: &AtomicBool) -> Result<FakeStats, Error> {
    if !(args.rate_hz.is_finite() && args.rate_hz >= 1.0 && args.rate_hz <= 10_000.0) {
        return Err(Error::Config("rate_hz must be within 1..=10000"));
    }
    let clock = SystemClock::new();
    let mut gen = FakeVicon::new(args.bodies.clone(), args.noise, args.rate_hz, 1, args.seed);
    let period = gen.period();
    let t0 = clock.now();
    let end = args.duration.map(|d| t0 + d);
    let mut out = Vec::new();
    let mut deadline = t0;
    let keep_going = |now: Instant| !stop.load(Ordering::Relaxed) && end.map_or(true, |e| now < e);
    match args.protocol {
        FakeProtocol::Udp { bind, dest } => {
            let mut tx = udp::UdpSender::bind(bind, dest)?;
            while keep_going(clock.now()) {
                clock.sleep_until(deadline);
                deadline = deadline + period;
                gen.step(&mut out);
                for f in &out {
                    tx.send(f.frame_no, &f.bodies)?;
                }
            }
        }
        FakeProtocol::DataStream {
            listen,
            ignore_push,
        } => {
            let server = ds_server::DataStreamServer::bind(listen, ignore_push)?;
            server.set_stream_period(period);
            while keep_going(clock.now()) {
                // A client that misbehaves in the handshake (closes, stalls, sends garbage) is
                // dropped; the server goes on serving the next one.
                let mut conn = match server.accept_timeout(Duration::from_millis(50)) {
                    Ok(Some(c)) => c,
                    Ok(None) => continue,
                    Err(e) => {
                        tracing::info!(error = %e, "fake DataStream client dropped in the handshake");
                        continue;
                    }
                };
                deadline = clock.now();
                while keep_going(clock.now()) {
                    clock.sleep_until(deadline);
                    deadline = deadline + period;
                    gen.step(&mut out);
                    let mut lost = false;
                    for f in &out {
                        if conn.send_frame(f.frame_no, &f.bodies, None).is_err() {
                            lost = true;
                        }
                    }
                    if lost {
                        tracing::info!("fake DataStream client went away");
                        break;
                    }
                }
            }
        }
    }
    Ok(gen.stats())
}
