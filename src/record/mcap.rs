//! The flight's telemetry channels, encoded once by the recorder (never the control loop) and
//! written to `run.mcap` (an MCAP file Foxglove opens, `recording.mcap: true`) and/or handed to
//! the live Foxglove view (`--foxglove`, `crate::operator::foxglove`). JSON-encoded channels,
//! times in the run's clock (ns since mission start; the simulator's warm-up before it, with
//! negative times, is in `ticks.csv` only):
//! * `/tf` `foxglove.FrameTransforms` on each tick with a new pose, at the mocap rate: each UAV
//!   with a fresh measured position (frame `world` → its name; orientation not recorded:
//!   identity); `/truth/tf` every tick, the simulator's true positions;
//! * `/scene` `foxglove.SceneUpdate` at 10 Hz: each UAV (sphere), its slot (cube), the graph's
//!   edges (lines, green at trust 1 fading to red at 0) and the flight volume;
//! * `/setpoints` every tick: roll, pitch, yaw rate and thrust as commanded, per UAV;
//! * `/trust` every tick: d_ij per edge; `/mission` on each state change;
//! * `/links` and `/mocap` at 10 Hz: link quality, RSSI, battery, supervisor bits, protocol;
//!   the pose-quality counters;
//! * `/events`: every `events.jsonl` line; `/log` `foxglove.Log`: failsafes (WARNING) and
//!   state changes (INFO);
//! * `/firmware_log`: each `firmware_logging` sample as it arrives (`crate::record::fwlog`).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde_json::json;

use super::RecordError;
use crate::control::tick::TickRecord;
use flockd_core::station::LinkStatus;

/// 10 Hz channels are written this often, s.
const SLOW_EVERY_S: f64 = 0.1;

/// Every channel: topic, schema name, the schema's required properties. A channel's id is its
/// index + 1 (in `run.mcap` and in the live view).
pub const TOPICS: [(&str, &str, &[&str]); 11] = [
    ("/tf", "foxglove.FrameTransforms", &["transforms"]),
    ("/truth/tf", "foxglove.FrameTransforms", &["transforms"]),
    ("/scene", "foxglove.SceneUpdate", &["deletions", "entities"]),
    ("/setpoints", "flockd.Setpoints", &["t_s", "uavs"]),
    ("/trust", "flockd.Trust", &["t_s", "edges"]),
    ("/mission", "flockd.MissionState", &["t_s", "state"]),
    ("/links", "flockd.Links", &["t_s", "uavs"]),
    ("/mocap", "flockd.MocapCounters", &["t_s", "counters"]),
    ("/events", "flockd.Event", &["t_s", "kind"]),
    (
        "/log",
        "foxglove.Log",
        &["timestamp", "level", "message", "name", "file", "line"],
    ),
    (
        "/firmware_log",
        "flockd.FirmwareLog",
        &["t_s", "uav", "topic", "fw_time_ms", "values"],
    ),
];

/// The channels' ids (index into [`TOPICS`] + 1).
#[derive(Debug, Clone, Copy)]
struct Channels {
    tf: u16,
    truth: u16,
    scene: u16,
    setpoints: u16,
    trust: u16,
    mission: u16,
    links: u16,
    mocap: u16,
    events: u16,
    log: u16,
    fwlog: u16,
}

const CH: Channels = Channels {
    tf: 1,
    truth: 2,
    scene: 3,
    setpoints: 4,
    trust: 5,
    mission: 6,
    links: 7,
    mocap: 8,
    events: 9,
    log: 10,
    fwlog: 11,
};

/// One encoded message for the live view: channel id, log time (ns), JSON bytes.
#[derive(Debug)]
pub struct LiveMsg {
    /// Channel id ([`TOPICS`] index + 1).
    pub channel: u16,
    /// Log time, ns since the mission start.
    pub t_ns: u64,
    /// The JSON message.
    pub data: Vec<u8>,
}

/// Where the live view's messages go (a lagging viewer misses messages; the recorder never
/// waits).
pub type LiveTx = tokio::sync::broadcast::Sender<std::sync::Arc<LiveMsg>>;

/// What the scene draws besides the UAVs.
#[derive(Debug, Clone)]
pub struct Scene {
    /// UAV names, config order.
    pub names: Vec<String>,
    /// Graph edges (i listens to j), in the tick record's order.
    pub edges: Vec<(usize, usize)>,
    /// Each UAV's slot offset from the leader (x, y), m.
    pub offsets_xy_m: Vec<[f64; 2]>,
    /// The leader, m.
    pub leader_m: [f64; 3],
    /// The flight volume's corners, m.
    pub volume_m: [[f64; 3]; 2],
}

/// Encodes the channels; writes `run.mcap` and/or feeds the live view.
pub struct McapRecorder {
    path: PathBuf,
    w: Option<mcap::Writer<BufWriter<File>>>,
    live: Option<LiveTx>,
    ch: Channels,
    scene: Scene,
    seq: u32,
    buf: Vec<u8>,
    last_slow_s: f64,
    mocap: vicon::quality::QualityStats,
    state: Option<&'static str>,
}

fn err(path: &Path, e: mcap::McapError) -> RecordError {
    RecordError::io(path, std::io::Error::other(e.to_string()))
}

/// A JSON schema for a JSON channel: an object with these required properties.
pub fn schema(props: &[&str]) -> Vec<u8> {
    let p: serde_json::Map<String, serde_json::Value> =
        props.iter().map(|k| ((*k).to_owned(), json!({}))).collect();
    json!({"type": "object", "properties": p, "required": props})
        .to_string()
        .into_bytes()
}

fn time(t_s: f64) -> serde_json::Value {
    let ns = ns_of(t_s);
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn ns_of(t_s: f64) -> u64 {
    // Run time ≥ 0 here; microsecond-exact like the other records.
    ((t_s.max(0.0) * 1e6).round() as u64) * 1000
}

fn xyz(v: &[f64; 3]) -> serde_json::Value {
    json!({"x": v[0], "y": v[1], "z": v[2]})
}

const IDENTITY: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

fn pose(p: &[f64; 3]) -> serde_json::Value {
    json!({"position": xyz(p), "orientation": {"x": IDENTITY[0], "y": IDENTITY[1], "z": IDENTITY[2], "w": IDENTITY[3]}})
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> serde_json::Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

impl McapRecorder {
    /// Write `path` (`Some`: `run.mcap`) and/or feed `live`, every channel declared.
    pub fn create(
        path: Option<&Path>,
        live: Option<LiveTx>,
        scene: Scene,
    ) -> Result<Self, RecordError> {
        let w = match path {
            Some(p) => Some(open_mcap(p)?),
            None => None,
        };
        Ok(McapRecorder {
            path: path.map_or_else(|| PathBuf::from("run.mcap"), Path::to_path_buf),
            w,
            live,
            ch: CH,
            scene,
            seq: 0,
            buf: Vec::with_capacity(4096),
            last_slow_s: f64::NEG_INFINITY,
            mocap: vicon::quality::QualityStats::default(),
            state: None,
        })
    }

    fn put(&mut self, channel: u16, t_s: f64, v: &serde_json::Value) -> Result<(), RecordError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, v)
            .map_err(|e| RecordError::io(&self.path, std::io::Error::other(e)))?;
        self.seq = self.seq.wrapping_add(1);
        let t = ns_of(t_s);
        if let Some(tx) = self.live.as_ref().filter(|tx| tx.receiver_count() > 0) {
            // No viewer: nothing is sent; a full queue drops the viewer's oldest messages.
            let _ = tx.send(std::sync::Arc::new(LiveMsg {
                channel,
                t_ns: t,
                data: self.buf.clone(),
            }));
        }
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time: t,
            publish_time: t,
        };
        match self.w.as_mut() {
            Some(w) => w
                .write_to_known_channel(&header, &self.buf)
                .map_err(|e| err(&self.path, e)),
            None => Ok(()),
        }
    }

    fn name(&self, i: usize) -> &str {
        self.scene.names.get(i).map_or("?", String::as_str)
    }

    fn transforms(
        &self,
        t_s: f64,
        pos: impl Iterator<Item = (usize, [f64; 3])>,
    ) -> serde_json::Value {
        let tf: Vec<_> = pos
            .map(|(i, p)| {
                json!({
                    "timestamp": time(t_s),
                    "parent_frame_id": "world",
                    "child_frame_id": self.name(i),
                    "translation": xyz(&p),
                    "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                })
            })
            .collect();
        json!({ "transforms": tf })
    }

    /// UAV `i`'s new formation offset (x, y), m: its slot in the scene moves.
    pub fn set_offset(&mut self, i: usize, off: [f64; 2]) {
        if let Some(o) = self.scene.offsets_xy_m.get_mut(i) {
            *o = off;
        }
    }

    /// The latest pose-quality counters (written with the next 10 Hz sample).
    pub fn set_mocap(&mut self, q: vicon::quality::QualityStats) {
        self.mocap = q;
    }

    /// One control tick at run time `t_s` that ingested `new_frames` mocap frames (ticks before
    /// the mission start are skipped).
    pub fn tick(
        &mut self,
        t_s: f64,
        new_frames: usize,
        rec: &TickRecord,
        truth: Option<&[Vector3<f64>]>,
        links: &[LinkStatus],
    ) -> Result<(), RecordError> {
        if t_s < 0.0 {
            return Ok(());
        }
        let pos: Vec<[f64; 3]> = rec
            .uavs
            .iter()
            .map(|u| [u.pos_m.x, u.pos_m.y, u.pos_m.z])
            .collect();
        // Poses at the mocap rate: the UAVs with a new measurement this tick.
        let fresh: Vec<(usize, [f64; 3])> = rec
            .uavs
            .iter()
            .zip(&pos)
            .enumerate()
            .filter(|(_, (u, _))| u.status == crate::control::tick::UavStatus::Fresh)
            .map(|(i, (_, p))| (i, *p))
            .collect();
        if new_frames > 0 && !fresh.is_empty() {
            let tf = self.transforms(t_s, fresh.into_iter());
            self.put(self.ch.tf, t_s, &tf)?;
        }
        if let Some(tr) = truth {
            let v = self.transforms(t_s, tr.iter().map(|p| [p.x, p.y, p.z]).enumerate());
            self.put(self.ch.truth, t_s, &v)?;
        }
        let sp: Vec<_> = rec
            .uavs
            .iter()
            .enumerate()
            .map(|(i, u)| {
                json!({
                    "uav": self.name(i),
                    "roll_deg": u.cmd.roll_deg,
                    "pitch_deg": u.cmd.pitch_deg,
                    "yaw_rate_dps": u.cmd.yaw_rate_dps,
                    "thrust_pwm": u.cmd.thrust_pwm,
                })
            })
            .collect();
        self.put(self.ch.setpoints, t_s, &json!({"t_s": t_s, "uavs": sp}))?;
        let edges: Vec<_> = self
            .scene
            .edges
            .iter()
            .zip(&rec.edge_d)
            .map(|(&(i, j), d)| json!({"i": self.name(i), "j": self.name(j), "d": d}))
            .collect();
        self.put(self.ch.trust, t_s, &json!({"t_s": t_s, "edges": edges}))?;
        let state = rec.state.name();
        if self.state != Some(state) {
            self.state = Some(state);
            self.put(self.ch.mission, t_s, &json!({"t_s": t_s, "state": state}))?;
            self.log(t_s, 2, &format!("mission state {state}"))?;
        }
        if t_s - self.last_slow_s >= SLOW_EVERY_S - 1e-9 {
            self.last_slow_s = t_s;
            let ls: Vec<_> = links
                .iter()
                .enumerate()
                .map(|(i, l)| {
                    json!({
                        "uav": self.name(i),
                        "connected": l.connected,
                        "link_ok": l.link_ok,
                        "quality": l.quality,
                        "rssi_dbm": l.rssi_dbm,
                        "battery_v": l.battery_v,
                        "supervisor": l.supervisor,
                        "crtp_protocol": l.proto,
                        "silent_ms": l.silent_ms,
                    })
                })
                .collect();
            self.put(self.ch.links, t_s, &json!({"t_s": t_s, "uavs": ls}))?;
            let counters = super::summary::mocap_counters(&self.mocap, None, &[]);
            let m = json!({"t_s": t_s, "counters": counters});
            self.put(self.ch.mocap, t_s, &m)?;
            let scene = self.scene_update(t_s, &pos, &rec.edge_d);
            self.put(self.ch.scene, t_s, &scene)?;
        }
        Ok(())
    }

    fn scene_update(&self, t_s: f64, pos: &[[f64; 3]], d: &[f64]) -> serde_json::Value {
        let s = &self.scene;
        let empty = json!([]);
        let entity = |id: &str, cubes: serde_json::Value, spheres: serde_json::Value, lines| {
            json!({
                "timestamp": time(t_s), "frame_id": "world", "id": id,
                "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false, "metadata": [],
                "arrows": [], "cubes": cubes, "spheres": spheres, "cylinders": [],
                "lines": lines, "triangles": [], "texts": [], "models": [],
            })
        };
        let mut entities = Vec::with_capacity(pos.len() + 2);
        for (i, p) in pos.iter().enumerate() {
            let sphere = json!([{"pose": pose(p), "size": xyz(&[0.1, 0.1, 0.05]), "color": rgba(0.2, 0.4, 1.0, 1.0)}]);
            let off = s.offsets_xy_m.get(i).copied().unwrap_or([0.0; 2]);
            let slot = [
                s.leader_m[0] + off[0],
                s.leader_m[1] + off[1],
                s.leader_m[2],
            ];
            let cube = json!([{"pose": pose(&slot), "size": xyz(&[0.06, 0.06, 0.06]), "color": rgba(0.6, 0.6, 0.6, 0.5)}]);
            entities.push(entity(self.name(i), cube, sphere, empty.clone()));
        }
        let lines: Vec<_> = s
            .edges
            .iter()
            .zip(d)
            .filter_map(|(&(i, j), d)| {
                let (a, b) = (pos.get(i)?, pos.get(j)?);
                let t = d.clamp(0.0, 1.0);
                Some(json!({
                    "type": 0, "pose": pose(&[0.0; 3]), "thickness": 0.01 + 0.02 * t,
                    "scale_invariant": false, "points": [xyz(a), xyz(b)],
                    "color": rgba(1.0 - t, t, 0.0, 0.8), "colors": [], "indices": [],
                }))
            })
            .collect();
        entities.push(entity("graph", empty.clone(), empty.clone(), json!(lines)));
        let [lo, hi] = s.volume_m;
        let centre = [
            (lo[0] + hi[0]) / 2.0,
            (lo[1] + hi[1]) / 2.0,
            (lo[2] + hi[2]) / 2.0,
        ];
        let size = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        let volume = json!([{"pose": pose(&centre), "size": xyz(&size), "color": rgba(0.5, 0.5, 0.5, 0.08)}]);
        entities.push(entity("flight_volume", volume, empty.clone(), empty));
        json!({"deletions": [], "entities": entities})
    }

    fn log(&mut self, t_s: f64, level: u8, message: &str) -> Result<(), RecordError> {
        let v = json!({
            "timestamp": time(t_s), "level": level, "message": message,
            "name": "flockd", "file": "", "line": 0,
        });
        self.put(self.ch.log, t_s.max(0.0), &v)
    }

    /// One `events.jsonl` line (a failsafe also goes to `/log` as a WARNING).
    pub fn event(
        &mut self,
        t_s: f64,
        kind: &str,
        fields: &serde_json::Value,
    ) -> Result<(), RecordError> {
        let mut obj = match fields {
            serde_json::Value::Object(m) => m.clone(),
            _ => serde_json::Map::new(),
        };
        obj.insert("t_s".into(), json!(t_s));
        obj.insert("kind".into(), json!(kind));
        self.put(
            self.ch.events,
            t_s.max(0.0),
            &serde_json::Value::Object(obj),
        )?;
        if kind == "failsafe" {
            let m = fields
                .get("message")
                .and_then(|m| m.as_str())
                .unwrap_or("failsafe");
            self.log(t_s, 3, &format!("FAILSAFE {m}"))?;
        }
        Ok(())
    }

    /// One `firmware_logging` sample (`crate::record::fwlog::FwLogWriter::json`); the
    /// simulator's warm-up (negative times) is in the CSV files only.
    pub fn firmware_log(&mut self, t_s: f64, v: &serde_json::Value) -> Result<(), RecordError> {
        if t_s < 0.0 {
            return Ok(());
        }
        self.put(self.ch.fwlog, t_s, v)
    }

    /// Write the summary and index and close the file.
    pub fn finish(mut self) -> Result<(), RecordError> {
        if let Some(w) = self.w.as_mut() {
            w.finish().map_err(|e| err(&self.path, e))?;
        }
        Ok(())
    }
}

/// `run.mcap` at `path` with every channel of [`TOPICS`], ids 1.. in order: zstd chunks,
/// compressed on the recorder thread itself (no worker threads competing with the control loop
/// on a small machine).
fn open_mcap(path: &Path) -> Result<mcap::Writer<BufWriter<File>>, RecordError> {
    let f = File::create(path).map_err(|e| RecordError::io(path, e))?;
    let opts = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0);
    let mut w = opts.create(BufWriter::new(f)).map_err(|e| err(path, e))?;
    let meta = BTreeMap::new();
    for (k, (topic, name, props)) in TOPICS.iter().enumerate() {
        let id = u16::try_from(k + 1).unwrap_or(u16::MAX);
        w.add_schema_with_id(id, name, "jsonschema", &schema(props))
            .map_err(|e| err(path, e))?;
        w.add_channel_with_id(id, id, topic, "json", &meta)
            .map_err(|e| err(path, e))?;
    }
    Ok(w)
}
