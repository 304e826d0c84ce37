//! The operator's status view: [`StatusView`] (mission state, per-UAV data health, position,
//! link and trust, loop timing, mocap rate, dropped records, refusals, panics), built by the
//! control thread from its core every few ticks ([`StatusBuilder`]) and read by the keyboard
//! view and the control socket. Reuses its storage between updates.

use flockd_core::pipeline::ScriptStatus;
use flockd_core::station::{ControlCore, LinkStatus};
use flocktime::Instant;

use super::stats::LoopSummary;

/// One UAV's row of the status view.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct UavStatusRow {
    /// Robot name.
    pub name: String,
    /// Data health (`fresh` / `stale` / `lost`).
    pub data: &'static str,
    /// Position the controller used, m.
    pub pos_m: [f64; 3],
    /// Link status.
    pub link: LinkStatus,
    /// Trust d_ij in each neighbour j: (j, d).
    pub trust: Vec<(usize, f64)>,
}

/// The status snapshot the control thread publishes for the operator (≥ 5 Hz).
#[derive(Debug, Clone, PartialEq, Default)]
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
        self.view.t_s = (now - self.t0).as_secs_f64();
        self.view.state = core.state().name();
        self.view.script = core.ground().script_status(now);
        for (i, row) in self.view.uavs.iter_mut().enumerate() {
            if let Some(m) = inputs.mocap.get(i) {
                row.data = if m.valid { "fresh" } else { "stale" };
                if m.valid {
                    row.pos_m = [m.pos_m.x, m.pos_m.y, m.pos_m.z];
                }
            }
            if let Some(l) = core.links().get(i) {
                row.link = *l;
            }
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
