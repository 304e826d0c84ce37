//! The control thread's shell: [`ControlShell`] owns the pure control core
//! (`flockd_core::station::ControlCore`, Steps 1–5) and wires it to its ports — the newest mocap
//! frame from its slot, each lane's link status, operator commands, the kill switch — then
//! publishes the tick's radio batches to the lanes (ringing their doorbells), feeds the record
//! sink, acts on the core's kill/exit requests and keeps the status view. Its loop runs on
//! absolute deadlines `t0 + k·period` (never `sleep(period)`), optionally also woken by a new
//! mocap frame or command ([`Trigger::MocapOrDeadline`]); a tick that starts a whole period late
//! is a deadline miss, and whole missed periods are skipped instead of bursting; each tick hands
//! the core the deadlines missed since the previous one (the core lands after
//! `failsafe.loop_overrun_count` of them with no on-time tick between). No allocation per tick.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use flockd_core::station::{ControlCore, LinkStatus, TickIn, MAX_COMMANDS_PER_TICK};
use flocktime::{Clock, Duration, Instant};

use super::recorder::{RecordSink, TickView};
use super::shell::{Shell, Wake};
use super::stats::{micros, Histogram, LoopStats};
use super::status::StatusBuilder;
use super::wires::{ControlPorts, Doorbell};
use crate::mission::{MissionState, OperatorCommand};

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

/// Range of the mocap → radio latency histogram, µs (longer ones count as overflow).
const LATENCY_RANGE_US: usize = 20_000;

/// How often a stalled control thread looks again (fault injection only).
const STALL_POLL: Duration = Duration::from_millis(1);

/// The control thread's loop state.
pub struct ControlShell {
    core: ControlCore,
    ports: ControlPorts,
    clock: Arc<dyn Clock>,
    trigger: Trigger,
    period: Duration,
    /// The run's time zero (record times count from it).
    t0: Instant,
    /// The deadline grid's origin (the first step).
    grid_t0: Option<Instant>,
    k: u64,
    ran_in_slot: bool,
    pending: bool,
    /// Deadlines skipped to catch up, reported with the next tick.
    skipped_pending: u32,
    stats: LoopStats,
    status: StatusBuilder,
    status_every: u64,
    /// Per UAV link status, merged from the lanes.
    links: Vec<LinkStatus>,
    lane_links: Vec<Vec<LinkStatus>>,
    lane_seen: Vec<u64>,
    /// Per lane: the UAV of each link.
    uav_of: Vec<Vec<usize>>,
    frame: vicon::MocapFrame,
    mocap_seen: u64,
    /// Mocap frame received → this tick's batches handed to the radio threads, µs.
    latency: Histogram,
    commands: Vec<OperatorCommand>,
    sink: Option<Box<dyn RecordSink>>,
}

impl std::fmt::Debug for ControlShell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControlShell")
            .field("core", &self.core)
            .field("k", &self.k)
            .finish()
    }
}

impl ControlShell {
    /// The shell around `core`, started at `t0` on `clock`, ticking every `period`.
    pub fn new(
        core: ControlCore,
        ports: ControlPorts,
        clock: Arc<dyn Clock>,
        trigger: Trigger,
        period: Duration,
        t0: Instant,
    ) -> Self {
        let n = core.config().names.len();
        let lanes = core.config().uplink.links_per_lane.clone();
        let mut uav_of: Vec<Vec<usize>> = lanes.iter().map(|&l| vec![usize::MAX; l]).collect();
        for (u, r) in core.config().uplink.routes.iter().enumerate() {
            if let Some(slot) = uav_of.get_mut(r.lane).and_then(|v| v.get_mut(r.link)) {
                *slot = u;
            }
        }
        let rate_hz = u64::try_from(1_000_000 / period.as_micros().max(1)).unwrap_or(1);
        ControlShell {
            status: StatusBuilder::new(&core, t0),
            status_every: (rate_hz / 10).max(1),
            stats: LoopStats::new(period),
            links: vec![LinkStatus::default(); n],
            lane_links: lanes
                .iter()
                .map(|&l| vec![LinkStatus::default(); l])
                .collect(),
            lane_seen: vec![0; lanes.len()],
            uav_of,
            frame: vicon::MocapFrame::default(),
            mocap_seen: 0,
            latency: Histogram::new(LATENCY_RANGE_US),
            commands: Vec::with_capacity(MAX_COMMANDS_PER_TICK),
            sink: None,
            grid_t0: None,
            k: 0,
            ran_in_slot: false,
            pending: false,
            skipped_pending: 0,
            core,
            ports,
            clock,
            trigger,
            period,
            t0,
        }
    }

    /// A standing warning for the status view.
    pub fn add_notice(&mut self, notice: String) {
        self.status.add_notice(notice);
    }

    /// Where the run is recorded, for the status view (`None`: not recorded).
    pub fn set_run_dir(&mut self, dir: Option<String>) {
        self.status.set_run_dir(dir);
    }

    /// Record every tick into `sink`.
    pub fn with_sink(mut self, sink: Box<dyn RecordSink>) -> Self {
        self.sink = Some(sink);
        self
    }

    /// Record every tick into `sink` (replacing any other).
    pub fn set_sink(&mut self, sink: Box<dyn RecordSink>) {
        self.sink = Some(sink);
    }

    /// The control core.
    pub fn core(&self) -> &ControlCore {
        &self.core
    }

    /// The pipeline (mission, trust weights, pose quality) of the core.
    pub fn ground(&self) -> &crate::ground::GroundStation {
        self.core.ground()
    }

    /// The mission state after the last tick.
    pub fn state(&self) -> MissionState {
        self.core.state()
    }

    /// Loop statistics.
    pub fn stats(&self) -> &LoopStats {
        &self.stats
    }

    /// The last take-off refusal reasons.
    pub fn last_refusal(&self) -> &[String] {
        self.core.refusal()
    }

    /// The record sink (to finish it at the end of a run).
    pub fn take_sink(&mut self) -> Option<Box<dyn RecordSink>> {
        self.sink.take()
    }

    fn read_links(&mut self) {
        for (lane, slot) in self.ports.links.iter().enumerate() {
            let (Some(seen), Some(buf), Some(uavs)) = (
                self.lane_seen.get_mut(lane),
                self.lane_links.get_mut(lane),
                self.uav_of.get(lane),
            ) else {
                continue;
            };
            if !slot.read_if_newer(seen, buf) {
                continue;
            }
            for (l, &u) in buf.iter().zip(uavs) {
                if let Some(dst) = self.links.get_mut(u) {
                    *dst = *l;
                }
            }
        }
    }

    /// One control tick at `now`; `missed_deadlines`: the control deadlines missed since the
    /// previous tick (1 if this one started a whole period late, plus those skipped before it).
    pub fn tick(&mut self, now: Instant, missed_deadlines: u32) {
        let mut rx_at = None;
        if self
            .ports
            .mocap
            .read_if_newer(&mut self.mocap_seen, &mut self.frame)
        {
            self.core.on_mocap_frame(&self.frame);
            rx_at = Some(self.frame.rx_time);
        }
        self.read_links();
        self.commands.clear();
        // Room for the three latched safety commands, which go last so they win.
        while self.commands.len() < MAX_COMMANDS_PER_TICK - 3 {
            match self.ports.commands.try_recv() {
                Ok(c) => self.commands.push(c),
                Err(_) => break,
            }
        }
        let before = self.commands.len();
        self.commands.extend(self.ports.critical.take());
        if self.commands.len() > before {
            // A land / quit supersedes whatever ordinary command is still queued (a take-off
            // behind a land must not lift the swarm again on the next tick).
            let mut dropped = 0u32;
            while self.ports.commands.try_recv().is_ok() {
                dropped += 1;
            }
            if dropped > 0 {
                tracing::warn!(dropped, "queued commands dropped behind a land / quit");
            }
        }
        let kill_epoch = self.ports.kill.epoch();
        let (kill, exit) = {
            let out = self.core.tick(
                now,
                &TickIn {
                    links: &self.links,
                    commands: &self.commands,
                    kill_epoch,
                    missed_deadlines,
                },
            );
            (out.kill, out.exit)
        };
        for ((slot, bell), b) in self.ports.batches.iter().zip(self.core.uplink().batches()) {
            // A tick with nothing due for a lane (setpoints at 100 Hz on a 200 Hz loop) leaves
            // its radio thread asleep: a wake-up costs more than the packets it sends.
            if !b.is_empty() {
                slot.publish(b);
                bell.ring();
            }
        }
        if let Some(rx) = rx_at {
            let handed = self.clock.now().saturating_duration_since(rx);
            self.latency.record(micros(handed));
        }
        if let Some(sink) = self.sink.as_mut() {
            let t_s = crate::record::run::rel_s(now, self.t0);
            sink.record(&TickView {
                t_s,
                record: self.core.ground().last_output().record,
                links: &self.links,
                inputs: self.core.last_tick_inputs(),
                station: self.core.inputs_record(),
                batches: self.core.uplink().batches(),
                failsafes: self.core.failsafes_fired(),
                quality: self.core.ground().quality().stats(),
                bodies: self.core.ground().quality().estimates(),
            });
        }
        if kill {
            self.ports.kill.kill();
            self.core.kill_acted(self.ports.kill.epoch());
        }
        if exit {
            self.ports.life.request_exit();
        }
        if self.core.ticks() % self.status_every == 0 {
            let dropped = self.ports.counters.records_dropped.load(Ordering::Relaxed);
            let unwritten = self
                .ports
                .counters
                .records_unwritten
                .load(Ordering::Relaxed);
            if unwritten > 0 && !self.status.has_recording_error() {
                // Once: the recorder failed in flight.
                let why = self
                    .ports
                    .counters
                    .recording_error
                    .lock()
                    .ok()
                    .and_then(|g| g.clone());
                self.status
                    .set_recording_error(why.unwrap_or_else(|| "unknown error".to_owned()));
            }
            self.status.set_records_unwritten(unwritten);
            self.status.set_latency(self.latency.percentiles());
            if let Ok(g) = self.ports.counters.mocap_rx.try_lock() {
                self.status.set_mocap_rx(*g);
            }
            let v = self.status.update(
                &self.core,
                now,
                self.stats.summary(),
                dropped,
                self.ports.life.panicked(),
            );
            self.ports.status.publish(v);
        }
    }

    fn timed_tick(&mut self, deadline: Instant, start: Instant) {
        if self.ports.life.take_stats_reset() {
            self.stats.clear();
            self.latency.clear();
        }
        let miss = self.stats.on_tick_start(deadline, start);
        let missed = u32::from(miss).saturating_add(std::mem::take(&mut self.skipped_pending));
        self.tick(start, missed);
        self.stats.on_tick_end(self.clock.now() - start);
    }
}

impl Shell for ControlShell {
    fn step(&mut self, rung: bool) -> Wake {
        let mut rung = rung;
        loop {
            let now = self.clock.now();
            if self.ports.life.control_stalled() {
                // Fault injection: a stuck control thread (the radio threads must still kill).
                return Wake::BellOrAt(now + STALL_POLL);
            }
            let t0 = *self.grid_t0.get_or_insert(now);
            let deadline = t0 + self.period * u32::try_from(self.k).unwrap_or(u32::MAX);
            if now < deadline {
                match self.trigger {
                    Trigger::Deadline => return Wake::At(deadline),
                    Trigger::MocapOrDeadline if !rung => return Wake::BellOrAt(deadline),
                    Trigger::MocapOrDeadline => {
                        rung = false;
                        if self.ran_in_slot {
                            self.pending = true;
                        } else {
                            // Early, on a new frame: the start is its own deadline (no miss).
                            self.timed_tick(now, now);
                            self.ran_in_slot = true;
                        }
                        continue;
                    }
                }
            }
            rung = false;
            if self.ran_in_slot && !self.pending {
                // This slot's tick already ran on the mocap trigger.
                self.ran_in_slot = false;
                self.k += 1;
                continue;
            }
            self.ran_in_slot = false;
            self.pending = false;
            // Whole periods already missed before this (late) tick are skipped now, and reported
            // with it: a stall must reach the core before the tick commands anything.
            let behind_now = (now - t0).as_micros() / self.period.as_micros().max(1);
            let behind_now = u64::try_from(behind_now).unwrap_or(u64::MAX);
            if behind_now > self.k {
                let n = behind_now - self.k;
                self.stats.on_skipped(n);
                self.skipped_pending = self
                    .skipped_pending
                    .saturating_add(u32::try_from(n).unwrap_or(u32::MAX));
                self.k = behind_now;
            }
            self.timed_tick(deadline, now);
            self.k += 1;
            // Skip whole periods we are behind, so a stall does not cause a burst of ticks.
            let end = self.clock.now();
            let behind = (end - t0).as_micros() / self.period.as_micros().max(1);
            let behind = u64::try_from(behind).unwrap_or(u64::MAX);
            if behind >= self.k {
                let n = behind + 1 - self.k;
                self.stats.on_skipped(n);
                self.skipped_pending = self
                    .skipped_pending
                    .saturating_add(u32::try_from(n).unwrap_or(u32::MAX));
                self.k = behind + 1;
            }
        }
    }

    fn bell(&self) -> &Doorbell {
        &self.ports.bell
    }
}
