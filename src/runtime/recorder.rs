//! The recorder thread and its bounded, allocation-free feed. The control thread takes a
//! preallocated [`TickFrame`] from a free pool, fills it with `clone_from` and hands it over; when
//! the pool is empty (recorder behind) the tick is dropped and counted — control never blocks.
//! The recorder writes the run folder with `crate::record::run::RunRecorder`, exactly as
//! `flockd sim` does (README "Record format"), so a live run can be replayed.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crossbeam::channel::{self, Receiver, RecvTimeoutError, Sender};
use flocktime::Duration;

use super::shared::UavLink;
use crate::control::tick::TickRecord;
use crate::ground::TickInputsRecord;
use crate::record::run::{RunMeta, RunRecorder};
use crate::record::RecordError;

/// One tick as the recorder gets it.
#[derive(Debug, Clone)]
pub struct TickFrame {
    /// Time since the run started, s.
    pub t_s: f64,
    /// The tick's record (state, actions, per-UAV and per-edge values).
    pub record: TickRecord,
    /// Per UAV link quality.
    pub link_quality: Vec<f64>,
    /// The tick's inputs.
    pub inputs: TickInputsRecord,
}

/// The control side of the feed.
#[derive(Debug)]
pub struct RecordSender {
    free: Receiver<Box<TickFrame>>,
    full: Sender<Box<TickFrame>>,
}

/// The recorder side of the feed.
#[derive(Debug)]
pub struct RecordReceiver {
    free: Sender<Box<TickFrame>>,
    full: Receiver<Box<TickFrame>>,
}

/// A feed of `capacity` preallocated frames shaped like `template`.
pub fn record_channel(template: &TickFrame, capacity: usize) -> (RecordSender, RecordReceiver) {
    let cap = capacity.max(1);
    let (free_tx, free_rx) = channel::bounded(cap);
    let (full_tx, full_rx) = channel::bounded(cap);
    for _ in 0..cap {
        let _ = free_tx.try_send(Box::new(template.clone()));
    }
    (
        RecordSender {
            free: free_rx,
            full: full_tx,
        },
        RecordReceiver {
            free: free_tx,
            full: full_rx,
        },
    )
}

impl RecordSender {
    /// Take a free frame and fill it from the tick's record (or count a drop in `dropped`).
    /// Copies reuse the frame's storage: nothing is allocated on the control thread.
    pub fn begin(
        &mut self,
        t_s: f64,
        rec: &TickRecord,
        links: &[UavLink],
        dropped: &AtomicU64,
    ) -> Option<Box<TickFrame>> {
        let Ok(mut f) = self.free.try_recv() else {
            dropped.fetch_add(1, Ordering::Relaxed);
            return None;
        };
        f.t_s = t_s;
        f.record.now = rec.now;
        f.record.state = rec.state;
        f.record.actions = rec.actions;
        f.record.uavs.clone_from(&rec.uavs);
        f.record.edge_tau.clone_from(&rec.edge_tau);
        f.record.edge_d.clone_from(&rec.edge_d);
        f.link_quality.clear();
        f.link_quality
            .extend(links.iter().map(|l| f64::from(l.quality)));
        Some(f)
    }

    /// Add the tick's inputs and hand the frame to the recorder.
    pub fn finish(
        &mut self,
        mut f: Box<TickFrame>,
        inputs: &TickInputsRecord,
        dropped: &AtomicU64,
    ) {
        f.inputs.clone_from(inputs);
        if self.full.try_send(f).is_err() {
            dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// A frame shaped like a tick's record and inputs.
pub fn template_frame(rec: &TickRecord, inputs: &TickInputsRecord) -> TickFrame {
    TickFrame {
        t_s: 0.0,
        record: rec.clone(),
        link_quality: vec![0.0; rec.uavs.len()],
        inputs: inputs.clone(),
    }
}

/// What the recorder wrote.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RecorderSummary {
    /// The run folder.
    pub dir: PathBuf,
    /// Ticks written.
    pub ticks: u64,
}

/// The recorder thread body: write frames into the run folder `dir` (the same format as
/// `flockd sim`: ticks, trust, events, inputs for replay, summary, plots) until the control side
/// hangs up.
pub fn run_recorder_thread(
    rx: RecordReceiver,
    dir: &Path,
    meta: RunMeta,
    config_text: &str,
) -> Result<RecorderSummary, RecordError> {
    let mut rec = RunRecorder::create(dir, config_text, meta)?;
    rec.event(0.0, "run", serde_json::json!({ "mode": "live" }))?;
    let mut summary = RecorderSummary {
        dir: dir.to_path_buf(),
        ..RecorderSummary::default()
    };
    loop {
        match rx.full.recv_timeout(Duration::from_millis(100)) {
            Ok(f) => {
                rec.write_tick(&f.record, &f.inputs, None, &f.link_quality)?;
                summary.ticks += 1;
                let _ = rx.free.try_send(f);
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    rec.finish(serde_json::json!({ "mode": "live", "ticks": summary.ticks }))?;
    Ok(summary)
}
