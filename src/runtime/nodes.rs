//! The central daemon's side of radio nodes (issue 16): which robots a `flockd radio-node`
//! serves ([`RemotePlan`]: one remote lane per node and dongle, or per node for its `udp://`
//! robots, from `robots.<name>.node`), and how their lanes' transports are opened
//! ([`NodeConnector`]: Zenoh in `flockd run`, in-process channels in tests). The lanes
//! themselves are `radio::link::remote::RemoteLane`s under ordinary radio cores.

use std::sync::Arc;

use radio::link::remote::NodeTransport;
use radio::uri::Uri;

use crate::config::Config;

/// A lane's transport, boxed (every remote lane has the same type).
pub type BoxTransport = Box<dyn NodeTransport>;

/// Called when a message arrives for a lane (rings its radio thread's doorbell).
pub type Wake = Box<dyn Fn() + Send + Sync>;

/// The function behind a [`NodeConnector`].
pub type ConnectFn = dyn Fn(&str, &str, Wake) -> Result<BoxTransport, String> + Send + Sync;

/// Opens the transport of lane `lane` (a [`RemoteGroup::lane`] key) on node `node`; `wake`
/// is to be called whenever a message from the node arrives.
#[derive(Clone)]
pub struct NodeConnector(pub Arc<ConnectFn>);

impl std::fmt::Debug for NodeConnector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("NodeConnector")
    }
}

impl NodeConnector {
    /// Open lane `lane` of node `node`.
    pub fn connect(&self, node: &str, lane: &str, wake: Wake) -> Result<BoxTransport, String> {
        (self.0)(node, lane, wake)
    }
}

/// One remote lane: the robots one node serves through one dongle (or its `udp://` peers).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RemoteGroup {
    /// The node's name.
    pub node: String,
    /// The lane's key on that node: `radio-<dongle>` or `udp`.
    pub lane: String,
    /// Robot indices (config order); link k of the lane is `uavs[k]`.
    pub uavs: Vec<usize>,
    /// The dongle can broadcast, as the config declares it (an undeclared dongle is assumed
    /// unable, the unkind case); `udp://` never.
    pub can_broadcast: bool,
    /// The lane's fingerprint (its robots' names and URIs in link order): both ends must agree.
    pub lane_id: u32,
}

/// Every remote lane of a config.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RemotePlan {
    /// The lanes, in first-robot order.
    pub groups: Vec<RemoteGroup>,
}

/// The lane key of `uri` on a node.
pub fn lane_key(uri: &Uri) -> String {
    crate::config::node_lane_key(uri)
}

impl RemotePlan {
    /// The remote lanes of `c`'s robots that name a node.
    pub fn of(c: &Config) -> Self {
        let mut groups: Vec<RemoteGroup> = Vec::new();
        for (i, r) in c.robots.iter().enumerate() {
            let Some(node) = r.node.as_deref() else {
                continue;
            };
            let lane = lane_key(&r.uri);
            if let Some(g) = groups.iter_mut().find(|g| g.node == node && g.lane == lane) {
                g.uavs.push(i);
                continue;
            }
            let can_broadcast = match &r.uri {
                Uri::Radio(u) => c
                    .radio
                    .dongle(&u.dongle)
                    .is_some_and(|d| d.firmware_or_assumed().can_broadcast()),
                _ => false,
            };
            groups.push(RemoteGroup {
                node: node.to_owned(),
                lane,
                uavs: vec![i],
                can_broadcast,
                lane_id: 0,
            });
        }
        for g in &mut groups {
            let links: Vec<(String, String)> = g
                .uavs
                .iter()
                .filter_map(|&i| c.robots.get(i))
                .map(|r| (r.name.clone(), r.uri.to_string()))
                .collect();
            g.lane_id = radio::link::node_wire::lane_id(
                links.iter().map(|(n, u)| (n.as_str(), u.as_str())),
            );
        }
        RemotePlan { groups }
    }

    /// The lane (group index) and link of robot `uav`, if a node serves it.
    pub fn route_of(&self, uav: usize) -> Option<(usize, usize)> {
        self.groups
            .iter()
            .enumerate()
            .find_map(|(g, grp)| grp.uavs.iter().position(|&u| u == uav).map(|k| (g, k)))
    }

    /// The groups node `node` serves.
    pub fn of_node<'a>(&'a self, node: &'a str) -> impl Iterator<Item = &'a RemoteGroup> + 'a {
        self.groups.iter().filter(move |g| g.node == node)
    }
}

/// The wall clock, µs since the UNIX epoch: the stamp on radio-node messages (the processes of
/// one machine share it, so the transport's delay is measurable on loopback).
pub fn wall_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_micros()).unwrap_or(u64::MAX))
}
