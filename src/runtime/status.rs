//! The operator's status view: [`StatusView`] (mission state, per-UAV state, data health,
//! position, slot error, commanded attitude and thrust, link and trust; loop timing, mocap rate,
//! mocap → radio latency, dropped records, refusals, failsafes, panics, the run folder), built by the
//! control thread from its core every few ticks ([`StatusBuilder`]) and read by the keyboard
//! view and the control socket. Reuses its storage between updates.

use flockd_core::control::command::Command;
use flockd_core::mission::MissionState;
use flockd_core::pipeline::ScriptStatus;
use flockd_core::station::{ControlCore, LinkStatus};
use flocktime::Instant;

use super::stats::{LoopSummary, Percentiles};

/// One UAV's row of the status view.
#[derive(Debug, PartialEq, Default)]
pub struct UavStatusRow {
    /// Robot name.
    pub name: String,
    /// Its own state: the swarm's mission state, unless it left the formation (`killed`,
    /// `onboard-land`: handed to its firmware for a landing, `held`: setpoints held back until
    /// its telemetry catches up after a stall, `link-lost`: lost in flight).
    pub state: &'static str,
    /// Data health (`fresh` / `stale` / `lost`).
    pub data: &'static str,
    /// Position the controller used, m.
    pub pos_m: [f64; 3],
    /// Horizontal distance from its formation slot (leader + offset), m; `None` before its
    /// first pose.
    pub slot_err_m: Option<f64>,
    /// The command the controller computed for it last tick (roll, pitch, thrust).
    pub cmd: Command,
    /// Its formation offset from the leader (x, y), m.
    pub offset_m: [f64; 2],
    /// Link status.
    pub link: LinkStatus,
    /// Trust d_ij in each neighbour j: (j, d).
    pub trust: Vec<(usize, f64)>,
}

/// The status snapshot the control thread publishes for the operator (≥ 5 Hz).
#[derive(Debug, PartialEq, Default)]
pub struct StatusView {
    /// Time since the daemon started, s.
    pub t_s: f64,
    /// Mission state name.
    pub state: &'static str,
    /// Where the mission script stands (disarmed: waiting for the operator's take-off; armed:
    /// counting down to the scripted take-off, or running).
    pub script: ScriptStatus,
    /// Per UAV.
    pub uavs: Vec<UavStatusRow>,
    /// Control loop timing.
    pub loop_stats: LoopSummary,
    /// Mocap frames per second over the last status interval.
    pub mocap_rate_hz: f64,
    /// Mocap frame received → the tick's radio batches handed to the radio threads, µs, over the
    /// ticks that consumed a new frame since the loop statistics last restarted.
    pub latency: Percentiles,
    /// The run folder (`None`: this flight is not recorded).
    pub run_dir: Option<String>,
    /// When the last take-off refusal happened, s since the daemon started.
    pub refused_at_s: Option<f64>,
    /// The flight volume (corners, m), when the mocap has one: a go-to must stay inside.
    pub volume_m: Option<[[f64; 3]; 2]>,
    /// The leader (x, y), m: each slot is leader + offset.
    pub leader_xy_m: [f64; 2],
    /// Set while the mocap rate (over the last second) is more than 10 % off the expected one
    /// (mocap.md §5): (measured, expected) Hz.
    pub mocap_rate_alert: Option<(f64, f64)>,
    /// Tick records dropped because the recorder was behind.
    pub records_dropped: u64,
    /// Tick records not written because the run folder failed in flight (disk full).
    pub records_unwritten: u64,
    /// Why the recorder stopped writing (the flight goes on).
    pub recording_error: Option<String>,
    /// The last take-off refusal, with every reason.
    pub last_refusal: Vec<String>,
    /// Failsafes since the operator last acknowledged (`a`, `flockd ctl ack`): time since the
    /// daemon started, s, and the message. Newest last.
    pub failsafes: Vec<(f64, String)>,
    /// Unacknowledged failsafes pushed out of `failsafes` by newer ones.
    pub failsafes_dropped: u64,
    /// A thread panicked (its name).
    pub panicked: Option<String>,
    /// Standing warnings about how the daemon runs (e.g. mocap from any sender).
    pub notices: Vec<String>,
    /// The pose-quality counters.
    pub mocap: vicon::quality::QualityStats,
    /// The mocap receiver's counters (live only).
    pub mocap_rx: vicon::RxStats,
}

// `Clone` by hand for its `clone_from`: the control thread publishes the view through a
// `LatestSlot` (`clone_from` into the slot) and readers copy it out the same way. The derived
// `clone_from` is `*self = source.clone()`, which allocated every row's name and trust list on
// each publish (≈ 99 per publish at N = 49, 10 a second: ≈ 1,000/s); field by field, the
// strings and vectors keep their buffers. The destructuring is exhaustive, so a new field
// cannot be forgotten.
impl Clone for UavStatusRow {
    fn clone(&self) -> Self {
        let mut c = UavStatusRow::default();
        c.clone_from(self);
        c
    }

    fn clone_from(&mut self, source: &Self) {
        let UavStatusRow {
            name,
            state,
            data,
            pos_m,
            slot_err_m,
            cmd,
            offset_m,
            link,
            trust,
        } = source;
        self.name.clone_from(name);
        self.state = state;
        self.data = data;
        self.pos_m = *pos_m;
        self.slot_err_m = *slot_err_m;
        self.cmd = *cmd;
        self.offset_m = *offset_m;
        self.link = *link;
        self.trust.clone_from(trust);
    }
}

impl Clone for StatusView {
    fn clone(&self) -> Self {
        let mut c = StatusView::default();
        c.clone_from(self);
        c
    }

    fn clone_from(&mut self, source: &Self) {
        let StatusView {
            t_s,
            state,
            script,
            uavs,
            loop_stats,
            mocap_rate_hz,
            latency,
            run_dir,
            refused_at_s,
            volume_m,
            leader_xy_m,
            mocap_rate_alert,
            records_dropped,
            records_unwritten,
            recording_error,
            last_refusal,
            failsafes,
            failsafes_dropped,
            panicked,
            notices,
            mocap,
            mocap_rx,
        } = source;
        self.t_s = *t_s;
        self.state = state;
        self.script = *script;
        // `Vec::clone_from` clones into the existing rows (`UavStatusRow::clone_from`).
        self.uavs.clone_from(uavs);
        self.loop_stats = *loop_stats;
        self.mocap_rate_hz = *mocap_rate_hz;
        self.latency = *latency;
        self.run_dir.clone_from(run_dir);
        self.refused_at_s = *refused_at_s;
        self.volume_m = *volume_m;
        self.leader_xy_m = *leader_xy_m;
        self.mocap_rate_alert = *mocap_rate_alert;
        self.records_dropped = *records_dropped;
        self.records_unwritten = *records_unwritten;
        self.recording_error.clone_from(recording_error);
        self.last_refusal.clone_from(last_refusal);
        // A tuple's `clone_from` is the default (a fresh `String`): element by element.
        self.failsafes.truncate(failsafes.len());
        for (dst, (t, msg)) in self.failsafes.iter_mut().zip(failsafes) {
            dst.0 = *t;
            dst.1.clone_from(msg);
        }
        if let Some(rest) = failsafes.get(self.failsafes.len()..) {
            self.failsafes.extend_from_slice(rest);
        }
        self.failsafes_dropped = *failsafes_dropped;
        self.panicked.clone_from(panicked);
        self.notices.clone_from(notices);
        self.mocap = *mocap;
        self.mocap_rx = *mocap_rx;
    }
}

/// Keeps a [`StatusView`] up to date from a control core.
#[derive(Debug, Clone)]
pub struct StatusBuilder {
    view: StatusView,
    edges: Vec<(usize, usize)>,
    t0: Instant,
    last_t: Instant,
    last_frames: u64,
    /// Start of the current one-second rate window and the frames seen at its start.
    rate_window: (Instant, u64),
    rate_alert_logged: Option<Instant>,
}

impl StatusBuilder {
    /// For `core`, started at `t0`.
    pub fn new(core: &ControlCore, t0: Instant) -> Self {
        let edges = edges_of(core);
        let uavs = core
            .config()
            .names
            .iter()
            .enumerate()
            .map(|(i, name)| UavStatusRow {
                name: name.clone(),
                state: "idle",
                data: "lost",
                trust: edges
                    .iter()
                    .filter(|e| e.0 == i)
                    .map(|e| (e.1, 1.0))
                    .collect(),
                ..UavStatusRow::default()
            })
            .collect();
        StatusBuilder {
            view: StatusView {
                uavs,
                ..StatusView::default()
            },
            edges,
            t0,
            last_t: t0,
            last_frames: 0,
            rate_window: (t0, 0),
            rate_alert_logged: None,
        }
    }

    /// A standing warning shown in every view.
    pub fn add_notice(&mut self, notice: String) {
        self.view.notices.push(notice);
    }

    /// Where this run is recorded (`None`: not recorded).
    pub fn set_run_dir(&mut self, dir: Option<String>) {
        self.view.run_dir = dir;
    }

    /// The mocap → radio latency so far.
    pub fn set_latency(&mut self, p: Percentiles) {
        self.view.latency = p;
    }

    /// The recorder failed in flight: keep its reason in the view.
    pub fn set_recording_error(&mut self, why: String) {
        self.view.recording_error = Some(why);
    }

    /// A recording error is shown already.
    pub fn has_recording_error(&self) -> bool {
        self.view.recording_error.is_some()
    }

    /// The mocap receiver's counters.
    pub fn set_mocap_rx(&mut self, rx: vicon::RxStats) {
        self.view.mocap_rx = rx;
    }

    /// Tick records not written so far.
    pub fn set_records_unwritten(&mut self, n: u64) {
        self.view.records_unwritten = n;
    }

    /// Over each second: alert while the mocap rate is more than 10 % off the expected one
    /// (once the stream has started), logged at WARN at most every 10 s.
    fn check_rate(&mut self, core: &ControlCore, now: Instant, frames: u64) {
        let (t0, f0) = self.rate_window;
        let dt = now.saturating_duration_since(t0).as_secs_f64();
        if dt < 1.0 {
            return;
        }
        self.rate_window = (now, frames);
        let period = core.ground().quality().config().frame_period.as_secs_f64();
        if frames == 0 || period <= 0.0 {
            return;
        }
        let expected = 1.0 / period;
        let rate = frames.saturating_sub(f0) as f64 / dt;
        self.view.mocap_rate_alert =
            ((rate - expected).abs() > 0.1 * expected).then_some((rate, expected));
        if self.view.mocap_rate_alert.is_some() {
            let due = self.rate_alert_logged.map_or(true, |t| {
                now.saturating_duration_since(t).as_secs_f64() >= 10.0
            });
            if due {
                tracing::warn!(
                    rate_hz = rate,
                    expected_hz = expected,
                    "mocap rate off by more than 10 %"
                );
                self.rate_alert_logged = Some(now);
            }
        }
    }

    /// Update from `core` at `now` and return the view.
    pub fn update(
        &mut self,
        core: &ControlCore,
        now: Instant,
        loop_stats: LoopSummary,
        records_dropped: u64,
        panicked: Option<String>,
    ) -> &StatusView {
        let frames = core.frames_seen();
        let dt = (now - self.last_t).as_secs_f64();
        if dt > 0.0 {
            self.view.mocap_rate_hz = frames.saturating_sub(self.last_frames) as f64 / dt;
        }
        self.last_frames = frames;
        self.last_t = now;
        self.check_rate(core, now, frames);
        let st = core.ground().state();
        let inputs = core.last_tick_inputs();
        let out = core.ground().last_output();
        let offsets = core.ground().tick_stage().offsets_m();
        let leader = inputs.leader.pos_m;
        let swarm = core.state();
        self.view.t_s = (now - self.t0).as_secs_f64();
        self.view.state = swarm.name();
        self.view.volume_m = core
            .ground()
            .quality()
            .config()
            .volume
            .map(|v| [v.min_m, v.max_m]);
        self.view.script = core.ground().script_status(now);
        self.view.leader_xy_m = [leader.x, leader.y];
        for (i, row) in self.view.uavs.iter_mut().enumerate() {
            if let Some(o) = offsets.get(i) {
                row.offset_m = [o.x, o.y];
            }
            if let Some(m) = inputs.mocap.get(i) {
                row.data = if m.valid { "fresh" } else { "stale" };
                if m.valid {
                    row.pos_m = [m.pos_m.x, m.pos_m.y, m.pos_m.z];
                    let off = offsets.get(i).copied().unwrap_or_default();
                    let e = [m.pos_m.x - leader.x - off.x, m.pos_m.y - leader.y - off.y];
                    row.slot_err_m = Some(e[0].hypot(e[1]));
                }
            }
            if let Some(l) = core.links().get(i) {
                row.link = *l;
            }
            if let Some(c) = out.commands.get(i) {
                row.cmd = *c;
            }
            let goto = st.goto().get(i).is_some_and(Option::is_some);
            row.state = if swarm == MissionState::Killed {
                swarm.name()
            } else if goto {
                "goto"
            } else if core.uplink().is_onboard(i) {
                "onboard-land"
            } else if core.uplink().is_held(i) {
                "held"
            } else if swarm.is_flying() && !row.link.link_ok {
                "link-lost"
            } else {
                swarm.name()
            };
            let mut k = 0;
            for (e, &(ei, _)) in self.edges.iter().enumerate() {
                if ei == i {
                    if let (Some(t), Some(d)) = (row.trust.get_mut(k), st.d.get(e)) {
                        t.1 = *d;
                    }
                    k += 1;
                }
            }
        }
        self.view.loop_stats = loop_stats;
        self.view.mocap = core.ground().quality().stats();
        self.view.records_dropped = records_dropped;
        if self.view.last_refusal != core.refusal() {
            self.view.last_refusal = core.refusal().to_vec();
            self.view.refused_at_s = (!self.view.last_refusal.is_empty()).then_some(self.view.t_s);
        }
        let active = core.failsafes_active();
        let changed = active.len() != self.view.failsafes.len()
            || active
                .last()
                .map(|f| (f.at - self.t0).as_secs_f64())
                .zip(self.view.failsafes.last().map(|x| x.0))
                .is_some_and(|(a, b)| a != b);
        if changed {
            // Rare (a failsafe fired or was acknowledged): formatting here is fine.
            let names = &core.config().names;
            self.view.failsafes.clear();
            self.view.failsafes.extend(
                active
                    .iter()
                    .map(|f| ((f.at - self.t0).as_secs_f64(), f.message(names))),
            );
        }
        self.view.failsafes_dropped = core.failsafes_unacked_dropped();
        if self.view.panicked.is_none() {
            self.view.panicked = panicked;
        }
        &self.view
    }
}

/// The (i, j) of each graph edge, in the tick record's order.
pub fn edges_of(core: &ControlCore) -> Vec<(usize, usize)> {
    let csr = core.ground().tick_stage().csr();
    let n = core.config().names.len();
    let mut edges = Vec::with_capacity(csr.edge_count());
    for i in 0..n {
        for k in csr.row(i) {
            if let Some(&j) = csr.col.get(k) {
                edges.push((i, j));
            }
        }
    }
    edges
}
