//! Thread shells: each data-path thread of the daemon is a [`Shell`] — one pass of its loop per
//! [`Shell::step`], reading its own clock and handing `now` to its core, returning when it wants
//! to run next ([`Wake`]). Two drivers run the same shells: [`run_thread`] on an OS thread with
//! the system clock and real doorbells (the live daemon), and `super::lockstep::Executor`, which
//! steps every shell in one thread in simulated time (the simulator and the tests). How a thread
//! waits is its [`Pacer`]: [`RealPacer`] live, or `super::vtime`'s virtual-time pacer, which runs
//! the same thread bodies deterministically in simulated time. The shells' decisions (deadlines,
//! mocap triggers, idle waits, kills) are therefore the same in every driver.

use flocktime::{Clock, Duration, Instant};

use super::wires::{Doorbell, Lifecycle};

/// When a shell wants its next step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// At this time (at once if it has passed).
    At(Instant),
    /// When its doorbell rings, at the latest at this time.
    BellOrAt(Instant),
}

impl Wake {
    /// The time it names.
    pub fn time(self) -> Instant {
        match self {
            Wake::At(t) | Wake::BellOrAt(t) => t,
        }
    }
}

/// One data-path thread's loop body.
pub trait Shell {
    /// One pass of the loop; `rung` is true when the doorbell woke it.
    fn step(&mut self, rung: bool) -> Wake;
    /// Its doorbell.
    fn bell(&self) -> &Doorbell;
}

/// Something else that lives in simulated time (the simulated world).
pub trait Participant {
    /// Run at `now`; return when to run next.
    fn step(&mut self, now: Instant) -> Instant;
}

/// A participant that never runs.
#[derive(Debug, Clone, Copy, Default)]
pub struct Nobody;

impl Participant for Nobody {
    fn step(&mut self, _now: Instant) -> Instant {
        Instant::from_micros(u64::MAX)
    }
}

/// How a thread waits between steps: [`RealPacer`] on the system clock and real doorbells, or a
/// virtual-time pacer that runs the threads one step at a time in simulated time
/// (`super::vtime`).
pub trait Pacer {
    /// True once the thread should end.
    fn stopping(&self) -> bool;
    /// Wait as `wake` says for the shell whose doorbell is `bell`; true if the bell woke it.
    fn wait(&mut self, wake: Wake, bell: &Doorbell) -> bool;
}

/// Drive `shell` on the current thread until the pacer says stop.
pub fn run_thread(shell: &mut dyn Shell, pacer: &mut dyn Pacer) {
    let mut rung = false;
    while !pacer.stopping() {
        let wake = shell.step(rung);
        rung = pacer.wait(wake, shell.bell());
    }
}

/// Continuous work after which a real thread takes [`BUSY_BREAK`]: under SCHED_FIFO a loop that
/// never blocks (an emulated dongle answers instantly) would starve the rest of the machine.
const BUSY_BREAK_AFTER: Duration = Duration::from_millis(2);
/// The break a busy thread takes.
const BUSY_BREAK: std::time::Duration = std::time::Duration::from_micros(100);

/// Real waiting: the system (or any) clock, the shell's doorbell, and a short break after a
/// long busy streak.
pub struct RealPacer<'a> {
    clock: &'a dyn Clock,
    life: &'a Lifecycle,
    busy_since: Option<Instant>,
}

impl<'a> RealPacer<'a> {
    /// A pacer on `clock` that stops with `life`.
    pub fn new(clock: &'a dyn Clock, life: &'a Lifecycle) -> Self {
        RealPacer {
            clock,
            life,
            busy_since: None,
        }
    }
}

impl Pacer for RealPacer<'_> {
    fn stopping(&self) -> bool {
        self.life.stopping()
    }

    fn wait(&mut self, wake: Wake, bell: &Doorbell) -> bool {
        let now = self.clock.now();
        match wake {
            Wake::At(t) if t <= now => {
                let since = *self.busy_since.get_or_insert(now);
                if now - since >= BUSY_BREAK_AFTER {
                    std::thread::sleep(BUSY_BREAK);
                    self.busy_since = None;
                }
                false
            }
            Wake::At(t) => {
                self.busy_since = None;
                self.clock.sleep_until(t);
                false
            }
            Wake::BellOrAt(t) => {
                self.busy_since = None;
                bell.wait(t - now)
            }
        }
    }
}
