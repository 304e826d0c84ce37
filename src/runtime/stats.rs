//! Allocation-free timing statistics for the live loops: a fixed-range microsecond
//! [`Histogram`] with percentiles, and [`LoopStats`] (period, jitter = lateness against the
//! absolute deadline, deadline misses) that the control thread updates every tick. All storage is
//! allocated in the constructors; `record` never allocates.

use flocktime::{Duration, Instant};

/// A histogram of microsecond values with 1 µs buckets up to `max_us`, plus an overflow count.
#[derive(Debug, Clone)]
pub struct Histogram {
    buckets: Vec<u32>,
    overflow: u64,
    count: u64,
    sum_us: u64,
    max_us: u64,
}

/// Percentiles of a histogram, µs (`None` for an empty one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50_us: u64,
    /// 99th percentile.
    pub p99_us: u64,
    /// 99.9th percentile.
    pub p999_us: u64,
    /// Largest sample.
    pub max_us: u64,
    /// Mean (rounded down).
    pub mean_us: u64,
}

impl Histogram {
    /// A histogram covering 0..=`range_us` with 1 µs resolution (values above go to overflow,
    /// reported as `range_us + 1` in percentiles).
    pub fn new(range_us: usize) -> Self {
        Histogram {
            buckets: vec![0; range_us.max(1) + 1],
            overflow: 0,
            count: 0,
            sum_us: 0,
            max_us: 0,
        }
    }

    /// Add one sample.
    pub fn record(&mut self, us: u64) {
        self.count += 1;
        self.sum_us = self.sum_us.saturating_add(us);
        self.max_us = self.max_us.max(us);
        match usize::try_from(us)
            .ok()
            .and_then(|i| self.buckets.get_mut(i))
        {
            Some(b) => *b = b.saturating_add(1),
            None => self.overflow += 1,
        }
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Forget every sample.
    pub fn clear(&mut self) {
        self.buckets.fill(0);
        self.overflow = 0;
        self.count = 0;
        self.sum_us = 0;
        self.max_us = 0;
    }

    /// The smallest value v such that at least `q` (0..=1) of the samples are ≤ v.
    pub fn quantile(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let want = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut acc = 0u64;
        for (v, &n) in self.buckets.iter().enumerate() {
            acc += u64::from(n);
            if acc >= want {
                return v as u64;
            }
        }
        self.max_us
    }

    /// p50 / p99 / p99.9 / max / mean.
    pub fn percentiles(&self) -> Percentiles {
        Percentiles {
            count: self.count,
            p50_us: self.quantile(0.5),
            p99_us: self.quantile(0.99),
            p999_us: self.quantile(0.999),
            max_us: self.max_us,
            mean_us: self.sum_us.checked_div(self.count).unwrap_or(0),
        }
    }
}

/// A summary of [`LoopStats`] for the status view and the run summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LoopSummary {
    /// Nominal period, µs.
    pub nominal_period_us: u64,
    /// Ticks run.
    pub ticks: u64,
    /// Measured period between tick starts.
    pub period: Percentiles,
    /// Lateness of each tick start against its absolute deadline.
    pub jitter: Percentiles,
    /// Ticks that started a whole period or more late.
    pub deadline_misses: u64,
    /// Deadlines skipped because the loop fell a whole period or more behind.
    pub skipped_deadlines: u64,
    /// Time spent inside the tick (work), µs.
    pub work: Percentiles,
}

/// Period, jitter and deadline-miss statistics of a loop on absolute deadlines.
#[derive(Debug, Clone)]
pub struct LoopStats {
    period: Duration,
    last_start: Option<Instant>,
    periods: Histogram,
    jitter: Histogram,
    work: Histogram,
    ticks: u64,
    misses: u64,
    skipped: u64,
}

/// Histogram range of the loop statistics, µs (4 periods at 200 Hz).
const LOOP_HIST_RANGE_US: usize = 20_000;

impl LoopStats {
    /// Statistics for a loop of nominal `period`.
    pub fn new(period: Duration) -> Self {
        LoopStats {
            period,
            last_start: None,
            periods: Histogram::new(LOOP_HIST_RANGE_US),
            jitter: Histogram::new(LOOP_HIST_RANGE_US),
            work: Histogram::new(LOOP_HIST_RANGE_US),
            ticks: 0,
            misses: 0,
            skipped: 0,
        }
    }

    /// Forget everything recorded (no allocation).
    pub fn clear(&mut self) {
        self.last_start = None;
        self.periods.clear();
        self.jitter.clear();
        self.work.clear();
        self.ticks = 0;
        self.misses = 0;
        self.skipped = 0;
    }

    /// A tick due at `deadline` started at `start`. Returns true for a deadline miss (a whole
    /// period or more late).
    pub fn on_tick_start(&mut self, deadline: Instant, start: Instant) -> bool {
        self.ticks += 1;
        if let Some(prev) = self.last_start {
            self.periods.record(micros(start - prev));
        }
        self.last_start = Some(start);
        let late = start - deadline;
        self.jitter.record(micros(late));
        let miss = late >= self.period;
        self.misses += u64::from(miss);
        miss
    }

    /// The tick took `work`.
    pub fn on_tick_end(&mut self, work: Duration) {
        self.work.record(micros(work));
    }

    /// `n` deadlines were skipped to catch up.
    pub fn on_skipped(&mut self, n: u64) {
        self.skipped += n;
    }

    /// The summary.
    pub fn summary(&self) -> LoopSummary {
        LoopSummary {
            nominal_period_us: micros(self.period),
            ticks: self.ticks,
            period: self.periods.percentiles(),
            jitter: self.jitter.percentiles(),
            deadline_misses: self.misses,
            skipped_deadlines: self.skipped,
            work: self.work.percentiles(),
        }
    }
}

/// A duration in whole microseconds (saturating).
pub fn micros(d: Duration) -> u64 {
    u64::try_from(d.as_micros()).unwrap_or(u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = Histogram::new(1000);
        for v in 1..=1000u64 {
            h.record(v);
        }
        let p = h.percentiles();
        assert_eq!(p.p50_us, 500);
        assert_eq!(p.p99_us, 990);
        assert_eq!(p.p999_us, 999);
        assert_eq!(p.max_us, 1000);
        h.record(5000);
        assert_eq!(h.percentiles().max_us, 5000);
    }

    #[test]
    fn loop_stats_count_misses() {
        let mut s = LoopStats::new(Duration::from_millis(5));
        let t = |us| Instant::from_micros(us);
        assert!(!s.on_tick_start(t(0), t(10)));
        assert!(!s.on_tick_start(t(5000), t(5020)));
        assert!(s.on_tick_start(t(10_000), t(16_000)));
        let sum = s.summary();
        assert_eq!(sum.deadline_misses, 1);
        assert_eq!(sum.ticks, 3);
        assert_eq!(sum.period.max_us, 10_980);
    }
}
