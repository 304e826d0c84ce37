//! The daemon's shells stepped in one thread under simulated time: the same `ControlShell` and
//! `RadioShell`s the live threads run, plus any [`Participant`] (the simulated world), driven by
//! a discrete-event executor. Each participant says when it wants to run next ([`Wake`]); the
//! executor always runs the earliest (ties in a fixed order: the participant, the control shell,
//! then the lanes), and a doorbell rung during a step wakes a shell waiting on it at that
//! instant. Every radio lane has its own simulated clock (its emulated dongle advances it by
//! each transfer's USB time, as parallel dongles would), the control shell reads the global
//! one. Deterministic: the same inputs give the same steps in the same order.

use std::sync::Arc;

use flocktime::{Clock, Instant, SimClock};
use radio::dongle::UsbBackend;
use radio::link::DongleLane;

use super::control::ControlShell;
use super::daemon::Daemon;
use super::radio::RadioShell;
pub use super::shell::{Nobody, Participant};
use super::shell::{Shell, Wake};
use super::wires::{Lifecycle, MocapPorts, OperatorPort, Wiring};
use super::RuntimeError;

#[derive(Debug, Clone, Copy)]
struct Pending {
    at: Instant,
    on_bell: bool,
    rung: bool,
}

impl Pending {
    fn from(w: Wake) -> Self {
        match w {
            Wake::At(at) => Pending {
                at,
                on_bell: false,
                rung: false,
            },
            Wake::BellOrAt(at) => Pending {
                at,
                on_bell: true,
                rung: false,
            },
        }
    }
}

/// What one [`LockStep::step_once`] ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stepped {
    /// Nothing: the next step is at or after `until` (the clock is set to `until`).
    Reached,
    /// The external participant (the world).
    External,
    /// The control shell.
    Control,
    /// The shell of dongle lane `i`.
    Lane(usize),
}

/// The lock-step executor.
pub struct LockStep<B: UsbBackend> {
    /// The global simulated clock (the control shell's).
    pub clock: SimClock,
    /// The control shell.
    pub control: ControlShell,
    /// The dongle lanes' shells.
    pub radios: Vec<RadioShell<DongleLane<B>>>,
    lane_clocks: Vec<SimClock>,
    /// [control, lanes…]
    pending: Vec<Pending>,
    ext_at: Instant,
    wiring: Wiring,
}

impl<B: UsbBackend> std::fmt::Debug for LockStep<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LockStep")
            .field("now", &self.clock.now())
            .finish()
    }
}

impl<B: UsbBackend> LockStep<B> {
    /// Take the shells of `d`, built with the global `clock` and lane `i` reading
    /// `lane_clocks[i]`. `udp://` lanes, a mocap source and a recorder thread cannot run in
    /// lock-step (they need real sockets and files); the daemon must be built without them.
    pub fn new(
        d: Daemon<B>,
        clock: SimClock,
        lane_clocks: Vec<SimClock>,
    ) -> Result<Self, RuntimeError> {
        if d.udp.is_some() || !d.remote.is_empty() || d.mocap.is_some() || d.recorder.is_some() {
            return Err(RuntimeError::Internal(
                "lock-step runs dongle lanes only (no udp:// links, mocap source or recorder thread)",
            ));
        }
        if lane_clocks.len() != d.radios.len() {
            return Err(RuntimeError::Internal(
                "one simulated clock per dongle lane",
            ));
        }
        let now = clock.now();
        let pending = vec![
            Pending {
                at: now,
                on_bell: false,
                rung: false,
            };
            1 + d.radios.len()
        ];
        Ok(LockStep {
            clock,
            control: d.control,
            radios: d.radios,
            lane_clocks,
            pending,
            ext_at: now,
            wiring: d.wiring,
        })
    }

    /// The current simulated time.
    pub fn now(&self) -> Instant {
        self.clock.now()
    }

    /// The operator's port (commands, kill, status).
    pub fn operator(&self) -> OperatorPort {
        self.wiring.operator()
    }

    /// The mocap ports (for a participant that publishes frames).
    pub fn mocap_ports(&self) -> MocapPorts {
        self.wiring.mocap()
    }

    /// The lifecycle (stall hook).
    pub fn life(&self) -> Arc<Lifecycle> {
        self.wiring.life()
    }

    /// The whole process is stopped (SIGSTOP) until `until`: no thread runs meanwhile, then
    /// every thread wakes at `until` with whatever deadline it had in the past (the external
    /// participant, e.g. the world, must be advanced to `until` by the caller).
    pub fn suspend_until(&mut self, until: Instant) {
        if until <= self.clock.now() {
            return;
        }
        for p in &mut self.pending {
            p.at = p.at.max(until);
        }
        self.ext_at = self.ext_at.max(until);
        self.clock.set(until);
        for c in &self.lane_clocks {
            c.set(until);
        }
    }

    fn bell_of(&self, i: usize) -> Option<&super::wires::Doorbell> {
        if i == 0 {
            Some(self.control.bell())
        } else {
            self.radios.get(i - 1).map(Shell::bell)
        }
    }

    fn check_bells(&mut self, now: Instant) {
        for i in 0..self.pending.len() {
            let waiting = self.pending.get(i).is_some_and(|p| p.on_bell && !p.rung);
            if waiting && self.bell_of(i).is_some_and(|b| b.take()) {
                if let Some(p) = self.pending.get_mut(i) {
                    p.at = p.at.min(now);
                    p.rung = true;
                }
            }
        }
    }

    /// Run every participant until simulated time `until`.
    pub fn run_until(&mut self, until: Instant, ext: &mut dyn Participant) {
        self.run_while(until, ext, |_| true);
    }

    /// Run until `until`, or until `cont` returns false (checked after every control step).
    /// Returns true if `until` was reached.
    pub fn run_while(
        &mut self,
        until: Instant,
        ext: &mut dyn Participant,
        mut cont: impl FnMut(&Self) -> bool,
    ) -> bool {
        loop {
            match self.step_once(until, ext) {
                Stepped::Reached => return true,
                Stepped::Control if !cont(self) => return false,
                _ => {}
            }
        }
    }

    /// Run the earliest participant once, if it is due before `until`, and say which ran (a
    /// test can so measure one shell's steps, e.g. the control shell's allocations).
    pub fn step_once(&mut self, until: Instant, ext: &mut dyn Participant) -> Stepped {
        let mut best = (self.ext_at, usize::MAX);
        for (i, p) in self.pending.iter().enumerate() {
            if p.at < best.0 {
                best = (p.at, i);
            }
        }
        let (t, who) = best;
        if t >= until {
            self.clock.set(until);
            return Stepped::Reached;
        }
        self.clock.set(t);
        let now = self.clock.now();
        if who == usize::MAX {
            self.ext_at = ext.step(now);
            self.check_bells(now);
            return Stepped::External;
        }
        let rung = self.pending.get(who).is_some_and(|p| p.rung);
        let wake = if who == 0 {
            self.control.step(rung)
        } else {
            let lane = who - 1;
            if let Some(c) = self.lane_clocks.get(lane) {
                c.set(now);
            }
            match self.radios.get_mut(lane) {
                Some(r) => r.step(rung),
                None => Wake::At(Instant::from_micros(u64::MAX)),
            }
        };
        let mut p = Pending::from(wake);
        if p.on_bell && self.bell_of(who).is_some_and(|b| b.take()) {
            p.at = now;
            p.rung = true;
        }
        if let Some(slot) = self.pending.get_mut(who) {
            *slot = p;
        }
        self.check_bells(now);
        match who {
            0 => Stepped::Control,
            lane => Stepped::Lane(lane - 1),
        }
    }
}
