//! The live Foxglove view (`--foxglove [ADDR]`, default `127.0.0.1:8765`, Foxglove's own
//! default): the recorder's telemetry channels (`crate::record::mcap::TOPICS`: poses, scene,
//! setpoints, trust, mission, links, mocap counters, events, log) served over the Foxglove
//! WebSocket protocol (subprotocol `foxglove.websocket.v1`: `serverInfo` and `advertise` on
//! connect; the client's `subscribe` / `unsubscribe`; each message as a binary frame: opcode 1,
//! subscription id u32 LE, log time u64 LE ns, the JSON payload). View only: the server takes no
//! client publishing, parameters or services, so a viewer can never command the swarm. At most
//! [`MAX_VIEWERS`] at once; a viewer that falls behind misses messages (counted, logged), the
//! recorder never waits for it. The only module that touches WebSockets.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use futures_util::{SinkExt, StreamExt};
use serde_json::json;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::broadcast;
use tokio_tungstenite::tungstenite::handshake::server::{Request, Response};
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::Message;

use crate::record::mcap::{schema, LiveMsg, LiveTx, TOPICS};

/// The WebSocket subprotocol Foxglove speaks.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Viewers served at once (more are refused at the handshake).
pub const MAX_VIEWERS: usize = 8;
/// Messages queued per viewer before the oldest are dropped (≈ 1 s of every channel).
const QUEUE: usize = 2048;

/// A bound live-view server, not yet serving.
#[derive(Debug)]
pub struct LiveView {
    listener: std::net::TcpListener,
    addr: SocketAddr,
    tx: LiveTx,
}

/// Why the live view cannot start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The address cannot be listened on.
    #[error("--foxglove: cannot listen on {addr} ({source}); pick another address, e.g. --foxglove 127.0.0.1:8766")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
}

impl LiveView {
    /// Listen on `addr` (port 0: any free port, see [`LiveView::addr`]).
    pub fn bind(addr: SocketAddr) -> Result<Self, LiveError> {
        let bind = |e| LiveError::Bind { addr, source: e };
        let listener = std::net::TcpListener::bind(addr).map_err(bind)?;
        listener.set_nonblocking(true).map_err(bind)?;
        let addr = listener.local_addr().map_err(bind)?;
        let (tx, _) = broadcast::channel(QUEUE);
        Ok(LiveView { listener, addr, tx })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Where the recorder sends the encoded messages.
    pub fn tx(&self) -> LiveTx {
        self.tx.clone()
    }

    /// Serve viewers until the task is dropped (call inside a tokio runtime).
    pub async fn serve(self) {
        let listener = match TcpListener::from_std(self.listener) {
            Ok(l) => l,
            Err(e) => {
                tracing::error!(error = %e, "foxglove live view: cannot serve");
                return;
            }
        };
        let viewers = Arc::new(AtomicUsize::new(0));
        loop {
            let (stream, peer) = match listener.accept().await {
                Ok(s) => s,
                Err(e) => {
                    // Out of descriptors and the like: wait instead of spinning.
                    tracing::warn!(error = %e, "foxglove live view: accept failed");
                    tokio::time::sleep(std::time::Duration::from_millis(100)).await;
                    continue;
                }
            };
            let rx = self.tx.subscribe();
            let v = Arc::clone(&viewers);
            tokio::spawn(async move {
                if v.fetch_add(1, Ordering::SeqCst) >= MAX_VIEWERS {
                    tracing::warn!(%peer, "foxglove live view: too many viewers, refused");
                } else if let Err(e) = viewer(stream, rx).await {
                    tracing::info!(%peer, error = %e, "foxglove viewer left");
                }
                v.fetch_sub(1, Ordering::SeqCst);
            });
        }
    }
}

/// The `advertise` message for every channel.
pub fn advertise() -> serde_json::Value {
    let channels: Vec<_> = TOPICS
        .iter()
        .enumerate()
        .map(|(k, (topic, name, props))| {
            json!({
                "id": k + 1,
                "topic": topic,
                "encoding": "json",
                "schemaName": name,
                "schema": String::from_utf8_lossy(&schema(props)),
                "schemaEncoding": "jsonschema",
            })
        })
        .collect();
    json!({"op": "advertise", "channels": channels})
}

/// A message frame for subscription `sub`: opcode 1, id, time, payload.
pub fn message_frame(sub: u32, m: &LiveMsg) -> Vec<u8> {
    let mut f = Vec::with_capacity(13 + m.data.len());
    f.push(1);
    f.extend_from_slice(&sub.to_le_bytes());
    f.extend_from_slice(&m.t_ns.to_le_bytes());
    f.extend_from_slice(&m.data);
    f
}

async fn viewer(
    stream: TcpStream,
    mut rx: broadcast::Receiver<Arc<LiveMsg>>,
) -> Result<(), tokio_tungstenite::tungstenite::Error> {
    let pick = |req: &Request, mut resp: Response| {
        let offered = req
            .headers()
            .get_all("Sec-WebSocket-Protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .any(|v| v.split(',').any(|p| p.trim() == SUBPROTOCOL));
        if offered {
            resp.headers_mut().insert(
                "Sec-WebSocket-Protocol",
                HeaderValue::from_static(SUBPROTOCOL),
            );
        }
        Ok(resp)
    };
    let mut ws = tokio_tungstenite::accept_hdr_async(stream, pick).await?;
    let info = json!({
        "op": "serverInfo", "name": "flockd", "capabilities": [],
        "supportedEncodings": ["json"], "metadata": {},
        "sessionId": format!("{}", std::process::id()),
    });
    ws.send(Message::Text(info.to_string())).await?;
    ws.send(Message::Text(advertise().to_string())).await?;
    // channel id -> subscription id
    let mut subs: Vec<Option<u32>> = vec![None; TOPICS.len() + 1];
    let mut missed = 0u64;
    loop {
        tokio::select! {
            msg = ws.next() => {
                let Some(msg) = msg else { return Ok(()) };
                match msg? {
                    Message::Text(t) => on_client(&t, &mut subs),
                    Message::Close(_) => return Ok(()),
                    _ => {}
                }
            }
            m = rx.recv() => match m {
                Ok(m) => {
                    if let Some(sub) = subs.get(usize::from(m.channel)).copied().flatten() {
                        ws.send(Message::Binary(message_frame(sub, &m))).await?;
                    }
                }
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    missed += n;
                    tracing::warn!(missed, "foxglove viewer falls behind: messages dropped");
                }
                Err(broadcast::error::RecvError::Closed) => return Ok(()),
            }
        }
    }
}

/// Apply a client's `subscribe` / `unsubscribe` (anything else is ignored: view only).
pub fn on_client(text: &str, subs: &mut [Option<u32>]) {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
        return;
    };
    match v.get("op").and_then(|o| o.as_str()) {
        Some("subscribe") => {
            let list = v.get("subscriptions").and_then(|s| s.as_array());
            for s in list.into_iter().flatten() {
                let num = |k: &str| s.get(k).and_then(serde_json::Value::as_u64);
                let (Some(id), Some(ch)) = (num("id"), num("channelId")) else {
                    continue;
                };
                let slot = usize::try_from(ch).ok().and_then(|c| subs.get_mut(c));
                if let (Some(slot), Ok(id)) = (slot, u32::try_from(id)) {
                    *slot = Some(id);
                }
            }
        }
        Some("unsubscribe") => {
            let list = v.get("subscriptionIds").and_then(|s| s.as_array());
            for id in list.into_iter().flatten() {
                let id = id.as_u64().and_then(|i| u32::try_from(i).ok());
                for s in subs.iter_mut() {
                    if s.is_some() && *s == id {
                        *s = None;
                    }
                }
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subscriptions_map_channels_and_frames_carry_id_time_payload() {
        let mut subs = vec![None; TOPICS.len() + 1];
        on_client(
            r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":1},{"id":8,"channelId":99}]}"#,
            &mut subs,
        );
        assert_eq!(subs[1], Some(7));
        on_client(r#"{"op":"unsubscribe","subscriptionIds":[7]}"#, &mut subs);
        assert_eq!(subs[1], None);
        let m = LiveMsg {
            channel: 1,
            t_ns: 0x0102,
            data: b"{}".to_vec(),
        };
        assert_eq!(
            message_frame(7, &m),
            [1, 7, 0, 0, 0, 2, 1, 0, 0, 0, 0, 0, 0, b'{', b'}']
        );
        let adv = advertise();
        assert_eq!(adv["channels"][0]["topic"], "/tf");
        assert_eq!(adv["channels"][0]["schemaName"], "foxglove.FrameTransforms");
    }
}
