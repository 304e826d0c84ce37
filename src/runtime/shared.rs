//! What the daemon's threads share: latest-value slots ([`LatestSlot`]), doorbells that wake a
//! waiting thread ([`Doorbell`]), and [`Shared`] — the stop flag, the kill epoch the radio threads
//! act on directly, per-UAV link status written by the radio threads, the bounded operator
//! command queue read by the control thread, the status snapshot for the operator, and counters.
//! Nothing here blocks for long: locks guard small copies only.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

use crossbeam::channel::{self, Receiver, Sender, TrySendError};
use flocktime::Duration;

use crate::mission::OperatorCommand;
use crate::runtime::radio::RadioBatch;
use crate::runtime::stats::LoopSummary;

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

    /// Modify in place and bump the sequence.
    pub fn update(&self, f: impl FnOnce(&mut T)) -> u64 {
        let mut g = lock(&self.inner);
        f(&mut g.1);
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

/// Wakes one waiting thread; rings coalesce (capacity 1).
#[derive(Debug, Clone)]
pub struct Doorbell {
    tx: Sender<()>,
    rx: Receiver<()>,
}

impl Default for Doorbell {
    fn default() -> Self {
        Self::new()
    }
}

impl Doorbell {
    /// A new doorbell.
    pub fn new() -> Self {
        let (tx, rx) = channel::bounded(1);
        Doorbell { tx, rx }
    }

    /// Ring (never blocks).
    pub fn ring(&self) {
        let _ = self.tx.try_send(());
    }

    /// Wait up to `timeout` for a ring; true if rung.
    pub fn wait(&self, timeout: Duration) -> bool {
        self.rx.recv_timeout(timeout).is_ok()
    }

    /// Consume a pending ring without waiting; true if there was one.
    pub fn take(&self) -> bool {
        self.rx.try_recv().is_ok()
    }
}

/// One UAV's link as the radio threads see it (latest value).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UavLink {
    /// The link has completed its handshake at least once.
    pub connected: bool,
    /// Connected and not lost (acks within the link-lost timeout).
    pub link_ok: bool,
    /// Link quality in [0, 1].
    pub quality: f32,
    /// Mean RSSI of recent acks, dBm.
    pub rssi_dbm: Option<f32>,
    /// Battery voltage from the log block, V.
    pub battery_v: Option<f64>,
    /// Supervisor info bits from the log block.
    pub supervisor: Option<u16>,
    /// Emergency stops delivered (acked) to this UAV.
    pub estops_acked: u32,
}

/// One UAV's row of the status view.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct UavStatusRow {
    /// Robot name.
    pub name: String,
    /// Data health (`fresh` / `holding` / `lost`).
    pub data: &'static str,
    /// Position the controller used, m.
    pub pos_m: [f64; 3],
    /// Link status.
    pub link: UavLink,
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
    /// Per UAV.
    pub uavs: Vec<UavStatusRow>,
    /// Control loop timing.
    pub loop_stats: LoopSummary,
    /// Mocap frames per second over the last status interval.
    pub mocap_rate_hz: f64,
    /// Tick records dropped because the recorder was behind.
    pub records_dropped: u64,
    /// The last preflight refusal, with every reason.
    pub last_refusal: Vec<String>,
    /// A thread panicked (its name).
    pub panicked: Option<String>,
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

/// State shared by every thread of one daemon.
#[derive(Debug)]
pub struct Shared {
    stop: AtomicBool,
    exit: AtomicBool,
    kill_epoch: AtomicU64,
    control_stalled: AtomicBool,
    /// Per-UAV link status (radio threads write their own UAVs).
    pub links: LatestSlot<Vec<UavLink>>,
    /// The operator status snapshot.
    pub status: LatestSlot<StatusView>,
    /// The newest mocap frame.
    pub mocap: LatestSlot<vicon::MocapFrame>,
    /// One batch slot per radio thread (dongles first, then the UDP thread).
    pub batches: Vec<LatestSlot<RadioBatch>>,
    cmd_tx: Sender<OperatorCommand>,
    cmd_rx: Receiver<OperatorCommand>,
    radio_bells: Vec<Doorbell>,
    control_bell: Doorbell,
    /// Mocap frames received (all sources).
    pub mocap_frames: AtomicU64,
    /// Tick records dropped (recorder behind).
    pub records_dropped: AtomicU64,
    panicked: Mutex<Option<String>>,
}

impl Shared {
    /// Shared state for `n_uavs` UAVs and `n_radio_threads` radio threads.
    pub fn new(n_uavs: usize, n_radio_threads: usize) -> Self {
        let (cmd_tx, cmd_rx) = channel::bounded(COMMAND_QUEUE_LEN);
        Shared {
            stop: AtomicBool::new(false),
            exit: AtomicBool::new(false),
            kill_epoch: AtomicU64::new(0),
            control_stalled: AtomicBool::new(false),
            links: LatestSlot::new(vec![UavLink::default(); n_uavs]),
            status: LatestSlot::new(StatusView::default()),
            mocap: LatestSlot::new(vicon::MocapFrame::default()),
            batches: (0..n_radio_threads)
                .map(|_| LatestSlot::new(RadioBatch::default()))
                .collect(),
            cmd_tx,
            cmd_rx,
            radio_bells: (0..n_radio_threads).map(|_| Doorbell::new()).collect(),
            control_bell: Doorbell::new(),
            mocap_frames: AtomicU64::new(0),
            records_dropped: AtomicU64::new(0),
            panicked: Mutex::new(None),
        }
    }

    /// Emergency stop: bump the kill epoch and wake every radio thread. The radio threads send
    /// the stop themselves (broadcast + unicast), without waiting for the control thread.
    pub fn kill(&self) {
        self.kill_epoch.fetch_add(1, Ordering::SeqCst);
        for b in &self.radio_bells {
            b.ring();
        }
        self.control_bell.ring();
    }

    /// The kill epoch (0 = never killed).
    pub fn kill_epoch(&self) -> u64 {
        self.kill_epoch.load(Ordering::SeqCst)
    }

    /// An operator command (keyboard, socket, signal). `Kill` also acts at once through the
    /// kill epoch. Returns false if the queue was full (the command is dropped; Kill still acts).
    pub fn command(&self, cmd: OperatorCommand) -> bool {
        if cmd == OperatorCommand::Kill {
            self.kill();
        }
        let ok = match self.cmd_tx.try_send(cmd) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
        };
        self.control_bell.ring();
        ok
    }

    /// The next queued operator command (control thread).
    pub fn next_command(&self) -> Option<OperatorCommand> {
        self.cmd_rx.try_recv().ok()
    }

    /// Radio thread `i`'s doorbell.
    pub fn radio_bell(&self, i: usize) -> Option<&Doorbell> {
        self.radio_bells.get(i)
    }

    /// Ring every radio thread.
    pub fn ring_radios(&self) {
        for b in &self.radio_bells {
            b.ring();
        }
    }

    /// The control thread's doorbell (new mocap frame, operator command).
    pub fn control_bell(&self) -> &Doorbell {
        &self.control_bell
    }

    /// Ask every thread to stop.
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
        self.ring_radios();
        self.control_bell.ring();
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

    /// Test and fault-injection hook: while set, the control thread blocks inside its tick (as a
    /// stuck controller would). The kill path must work regardless.
    pub fn set_control_stalled(&self, stalled: bool) {
        self.control_stalled.store(stalled, Ordering::SeqCst);
        self.control_bell.ring();
    }

    /// True while the control thread is told to stall.
    pub fn control_stalled(&self) -> bool {
        self.control_stalled.load(Ordering::SeqCst)
    }

    /// A thread panicked: record it and make the others safe. A control-thread panic kills
    /// (nobody can fly a closed-loop landing any more); any other panic lands the swarm and then
    /// exits (`Quit`).
    pub fn on_panic(&self, thread: &str, is_control: bool) {
        {
            let mut g = lock(&self.panicked);
            if g.is_none() {
                *g = Some(thread.to_owned());
            }
        }
        tracing::error!(thread, "thread panicked");
        if is_control {
            self.kill();
        } else {
            self.command(OperatorCommand::Quit);
        }
    }

    /// The first thread that panicked, if any.
    pub fn panicked(&self) -> Option<String> {
        lock(&self.panicked).clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn kill_bumps_the_epoch_and_rings_radios() {
        let sh = Shared::new(2, 2);
        assert_eq!(sh.kill_epoch(), 0);
        sh.command(OperatorCommand::Kill);
        assert_eq!(sh.kill_epoch(), 1);
        assert!(sh.radio_bell(0).is_some_and(Doorbell::take));
        assert!(sh.radio_bell(1).is_some_and(Doorbell::take));
        assert_eq!(sh.next_command(), Some(OperatorCommand::Kill));
    }
}
