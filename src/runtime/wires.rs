//! The connections between the daemon's threads, one typed endpoint per thread instead of a
//! shared blackboard: latest-value slots ([`LatestSlot`]) for sensor data, batches, link status
//! and the status view; doorbells ([`Doorbell`]) that wake a waiting thread; the [`KillSwitch`]
//! (an epoch the radio threads act on directly, so a stuck control thread cannot delay a kill);
//! the bounded operator command queue; and the [`Lifecycle`] (stop, exit, panics). [`Wiring`]
//! builds them once and hands each thread only its own ports ([`ControlPorts`],
//! [`RadioPorts`], [`MocapPorts`], [`OperatorPort`]). Nothing here blocks for long: locks guard
//! small copies only.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

use crossbeam::channel::{self, Receiver, Sender, TrySendError};
use flockd_core::station::{LinkStatus, RadioBatch};
use flocktime::Duration;

use super::fwlog::{fwlog_channel, FwLogMsg, FwLogTx};
use super::status::StatusView;
use crate::mission::OperatorCommand;

/// Capacity of the operator command queue.
pub const COMMAND_QUEUE_LEN: usize = 64;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panicking writer leaves a consistent value behind (plain copies), so poisoning is ignored.
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A latest-value slot: a writer overwrites, a reader copies the newest value out when it
/// changed. A stale value is never queued behind a newer one. Copies reuse the reader's buffers
/// (`clone_from`), so steady-state reads and writes do not allocate.
#[derive(Debug, Default)]
pub struct LatestSlot<T> {
    inner: Mutex<(u64, T)>,
}

impl<T: Clone> LatestSlot<T> {
    /// A slot holding `init` (sequence 0: never "newer").
    pub fn new(init: T) -> Self {
        LatestSlot {
            inner: Mutex::new((0, init)),
        }
    }

    /// Overwrite with `v`; returns the new sequence number.
    pub fn publish(&self, v: &T) -> u64 {
        let mut g = lock(&self.inner);
        g.1.clone_from(v);
        g.0 += 1;
        g.0
    }

    /// If the slot is newer than `*seen`, copy it into `out`, update `*seen` and return true.
    pub fn read_if_newer(&self, seen: &mut u64, out: &mut T) -> bool {
        let g = lock(&self.inner);
        if g.0 == *seen {
            return false;
        }
        out.clone_from(&g.1);
        *seen = g.0;
        true
    }

    /// A copy of the current value (allocates for heap types; not for per-tick paths).
    pub fn get(&self) -> T {
        lock(&self.inner).1.clone()
    }

    /// The current sequence number.
    pub fn seq(&self) -> u64 {
        lock(&self.inner).0
    }
}

/// Wakes one waiting thread; rings coalesce (capacity 1). A flag under a mutex with a condition
/// variable: a wait blocks in the kernel at once (a channel's receive spins and yields first,
/// which cost an idle radio thread ~7 `sched_yield`s per 1 ms wait).
#[derive(Debug, Clone)]
pub struct Doorbell {
    inner: Arc<(Mutex<bool>, Condvar)>,
}

impl Default for Doorbell {
    fn default() -> Self {
        Self::new()
    }
}

impl Doorbell {
    /// A new doorbell.
    pub fn new() -> Self {
        Doorbell {
            inner: Arc::new((Mutex::new(false), Condvar::new())),
        }
    }

    /// Ring (never blocks beyond the flag's mutex, held only to flip it).
    pub fn ring(&self) {
        let (flag, cv) = &*self.inner;
        let mut g = lock(flag);
        if !*g {
            *g = true;
            cv.notify_one();
        }
    }

    /// Wait up to `timeout` for a ring; true if rung (the ring is consumed).
    pub fn wait(&self, timeout: Duration) -> bool {
        let (flag, cv) = &*self.inner;
        let g = lock(flag);
        let (mut g, _) = cv
            .wait_timeout_while(g, timeout, |rung| !*rung)
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        std::mem::replace(&mut *g, false)
    }

    /// Consume a pending ring without waiting; true if there was one.
    pub fn take(&self) -> bool {
        std::mem::replace(&mut *lock(&self.inner.0), false)
    }
}

/// The emergency stop: an epoch every radio thread watches (and acts on by itself), plus the
/// doorbells that wake them and the control thread.
#[derive(Debug)]
pub struct KillSwitch {
    epoch: AtomicU64,
    bells: Vec<Doorbell>,
}

impl KillSwitch {
    /// Kill: bump the epoch and wake every radio thread and the control thread.
    pub fn kill(&self) {
        self.epoch.fetch_add(1, Ordering::SeqCst);
        for b in &self.bells {
            b.ring();
        }
    }

    /// The epoch (0 = never killed).
    pub fn epoch(&self) -> u64 {
        self.epoch.load(Ordering::SeqCst)
    }
}

/// Why the daemon ended (for the exit code and the log).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitReason {
    /// The mission emitted `Exit` (quit after landing).
    Quit,
    /// A thread panicked.
    Panic,
    /// Stopped by the supervisor (shutdown requested).
    Stopped,
}

impl std::fmt::Display for ExitReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ExitReason::Quit => "quit after landing",
            ExitReason::Panic => "a thread panicked",
            ExitReason::Stopped => "stopped",
        })
    }
}

/// The safety commands (land, emergency land, quit) latched outside the bounded queue, so a full
/// queue (a flood of other commands) can never drop them: the operator side sets a bit, the
/// control thread takes them all at its next tick and hands them to the core after the queued
/// commands, discarding whatever ordinary commands are still queued behind them.
#[derive(Debug, Default)]
pub struct CriticalLatch {
    bits: AtomicU8,
}

impl CriticalLatch {
    const ORDER: [(u8, OperatorCommand); 3] = [
        (1, OperatorCommand::EmergencyLand),
        (2, OperatorCommand::Land),
        (4, OperatorCommand::Quit),
    ];

    fn bit(cmd: OperatorCommand) -> Option<u8> {
        Self::ORDER.iter().find(|(_, c)| *c == cmd).map(|(b, _)| *b)
    }

    /// Latch `cmd` if it is one of the safety commands; false for any other command.
    pub fn set(&self, cmd: OperatorCommand) -> bool {
        match Self::bit(cmd) {
            Some(b) => {
                self.bits.fetch_or(b, Ordering::SeqCst);
                true
            }
            None => false,
        }
    }

    /// Take every latched command, in the order emergency land, land, quit.
    pub fn take(&self) -> impl Iterator<Item = OperatorCommand> {
        let bits = self.bits.swap(0, Ordering::SeqCst);
        Self::ORDER
            .into_iter()
            .filter(move |(b, _)| bits & b != 0)
            .map(|(_, c)| c)
    }
}

/// Stop and exit flags, the fault-injection stall, and which thread panicked.
#[derive(Debug, Default)]
pub struct Lifecycle {
    stop: AtomicBool,
    exit: AtomicBool,
    control_stalled: AtomicBool,
    stats_reset: AtomicBool,
    panicked: Mutex<Option<String>>,
    bells: Vec<Doorbell>,
}

impl Lifecycle {
    /// Ask every thread to stop (and wake them).
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
        for b in &self.bells {
            b.ring();
        }
    }

    /// True once a stop was requested.
    pub fn stopping(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// The mission asked to exit (quit after landing).
    pub fn request_exit(&self) {
        self.exit.store(true, Ordering::SeqCst);
    }

    /// True once the mission asked to exit.
    pub fn exit_requested(&self) -> bool {
        self.exit.load(Ordering::SeqCst)
    }

    /// Test and fault-injection hook: while set, the control thread does not tick (as a stuck
    /// controller would). The kill path must work regardless.
    pub fn set_control_stalled(&self, stalled: bool) {
        self.control_stalled.store(stalled, Ordering::SeqCst);
        for b in &self.bells {
            b.ring();
        }
    }

    /// True while the control thread is told to stall.
    pub fn control_stalled(&self) -> bool {
        self.control_stalled.load(Ordering::SeqCst)
    }

    /// Ask the control thread to restart its loop statistics (period, jitter, work, misses) at
    /// its next tick, e.g. after start-up so a bench measures the steady state only.
    pub fn request_stats_reset(&self) {
        self.stats_reset.store(true, Ordering::SeqCst);
    }

    /// Consume a pending statistics reset request.
    pub fn take_stats_reset(&self) -> bool {
        self.stats_reset.swap(false, Ordering::SeqCst)
    }

    /// Record that `thread` panicked (the first one is kept).
    pub fn note_panic(&self, thread: &str) {
        let mut g = lock(&self.panicked);
        if g.is_none() {
            *g = Some(thread.to_owned());
        }
    }

    /// The first thread that panicked, if any.
    pub fn panicked(&self) -> Option<String> {
        lock(&self.panicked).clone()
    }
}

/// Counters several threads add to and the status view shows.
#[derive(Debug, Default)]
pub struct Counters {
    /// Mocap frames received.
    pub mocap_frames: AtomicU64,
    /// Tick records dropped (recorder behind).
    pub records_dropped: AtomicU64,
    /// Tick records the recorder received but could not write (the run folder failed in
    /// flight, e.g. disk full).
    pub records_unwritten: AtomicU64,
    /// Why the recorder stopped writing, once it did.
    pub recording_error: Mutex<Option<String>>,
    /// The mocap receiver's own counters (published by the mocap thread about once a second).
    pub mocap_rx: Mutex<vicon::RxStats>,
    /// `firmware_logging` messages dropped (recorder behind or absent).
    pub fwlog_dropped: Arc<AtomicU64>,
}

/// The control thread's ports.
#[derive(Debug, Clone)]
pub struct ControlPorts {
    /// The newest mocap frame.
    pub mocap: Arc<LatestSlot<vicon::MocapFrame>>,
    /// Per lane: its links' status (lane link order).
    pub links: Vec<Arc<LatestSlot<Vec<LinkStatus>>>>,
    /// Per lane: the batch slot and the lane's doorbell.
    pub batches: Vec<(Arc<LatestSlot<RadioBatch>>, Doorbell)>,
    /// Operator commands.
    pub commands: Receiver<OperatorCommand>,
    /// Land, emergency land and quit, outside the queue.
    pub critical: Arc<CriticalLatch>,
    /// The kill switch.
    pub kill: Arc<KillSwitch>,
    /// The status view it publishes.
    pub status: Arc<LatestSlot<StatusView>>,
    /// Stop, exit, stall.
    pub life: Arc<Lifecycle>,
    /// Counters.
    pub counters: Arc<Counters>,
    /// Its own doorbell (mocap frame, command, kill, stop).
    pub bell: Doorbell,
}

/// One radio thread's ports.
#[derive(Debug, Clone)]
pub struct RadioPorts {
    /// Its batch slot.
    pub batch: Arc<LatestSlot<RadioBatch>>,
    /// Its links' status (lane link order).
    pub links: Arc<LatestSlot<Vec<LinkStatus>>>,
    /// The kill switch.
    pub kill: Arc<KillSwitch>,
    /// Stop.
    pub life: Arc<Lifecycle>,
    /// Its doorbell (batch, kill, stop).
    pub bell: Doorbell,
}

/// The mocap thread's ports.
#[derive(Debug, Clone)]
pub struct MocapPorts {
    /// The newest frame.
    pub slot: Arc<LatestSlot<vicon::MocapFrame>>,
    /// The control thread's doorbell (rung per frame).
    pub control_bell: Doorbell,
    /// Stop.
    pub life: Arc<Lifecycle>,
    /// Counters.
    pub counters: Arc<Counters>,
}

/// What the operator side (keyboard, control socket, signals) may touch.
#[derive(Debug, Clone)]
pub struct OperatorPort {
    commands: Sender<OperatorCommand>,
    critical: Arc<CriticalLatch>,
    kill: Arc<KillSwitch>,
    control_bell: Doorbell,
    status: Arc<LatestSlot<StatusView>>,
    life: Arc<Lifecycle>,
}

impl OperatorPort {
    /// An operator command. `Kill` acts at once through the kill switch; land, emergency land
    /// and quit are latched and never lost. Returns false if an ordinary command found the
    /// queue full (it is dropped).
    pub fn command(&self, cmd: OperatorCommand) -> bool {
        if cmd == OperatorCommand::Kill {
            self.kill.kill();
        }
        if self.critical.set(cmd) {
            self.control_bell.ring();
            return true;
        }
        let ok = match self.commands.try_send(cmd) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
        };
        self.control_bell.ring();
        ok
    }

    /// The latest status view.
    pub fn status(&self) -> StatusView {
        self.status.get()
    }

    /// True once a stop was requested.
    pub fn stopping(&self) -> bool {
        self.life.stopping()
    }

    /// True once the mission asked to exit.
    pub fn exit_requested(&self) -> bool {
        self.life.exit_requested()
    }

    /// The first thread that panicked, if any.
    pub fn panicked(&self) -> Option<String> {
        self.life.panicked()
    }

    /// The lifecycle (stop, stall hooks).
    pub fn life(&self) -> &Arc<Lifecycle> {
        &self.life
    }

    /// The kill epoch (0 = never killed).
    pub fn kill_epoch(&self) -> u64 {
        self.kill.epoch()
    }
}

/// Every connection of one daemon, built once.
#[derive(Debug)]
pub struct Wiring {
    mocap: Arc<LatestSlot<vicon::MocapFrame>>,
    links: Vec<Arc<LatestSlot<Vec<LinkStatus>>>>,
    batches: Vec<Arc<LatestSlot<RadioBatch>>>,
    radio_bells: Vec<Doorbell>,
    control_bell: Doorbell,
    cmd_tx: Sender<OperatorCommand>,
    cmd_rx: Receiver<OperatorCommand>,
    critical: Arc<CriticalLatch>,
    kill: Arc<KillSwitch>,
    status: Arc<LatestSlot<StatusView>>,
    life: Arc<Lifecycle>,
    counters: Arc<Counters>,
    fwlog: (FwLogTx, Receiver<FwLogMsg>),
}

impl Wiring {
    /// The wiring for lanes with `links_per_lane` links each.
    pub fn new(links_per_lane: &[usize]) -> Self {
        let radio_bells: Vec<Doorbell> = links_per_lane.iter().map(|_| Doorbell::new()).collect();
        let control_bell = Doorbell::new();
        let mut all_bells = radio_bells.clone();
        all_bells.push(control_bell.clone());
        let (cmd_tx, cmd_rx) = channel::bounded(COMMAND_QUEUE_LEN);
        let counters = Arc::new(Counters::default());
        Wiring {
            fwlog: fwlog_channel(Arc::clone(&counters.fwlog_dropped)),
            mocap: Arc::new(LatestSlot::new(vicon::MocapFrame::default())),
            links: links_per_lane
                .iter()
                .map(|&n| Arc::new(LatestSlot::new(vec![LinkStatus::default(); n])))
                .collect(),
            batches: links_per_lane
                .iter()
                .map(|&n| Arc::new(LatestSlot::new(RadioBatch::with_links(n))))
                .collect(),
            radio_bells,
            control_bell,
            cmd_tx,
            cmd_rx,
            critical: Arc::new(CriticalLatch::default()),
            kill: Arc::new(KillSwitch {
                epoch: AtomicU64::new(0),
                bells: all_bells.clone(),
            }),
            status: Arc::new(LatestSlot::new(StatusView::default())),
            life: Arc::new(Lifecycle {
                bells: all_bells,
                ..Lifecycle::default()
            }),
            counters,
        }
    }

    /// Where the radio threads send `firmware_logging` samples.
    pub fn fwlog_tx(&self) -> FwLogTx {
        self.fwlog.0.clone()
    }

    /// Where the recorder takes them.
    pub fn fwlog_rx(&self) -> Receiver<FwLogMsg> {
        self.fwlog.1.clone()
    }

    /// The control thread's ports.
    pub fn control(&self) -> ControlPorts {
        ControlPorts {
            mocap: Arc::clone(&self.mocap),
            links: self.links.clone(),
            batches: self
                .batches
                .iter()
                .cloned()
                .zip(self.radio_bells.iter().cloned())
                .collect(),
            commands: self.cmd_rx.clone(),
            critical: Arc::clone(&self.critical),
            kill: Arc::clone(&self.kill),
            status: Arc::clone(&self.status),
            life: Arc::clone(&self.life),
            counters: Arc::clone(&self.counters),
            bell: self.control_bell.clone(),
        }
    }

    /// Radio lane `lane`'s ports.
    pub fn radio(&self, lane: usize) -> Option<RadioPorts> {
        Some(RadioPorts {
            batch: Arc::clone(self.batches.get(lane)?),
            links: Arc::clone(self.links.get(lane)?),
            kill: Arc::clone(&self.kill),
            life: Arc::clone(&self.life),
            bell: self.radio_bells.get(lane)?.clone(),
        })
    }

    /// The mocap thread's ports.
    pub fn mocap(&self) -> MocapPorts {
        MocapPorts {
            slot: Arc::clone(&self.mocap),
            control_bell: self.control_bell.clone(),
            life: Arc::clone(&self.life),
            counters: Arc::clone(&self.counters),
        }
    }

    /// The operator's port.
    pub fn operator(&self) -> OperatorPort {
        OperatorPort {
            commands: self.cmd_tx.clone(),
            critical: Arc::clone(&self.critical),
            kill: Arc::clone(&self.kill),
            control_bell: self.control_bell.clone(),
            status: Arc::clone(&self.status),
            life: Arc::clone(&self.life),
        }
    }

    /// The lifecycle.
    pub fn life(&self) -> Arc<Lifecycle> {
        Arc::clone(&self.life)
    }

    /// The shared counters.
    pub fn counters(&self) -> Arc<Counters> {
        Arc::clone(&self.counters)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::Task;

    #[test]
    fn slot_reports_only_newer_values() {
        let s = LatestSlot::new(vec![0u8; 4]);
        let mut seen = 0;
        let mut out = Vec::new();
        assert!(!s.read_if_newer(&mut seen, &mut out));
        s.publish(&vec![1, 2, 3, 4]);
        s.publish(&vec![5, 6, 7, 8]);
        assert!(s.read_if_newer(&mut seen, &mut out));
        assert_eq!(out, vec![5, 6, 7, 8]);
        assert!(!s.read_if_newer(&mut seen, &mut out));
    }

    #[test]
    fn land_and_quit_survive_a_full_queue() {
        let w = Wiring::new(&[1]);
        let op = w.operator();
        let mut refused = 0;
        for _ in 0..(COMMAND_QUEUE_LEN + 10) {
            refused += usize::from(!op.command(OperatorCommand::SwitchTask(Task::Consensus)));
        }
        assert_eq!(refused, 10, "the queue is full");
        assert!(op.command(OperatorCommand::Quit));
        assert!(op.command(OperatorCommand::Land));
        let c = w.control();
        let taken: Vec<_> = c.critical.take().collect();
        assert_eq!(taken, vec![OperatorCommand::Land, OperatorCommand::Quit]);
        assert_eq!(c.critical.take().count(), 0, "taken once");
    }

    #[test]
    fn kill_bumps_the_epoch_and_rings_every_thread() {
        let w = Wiring::new(&[1, 2]);
        let op = w.operator();
        assert_eq!(op.kill_epoch(), 0);
        op.command(OperatorCommand::Kill);
        assert_eq!(op.kill_epoch(), 1);
        assert!(w.radio(0).is_some_and(|p| p.bell.take()));
        assert!(w.radio(1).is_some_and(|p| p.bell.take()));
        let c = w.control();
        assert!(c.bell.take());
        assert_eq!(c.commands.try_recv().ok(), Some(OperatorCommand::Kill));
    }
}
