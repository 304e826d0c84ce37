//! Issue 16, radio nodes, in one process (the Zenoh transport has its own test, behind the
//! `zenoh` feature): the simulated world serves config/world.yaml's three Crazyflies over
//! loopback UDP with its fake Vicon; the live daemon flies cf1 and cf2 itself and cf3 through
//! a radio node (`robots.cf3.node: b`), the node's lane joined to the daemon's by the
//! in-process channel transport. Every Crazyflie connects (the services at connect run
//! through the node), takes off and hovers; then the node stops, and the daemon declares cf3's
//! link lost and acts per its link-lost policy. The node starts 1.5 s after the daemon, so
//! cf3's services at connect have given up by then and must run again on first contact. A
//! second flight cuts the central daemon off instead (as if it died): the node carries out
//! cf3's will, and cf3 lands on its onboard high-level commander rather than falling when its
//! firmware's setpoint watchdog stops the motors. Real time on the wall clock, bounded waits.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use flockd::config::Config;
use flockd::mission::OperatorCommand;
use flockd::runtime::node_serve::{node_config, start_node};
use flockd::runtime::nodes::{BoxTransport, NodeConnector, RemotePlan};
use flockd::runtime::{Daemon, DaemonOptions};
use flocktime::SystemClock;
use radio::dongle::{Crazyradio, EmulatedCrazyradio};
use radio::link::remote::{ChannelTransport, NodeTransport};
use radio::uri::DongleSelector;

type Ends = Arc<Mutex<Vec<(String, ChannelTransport)>>>;

fn wait_until(limit: Duration, mut f: impl FnMut() -> bool) -> bool {
    let t = Instant::now();
    while t.elapsed() < limit {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

/// The central daemon's end of a node lane, which a test can cut (nothing goes either way).
struct Cuttable {
    inner: ChannelTransport,
    cut: Arc<AtomicBool>,
}

impl NodeTransport for Cuttable {
    fn send(&mut self, msg: &[u8]) -> bool {
        self.cut.load(Ordering::Relaxed) || self.inner.send(msg)
    }

    fn recv(&mut self, buf: &mut [u8]) -> Option<usize> {
        if self.cut.load(Ordering::Relaxed) {
            return None;
        }
        self.inner.recv(buf)
    }
}

/// The world, the daemon and the node, cf1-cf3 hovering (cf3 through the node).
struct Rig {
    op: flockd::runtime::OperatorPort,
    handle: flockd::runtime::daemon::DaemonHandle,
    node: Option<flockd::runtime::node_serve::NodeRun>,
    stop: Arc<AtomicBool>,
    world: std::thread::JoinHandle<Result<(), String>>,
    link_lost_ms: u128,
}

impl Rig {
    fn end(mut self) {
        self.op.command(OperatorCommand::Kill);
        std::thread::sleep(Duration::from_millis(100));
        let _ = self.handle.shutdown();
        if let Some(n) = self.node.take() {
            n.stop();
        }
        self.stop.store(true, Ordering::Relaxed);
        self.world.join().unwrap().unwrap();
    }
}

fn hover_with_a_node(cut: Arc<AtomicBool>) -> Rig {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("config/world.yaml"))
        .unwrap()
        .replace(
            "    uri: udp://127.0.0.1:19852\n",
            "    uri: udp://127.0.0.1:19852\n    node: b\n",
        )
        + "zenoh:\n  listen: [tcp/127.0.0.1:7447]\n";
    let mut c = Config::from_yaml_str(&text, root).unwrap();
    c.mission.script.clear();
    let plan = RemotePlan::of(&c);
    assert_eq!(plan.groups.len(), 1);
    assert_eq!(
        (plan.groups[0].node.as_str(), plan.groups[0].lane.as_str()),
        ("b", "udp")
    );
    // The world, on ephemeral ports; the daemon's Vicon receiver on a port bound here.
    let vicon = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = std::sync::mpsc::channel();
    let (wc, ws) = (c.clone(), Arc::clone(&stop));
    let world = std::thread::spawn(move || {
        let opts = flockd::sim::serve::WorldOptions {
            base_port: 0,
            vicon_dest: Some(vicon),
            ..Default::default()
        };
        flockd::sim::serve::serve(
            &wc,
            &opts,
            &ws,
            |addrs, _, _| {
                let _ = tx.send(addrs.to_vec());
            },
            |_, _| {},
        )
        .map(|_| ())
        .map_err(|e| e.to_string())
    });
    let addrs = rx.recv_timeout(Duration::from_secs(5)).unwrap();
    let mut live = flockd::sim::realtime::live_config(&c, &addrs, vicon);
    live.mission.start = flockd::config::types::MissionStart::Operator;
    // The daemon's ends of the node's lanes are made here; the node's ends wait in `ends`.
    let ends: Ends = Arc::default();
    let e2 = Arc::clone(&ends);
    let central = NodeConnector(Arc::new(move |node: &str, lane: &str, wake| {
        let (mine, theirs) = ChannelTransport::pair(256);
        mine.set_wake(wake);
        e2.lock().unwrap().push((format!("{node}/{lane}"), theirs));
        let cut = Arc::clone(&cut);
        Ok(Box::new(Cuttable { inner: mine, cut }) as BoxTransport)
    }));
    let clock = SystemClock::new();
    let mocap = vicon::udp::source::UdpObjectSource::bind(
        vicon::udp::source::UdpSourceConfig {
            bind: vicon,
            ..Default::default()
        },
        clock.clone(),
    )
    .unwrap();
    let opts = DaemonOptions {
        nodes: Some(central),
        ..DaemonOptions::default()
    };
    let no_dongles: Vec<(DongleSelector, Crazyradio<EmulatedCrazyradio>)> = Vec::new();
    let handle = Daemon::build(
        &live,
        Arc::new(clock.clone()),
        no_dongles,
        Some(Box::new(mocap)),
        &opts,
    )
    .unwrap()
    .spawn()
    .unwrap();
    let e3 = Arc::clone(&ends);
    let node_side = NodeConnector(Arc::new(move |node: &str, lane: &str, wake| {
        let key = format!("{node}/{lane}");
        let mut e = e3.lock().unwrap();
        let k = e
            .iter()
            .position(|(k, _)| *k == key)
            .ok_or("no such lane")?;
        let (_, end) = e.swap_remove(k);
        end.set_wake(wake);
        Ok(Box::new(end) as BoxTransport)
    }));
    assert_eq!(node_config(&live, "b").robots.len(), 1);
    // The node starts late: cf3's services spend their tries on a lane nobody serves yet, and
    // must start again once the node answers.
    std::thread::sleep(Duration::from_millis(1500));
    let node_dongles: Vec<(DongleSelector, Crazyradio<EmulatedCrazyradio>)> = Vec::new();
    let node = start_node(&live, "b", node_dongles, &node_side, Arc::new(clock)).unwrap();
    assert_eq!(node.lanes(), ["udp"]);
    let op = handle.operator().clone();
    // Every Crazyflie connects: protocol version and battery (the services, cf3's through the node).
    let connected = wait_until(Duration::from_secs(20), || {
        let v = op.status();
        v.uavs.len() == 3
            && v.uavs
                .iter()
                .all(|u| u.link.link_ok && u.link.proto.is_some() && u.link.battery_v.is_some())
    });
    let v = op.status();
    assert!(
        connected,
        "not connected: {:?}",
        v.uavs.iter().map(|u| (&u.name, u.link)).collect::<Vec<_>>()
    );
    // A Crazyflie arms a moment after it connects: as the refusal says, take off again then.
    for _ in 0..10 {
        op.command(OperatorCommand::TakeOff);
        if wait_until(Duration::from_secs(1), || op.status().state != "idle") {
            break;
        }
    }
    let hovering = wait_until(Duration::from_secs(20), || {
        let v = op.status();
        v.state == "hover" && v.uavs.iter().all(|u| u.pos_m[2] > 0.5)
    });
    let v = op.status();
    assert!(
        hovering,
        "state {} refusal {:?} z {:?}",
        v.state,
        v.last_refusal,
        v.uavs.iter().map(|u| u.pos_m[2]).collect::<Vec<_>>()
    );
    let cf3 = v.uavs.iter().find(|u| u.name == "cf3").unwrap();
    assert!(cf3.link.link_ok && cf3.link.quality > 0.9, "{:?}", cf3.link);
    Rig {
        op,
        handle,
        node: Some(node),
        stop,
        world,
        link_lost_ms: live.radio.link_lost_timeout.as_millis(),
    }
}

#[test]
fn r16_a_radio_node_serves_its_crazyflies_and_its_loss_is_a_link_loss() {
    let mut rig = hover_with_a_node(Arc::default());
    let op = rig.op.clone();
    // The node goes away: cf3's link is lost after the link-lost timeout, and the failsafe acts.
    rig.node.take().unwrap().stop();
    let t0 = Instant::now();
    let acted = wait_until(Duration::from_secs(3), || {
        op.status().failsafes.iter().any(|(_, m)| m.contains("cf3"))
    });
    let after = t0.elapsed();
    let v = op.status();
    println!(
        "node stopped -> failsafe in {} ms (link-lost timeout {} ms); state {}; {:?}",
        after.as_millis(),
        rig.link_lost_ms,
        v.state,
        v.failsafes
    );
    assert!(acted, "no failsafe for cf3: {:?}", v.failsafes);
    // The link-failing rule (no ack for 100 ms) acts first; the link is lost at the timeout.
    assert!(wait_until(Duration::from_secs(2), || !op
        .status()
        .uavs
        .iter()
        .any(|u| u.name == "cf3" && u.link.link_ok)));
    let landing = op.status().state;
    assert!(
        matches!(landing, "landing" | "landed" | "idle"),
        "{landing}"
    );
    rig.end();
}

#[test]
fn r16_a_node_lands_its_crazyflies_onboard_when_the_central_daemon_falls_silent() {
    let cut = Arc::new(AtomicBool::new(false));
    let rig = hover_with_a_node(Arc::clone(&cut));
    let op = rig.op.clone();
    let z = |op: &flockd::runtime::OperatorPort| {
        op.status()
            .uavs
            .iter()
            .find(|u| u.name == "cf3")
            .map_or(f64::NAN, |u| u.pos_m[2])
    };
    let z0 = z(&op);
    // The central daemon goes silent towards the node (as if it died; its mocap still shows
    // cf3's height here). Without the will cf3 would get nothing more: its firmware levels it
    // out at 500 ms and stops its motors at 2 s, and it falls.
    cut.store(true, Ordering::Relaxed);
    let t0 = Instant::now();
    let mut track = vec![(0.0, z0)];
    while t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
        let h = z(&op);
        track.push((t0.elapsed().as_secs_f64(), h));
        if h < 0.05 {
            break;
        }
    }
    let (t_end, z_end) = *track.last().unwrap();
    // The steepest descent over windows of at least 300 ms: the status view is published at
    // 10 Hz, so a shorter window can hold two updates' worth of motion.
    let mut fastest = 0.0f64;
    for (k, a) in track.iter().enumerate() {
        if let Some(b) = track[k..].iter().find(|b| b.0 - a.0 >= 0.3) {
            fastest = fastest.max((a.1 - b.1) / (b.0 - a.0));
        }
    }
    println!(
        "central cut at z = {z0:.2} m -> down to {z_end:.2} m after {t_end:.1} s, steepest descent {fastest:.2} m/s"
    );
    assert!(z0 > 0.5, "not hovering: {z0}");
    assert!(z_end < 0.05, "still up: {track:?}");
    // The onboard landing's peak speed is 0.45 m/s (core::station::onboard::PEAK_MPS); a fall
    // from the hover height takes 0.36 s (≥ 2 m/s over any 300 ms window that holds it).
    assert!(
        fastest < 1.5,
        "fell rather than landed: {fastest} m/s, {track:?}"
    );
    rig.end();
}
