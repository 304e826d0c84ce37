//! A stand-alone UDP server of emulated Crazyflies, paced to the wall clock, for trying cflib
//! (or any `udp://` client) against the simulator before `flockd world` exists:
//! `cargo run --example sim_cf_server -- --port 19850 --count 1`. Device `i` listens on
//! `port + i`, has radio address `0xE7E7E7E7(i+1)` and boots at x = 0.5·i m.

use clap::Parser;
use flockd::sim::cf::{CfConfig, EmulatedCrazyflie};
use flockd::sim::udp_server::{UdpCfServer, UdpServerConfig};
use flocktime::{Clock, Duration, SystemClock};
use nalgebra::Vector3;
use std::net::IpAddr;
use std::sync::{Arc, Mutex};

#[derive(Parser, Debug)]
#[command(about = "Serve emulated Crazyflies over UDP (cflib SITL format)")]
struct Args {
    /// First UDP port.
    #[arg(long, default_value_t = 19850)]
    port: u16,
    /// Number of Crazyflies.
    #[arg(long, default_value_t = 1)]
    count: u8,
    /// Bind address.
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// Stop after this many seconds (0 = run until killed).
    #[arg(long, default_value_t = 0.0)]
    seconds: f64,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let clock = SystemClock::new();
    let cfs: Vec<Arc<Mutex<EmulatedCrazyflie>>> = (0..args.count)
        .map(|i| {
            let cfg = CfConfig {
                address: 0xE7_E7E7_E700 + u64::from(i) + 1,
                start_pos_m: Vector3::new(0.5 * f64::from(i), 0.0, 0.0),
                ..CfConfig::default()
            };
            Arc::new(Mutex::new(EmulatedCrazyflie::new(cfg, clock.now())))
        })
        .collect();
    let mut server = UdpCfServer::bind(
        UdpServerConfig {
            bind_ip: args.bind,
            base_port: args.port,
        },
        cfs.clone(),
    )?;
    for a in server.local_addrs() {
        println!("serving udp://{a}");
    }
    let mut last = clock.now();
    let mut next_status = last + Duration::from_secs(1);
    loop {
        let now = clock.now();
        let dt_s = (now - last).as_secs_f64().min(0.05);
        last = now;
        for cf in &cfs {
            if let Ok(mut cf) = cf.lock() {
                cf.step(now, dt_s, Vector3::zeros());
            }
        }
        server.pump(now);
        if now >= next_status {
            next_status = now + Duration::from_secs(1);
            for (i, cf) in cfs.iter().enumerate() {
                if let Ok(cf) = cf.lock() {
                    let s = cf.truth();
                    let c = cf.counters();
                    println!(
                        "t={now} cf{i}: z={:.3} m state={:?} rx={} tx={} dropped={}",
                        s.pos_m.z,
                        cf.firmware().supervisor_state(),
                        c.rx_packets,
                        c.tx_packets,
                        c.tx_dropped
                    );
                }
            }
        }
        if args.seconds > 0.0 && now.as_secs_f64() >= args.seconds {
            return Ok(());
        }
        std::thread::sleep(std::time::Duration::from_micros(500));
    }
}
