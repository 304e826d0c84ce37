//! Thread shells: each data-path thread of the daemon is a [`Shell`] — one pass of its loop per
//! [`Shell::step`], reading its own clock and handing `now` to its core, returning when it wants
//! to run next ([`Wake`]). Two drivers run the same shells: [`run_thread`] on an OS thread with
//! the system clock and real doorbells (the live daemon), and `super::lockstep::Executor`, which
//! steps every shell in one thread in simulated time (the simulator and the tests). The shells'
//! decisions (deadlines, mocap triggers, idle waits, kills) are therefore the same in both.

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

/// Continuous work after which a real thread takes [`BUSY_BREAK`]: under SCHED_FIFO a loop that
/// never blocks (an emulated dongle answers instantly) would starve the rest of the machine.
const BUSY_BREAK_AFTER: Duration = Duration::from_millis(2);
/// The break a busy thread takes.
const BUSY_BREAK: std::time::Duration = std::time::Duration::from_micros(100);

/// Drive `shell` on the current thread until `life` says stop: wait as each step asks, on the
/// system clock and the shell's doorbell.
pub fn run_thread(shell: &mut dyn Shell, clock: &dyn Clock, life: &Lifecycle) {
    let mut rung = false;
    let mut busy_since: Option<Instant> = None;
    while !life.stopping() {
        let wake = shell.step(rung);
        let now = clock.now();
        rung = false;
        match wake {
            Wake::At(t) if t <= now => {
                let since = *busy_since.get_or_insert(now);
                if now - since >= BUSY_BREAK_AFTER {
                    std::thread::sleep(BUSY_BREAK);
                    busy_since = None;
                }
            }
            Wake::At(t) => {
                busy_since = None;
                clock.sleep_until(t);
            }
            Wake::BellOrAt(t) => {
                busy_since = None;
                rung = shell.bell().wait(t - now);
            }
        }
    }
}
