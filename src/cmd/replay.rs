//! `flockd replay RUN_DIR`: replay a run folder through the control core and write whether every
//! output matched the recording (the replay itself is `crate::replay`). A mismatch is an error,
//! after the report has been written.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::replay::{ReplayError, ReplayReport};

/// The arguments of `flockd replay`.
#[derive(Debug, Clone)]
pub struct ReplayArgs {
    /// The run folder (from `flockd sim` or `flockd run`).
    pub run_dir: PathBuf,
}

/// Why `flockd replay` failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The run folder could not be replayed at all.
    #[error("cannot replay {}", .run_dir.display())]
    Replay {
        /// The run folder.
        run_dir: PathBuf,
        /// Why.
        #[source]
        source: ReplayError,
    },
    /// The replay ran but some output differs (or the recording is incomplete).
    #[error("replay does not match the recording")]
    Mismatch,
    /// The report could not be written.
    #[error("cannot write the report")]
    Output(#[from] std::io::Error),
}

/// Replay `args.run_dir` and write the report to `out`; `Err(Error::Mismatch)` unless exact.
pub fn run(args: &ReplayArgs, out: &mut dyn Write) -> Result<(), Error> {
    let r = crate::replay::replay(&args.run_dir).map_err(|source| Error::Replay {
        run_dir: args.run_dir.clone(),
        source,
    })?;
    write_report(&args.run_dir, &r, out)?;
    if r.exact() {
        Ok(())
    } else {
        Err(Error::Mismatch)
    }
}

/// The human report of a replay of `dir`.
fn write_report(dir: &Path, r: &ReplayReport, out: &mut dyn Write) -> std::io::Result<()> {
    writeln!(
        out,
        "replay {}: {} ticks, {} tick rows, {} trust rows and {} radio batches compared, {} mismatches",
        dir.display(),
        r.ticks,
        r.rows,
        r.trust_rows,
        r.batches,
        r.mismatches
    )?;
    if r.incomplete_ticks > 0 {
        writeln!(
            out,
            "  {} ticks had mocap frames that were not recorded (these cannot match exactly)",
            r.incomplete_ticks
        )?;
    }
    if let Some(m) = &r.first_mismatch {
        writeln!(out, "  first mismatch: {m}")?;
    }
    if r.exact() {
        writeln!(out, "  EXACT MATCH")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(incomplete_ticks: u64, mismatches: u64) -> ReplayReport {
        ReplayReport {
            ticks: 7200,
            rows: 21600,
            trust_rows: 28800,
            batches: 7200,
            incomplete_ticks,
            mismatches,
            first_mismatch: (mismatches > 0)
                .then(|| "tick 3 uav 0 x_m: recorded 1, replayed 2".into()),
        }
    }

    fn text(r: &ReplayReport) -> String {
        let mut out = Vec::new();
        write_report(Path::new("runs/a"), r, &mut out).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn an_exact_replay_counts_rows_and_batches() {
        assert_eq!(
            text(&report(0, 0)),
            "replay runs/a: 7200 ticks, 21600 tick rows, 28800 trust rows and 7200 radio batches \
             compared, 0 mismatches\n  EXACT MATCH\n"
        );
    }

    #[test]
    fn a_mismatch_and_unrecorded_frames_are_reported() {
        assert_eq!(
            text(&report(5, 2)),
            "replay runs/a: 7200 ticks, 21600 tick rows, 28800 trust rows and 7200 radio batches \
             compared, 2 mismatches\n  5 ticks had mocap frames that were not recorded (these \
             cannot match exactly)\n  first mismatch: tick 3 uav 0 x_m: recorded 1, replayed 2\n"
        );
    }

    #[test]
    fn a_missing_run_folder_is_an_error_naming_it() {
        let args = ReplayArgs {
            run_dir: PathBuf::from("/nonexistent/flockd-run"),
        };
        let e = run(&args, &mut Vec::new()).unwrap_err();
        assert_eq!(e.to_string(), "cannot replay /nonexistent/flockd-run");
    }
}
