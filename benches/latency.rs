//! Live-daemon latency bench: the real threads (mocap, control, radio per dongle) with a fake
//! Vicon sending Tracker UDP datagrams over loopback at 200 Hz and emulated Crazyradio 2.0
//! dongles (inline mode, safelink Crazyflies) behind a timestamping USB wrapper.
//! Measures, per N = 3, 10, 30 (5 UAVs per dongle, what the radio budget allows at 100 Hz), with and without a competing CPU load
//! (two busy-loop `sh` processes on this 2-core machine):
//! * mocap datagram received by the mocap thread → first / last of the N setpoint packets handed
//!   to the USB layer (`bulk_out`), p50/p99/p99.9, with the loop woken by each mocap frame;
//! * control loop period jitter (lateness against `t0 + k·period`), deadline-driven loop;
//! * CPU (% of one core) and RSS of a `flockd run --emulated --headless` process at N = 3 over
//!   `SOAK_S` seconds (default 60; the issue asks for 600).
//!
//! The emulated dongle answers instantly, but the Crazyflie emulation behind it (`cfsim`: nRF51,
//! CRTP services, firmware) runs inside each USB call on the radio thread; the bench reports the
//! latency as measured and net of the time spent inside the emulated USB calls since the frame
//! arrived (the daemon's own software path). A real Crazyradio 2.0 adds ≈0.35 ms per bulk OUT
//! (protocol notes §7.4). The daemon sends no setpoints on the ground, so each case connects,
//! takes off (the fake Vicon raises the bodies to 0.7 m) and measures in flight; loop statistics
//! restart 0.5 s after take-off. Run with
//! `cargo bench -p flockd --bench latency` (env `RUN_S` seconds per case, default 8; `NS=3,10,49`
//! the swarm sizes, default 3, 10, 30; `LATENCY=0` for the soak alone).
//!
//! `PACE=1` gives each emulated dongle its timing model in real time (issue 16): a transfer
//! returns no earlier than the dongle could have finished it (`EmulatedCrazyradio::
//! last_transfer`, the profile's modelled USB + air time, queued behind the one before), so the
//! radio threads wait as on real hardware. Then the bench also reports mocap datagram → last
//! setpoint *on air* (its OUT transfer's modelled end), and the daemon's CPU: the CPU time of
//! its `flockd-*` threads over the case (/proc schedstat) less the time spent inside the
//! emulated dongles and the Crazyflie emulation behind them (wall time inside the emulated
//! calls, which do not block), as % of one core, and the bench process's RSS. The pacing sleeps
//! overshoot by the host's wake-up latency (tens of µs per transfer), which the on-air figure
//! keeps: it is an upper bound.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use flockd::config::Config;
use flockd::mission::OperatorCommand;
use flockd::runtime::stats::Histogram;
use flockd::runtime::{Daemon, DaemonOptions, Trigger};
use flocktime::SystemClock;
use radio::dongle::usb::{DeviceDescriptor, UsbBackend, UsbError};
use radio::dongle::wire::INLINE_OUT_HEADER_LEN;
use radio::dongle::{Crazyradio, DriverConfig, EmulatedCrazyradio};

/// Crazyflies per emulated dongle.
const PER_DONGLE: usize = 5;

#[derive(Default)]
struct Probe {
    rx: Option<Instant>,
    seen: usize,
    n: usize,
    first: Option<Histogram>,
    last: Option<Histogram>,
    /// Time spent inside the emulated dongle (and the Crazyflie emulation behind it) since `rx`.
    emu_us: u64,
    first_net: Option<Histogram>,
    last_net: Option<Histogram>,
    /// Frame received → the last setpoint's OUT transfer done on air (modelled; `PACE=1`).
    last_air: Option<Histogram>,
    /// Wall time inside the emulated dongles since the bench started counting, µs.
    emu_total_us: u64,
}

type SharedProbe = Arc<Mutex<Probe>>;

struct Timed {
    inner: EmulatedCrazyradio,
    probe: SharedProbe,
    /// Pace transfers to the timing model (`PACE=1`).
    pace: bool,
    /// When the dongle finishes the transfers handed to it so far (modelled).
    free_at: Option<Instant>,
}

impl Timed {
    /// Run `f` on the emulated dongle, charging its duration to the probe's emulator time;
    /// when pacing, return no earlier than the modelled end of the transfer, which is returned.
    fn emu<R>(&mut self, f: impl FnOnce(&mut EmulatedCrazyradio) -> R) -> (R, Instant) {
        let t = Instant::now();
        let r = f(&mut self.inner);
        let us = t.elapsed().as_micros() as u64;
        {
            let mut p = self.probe.lock().unwrap();
            if p.rx.is_some() {
                p.emu_us += us;
            }
            p.emu_total_us += us;
        }
        if !self.pace {
            return (r, Instant::now());
        }
        let start = self.free_at.map_or(t, |f| f.max(t));
        let done = start + self.inner.last_transfer();
        self.free_at = Some(done);
        if let Some(w) = done.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        (r, done)
    }
}

impl UsbBackend for Timed {
    fn descriptor(&self) -> &DeviceDescriptor {
        self.inner.descriptor()
    }
    fn control_out(
        &mut self,
        r: u8,
        v: u16,
        i: u16,
        d: &[u8],
        t: Duration,
    ) -> Result<(), UsbError> {
        self.emu(|e| e.control_out(r, v, i, d, t)).0
    }
    fn control_in(
        &mut self,
        r: u8,
        v: u16,
        i: u16,
        b: &mut [u8],
        t: Duration,
    ) -> Result<usize, UsbError> {
        self.emu(|e| e.control_in(r, v, i, b, t)).0
    }
    fn bulk_out(&mut self, data: &[u8], t: Duration) -> Result<usize, UsbError> {
        let now = Instant::now();
        // Inline mode: 8-byte header, then the CRTP frame; port 3 = legacy RPYT setpoint.
        let mut last_of_frame = None;
        if data
            .get(INLINE_OUT_HEADER_LEN)
            .is_some_and(|h| h >> 4 == 3 && data.len() == INLINE_OUT_HEADER_LEN + 15)
        {
            let mut p = self.probe.lock().unwrap();
            if let Some(rx) = p.rx {
                p.seen += 1;
                let us = (now - rx).as_micros() as u64;
                let net = us.saturating_sub(p.emu_us);
                if p.seen == 1 {
                    p.first.as_mut().unwrap().record(us);
                    p.first_net.as_mut().unwrap().record(net);
                }
                if p.seen == p.n {
                    p.last.as_mut().unwrap().record(us);
                    p.last_net.as_mut().unwrap().record(net);
                    p.rx = None;
                    last_of_frame = Some(rx);
                }
            }
        }
        let (r, done) = self.emu(|e| e.bulk_out(data, t));
        if let (Some(rx), true) = (last_of_frame, self.pace) {
            let us = done.saturating_duration_since(rx).as_micros() as u64;
            self.probe
                .lock()
                .unwrap()
                .last_air
                .as_mut()
                .unwrap()
                .record(us);
        }
        r
    }
    fn bulk_in(&mut self, b: &mut [u8], t: Duration) -> Result<usize, UsbError> {
        self.emu(|e| e.bulk_in(b, t)).0
    }
}

/// Records the host time each frame left the socket.
struct TimedSource {
    inner: vicon::udp::source::UdpObjectSource<SystemClock>,
    probe: SharedProbe,
    last_frame: u32,
}

impl vicon::MocapSource for TimedSource {
    fn recv_timeout(
        &mut self,
        timeout: flocktime::Duration,
    ) -> Result<Option<&vicon::MocapFrame>, vicon::Error> {
        let r = self.inner.recv_timeout(timeout)?;
        if let Some(f) = r {
            // Only the first datagram of a frame (N > 10 needs several: 1024-byte datagrams).
            if f.frame_no != self.last_frame {
                self.last_frame = f.frame_no;
                let mut p = self.probe.lock().unwrap();
                p.rx = Some(Instant::now());
                p.seen = 0;
                p.emu_us = 0;
            }
        }
        Ok(r)
    }
    fn stats(&self) -> vicon::RxStats {
        self.inner.stats()
    }
}

fn config(n: usize) -> Config {
    let mut y = String::from("robots:\n");
    for i in 0..n {
        let (x, yy) = (-1.4 + 0.4 * (i % 8) as f64, -1.4 + 0.4 * (i / 8) as f64);
        y += &format!(
            "  cf{}:\n    uri: radio://{}/80/2M/E7E7E7E7{:02X}\n    initial_position_m: [{x:.1}, {yy:.1}, 0.0]\n    offset_m: [{x:.1}, {yy:.1}, 0.0]\n",
            i + 1,
            i / PER_DONGLE,
            0x10 + i
        );
    }
    y += "radio:\n  dongles:\n";
    for d in 0..n.div_ceil(PER_DONGLE) {
        y += &format!("    - {{ dongle: {d}, kind: crazyradio2, inline_mode: true }}\n");
    }
    y += "mocap:\n  kind: vicon-udp\n  bind: 127.0.0.1:0\n  allowed_sender: 127.0.0.1\ngraph:\n  adjacency:\n";
    for i in 0..n {
        let row: Vec<&str> = (0..n)
            .map(|j| {
                if j != i && (j == (i + 1) % n || i == (j + 1) % n) {
                    "1"
                } else {
                    "0"
                }
            })
            .collect();
        y += &format!("    - [{}]\n", row.join(", "));
    }
    y += &format!(
        "  pinning: [{}]\n  leader_m: [0.0, 0.0, 0.7]\n",
        vec!["1"; n].join(", ")
    );
    let mut c = Config::from_yaml_str(&y, ".").expect("bench config");
    c.mission.script.clear();
    c
}

struct CaseResult {
    first: Histogram,
    last: Histogram,
    first_net: Histogram,
    last_net: Histogram,
    last_air: Histogram,
    /// The daemon threads' CPU less the emulation's, % of one core, and the process RSS, MB.
    cpu_pct: f64,
    rss_mb: f64,
    jitter_p99_us: u64,
    jitter_max_us: u64,
    misses: u64,
    frames: u64,
    state: &'static str,
}

/// CPU time of this process's `flockd-*` threads (the daemon's), ns.
fn daemon_threads_cpu_ns() -> u64 {
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return 0;
    };
    dir.flatten()
        .filter(|t| {
            std::fs::read_to_string(t.path().join("comm")).is_ok_and(|c| c.starts_with("flockd-"))
        })
        .filter_map(|t| {
            std::fs::read_to_string(t.path().join("schedstat"))
                .ok()?
                .split_whitespace()
                .next()?
                .parse::<u64>()
                .ok()
        })
        .sum()
}

fn run_case(n: usize, trigger: Trigger, secs: u64, pace: bool) -> CaseResult {
    let c = config(n);
    let probe: SharedProbe = Arc::new(Mutex::new(Probe {
        n,
        first: Some(Histogram::new(20_000)),
        last: Some(Histogram::new(20_000)),
        first_net: Some(Histogram::new(20_000)),
        last_net: Some(Histogram::new(20_000)),
        last_air: Some(Histogram::new(50_000)),
        ..Probe::default()
    }));
    // The `flockd run --emulated` dongles (cfsim Crazyflies on a test stand, their firmware on
    // the host's clock: the connect handshake, TOCs and battery telemetry answer, so preflight
    // passes), each behind the timestamping wrapper.
    let dongles: Vec<_> = flockd::runtime::emulated::emulated_radios(&c, 1)
        .into_iter()
        .map(|(sel, emu)| {
            let timed = Timed {
                inner: emu,
                probe: Arc::clone(&probe),
                pace,
                free_at: None,
            };
            (
                sel,
                Crazyradio::open(timed, DriverConfig::default()).unwrap(),
            )
        })
        .collect();
    let clock = SystemClock::new();
    let src = vicon::udp::source::UdpObjectSource::bind(
        vicon::udp::source::UdpSourceConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            ..Default::default()
        },
        clock.clone(),
    )
    .unwrap();
    let addr = src.local_addr().unwrap();
    let mocap = Box::new(TimedSource {
        inner: src,
        probe: Arc::clone(&probe),
        last_frame: 0,
    });
    let opts = DaemonOptions {
        trigger,
        ..DaemonOptions::default()
    };
    let handle = Daemon::build(&c, Arc::new(clock), dongles, Some(mocap), &opts)
        .unwrap()
        .spawn()
        .unwrap();
    // Fake Vicon: 200 Hz on absolute deadlines.
    let stop = Arc::new(AtomicBool::new(false));
    let st = Arc::clone(&stop);
    let climbing = Arc::new(AtomicBool::new(false));
    let cl = Arc::clone(&climbing);
    let names: Vec<String> = c.robots.iter().map(|r| r.mocap_name.clone()).collect();
    let pos: Vec<[f64; 3]> = c
        .robots
        .iter()
        .map(|r| {
            [
                r.initial_position_m.x * 1000.0,
                r.initial_position_m.y * 1000.0,
                0.0,
            ]
        })
        .collect();
    let sender = std::thread::spawn(move || {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let t0 = Instant::now();
        let mut buf = [0u8; vicon::udp::wire::MAX_DATAGRAM_LEN];
        let mut k = 0u32;
        let mut z_mm = 0.0f64;
        while !st.load(Ordering::SeqCst) {
            k += 1;
            let d = f64::from(k % 7) * 0.1;
            // After take-off the bodies rise at 0.4 m/s to 0.7 m and hover there, so the
            // mission reaches Hover and the daemon keeps streaming setpoints.
            if cl.load(Ordering::SeqCst) {
                z_mm = (z_mm + 2.0).min(700.0);
            }
            let items: Vec<vicon::udp::wire::ObjectItem<'_>> = names
                .iter()
                .zip(pos.iter())
                .map(|(nm, p)| vicon::udp::wire::ObjectItem {
                    name: nm,
                    trans_mm: [p[0] + d, p[1], p[2] + z_mm + d],
                    rot_xyz_rad: [0.0, 0.0, 0.0],
                })
                .collect();
            for chunk in items.chunks(10) {
                let len = vicon::udp::wire::emit(k, chunk, None, &mut buf).unwrap();
                let _ = sock.send_to(&buf[..len], addr);
            }
            let next = t0 + Duration::from_micros(5000 * u64::from(k));
            if let Some(w) = next.checked_duration_since(Instant::now()) {
                std::thread::sleep(w);
            }
        }
    });
    // Connect (handshake, TOCs, telemetry block), then take off: on the ground the daemon sends
    // no setpoints. Up to 20 s for every link to answer with a protocol version and a battery
    // reading, its supervisor past its pre-flight checks (preflight refuses a Crazyflie without).
    let may_fly = |u: &flockd::runtime::status::UavStatusRow| {
        u.link
            .supervisor
            .is_some_and(|b| !radio::crtp::supervisor::SupervisorState::new(b).blocks_flight())
    };
    let ready = |v: &flockd::runtime::status::StatusView| {
        v.uavs.len() == n
            && v.uavs.iter().all(|u| {
                u.link.connected
                    && u.link.proto.is_some()
                    && u.link.battery_v.is_some()
                    && may_fly(u)
            })
    };
    let t_connect = Instant::now();
    while !ready(&handle.operator().status()) && t_connect.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let v = handle.operator().status();
    if !ready(&v) {
        let up = v.uavs.iter().filter(|u| u.link.connected).count();
        let names = |lacks: &dyn Fn(&flockd::runtime::status::UavStatusRow) -> bool| {
            let out: Vec<&str> = v
                .uavs
                .iter()
                .filter(|u| lacks(u))
                .map(|u| u.name.as_str())
                .collect();
            out
        };
        let no_proto = names(&|u| u.link.proto.is_none());
        let no_battery = names(&|u| u.link.battery_v.is_none());
        let no_fly = names(&|u| !may_fly(u));
        println!(
            "N = {n}: not ready after 20 s ({up} of {} links connected; no protocol version: {no_proto:?}; no battery: {no_battery:?}; supervisor not ready: {no_fly:?}); taking off anyway",
            v.uavs.len()
        );
    }
    std::thread::sleep(Duration::from_millis(500));
    handle.operator().command(OperatorCommand::TakeOff);
    std::thread::sleep(Duration::from_millis(300));
    climbing.store(true, Ordering::SeqCst);
    // Steady state only: the loop statistics restart once the take-off is under way (the
    // connect phase, with TOC downloads and thread start-up, is not what the goal is about).
    std::thread::sleep(Duration::from_millis(500));
    handle.operator().life().request_stats_reset();
    let cpu0 = daemon_threads_cpu_ns();
    let emu0 = probe.lock().unwrap().emu_total_us;
    let t_cpu = Instant::now();
    std::thread::sleep(Duration::from_secs(secs));
    let cpu_ns = daemon_threads_cpu_ns().saturating_sub(cpu0);
    let emu_ns = (probe.lock().unwrap().emu_total_us - emu0) * 1000;
    let cpu_pct = cpu_ns.saturating_sub(emu_ns) as f64 / t_cpu.elapsed().as_nanos() as f64 * 100.0;
    let rss_mb = proc_rss_kb(std::process::id()).unwrap_or(0) as f64 / 1024.0;
    let view = handle.operator().status();
    let state = view.state;
    if !view.last_refusal.is_empty() {
        println!(
            "N = {n}: take-off refused: {}",
            view.last_refusal.join("; ")
        );
    }
    if !matches!(state, "hover" | "consensus" | "waypoint") {
        // Say why the swarm is not flying (the figures of this case are then empty).
        for (t, msg) in &view.failsafes {
            println!("N = {n}: not flying ({state}); failsafe at {t:.1} s: {msg}");
        }
    }
    let frames = handle.counters().mocap_frames.load(Ordering::Relaxed);
    stop.store(true, Ordering::SeqCst);
    sender.join().unwrap();
    let report = handle.shutdown();
    let l = report.loop_stats.unwrap_or_default();
    let mut p = probe.lock().unwrap();
    CaseResult {
        first: p.first.take().unwrap(),
        last: p.last.take().unwrap(),
        first_net: p.first_net.take().unwrap(),
        last_net: p.last_net.take().unwrap(),
        last_air: p.last_air.take().unwrap(),
        cpu_pct,
        rss_mb,
        jitter_p99_us: l.jitter.p99_us,
        jitter_max_us: l.jitter.max_us,
        misses: l.deadline_misses,
        frames,
        state,
    }
}

fn busy_load(on: bool) -> Vec<std::process::Child> {
    if !on {
        return Vec::new();
    }
    // Each loop checks every ~100,000 rounds that the bench still runs, so a bench killed from
    // outside (no chance to kill its children) does not leave the machine loaded.
    let script = format!(
        "while kill -0 {} 2>/dev/null; do i=0; while [ $i -lt 100000 ]; do i=$((i+1)); done; done",
        std::process::id()
    );
    (0..2)
        .map(|_| {
            std::process::Command::new("sh")
                .args(["-c", &script])
                .spawn()
                .unwrap()
        })
        .collect()
}

fn proc_cpu_ticks(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = s.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
}

fn proc_rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn soak(secs: u64) {
    let dir = std::env::temp_dir().join(format!("flockd-soak-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_flockd"))
        .args([
            "run",
            &format!("{root}/config/lab.yaml"),
            "--emulated",
            "--headless",
            "--no-script",
        ])
        .arg("--socket")
        .arg(dir.join("s.sock"))
        .arg("--record-dir")
        .arg(dir.join("run"))
        .env("RUST_LOG", "warn")
        .spawn()
        .unwrap();
    let pid = child.id();
    std::thread::sleep(Duration::from_secs(3));
    let hz = 100.0; // USER_HZ
    let c0 = proc_cpu_ticks(pid).unwrap_or(0);
    let t0 = Instant::now();
    let mut rss = Vec::new();
    let step = (secs / 10).max(1);
    for _ in 0..10 {
        std::thread::sleep(Duration::from_secs(step));
        rss.push(proc_rss_kb(pid).unwrap_or(0));
    }
    let c1 = proc_cpu_ticks(pid).unwrap_or(0);
    let cpu = (c1 - c0) as f64 / hz / t0.elapsed().as_secs_f64() * 100.0;
    let _ = std::process::Command::new("kill")
        .arg(pid.to_string())
        .status();
    let _ = child.wait();
    println!(
        "\nflockd run --emulated --headless, N = 3, {} s: CPU {:.1} % of one core; RSS (MB) every {} s: {}",
        t0.elapsed().as_secs(),
        cpu,
        step,
        rss.iter()
            .map(|k| format!("{:.1}", *k as f64 / 1024.0))
            .collect::<Vec<_>>()
            .join(" ")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn main() {
    let secs: u64 = std::env::var("RUN_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(8);
    let soak_s: u64 = std::env::var("SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    println!("live daemon latency, {secs} s per case, fake Vicon 200 Hz over loopback UDP, emulated CR2 inline");
    println!(
        "{:<5} {:>3} | {:>24} | {:>24} | {:>18} | {:>6}",
        "load",
        "N",
        "rx→first setpoint p50/p99/p99.9 us",
        "rx→last setpoint",
        "jitter p99/max us",
        "misses"
    );
    // `NS=3,10,30,49`: the swarm sizes (default 3, 10, 30).
    let sizes: Vec<usize> = std::env::var("NS")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .filter(|v: &Vec<usize>| !v.is_empty())
        .unwrap_or_else(|| vec![3, 10, 30]);
    // `LATENCY=0` runs the soak only.
    let latency = std::env::var("LATENCY").map_or(true, |v| v != "0");
    let pace = std::env::var("PACE").is_ok_and(|v| v == "1");
    for load in [false, true].into_iter().filter(|_| latency) {
        let mut kids = busy_load(load);
        for &n in &sizes {
            let a = run_case(n, Trigger::MocapOrDeadline, secs, pace);
            let b = run_case(n, Trigger::Deadline, secs, pace);
            let (f, l) = (a.first.percentiles(), a.last.percentiles());
            let (fnet, lnet) = (a.first_net.percentiles(), a.last_net.percentiles());
            println!(
                "{:<5} {:>3} | {:>6}/{:>6}/{:>6} (n={:>4}) | {:>6}/{:>6}/{:>6} | {:>8}/{:>8} | {:>6}   (frames {}, end state {}/{})",
                if load { "busy" } else { "idle" },
                n,
                f.p50_us,
                f.p99_us,
                f.p999_us,
                f.count,
                l.p50_us,
                l.p99_us,
                l.p999_us,
                b.jitter_p99_us,
                b.jitter_max_us,
                b.misses,
                a.frames,
                a.state,
                b.state
            );
            println!(
                "{:<5} {:>3} | net of emulator time: first {:>6}/{:>6}/{:>6}, last {:>6}/{:>6}/{:>6}",
                "",
                "",
                fnet.p50_us,
                fnet.p99_us,
                fnet.p999_us,
                lnet.p50_us,
                lnet.p99_us,
                lnet.p999_us
            );
            if pace {
                let air = a.last_air.percentiles();
                println!(
                    "{:<5} {:>3} | paced: rx→last setpoint on air {:>6}/{:>6}/{:>6} (n={:>4}); daemon CPU net of emulation {:.1} / {:.1} % of one core (mocap-triggered / deadline), bench RSS {:.1} MB",
                    "",
                    "",
                    air.p50_us,
                    air.p99_us,
                    air.p999_us,
                    air.count,
                    a.cpu_pct,
                    b.cpu_pct,
                    a.rss_mb.max(b.rss_mb)
                );
            }
        }
        for k in &mut kids {
            let _ = k.kill();
            let _ = k.wait();
        }
    }
    soak(soak_s);
}
