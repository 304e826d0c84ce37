//! The run-folder writer shared by `flockd sim` and `flockd run`: feeds every control tick into
//! `ticks.csv`, `trust.csv`, `inputs.bin` and the summary, logs mission state changes to
//! `events.jsonl`, and at the end writes `summary.json` and the PNG plots.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde_json::json;

use super::csv::{EventsWriter, TickRow, TicksWriter, TrustRow, TrustWriter};
use super::inputs::{InputsWriter, RunSetup};
use super::plot::{line_plot, Marker, PlotSpec, Series};
use super::summary::{PushWindow, SummaryAcc, UavSummary};
use super::{write_json, RecordError};
use crate::control::tick::TickRecord;
use crate::mission::MissionState;
use flockd_core::station::{Failsafe, LinkStatus, Response, StationInputs};

/// What the recorder needs to know about the swarm.
#[derive(Debug, Clone)]
pub struct RunMeta {
    /// UAV names in config order.
    pub names: Vec<String>,
    /// Edges (i, j) in the order of the tick record's per-edge fields.
    pub edges: Vec<(usize, usize)>,
    /// Formation offsets Δ_i (x, y), m.
    pub offsets_xy_m: Vec<[f64; 2]>,
    /// Leader x_0 (x, y), m.
    pub leader_xy_m: [f64; 2],
    /// The scripted push the summary reports on, if any.
    pub push: Option<PushWindow>,
    /// Plot title prefix, e.g. the config file name.
    pub title: String,
    /// Mission start: every time in the run folder is relative to it (the simulator's warm-up,
    /// before the mission starts, has negative times).
    pub t0: flocktime::Instant,
    /// The leader's height (the slots' z), m.
    pub leader_z_m: f64,
    /// The flight volume's corners, m.
    pub volume_m: [[f64; 3]; 2],
    /// Also write `run.mcap` (`recording.mcap`).
    pub mcap: bool,
    /// Feed the live Foxglove view (`--foxglove`).
    pub live: Option<super::mcap::LiveTx>,
}

/// Seconds from `t0` to `t` (negative before `t0`), exact to the microsecond.
pub fn rel_s(t: flocktime::Instant, t0: flocktime::Instant) -> f64 {
    let d = i128::from(t.as_micros()) - i128::from(t0.as_micros());
    d as f64 * 1e-6
}

/// Most event markers a plot carries.
const MAX_PLOT_EVENTS: usize = 24;

/// Plot samples are kept at most this often at first, s (plots need no more than 50 Hz).
const PLOT_EVERY_S: f64 = 0.02;

/// Plot points kept per series: when a series fills, every other point is dropped and the
/// sampling interval doubles, so a daemon left running for hours holds a bounded plot (≤ 4 Ki
/// points per series, 64 KiB: more than a plot's width in pixels) that still spans the whole
/// run. A paper flight (36 s at 50 Hz, 1800 points) is never decimated.
pub const MAX_PLOT_POINTS: usize = 4 * 1024;

/// Writes one run folder.
pub struct RunRecorder {
    dir: PathBuf,
    meta: RunMeta,
    ticks: TicksWriter,
    trust: TrustWriter,
    events: EventsWriter,
    inputs: InputsWriter,
    summary: SummaryAcc,
    last_state: Option<MissionState>,
    /// Event markers for the plots (take-off, consensus, landing, kill, failsafes), capped.
    plot_events: Vec<Marker>,
    /// Whether the run ever left the ground (the z plot's title says what it shows).
    landed_or_landing: bool,
    last_plot_s: f64,
    plot_every_s: f64,
    xs: Vec<Series>,
    ys: Vec<Series>,
    zs: Vec<Series>,
    ds: Vec<Series>,
    rows: u64,
    protos: Vec<Option<u8>>,
    link_state: Vec<LinkState>,
    mcap: Option<super::mcap::McapRecorder>,
    fwlog: Option<super::fwlog::FwLogWriter>,
}

/// What the recorder remembers of one UAV's link between ticks.
#[derive(Debug, Clone, Copy, Default)]
struct LinkState {
    ok: bool,
    lost_at: Option<f64>,
}

impl RunRecorder {
    /// Create the run folder `dir`, copy the config text into it and open the files; `setup` is
    /// how the control core was built (kept in `inputs.bin` for replay).
    pub fn create(
        dir: &Path,
        config_text: &str,
        meta: RunMeta,
        setup: &RunSetup,
    ) -> Result<Self, RecordError> {
        super::create_run_dir(dir)?;
        let cfg = dir.join("config.yaml");
        std::fs::write(&cfg, config_text).map_err(|e| RecordError::io(&cfg, e))?;
        let series = |prefix: &str| -> Vec<Series> {
            meta.names
                .iter()
                .map(|n| Series {
                    label: format!("{prefix}{n}"),
                    points: Vec::new(),
                })
                .collect()
        };
        let ds = meta
            .edges
            .iter()
            .map(|&(i, j)| Series {
                label: format!(
                    "d {}<-{}",
                    meta.names.get(i).map_or("?", String::as_str),
                    meta.names.get(j).map_or("?", String::as_str)
                ),
                points: Vec::new(),
            })
            .collect();
        Ok(RunRecorder {
            ticks: TicksWriter::create(&dir.join("ticks.csv"))?,
            trust: TrustWriter::create(&dir.join("trust.csv"))?,
            events: EventsWriter::create(&dir.join("events.jsonl"))?,
            inputs: InputsWriter::create(dir, setup)?,
            summary: SummaryAcc::new(meta.names.clone(), meta.push),
            xs: series(""),
            ys: series(""),
            zs: series(""),
            ds,
            last_state: None,
            plot_events: Vec::with_capacity(MAX_PLOT_EVENTS),
            landed_or_landing: false,
            last_plot_s: f64::NEG_INFINITY,
            plot_every_s: PLOT_EVERY_S,
            rows: 0,
            protos: vec![None; meta.names.len()],
            link_state: vec![LinkState::default(); meta.names.len()],
            mcap: if meta.mcap || meta.live.is_some() {
                let file = dir.join("run.mcap");
                Some(super::mcap::McapRecorder::create(
                    meta.mcap.then_some(file.as_path()),
                    meta.live.clone(),
                    super::mcap::Scene {
                        names: meta.names.clone(),
                        edges: meta.edges.clone(),
                        offsets_xy_m: meta.offsets_xy_m.clone(),
                        leader_m: [meta.leader_xy_m[0], meta.leader_xy_m[1], meta.leader_z_m],
                        volume_m: meta.volume_m,
                    },
                )?)
            } else {
                None
            },
            fwlog: None,
            dir: dir.to_path_buf(),
            meta,
        })
    }

    /// Write `config.resolved.yaml`: the typed config after defaults and validation, as the run
    /// used it (`config.yaml` is the text as written).
    /// Also prepares the `firmware_log/` files of the robots' `firmware_logging` topics.
    pub fn write_resolved(&mut self, c: &crate::config::Config) -> Result<(), RecordError> {
        let w = super::fwlog::FwLogWriter::new(
            &self.dir,
            c.robots
                .iter()
                .map(|r| (r.name.clone(), r.firmware_logging.clone()))
                .collect(),
        );
        self.fwlog = (!w.is_empty()).then_some(w);
        let p = self.dir.join("config.resolved.yaml");
        std::fs::write(&p, super::resolved::to_yaml(c)).map_err(|e| RecordError::io(&p, e))
    }

    /// One `firmware_logging` message from a radio thread: a sample into its CSV file and
    /// `/firmware_log`; a start or refusal into `events.jsonl`.
    pub fn firmware_log(&mut self, m: &super::fwlog::FwLogMsg) -> Result<(), RecordError> {
        use super::fwlog::FwLogMsg;
        let Some(w) = self.fwlog.as_mut() else {
            return Ok(());
        };
        match m {
            FwLogMsg::Sample(s) => {
                let t_s = rel_s(s.at, self.meta.t0);
                w.sample(t_s, s)?;
                if let (Some(mc), Some(v)) = (self.mcap.as_mut(), w.json(t_s, s)) {
                    mc.firmware_log(t_s, &v)?;
                }
                Ok(())
            }
            FwLogMsg::Started { uav, topic, at } => {
                let Some((name, spec)) = w.topic(*uav, *topic) else {
                    return Ok(());
                };
                let fields = json!({"uav": name, "topic": spec.topic, "rate_hz": spec.rate_hz, "vars": spec.vars});
                self.event(rel_s(*at, self.meta.t0), "firmware_log_started", fields)
            }
            FwLogMsg::Refused {
                uav,
                topic,
                why,
                at,
            } => {
                let Some((name, spec)) = w.topic(*uav, *topic) else {
                    return Ok(());
                };
                let message = super::fwlog::refusal_text(name, spec, *why);
                let fields = json!({"uav": name, "topic": spec.topic, "message": message});
                self.event(rel_s(*at, self.meta.t0), "firmware_log_refused", fields)
            }
        }
    }

    /// The run folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The run's metadata.
    pub fn meta(&self) -> &RunMeta {
        &self.meta
    }

    /// Record failsafes (one `failsafe` event each: cause, UAV, measured value and unit, link
    /// quality, what the mission did, and the message the log and status view show).
    pub fn failsafes(&mut self, fs: &[Failsafe]) -> Result<(), RecordError> {
        for f in fs {
            let t_s = rel_s(f.at, self.meta.t0);
            let uav = f.uav.and_then(|i| self.meta.names.get(i)).cloned();
            if self.plot_events.len() < MAX_PLOT_EVENTS {
                let who = uav.as_deref().map(|u| format!(" {u}")).unwrap_or_default();
                self.plot_events.push(Marker {
                    t_s,
                    label: format!("{}{who}", f.cause.name()),
                });
            }
            self.emit(
                t_s,
                "failsafe",
                json!({
                    "cause": f.cause.name(),
                    "uav": uav,
                    "value": if f.value.is_finite() { json!(f.value) } else { json!(null) },
                    "unit": f.unit(),
                    "quality": f.quality,
                    "response": f.response.name(),
                    "others": f.others.map(Response::name),
                    "message": f.message(&self.meta.names),
                }),
            )?;
        }
        Ok(())
    }

    /// One `events.jsonl` line, and its `/events` message in `run.mcap`.
    fn emit(&mut self, t_s: f64, kind: &str, fields: serde_json::Value) -> Result<(), RecordError> {
        if let Some(m) = self.mcap.as_mut() {
            m.event(t_s, kind, &fields)?;
        }
        self.events.write(t_s, kind, fields)
    }

    /// The pose-quality counters so far (for `run.mcap`'s `/mocap`).
    pub fn mocap_quality(&mut self, q: vicon::quality::QualityStats) {
        if let Some(m) = self.mcap.as_mut() {
            m.set_mocap(q);
        }
    }

    /// Record an event.
    pub fn event(
        &mut self,
        t_s: f64,
        kind: &str,
        fields: serde_json::Value,
    ) -> Result<(), RecordError> {
        self.emit(t_s, kind, fields)
    }

    /// Record one control tick: the control core's inputs, its radio batches (`uplink`, as
    /// `RadioBatch::encode_into` writes them), its record, the true positions (simulation) and
    /// each UAV's link status (quality into `ticks.csv`; a newly learned CRTP protocol version
    /// into `events.jsonl`).
    pub fn write_tick(
        &mut self,
        rec: &TickRecord,
        inputs: &StationInputs,
        uplink: &[u8],
        truth: Option<&[Vector3<f64>]>,
        links: &[LinkStatus],
    ) -> Result<(), RecordError> {
        let t_s = rel_s(rec.now, self.meta.t0);
        self.inputs.write_encoded(inputs, uplink)?;
        if let Some(m) = self.mcap.as_mut() {
            m.tick(t_s, inputs.frame_count(), rec, truth, links)?;
        }
        for (i, l) in links.iter().enumerate() {
            self.link_events(t_s, i, l)?;
            let Some(known) = self.protos.get_mut(i) else {
                continue;
            };
            // Remember the last known version (a reconnect asks it again: None for a while).
            if l.proto.is_some() && l.proto != *known {
                *known = l.proto;
                if let Some(v) = l.proto {
                    let uav = self.meta.names.get(i).map_or("?", String::as_str);
                    self.emit(t_s, "crazyflie", json!({"uav": uav, "crtp_protocol": v}))?;
                }
            }
        }
        if self.last_state != Some(rec.state) {
            let from = self.last_state.map_or("start", MissionState::name);
            let label = match rec.state {
                MissionState::TakingOff => Some("take-off"),
                MissionState::Consensus => Some("consensus"),
                MissionState::WaypointTracking => Some("waypoint"),
                MissionState::Landing => Some("land"),
                MissionState::EmergencyLand => Some("emergency land"),
                MissionState::Killed => Some("KILL"),
                _ => None,
            };
            if matches!(
                rec.state,
                MissionState::Landing | MissionState::EmergencyLand
            ) {
                self.landed_or_landing = true;
            }
            if let (Some(l), true) = (label, self.plot_events.len() < MAX_PLOT_EVENTS) {
                self.plot_events.push(Marker {
                    t_s,
                    label: l.to_owned(),
                });
            }
            self.emit(t_s, "state", json!({"from": from, "to": rec.state.name()}))?;
            self.last_state = Some(rec.state);
        }
        for a in rec.actions.iter() {
            let fields = match a {
                flockd_core::mission::Action::PreflightFailed(why) => json!({
                    "action": a.name(),
                    "reason": why.name(),
                    "uav": why.uav().and_then(|i| self.meta.names.get(i)),
                    "message": why.describe(&self.meta.names),
                }),
                flockd_core::mission::Action::SetOffset { uav, offset_mm } => {
                    // The slot errors and the scene follow the new formation from here.
                    let off = offset_mm.map(|v| f64::from(v) / 1000.0);
                    if let Some(o) = self.meta.offsets_xy_m.get_mut(usize::from(uav)) {
                        *o = off;
                    }
                    if let Some(m) = self.mcap.as_mut() {
                        m.set_offset(usize::from(uav), off);
                    }
                    json!({
                        "action": a.name(),
                        "uav": self.meta.names.get(usize::from(uav)),
                        "offset_m": off,
                    })
                }
                flockd_core::mission::Action::GoTo {
                    uav,
                    pos_mm,
                    duration_ms,
                } => json!({
                    "action": a.name(),
                    "uav": self.meta.names.get(usize::from(uav)),
                    "target_m": pos_mm.map(|v| f64::from(v) / 1000.0),
                    "duration_s": f64::from(duration_ms) / 1000.0,
                }),
                _ => json!({"action": a.name()}),
            };
            self.emit(t_s, "action", fields)?;
        }
        let plot = t_s - self.last_plot_s >= self.plot_every_s - 1e-9;
        if plot {
            self.last_plot_s = t_s;
            self.thin_plots_if_full();
        }
        let consensus = rec.state == MissionState::Consensus;
        for (i, u) in rec.uavs.iter().enumerate() {
            let true_pos = truth.and_then(|t| t.get(i)).map(|p| [p.x, p.y, p.z]);
            self.ticks.write(&TickRow {
                t_s,
                uav: i,
                state: rec.state.name(),
                pos_m: [u.pos_m.x, u.pos_m.y, u.pos_m.z],
                vel_mps: [u.vel_mps.x, u.vel_mps.y, u.vel_mps.z],
                true_pos_m: true_pos,
                e_m: [u.e_m.x, u.e_m.y],
                r_mps: [u.r_mps.x, u.r_mps.y],
                u_mps2: [u.u_mps2.x, u.u_mps2.y],
                roll_deg: u.cmd.roll_deg,
                pitch_deg: u.cmd.pitch_deg,
                yawrate_dps: u.cmd.yaw_rate_dps,
                thrust_pwm: f64::from(u.cmd.thrust_pwm),
                link_quality: links.get(i).map_or(0.0, |l| f64::from(l.quality)),
            })?;
            self.rows += 1;
            let p = true_pos.unwrap_or([u.pos_m.x, u.pos_m.y, u.pos_m.z]);
            let off = self.meta.offsets_xy_m.get(i).copied().unwrap_or([0.0; 2]);
            let ex = p[0] - off[0] - self.meta.leader_xy_m[0];
            let ey = p[1] - off[1] - self.meta.leader_xy_m[1];
            self.summary.add(t_s, i, ex.hypot(ey), consensus);
            if plot {
                if let Some(s) = self.xs.get_mut(i) {
                    s.points.push((t_s, p[0]));
                }
                if let Some(s) = self.ys.get_mut(i) {
                    s.points.push((t_s, p[1]));
                }
                if let Some(s) = self.zs.get_mut(i) {
                    s.points.push((t_s, p[2]));
                }
            }
        }
        for (k, &(i, j)) in self.meta.edges.iter().enumerate() {
            let tau = rec.edge_tau.get(k).copied().unwrap_or(f64::NAN);
            let d = rec.edge_d.get(k).copied().unwrap_or(f64::NAN);
            self.trust.write(&TrustRow { t_s, i, j, tau, d })?;
            if plot {
                if let Some(s) = self.ds.get_mut(k) {
                    s.points.push((t_s, d));
                }
            }
        }
        Ok(())
    }

    /// Halve every plot series and double the sampling interval once a series is full.
    fn thin_plots_if_full(&mut self) {
        let full = self
            .xs
            .iter()
            .chain(&self.ds)
            .any(|s| s.points.len() >= MAX_PLOT_POINTS);
        if !full {
            return;
        }
        for s in self
            .xs
            .iter_mut()
            .chain(&mut self.ys)
            .chain(&mut self.zs)
            .chain(&mut self.ds)
        {
            let mut k = 0usize;
            s.points.retain(|_| {
                k += 1;
                k % 2 == 1
            });
        }
        self.plot_every_s *= 2.0;
    }

    /// The first and last plot sample times, s (NaN when there are none).
    pub fn plot_span_s(&self) -> (f64, f64) {
        self.xs.first().map_or((f64::NAN, f64::NAN), |s| {
            (
                s.points.first().map_or(f64::NAN, |p| p.0),
                s.points.last().map_or(f64::NAN, |p| p.0),
            )
        })
    }

    /// Plot points held now (all series), for the memory test.
    pub fn plot_points(&self) -> usize {
        self.xs
            .iter()
            .chain(&self.ys)
            .chain(&self.zs)
            .chain(&self.ds)
            .map(|s| s.points.len())
            .sum()
    }

    /// `link_lost` / `link_restored` events for UAV `i` (only after it was connected once), the
    /// silence timed from its last answer. A Crazyflie on firmware up to 2023.02 (CRTP protocol
    /// ≤ 5) whose link was gone for 500 ms or more has re-engaged its thrust lock: it ignores
    /// thrust until it gets a zero-thrust setpoint again, so it falls even though the link is back
    /// (`crazyflie-firmware@2023.02:src/modules/src/commander.c` ~l.101-126; protocol notes §0.2).
    fn link_events(&mut self, t_s: f64, i: usize, l: &LinkStatus) -> Result<(), RecordError> {
        let Some(mut state) = self.link_state.get(i).copied() else {
            return Ok(());
        };
        let uav = || {
            self.meta
                .names
                .get(i)
                .map_or("?", String::as_str)
                .to_owned()
        };
        match (state.ok, l.link_ok) {
            (true, false) => {
                // The Crazyflie went silent `silent_ms` before the loss was declared.
                let silent_s = f64::from(l.silent_ms) / 1000.0;
                state.lost_at = Some(t_s - silent_s);
                self.emit(
                    t_s,
                    "link_lost",
                    json!({"uav": uav(), "quality": l.quality, "silent_s": silent_s}),
                )?;
            }
            (false, true) if l.connected => {
                if let Some(lost) = state.lost_at.take() {
                    let gone_s = t_s - lost;
                    let proto = self.protos.get(i).copied().flatten().or(l.proto);
                    let relocked = proto.is_some_and(|p| p <= 5) && gone_s >= 0.5;
                    let mut v = json!({"uav": uav(), "silent_for_s": gone_s});
                    if relocked {
                        if let Some(m) = v.as_object_mut() {
                            m.insert("thrust_relocked".into(), json!("firmware <= 2023.02 re-engages its thrust lock after 500 ms without setpoints: it ignores thrust until a zero-thrust setpoint, so it falls"));
                        }
                    }
                    self.emit(t_s, "link_restored", v)?;
                }
            }
            _ => {}
        }
        state.ok = l.link_ok;
        if let Some(s) = self.link_state.get_mut(i) {
            *s = state;
        }
        Ok(())
    }

    /// Rows written to `ticks.csv` so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The per-UAV summary so far.
    pub fn uav_summary(&self) -> Vec<UavSummary> {
        self.summary.finish()
    }

    /// Close every file, write `summary.json` (the per-UAV results merged into `extra`) and the
    /// plots. Returns the per-UAV results and the followers' joint RMS after the push.
    pub fn finish(
        self,
        extra: serde_json::Value,
    ) -> Result<(Vec<UavSummary>, Option<f64>), RecordError> {
        self.ticks.finish()?;
        self.trust.finish()?;
        self.events.finish()?;
        self.inputs.finish()?;
        if let Some(m) = self.mcap {
            m.finish()?;
        }
        let fwlog_rows = match self.fwlog {
            Some(mut w) => {
                w.flush()?;
                Some(w.rows())
            }
            None => None,
        };
        let uavs = self.summary.finish();
        let followers = self.summary.followers_rms_after_push_m();
        let mut obj = match extra {
            serde_json::Value::Object(m) => m,
            _ => serde_json::Map::new(),
        };
        obj.insert("uavs".into(), json!(uavs));
        obj.insert("push".into(), json!(self.meta.push));
        obj.insert("followers_rms_after_push_m".into(), json!(followers));
        if let Some(rows) = fwlog_rows {
            obj.insert("firmware_log_rows".into(), rows);
        }
        write_json(
            &self.dir.join("summary.json"),
            &serde_json::Value::Object(obj),
        )?;
        let mut markers: Vec<Marker> = self
            .meta
            .push
            .map(|p| {
                let who = self.meta.names.get(p.uav).map_or("?", String::as_str);
                vec![
                    Marker {
                        t_s: p.start_s,
                        label: format!("push {who}"),
                    },
                    Marker {
                        t_s: p.end_s,
                        label: String::new(),
                    },
                ]
            })
            .unwrap_or_default();
        markers.extend(self.plot_events.iter().cloned());
        let title = &self.meta.title;
        // Each UAV's slot (leader + offset) as a dashed line in its colour.
        let slot = |axis: usize| -> Vec<(usize, f64)> {
            self.meta
                .offsets_xy_m
                .iter()
                .enumerate()
                .map(|(i, o)| {
                    let l = self.meta.leader_xy_m.get(axis).copied().unwrap_or(0.0);
                    (i, l + o.get(axis).copied().unwrap_or(0.0))
                })
                .collect()
        };
        let z_title = if self.landed_or_landing {
            format!("{title}: altitude (take-off, hover, landing)")
        } else {
            format!("{title}: altitude")
        };
        line_plot(
            &self.dir.join("positions_x.png"),
            &PlotSpec {
                title: &format!("{title}: x positions"),
                y_label: "x [m]",
                series: &self.xs,
                markers: &markers,
                references: &slot(0),
                y_range: None,
            },
        )?;
        line_plot(
            &self.dir.join("positions_y.png"),
            &PlotSpec {
                title: &format!("{title}: y positions"),
                y_label: "y [m]",
                series: &self.ys,
                markers: &markers,
                references: &slot(1),
                y_range: None,
            },
        )?;
        line_plot(
            &self.dir.join("positions_z.png"),
            &PlotSpec {
                title: &z_title,
                y_label: "z [m]",
                series: &self.zs,
                markers: &markers,
                references: &[],
                y_range: None,
            },
        )?;
        line_plot(
            &self.dir.join("trust.png"),
            &PlotSpec {
                title: &format!("{title}: trust weights d_ij"),
                y_label: "d_ij",
                series: &self.ds,
                markers: &markers,
                references: &[],
                y_range: Some((0.0, 1.05)),
            },
        )?;
        Ok((uavs, followers))
    }
}
