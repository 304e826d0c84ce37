//! Receive-to-slot latency over loopback: a paced 200 Hz fake Vicon (3 bodies, real time) sends
//! from one thread; a receiver thread decodes and writes each frame into a latest-value slot
//! (Mutex<MocapFrame>). Latency = slot-write time − the sender's timestamp taken just before the
//! send syscall (one shared monotonic clock). Covers send syscall, kernel loopback, wake-up,
//! decode and the slot write. Run: `cargo bench -p flockd-vicon --bench rx_latency`
//! (`VICON_BENCH_SECS` overrides the 10 s per protocol).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::{Clock, Duration, SystemClock};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use vicon::ds::client::{DataStreamConfig, DataStreamSource};
use vicon::fake::ds_server::DataStreamServer;
use vicon::fake::udp::UdpSender;
use vicon::fake::{FakeVicon, NoiseModel, Scripted};
use vicon::udp::source::{UdpObjectSource, UdpSourceConfig};
use vicon::{MocapFrame, MocapSource};

fn lo() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 0))
}

struct Run {
    sent: u32,
    lat_us: Vec<u64>,
}

fn receive<S: MocapSource>(
    mut src: S,
    clock: SystemClock,
    stamps: Arc<Vec<AtomicU64>>,
    frames: u32,
) -> Vec<u64> {
    let slot = Mutex::new(MocapFrame::default());
    let mut lat = Vec::with_capacity(frames as usize);
    let mut idle = 0;
    while lat.len() < frames as usize && idle < 20 {
        match src.recv_timeout(Duration::from_millis(100)) {
            Ok(Some(f)) => {
                idle = 0;
                let no = f.frame_no;
                *slot.lock().unwrap() = *f;
                let t = clock.now().as_micros();
                let sent = stamps
                    .get(no as usize)
                    .map_or(0, |s| s.load(Ordering::Acquire));
                lat.push(t.saturating_sub(sent));
            }
            _ => idle += 1,
        }
    }
    lat
}

fn paced<F: FnMut(&vicon::fake::OutFrame)>(
    frames: u32,
    clock: &SystemClock,
    stamps: &[AtomicU64],
    mut send: F,
) -> u32 {
    let mut gen = FakeVicon::new(Scripted::circles(3), NoiseModel::default(), 200.0, 1, 1);
    let mut out = Vec::new();
    let t0 = clock.now();
    let mut sent = 0;
    for k in 0..frames {
        clock.sleep_until(t0 + gen.period() * k);
        gen.step(&mut out);
        for f in &out {
            stamps[f.frame_no as usize].store(clock.now().as_micros(), Ordering::Release);
            send(f);
            sent += 1;
        }
    }
    sent
}

fn udp(frames: u32) -> Run {
    let clock = SystemClock::new();
    let stamps: Arc<Vec<AtomicU64>> =
        Arc::new((0..=frames + 1).map(|_| AtomicU64::new(0)).collect());
    let mut tx = UdpSender::bind(lo(), lo()).unwrap();
    let cfg = UdpSourceConfig {
        bind: lo(),
        sender_port: Some(tx.local_addr().unwrap().port()),
        ..Default::default()
    };
    let rx = UdpObjectSource::bind(cfg, clock.clone()).unwrap();
    tx.set_dest(rx.local_addr().unwrap());
    let (c2, s2) = (clock.clone(), Arc::clone(&stamps));
    let h = std::thread::Builder::new()
        .name("mocap".into())
        .spawn(move || receive(rx, c2, s2, frames))
        .unwrap();
    let sent = paced(frames, &clock, &stamps, |f| {
        tx.send(f.frame_no, &f.bodies).unwrap()
    });
    Run {
        sent,
        lat_us: h.join().unwrap(),
    }
}

fn datastream(frames: u32) -> Run {
    let clock = SystemClock::new();
    let stamps: Arc<Vec<AtomicU64>> =
        Arc::new((0..=frames + 1).map(|_| AtomicU64::new(0)).collect());
    let server = DataStreamServer::bind(lo(), false).unwrap();
    let cfg = DataStreamConfig {
        server: server.local_addr().unwrap(),
        ..Default::default()
    };
    let (c2, s2) = (clock.clone(), Arc::clone(&stamps));
    let h = std::thread::Builder::new()
        .name("mocap".into())
        .spawn(move || receive(DataStreamSource::new(cfg, c2.clone()), c2, s2, frames))
        .unwrap();
    let mut conn = server
        .accept_timeout(Duration::from_secs(5))
        .unwrap()
        .unwrap();
    let sent = paced(frames, &clock, &stamps, |f| {
        conn.send_frame(f.frame_no, &f.bodies, None).unwrap()
    });
    Run {
        sent,
        lat_us: h.join().unwrap(),
    }
}

fn pct(v: &[u64], p: f64) -> u64 {
    v[((v.len() as f64 - 1.0) * p).round() as usize]
}

fn main() {
    let secs: u32 = std::env::var("VICON_BENCH_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let frames = 200 * secs;
    println!("| protocol | frames sent | received | p50 µs | p99 µs | max µs |");
    println!("|---|---|---|---|---|---|");
    for (name, run) in [
        ("Tracker UDP", udp as fn(u32) -> Run),
        ("DataStream (ServerPush)", datastream),
    ] {
        let mut r = run(frames);
        r.lat_us.sort_unstable();
        let got = r.lat_us.len();
        println!(
            "| {name} | {} | {got} ({:.2} %) | {} | {} | {} |",
            r.sent,
            100.0 * got as f64 / f64::from(r.sent),
            pct(&r.lat_us, 0.5),
            pct(&r.lat_us, 0.99),
            r.lat_us.last().copied().unwrap_or(0)
        );
    }
}
