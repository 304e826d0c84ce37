//! The control socket's JSON-lines protocol, version [`PROTOCOL_VERSION`] (pure; the socket
//! module carries the lines). A request is one JSON object per line, `{"v": 1, "id": …, "op":
//! "takeoff"}`; the reply echoes `id` with `"ok": true` or `"ok": false, "error": "<the daemon's
//! reason>"`. Ops: `hello` (version and ops), `takeoff`, `land`, `emergency_land`, `kill`,
//! `consensus`, `waypoint`, `quit`, `reset`, `ack`, `status` (the status view as JSON), and
//! `subscribe` (`rate_hz`, default 10, 1–50: after the reply, one `{"v": 1, "event": "status",
//! "status": {…}}` line per period until the client sends anything or closes). The same safety
//! rules as the keys apply (the commands go through the same port). The plain text commands of
//! `flockd ctl` keep working beside it. Documented in README ("Python API").

use serde_json::{json, Value};

use super::keys::word_of;
use crate::mission::{OperatorCommand, Task};
use crate::runtime::{OperatorPort, StatusView};

/// The protocol version this daemon speaks.
pub const PROTOCOL_VERSION: u64 = 1;

/// Every op, for `hello` and error messages.
pub const OPS: [&str; 14] = [
    "hello",
    "takeoff",
    "land",
    "emergency_land",
    "kill",
    "consensus",
    "waypoint",
    "quit",
    "reset",
    "ack",
    "status",
    "subscribe",
    "goto",
    "formation",
];

/// What the connection does after the reply.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiReply {
    /// The reply line (with its newline).
    pub line: String,
    /// `subscribe`: send the status every this many seconds.
    pub subscribe_every_s: Option<f64>,
}

fn command_of(op: &str) -> Option<OperatorCommand> {
    use OperatorCommand as Op;
    Some(match op {
        "takeoff" => Op::TakeOff,
        "land" => Op::Land,
        "emergency_land" => Op::EmergencyLand,
        "kill" => Op::Kill,
        "consensus" => Op::SwitchTask(Task::Consensus),
        "waypoint" => Op::SwitchTask(Task::Waypoint),
        "quit" => Op::Quit,
        "reset" => Op::Reset,
        "ack" => Op::Acknowledge,
        _ => return None,
    })
}

/// The op of a request line, if it is one (for the rate limit: safety ops always pass).
pub fn op_of(line: &str) -> Option<String> {
    let v: Value = serde_json::from_str(line).ok()?;
    v.get("op").and_then(Value::as_str).map(str::to_owned)
}

/// Whether `op` is a safety command (never rate limited).
pub fn is_safety_op(op: &str) -> bool {
    matches!(op, "kill" | "land" | "emergency_land" | "quit")
}

fn answer(id: &Value, body: Value) -> String {
    let mut m = match body {
        Value::Object(m) => m,
        _ => serde_json::Map::new(),
    };
    m.insert("v".into(), json!(PROTOCOL_VERSION));
    m.insert("id".into(), id.clone());
    let mut s = Value::Object(m).to_string();
    s.push('\n');
    s
}

fn error(id: &Value, why: impl Into<String>) -> ApiReply {
    ApiReply {
        line: answer(id, json!({"ok": false, "error": why.into()})),
        subscribe_every_s: None,
    }
}

/// The reply to one request line.
pub fn reply(line: &str, shared: &OperatorPort) -> ApiReply {
    let v: Value = match serde_json::from_str(line) {
        Ok(v @ Value::Object(_)) => v,
        Ok(_) => return error(&Value::Null, "a request is a JSON object"),
        Err(e) => return error(&Value::Null, format!("not JSON: {e}")),
    };
    let id = v.get("id").cloned().unwrap_or(Value::Null);
    match v.get("v").and_then(Value::as_u64) {
        Some(PROTOCOL_VERSION) => {}
        other => {
            return error(
                &id,
                format!(
                    "protocol version {} not spoken here: this daemon speaks v {PROTOCOL_VERSION}",
                    other.map_or_else(|| "missing".to_owned(), |x| x.to_string())
                ),
            )
        }
    }
    let Some(op) = v.get("op").and_then(Value::as_str) else {
        return error(&id, format!("no \"op\"; ops: {}", OPS.join(", ")));
    };
    if op == "formation" {
        let cmds = match formation_commands(&v, &shared.status()) {
            Ok(c) => c,
            Err(why) => return error(&id, why),
        };
        for c in &cmds {
            if !shared.command(*c) {
                return error(
                    &id,
                    "command queue full: the formation was applied in part (retry)",
                );
            }
        }
        return ApiReply {
            line: answer(&id, json!({"ok": true, "op": op, "changed": cmds.len()})),
            subscribe_every_s: None,
        };
    }
    if op == "goto" {
        return match goto_command(&v, &shared.status()) {
            Ok(cmd) if shared.command(cmd) => ApiReply {
                line: answer(&id, json!({"ok": true, "op": op})),
                subscribe_every_s: None,
            },
            Ok(_) => error(&id, "command queue full: goto dropped (retry)"),
            Err(why) => error(&id, why),
        };
    }
    if let (Some(uav), "land") = (v.get("uav"), op) {
        let name = uav.as_str().unwrap_or_default();
        return match land_uav_command(name, &shared.status()) {
            Ok(cmd) if shared.command(cmd) => ApiReply {
                line: answer(&id, json!({"ok": true, "op": op, "uav": name})),
                subscribe_every_s: None,
            },
            Ok(_) => error(&id, "command queue full: land dropped (retry)"),
            Err(why) => error(&id, why),
        };
    }
    if let Some(uav) = v.get("uav") {
        return error(
            &id,
            format!("per-UAV {op} ({uav}) is not supported by this daemon yet: the op acts on the whole swarm; send it without \"uav\""),
        );
    }
    let ok = |body: Value| ApiReply {
        line: answer(&id, body),
        subscribe_every_s: None,
    };
    match op {
        "hello" => ok(
            json!({"ok": true, "server": "flockd", "version": env!("CARGO_PKG_VERSION"), "ops": OPS}),
        ),
        "status" => ok(json!({"ok": true, "status": status_json(&shared.status())})),
        "subscribe" => {
            let rate = v.get("rate_hz").and_then(Value::as_f64).unwrap_or(10.0);
            if !(1.0..=50.0).contains(&rate) {
                return error(&id, format!("rate_hz {rate} outside 1-50"));
            }
            ApiReply {
                line: answer(&id, json!({"ok": true, "rate_hz": rate})),
                subscribe_every_s: Some(1.0 / rate),
            }
        }
        _ => match command_of(op) {
            Some(cmd) if shared.command(cmd) => ok(json!({"ok": true, "op": op})),
            Some(cmd) => error(
                &id,
                format!("command queue full: {} dropped (retry)", word_of(cmd)),
            ),
            None => error(
                &id,
                format!(
                    "unknown op `{}`; ops: {}",
                    op.chars().take(40).collect::<String>(),
                    OPS.join(", ")
                ),
            ),
        },
    }
}

/// Fastest go-to the daemon accepts, m/s (the straight line over the ramp's duration).
pub const GOTO_MAX_SPEED_MPS: f64 = 1.0;
/// Lowest go-to target, m (above the floor's ground effect).
pub const GOTO_MIN_Z_M: f64 = 0.2;
/// A go-to target stays this far inside the flight volume, m.
pub const GOTO_MARGIN_M: f64 = 0.1;

/// A `goto` request (`uav` by name, `pos_m` [x, y, z], `duration_s`) as a command, or why not.
pub fn goto_command(v: &Value, s: &StatusView) -> Result<OperatorCommand, String> {
    let name = v
        .get("uav")
        .and_then(Value::as_str)
        .ok_or("goto needs \"uav\": a robot name")?;
    let (i, row) = s
        .uavs
        .iter()
        .enumerate()
        .find(|(_, u)| u.name == name)
        .ok_or_else(|| {
            let names: Vec<&str> = s.uavs.iter().map(|u| u.name.as_str()).collect();
            format!("goto: no robot `{name}` (robots: {})", names.join(", "))
        })?;
    let p: Vec<f64> = v
        .get("pos_m")
        .and_then(Value::as_array)
        .map(|a| a.iter().filter_map(Value::as_f64).collect())
        .unwrap_or_default();
    let [x, y, z] = <[f64; 3]>::try_from(p)
        .map_err(|_| "goto needs \"pos_m\": [x, y, z] in metres".to_owned())?;
    let dur = v
        .get("duration_s")
        .and_then(Value::as_f64)
        .ok_or("goto needs \"duration_s\"")?;
    if ![x, y, z, dur].iter().all(|f| f.is_finite()) || !(0.5..=60.0).contains(&dur) {
        return Err(format!(
            "goto: duration_s {dur} outside 0.5-60 s, or a coordinate is not a number"
        ));
    }
    if !matches!(s.state, "hover" | "waypoint" | "consensus") {
        return Err(format!(
            "goto needs the swarm in the air (hover, waypoint or consensus); it is {}",
            s.state
        ));
    }
    if let Some([lo, hi]) = s.volume_m {
        let inside = [x, y, z]
            .iter()
            .zip(lo.iter().zip(hi.iter()))
            .all(|(c, (l, h))| *c >= l + GOTO_MARGIN_M && *c <= h - GOTO_MARGIN_M);
        if !inside {
            return Err(format!(
                "goto: [{x}, {y}, {z}] m is not {GOTO_MARGIN_M} m inside the flight volume {lo:?}..{hi:?} m"
            ));
        }
    }
    if z < GOTO_MIN_Z_M {
        return Err(format!("goto: z {z} m is below {GOTO_MIN_Z_M} m"));
    }
    let d = ((x - row.pos_m[0]).powi(2) + (y - row.pos_m[1]).powi(2) + (z - row.pos_m[2]).powi(2))
        .sqrt();
    if d / dur > GOTO_MAX_SPEED_MPS {
        return Err(format!(
            "goto: {d:.2} m in {dur} s is faster than {GOTO_MAX_SPEED_MPS} m/s: give it at least {:.1} s",
            d / GOTO_MAX_SPEED_MPS
        ));
    }
    let mm = |m: f64| (m * 1000.0).round() as i32;
    Ok(OperatorCommand::GoTo {
        uav: u16::try_from(i).map_err(|_| "goto: too many robots".to_owned())?,
        pos_mm: [mm(x), mm(y), mm(z)],
        duration_ms: (dur * 1000.0).round() as u32,
    })
}

/// Slots closer than this after a formation change are refused, m.
pub const FORMATION_MIN_SEPARATION_M: f64 = 0.3;

/// A `formation` request (`offsets`: `{name: [x, y]}` m, for any of the robots) as commands, or
/// why not: every slot (leader + offset) stays 0.1 m inside the flight volume and
/// [`FORMATION_MIN_SEPARATION_M`] from the others.
pub fn formation_commands(v: &Value, s: &StatusView) -> Result<Vec<OperatorCommand>, String> {
    let map = v
        .get("offsets")
        .and_then(Value::as_object)
        .ok_or("formation needs \"offsets\": {robot: [x, y]} in metres")?;
    let mut offsets: Vec<[f64; 2]> = s.uavs.iter().map(|u| u.offset_m).collect();
    let mut changed = Vec::with_capacity(map.len());
    for (name, xy) in map {
        let i = s.uavs.iter().position(|u| &u.name == name).ok_or_else(|| {
            let names: Vec<&str> = s.uavs.iter().map(|u| u.name.as_str()).collect();
            format!(
                "formation: no robot `{name}` (robots: {})",
                names.join(", ")
            )
        })?;
        let p: Vec<f64> = xy
            .as_array()
            .map(|a| a.iter().filter_map(Value::as_f64).collect())
            .unwrap_or_default();
        let off = <[f64; 2]>::try_from(p)
            .ok()
            .filter(|o| o.iter().all(|c| c.is_finite()))
            .ok_or_else(|| format!("formation: {name} needs [x, y] in metres"))?;
        if let Some(o) = offsets.get_mut(i) {
            *o = off;
        }
        changed.push(i);
    }
    let slot = |o: &[f64; 2]| [s.leader_xy_m[0] + o[0], s.leader_xy_m[1] + o[1]];
    for (i, o) in offsets.iter().enumerate() {
        let name = s.uavs.get(i).map_or("?", |u| u.name.as_str());
        let p = slot(o);
        if let Some([lo, hi]) = s.volume_m {
            let inside = (0..2).all(|k| {
                let (c, l, h) = (p.get(k), lo.get(k), hi.get(k));
                matches!((c, l, h), (Some(c), Some(l), Some(h)) if *c >= l + GOTO_MARGIN_M && *c <= h - GOTO_MARGIN_M)
            });
            if !inside {
                return Err(format!("formation: {name}'s slot ({:.2}, {:.2}) m is not {GOTO_MARGIN_M} m inside the flight volume", p[0], p[1]));
            }
        }
        for (j, q) in offsets.iter().enumerate().skip(i + 1) {
            let q = slot(q);
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            if d < FORMATION_MIN_SEPARATION_M {
                let other = s.uavs.get(j).map_or("?", |u| u.name.as_str());
                return Err(format!("formation: the slots of {name} and {other} would be {d:.2} m apart (at least {FORMATION_MIN_SEPARATION_M} m)"));
            }
        }
    }
    changed
        .into_iter()
        .map(|i| {
            let o = offsets.get(i).copied().unwrap_or_default();
            let mm = |m: f64| (m * 1000.0).round() as i32;
            Ok(OperatorCommand::SetOffset {
                uav: u16::try_from(i).map_err(|_| "formation: too many robots".to_owned())?,
                offset_mm: [mm(o[0]), mm(o[1])],
            })
        })
        .collect()
}

/// Land robot `name` alone (it must be flying with the swarm), or why not.
pub fn land_uav_command(name: &str, s: &StatusView) -> Result<OperatorCommand, String> {
    let i = s.uavs.iter().position(|u| u.name == name).ok_or_else(|| {
        let names: Vec<&str> = s.uavs.iter().map(|u| u.name.as_str()).collect();
        format!("land: no robot `{name}` (robots: {})", names.join(", "))
    })?;
    if !matches!(s.state, "taking_off" | "hover" | "waypoint" | "consensus") {
        return Err(format!(
            "land {name}: the swarm is not flying ({}); `land` alone lands the swarm",
            s.state
        ));
    }
    if s.uavs.get(i).is_some_and(|u| u.state == "onboard-land") {
        return Err(format!("land {name}: it is landing on its own already"));
    }
    Ok(OperatorCommand::LandUav {
        uav: u16::try_from(i).map_err(|_| "land: too many robots".to_owned())?,
    })
}

/// One `subscribe` update line.
pub fn status_event(s: &StatusView) -> String {
    let mut line =
        json!({"v": PROTOCOL_VERSION, "event": "status", "status": status_json(s)}).to_string();
    line.push('\n');
    line
}

/// One UAV's row of the status view as JSON.
pub fn uav_json(u: &crate::runtime::status::UavStatusRow) -> Value {
    json!({
        "name": u.name,
        "state": u.state,
        "data": u.data,
        "pos_m": u.pos_m,
        "slot_err_m": u.slot_err_m,
        "offset_m": u.offset_m,
        "link_ok": u.link.link_ok,
        "link_quality": u.link.quality,
        "rssi_dbm": u.link.rssi_dbm,
        "battery_v": u.link.battery_v,
        "supervisor": super::view::supervisor_word(u.link.supervisor),
        "cmd": {"roll_deg": u.cmd.roll_deg, "pitch_deg": u.cmd.pitch_deg, "thrust_pwm": u.cmd.thrust_pwm},
    })
}

/// The status view as JSON.
pub fn status_json(s: &StatusView) -> Value {
    let uavs: Vec<Value> = s.uavs.iter().map(uav_json).collect();
    json!({
        "t_s": s.t_s,
        "state": s.state,
        "script": s.script.to_string(),
        "uavs": uavs,
        "mocap_rate_hz": s.mocap_rate_hz,
        "failsafes": s.failsafes.iter().map(|(t, m)| json!({"t_s": t, "message": m})).collect::<Vec<_>>(),
        "last_refusal": s.last_refusal,
        "run_dir": s.run_dir,
        "panicked": s.panicked,
    })
}
