//! Time for flockd: a monotonic [`Instant`] in integer microseconds, `std`'s [`Duration`] for spans,
//! and the [`Clock`] seam with a real ([`SystemClock`]) and a simulated ([`SimClock`]) implementation.
//!
//! Core logic never reads a clock: it takes `now: Instant` as an argument. Only the runtime shell and
//! the simulator harness own a [`Clock`].
#![deny(missing_docs)]

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
pub use std::time::Duration;

/// A point on a monotonic time line, in microseconds since an arbitrary epoch (the clock's start).
///
/// Integer microseconds make simulated runs bit-for-bit reproducible and keep arithmetic exact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Instant {
    micros: u64,
}

impl Instant {
    /// The epoch of the time line.
    pub const ZERO: Instant = Instant { micros: 0 };

    /// An instant `micros` microseconds after the epoch.
    pub const fn from_micros(micros: u64) -> Self {
        Instant { micros }
    }

    /// An instant `millis` milliseconds after the epoch.
    pub const fn from_millis(millis: u64) -> Self {
        Instant {
            micros: millis.saturating_mul(1000),
        }
    }

    /// An instant `secs` seconds after the epoch (negative or non-finite input gives the epoch).
    pub fn from_secs_f64(secs: f64) -> Self {
        if secs.is_finite() && secs > 0.0 {
            Instant {
                micros: (secs * 1e6).round() as u64,
            }
        } else {
            Instant::ZERO
        }
    }

    /// Microseconds since the epoch.
    pub const fn as_micros(self) -> u64 {
        self.micros
    }

    /// Seconds since the epoch.
    pub fn as_secs_f64(self) -> f64 {
        self.micros as f64 * 1e-6
    }

    /// Time from `earlier` to `self`; zero when `earlier` is later.
    pub fn saturating_duration_since(self, earlier: Instant) -> Duration {
        Duration::from_micros(self.micros.saturating_sub(earlier.micros))
    }

    /// `self + d`, saturating at the end of the time line.
    pub fn saturating_add(self, d: Duration) -> Instant {
        let add = u64::try_from(d.as_micros()).unwrap_or(u64::MAX);
        Instant {
            micros: self.micros.saturating_add(add),
        }
    }

    /// `self - d`, saturating at the epoch.
    pub fn saturating_sub(self, d: Duration) -> Instant {
        let sub = u64::try_from(d.as_micros()).unwrap_or(u64::MAX);
        Instant {
            micros: self.micros.saturating_sub(sub),
        }
    }
}

impl std::ops::Add<Duration> for Instant {
    type Output = Instant;
    fn add(self, d: Duration) -> Instant {
        self.saturating_add(d)
    }
}

impl std::ops::Sub<Instant> for Instant {
    type Output = Duration;
    fn sub(self, earlier: Instant) -> Duration {
        self.saturating_duration_since(earlier)
    }
}

impl std::fmt::Display for Instant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}.{:06}s",
            self.micros / 1_000_000,
            self.micros % 1_000_000
        )
    }
}

/// The clock seam. Only the runtime shell and the simulator harness hold one.
pub trait Clock: Send + Sync {
    /// The current instant on this clock's time line.
    fn now(&self) -> Instant;
    /// Block until `deadline` (a simulated clock jumps there at once).
    fn sleep_until(&self, deadline: Instant);
}

/// The host's monotonic clock; its epoch is the moment it was created.
#[derive(Debug, Clone)]
pub struct SystemClock {
    start: std::time::Instant,
}

impl SystemClock {
    /// A clock whose epoch is now.
    pub fn new() -> Self {
        SystemClock {
            start: std::time::Instant::now(),
        }
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now(&self) -> Instant {
        let us = self.start.elapsed().as_micros();
        Instant::from_micros(u64::try_from(us).unwrap_or(u64::MAX))
    }

    fn sleep_until(&self, deadline: Instant) {
        let now = self.now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
    }
}

/// A simulated clock advanced by a harness; clones share one time line.
#[derive(Debug, Clone, Default)]
pub struct SimClock {
    micros: Arc<AtomicU64>,
}

impl SimClock {
    /// A simulated clock at the epoch.
    pub fn new() -> Self {
        Self::default()
    }

    /// Move the clock forward by `d`.
    pub fn advance(&self, d: Duration) {
        let add = u64::try_from(d.as_micros()).unwrap_or(u64::MAX);
        self.micros.fetch_add(add, Ordering::SeqCst);
    }

    /// Set the clock to `t` if that is not in the past.
    pub fn set(&self, t: Instant) {
        self.micros.fetch_max(t.as_micros(), Ordering::SeqCst);
    }
}

impl Clock for SimClock {
    fn now(&self) -> Instant {
        Instant::from_micros(self.micros.load(Ordering::SeqCst))
    }

    fn sleep_until(&self, deadline: Instant) {
        self.set(deadline);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instant_arithmetic_saturates() {
        let a = Instant::from_millis(5);
        assert_eq!(a + Duration::from_micros(250), Instant::from_micros(5250));
        assert_eq!(Instant::ZERO - a, Duration::ZERO);
        assert_eq!(a.saturating_sub(Duration::from_secs(1)), Instant::ZERO);
        assert_eq!(a.to_string(), "0.005000s");
    }

    #[test]
    fn sim_clock_only_moves_forward() {
        let c = SimClock::new();
        c.sleep_until(Instant::from_millis(10));
        c.set(Instant::from_millis(3));
        assert_eq!(c.now(), Instant::from_millis(10));
        c.advance(Duration::from_millis(1));
        assert_eq!(c.now(), Instant::from_millis(11));
    }
}
