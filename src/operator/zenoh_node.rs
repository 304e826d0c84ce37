//! Radio-node lanes over Zenoh (issue 16; the `zenoh` cargo feature): one publisher and one
//! subscriber per lane and side, on `<prefix>/node/<node>/<lane>/down` (central daemon →
//! node: frames and e-stops) and `.../up` (node → central: reports), payloads in the
//! radio-node wire format (`radio::link::node_wire`). Publishers are express (no batching) at
//! real-time priority and drop rather than block under congestion, so a slow network never
//! stalls a radio thread (a lost message shows as a gap in the sequence numbers; the node's
//! heartbeat reports every 5 ms). Arriving messages wait in a bounded queue and wake the lane's
//! thread.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use radio::link::remote::NodeTransport;
use zenoh::Wait;

use crate::config::types::ZenohConfig;
use crate::runtime::nodes::{BoxTransport, NodeConnector, Wake};

/// Messages waiting for a lane's thread, at most (then the newest are dropped, counted).
const QUEUE: usize = 256;

/// Which end of a lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The central daemon: publishes `down`, subscribes `up`.
    Central,
    /// The radio node: publishes `up`, subscribes `down`.
    Node,
}

/// One lane's end over Zenoh.
pub struct ZenohLane {
    publisher: zenoh::pubsub::Publisher<'static>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    rx: crossbeam::channel::Receiver<Vec<u8>>,
    dropped: Arc<AtomicU64>,
}

impl std::fmt::Debug for ZenohLane {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohLane")
            .field("dropped", &self.dropped.load(Ordering::Relaxed))
            .finish_non_exhaustive()
    }
}

/// The key of lane `lane` of node `node`, direction `dir` (`down` or `up`).
pub fn lane_key(z: &ZenohConfig, node: &str, lane: &str, dir: &str) -> String {
    z.key(&format!("node/{node}/{lane}/{dir}"))
}

impl ZenohLane {
    /// Declare `side`'s end of lane `lane` of node `node` on `session`.
    pub fn open(
        session: &zenoh::Session,
        z: &ZenohConfig,
        node: &str,
        lane: &str,
        side: Side,
        wake: Wake,
    ) -> Result<Self, String> {
        let (out, inn) = match side {
            Side::Central => ("down", "up"),
            Side::Node => ("up", "down"),
        };
        let pub_key = lane_key(z, node, lane, out);
        let sub_key = lane_key(z, node, lane, inn);
        let publisher = session
            .declare_publisher(pub_key.clone())
            .express(true)
            .priority(zenoh::qos::Priority::RealTime)
            .congestion_control(zenoh::qos::CongestionControl::Drop)
            .wait()
            .map_err(|e| format!("cannot declare {pub_key}: {e}"))?;
        let (tx, rx) = crossbeam::channel::bounded(QUEUE);
        let dropped = Arc::new(AtomicU64::new(0));
        let d = Arc::clone(&dropped);
        let subscriber = session
            .declare_subscriber(sub_key.clone())
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes().into_owned();
                if tx.try_send(bytes).is_err() {
                    d.fetch_add(1, Ordering::Relaxed);
                }
                wake();
            })
            .wait()
            .map_err(|e| format!("cannot declare {sub_key}: {e}"))?;
        Ok(ZenohLane {
            publisher,
            _subscriber: subscriber,
            rx,
            dropped,
        })
    }
}

impl NodeTransport for ZenohLane {
    fn send(&mut self, msg: &[u8]) -> bool {
        self.publisher.put(msg.to_vec()).wait().is_ok()
    }

    fn recv(&mut self, buf: &mut [u8]) -> Option<usize> {
        let m = self.rx.try_recv().ok()?;
        buf.get_mut(..m.len())?.copy_from_slice(&m);
        Some(m.len())
    }
}

/// Lanes of `side` on `session` (the central daemon's, or a node's).
pub fn connector(session: zenoh::Session, z: ZenohConfig, side: Side) -> NodeConnector {
    NodeConnector(Arc::new(move |node: &str, lane: &str, wake: Wake| {
        ZenohLane::open(&session, &z, node, lane, side, wake).map(|l| Box::new(l) as BoxTransport)
    }))
}
