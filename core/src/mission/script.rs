//! Mission scripts: a schedule of operator commands `(at_s, command)` given as data, and a
//! [`ScriptRunner`] that releases them as simulated or real time passes. The paper's schedule
//! (take off, hold altitude, consensus from t = 5 s) is [`MissionScript::paper`].

use flocktime::Instant;

use super::machine::{OperatorCommand, Task};

/// One scheduled command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptEntry {
    /// Time after the script starts \[s\].
    pub at_s: f64,
    /// The command issued then.
    pub command: OperatorCommand,
}

/// A script entry that failed validation.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ScriptError {
    /// `at_s` is negative or not finite.
    #[error("script entry {index}: at_s = {at_s} must be finite and >= 0")]
    BadTime {
        /// Entry index.
        index: usize,
        /// The value.
        at_s: f64,
    },
    /// Entries must be in non-decreasing time order.
    #[error("script entry {index} at {at_s} s is earlier than the one before it")]
    OutOfOrder {
        /// Entry index.
        index: usize,
        /// The value.
        at_s: f64,
    },
}

/// A validated, time-ordered list of commands.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MissionScript {
    entries: Vec<ScriptEntry>,
}

impl MissionScript {
    /// Validates that times are finite, non-negative and non-decreasing.
    pub fn new(entries: Vec<ScriptEntry>) -> Result<Self, ScriptError> {
        let mut prev = 0.0;
        for (index, e) in entries.iter().enumerate() {
            if !e.at_s.is_finite() || e.at_s < 0.0 {
                return Err(ScriptError::BadTime {
                    index,
                    at_s: e.at_s,
                });
            }
            if e.at_s < prev {
                return Err(ScriptError::OutOfOrder {
                    index,
                    at_s: e.at_s,
                });
            }
            prev = e.at_s;
        }
        Ok(MissionScript { entries })
    }

    /// The paper's flight tests (Section 7): take off at 0 s, altitude hold, consensus from 5 s,
    /// land at `land_at_s` (if given).
    pub fn paper(land_at_s: Option<f64>) -> Result<Self, ScriptError> {
        let mut v = vec![
            ScriptEntry {
                at_s: 0.0,
                command: OperatorCommand::TakeOff,
            },
            ScriptEntry {
                at_s: 5.0,
                command: OperatorCommand::SwitchTask(Task::Consensus),
            },
        ];
        if let Some(t) = land_at_s {
            v.push(ScriptEntry {
                at_s: t,
                command: OperatorCommand::Land,
            });
        }
        Self::new(v)
    }

    /// The entries in order.
    pub fn entries(&self) -> &[ScriptEntry] {
        &self.entries
    }
}

/// Releases a script's commands as time passes. No allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptRunner {
    start: Instant,
    next: usize,
}

impl ScriptRunner {
    /// Starts the script at `start`.
    pub fn new(start: Instant) -> Self {
        ScriptRunner { start, next: 0 }
    }

    /// The next command due at `now`, if any; call repeatedly until `None`.
    pub fn next_due(&mut self, script: &MissionScript, now: Instant) -> Option<OperatorCommand> {
        let e = script.entries.get(self.next)?;
        let due = self.start + flocktime::Duration::from_secs_f64(e.at_s);
        if now >= due {
            self.next += 1;
            Some(e.command)
        } else {
            None
        }
    }

    /// True once every entry has been released.
    pub fn finished(&self, script: &MissionScript) -> bool {
        self.next >= script.entries.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_script_releases_in_order() {
        let s = MissionScript::paper(Some(20.0)).unwrap();
        let mut r = ScriptRunner::new(Instant::from_millis(1000));
        assert_eq!(r.next_due(&s, Instant::from_millis(999)), None);
        assert_eq!(
            r.next_due(&s, Instant::from_millis(1000)),
            Some(OperatorCommand::TakeOff)
        );
        assert_eq!(r.next_due(&s, Instant::from_millis(1000)), None);
        assert_eq!(
            r.next_due(&s, Instant::from_millis(6000)),
            Some(OperatorCommand::SwitchTask(Task::Consensus))
        );
        assert_eq!(
            r.next_due(&s, Instant::from_millis(30000)),
            Some(OperatorCommand::Land)
        );
        assert!(r.finished(&s));
    }

    #[test]
    fn rejects_bad_scripts() {
        let e = |at_s| ScriptEntry {
            at_s,
            command: OperatorCommand::Land,
        };
        assert!(matches!(
            MissionScript::new(vec![e(1.0), e(0.5)]),
            Err(ScriptError::OutOfOrder { index: 1, .. })
        ));
        assert!(matches!(
            MissionScript::new(vec![e(f64::NAN)]),
            Err(ScriptError::BadTime { index: 0, .. })
        ));
    }
}
