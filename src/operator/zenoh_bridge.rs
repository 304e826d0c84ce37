//! The daemon on a Zenoh network (`zenoh:` in the config; built with the `zenoh` cargo feature):
//! a session with exactly the configured TCP endpoints (none: no port opened; multicast
//! scouting off unless configured), publishing from the status view — never the control loop —
//! `<uav>/pose` (JSON shaped like geometry_msgs/PoseStamped, frame `world`) at `pose_rate_hz`,
//! `<uav>/status` and `all/status` at `status_rate_hz`; and queryables for the operator
//! commands, answered with the control socket's JSON reply (`super::api`: the same path and
//! safety rules as the keys), gated by `zenoh.commands`. Key expressions follow Crazyswarm2's
//! topic names under the optional prefix; README "Zenoh" lists them.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use serde_json::{json, Value};
use zenoh::Wait;

use crate::config::types::ZenohConfig;
use crate::config::zenoh::{ZenohCommands, ZenohMode};
use crate::runtime::OperatorPort;

/// Swarm-wide command queries: key (under the prefix) → control-socket op.
pub const SWARM_QUERIES: [(&str, &str); 7] = [
    ("all/takeoff", "takeoff"),
    ("all/land", "land"),
    ("all/emergency_land", "emergency_land"),
    ("all/kill", "kill"),
    ("all/consensus", "consensus"),
    ("all/waypoint", "waypoint"),
    ("all/status", "status"),
];

/// Why the Zenoh side could not start.
#[derive(Debug, thiserror::Error)]
#[error("zenoh: {0}")]
pub struct ZenohError(String);

/// Whether `op` (one UAV's when `per_uav`) may be given over Zenoh with `commands`.
pub fn allowed(commands: ZenohCommands, op: &str) -> Result<(), String> {
    let safety = matches!(op, "land" | "emergency_land" | "kill" | "status");
    match commands {
        ZenohCommands::All => Ok(()),
        ZenohCommands::Safety if safety => Ok(()),
        ZenohCommands::None if op == "status" => Ok(()),
        c => Err(format!(
            "{op} over Zenoh is off (zenoh.commands: {}): set zenoh.commands: all to allow it; the same safety rules as the keys then apply",
            crate::config::raw::word(&c)
        )),
    }
}

/// The control-socket request for `op`, with the query's JSON payload's fields (e.g. `pos_m`,
/// `duration_s`) and `uav` for a per-UAV key.
pub fn request(op: &str, uav: Option<&str>, payload: Option<&str>) -> Result<String, String> {
    let mut m = match payload.map(str::trim).filter(|p| !p.is_empty()) {
        None => serde_json::Map::new(),
        Some(p) => match serde_json::from_str::<Value>(p) {
            Ok(Value::Object(m)) => m,
            _ => return Err("the query's payload must be a JSON object (or empty)".to_owned()),
        },
    };
    m.insert("v".into(), json!(super::api::PROTOCOL_VERSION));
    m.insert("id".into(), json!("zenoh"));
    m.insert("op".into(), json!(op));
    if let Some(u) = uav {
        m.insert("uav".into(), json!(u));
    }
    Ok(Value::Object(m).to_string())
}

/// Answer one command query: the reply JSON (as the control socket's, without the newline).
pub fn answer(
    commands: ZenohCommands,
    op: &str,
    uav: Option<&str>,
    payload: Option<&str>,
    port: &OperatorPort,
) -> String {
    let refused = |why: String| {
        json!({"v": super::api::PROTOCOL_VERSION, "id": "zenoh", "ok": false, "error": why})
            .to_string()
    };
    if let Err(why) = allowed(commands, op) {
        return refused(why);
    }
    match request(op, uav, payload) {
        Ok(line) => super::api::reply(&line, port).line.trim_end().to_owned(),
        Err(why) => refused(why),
    }
}

fn pose_json(t_s: f64, p: &[f64; 3], fresh: bool) -> Value {
    let ns = (t_s.max(0.0) * 1e9).round() as u64;
    json!({
        "header": {"stamp": {"sec": ns / 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": "world"},
        "pose": {"position": {"x": p[0], "y": p[1], "z": p[2]}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        "fresh": fresh,
    })
}

/// Open a session with exactly `z`'s endpoints.
pub fn open_session(z: &ZenohConfig) -> Result<zenoh::Session, ZenohError> {
    zenoh::open(session_config(z)?)
        .wait()
        .map_err(|e| ZenohError(format!("cannot open the session: {e}")))
}

fn session_config(z: &ZenohConfig) -> Result<zenoh::Config, ZenohError> {
    let mut c = zenoh::Config::default();
    let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".to_owned());
    let mode = match z.mode {
        ZenohMode::Peer => "\"peer\"",
        ZenohMode::Client => "\"client\"",
    };
    let multicast = if z.multicast_scouting {
        "true"
    } else {
        "false"
    };
    for (key, value) in [
        ("mode", mode.to_owned()),
        // Zenoh's own default listens on tcp/[::]:0: replaced by exactly the configured ones.
        ("listen/endpoints", list(&z.listen)),
        ("connect/endpoints", list(&z.connect)),
        ("scouting/multicast/enabled", multicast.to_owned()),
    ] {
        c.insert_json5(key, &value)
            .map_err(|e| ZenohError(format!("config {key}: {e}")))?;
    }
    Ok(c)
}

/// The running Zenoh side; dropping it stops publishing and closes the session.
pub struct ZenohBridge {
    stop: Arc<AtomicBool>,
    publisher: Option<std::thread::JoinHandle<()>>,
    _queryables: Vec<zenoh::query::Queryable<()>>,
    session: zenoh::Session,
}

impl std::fmt::Debug for ZenohBridge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohBridge").finish_non_exhaustive()
    }
}

impl ZenohBridge {
    /// Open the session and start publishing and answering for the robots `names`.
    pub fn start(
        z: &ZenohConfig,
        names: &[String],
        port: OperatorPort,
    ) -> Result<Self, ZenohError> {
        Self::start_on(open_session(z)?, z, names, port)
    }

    /// The same on an open session (shared with the radio-node lanes).
    pub fn start_on(
        session: zenoh::Session,
        z: &ZenohConfig,
        names: &[String],
        port: OperatorPort,
    ) -> Result<Self, ZenohError> {
        let mut queryables = Vec::new();
        let mut keys: Vec<(String, &'static str, Option<String>)> = SWARM_QUERIES
            .iter()
            .map(|(k, op)| (z.key(k), *op, None))
            .collect();
        for n in names {
            keys.push((z.key(&format!("{n}/land")), "land", Some(n.clone())));
            keys.push((z.key(&format!("{n}/go_to")), "goto", Some(n.clone())));
        }
        for (key, op, uav) in keys {
            let (p, commands) = (port.clone(), z.commands);
            let q = session
                .declare_queryable(key.clone())
                .callback({
                    let key = key.clone();
                    move |query| {
                        // A wildcard query (`**`, `all/*`) reaches every queryable it matches: a
                        // command runs only when its key is named exactly; `status` answers any.
                        let reply = if op != "status" && query.key_expr().as_str() != key {
                            json!({"v": super::api::PROTOCOL_VERSION, "id": "zenoh", "ok": false,
                                   "error": format!("{key}: a command query must name its key exactly (no wildcards); not run")})
                            .to_string()
                        } else {
                            let payload = query
                                .payload()
                                .and_then(|b| b.try_to_string().ok().map(|s| s.into_owned()));
                            answer(commands, op, uav.as_deref(), payload.as_deref(), &p)
                        };
                        tracing::info!(key = %query.key_expr(), reply = %reply, "zenoh command query");
                        if let Err(e) = query.reply(key.clone(), reply).wait() {
                            tracing::warn!(error = %e, "zenoh reply not sent");
                        }
                    }
                })
                .wait()
                .map_err(|e| ZenohError(format!("cannot declare {key}: {e}")))?;
            queryables.push(q);
        }
        let stop = Arc::new(AtomicBool::new(false));
        let publisher = {
            let (s, st, cfg, names) = (
                session.clone(),
                Arc::clone(&stop),
                z.clone(),
                names.to_vec(),
            );
            std::thread::Builder::new()
                .name("flockd-zenoh".into())
                .spawn(move || publish_loop(&s, &cfg, &names, &port, &st))
                .map_err(|e| ZenohError(format!("cannot start its thread: {e}")))?
        };
        tracing::info!(
            listen = ?z.listen, connect = ?z.connect, prefix = %z.prefix, commands = ?z.commands,
            "zenoh session open{}", if z.opens_nothing() { " (no endpoint: nothing can reach it)" } else { "" }
        );
        Ok(ZenohBridge {
            stop,
            publisher: Some(publisher),
            _queryables: queryables,
            session,
        })
    }
}

impl Drop for ZenohBridge {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.publisher.take() {
            let _ = h.join();
        }
        if let Err(e) = self.session.close().wait() {
            tracing::debug!(error = %e, "zenoh session close");
        }
    }
}

fn publish_loop(
    s: &zenoh::Session,
    z: &ZenohConfig,
    names: &[String],
    port: &OperatorPort,
    stop: &AtomicBool,
) {
    let json_enc = zenoh::bytes::Encoding::APPLICATION_JSON;
    let declare = |k: String| {
        s.declare_publisher(k.clone())
            .encoding(json_enc.clone())
            .wait()
            .map_err(|e| tracing::error!(key = %k, error = %e, "zenoh publisher not declared"))
            .ok()
    };
    let poses: Vec<_> = names
        .iter()
        .map(|n| declare(z.key(&format!("{n}/pose"))))
        .collect();
    let statuses: Vec<_> = names
        .iter()
        .map(|n| declare(z.key(&format!("{n}/status"))))
        .collect();
    let swarm = declare(z.key("all/status"));
    let period = Duration::from_secs_f64(1.0 / z.pose_rate_hz);
    let status_every = (z.pose_rate_hz / z.status_rate_hz).round().max(1.0) as u64;
    let mut k = 0u64;
    let mut failures = 0u64;
    let mut warned = 0u64;
    let mut next = std::time::Instant::now();
    while !stop.load(Ordering::Relaxed) && !port.stopping() {
        let st = port.status();
        for (u, p) in st.uavs.iter().zip(&poses) {
            let Some(p) = p else { continue };
            let v = pose_json(st.t_s, &u.pos_m, u.data == "fresh");
            failures += u64::from(p.put(v.to_string()).wait().is_err());
        }
        if k % status_every == 0 {
            for (u, p) in st.uavs.iter().zip(&statuses) {
                let Some(p) = p else { continue };
                let mut v = super::api::uav_json(u);
                if let Value::Object(m) = &mut v {
                    m.insert("t_s".into(), json!(st.t_s));
                }
                failures += u64::from(p.put(v.to_string()).wait().is_err());
            }
            if let Some(p) = &swarm {
                let v = super::api::status_json(&st);
                failures += u64::from(p.put(v.to_string()).wait().is_err());
            }
        }
        if failures > warned && failures.is_power_of_two() {
            tracing::warn!(failures, "zenoh publications failed");
            warned = failures;
        }
        k += 1;
        // On a schedule (not "period after the work"), so the rate is the configured one.
        next += period;
        let now = std::time::Instant::now();
        match next.checked_duration_since(now) {
            Some(wait) => std::thread::sleep(wait),
            None => next = now,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_are_gated_and_become_control_socket_requests() {
        assert!(allowed(ZenohCommands::Safety, "land").is_ok());
        assert!(allowed(ZenohCommands::Safety, "kill").is_ok());
        let e = allowed(ZenohCommands::Safety, "takeoff").expect_err("gated");
        assert!(
            e.contains("takeoff over Zenoh is off (zenoh.commands: safety)"),
            "{e}"
        );
        assert!(allowed(ZenohCommands::None, "land").is_err());
        assert!(allowed(ZenohCommands::All, "takeoff").is_ok());
        let r = request(
            "goto",
            Some("cf1"),
            Some(r#"{"pos_m": [0, 0, 1], "duration_s": 2}"#),
        )
        .expect("json");
        let v: Value = serde_json::from_str(&r).expect("json");
        assert_eq!(v["op"], "goto");
        assert_eq!(v["uav"], "cf1");
        assert_eq!(v["duration_s"], 2);
        assert!(request("land", None, Some("[1]")).is_err());
        assert!(request("land", None, Some("  ")).is_ok());
    }
}
