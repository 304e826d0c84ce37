//! The live daemon's Crazyflie services at connect, against the emulated Crazyflie (real TOCs)
//! behind its nRF51 over the emulated Crazyradio, in simulated time: the telemetry block brings
//! battery voltage and supervisor bits into the link status, a second connect with the same TOC
//! CRC takes the TOC from the disk cache, and `firmware_params` change the Crazyflie's params.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use crate::runtime_support;

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use flockd::runtime::lockstep::{LockStep, Participant};
use flockd::runtime::services::{ServiceStep, SERVICE_TRIES};
use flockd::runtime::{Daemon, DaemonOptions};
use flockd::sim::cf::nrf::Nrf51;
use flockd::sim::cf::{CfConfig, EmulatedCrazyflie};
use flocktime::{Clock, Instant, SimClock};
use nalgebra::Vector3;
use radio::dongle::{
    Crazyradio, DongleModel, DriverConfig, EmulatedCrazyradio, LinkModel, RateCode,
};
use radio::uri::DongleSelector;

type Cf = Arc<Mutex<Nrf51<EmulatedCrazyflie>>>;

struct Run {
    ls: LockStep<EmulatedCrazyradio>,
    cf: Cf,
}

fn cache_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flockd-services-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn start(params: Vec<(String, f64)>, cache: Option<PathBuf>, link: LinkModel) -> Run {
    start_profile(params, cache, link, CfConfig::default().profile)
}

fn start_profile(
    params: Vec<(String, f64)>,
    cache: Option<PathBuf>,
    link: LinkModel,
    profile: cfsim::FirmwareProfile,
) -> Run {
    let mut c = runtime_support::config(1, |_| 0);
    c.robots[0].firmware_params = params;
    let clock = SimClock::new();
    clock.set(Instant::from_millis(1));
    let lane_clock = SimClock::new();
    lane_clock.set(clock.now());
    let mut emu = EmulatedCrazyradio::new(DongleModel::CR2_LATEST, lane_clock.clone(), 11);
    let cfg = CfConfig {
        address: 0xE7_E7E7_E7E1,
        profile,
        ..CfConfig::default()
    };
    let cf = Arc::new(Mutex::new(Nrf51::new(
        EmulatedCrazyflie::new(cfg, clock.now()),
        80,
        RateCode::R2M,
        cfg.address_bytes(),
    )));
    emu.add_peer(Box::new(cf.clone()), link);
    let radio = Crazyradio::open(emu, DriverConfig::default()).unwrap();
    let opts = DaemonOptions {
        toc_cache_dir: cache,
        ..DaemonOptions::default()
    };
    let d = Daemon::build_with_lane_clocks(
        &c,
        Arc::new(clock.clone()),
        vec![(
            DongleSelector::Index(0),
            radio,
            Arc::new(lane_clock.clone()) as Arc<dyn Clock>,
        )],
        None,
        &opts,
    )
    .unwrap();
    Run {
        ls: LockStep::new(d, clock, vec![lane_clock]).unwrap(),
        cf,
    }
}

/// Steps the emulated Crazyflie's physics and firmware every 5 ms.
struct CfStepper {
    cf: Cf,
    last: Option<Instant>,
}

impl Participant for CfStepper {
    fn step(&mut self, now: Instant) -> Instant {
        let dt = self
            .last
            .map_or(0.005, |l| (now - l).as_secs_f64().max(1e-4));
        self.last = Some(now);
        self.cf
            .lock()
            .unwrap()
            .device_mut()
            .step(now, dt, Vector3::zeros());
        now + flocktime::Duration::from_millis(5)
    }
}

impl Run {
    fn run_to(&mut self, t_s: f64) {
        let mut stepper = CfStepper {
            cf: self.cf.clone(),
            last: None,
        };
        self.ls.run_until(Instant::from_secs_f64(t_s), &mut stepper);
    }
    fn link(&self) -> flockd_core::station::LinkStatus {
        *self.ls.radios[0].core().link(0).unwrap()
    }
    fn step(&self) -> ServiceStep {
        self.ls.radios[0].services(0).unwrap().step()
    }
    fn counters(&self) -> flockd::runtime::services::ServiceCounters {
        self.ls.radios[0].services(0).unwrap().counters()
    }
}

#[test]
fn telemetry_block_brings_battery_and_supervisor_into_link_status() {
    let mut r = start(Vec::new(), None, LinkModel::PERFECT);
    r.run_to(2.0);
    assert_eq!(r.step(), ServiceStep::Done, "{:?}", r.counters());
    let l = r.link();
    let v = l.battery_v.expect("battery voltage in link status");
    let truth = r.cf.lock().unwrap().device().battery_v();
    assert!(
        (v - truth).abs() < 0.01 && (4.0..4.3).contains(&v),
        "{v} vs {truth}"
    );
    let sup = l.supervisor.expect("supervisor bits in link status");
    let cf_sup =
        r.cf.lock()
            .unwrap()
            .device()
            .log_value("supervisor.info")
            .unwrap();
    assert_eq!(f64::from(sup), cf_sup);
    assert!(r.counters().toc_item_requests > 0);
    assert_eq!(r.cf.lock().unwrap().device().log_blocks().0, 1);
}

#[test]
fn telemetry_on_2023_02_brings_its_sys_flags_as_supervisor_bits() {
    // 2023.02 has no `supervisor.info` (@2023.02:src/modules/src/supervisor.c logs only
    // sys.canfly / isFlying / isTumbled): the block carries those, and the link status gets them
    // in the bitfield's layout, so preflight can check "can fly" on it too.
    let mut r = start_profile(
        Vec::new(),
        None,
        LinkModel::PERFECT,
        cfsim::FirmwareProfile::V2023_02,
    );
    r.run_to(2.0);
    assert_eq!(r.step(), ServiceStep::Done, "{:?}", r.counters());
    let l = r.link();
    assert!(l.battery_v.is_some_and(|v| (4.0..4.3).contains(&v)));
    let sup = l.supervisor.expect("supervisor bits from the sys flags");
    let cf = r.cf.lock().unwrap();
    let projected = cf.device().firmware().state_bitfield(r.ls.now());
    assert_eq!(sup, projected, "{sup:#x} vs {projected:#x}");
    assert_ne!(sup & (1 << 3), 0, "can fly on the ground: {sup:#x}");
    assert_eq!(cf.device().log_blocks().0, 1);
}

#[test]
fn second_connect_with_same_crc_uses_the_disk_cache() {
    let dir = cache_dir("cache");
    let mut a = start(Vec::new(), Some(dir.clone()), LinkModel::PERFECT);
    let a0 = a.ls.now();
    let mut first_done = None;
    for k in 1..=400 {
        a.run_to(0.001 + 0.005 * f64::from(k));
        if first_done.is_none() && a.step() == ServiceStep::Done {
            first_done = Some(a.ls.now() - a0);
        }
    }
    let first_done = first_done.expect("first connect finishes");
    assert_eq!(a.step(), ServiceStep::Done);
    assert!(a.counters().toc_item_requests > 0);
    let (log_crc, _) = a.cf.lock().unwrap().device().toc_crcs();
    assert!(dir.join(format!("log-{log_crc:08x}.json")).exists());

    let mut b = start(Vec::new(), Some(dir.clone()), LinkModel::PERFECT);
    let t0 = b.ls.now();
    let mut done_at = None;
    for k in 1..=200 {
        b.run_to(0.001 + 0.005 * f64::from(k));
        if b.step() == ServiceStep::Done {
            done_at = Some(b.ls.now());
            break;
        }
    }
    let done_at = done_at.expect("second connect finishes");
    assert_eq!(b.counters().toc_item_requests, 0, "{:?}", b.counters());
    assert_eq!(b.counters().cache_hits, 1);
    eprintln!(
        "connect to telemetry started: {first_done:?} fetching the TOC, {:?} from the cache",
        done_at - t0
    );
    assert!(done_at - t0 < first_done);
    assert!(
        done_at - t0 < flocktime::Duration::from_millis(250),
        "{:?}",
        done_at - t0
    );
    b.run_to(1.5);
    assert!(b.link().battery_v.is_some());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn firmware_params_are_written_by_name_with_the_toc_type() {
    let mut r = start(
        vec![
            ("stabilizer.estimator".into(), 1.0),
            ("locSrv.extPosStdDev".into(), 0.02),
            ("no.suchParam".into(), 1.0),
        ],
        None,
        LinkModel::PERFECT,
    );
    // The firmware's default: 0, "any" (the complementary filter without a positioning deck).
    assert_eq!(
        r.cf.lock().unwrap().device().param("stabilizer.estimator"),
        Some(0.0)
    );
    r.run_to(3.0);
    assert_eq!(r.step(), ServiceStep::Done);
    let cf = r.cf.lock().unwrap();
    assert_eq!(cf.device().param("stabilizer.estimator"), Some(1.0));
    let sd = cf.device().param("locSrv.extPosStdDev").unwrap();
    assert!((sd - 0.02).abs() < 1e-6, "{sd}");
    assert_eq!(r.counters().params_set, 2);
    assert_eq!(r.counters().params_failed, 1);
}

#[test]
fn lossy_link_still_connects_and_a_silent_cf_gives_up() {
    let mut r = start(Vec::new(), None, LinkModel::lossy(0.2, 0.2));
    r.run_to(4.0);
    assert_eq!(r.step(), ServiceStep::Done, "{:?}", r.counters());
    assert!(r.link().battery_v.is_some());

    // The recording safelink CFs of the other runtime tests answer only the version request.
    let c = runtime_support::config(1, |_| 0);
    let mut rig = runtime_support::Rig::new(&c, 1, |_| 0);
    rig.run_to(Instant::from_secs_f64(2.0));
    let s = rig.ls.radios[0].services(0).unwrap();
    assert!(matches!(s.step(), ServiceStep::Failed(_)), "{:?}", s.step());
    assert_eq!(s.counters().sent, 1 + u64::from(SERVICE_TRIES));
    assert_eq!(s.proto().map(|p| p.0), Some(12));
    assert!(
        rig.ls.radios[0].core().link(0).unwrap().link_ok,
        "control link unaffected"
    );
}

#[test]
fn udp_links_get_the_same_services() {
    use flockd::runtime::radio::RadioCore;
    use flockd::runtime::services::ServiceStep as S;
    use flockd::runtime::toc_cache::TocCache;
    use flockd::runtime::wires::Wiring;
    use flockd::sim::udp_server::{UdpCfServer, UdpServerConfig};
    use radio::link::udp::UdpHub;
    use radio::link::udp_lane::UdpLane;
    use std::net::{IpAddr, Ipv4Addr};

    let clock = SimClock::new();
    clock.set(Instant::from_millis(1));
    let cf = Arc::new(Mutex::new(EmulatedCrazyflie::new(
        CfConfig::default(),
        clock.now(),
    )));
    let mut server = UdpCfServer::bind(
        UdpServerConfig {
            bind_ip: IpAddr::V4(Ipv4Addr::LOCALHOST),
            base_port: 0,
        },
        vec![cf.clone()],
    )
    .unwrap();
    let mut hub = UdpHub::new();
    hub.add_peer(&server.local_addrs()[0].to_string()).unwrap();
    let lane = UdpLane::new(hub, flocktime::Duration::from_millis(250));
    let mut core = RadioCore::new(0, lane, vec!["cf1".into()])
        .unwrap()
        .with_services(
            Arc::new(TocCache::new(None)),
            vec![vec![("stabilizer.controller".into(), 2.0)]],
        );
    let wiring = Wiring::new(&[1]);
    let ports = wiring.radio(0).unwrap();
    for i in 0..20_000u32 {
        clock.set(Instant::from_millis(1 + u64::from(i)));
        let now = clock.now();
        server.pump(now);
        while core.service(now, &ports) {}
        server.pump(now);
        if i % 5 == 0 {
            cf.lock().unwrap().step(now, 0.005, Vector3::zeros());
        }
        if core.services(0).unwrap().step() == S::Done && ports.links.get()[0].battery_v.is_some() {
            break;
        }
        std::thread::yield_now();
    }
    assert_eq!(core.services(0).unwrap().step(), S::Done);
    let l = ports.links.get()[0];
    assert!((4.0..4.3).contains(&l.battery_v.unwrap()));
    assert!(l.supervisor.is_some());
    assert_eq!(cf.lock().unwrap().param("stabilizer.controller"), Some(2.0));
}

#[test]
fn firmware_params_come_from_crazyflies_yaml_and_the_flockd_file() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let c =
        flockd::config::Config::load(root.join("fixtures/config/ok/robots-from-crazyswarm.yaml"))
            .unwrap();
    let p = |i: usize| c.robots[i].firmware_params.clone();
    // all: stabilizer.{estimator,controller}; cf3 adds kalman.pNAcc_xy.
    assert_eq!(
        p(0),
        vec![
            ("stabilizer.estimator".to_owned(), 2.0),
            ("stabilizer.controller".to_owned(), 1.0)
        ]
    );
    assert!(p(2).contains(&("kalman.pNAcc_xy".to_owned(), 1.0)));
    assert!(p(2).contains(&("stabilizer.estimator".to_owned(), 2.0)));

    let lab = flockd::config::Config::load(root.join("config/lab.yaml")).unwrap();
    // top level stabilizer.estimator, cf1 adds locSrv.extPosStdDev.
    assert_eq!(
        lab.robots[0].firmware_params,
        vec![
            ("stabilizer.estimator".to_owned(), 2.0),
            ("locSrv.extPosStdDev".to_owned(), 0.01)
        ]
    );
    assert_eq!(
        lab.robots[1].firmware_params,
        vec![("stabilizer.estimator".to_owned(), 2.0)]
    );
}

#[test]
fn services_run_again_after_the_link_comes_back() {
    let mut r = start(Vec::new(), None, LinkModel::PERFECT);
    r.run_to(1.0);
    assert_eq!(r.step(), ServiceStep::Done);
    let sent = r.counters().sent;
    r.cf.lock().unwrap().silent = true;
    r.run_to(2.0);
    assert!(!r.link().link_ok, "link lost while silent");
    r.cf.lock().unwrap().silent = false;
    r.run_to(3.0);
    assert!(r.link().link_ok);
    assert_eq!(r.step(), ServiceStep::Done);
    assert!(r.counters().sent > sent, "set up again: {:?}", r.counters());
    assert_eq!(r.cf.lock().unwrap().device().log_blocks().0, 1);
}
