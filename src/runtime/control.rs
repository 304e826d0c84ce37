//! The control thread: [`ControlCore`] runs Steps 1–4 and 6–7 once per tick — newest mocap frame
//! from its slot, link health and battery from the radio threads (Step 1 gate: link lost → the
//! mission lands the swarm, or with `link_lost_action: uav` only the affected UAV is left to its
//! firmware watchdog), operator commands, the [`GroundStation`] step, the mission's actions (kill →
//! the shared kill epoch, exit, preflight refusals with every reason), the per-radio batches and
//! the tick record for the recorder. [`run_control_thread`] drives it on absolute deadlines
//! `t0 + k·period` (never `sleep(period)`), optionally also woken by a new mocap frame, and feeds
//! deadline misses to the mission as loop overruns. No allocation per tick.

use flocktime::{Clock, Duration, Instant};
use radio::crtp::intent::ProtocolVersion;
use radio::crtp::quat::{CompressedQuat, Quat};
use radio::link::scheduler::PoseItem;

use super::radio::{setpoint_frame, RadioBatch};
use super::recorder::RecordSender;
use super::shared::{Shared, StatusView, UavLink, UavStatusRow};
use super::stats::LoopStats;
use crate::config::LinkLostAction;
use crate::control::tick::UavStatus;
use crate::ground::{preflight_reasons, GroundStation, UavHealth};
use crate::mission::{Action, Event, MissionState, OperatorCommand};

/// How the control loop is woken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Trigger {
    /// Only on absolute deadlines.
    #[default]
    Deadline,
    /// On a new mocap frame or an operator command, and at the latest on the deadline; the
    /// deadline grid keeps running from `t0` either way.
    MocapOrDeadline,
}

/// Where one UAV's commands go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Route {
    /// Radio thread (batch slot) index.
    pub radio: usize,
    /// Link index within that radio thread.
    pub link: usize,
    /// CF id for packed pose broadcasts (last address byte).
    pub cf_id: u8,
}

/// Fixed settings of the control core.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlSettings {
    /// Robot names (config order).
    pub names: Vec<String>,
    /// Mocap body name per UAV.
    pub mocap_names: Vec<String>,
    /// Per UAV: where its packets go.
    pub routes: Vec<Route>,
    /// Links per radio thread.
    pub links_per_radio: Vec<usize>,
    /// Who lands when a link is lost.
    pub link_lost_action: LinkLostAction,
    /// CRTP protocol version of the Crazyflies.
    pub proto: ProtocolVersion,
    /// Send a setpoint every this many ticks.
    pub setpoint_every: u64,
    /// Stream poses every this many ticks (0 = never).
    pub pose_every: u64,
    /// Publish the status view every this many ticks.
    pub status_every: u64,
    /// Control period.
    pub period: Duration,
    /// When set, take-off is refused with this reason (radio budget with the detected dongles).
    pub takeoff_refusal: Option<String>,
}

/// The control loop's state (owned by the control thread).
pub struct ControlCore {
    ground: GroundStation,
    s: ControlSettings,
    t0: Instant,
    mocap_seen: u64,
    frame: vicon::MocapFrame,
    links_seen: u64,
    links: Vec<UavLink>,
    health: Vec<UavHealth>,
    batches: Vec<RadioBatch>,
    stats: LoopStats,
    ticks: u64,
    last_state: MissionState,
    status: StatusView,
    recorder: Option<RecordSender>,
    edges: Vec<(usize, usize)>,
    status_frames: u64,
    status_t: Instant,
    kill_seen: u64,
    refusal: Vec<String>,
}

impl std::fmt::Debug for ControlCore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControlCore")
            .field("ticks", &self.ticks)
            .field("state", &self.last_state)
            .finish()
    }
}

impl ControlCore {
    /// A control core around `ground`, its clock started at `t0`.
    pub fn new(
        ground: GroundStation,
        s: ControlSettings,
        recorder: Option<RecordSender>,
        t0: Instant,
    ) -> Self {
        let n = s.names.len();
        let csr = ground.tick_stage().csr();
        let mut edges = Vec::with_capacity(csr.edge_count());
        for i in 0..n {
            for k in csr.row(i) {
                edges.push((i, csr.col.get(k).copied().unwrap_or(0)));
            }
        }
        let uavs = s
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
        ControlCore {
            batches: s
                .links_per_radio
                .iter()
                .map(|&l| RadioBatch::with_links(l))
                .collect(),
            stats: LoopStats::new(s.period),
            ground,
            t0,
            mocap_seen: 0,
            frame: vicon::MocapFrame::default(),
            links_seen: 0,
            links: vec![UavLink::default(); n],
            health: vec![UavHealth::default(); n],
            ticks: 0,
            last_state: MissionState::Idle,
            status: StatusView {
                uavs,
                ..StatusView::default()
            },
            recorder,
            edges,
            status_frames: 0,
            status_t: t0,
            kill_seen: 0,
            refusal: Vec::new(),
            s,
        }
    }

    /// The pipeline (for tests and the run summary).
    pub fn ground(&self) -> &GroundStation {
        &self.ground
    }

    /// The mission state after the last tick.
    pub fn state(&self) -> MissionState {
        self.last_state
    }

    /// Loop statistics.
    pub fn stats(&self) -> &LoopStats {
        &self.stats
    }

    /// The last preflight refusal reasons.
    pub fn last_refusal(&self) -> &[String] {
        &self.refusal
    }

    /// Feed a tick-start time to the loop statistics; returns true for a deadline miss.
    pub fn on_tick_start(&mut self, deadline: Instant, start: Instant) -> bool {
        self.stats.on_tick_start(deadline, start)
    }

    /// Ingest the newest mocap frame, if there is one (also called between ticks when the loop
    /// is mocap-triggered).
    pub fn poll_mocap(&mut self, shared: &Shared, now: Instant) -> bool {
        if shared
            .mocap
            .read_if_newer(&mut self.mocap_seen, &mut self.frame)
        {
            self.ground.on_mocap_frame(now, &self.frame);
            return true;
        }
        false
    }

    /// One control tick at `now` (`overrun`: this tick's start missed its deadline).
    pub fn tick(&mut self, shared: &Shared, now: Instant, overrun: bool) {
        self.poll_mocap(shared, now);
        shared
            .links
            .read_if_newer(&mut self.links_seen, &mut self.links);
        let kill_epoch = shared.kill_epoch();
        let flying = self.last_state.is_flying();
        for (h, l) in self.health.iter_mut().zip(self.links.iter()) {
            let masked = !l.link_ok && flying && self.s.link_lost_action == LinkLostAction::Uav;
            *h = UavHealth {
                link_ok: l.link_ok || masked,
                battery_v: l.battery_v,
                supervisor: l.supervisor,
            };
        }
        if kill_epoch != self.kill_seen {
            self.kill_seen = kill_epoch;
            self.ground
                .push_event(Event::Operator(OperatorCommand::Kill));
        }
        while let Some(cmd) = shared.next_command() {
            if cmd == OperatorCommand::Kill {
                continue; // already pushed through the kill epoch
            }
            if cmd == OperatorCommand::TakeOff {
                if let Some(why) = &self.s.takeoff_refusal {
                    tracing::warn!(reason = %why, "take-off refused");
                    self.refusal.clear();
                    self.refusal.push(why.clone());
                    continue;
                }
            }
            self.ground.push_event(Event::Operator(cmd));
        }
        if overrun {
            self.ground.push_event(Event::LoopOverrun);
        }
        let out = self.ground.step(now, &self.health);
        let state = out.record.state;
        let actions = out.record.actions;
        let due_sp = self.ticks % self.s.setpoint_every.max(1) == 0;
        let due_pose = self.s.pose_every > 0 && self.ticks % self.s.pose_every == 0;
        for b in &mut self.batches {
            b.kill_epoch = kill_epoch;
            b.created = now;
            b.setpoints.fill(None);
            b.poses.clear();
            b.send_poses = due_pose;
        }
        for (i, (cmd, rec)) in out.commands.iter().zip(out.record.uavs.iter()).enumerate() {
            let Some(r) = self.s.routes.get(i) else {
                continue;
            };
            let Some(b) = self.batches.get_mut(r.radio) else {
                continue;
            };
            if due_sp {
                if let (Some(slot), Ok(f)) = (
                    b.setpoints.get_mut(r.link),
                    setpoint_frame(cmd, self.s.proto),
                ) {
                    *slot = Some(f);
                }
            }
            if due_pose && rec.status == UavStatus::Fresh {
                let q = self
                    .s
                    .mocap_names
                    .get(i)
                    .and_then(|n| self.frame.bodies.find(n))
                    .map_or(Quat::IDENTITY, |b| Quat {
                        x: b.quat.x as f32,
                        y: b.quat.y as f32,
                        z: b.quat.z as f32,
                        w: b.quat.w as f32,
                    });
                let mm = |v: f64| (v * 1000.0).round().clamp(-32768.0, 32767.0) as i16;
                b.poses.push(PoseItem {
                    id: r.cf_id,
                    pos_mm: [mm(rec.pos_m.x), mm(rec.pos_m.y), mm(rec.pos_m.z)],
                    quat_packed: CompressedQuat::compress(q).0,
                });
            }
        }
        let t_s = (now - self.t0).as_secs_f64();
        let frame = self
            .recorder
            .as_mut()
            .and_then(|r| r.begin(t_s, out.record, &self.links, &shared.records_dropped));
        if let (Some(r), Some(f)) = (self.recorder.as_mut(), frame) {
            r.finish(f, self.ground.last_inputs(), &shared.records_dropped);
        }
        for (slot, b) in shared.batches.iter().zip(self.batches.iter()) {
            slot.publish(b);
        }
        shared.ring_radios();
        self.handle_actions(shared, &actions, state);
        if state != self.last_state {
            tracing::info!(
                from = self.last_state.name(),
                to = state.name(),
                "mission state"
            );
            self.last_state = state;
        }
        self.ticks += 1;
        if self.ticks % self.s.status_every.max(1) == 0 {
            self.publish_status(shared, now);
        }
    }

    fn handle_actions(
        &mut self,
        shared: &Shared,
        actions: &crate::mission::Actions,
        st: MissionState,
    ) {
        for a in actions.iter() {
            match a {
                Action::EmergencyStop if self.kill_seen == 0 => {
                    // A kill the mission decided itself (not through the kill epoch): act on it.
                    shared.kill();
                    self.kill_seen = shared.kill_epoch();
                }
                Action::Exit => shared.request_exit(),
                Action::PreflightFailed(why) => {
                    let inp = self.ground.last_inputs();
                    self.refusal = preflight_reasons(&inp.mocap, &inp.links, &self.s.names);
                    if self.refusal.is_empty() {
                        self.refusal.push(format!("{why:?}"));
                    }
                    tracing::warn!(reasons = ?self.refusal, "take-off refused by preflight");
                }
                Action::StartLanding | Action::StartEmergencyLand | Action::MotorsOff => {
                    tracing::info!(action = ?a, state = st.name(), "mission action");
                }
                _ => {}
            }
        }
    }

    fn publish_status(&mut self, shared: &Shared, now: Instant) {
        let frames = shared
            .mocap_frames
            .load(std::sync::atomic::Ordering::Relaxed);
        let dt = (now - self.status_t).as_secs_f64();
        if dt > 0.0 {
            self.status.mocap_rate_hz = frames.saturating_sub(self.status_frames) as f64 / dt;
        }
        self.status_frames = frames;
        self.status_t = now;
        let st = self.ground.state();
        let inputs = self.ground.last_inputs();
        self.status.t_s = (now - self.t0).as_secs_f64();
        self.status.state = self.last_state.name();
        for (i, row) in self.status.uavs.iter_mut().enumerate() {
            if let Some(m) = inputs.mocap.get(i) {
                row.data = if m.valid { "fresh" } else { "stale" };
                if m.valid {
                    row.pos_m = [m.pos_m.x, m.pos_m.y, m.pos_m.z];
                }
            }
            if let Some(l) = self.links.get(i) {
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
        self.status.loop_stats = self.stats.summary();
        self.status.records_dropped = shared
            .records_dropped
            .load(std::sync::atomic::Ordering::Relaxed);
        if self.status.last_refusal != self.refusal {
            self.status.last_refusal.clone_from(&self.refusal);
        }
        if self.status.panicked.is_none() {
            self.status.panicked = shared.panicked();
        }
        shared.status.publish(&self.status);
    }

    /// The (i, j) of each CSR edge, in record order.
    pub fn edges(&self) -> &[(usize, usize)] {
        &self.edges
    }

    /// Flush the recorder (end of run).
    pub fn into_recorder(self) -> Option<RecordSender> {
        self.recorder
    }
}

/// The control thread body: ticks on `t0 + k·period`; with [`Trigger::MocapOrDeadline`] a new
/// frame or an operator command runs the tick early (once per deadline slot). A tick that
/// starts a whole period late counts as a deadline miss (→ `LoopOverrun`), and whole missed
/// periods are skipped instead of bursting. Returns at stop.
pub fn run_control_thread(
    mut core: ControlCore,
    shared: &Shared,
    clock: &dyn Clock,
    trigger: Trigger,
) -> ControlCore {
    let period = core.s.period;
    let t0 = clock.now();
    let mut k: u64 = 1;
    // Mocap-triggered: a tick already ran in this deadline slot / a frame is waiting for one.
    let mut ran_in_slot = false;
    let mut pending = false;
    while !shared.stopping() {
        while shared.control_stalled() && !shared.stopping() {
            // Fault injection: a stuck control thread (the radio threads must still kill).
            std::thread::sleep(Duration::from_millis(1));
        }
        let deadline = t0 + period * (k as u32);
        let now = clock.now();
        if now < deadline {
            match trigger {
                Trigger::Deadline => clock.sleep_until(deadline),
                Trigger::MocapOrDeadline => {
                    if shared.control_bell().wait(deadline - now) {
                        if ran_in_slot {
                            pending = true;
                        } else {
                            let start = clock.now();
                            core.stats.on_tick_start(start, start);
                            core.tick(shared, start, false);
                            core.stats.on_tick_end(clock.now() - start);
                            ran_in_slot = true;
                        }
                        continue;
                    }
                }
            }
        }
        if ran_in_slot && !pending {
            // This slot's tick already ran on the mocap trigger.
            ran_in_slot = false;
            k += 1;
            continue;
        }
        ran_in_slot = false;
        pending = false;
        let start = clock.now();
        let miss = core.on_tick_start(deadline, start);
        core.tick(shared, start, miss);
        let end = clock.now();
        core.stats.on_tick_end(end - start);
        k += 1;
        // Skip whole periods we are behind, so a stall does not cause a burst of ticks.
        let behind = (end - t0).as_micros() / period.as_micros().max(1);
        let behind = u64::try_from(behind).unwrap_or(u64::MAX);
        if behind >= k {
            core.stats.on_skipped(behind + 1 - k);
            k = behind + 1;
        }
    }
    core
}
