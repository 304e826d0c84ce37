//! Reconnect back-off as a pure policy: exponential delay between attempts, capped, reset on
//! success. Takes `now`; never reads a clock or sleeps.

use flocktime::{Duration, Instant};

/// Exponential back-off between connection attempts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    initial: Duration,
    max: Duration,
    delay: Duration,
    next_attempt: Instant,
    failures: u32,
}

impl Backoff {
    /// First retry after `initial`, doubling up to `max`. The first attempt is allowed at once.
    pub fn new(initial: Duration, max: Duration) -> Self {
        Backoff {
            initial,
            max: max.max(initial),
            delay: initial,
            next_attempt: Instant::ZERO,
            failures: 0,
        }
    }

    /// True when an attempt is allowed at `now`.
    pub fn ready(&self, now: Instant) -> bool {
        now >= self.next_attempt
    }

    /// When the next attempt is allowed.
    pub fn next_attempt(&self) -> Instant {
        self.next_attempt
    }

    /// Consecutive failures since the last success.
    pub fn failures(&self) -> u32 {
        self.failures
    }

    /// An attempt failed (or a connection was lost) at `now`: wait the current delay, then double it.
    pub fn on_failure(&mut self, now: Instant) {
        self.next_attempt = now + self.delay;
        self.delay = (self.delay * 2).min(self.max);
        self.failures = self.failures.saturating_add(1);
    }

    /// A connection succeeded: the next failure waits `initial` again.
    pub fn on_success(&mut self) {
        self.delay = self.initial;
        self.failures = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doubles_caps_and_resets() {
        let ms = Duration::from_millis;
        let mut b = Backoff::new(ms(100), ms(350));
        let t = |m| Instant::from_millis(m);
        assert!(b.ready(t(0)));
        b.on_failure(t(0));
        assert!(!b.ready(t(99)) && b.ready(t(100)));
        b.on_failure(t(100));
        assert_eq!(b.next_attempt(), t(300));
        b.on_failure(t(300));
        assert_eq!(b.next_attempt(), t(650));
        b.on_failure(t(650));
        assert_eq!(b.next_attempt(), t(1000));
        assert_eq!(b.failures(), 4);
        b.on_success();
        b.on_failure(t(2000));
        assert_eq!(b.next_attempt(), t(2100));
    }
}
