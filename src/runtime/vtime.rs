//! Virtual time for real threads: [`VirtualTime`] runs the daemon's thread bodies — the same
//! `shell::run_thread` loops the live daemon spawns — on OS threads, one step at a time, in
//! simulated time. Each thread waits through its [`VirtualPacer`]; the scheduler hands the turn
//! to the participant whose wake-up is earliest (ties: the coordinator's participant, the
//! control thread, then the lanes, as `super::lockstep` orders them), sets the simulated clocks
//! to that instant, and a doorbell rung during a step wakes its waiting thread at that instant.
//! Only the thread holding the turn runs, so a run is deterministic and, step for step, the
//! lock-step executor's. Tests use it to show that the threads and the simulator send the same
//! bytes.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};

use flocktime::{Clock, Instant, SimClock};

use super::shell::{Pacer, Participant, Wake};
use super::wires::Doorbell;

#[derive(Debug, Clone)]
struct Part {
    at: Instant,
    on_bell: bool,
    rung: bool,
    bell: Option<Doorbell>,
    clock: Option<SimClock>,
}

#[derive(Debug)]
struct State {
    parts: Vec<Part>,
    turn: Option<usize>,
    stop: bool,
    until: Instant,
}

/// The scheduler shared by the coordinator (participant 0) and the threads.
#[derive(Debug)]
pub struct VirtualTime {
    state: Mutex<State>,
    cv: Condvar,
    global: SimClock,
}

impl VirtualTime {
    /// A scheduler on the global simulated clock `global` (the coordinator's participant is
    /// registered as participant 0).
    pub fn new(global: SimClock) -> Arc<Self> {
        let now = global.now();
        Arc::new(VirtualTime {
            state: Mutex::new(State {
                parts: vec![Part {
                    at: now,
                    on_bell: false,
                    rung: false,
                    bell: None,
                    clock: None,
                }],
                turn: None,
                stop: false,
                until: now,
            }),
            cv: Condvar::new(),
            global,
        })
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Register a thread whose shell's doorbell is `bell` and which reads `clock` (set to each
    /// step's instant); returns its pacer. Register in the lock-step order: control, then lanes.
    pub fn register(self: &Arc<Self>, bell: Doorbell, clock: Option<SimClock>) -> VirtualPacer {
        let mut st = self.lock();
        let now = self.global.now();
        st.parts.push(Part {
            at: now,
            on_bell: false,
            rung: false,
            bell: Some(bell),
            clock,
        });
        VirtualPacer {
            vt: Arc::clone(self),
            id: st.parts.len() - 1,
        }
    }

    fn check_bells(st: &mut State, now: Instant) {
        for p in &mut st.parts {
            if p.on_bell && !p.rung && p.bell.as_ref().is_some_and(Doorbell::take) {
                p.at = p.at.min(now);
                p.rung = true;
            }
        }
    }

    fn schedule(&self, st: &mut State) {
        let mut best: Option<(Instant, usize)> = None;
        for (i, p) in st.parts.iter().enumerate() {
            if best.map_or(true, |(t, _)| p.at < t) {
                best = Some((p.at, i));
            }
        }
        match best {
            Some((t, i)) if t < st.until => {
                self.global.set(t);
                if let Some(c) = st.parts.get(i).and_then(|p| p.clock.as_ref()) {
                    c.set(t);
                }
                st.turn = Some(i);
            }
            _ => {
                self.global.set(st.until);
                st.stop = true;
                st.turn = None;
            }
        }
        self.cv.notify_all();
    }

    /// Drive every registered thread and the coordinator's participant `ext` until `until`;
    /// then tell the threads to stop (join them after this returns).
    pub fn run(&self, until: Instant, ext: &mut dyn Participant) {
        let mut st = self.lock();
        st.until = until;
        self.schedule(&mut st);
        loop {
            while st.turn != Some(0) && !st.stop {
                st = self
                    .cv
                    .wait(st)
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
            }
            if st.stop {
                return;
            }
            let now = self.global.now();
            drop(st);
            let next = ext.step(now);
            st = self.lock();
            if let Some(p) = st.parts.first_mut() {
                p.at = next;
            }
            Self::check_bells(&mut st, now);
            self.schedule(&mut st);
        }
    }
}

/// One thread's pacer under [`VirtualTime`].
#[derive(Debug)]
pub struct VirtualPacer {
    vt: Arc<VirtualTime>,
    id: usize,
}

impl Pacer for VirtualPacer {
    fn stopping(&self) -> bool {
        let mut st = self.vt.lock();
        while st.turn != Some(self.id) && !st.stop {
            st = self
                .vt
                .cv
                .wait(st)
                .unwrap_or_else(std::sync::PoisonError::into_inner);
        }
        st.stop
    }

    fn wait(&mut self, wake: Wake, bell: &Doorbell) -> bool {
        let mut st = self.vt.lock();
        let now = self.vt.global.now();
        if let Some(p) = st.parts.get_mut(self.id) {
            let (at, on_bell) = match wake {
                Wake::At(t) => (t, false),
                Wake::BellOrAt(t) => (t, true),
            };
            p.at = at;
            p.on_bell = on_bell;
            p.rung = false;
            if on_bell && bell.take() {
                p.at = now;
                p.rung = true;
            }
        }
        VirtualTime::check_bells(&mut st, now);
        self.vt.schedule(&mut st);
        while st.turn != Some(self.id) && !st.stop {
            st = self
                .vt
                .cv
                .wait(st)
                .unwrap_or_else(std::sync::PoisonError::into_inner);
        }
        st.parts.get(self.id).is_some_and(|p| p.rung)
    }
}
