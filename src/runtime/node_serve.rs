//! `flockd radio-node`'s runtime (issue 16): the lanes of the robots a config puts on this node
//! (`robots.<name>.node`), each a `radio::link::remote::NodeServer` over its local lane (a
//! Crazyradio with its scheduler as `flockd run` builds it, or the node's `udp://` peers) and
//! the lane's transport to the central daemon, on a thread of its own ([`NodeShell`], driven
//! like the daemon's radio threads). The node runs no control, no services and no failsafes of
//! its own: the central daemon does, through the node. The one exception is the will
//! (`radio::link::will`): if the central daemon falls silent in flight for
//! `failsafe.onboard_landing_after_ms`, each Crazyflie gets the onboard landing the daemon left
//! for it.

use std::sync::Arc;
use std::thread::JoinHandle;

use flocktime::Clock;
use radio::dongle::{Crazyradio, UsbBackend};
use radio::link::lane::CrtpLink;
use radio::link::remote::NodeServer;
use radio::link::udp::UdpHub;
use radio::link::udp_lane::UdpLane;
use radio::uri::{DongleSelector, Uri};

use super::daemon::{dongle_lane, link_stats, radio_link};
use super::nodes::{BoxTransport, NodeConnector, RemotePlan};
use super::shell::{run_thread, RealPacer, Shell, Wake};
use super::wires::{Doorbell, Lifecycle};
use super::RuntimeError;
use crate::config::Config;

/// One lane's thread body on the node.
pub struct NodeShell<L: CrtpLink> {
    server: NodeServer<L, BoxTransport>,
    clock: Arc<dyn Clock>,
    bell: Doorbell,
    lane: String,
    next_log: Option<flocktime::Instant>,
}

/// How often a lane logs its transport delay.
const DELAY_LOG_PERIOD: flocktime::Duration = flocktime::Duration::from_secs(5);

impl<L: CrtpLink> NodeShell<L> {
    fn log_delay(&self) {
        let c = self.server.counters();
        if c.malformed + c.foreign + c.refused + c.report_failures + c.missed > 0 {
            tracing::warn!(lane = %self.lane, counters = ?c, "radio-node lane: losses or refusals");
        }
        if let Some((n, p50, p99, max)) = self.server.delay_percentiles() {
            tracing::info!(
                lane = %self.lane,
                messages = n,
                p50_us = p50,
                p99_us = p99,
                max_us = max,
                missed = c.missed,
                malformed = c.malformed,
                refused = c.refused,
                "radio-node transport delay (central daemon -> this node, last 8192 messages)"
            );
        }
    }
}

impl<L: CrtpLink> Drop for NodeShell<L> {
    fn drop(&mut self) {
        self.log_delay();
    }
}

impl<L: CrtpLink> Shell for NodeShell<L> {
    fn step(&mut self, _rung: bool) -> Wake {
        let now = self.clock.now();
        match self.next_log {
            Some(t) if now >= t => {
                self.log_delay();
                self.next_log = Some(now + DELAY_LOG_PERIOD);
            }
            None => self.next_log = Some(now + DELAY_LOG_PERIOD),
            Some(_) => {}
        }
        if self.server.step(now) {
            return Wake::At(self.clock.now());
        }
        Wake::BellOrAt(now + self.server.idle_wait(now))
    }

    fn bell(&self) -> &Doorbell {
        &self.bell
    }
}

/// `c` with only the robots node `node` serves, their `node` cleared: what the node opens
/// its dongles (or emulates them) from.
pub fn node_config(c: &Config, node: &str) -> Config {
    let mut own = c.clone();
    own.robots.retain(|r| r.node.as_deref() == Some(node));
    for r in &mut own.robots {
        r.node = None;
    }
    own
}

/// The running node: one thread per lane.
#[derive(Debug)]
pub struct NodeRun {
    life: Arc<Lifecycle>,
    threads: Vec<(String, JoinHandle<()>)>,
    lanes: Vec<String>,
}

impl NodeRun {
    /// The lanes served (their keys).
    pub fn lanes(&self) -> &[String] {
        &self.lanes
    }

    /// Stop every lane's thread and wait for them.
    pub fn stop(self) {
        self.life.request_stop();
        for (name, h) in self.threads {
            if h.join().is_err() {
                tracing::error!(thread = %name, "radio-node lane thread panicked");
            }
        }
    }

    /// Wait for the threads (they run until stopped); the names of those that panicked.
    pub fn join(self) -> Vec<String> {
        self.threads
            .into_iter()
            .filter_map(|(name, h)| h.join().is_err().then_some(name))
            .collect()
    }
}

fn spawn_lane<L: CrtpLink + Send + 'static>(
    name: String,
    lane: String,
    server: NodeServer<L, BoxTransport>,
    bell: Doorbell,
    clock: Arc<dyn Clock>,
    life: &Arc<Lifecycle>,
) -> Result<(String, JoinHandle<()>), RuntimeError> {
    let lf = Arc::clone(life);
    let n2 = name.clone();
    std::thread::Builder::new()
        .name(name.clone())
        .spawn(move || {
            super::priority::raise_current(super::priority::RtThread::Radio);
            let mut shell = NodeShell {
                server: server.with_stamp(Box::new(super::nodes::wall_us)),
                clock: Arc::clone(&clock),
                bell,
                lane,
                next_log: None,
            };
            // A lane that panics stops the whole node (its links go quiet, so the central daemon
            // sees them lost), and `NodeRun::join` says so: a supervisor can restart the node.
            let ran = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                run_thread(&mut shell, &mut RealPacer::new(clock.as_ref(), &lf));
            }));
            if ran.is_err() {
                tracing::error!(thread = %n2, "radio-node lane panicked: stopping the node");
                lf.request_stop();
                std::panic::resume_unwind(Box::new(format!("{n2} panicked")));
            }
            tracing::info!(thread = %n2, "radio-node lane stopped");
        })
        .map(|h| (name.clone(), h))
        .map_err(|e| RuntimeError::Spawn(name, e.kind()))
}

/// Serve node `node`'s lanes of `c`: `dongles` are its opened radios (from
/// [`node_config`]), `connect` opens each lane's transport to the central daemon.
pub fn start_node<B: UsbBackend + Send + 'static>(
    c: &Config,
    node: &str,
    dongles: Vec<(DongleSelector, Crazyradio<B>)>,
    connect: &NodeConnector,
    clock: Arc<dyn Clock>,
) -> Result<NodeRun, RuntimeError> {
    let plan = RemotePlan::of(c);
    let life = Arc::new(Lifecycle::default());
    let mut dongles: Vec<Option<(DongleSelector, Crazyradio<B>)>> =
        dongles.into_iter().map(Some).collect();
    let mut threads = Vec::new();
    let mut lanes = Vec::new();
    let groups: Vec<_> = plan.of_node(node).cloned().collect();
    if groups.is_empty() {
        return Err(RuntimeError::NodeTransport {
            node: node.to_owned(),
            why: "no robot in the config names this node (robots.<name>.node)".to_owned(),
        });
    }
    for (k, g) in groups.into_iter().enumerate() {
        let bell = Doorbell::new();
        let b2 = bell.clone();
        let transport = connect
            .connect(node, &g.lane, Box::new(move || b2.ring()))
            .map_err(|why| RuntimeError::NodeTransport {
                node: node.to_owned(),
                why,
            })?;
        let robots: Vec<_> = g.uavs.iter().filter_map(|&i| c.robots.get(i)).collect();
        let name = format!("flockd-lane-{k}");
        // The central daemon silent this long in flight: its wills (onboard landings) go out,
        // by the rule that hands over a Crazyflie whose link fails (`radio::link::will`).
        let will_after =
            flocktime::Duration::from_millis(u64::from(c.failsafe.onboard_landing_after_ms));
        match robots.first().map(|r| &r.uri) {
            Some(Uri::Radio(first)) => {
                let slot = dongles
                    .iter_mut()
                    .find(|d| d.as_ref().is_some_and(|(s, _)| *s == first.dongle))
                    .and_then(Option::take)
                    .ok_or_else(|| RuntimeError::NoDongleFor {
                        robot: robots.first().map_or_else(String::new, |r| r.name.clone()),
                        dongle: first.dongle.to_string(),
                    })?;
                let links: Vec<_> = g
                    .uavs
                    .iter()
                    .zip(&robots)
                    .filter_map(|(&i, r)| match &r.uri {
                        Uri::Radio(u) => {
                            let (t, cfg) = radio_link(u, link_stats(c));
                            Some((i, t, cfg))
                        }
                        _ => None,
                    })
                    .collect();
                let lane = dongle_lane(c, slot.1, &links, Arc::clone(&clock))?;
                let server =
                    NodeServer::new(lane, transport, g.lane_id).with_will_after(will_after);
                threads.push(spawn_lane(
                    name,
                    g.lane.clone(),
                    server,
                    bell,
                    Arc::clone(&clock),
                    &life,
                )?);
            }
            _ => {
                let mut hub = UdpHub::new();
                for r in &robots {
                    if let Uri::Udp(u) = &r.uri {
                        hub.add_peer(&format!("{}:{}", u.host, u.port))
                            .map_err(|e| RuntimeError::Udp(r.name.clone(), e))?;
                    }
                }
                let lane = UdpLane::new(hub, c.radio.link_lost_timeout);
                let server =
                    NodeServer::new(lane, transport, g.lane_id).with_will_after(will_after);
                threads.push(spawn_lane(
                    name,
                    g.lane.clone(),
                    server,
                    bell,
                    Arc::clone(&clock),
                    &life,
                )?);
            }
        }
        tracing::info!(node, lane = %g.lane, robots = g.uavs.len(), "radio-node lane serving");
        lanes.push(g.lane);
    }
    Ok(NodeRun {
        life,
        threads,
        lanes,
    })
}
