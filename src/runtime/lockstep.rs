//! The daemon's cores in lock-step under a [`SimClock`]: the same `ControlCore` and `RadioCore`s
//! the threads run, stepped in one thread so tests are deterministic and timestamps are
//! simulated. Between control deadlines the radio cores carry out transfers (each advances the
//! emulated dongle's clock, which must be this clock); when every radio is idle time jumps ahead.
//! A feed closure publishes mocap frames at each control deadline. `control_stalled` skips the
//! control ticks (a stuck control thread) while the radio cores keep running.

use std::sync::Arc;

use flocktime::{Clock, Duration, Instant, SimClock};
use radio::dongle::UsbBackend;

use super::control::ControlCore;
use super::daemon::Daemon;
use super::radio::RadioCore;
use super::shared::Shared;

/// Longest idle jump of simulated time between radio services.
const IDLE_STEP: Duration = Duration::from_micros(100);

/// The lock-step harness.
pub struct LockStep<B: UsbBackend> {
    /// The simulated clock (shared with the emulated dongles).
    pub clock: SimClock,
    /// Shared state (commands, kill, links, status).
    pub shared: Arc<Shared>,
    /// The control core.
    pub control: ControlCore,
    /// The radio cores.
    pub radios: Vec<RadioCore<B>>,
    /// While true, control ticks are skipped (a stuck control thread).
    pub control_stalled: bool,
    t0: Instant,
    k: u64,
    period: Duration,
}

impl<B: UsbBackend> std::fmt::Debug for LockStep<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LockStep")
            .field("now", &self.clock.now())
            .field("k", &self.k)
            .finish()
    }
}

impl<B: UsbBackend> LockStep<B> {
    /// Take the cores of `d` (built with this `clock`; UDP robots, the mocap source and the
    /// recorder are not used in lock-step).
    pub fn new(d: Daemon<B>, clock: SimClock, period: Duration) -> Self {
        let t0 = clock.now();
        LockStep {
            clock,
            shared: d.shared,
            control: d.control,
            radios: d.radios,
            control_stalled: false,
            t0,
            k: 0,
            period,
        }
    }

    /// The current simulated time.
    pub fn now(&self) -> Instant {
        self.clock.now()
    }

    /// Run until `until`; `feed(deadline, shared)` is called at every control deadline before the
    /// tick (publish mocap frames there).
    pub fn run_until(&mut self, until: Instant, mut feed: impl FnMut(Instant, &Shared)) {
        while self.clock.now() < until {
            let deadline = self.t0 + self.period * (self.k as u32);
            if self.clock.now() >= deadline {
                feed(deadline, &self.shared);
                if !self.control_stalled {
                    let start = self.clock.now();
                    let miss = self.control.on_tick_start(deadline, start);
                    self.control.tick(&self.shared, start, miss);
                }
                self.k += 1;
                continue;
            }
            let mut busy = false;
            for r in &mut self.radios {
                busy |= r.service(&self.shared, &self.clock);
            }
            if !busy {
                let now = self.clock.now();
                self.clock.set(deadline.min(now + IDLE_STEP));
            }
        }
    }
}
